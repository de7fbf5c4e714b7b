"""``monolithic-fsi validate``: the paper's validation protocol (Chouly et al. 2009, 2.4 and Table 1).

For each P_ext in {100, 200, 300, 500, 700} Pa the inlet pressure Pe is ramped from 0 to each
Pe_max in {200, 400, 600, 800} Pa with the scene's scheme (the paper's segregated st = 8,
it = 6) and the scene's outlet law Ps(Pe); a finer ramp (25 Pa steps, same scheme) locates the
maximal closure. The quantities: P_c^0(Pe), P_c^16(Pe), A_c(Pe), the flux Q, Delta A_c^max =
A_c(0) - min A_c, the Pe of maximal closure, the closure ratio Delta A_c^max / A_c(0).

Honesty rules (issue 6): the paper's measured curves are not published, so nothing here invents
or digitizes them. This code's numbers are compared only with numbers the paper prints (Table 1,
the 18 % closure, its Pe near 400 Pa, the reopening above 400 Pa, the Reynolds ranges and the
flow rate order of magnitude of its text). The error metrics of eq. 3, eq. 4 and R^2 need measured
curves: they are computed when a user supplies them (``--measured P_EXT=FILE``, the CSV format of
``metrics.read_measured_csv``), and otherwise between two simulations (cross-checks: segregated
against a PETSc SNES method, 5 against 10 slices, the st = 8 ramps against the fine ramp).
No parameter is fitted here; ``validation/fitted.toml`` (if present, written by a
``validation/fit_*.py`` script) is applied as scene overrides and reported as fitted.

Outputs (atomically): OUTPUT_DIR/table1.md, table1.csv, crosschecks.md/.csv, curves.png,
closure.png, validation.json, and (full runs) docs/validation.md.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .errors import InputError, SolverError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib
from .io import atomic_savefig, atomic_write_csv, atomic_write_json, atomic_write_text

P_EXTS = (100.0, 200.0, 300.0, 500.0, 700.0)
PE_MAXS = (200.0, 400.0, 600.0, 800.0)
PE_MAX_ROW_A = 800.0  # assumed (DESIGN.md 5): Pe_max of Table 1 (a) is not stated
PAPER_CLOSURE_RATIO = 0.18  # paper text: "approximately 18 %"
PAPER_PE_MAX_CLOSURE = 400.0  # paper text: "always obtained for Pe ~ 400 Pa"
PAPER_RE = {200.0: 1000.0, 400.0: 1400.0, 700.0: 1900.0}  # paper text: Re at the interval ends
PAPER_FLOW_L_MIN = 10.0  # paper text: "airflow rates of the order of 10 l/min"
PAPER_MINUTES = 20.0  # paper: about 20 min per simulation (Pentium 4, 2 GHz)
REPO = Path(__file__).resolve().parents[1]


def _repo_file(rel: str) -> Path:
    """A file of the source tree (validation/...): next to the package, else relative to the cwd."""
    p = REPO / rel
    return p if p.exists() or not Path(rel).exists() else Path(rel)


PAPER_TABLE = _repo_file("validation/paper_table1.csv")
FITTED = _repo_file("validation/fitted.toml")


# ---- data --------------------------------------------------------------------------------------
@dataclass
class Curve:
    """One simulated load ramp: arrays per load step (SI)."""

    label: str
    P_ext: float
    Pe: np.ndarray
    Ps: np.ndarray
    Q: np.ndarray
    P_c0: np.ndarray
    P_c16: np.ndarray
    A_c: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    fluid_marches: int
    wall_time_s: float

    @classmethod
    def from_run(cls, run, P_ext: float) -> "Curve":
        s = run.steps
        a = lambda k: np.array([r[k] for r in s], dtype=float)  # noqa: E731
        return cls(run.label, P_ext, a("Pe"), a("Ps"), a("Q"), a("P_c0"), a("P_c16"), a("A_c"),
                   np.array([bool(r["converged"]) for r in s]), np.array([int(r["iterations"]) for r in s]),
                   run.fluid_marches, run.wall_time_s)

    def closure(self) -> dict:
        i = int(np.argmin(self.A_c))
        dA = float(self.A_c[0] - self.A_c[i])
        out = {"A_c0": float(self.A_c[0]), "A_c_min": float(self.A_c[i]), "dA_max": dA,
               "Pe_at_max_closure": float(self.Pe[i]), "closure_ratio": dA / float(self.A_c[0])}
        for Pe in (700.0, float(self.Pe[-1])):
            if self.Pe[0] <= Pe <= self.Pe[-1]:
                out[f"reopening_{Pe:g}"] = float(np.interp(Pe, self.Pe, self.A_c) - self.A_c[i])
        return out

    def at(self, what: str, Pe: float) -> float:
        return float(np.interp(Pe, self.Pe, getattr(self, what)))

    def as_dict(self) -> dict:
        return {"label": self.label, "P_ext": self.P_ext, "Pe": self.Pe, "Ps": self.Ps, "Q": self.Q,
                "P_c0": self.P_c0, "P_c16": self.P_c16, "A_c": self.A_c, "converged": self.converged.tolist(),
                "iterations": self.iterations, "fluid_marches": self.fluid_marches,
                "wall_time_s": self.wall_time_s}


@dataclass
class Options:
    p_exts: tuple = P_EXTS
    pe_maxs: tuple = PE_MAXS
    fine_step: float = 25.0  # Pa, the ramp that locates the maximal closure
    snes_method: str = "anderson"
    crosscheck_p_exts: tuple = P_EXTS
    slice_counts: tuple = (5, 10)
    measured: dict = field(default_factory=dict)  # P_ext -> path of a measured-curve CSV
    quick: bool = False
    petsc_args: tuple = ()  # command-line PETSc options, for the SNES cross-check


@dataclass
class Validation:
    scene: object
    options: Options
    overrides: list
    fitted: dict
    curves: dict  # (P_ext, label) -> Curve
    crosschecks: list  # dicts
    measured_errors: dict  # P_ext -> {"P": CurveErrors, "A": CurveErrors, "file": str}
    timings: dict


# ---- the protocol ------------------------------------------------------------------------------
def read_fitted(path: Path = FITTED) -> tuple[list[str], dict]:
    """Scene overrides fitted by a validation/fit_*.py script: ([SECTION.KEY=VALUE], the file's table)."""
    if not path.is_file():
        return [], {}
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"fitted values '{path}': not valid TOML: {exc}") from None
    data["_path"] = str(path)
    overrides = []
    for sec, table in (data.get("overrides") or {}).items():
        for key, value in table.items():
            literal = ("true" if value else "false") if isinstance(value, bool) else repr(value)
            overrides.append(f"{sec}.{key}={literal}")
    return overrides, data


def _steps(scene, P_ext: float, Pe_values, outlet_scene=None):
    from .coupling.problem import LoadStep

    law = outlet_scene or scene
    return [LoadStep(float(Pe), law.outlet_pressure(float(Pe)), float(P_ext)) for Pe in Pe_values]


