"""Scenes: one TOML file describes one case.

A scene has the sections ``geometry``, ``wall``, ``flow``, ``loading``, ``coupling`` and
``output``. Each section is a frozen dataclass whose fields carry their unit, allowed range, a
one-line description and the source of the default (``paper``, ``assumed: ...``) in the field
metadata; that metadata is the single place from which validation, ``scene show`` and the scene
reference in docs/ are made. The defaults are the paper's in-vitro replica (DESIGN.md section 1);
the built-in scene file ``scenes/replica.toml`` holds the same values with comments.

Everything is SI. Validation happens before anything is computed and raises one InputError
whose message names the key, the value and the allowed range.
"""
from __future__ import annotations

import csv
import dataclasses
import difflib
import math
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .errors import InputError

DEFAULT_SCENE = "replica"


# ----------------------------------------------------------------------------------------------
# Field metadata
# ----------------------------------------------------------------------------------------------
def param(default, doc: str, *, unit: str = "", source: str = "", lo=None, hi=None,
          lo_open: bool = False, hi_open: bool = False, choices: tuple | None = None,
          kind: type | None = None):
    """A scene parameter: default plus what validation and the docs need to know about it.

    ``lo``/``hi`` bound the value (``*_open`` excludes the bound); ``choices`` lists allowed
    strings; ``kind`` is the expected TOML type when it cannot be read off the default (lists).
    """
    meta = dict(doc=doc, unit=unit, source=source, lo=lo, hi=hi, lo_open=lo_open,
                hi_open=hi_open, choices=choices, kind=kind)
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: type(d)(d), metadata=meta)
    return field(default=default, metadata=meta)


def range_text(meta: dict) -> str:
    """The allowed range of a parameter, as printed in error messages and docs."""
    if meta.get("choices"):
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is None and hi is None:
        return "any"
    left = "-inf" if lo is None else f"{lo:g}"
    right = "inf" if hi is None else f"{hi:g}"
    lb = "(" if (lo is None or meta.get("lo_open")) else "["
    rb = ")" if (hi is None or meta.get("hi_open")) else "]"
    return f"{lb}{left}, {right}{rb}"


# ----------------------------------------------------------------------------------------------
# Sections
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Geometry:
    kind: str = param("replica", "replica: the latex cylinder over the plate; profile: a given gap h(x) (rigid wall only)",
                      choices=("replica", "profile"), source="paper")
    D: float = param(49e-3, "outer diameter of the latex tube", unit="m", lo=0, lo_open=True, source="paper")
    h_c0: float = param(1.84e-3, "constriction height at P_ext = 0 (lowest latex line above the plate)",
                        unit="m", lo=0, lo_open=True, source="paper")
    pipe_diameter: float = param(25e-3, "diameter d of the rigid pipe (caps the gap)", unit="m",
                                 lo=0, lo_open=True, source="paper")
    duct_width: float = param(18e-3, "lateral width W of the duct at the constriction (z from -W/2 to W/2)",
                              unit="m", lo=0, lo_open=True,
                              source="assumed: DESIGN.md 1, Table 1b with the 18 % closure gives 17-19 mm")
    window_a: float = param(12e-3, "half-length along x of the deformable window (hole in the support), on the outer surface",
                            unit="m", lo=0, lo_open=True, source="assumed: see docs/structure.md (window study)")
    window_b: float = param(9e-3, "half-length along z of the deformable window", unit="m", lo=0, lo_open=True,
                            source="assumed: the window spans the duct width (b = W/2)")
    x_in: float = param(-15e-3, "inlet of the fluid domain (upstream, gap opened to about 4 h_c0)",
                        unit="m", hi=0, hi_open=True, source="assumed: DESIGN.md 1")
    x_out: float = param(16e-3, "outlet of the fluid domain = sensor p2, where Ps is imposed", unit="m",
                         lo=0, lo_open=True, source="paper: simulation outlet at the p2 sensor")
    x_c16: float = param(16e-3, "position of the sensor p2 (P_c^16)", unit="m", source="paper")
    slices: int = param(5, "number N of slices across the duct width", lo=1, hi=200, source="paper: 5 (10 checked)")
    profile_x: list = param([], "kind = profile: stations of the gap table", unit="m", kind=list)
    profile_h: list = param([], "kind = profile: gap at profile_x", unit="m", kind=list)
    profile_csv: str = param("", "kind = profile: CSV file with columns x,h in m (instead of the table); relative to the scene file")


