"""The files a command writes from results: JSON (everything, SI units), CSV of the curves, the
PNG figures (plots.py), the wall's fields (VTU). Every file is written atomically (io.py)."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import plots
from .io import atomic_write_csv, atomic_write_files, atomic_write_json, atomic_write_text

CURVE_COLUMNS = ["Pe", "Ps", "Q", "P_c0", "P_c16", "A_c"]
DYNAMIC_COLUMNS = ["t", "Pe", "Ps", "Q", "P_c0", "P_c16", "A_c"]
STABILITY_COLUMNS = ["Pe", "Ps", "Q", "A_c", "max_real", "freq_Hz"]


def finite(obj):
    """A JSON-ready copy: numpy to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): finite(x) for k, x in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(x) for x in obj]
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_run(result, models, json_path: Path | None = None) -> list[Path]:
    """The files the scene's [output] asks for; ``json_path`` overrides the JSON name. The wall's
    fields (VTU) of the last load step are written for a wall that has them (the FE wall)."""
    scene = models.scene
    out = Path(scene.output.directory)
    written = []
    if json_path or scene.output.json:
        written.append(atomic_write_json(Path(json_path) if json_path else out / f"{scene.name}.json",
                                         finite(result.to_dict())))
    if scene.output.csv:
        written.append(atomic_write_csv(out / f"{scene.name}_curves.csv", CURVE_COLUMNS,
                                        [[getattr(s, c) for c in CURVE_COLUMNS] for s in result.steps]))
    if scene.output.png and result.steps:
        written.append(plots.run_curves(result, out / f"{scene.name}_curves.png"))
    if scene.output.vtu and result.steps:
        last = result.steps[-1]
        path = models.wall.write_fields(out / f"{scene.name}_wall.vtu", last.P_ext, np.array([f.p for f in last.flow]))
        written += [path] if path is not None else []
    return written


def write_validation(v, out_dir: Path, paper: dict, text: dict, docs_path: Path | None,
                     progress=lambda m: None):
    """table1.md/.csv, crosschecks.md/.csv, curves.png, closure.png, validation.json and the report."""
    from .reports import cross_table, table1_csv, table1_markdown, validation_report
    from .studies.validation import table_rows

    out_dir = Path(out_dir)
    rows = table_rows(v, paper, text)
    written = [atomic_write_text(out_dir / "table1.md", table1_markdown(rows)),
               atomic_write_text(out_dir / "table1.csv", table1_csv(rows).csv()),
               *cross_table(v).write(out_dir, "crosschecks"),
               plots.validation_curves(v, paper, text, out_dir / "curves.png"),
               plots.validation_closure(v, paper, text, out_dir / "closure.png")]
    v.timings["total_s"] = time.perf_counter() - v.timings["t_start"]
    data = {"scene": v.scene.name, "overrides": v.overrides, "fitted": v.fitted,
            "options": {"p_exts": v.options.p_exts, "pe_maxs": v.options.pe_maxs, "fine_step": v.options.fine_step,
                        "snes_method": v.options.snes_method, "quick": v.options.quick,
                        "measured": {f"{k:g}": str(p) for k, p in v.options.measured.items()}},
            "curves": [c.as_dict() for c in v.curves.values()],
            "closure": {f"{P:g}": v.curves[(P, "fine")].closure() for P in v.options.p_exts},
            "crosschecks": v.crosschecks,
            "measured_errors": {f"{P:g}": {"file": e.file, "outlet": e.outlet, "P": vars(e.P), "A": vars(e.A)}
                                for P, e in v.measured_errors.items()},
            "timings": {k: x for k, x in v.timings.items() if k != "t_start"}}
    written.append(atomic_write_json(out_dir / "validation.json", finite(data)))
    if docs_path is not None:
        written.append(atomic_write_text(docs_path, validation_report(v, rows, paper, text, out_dir, Path(docs_path))))
    for p in written:
        progress(f"wrote {p}")
    return rows, written


def write_stability(result, scene, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    name = f"{scene.name}_stability"
    written = []
    if scene.output.json:
        written.append(atomic_write_json(out_dir / f"{name}.json", finite(result.to_dict())))
    if scene.output.csv:
        written.append(atomic_write_csv(out_dir / f"{name}.csv", STABILITY_COLUMNS,
                                        [[getattr(r, c) for c in STABILITY_COLUMNS] for r in result.curve]))
    if scene.output.png:
        written.append(plots.stability(result, out_dir / f"{name}.png"))
    return written


def write_dynamic(result, scene, out_dir: Path, quasi_static=None) -> list[Path]:
    """JSON, CSV of the samples, the plot, and the wall every dynamics.vtu_every samples (VTU + PVD)."""
    out_dir = Path(out_dir)
    name = f"{scene.name}_dynamic"
    written = []
    o = scene.output
    if o.json:
        written.append(atomic_write_json(out_dir / f"{name}.json", finite(result.to_dict())))
    if o.csv:
        written.append(atomic_write_csv(out_dir / f"{name}.csv", DYNAMIC_COLUMNS,
                                        [[getattr(s, c) for c in DYNAMIC_COLUMNS] for s in result.samples]))
    if o.png:
        written.append(plots.dynamic(result, out_dir / f"{name}.png", quasi_static))
    every = result.dynamics.get("vtu_every", 0)
    if o.vtu and every:
        red = result.reduced
        model = red.problem.wall.model
        u_rest = model.solve(model.water_load(red.P_ext))
        entries = []
        for i, s in enumerate(result.samples[::every]):
            u = u_rest + red.basis.phi @ np.asarray(s.q)
            f = out_dir / f"{name}_{i:04d}.vtu"
            atomic_write_files(f, lambda tmp, u=u: model.write_fields(tmp, u))
            entries.append(f'  <DataSet timestep="{s.t:.6g}" file="{f.name}"/>')
            written.append(f)
        pvd = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n <Collection>\n'
               + "\n".join(entries) + "\n </Collection>\n</VTKFile>\n")
        written.append(atomic_write_text(out_dir / f"{name}.pvd", pvd))
    return written