def _ramp(Pe_max: float, steps: int) -> list[float]:
    return [Pe_max * i / (steps - 1) for i in range(steps)] if steps > 1 else [Pe_max]


def _fine(Pe_max: float, step: float) -> list[float]:
    n = max(2, int(round(Pe_max / step)) + 1)
    return list(np.linspace(0.0, Pe_max, n))


def _solve(template, slices, steps, settings, label, scene, P_ext, progress) -> Curve:
    from .compare import run_method

    run = run_method(template, slices, steps, settings, label, scene.geometry.x_c16)
    if run.steps is None:
        raise SolverError(f"validate: P_ext = {P_ext:g} Pa, {label}: {run.error}", reason=run.error)
    c = Curve.from_run(run, P_ext)
    capped = int(np.sum(~c.converged))
    progress(f"P_ext = {P_ext:5.0f} Pa, {label}: {len(steps)} steps, {c.fluid_marches} marches, "
             f"{c.wall_time_s:.2f} s" + (f", {capped} step(s) at the iteration cap" if capped else ""))
    return c


def measured_outlet_scene(scene, m):
    """The paper's protocol: the outlet pressure is the measured P_c^16 when the user supplies it."""
    from .scene import with_values

    if "P_c16" not in m.extra:
        return None
    return with_values(scene, loading={"outlet": "table", "outlet_Pe": [float(v) for v in m.Pe],
                                       "outlet_Ps": [float(v) for v in m.extra["P_c16"]]})


def run_validation(scene, options: Options, progress=lambda m: None, overrides=(), fitted=None,
                   t_start: float | None = None) -> Validation:
    from .coupling.driver import build_coupled, settings_of
    from .metrics import curve_errors, read_measured_csv
    from .scene import with_values

    t_all = time.perf_counter() if t_start is None else t_start
    if scene.wall.model != "elastic":
        raise InputError("validate: the protocol needs an elastic wall (wall.model = 'elastic')")
    for P in options.measured:
        if P not in options.p_exts:
            raise InputError(f"--measured {P:g}=...: P_ext = {P:g} Pa is not among the validated P_ext "
                             f"({', '.join(f'{p:g}' for p in options.p_exts)})")
    measured = {P: read_measured_csv(path) for P, path in options.measured.items()}
    for P, m in measured.items():
        if abs(m.Pe[0]) > 1e-9:
            raise InputError(f"measured curve '{options.measured[P]}': the first row must be at Pe = 0 "
                             f"(eq. 3 normalizes A_c by its value at Pe = 0); got Pe = {m.Pe[0]:g} Pa")
    st = scene.loading.steps
    base = settings_of(scene)
    t0 = time.perf_counter()
    template, slices = build_coupled(scene)
    t_build = time.perf_counter() - t0
    progress(f"built {scene.geometry.slices}-slice problem ({scene.wall.element} wall, {scene.flow.nx} x "
             f"{scene.flow.ny} flow grid) in {t_build:.2f} s")
    curves: dict = {}
    crosschecks: list = []
    t10 = None
    template10 = None
    for P in options.p_exts:
        for Pe_max in options.pe_maxs:
            curves[(P, f"st{st}_{Pe_max:g}")] = _solve(
                template, slices, _steps(scene, P, _ramp(Pe_max, st)), base,
                f"{base.method} st = {st} to Pe_max = {Pe_max:g}", scene, P, progress)
        m = measured.get(P)
        top = max(max(options.pe_maxs), float(m.Pe[-1]) if m is not None else 0.0)
        out_scene = measured_outlet_scene(scene, m) if m is not None else None
        fine = _solve(template, slices, _steps(scene, P, _fine(top, options.fine_step), out_scene), base,
                      f"{base.method} fine ramp ({options.fine_step:g} Pa steps)", scene, P, progress)
        curves[(P, "fine")] = fine
        if P in options.crosscheck_p_exts:
            ramp = _ramp(PE_MAX_ROW_A, st)
            snes = replace(settings_of(scene, options.petsc_args), method=options.snes_method)
            ref = _solve(template, slices, _steps(scene, P, ramp), snes,
                         f"{options.snes_method} (SNES) st = {st}", scene, P, progress)
            curves[(P, options.snes_method)] = ref
            seg = curves.get((P, f"st{st}_{PE_MAX_ROW_A:g}"))
            if seg is not None:
                crosschecks.append(_cross(f"{base.method} st = {st}, it = {scene.coupling.iterations} vs "
                                          f"{options.snes_method} (cv = {scene.coupling.cv:g} m)", P, ref, seg))
            n_a, n_b = options.slice_counts
            if scene.geometry.slices == n_a:
                if template10 is None:
                    t1 = time.perf_counter()
                    sc10 = with_values(scene, geometry={"slices": n_b})
                    template10, slices10 = build_coupled(sc10)
                    t10 = time.perf_counter() - t1
                    progress(f"built the {n_b}-slice problem in {t10:.2f} s")
                c10 = _solve(template10, slices10, _steps(scene, P, ramp), base,
                             f"{base.method} st = {st}, {n_b} slices", scene, P, progress)
                curves[(P, f"slices{n_b}")] = c10
                if seg is not None:
                    crosschecks.append(_cross(f"{n_a} vs {n_b} slices ({base.method} st = {st})", P, c10, seg))
            # the st-point ramps against the fine ramp: path and load-step independence
            for Pe_max in options.pe_maxs:
                c = curves[(P, f"st{st}_{Pe_max:g}")]
                if out_scene is None and c.Pe.size >= 3:
                    crosschecks.append(_cross(f"st = {st} ramp to {Pe_max:g} Pa vs fine ramp", P, c, fine,
                                              normalizer_P=Pe_max))
    measured_errors = {}
    for P, m in measured.items():
        fine = curves[(P, "fine")]
        measured_errors[P] = {"file": str(options.measured[P]),
                              "P": curve_errors(m.Pe, m.P_c0, fine.Pe, fine.P_c0, float(m.Pe[-1])),
                              "A": curve_errors(m.Pe, m.A_c, fine.Pe, fine.A_c, float(m.A_c[0])),
                              "outlet": "measured P_c16" if "P_c16" in m.extra else "scene outlet law",
                              "P_c0_at_Pe_max": float(np.interp(PE_MAX_ROW_A, m.Pe, m.P_c0))
                              if m.Pe[-1] >= PE_MAX_ROW_A else float("nan"),
                              "dA_max": float(m.A_c[0] - m.A_c.min())}
    sims = [c for (P, lab), c in curves.items() if lab == f"st{st}_{PE_MAX_ROW_A:g}"]
    timings = {"t_start": t_all, "simulations_s": time.perf_counter() - t_all, "build_s": t_build,
               "build_10_slices_s": t10,
               "simulations": len(curves),
               "one_simulation_ramp_s": [c.wall_time_s for c in sims],
               "one_simulation_marches": [c.fluid_marches for c in sims],
               "one_simulation_steps": st, "cpu": platform.processor() or platform.machine(),
               "cores": os.cpu_count()}
    return Validation(scene, options, list(overrides), fitted or {}, curves, crosschecks, measured_errors, timings)