@dataclass(frozen=True)
class Wall:
    model: str = param("elastic", "rigid: flow only, no finite elements; elastic: linear elastic latex (paper eq. 1)",
                       choices=("rigid", "elastic"), source="paper")
    E: float = param(1.68e6, "Young's modulus of the latex", unit="Pa", lo=0, lo_open=True,
                     source="paper: calibrated by the authors on A_c at Pe = 0")
    nu: float = param(0.499, "Poisson's ratio (0.5 allowed only with element = q2q1)", lo=-1, hi=0.5,
                      lo_open=True, source="paper: 0.499 in the FE model")
    thickness: float = param(0.3e-3, "latex wall thickness e", unit="m", lo=0, lo_open=True, source="paper")
    element: str = param("q2q1", "finite element: hex1 (the paper's 8-node hexahedra), hex2, q2q1 (mixed u-p)",
                         choices=("hex1", "hex2", "q2q1"),
                         source="assumed: hex1 with one layer locks (26 % of the converged deflection, "
                                "docs/structure.md); q2q1 on the paper's 150-element layout is within 1.4 %")
    n_circ: int = param(15, "elements along x (around the tube) over the window", lo=1, hi=2000,
                        source="paper: 150 regular elements (15 x 10 x 1, assumed split)")
    n_axial: int = param(10, "elements along z over the window", lo=1, hi=2000, source="paper (see n_circ)")
    n_thick: int = param(1, "elements through the thickness", lo=1, hi=64, source="paper: one")
    mesh: str = param("", "optional mesh file (VTU, MSH, XDMF) instead of the generated one; relative to the scene file")


@dataclass(frozen=True)
class Flow:
    model: str = param("rnsp", "rnsp (paper eq. 2), bernoulli (jet at the minimum gap), bernoulli_poiseuille",
                       choices=("rnsp", "bernoulli", "bernoulli_poiseuille"), source="paper: RNSP")
    solver: str = param("auto", "RNSP solver: march (fast), global (one Newton on the whole grid), auto",
                        choices=("auto", "march", "global"))
    nx: int = param(100, "stations along x", lo=3, hi=100000,
                    source="docs/rnsp.md: 100 x 140 clustered is within 0.26 % (P_c^0) and 0.05 % (q) of the "
                           "paper's 2000 x 1000 over 25-800 Pa")
    ny: int = param(140, "points across the gap (RNSP needs at least 8)", lo=8, hi=20000,
                    source="docs/rnsp.md (see nx)")
    x_cluster: float = param(3.0, "clustering of the stations at the constriction (0 = uniform)", lo=0, hi=20,
                             source="docs/rnsp.md (see nx)")
    y_cluster: float = param(1.5, "clustering of the points at both walls (0 = uniform)", lo=0, hi=20,
                             source="docs/rnsp.md (see nx)")
    tol: float = param(1e-6, "RNSP: relative tolerance on the pressure drop of the flux root find", lo=1e-14, hi=1e-1,
                       source="docs/rnsp.md")
    newton_tol: float = param(1e-6, "RNSP: tolerance of the Newton iteration at each station (1e-4 is 2x faster on "
                              "coarse grids; Jacobian-free Newton couplings want 1e-10)", lo=1e-14, hi=1e-1,
                              source="docs/rnsp.md")
    inlet_profile: str = param("poiseuille", "velocity profile at the inlet", choices=("poiseuille", "flat"),
                               source="assumed: DESIGN.md 1 (sensitivity in docs)")
    rho: float = param(1.2, "air density", unit="kg/m^3", lo=0, lo_open=True, source="assumed: standard air")
    nu_air: float = param(1.5e-5, "air kinematic viscosity", unit="m^2/s", lo=0, lo_open=True,
                          source="assumed: standard air")


@dataclass(frozen=True)
class Loading:
    P_ext: float = param(300.0, "water pressure inside the latex tube", unit="Pa", lo=0, source="paper: 100-700 Pa")
    Pe_max: float = param(800.0, "largest inlet pressure of the ramp", unit="Pa", lo=-3000, hi=3000,
                          source="paper: 200, 400, 600, 800 Pa; regulator range 0-3000 Pa")
    steps: int = param(8, "load steps st of the ramp Pe = 0 ... Pe_max (both ends included)", lo=1, hi=10000,
                       source="paper: st = 8")
    outlet: str = param("table", "outlet law Ps(Pe): constant or table (linear interpolation)",
                        choices=("constant", "table"))
    Ps: float = param(0.0, "outlet pressure when outlet = constant", unit="Pa", lo=-3000, hi=3000)
    outlet_Pe: list = param([0.0, 400.0, 800.0], "outlet = table: inlet pressures", unit="Pa", kind=list,
                            source="assumed: paper text, P_c^16 about 0 up to Pe = 400 Pa, then up to about 180 Pa")
    outlet_Ps: list = param([0.0, 0.0, 180.0], "outlet = table: outlet pressures at outlet_Pe", unit="Pa", kind=list,
                            source="assumed: paper text (see outlet_Pe)")


@dataclass(frozen=True)
class Coupling:
    method: str = param("segregated", "fixed-point solver of the wall displacement: segregated (the paper), aitken, "
                        "or a PETSc SNES type: nrichardson, anderson, ngmres, qn, newtonls, newtontr",
                        choices=("segregated", "aitken", "iqnils", "nrichardson", "anderson", "ngmres", "qn",
                                 "newtonls", "newtontr", "monolithic"), source="paper: segregated")
    cv: float = param(1e-6, "convergence: largest displacement change between iterations", unit="m",
                      lo=0, lo_open=True, source="paper: cv ~ 1e-3 mm")
    iterations: int = param(6, "iterations it per load step (segregated), or the SNES iteration cap",
                            lo=1, hi=100000, source="paper: it = 6")
    relaxation: float = param(1.0, "under-relaxation of the segregated update (1 = none)", lo=0, hi=1, lo_open=True)
    max_iterations: int = param(50, "iteration cap per load step of the other methods (aitken, SNES)",
                                lo=1, hi=100000)
    predictor: str = param("auto", "initial guess of a load step: the previous solution (constant), the linear "
                           "extrapolation of the last two (linear), or auto: constant for the paper's segregated "
                           "scheme, linear for the others", choices=("auto", "constant", "linear"))
    reuse: int = param(1, "iqnils: load steps whose secant information is kept for the next step (0 = none)",
                       lo=0, hi=50)
    inner: str = param("iqnils", "monolithic: solver of the flux-augmented system, iqnils or a SNES type",
                       choices=("iqnils", "nrichardson", "anderson", "ngmres", "qn", "newtonls", "newtontr"))
    jacobian: str = param("none", "model Jacobian of the coupled residual, a preconditioner of every method but "
                          "segregated and aitken: none, or bernoulli (the flow sensitivity of a quasi-1D Bernoulli-"
                          "Poiseuille flow whose pressure recovery is calibrated on the real flow; fewer marches on "
                          "the replica, worse near a critical coupling: docs/coupling.md)",
                          choices=("none", "bernoulli"))
    max_cuts: int = param(3, "halvings of a load step that fails (not converged or the gap closes) before "
                          "the run stops with an error; the segregated scheme accepts its it iterations as "
                          "the paper does", lo=0, hi=20)
    petsc_options: dict = param({}, "PETSc options passed to SNES (name without '-': value)", kind=dict)


@dataclass(frozen=True)
class Output:
    directory: str = param("out", "directory for results (relative to the working directory)")
    json: bool = param(True, "write the JSON results")
    csv: bool = param(True, "write the CSV of the curves")
    vtu: bool = param(True, "write the deformed wall as VTU")
    png: bool = param(True, "write the plots")