def _cross(label: str, P_ext: float, ref: Curve, other: Curve, normalizer_P: float = PE_MAX_ROW_A) -> dict:
    """eps2, eps_max, R^2 of ``other`` against ``ref`` (ref in the role of the measured curve)."""
    from .metrics import curve_errors

    eA = curve_errors(ref.Pe, ref.A_c, other.Pe, other.A_c, float(ref.A_c[0]))
    eP = curve_errors(ref.Pe, ref.P_c0, other.Pe, other.P_c0, normalizer_P)
    return {"check": label, "P_ext": P_ext, "reference": ref.label, "compared": other.label,
            "eps2_A": eA.eps2, "epsmax_A": eA.eps_max, "R2_A": eA.r2,
            "eps2_P": eP.eps2, "epsmax_P": eP.eps_max, "R2_P": eP.r2,
            "time_ref_s": ref.wall_time_s, "time_s": other.wall_time_s,
            "marches_ref": ref.fluid_marches, "marches": other.fluid_marches}


# ---- the table ---------------------------------------------------------------------------------
def read_paper_table(path: Path = PAPER_TABLE) -> dict:
    import csv

    if not Path(path).is_file():
        raise InputError(f"paper table '{path}': no such file (it holds Table 1 of the paper)")
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    out = {}
    for row in csv.DictReader(lines):
        out[row["quantity"]] = {P: float(row[f"P_ext_{P:g}"]) for P in P_EXTS} | {"mean": float(row["mean"])}
    return out


def _rel(ours, paper):
    return 100.0 * (ours - paper) / paper if (ours is not None and np.isfinite(ours) and paper) else None


def table_rows(v: Validation, paper: dict) -> list[dict]:
    """Rows of the Table 1 reproduction: each {section, quantity, unit, source, values{P_ext|mean}}."""
    st = v.scene.loading.steps
    ours = {P: v.curves[(P, f"st{st}_{PE_MAX_ROW_A:g}")] for P in v.options.p_exts
            if (P, f"st{st}_{PE_MAX_ROW_A:g}") in v.curves}
    fine = {P: v.curves[(P, "fine")] for P in v.options.p_exts}
    clos = {P: c.closure() for P, c in fine.items()}
    clos8 = {P: c.closure() for P, c in ours.items()}
    rows: list[dict] = []

    def add(section, quantity, unit, source, values, mean="auto", fmt="{:.1f}"):
        vals = dict(values)
        if mean == "auto":
            xs = [vals[P] for P in P_EXTS if vals.get(P) is not None and np.isfinite(vals[P])]
            vals["mean"] = float(np.mean(xs)) if xs else None
            if xs and len(xs) < len(P_EXTS):
                source += f" (mean over the {len(xs)} P_ext run)"
        else:
            vals["mean"] = mean
        rows.append({"section": section, "quantity": quantity, "unit": unit, "source": source,
                     "values": vals, "fmt": fmt})
        return vals

    def paper_row(section, key, quantity, unit, source, fmt):
        vals = {P: paper[key][P] for P in P_EXTS}
        return add(section, quantity, unit, source, vals, mean=paper[key]["mean"], fmt=fmt)

    def rel_row(section, quantity, a: dict, b: dict):
        vals = {P: _rel(a.get(P), b.get(P)) for P in P_EXTS}
        both = [P for P in P_EXTS if vals[P] is not None]
        mean = (_rel(a.get("mean"), b.get("mean")) if len(both) == len(P_EXTS) else
                _rel(float(np.mean([a[P] for P in both])), float(np.mean([b[P] for P in both]))) if both else None)
        return add(section, quantity, "%", "relative difference of the means" if len(both) == len(P_EXTS) else
                   f"relative difference (mean: over the {len(both)} P_ext run)", vals, mean=mean, fmt="{:+.0f}")

    A = "(a) P_c^0"
    exp = paper_row(A, "P_c0_exp_at_Pe_max", f"P_c,exp^0(Pe_max)", "Pa", "paper, measured", "{:.0f}")
    num = paper_row(A, "P_c0_num_at_Pe_max", f"P_c,num^0(Pe_max)", "Pa", "paper, simulated", "{:.0f}")
    me = add(A, f"P_c^0(Pe_max = {PE_MAX_ROW_A:g} Pa)", "Pa", f"this code ({v.scene.coupling.method} st = {st})",
             {P: float(c.P_c0[-1]) for P, c in ours.items()}, fmt="{:.0f}")
    rel_row(A, "this code vs paper measured", me, exp)
    rel_row(A, "this code vs paper simulated", me, num)
    add(A, "P_c^0(Pe = 600 Pa), if Pe_max were 600 Pa", "Pa", "this code (fine ramp; sensitivity to the assumed "
        "Pe_max)", {P: c.at("P_c0", 600.0) for P, c in fine.items()}, fmt="{:.0f}")
    paper_row(A, "sigma_exp_P", "sigma_exp(P)", "Pa", "paper, measured", "{:.1f}")
    _metric_rows(add, paper_row, A, "P", v, paper)

    B = "(b) A_c"
    pdA = paper_row(B, "dA_c_max", "Delta A_c^max", "mm^2", "paper (measured, see note)", "{:.2f}")
    mdA = add(B, "Delta A_c^max", "mm^2", f"this code (fine ramp, {v.options.fine_step:g} Pa steps)",
              {P: c["dA_max"] * 1e6 for P, c in clos.items()}, fmt="{:.2f}")
    rel_row(B, "this code vs paper", mdA, pdA)
    add(B, "Delta A_c^max", "mm^2", f"this code (st = {st} ramp to {PE_MAX_ROW_A:g} Pa)",
        {P: c["dA_max"] * 1e6 for P, c in clos8.items()}, fmt="{:.2f}")
    add(B, "A_c(Pe = 0)", "mm^2", "this code", {P: c["A_c0"] * 1e6 for P, c in clos.items()}, fmt="{:.2f}")
    add(B, "A_c(Pe = 0) implied: Delta A_c^max / 0.18", "mm^2",
        "derived from the paper's printed numbers (not printed itself)",
        {P: paper["dA_c_max"][P] / PAPER_CLOSURE_RATIO for P in P_EXTS},
        mean=paper["dA_c_max"]["mean"] / PAPER_CLOSURE_RATIO, fmt="{:.1f}")
    ratio = add(B, "closure ratio Delta A_c^max / A_c(0)", "%", "this code (fine ramp)",
                {P: 100 * c["closure_ratio"] for P, c in clos.items()}, fmt="{:.1f}")
    add(B, "closure ratio", "%", "paper text: about 18 % for all P_ext", {P: 18.0 for P in P_EXTS}, mean=18.0,
        fmt="{:.0f}")
    rel_row(B, "this code vs paper", ratio, {P: 18.0 for P in P_EXTS} | {"mean": 18.0})
    add(B, "Pe of maximal closure", "Pa", f"this code (fine ramp, +/- {v.options.fine_step / 2:g} Pa)",
        {P: c["Pe_at_max_closure"] for P, c in clos.items()}, fmt="{:.0f}")
    add(B, "Pe of maximal closure", "Pa", "paper text: about 400 Pa for all P_ext", {P: 400.0 for P in P_EXTS},
        mean=400.0, fmt="{:.0f}")
    add(B, "reopening A_c(700 Pa) - A_c,min", "mm^2", "this code (fine ramp); paper: reopens for 400-700 Pa, "
        "no number", {P: (c["reopening_700"] * 1e6 if "reopening_700" in c else None) for P, c in clos.items()},
        fmt="{:.2f}")
    paper_row(B, "sigma_exp_A", "sigma_exp(A)", "mm^2", "paper, measured", "{:.2f}")
    _metric_rows(add, paper_row, B, "A", v, paper)

    C = "(c) flow"
    for Pe, Re_p in PAPER_RE.items():
        re = add(C, f"Re = Q / (W nu) at Pe = {Pe:g} Pa", "-", "this code (fine ramp)",
                 {P: c.at("Q", Pe) / (v.scene.geometry.duct_width * v.scene.flow.nu_air) for P, c in fine.items()},
                 fmt="{:.0f}")
        pr = add(C, f"Re at Pe = {Pe:g} Pa", "-", "paper text (P_ext not stated)", {P: Re_p for P in P_EXTS},
                 mean=Re_p, fmt="{:.0f}")
        rel_row(C, "this code vs paper", re, pr)
    add(C, "Q at Pe = 200 Pa", "l/min", "this code (fine ramp); paper: 'of the order of 10 l/min'",
        {P: c.at("Q", 200.0) * 6e4 for P, c in fine.items()}, fmt="{:.1f}")
    add(C, f"Q at Pe = {PE_MAX_ROW_A:g} Pa", "l/min", "this code (fine ramp)",
        {P: c.at("Q", PE_MAX_ROW_A) * 6e4 for P, c in fine.items()}, fmt="{:.1f}")
    return rows