@dataclass(frozen=True)
class Dynamics:
    modes: int = param(16, "number of wall eigenmodes of the reduced model (convergence: docs/dynamics.md)",
                       lo=1, hi=200, source="assumed: docs/dynamics.md (mode-count study)")
    ritz_loads: int = param(4, "static load vectors added to the modes (load-dependent Ritz basis): the flow "
                            "loads at Pe = Pe_max k / ritz_loads on the rest geometry (0: pure modes)", lo=0, hi=50,
                            source="assumed: docs/dynamics.md (quasi-static truncation error)")
    rho_wall: float = param(950.0, "density of the latex", unit="kg/m^3", lo=0, lo_open=True,
                            source="assumed: natural rubber latex 920-970 kg/m^3 (not in the paper)")
    added_mass: str = param("panel", "added mass of the water inside the tube: panel (rho_water / k_1 of the "
                            "window's first half-wave), value (added_mass_value), none",
                            choices=("panel", "value", "none"), source="assumed: potential flow, docs/dynamics.md")
    rho_water: float = param(1000.0, "density of the water in the tube", unit="kg/m^3", lo=0, source="assumed: water")
    added_mass_value: float = param(0.0, "added mass per unit area when added_mass = value", unit="kg/m^2", lo=0)
    added_mass_factor: float = param(1.0, "multiplier of the added mass (sensitivity studies)", lo=0,
                                     source="assumed: 1")
    damping: str = param("modal", "damping model: modal (zeta for every mode) or rayleigh (alpha M + beta K)",
                         choices=("modal", "rayleigh"), source="assumed")
    zeta: float = param(0.05, "modal damping ratio (damping = modal)", lo=0, hi=10,
                        source="assumed: latex loss factor ~0.1 (zeta ~ 0.05); not measured in the paper")
    rayleigh_alpha: float = param(0.0, "Rayleigh mass coefficient (damping = rayleigh)", unit="1/s", lo=0)
    rayleigh_beta: float = param(0.0, "Rayleigh stiffness coefficient (damping = rayleigh)", unit="s", lo=0)
    flux_correction: bool = param(True, "add the flux displaced by the moving wall to the quasi-steady flow",
                                  source="issue 8")
    inlet: str = param("ramp", "inlet pressure Pe(t): ramp (Pe_start -> loading.Pe_max over t_ramp, then held), "
                       "step (loading.Pe_max from t = 0, from the equilibrium at Pe_start), table",
                       choices=("ramp", "step", "table"), source="paper: Pe gradually increased to Pe_max")
    Pe_start: float = param(0.0, "inlet pressure of the initial equilibrium", unit="Pa", lo=-3000, hi=3000)
    t_ramp: float = param(8.0, "duration of the ramp (inlet = ramp)", unit="s", lo=0, lo_open=True,
                          source="assumed: the paper's stationary state after about 10 s")
    t_end: float = param(10.0, "end of the time integration", unit="s", lo=0, lo_open=True,
                         source="paper: stationary state after about 10 s")
    table_t: list = param([], "inlet = table: times", unit="s", kind=list)
    table_Pe: list = param([], "inlet = table: Pe at table_t (linear, held beyond the ends)", unit="Pa", kind=list)
    sample_dt: float = param(0.25, "output interval", unit="s", lo=0, lo_open=True, source="paper: 0.25 s")
    rtol: float = param(1e-5, "IDA relative tolerance", lo=1e-12, hi=1e-2)
    atol: float = param(1e-9, "IDA absolute tolerance of the modal amplitudes (velocities: atol omega_1)",
                        unit="m", lo=0, lo_open=True)
    max_step: float = param(0.0, "largest IDA step (0: unbounded)", unit="s", lo=0)
    max_steps: int = param(200000, "cap on the IDA internal steps of a run", lo=1, hi=100000000)
    jacobian_refresh: float = param(0.05, "largest time between two refreshes of the flow Jacobian in IDA",
                                    unit="s", lo=0, lo_open=True)
    fd_step: float = param(1e-6, "finite-difference step of the modal amplitudes (flow Jacobian)", unit="m",
                           lo=0, lo_open=True)
    stability_points: int = param(17, "Pe values of the stability curve, 0 ... loading.Pe_max", lo=2, hi=1000)
    vtu_every: int = param(4, "write the wall every this many output samples (VTU series; 0: none)", lo=0)


SECTIONS: dict[str, type] = {"geometry": Geometry, "wall": Wall, "flow": Flow, "loading": Loading,
                             "coupling": Coupling, "output": Output, "dynamics": Dynamics}


@dataclass(frozen=True)
class Scene:
    geometry: Geometry = field(default_factory=Geometry)
    wall: Wall = field(default_factory=Wall)
    flow: Flow = field(default_factory=Flow)
    loading: Loading = field(default_factory=Loading)
    coupling: Coupling = field(default_factory=Coupling)
    output: Output = field(default_factory=Output)
    dynamics: Dynamics = field(default_factory=Dynamics)
    name: str = "replica"
    base_dir: str = "."  # where relative file names in the scene are resolved

    # ---- derived quantities -----------------------------------------------------------------
    def ramp(self) -> list[float]:
        """Inlet pressures of the load steps: Pe_1 = 0, ..., Pe_st = Pe_max (paper 2.3)."""
        n = self.loading.steps
        if n == 1:
            return [self.loading.Pe_max]
        return [self.loading.Pe_max * i / (n - 1) for i in range(n)]

    def outlet_pressure(self, Pe: float) -> float:
        """Ps(Pe) from the outlet law."""
        if self.loading.outlet == "constant":
            return self.loading.Ps
        return float(_interp_clamped(Pe, self.loading.outlet_Pe, self.loading.outlet_Ps))

    def resolve(self, name: str) -> Path:
        """A file named in the scene, relative to the scene file."""
        p = Path(name)
        return p if p.is_absolute() else Path(self.base_dir) / p


def _interp_clamped(x: float, xs: list, ys: list) -> float:
    """Piecewise-linear interpolation, constant beyond the ends of the table."""
    if x <= xs[0]:
        return ys[0]
    for (xa, ya), (xb, yb) in zip(zip(xs, ys), zip(xs[1:], ys[1:])):
        if x <= xb:
            return ya + (yb - ya) * (x - xa) / (xb - xa)
    return ys[-1]


# ----------------------------------------------------------------------------------------------
# Reading and validating
# ----------------------------------------------------------------------------------------------
def _type_name(kind: type) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false",
            list: "an array", dict: "a table"}[kind]


def _field_kind(f: dataclasses.Field) -> type:
    if f.metadata.get("kind"):
        return f.metadata["kind"]
    return type(f.default)


def _coerce(section: str, f: dataclasses.Field, value: Any):
    key = f"{section}.{f.name}"
    kind = _field_kind(f)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if kind is bool and not isinstance(value, bool) or kind is not bool and isinstance(value, bool):
        raise InputError(f"{key} = {value!r}: expected {_type_name(kind)}")
    if not isinstance(value, kind):
        raise InputError(f"{key} = {value!r}: expected {_type_name(kind)}, got {type(value).__name__}")
    if kind is list:
        bad = [v for v in value if isinstance(v, bool) or not isinstance(v, (int, float))]
        if bad:
            raise InputError(f"{key}: every entry must be a number, got {bad[0]!r}")
        value = [float(v) for v in value]
        if not all(math.isfinite(v) for v in value):
            raise InputError(f"{key}: entries must be finite")
    if kind is dict:
        value = {str(k): (v if isinstance(v, str) else _petsc_value(v)) for k, v in value.items()}
    if kind is float and not math.isfinite(value):
        raise InputError(f"{key} = {value!r}: must be finite, allowed range {range_text(f.metadata)}")
    _check_range(key, value, f.metadata)
    return value