def _metric_rows(add, paper_row, section, q, v: Validation, paper):
    label = {"eps2": "eps2", "epsmax": "eps_max", "R2": "R^2"}
    for key, unit, fmt in (("eps2", "%", "{:.1f}"), ("epsmax", "%", "{:.1f}"), ("R2", "-", "{:.2f}")):
        paper_row(section, f"{key}_{q}", f"{label[key]}({q})", unit, "paper, simulated vs measured", fmt)
        if v.measured_errors:
            scale = 100.0 if unit == "%" else 1.0
            attr = {"eps2": "eps2", "epsmax": "eps_max", "R2": "r2"}[key]
            vals = {P: getattr(e[q], attr) * scale for P, e in v.measured_errors.items()}
            add(section, f"{label[key]}({q})", unit, "this code vs the user-supplied measured curves "
                f"({', '.join(Path(e['file']).name for e in v.measured_errors.values())})", vals, fmt=fmt)
        else:
            add(section, f"{label[key]}({q})", unit, "this code: n/a, needs the measured curves (not published; "
                "supply them with --measured)", {}, mean=None, fmt=fmt)


def _cell(value, fmt) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return fmt.format(value)


TABLE_HEADER = ["quantity", "unit", "source"] + [f"P_ext = {P:g}" for P in P_EXTS] + ["mean"]


def table_markdown(rows: list[dict]) -> str:
    out, section = [], None
    for r in rows:
        if r["section"] != section:
            section = r["section"]
            out += ["", f"**Table 1 {section}**" if section.startswith("(a)") or section.startswith("(b)")
                    else f"**{section} (text of the paper)**", "",
                    "| " + " | ".join(TABLE_HEADER) + " |", "|" + "---|" * len(TABLE_HEADER)]
        cells = [r["quantity"], r["unit"], r["source"]] + [_cell(r["values"].get(P), r["fmt"]) for P in P_EXTS] + \
            [_cell(r["values"].get("mean"), r["fmt"])]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out).lstrip() + "\n"


def table_csv_rows(rows: list[dict]) -> list[list]:
    return [[r["section"], r["quantity"], r["unit"], r["source"]] +
            ["" if r["values"].get(k) is None else f"{r['values'][k]:.6g}" for k in (*P_EXTS, "mean")]
            for r in rows]


CROSS_HEADER = ["check", "P_ext (Pa)", "eps2(A) (%)", "eps_max(A) (%)", "R^2_A", "eps2(P) (%)",
                "eps_max(P) (%)", "R^2_P", "wall time ref / compared (s)", "fluid marches ref / compared"]


def cross_rows(v: Validation) -> list[list]:
    return [[c["check"], f"{c['P_ext']:g}", f"{100 * c['eps2_A']:.3f}", f"{100 * c['epsmax_A']:.3f}",
             f"{c['R2_A']:.5f}", f"{100 * c['eps2_P']:.3f}", f"{100 * c['epsmax_P']:.3f}", f"{c['R2_P']:.5f}",
             f"{c['time_ref_s']:.2f} / {c['time_s']:.2f}", f"{c['marches_ref']} / {c['marches']}"]
            for c in v.crosschecks]


def cross_summary_rows(v: Validation) -> list[list]:
    """The method and slice checks row by row; the load-path checks (st ramps vs fine) as their worst case."""
    main = [r for c, r in zip(v.crosschecks, cross_rows(v)) if "vs fine ramp" not in c["check"]]
    path = [c for c in v.crosschecks if "vs fine ramp" in c["check"]]
    if path:
        worst = lambda k: max(c[k] for c in path)  # noqa: E731
        main.append([f"st = {v.scene.loading.steps} ramps to each Pe_max vs the fine ramp (worst of {len(path)})",
                     "all", f"{100 * worst('eps2_A'):.3f}", f"{100 * worst('epsmax_A'):.3f}",
                     f"{min(c['R2_A'] for c in path):.5f}", f"{100 * worst('eps2_P'):.3f}",
                     f"{100 * worst('epsmax_P'):.3f}", f"{min(c['R2_P'] for c in path):.5f}", "", ""])
    return main


def _md(header, rows) -> str:
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] +
                     ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]) + "\n"