def _petsc_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def _check_range(key: str, value, meta: dict) -> None:
    if meta.get("choices") and value not in meta["choices"]:
        raise InputError(f"{key} = {value!r}: allowed values are {range_text(meta)}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = meta.get("lo"), meta.get("hi")
        below = lo is not None and (value < lo or (meta.get("lo_open") and value == lo))
        above = hi is not None and (value > hi or (meta.get("hi_open") and value == hi))
        if below or above:
            unit = f" {meta['unit']}" if meta.get("unit") else ""
            raise InputError(f"{key} = {value!r}{unit}: outside the allowed range {range_text(meta)}{unit}")


def _build_section(section: str, cls: type, data: dict) -> Any:
    if not isinstance(data, dict):
        raise InputError(f"[{section}] must be a table, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            hint = difflib.get_close_matches(key, known, n=1)
            extra = f" (did you mean '{hint[0]}'?)" if hint else ""
            raise InputError(f"unknown key '{section}.{key}'{extra}; known keys: {', '.join(known)}")
    values = {k: _coerce(section, known[k], v) for k, v in data.items()}
    return cls(**values)


def apply_preset(data: dict, preset: str | None) -> dict:
    """Merge the named preset (a table [presets.NAME] of sections and keys) into the scene data.

    Presets are named sets of fidelity settings shipped in a scene file (e.g. ``fast`` and
    ``accurate``, chosen from the measured speed/accuracy trade-off); ``--set`` overrides win.
    """
    presets = data.get("presets", {})
    if not isinstance(presets, dict) or any(not isinstance(v, dict) for v in presets.values()):
        raise InputError("[presets]: each preset must be a table [presets.NAME] of sections")
    if preset is None:
        return data
    if preset not in presets:
        raise InputError(f"preset {preset!r}: not in this scene; available: {', '.join(presets) or 'none'}")
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for section, values in presets[preset].items():
        if section not in SECTIONS or not isinstance(values, dict):
            raise InputError(f"[presets.{preset}.{section}]: not a scene section; known: {', '.join(SECTIONS)}")
        out.setdefault(section, {}).update(values)
    return out


def scene_from_dict(data: dict, *, name: str = "scene", base_dir: str = ".") -> Scene:
    """Build and validate a scene from the nested dict of a TOML file."""
    data = {k: v for k, v in data.items() if k != "presets"}
    for key in data:
        if key not in SECTIONS:
            hint = difflib.get_close_matches(key, SECTIONS, n=1)
            extra = f" (did you mean '[{hint[0]}]'?)" if hint else ""
            raise InputError(f"unknown section '[{key}]'{extra}; known sections: {', '.join(SECTIONS)}")
    parts = {s: _build_section(s, cls, data.get(s, {})) for s, cls in SECTIONS.items()}
    scene = Scene(**parts, name=name, base_dir=base_dir)
    check_scene(scene)
    return scene


def check_scene(scene: Scene) -> None:
    """Cross-field checks: the ones that a single range cannot express."""
    g, w, lo = scene.geometry, scene.wall, scene.loading
    R = g.D / 2
    if g.x_out <= g.x_in:
        raise InputError(f"geometry.x_out = {g.x_out!r} m: must be > geometry.x_in = {g.x_in!r} m")
    if g.kind == "replica":
        if max(-g.x_in, g.x_out) >= R:
            raise InputError(f"geometry.x_in/x_out = {g.x_in!r}/{g.x_out!r} m: the fluid domain must lie within "
                             f"the tube, |x| < D/2 = {R:g} m")
        if g.window_a >= R:
            raise InputError(f"geometry.window_a = {g.window_a!r} m: the window is larger than the tube, allowed range "
                             f"(0, {R:g}) m (|x| < D/2)")
        if g.window_a > max(-g.x_in, g.x_out):
            raise InputError(f"geometry.window_a = {g.window_a!r} m: the window must lie inside the fluid domain "
                             f"[{g.x_in:g}, {g.x_out:g}] m, allowed range (0, {min(-g.x_in, g.x_out):g}] m")
        if 2 * g.window_b > g.pipe_diameter:
            raise InputError(f"geometry.window_b = {g.window_b!r} m: the window is wider than the pipe, allowed range "
                             f"(0, {g.pipe_diameter / 2:g}] m (2 b <= d)")
    if g.duct_width > g.pipe_diameter:
        raise InputError(f"geometry.duct_width = {g.duct_width!r} m: wider than the pipe, allowed range "
                         f"(0, {g.pipe_diameter:g}] m")
    if g.kind == "replica" and g.h_c0 >= g.pipe_diameter:
        raise InputError(f"geometry.h_c0 = {g.h_c0!r} m: must be below the pipe diameter {g.pipe_diameter:g} m")
    if g.kind == "profile":
        check_profile(*profile_table(scene))
        if w.model != "rigid":
            raise InputError("wall.model = 'elastic' needs geometry.kind = 'replica' (a gap profile has no wall "
                             "geometry); allowed with geometry.kind = 'profile': 'rigid'")
    elif g.profile_x or g.profile_h or g.profile_csv:
        raise InputError("geometry.profile_x/profile_h/profile_csv are only used with geometry.kind = 'profile'")
    if w.thickness >= R:
        raise InputError(f"wall.thickness = {w.thickness!r} m: must be below the tube radius, allowed range "
                         f"(0, {R:g}) m")
    if w.nu >= 0.5 and w.element != "q2q1":
        raise InputError(f"wall.nu = {w.nu!r}: nu = 0.5 (incompressible) needs wall.element = 'q2q1'; with "
                         f"'{w.element}' the allowed range is (-1, 0.5)")
    if w.mesh and not scene.resolve(w.mesh).is_file():
        raise InputError(f"wall.mesh = {w.mesh!r}: no such file ({scene.resolve(w.mesh)})")
    check_dynamics(scene.dynamics)
    if lo.outlet == "table":
        check_table("loading.outlet_Pe", lo.outlet_Pe, "loading.outlet_Ps", lo.outlet_Ps)


def check_table(x_key: str, xs: list, y_key: str, ys: list) -> None:
    """A piecewise-linear table: as many y as x (at least one), x strictly increasing."""
    if len(xs) != len(ys) or len(xs) < 1:
        raise InputError(f"{x_key}/{y_key.split('.')[-1]}: need the same number (>= 1) of entries, got "
                         f"{len(xs)} and {len(ys)}")
    if any(b <= a for a, b in zip(xs, xs[1:])):
        raise InputError(f"{x_key} = {xs}: must be strictly increasing")


def check_dynamics(dyn: Dynamics) -> None:
    if dyn.inlet == "table":
        check_table("dynamics.table_t", dyn.table_t, "dynamics.table_Pe", dyn.table_Pe)
    if dyn.added_mass == "value" and dyn.added_mass_value <= 0:
        raise InputError("dynamics.added_mass_value must be > 0 kg/m^2 when dynamics.added_mass = 'value'")


def profile_table(scene: Scene) -> tuple[list[float], list[float]]:
    """The gap table (x, h) of a profile scene, from the scene or its CSV file."""
    g = scene.geometry
    if g.profile_csv:
        if g.profile_x or g.profile_h:
            raise InputError("geometry.profile_csv and geometry.profile_x/profile_h: give one of them, not both")
        return read_profile_csv(scene.resolve(g.profile_csv))
    return list(g.profile_x), list(g.profile_h)


def read_profile_csv(path: Path) -> tuple[list[float], list[float]]:
    """Read a CSV with a header naming columns x and h (m). Errors name the file and the line."""
    if not path.is_file():
        raise InputError(f"geometry.profile_csv = '{path}': no such file")
    xs, hs = [], []
    with open(path, newline="") as fh:
        rows = csv.DictReader(line for line in fh if not line.lstrip().startswith("#"))
        if rows.fieldnames is None or not {"x", "h"} <= {c.strip() for c in rows.fieldnames}:
            raise InputError(f"geometry.profile_csv = '{path}': needs a header with columns 'x' and 'h' (m), "
                             f"got {rows.fieldnames}")
        for lineno, row in enumerate(rows, start=2):
            row = {k.strip(): v for k, v in row.items()}
            try:
                xs.append(float(row["x"]))
                hs.append(float(row["h"]))
            except (TypeError, ValueError):
                raise InputError(f"geometry.profile_csv = '{path}', line {lineno}: x and h must be numbers, "
                                 f"got {row.get('x')!r}, {row.get('h')!r}") from None
    return xs, hs


def check_profile(xs: list[float], hs: list[float]) -> None:
    if len(xs) != len(hs) or len(xs) < 2:
        raise InputError(f"geometry.profile_x/profile_h: need the same number (>= 2) of entries, got "
                         f"{len(xs)} and {len(hs)}")
    for i, (a, b) in enumerate(zip(xs, xs[1:])):
        if b <= a:
            raise InputError(f"geometry.profile_x: must be strictly increasing, x[{i}] = {a!r} >= x[{i + 1}] = {b!r} m")
    for i, h in enumerate(hs):
        if not math.isfinite(h) or h <= 0:
            raise InputError(f"geometry.profile_h[{i}] = {h!r} m: the gap must be > 0 m, allowed range (0, inf) m")


# ----------------------------------------------------------------------------------------------
# Files and overrides
# ----------------------------------------------------------------------------------------------
def builtin_scene_path(name: str = DEFAULT_SCENE) -> Path:
    return Path(str(resources.files("monolithic_fsi") / "scenes" / f"{name}.toml"))


def parse_override(text: str) -> tuple[str, str, Any]:
    """'section.key=value' -> (section, key, value); value is read as a TOML literal, else a string."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise InputError(f"--set {text!r}: expected section.key=value, e.g. --set wall.E=2e6")
    lhs, rhs = text.split("=", 1)
    section, key = lhs.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return section, key.strip(), value


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for text in overrides:
        section, key, value = parse_override(text)
        if section == "coupling" and key.startswith("petsc_options."):
            out.setdefault("coupling", {}).setdefault("petsc_options", {})
            out["coupling"]["petsc_options"] = dict(out["coupling"]["petsc_options"])
            out["coupling"]["petsc_options"][key.split(".", 1)[1]] = value
            continue
        out.setdefault(section, {})
        if not isinstance(out[section], dict):
            raise InputError(f"--set {text!r}: '{section}' is not a section")
        out[section][key] = value
    return out


# Below these the fidelity study on the replica measured large errors (docs/tradeoff.md, against
# a 400 x 280, 20-slice, 30 x 20 x 2 Q2-Q1 reference): each entry is (test, message).
_FIDELITY_WARNINGS = (
    (lambda sc: sc.flow.model == "rnsp" and (sc.flow.nx < 50 or sc.flow.ny < 35),
     lambda sc: f"flow.nx x flow.ny = {sc.flow.nx} x {sc.flow.ny} is below the smallest grid verified on the "
                "replica (50 x 35: within 1 % on A_c); 25 x 16 was 0.9-6.9 % off on A_c and 3-16 % on P_c^0"),
    (lambda sc: sc.geometry.slices < 5,
     lambda sc: f"geometry.slices = {sc.geometry.slices}: fewer than the paper's 5; 3 slices were 3.4 % off "
                "on A_c and 1 slice 10 %"),
    (lambda sc: sc.wall.model == "elastic" and sc.wall.element == "hex1",
     lambda sc: "wall.element = 'hex1' locks through the 0.3 mm latex (26 % of the converged deflection on the "
                "paper's mesh, docs/structure.md); q2q1 is within 1.4 %"),
)


def fidelity_warnings(scene: Scene) -> list[str]:
    """Settings that pass every check but were measured to be far from converged on the replica."""
    return [message(scene) for test, message in _FIDELITY_WARNINGS if test(scene)]


def load_scene(path: str | Path | None = None, overrides: list[str] | None = None,
               preset: str | None = None) -> Scene:
    """Load a scene file (the built-in replica when ``path`` is None), apply a named preset, then the
    ``--set`` overrides."""
    if path is None or str(path) in ("", DEFAULT_SCENE):
        path, name = builtin_scene_path(), DEFAULT_SCENE
    else:
        path = Path(path)
        if not path.is_file():
            builtin = builtin_scene_path(str(path))
            if not builtin.is_file():
                raise InputError(f"scene file '{path}': no such file")
            path = builtin
        name = path.stem
    try:
        data = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"scene file '{path}': not valid TOML: {exc}") from None
    data = apply_overrides(apply_preset(data, preset), overrides or [])
    return scene_from_dict(data, name=name, base_dir=str(Path(path).parent))


def with_values(scene: Scene, **sections: dict) -> Scene:
    """A copy of ``scene`` with some values replaced, re-validated: with_values(s, wall={'E': 2e6})."""
    parts = {}
    for sec, changes in sections.items():
        cls = SECTIONS[sec]
        known = {f.name: f for f in fields(cls)}
        for key in changes:
            if key not in known:
                raise InputError(f"unknown key '{sec}.{key}'")
        coerced = {k: _coerce(sec, known[k], v) for k, v in changes.items()}
        parts[sec] = replace(getattr(scene, sec), **coerced)
    new = replace(scene, **parts)
    check_scene(new)
    return new


# ----------------------------------------------------------------------------------------------
# Writing (scene show)
# ----------------------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(type(v))


def scene_to_toml(scene: Scene, comments: bool = True) -> str:
    """The resolved scene as TOML, every key present; comments give unit, range and source."""
    lines = [f"# scene '{scene.name}', resolved with every default (SI units)"]
    for sec in SECTIONS:
        lines.append(f"\n[{sec}]")
        obj = getattr(scene, sec)
        for f in fields(obj):
            text = f"{f.name} = {_toml_value(getattr(obj, f.name))}"
            if comments:
                m = f.metadata
                bits = [m["doc"]]
                if m.get("unit"):
                    bits.append(m["unit"])
                rng = range_text(m)
                if rng != "any":
                    bits.append(rng)
                if m.get("source"):
                    bits.append(m["source"])
                text = f"{text:<40} # " + "; ".join(bits)
            lines.append(text)
    return "\n".join(lines) + "\n"


def reference_markdown() -> str:
    """The scene reference for docs/scenes.md, made from the field metadata."""
    out = []
    for sec, cls in SECTIONS.items():
        out.append(f"\n### [{sec}]\n\n| key | default | unit | allowed | meaning | source |\n|---|---|---|---|---|---|")
        for f in fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            m = f.metadata
            out.append(f"| `{f.name}` | `{_toml_value(default)}` | {m.get('unit') or ''} | {range_text(m)} | "
                       f"{m['doc']} | {m.get('source') or ''} |")
    return "\n".join(out) + "\n"