# ---- plots -------------------------------------------------------------------------------------
def plot_curves(v: Validation, paper: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = v.scene.loading.steps
    Ps = v.options.p_exts
    fig, axes = plt.subplots(2, len(Ps), figsize=(3.3 * len(Ps), 6.4), squeeze=False)
    for j, P in enumerate(Ps):
        fine = v.curves[(P, "fine")]
        ax_p, ax_a = axes[0, j], axes[1, j]
        ax_p.plot(fine.Pe, fine.P_c0, "-k", lw=1.2, label=f"P_c^0, fine ramp")
        ax_p.plot(fine.Pe, fine.P_c16, ":", color="0.5", label="P_c^16 = Ps (outlet law)")
        ax_a.plot(fine.Pe, fine.A_c * 1e6, "-k", lw=1.2, label="A_c, fine ramp")
        for Pe_max, mk in zip(v.options.pe_maxs, "v^so"):
            c = v.curves.get((P, f"st{st}_{Pe_max:g}"))
            if c is not None:
                ax_p.plot(c.Pe, c.P_c0, mk, ms=4, mfc="none", color="C0", label=f"st = {st} to {Pe_max:g}")
                ax_a.plot(c.Pe, c.A_c * 1e6, mk, ms=4, mfc="none", color="C0")
        if P in P_EXTS:
            ax_p.plot([PE_MAX_ROW_A], [paper["P_c0_exp_at_Pe_max"][P]], "r*", ms=10,
                      label="paper: measured P_c^0(Pe_max)")
            ax_p.plot([PE_MAX_ROW_A], [paper["P_c0_num_at_Pe_max"][P]], "bx", ms=9, mew=2,
                      label="paper: simulated P_c^0(Pe_max)")
            A0 = fine.A_c[0] * 1e6
            ax_a.errorbar([PAPER_PE_MAX_CLOSURE], [A0 - paper["dA_c_max"][P]], xerr=[[0], [0]],
                          fmt="r*", ms=10, label="A_c(0) - paper Delta A_c^max, at Pe ~ 400")
            ax_a.plot([PAPER_PE_MAX_CLOSURE], [A0 * (1 - PAPER_CLOSURE_RATIO)], "m^", ms=7,
                      label="A_c(0) x (1 - 18 %), at Pe ~ 400")
        ax_p.set_title(f"P_ext = {P:g} Pa")
        ax_a.set_xlabel("Pe (Pa)")
        for ax in (ax_p, ax_a):
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("P_c^0 (Pa)")
    axes[1, 0].set_ylabel("A_c (mm$^2$)")
    axes[0, 0].legend(fontsize=6, loc="upper left")
    axes[1, 0].legend(fontsize=6, loc="upper right")
    fig.suptitle("This code (lines, symbols) and the paper's printed numbers (stars; A_c markers use this "
                 "code's A_c(0)). The measured curves are not published.", fontsize=9)
    fig.tight_layout()
    out = atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return out


def plot_closure(v: Validation, paper: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Ps = np.array(v.options.p_exts)
    clos = [v.curves[(P, "fine")].closure() for P in Ps]
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(12, 3.6))
    a1.plot(Ps, [c["dA_max"] * 1e6 for c in clos], "ok-", label="this code")
    a1.plot(P_EXTS, [paper["dA_c_max"][P] for P in P_EXTS], "r*--", ms=9, label="paper, Table 1b")
    a1.set_ylabel("Delta A_c^max (mm$^2$)")
    a2.plot(Ps, [100 * c["closure_ratio"] for c in clos], "ok-", label="this code")
    a2.axhline(18, color="r", ls="--", label="paper: about 18 %")
    a2.set_ylabel("closure ratio (%)")
    a3.plot(Ps, [c["Pe_at_max_closure"] for c in clos], "ok-", label="this code")
    a3.axhline(400, color="r", ls="--", label="paper: about 400 Pa")
    a3.set_ylabel("Pe of maximal closure (Pa)")
    a2.set_ylim(0, 25)
    a3.set_ylim(0, 800)
    for ax in (a1, a2, a3):
        ax.set_xlabel("P_ext (Pa)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return out


# ---- the report --------------------------------------------------------------------------------
def performance_text(v: Validation) -> str:
    t = v.timings
    ramps, marches = t["one_simulation_ramp_s"], t["one_simulation_marches"]
    if not ramps:
        return "No st = 8 simulation to Pe_max = 800 Pa was run.\n"
    one = t["build_s"] + float(np.mean(ramps))
    total = t.get("total_s", t["simulations_s"])
    return (f"Whole validation: {total:.1f} s wall time from the start of the command to the last table and "
            f"plot ({t['simulations']} simulations in {t['simulations_s']:.1f} s; {t['cores']} cores shared "
            f"with other work; Python start-up and imports add about a second). One simulation "
            f"(one P_ext, st = {t['one_simulation_steps']} load steps to 800 Pa, the paper's scheme): "
            f"{float(np.mean(ramps)):.2f} s for the ramp (min {min(ramps):.2f}, max {max(ramps):.2f} s) plus "
            f"{t['build_s']:.2f} s to build the models once (FE factorization, grids), i.e. about {one:.1f} s "
            f"end to end, with {float(np.mean(marches)):.0f} fluid marches (single-slice RNSP solves) per "
            f"simulation; the paper: about {PAPER_MINUTES:g} min per simulation on a 2 GHz Pentium 4 "
            f"(a ratio of about {PAPER_MINUTES * 60 / one:.0f}, machines differing).\n")


def write_outputs(v: Validation, out_dir: Path, paper: dict, docs_path: Path | None, progress=lambda m: None):
    out_dir = Path(out_dir)
    rows = table_rows(v, paper)
    written = [atomic_write_text(out_dir / "table1.md", table_markdown(rows)),
               atomic_write_csv(out_dir / "table1.csv", ["section", "quantity", "unit", "source"] +
                                [f"P_ext_{P:g}" for P in P_EXTS] + ["mean"], table_csv_rows(rows)),
               atomic_write_text(out_dir / "crosschecks.md", _md(CROSS_HEADER, cross_rows(v))),
               atomic_write_csv(out_dir / "crosschecks.csv", CROSS_HEADER, cross_rows(v)),
               plot_curves(v, paper, out_dir / "curves.png"),
               plot_closure(v, paper, out_dir / "closure.png")]
    v.timings["total_s"] = time.perf_counter() - v.timings["t_start"]
    data = {"scene": v.scene.name, "overrides": v.overrides, "fitted": v.fitted,
            "options": {"p_exts": v.options.p_exts, "pe_maxs": v.options.pe_maxs, "fine_step": v.options.fine_step,
                        "snes_method": v.options.snes_method, "quick": v.options.quick,
                        "measured": {f"{k:g}": str(p) for k, p in v.options.measured.items()}},
            "curves": [c.as_dict() for c in v.curves.values()],
            "closure": {f"{P:g}": v.curves[(P, "fine")].closure() for P in v.options.p_exts},
            "crosschecks": v.crosschecks,
            "measured_errors": {f"{P:g}": {"file": e["file"], "outlet": e["outlet"],
                                           "P": vars(e["P"]), "A": vars(e["A"])}
                                for P, e in v.measured_errors.items()},
            "timings": v.timings}
    data["timings"] = {k: x for k, x in v.timings.items() if k != "t_start"}
    written.append(atomic_write_json(out_dir / "validation.json", _finite(data)))
    if docs_path is not None:
        written.append(atomic_write_text(docs_path, report_markdown(v, rows, out_dir, Path(docs_path))))
    for p in written:
        progress(f"wrote {p}")
    return rows, written


def _finite(obj):
    if isinstance(obj, dict):
        return {str(k): _finite(x) for k, x in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(x) for x in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj


def _row(rows, quantity, source_start):
    for r in rows:
        if r["quantity"] == quantity and r["source"].startswith(source_start):
            return r["values"]
    return {}


def summary_text(v: Validation, rows: list[dict]) -> str:
    """The findings in a few sentences, from the table's own numbers."""
    st = v.scene.loading.steps
    f = lambda x, fmt="{:.0f}": "-" if x is None else fmt.format(x)  # noqa: E731
    me = _row(rows, f"P_c^0(Pe_max = {PE_MAX_ROW_A:g} Pa)", "this code")
    r_exp = _row(rows, "this code vs paper measured", "relative")
    r_num = _row(rows, "this code vs paper simulated", "relative")
    dA = _row(rows, "Delta A_c^max", "this code (fine")
    dA_rel = [r for r in rows if r["section"].startswith("(b)") and r["quantity"] == "this code vs paper"][0]["values"]
    ratio = _row(rows, "closure ratio Delta A_c^max / A_c(0)", "this code")
    pe = _row(rows, "Pe of maximal closure", "this code")
    reo = _row(rows, "reopening A_c(700 Pa) - A_c,min", "this code")
    re = _row(rows, "Re = Q / (W nu) at Pe = 200 Pa", "this code")
    q = _row(rows, "Q at Pe = 200 Pa", "this code")
    ratios = [x / PAPER_RE[Pe] for Pe in PAPER_RE for x in
              _row(rows, f"Re = Q / (W nu) at Pe = {Pe:g} Pa", "this code").values() if x is not None]
    re_lo, re_hi = (min(ratios), max(ratios)) if ratios else (float("nan"), float("nan"))
    seg = [c for c in v.crosschecks if c["check"].startswith(v.scene.coupling.method)]
    sl = [c for c in v.crosschecks if "slices" in c["check"]]
    Ps = ", ".join(f"{p:g}" for p in v.options.p_exts)
    lines = [
        f"- P_c^0 at Pe_max = 800 Pa (assumed): {f(me.get('mean'))} Pa on average over P_ext = {Ps} Pa, against "
        f"560 Pa measured ({f(r_exp.get('mean'), '{:+.0f}')} %) and 377 Pa simulated by the paper "
        f"({f(r_num.get('mean'), '{:+.0f}')} %); the paper's own simulation is 33 % below its measurement "
        "(it blames an underestimated streamwise wall displacement)." + (
            " This code's P_c^0(Pe_max) rises with P_ext, as the paper's simulated row does."
            if len(vals := [me[p] for p in v.options.p_exts if me.get(p) is not None]) > 1
            and np.all(np.diff(vals) > 0) else ""),
        f"- Maximal closure Delta A_c^max: {f(dA.get('mean'), '{:.2f}')} mm^2 on average against the paper's "
        f"4.95 mm^2 ({f(dA_rel.get('mean'), '{:+.0f}')} %); it decreases with P_ext as in the paper. The closure "
        f"ratio is {f(ratio.get('mean'), '{:.1f}')} % against about 18 %: this code closes the duct about a third "
        "less than the paper reports.",
        f"- Pe of maximal closure: {', '.join(f(pe.get(p)) for p in v.options.p_exts)} Pa (paper: about 400 Pa for "
        f"all P_ext), and the duct reopens above it (A_c(700) - A_c,min = "
        f"{', '.join(f(None if reo.get(p) is None else reo.get(p), '{:.2f}') for p in v.options.p_exts)} mm^2), as "
        "in the paper; both follow from the assumed outlet law (see the assumptions).",
        f"- Flux: Q(Pe = 200 Pa) = {f(q.get('mean'), '{:.1f}')} l/min on average, Re = Q / (W nu) = "
        f"{f(re.get('mean'))} against the paper's Re of about 1000 at Pe = 200 Pa and its flow rates 'of the order "
        f"of 10 l/min': this code's Re is {re_lo:.1f} to {re_hi:.1f} times the paper's over Pe = 200, 400, 700 Pa "
        "and the P_ext run (or the paper's Re uses other scales than Q / W and nu = 1.5e-5 m^2/s).",
    ]
    if seg:
        lines.append(f"- Cross-checks: the paper's segregated st = {st}, it = {v.scene.coupling.iterations} scheme "
                     f"against a converged {v.options.snes_method} solve differs by at most "
                     f"{100 * max(c['epsmax_A'] for c in seg):.2f} % of A_c(0) and "
                     f"{100 * max(c['epsmax_P'] for c in seg):.2f} % of Pe_max in P_c^0 (eps_max)"
                     + (f"; 5 against 10 slices by at most {100 * max(c['epsmax_A'] for c in sl):.2f} % of A_c(0) "
                        f"and {100 * max(c['epsmax_P'] for c in sl):.2f} % of Pe_max (the paper: no significant "
                        "difference)" if sl else "") + ".")
    lines.append(f"- {performance_text(v).strip()}")
    return "\n".join(lines) + "\n"


def report_markdown(v: Validation, rows: list[dict], out_dir: Path, docs_path: Path) -> str:
    rel = Path(os.path.relpath(Path(out_dir).resolve(), Path(docs_path).resolve().parent))
    st = v.scene.loading.steps
    fitted = (f"Fitted values applied (from `{v.fitted.get('_path', 'validation/fitted.toml')}`, written by "
              f"`{v.fitted.get('script', 'a validation/fit_*.py script')}`, fitted on: {v.fitted.get('data', '?')}): "
              + ", ".join(f"`{o}`" for o in v.overrides)
              + f". {v.fitted.get('description', '')} These values are fitted, not predicted; the other numbers are "
              "predictions.") if v.fitted else (
        "**Nothing was fitted by this code.** Every number of this code below is a prediction from the scene's "
        "values; E = 1.68 MPa is the paper's own value (the authors calibrated it on their measured A_c at "
        "Pe = 0, which they do not print). The assumed duct width W = 18 mm was chosen in DESIGN.md 1 from "
        "Table 1b and the 18 % of the text (A_c(0) = Delta A_c^max / 0.18, then a slope and intercept "
        "argument), so A_c(Pe = 0) is not an independent check of the paper: it agrees with the implied "
        "values partly by construction. Delta A_c^max, the Pe of maximal closure, the reopening, P_c^0 and "
        "the flux are not tuned.")
    ov = ", ".join(f"`{o}`" for o in v.overrides) or "none"
    grid_note = ("the default 100 x 140 is within 0.26 % on P_c^0 and 0.05 % on the flux of the paper's grid over "
                 "Pe = 25-800 Pa, [rnsp.md](rnsp.md)" if (v.scene.flow.nx, v.scene.flow.ny) == (100, 140) else
                 "not the default 100 x 140 grid whose accuracy [rnsp.md](rnsp.md) measures: a coarser run")
    return f"""# Validation: the paper's Table 1, the closure curve and the cross-checks

Generated by `monolithic-fsi validate` (module `monolithic_fsi/validate.py`; the same as
`python validation/table1.py`). Do not edit by hand: rerun the command. Scene: the built-in
`{v.scene.name}` scene, overrides: {ov}. Flow grid {v.scene.flow.nx} x {v.scene.flow.ny}, {v.scene.geometry.slices}
slices, {v.scene.wall.element} wall, coupling `{v.scene.coupling.method}` st = {st}, it = {v.scene.coupling.iterations},
cv = {v.scene.coupling.cv:g} m.

## In brief

{summary_text(v, rows)}
## What is compared, and with what

The paper's measured curves P_c^0,exp(Pe), A_c^exp(Pe), P_c^16,exp(Pe) are **not published**
(its figures are missing from the source, and they would only be digitizable from the figures
anyway). Nothing here invents or digitizes them. This code's numbers are put beside the numbers
the paper **prints**: Table 1 (copied in `validation/paper_table1.csv` with its source) and the
text (the closure of about 18 % reached near Pe = 400 Pa for every P_ext, the reopening for
400 < Pe < 700 Pa, the Reynolds numbers of the Pe intervals, the flow rate of the order of
10 l/min). The error rows of Table 1 (eps2, eps_max, R^2, sigma_exp) compare the paper's
simulation with its measurements: this code cannot reproduce them without the measured curves,
and prints "n/a" beside them. A user who has measured curves passes them with
`--measured P_EXT=FILE` (CSV: header `Pe,P_c0,A_c`, SI units, optional `P_c16` used as the
outlet pressure as the paper does, `#` comments; see `metrics.read_measured_csv`); the metrics
of eq. 3, eq. 4 and R^2 are then computed and fill those rows.

{fitted}

Protocol: for each P_ext in {{{', '.join(f'{p:g}' for p in v.options.p_exts)}}} Pa, Pe is ramped from 0 to each
Pe_max in {{{', '.join(f'{p:g}' for p in v.options.pe_maxs)}}} Pa in st = {st} load steps (the paper's scheme) with the
scene's outlet law Ps(Pe); a finer ramp of the same scheme, {v.options.fine_step:g} Pa steps from 0 to 800 Pa, gives
Delta A_c^max, the Pe of maximal closure (to +/- {v.options.fine_step / 2:g} Pa), the closure ratio and the
curves of the plots. P_c^0(Pe_max) is the last step of the st = {st} ramp to 800 Pa.

## The table

{table_markdown(rows)}
Notes. Relative differences are (this code - paper) / paper. "Mean" is the mean over the five P_ext
(for the paper: its printed mean). Table 1b does not say whether Delta A_c^max is measured or
simulated; it is read as measured (it sits above sigma_exp(A) in a table of measurements against
predictions). Re is computed as Q / (W nu), i.e. U_0 h_0 / nu with U_0 the mean speed over the
gap h_0 (the paper's definition, Re = U_0 h_0 / nu, with h_0 "the transversal dimension of the
duct"); if the paper's h_0 or U_0 differ (e.g. a half-height), the Re rows change by that factor.

## Plots

![P_c^0 and A_c against Pe for each P_ext]({rel / 'curves.png'})

*P_c^0(Pe) (top) and A_c(Pe) (bottom) for each P_ext: the fine ramp (line), the st = {st} ramps to each
Pe_max (open symbols), the paper's printed P_c^0 at Pe_max (assumed 800 Pa: red star measured,
blue cross simulated), and for A_c two markers built from this code's A_c(0) and the paper's
printed numbers at Pe = 400 Pa: A_c(0) - Delta A_c^max (Table 1b) and A_c(0) x (1 - 18 %).*

![closure against P_ext]({rel / 'closure.png'})

## Cross-checks (simulation against simulation)

The metrics of the paper (eq. 3 normalized by A_c(0) of the reference and by Pe_max; eq. 4; R^2 =
1 - var(residuals) / var(reference)) between two simulations of this code, the first named in
"reference" playing the role of the measurements. R^2 is close to 1 and the errors small when the
two agree; for the short ramps (Pe_max = 200 Pa) R^2 is sensitive because the reference varies little.

{_md(CROSS_HEADER, cross_summary_rows(v))}
Every pair, each load-path check separately: [crosschecks.md]({rel / 'crosschecks.md'}).

The segregated scheme (the paper's: it = 6 iterations per load step, accepted whether or not
max |delta d| < cv) against a converged SNES solve ({v.options.snes_method}, max |R| < cv) measures what the
iteration cap costs; 5 against 10 slices checks the paper's claim that 10 slices make no
significant difference; the st = {st} ramps against the fine ramp check that the quasi-static
solution does not depend on the load path or step (it should not, apart from the iteration cap).

## Performance

{performance_text(v)}
## Every assumption the numbers rest on

- Pe_max of Table 1 (a) is not stated: assumed 800 Pa (the largest ramp; DESIGN.md 5). The row
  "P_c^0(Pe = 600 Pa)" shows how much the comparison moves if it were 600 Pa.
- The outlet pressure Ps(Pe): the paper imposes the measured P_c^16, whose curve is not
  published; the scene's law is 0 Pa up to Pe = 400 Pa, then linear to 180 Pa at Pe = 800 Pa,
  from the text alone ("up to about 180 Pa, after Pe = 400 Pa"). The Pe of maximal closure and the
  reopening follow this law: in this model A_c decreases while Ps = 0 and increases once Ps
  rises, so "maximal closure near 400 Pa" is largely set by the kink of the assumed law at
  400 Pa (as the paper itself explains the reopening by the rise of P_c^16); it is no
  independent confirmation.
- Duct width W = 18 mm, window half-lengths a = 12 mm, b = 9 mm, inlet at x = -15 mm with a
  Poiseuille profile, standard air (rho = 1.2 kg/m^3, nu = 1.5e-5 m^2/s): assumed, see
  [assumptions.md](assumptions.md).
- The wall: Q2-Q1 mixed elements on the paper's 150-element layout instead of the paper's 8-node
  hexahedra, which lock through the 0.3 mm wall ([structure.md](structure.md)); E = 1.68 MPa and
  nu = 0.499 from the paper.
- The flow grid is {v.scene.flow.nx} x {v.scene.flow.ny} clustered, not the paper's 2000 x 1000 uniform
  ({grid_note}).
- A_c is the integral of the minimum gap h_c(z) over the duct width, measured by this code's wall
  model on lines across the duct; the paper's camera measured it from downstream.
- Quasi-static, as in the paper: the inertial plateau below Pe = 200 Pa and the oscillations
  above about 700 Pa are outside the model; the points beyond 700 Pa are shown but the paper has
  no measured A_c there.

## What is left

- The error rows (eps2, eps_max, R^2) against the measurements need the measured curves; the
  command takes them (`--measured`) but none are published.
- The closure deficit (Delta A_c^max about a third below the paper's): the assumed window
  half-lengths a, b and the duct width W are the candidates; a sensitivity study of
  Delta A_c^max to them (not part of this command) should come before any fit.
- The outlet law is the weakest assumption; the measured P_c^16(Pe) would replace it directly
  (a `P_c16` column in the measured CSV is used as the outlet pressure).
- A parameter fit (E or W on A_c(Pe = 0), as the authors did) would need the measured A_c(0),
  which is not printed; the implied values Delta A_c^max / 0.18 are a derived, approximate target.
"""


# ---- command line ------------------------------------------------------------------------------
def _floats(text: str, name: str) -> tuple:
    try:
        vals = tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise InputError(f"{name} {text!r}: expected comma-separated numbers") from None
    if not vals:
        raise InputError(f"{name} {text!r}: empty")
    return vals


def _measured(items: list[str]) -> dict:
    out = {}
    for it in items:
        if "=" not in it:
            raise InputError(f"--measured {it!r}: expected P_EXT=FILE, e.g. --measured 300=curve300.csv")
        k, path = it.split("=", 1)
        out[_floats(k, "--measured")[0]] = Path(path)
    return out


def options_from_args(args, petsc_args=()) -> Options:
    quick = bool(args.quick)
    p_exts = _floats(args.p_ext, "--p-ext") if args.p_ext else P_EXTS
    pe_maxs = _floats(args.pe_max, "--pe-max") if args.pe_max else ((PE_MAX_ROW_A,) if quick else PE_MAXS)
    for P in p_exts:
        if not 0 <= P <= 3000:
            raise InputError(f"--p-ext {P:g}: P_ext must be in [0, 3000] Pa")
    for Pe in pe_maxs:
        if not 0 < Pe <= 3000:
            raise InputError(f"--pe-max {Pe:g}: Pe_max must be in (0, 3000] Pa")
    step = args.fine_step if args.fine_step is not None else (50.0 if quick else 25.0)
    if not 0 < step <= 800:
        raise InputError(f"--fine-step {step:g}: must be in (0, 800] Pa")
    cross = p_exts if not quick else ((300.0,) if 300.0 in p_exts else p_exts[:1])
    from .coupling.driver import PETSC_METHODS

    if args.snes_method not in PETSC_METHODS:
        raise InputError(f"--snes-method {args.snes_method!r}: allowed: {', '.join(PETSC_METHODS)}")
    return Options(p_exts=tuple(p_exts), pe_maxs=tuple(pe_maxs), fine_step=step, snes_method=args.snes_method,
                   crosscheck_p_exts=tuple(cross), measured=_measured(args.measured), quick=quick,
                   petsc_args=tuple(petsc_args))


def cmd_validate(args, petsc_args=()) -> int:
    from .progress import Progress
    from .scene import load_scene

    progress = Progress(not args.quiet)
    fitted_overrides, fitted = ([], {}) if args.no_fitted else read_fitted(Path(args.fitted))
    overrides = fitted_overrides + list(args.overrides)
    scene = load_scene(args.scene, overrides)
    options = options_from_args(args, petsc_args)
    paper = read_paper_table(Path(args.paper_table))
    if args.docs:
        docs = Path(args.docs)
    elif options.quick or args.no_docs:
        docs = None
    else:
        docs = Path("docs") / "validation.md"
    progress(f"validate: P_ext {', '.join(f'{p:g}' for p in options.p_exts)} Pa; Pe_max "
             f"{', '.join(f'{p:g}' for p in options.pe_maxs)} Pa; fine ramp {options.fine_step:g} Pa"
             + (f"; fitted: {', '.join(fitted_overrides)}" if fitted_overrides else "; nothing fitted"))
    v = run_validation(scene, options, progress, overrides=overrides, fitted=fitted, t_start=progress.t0)
    rows, _ = write_outputs(v, Path(args.output_dir), paper, docs, progress)
    sys.stdout.write(table_markdown(rows))
    sys.stdout.write("\nCross-checks (all pairs: crosschecks.md)\n\n" + _md(CROSS_HEADER, cross_summary_rows(v)))
    sys.stdout.write("\n" + performance_text(v))
    return 0


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "validate", help="reproduce the paper's validation (Table 1, closure curve, cross-checks)",
        description="Run the paper's validation protocol (Chouly et al. 2009, 2.4): for each P_ext, Pe ramped "
                    "from 0 to each Pe_max; Table 1 (a) and (b) with the paper's measured and simulated values "
                    "and this code's side by side; cross-checks (segregated vs SNES, 5 vs 10 slices) with the "
                    "paper's metrics; plots; docs/validation.md. The paper's measured curves are not published: "
                    "only its printed numbers are compared, unless --measured curves are given.",
        epilog="Results: OUTPUT_DIR/table1.md, table1.csv, crosschecks.md/.csv, curves.png, closure.png, "
               "validation.json; the table on stdout, progress on stderr. Exit codes: 0 ok, 2 bad input, "
               "3 solver failure.")
    p.add_argument("scene", nargs="?", default=None, help="scene TOML file or built-in name (default: replica)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene value, e.g. --set flow.nx=60; repeatable (applied after fitted values)")
    p.add_argument("--output-dir", default="validation/out", help="directory of the results (default: %(default)s)")
    p.add_argument("--quick", action="store_true",
                   help="a quick look: Pe_max = 800 only, 50 Pa fine ramp, cross-checks at P_ext = 300 only, "
                        "docs not rewritten")
    p.add_argument("--p-ext", default="", help="comma-separated P_ext (Pa) (default: 100,200,300,500,700)")
    p.add_argument("--pe-max", default="", help="comma-separated Pe_max (Pa) (default: 200,400,600,800)")
    p.add_argument("--fine-step", type=float, default=None,
                   help="Pe step (Pa) of the fine ramp that locates the maximal closure (default: 25, quick: 50)")
    p.add_argument("--snes-method", default="anderson", help="SNES method of the cross-check (default: %(default)s)")
    p.add_argument("--measured", action="append", default=[], metavar="P_EXT=FILE",
                   help="a measured curve for one P_ext (CSV: Pe,P_c0,A_c[,P_c16] in Pa, Pa, m^2; first row at "
                        "Pe = 0); fills the eps2, eps_max, R^2 rows; repeatable")
    p.add_argument("--docs", default="", help="write the report here (default: docs/validation.md, relative to the "
                                              "working directory, for full runs; none for --quick)")
    p.add_argument("--no-docs", action="store_true", help="do not write docs/validation.md")
    p.add_argument("--fitted", default=str(FITTED), help="fitted scene overrides (TOML [overrides.SECTION] KEY = "
                                                         "VALUE) applied if the file exists (default: %(default)s)")
    p.add_argument("--no-fitted", action="store_true", help="ignore the fitted values")
    p.add_argument("--paper-table", default=str(PAPER_TABLE), help="the paper's Table 1 (default: %(default)s)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_validate)
    return p

