"""Speed of one run where the user waits (issue 14): every figure measured in this one run, as
ratios on the same machine state (docs/speed.md has a measured table and what it means).

1. ``monolithic-fsi run`` end to end (a subprocess, from the command to its files) against its
   solve time (RunResult.totals.wall_time_s), with a cold cache (an empty MFSI_CACHE_DIR) and a
   warm one, for the scene's outputs and with the plot and the fields off;
2. the wall's build, cold (assembled) and warm (read from the cache), in one process, and the
   vectorized assembly against scikit-fem's own loop of the same forms;
3. the import time of the package, its numerics and matplotlib (fresh interpreters);
4. one RNSP march on the scene's grid against its arithmetic: the kernel's time per station
   Newton iteration and node, the flops it does there, and the Python around the kernel;
5. the default coupling method against the paper's segregated scheme (marches, wall time,
   converged steps), ``validate`` on the local cluster against ``--serial``, and the sweep
   engine's throughput with 1 and 2 workers.

Each timing is the median of ``--repeats`` (the cold and warm runs are interleaved, so a busy
machine slows both alike).

    python validation/bench_speed.py [SCENE] [--set section.key=value ...] [--repeats 3] [--quick]
                                     [--before DIR]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GOAL_TOTAL_S = 1.0  # issue 14: the default scene within 1.0 s from the command to its files, warm cache
GOAL_OVERHEAD = 1 / 3  # issue 14: the time outside the solve under a third of the total
GOAL_MARCHES = 1 / 4  # issue 14: the default method at most a quarter of the segregated scheme's marches
GOAL_VALIDATE_S = 10.0  # issue 14: validate within 10 s on 2 cores
# Flops of one station-Newton iteration at one eta node of rnsp_kernel._station_newton, counted in
# its source: 105 in the fused assembly and forward sweep (4 of them divisions) and 10 in the
# backward sweep, on the branches the default scene takes (u >> flare_eps in _flare_c, the series
# of _fit); an FMA counts 2.
FLOPS_PER_NODE_ITERATION = 115


def median(values) -> float:
    return float(statistics.median(values))


def env_with(cache_dir: Path | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("MFSI_NO_CACHE", "MFSI_CACHE_DIR")}
    if cache_dir is None:
        env["MFSI_NO_CACHE"] = "1"
    else:
        env["MFSI_CACHE_DIR"] = str(cache_dir)
    env.setdefault("MPLBACKEND", "Agg")
    return env


# --------------------------------------------------------------------------- 1. end to end

def cli_run(scene, overrides, out: Path, cache_dir: Path | None, source: str | None = None) -> tuple[float, float]:
    """(seconds from the command to its files, the solve's own wall time) of one `run`; ``source``:
    the package of another source tree (a checkout of an earlier commit) instead of this one."""
    cmd = [sys.executable, "-m", "monolithic_fsi", "run", "-q", "--output-dir", str(out)]
    cmd += ([scene] if scene else []) + [a for o in overrides for a in ("--set", o)]
    env = env_with(cache_dir)
    if source:
        env["PYTHONPATH"] = os.pathsep.join([str(Path(source).resolve()), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    t0 = time.perf_counter()  # (run outside the repository: python -m puts the working directory first on the path)
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=out.parent)
    total = time.perf_counter() - t0
    if proc.returncode not in (0, 3):
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    name = next(out.glob("*.manifest.json")).name.removesuffix(".manifest.json")
    data = json.loads((out / f"{name}.json").read_text())
    return total, float(data["totals"]["wall_time_s"])


def check_source(source: str, tmp: Path) -> None:
    """RuntimeError unless the interpreter of cli_run imports the package of ``source``."""
    env = env_with(None)
    env["PYTHONPATH"] = str(Path(source).resolve())
    found = subprocess.run([sys.executable, "-c", "import monolithic_fsi; print(monolithic_fsi.__file__)"], env=env,
                           capture_output=True, text=True, cwd=tmp, check=True).stdout.strip()
    if not Path(found).resolve().is_relative_to(Path(source).resolve()):
        raise RuntimeError(f"--before {source}: the interpreter imports {found} instead")


def end_to_end(args, tmp: Path) -> list[dict]:
    variants = [("the scene's outputs", [])]
    if not args.quick:
        variants += [("no plot", ["output.png=false"]), ("no plot, no fields", ["output.png=false", "output.vtu=false"])]
    rows = []
    for label, extra in variants:
        overrides = args.overrides + extra
        warm_dir = tmp / f"warm-{len(rows)}"
        cli_run(args.scene, overrides, tmp / "prime", warm_dir)  # fills the warm cache (and numba's)
        if args.before:
            check_source(args.before, tmp)
            cli_run(args.scene, overrides, tmp / "prime-before", None, args.before)  # its numba cache
        cold, warm, before = [], [], []
        for r in range(args.repeats):
            cold.append(cli_run(args.scene, overrides, tmp / f"c{r}", tmp / f"cold-{len(rows)}-{r}"))
            warm.append(cli_run(args.scene, overrides, tmp / f"w{r}", warm_dir))
            if args.before:
                before.append(cli_run(args.scene, overrides, tmp / f"b{r}", None, args.before))
        for state, runs in (("before", before), ("cold", cold), ("warm", warm)):
            if not runs:
                continue
            total, solve = median([t for t, _ in runs]), median([s for _, s in runs])
            rows.append(dict(outputs=label, cache=state, total=total, solve=solve))
    return rows


# --------------------------------------------------------------------------- 2. builds

def builds(args, tmp: Path) -> dict:
    from skfem import Basis, ElementHex1

    from monolithic_fsi.case.build import build
    from monolithic_fsi.scene import load_scene
    from monolithic_fsi.wall import elasticity as E
    from monolithic_fsi.wall.cache import WallCache
    from monolithic_fsi.wall.registry import wall_mesh

    scene = load_scene(args.scene, args.overrides)
    w = scene.wall
    mesh = wall_mesh(scene)
    material = E.Material(w.E, w.nu)
    out: dict = {"element": w.element}
    cache = WallCache(tmp / "builds")
    cold, warm, cold_scene, warm_scene = [], [], [], []
    saved = {k: os.environ.get(k) for k in ("MFSI_CACHE_DIR", "MFSI_NO_CACHE")}
    os.environ["MFSI_CACHE_DIR"] = str(tmp / "builds-scene")
    os.environ.pop("MFSI_NO_CACHE", None)
    build(scene)  # numba loaded, the scene's cache filled
    for r in range(args.repeats):
        cache.clear()
        E.forget_factors()  # the factor kept in the process would spare the builds their factorization
        t0 = time.perf_counter()
        E.WallModel(mesh, material, w.element, cache=cache)
        cold.append(time.perf_counter() - t0)
        E.forget_factors()
        t0 = time.perf_counter()
        model = E.WallModel(mesh, material, w.element, cache=cache)
        warm.append(time.perf_counter() - t0)
        assert model.cache_hit
        os.environ["MFSI_NO_CACHE"] = "1"
        cold_scene.append(build(scene).build_time_s)
        os.environ.pop("MFSI_NO_CACHE")
        warm_scene.append(build(scene).build_time_s)
    for k, v in saved.items():
        os.environ.pop(k, None) if v is None else os.environ.__setitem__(k, v)
    out.update(wall_cold=median(cold), wall_warm=median(warm), scene_cold=median(cold_scene),
               scene_warm=median(warm_scene), timings=model.timings)
    if w.element == "q2q1":  # the assembly of the mixed forms: vectorized against scikit-fem's loop
        ub = E.displacement_basis(mesh, w.element)
        pb = Basis(mesh, ElementHex1(), quadrature=ub.quadrature)
        t0 = time.perf_counter()
        E.reference_mixed_blocks(ub, pb, material)
        out["assembly_loop"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        E.mixed_blocks(ub, pb, material)
        out["assembly_vectorized"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------- 3. imports

IMPORTS = [
    ("interpreter (python -c pass)", "pass"),
    ("numpy", "import numpy"),
    ("numpy, scipy.sparse.linalg", "import numpy, scipy.sparse.linalg"),
    ("monolithic_fsi.commands (before the arguments are read)", "import monolithic_fsi.commands"),
    ("numerics of a run (build, coupling, RNSP, numba)", "import monolithic_fsi.case.build, monolithic_fsi.fluid.rnsp"),
    ("numba (with numpy)", "import numba"),
    ("scikit-fem (with numpy, scipy.sparse)", "import skfem"),
    ("matplotlib (Figure and the Agg canvas, with numpy)", "import matplotlib.figure, matplotlib.backends.backend_agg"),
]


def imports(args) -> list[tuple[str, float]]:
    rows = []
    for label, code in IMPORTS:
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True, env=env_with(None), cwd=tempfile.gettempdir())
            times.append(time.perf_counter() - t0)
        rows.append((label, median(times)))
    return rows


# --------------------------------------------------------------------------- 4. the march

def march(args) -> dict:
    """The marches of one solve of the scene, counted and timed by the flow model's own clock
    (RNSP.clock, which records their inputs here) and replayed: the kernel alone, _march around it."""
    import numpy as np

    from monolithic_fsi.case.build import build
    from monolithic_fsi.fluid import rnsp_kernel as K
    from monolithic_fsi.case.simulation import solve
    from monolithic_fsi.scene import load_scene

    scene = load_scene(args.scene, args.overrides + ["flow.model='rnsp'"])
    models = build(scene)
    flow = models.flow
    x0 = models.x
    flow._march(x0, models.problem.wall.h0[:1], np.array([1e-3]))  # numba's first call (its cache)
    clock = flow.clock
    clock.reset()
    clock.record = []
    try:
        result = solve(models)
    finally:
        calls, clock.record = clock.record, None
    in_solve = dataclasses.replace(clock)  # the solve's counts, before the replay adds to them
    t_kernel, t_march = [], []
    iterations = 0
    for _ in range(args.repeats):
        tk = tm = 0.0
        iterations = 0
        for x, h, q, field, fit in calls:
            ns, nx = h.shape
            L, U, Re, xh, hh = flow._scales(x, h, q)
            outs = [np.zeros((ns, nx)) for _ in range(3)]
            status, iters = np.zeros(ns, np.int64), np.zeros(ns, np.int64)
            fld = np.zeros((ns, nx, flow.eta.size)) if field else np.zeros((1, 1, 1))
            hist = np.zeros((ns, flow.max_newton + 1))
            t0 = time.perf_counter()
            K.march_slices(flow.eta, xh, hh, flow.prof, flow.x_order, flow.newton_tol, flow.max_newton, bool(field),
                           *outs, status, iters, fld, hist, flow.flare, flow.flare_eps, fit)
            tk += time.perf_counter() - t0
            iterations += int(iters.sum())
            fit0, flow.fit = flow.fit, fit
            t0 = time.perf_counter()
            flow._march(x, h, q, field)
            tm += time.perf_counter() - t0
            flow.fit = fit0
        t_kernel.append(tk)
        t_march.append(tm)
    node_iterations = iterations * (flow.eta.size - 2)
    return dict(grid=(flow.nx, flow.ny), marches=in_solve.slices, calls=in_solve.calls, iterations=iterations,
                kernel=median(t_kernel), wrapped=median(t_march), node_iterations=node_iterations,
                in_solve_kernel=in_solve.seconds, in_solve_flow=in_solve.solve_seconds,
                solve=result.totals.wall_time_s, fluid_marches=result.totals.fluid_marches)


# --------------------------------------------------------------------------- 5. the lead's figures

def method_figures(args) -> list[str]:
    """Marches, wall time and converged steps of the scene's default coupling method against the
    paper's segregated scheme, on the same built models (one process, the same load ramp)."""
    from monolithic_fsi.case.build import build
    from monolithic_fsi.case.simulation import solve
    from monolithic_fsi.scene import load_scene
    from monolithic_fsi.studies.compare import method_settings

    scene = load_scene(args.scene, list(args.overrides))
    models = build(scene)
    rows = {}
    for label, coupling in (("default (" + scene.coupling.method + ", jacobian " + scene.coupling.jacobian + ")",
                             scene.coupling), ("segregated (the paper's scheme)", method_settings(scene, "segregated"))):
        times, res = [], None
        for _ in range(args.repeats):
            fresh = dataclasses.replace(models, problem=models.problem.fresh())
            res = solve(fresh, coupling=coupling)
            times.append(res.totals.wall_time_s)
        rows[label] = (res, median(times))
    (d_label, (d, d_t)), (s_label, (sg, s_t)) = rows.items()
    out = ["## the default coupling method against the paper's segregated scheme (the same models, one process)\n",
           "| method | fluid marches | solve (s) | converged steps |", "|---|---|---|---|"]
    for label, (res, t) in rows.items():
        out.append(f"| {label} | {res.totals.fluid_marches} | {t:.2f} | {sum(s.converged for s in res.steps)} of "
                   f"{len(res.steps)} |")
    ratio = d.totals.fluid_marches / sg.totals.fluid_marches
    every = all(s.converged for s in d.steps)
    out.append(f"\nmarches default / segregated: {ratio:.2f}, wall time {d_t / s_t:.2f}; goal: at most "
               f"{GOAL_MARCHES:.2f} of the marches, every step converged: "
               f"{'met' if ratio <= GOAL_MARCHES and every else 'not met'} ({ratio:.2f}, "
               f"{'every step converged' if every else 'not every step converged'})\n")
    return out


def validate_figures(args, tmp: Path) -> list[str]:
    """``monolithic-fsi validate`` from the command to its files on the local cluster (one worker per
    core) against the same protocol in one process (--serial), each with an empty store."""
    times = {}
    for label, extra in (("serial (one process)", ["--serial"]), (f"local cluster ({os.cpu_count()} workers)", [])):
        out = tmp / f"validate-{len(times)}"
        cmd = [sys.executable, "-m", "monolithic_fsi", "validate", "-q", "--no-docs", "--output-dir", str(out),
               "--fresh", *extra] + ([args.scene] if args.scene else []) + [a for o in args.overrides
                                                                              for a in ("--set", o)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env_with(tmp / "validate-cache"), capture_output=True, text=True, cwd=tmp)
        times[label] = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        sims = json.loads((out / "validation.json").read_text())["timings"]["simulations"]
    (s_label, s_t), (l_label, l_t) = times.items()
    return ["## `monolithic-fsi validate` (the paper's protocol, " + f"{sims} simulations; warm wall cache)\n",
            "| engine | total (s) | / serial |", "|---|---|---|",
            f"| {s_label} | {s_t:.1f} | 1.00 |", f"| {l_label} | {l_t:.1f} | {l_t / s_t:.2f} |",
            f"\ngoal: {GOAL_VALIDATE_S:.0f} s on 2 cores: {'met' if l_t <= GOAL_VALIDATE_S else 'not met'} "
            f"({l_t:.1f} s; speed-up {s_t / l_t:.2f}x)\n"]


def sweep_figures(args, tmp: Path) -> list[str]:
    """Throughput of the sweep engine with 1 and 2 workers (bench_sweep.measure: 8 small points)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_sweep import SMALL, measure

    from monolithic_fsi.studies.sweep import grid_design, prepare_sweep

    sweep = prepare_sweep(args.scene, SMALL + list(args.overrides),
                          grid_design([("loading.P_ext", [f"{10 * i:g}" for i in range(8)])]))
    rows = [measure(sweep, w, tmp, lambda m: None, 1 if args.quick else 2) for w in (1, 2)]
    one, two = rows
    return ["## sweep throughput (8 small points: " + " ".join(SMALL) + ")\n",
            "| workers | sweep (s) | points/s | vs 1 worker |", "|---|---|---|---|"] + [
        f"| {r['workers']} | {r['time_s']:.2f} | {r['rate']:.2f} | {r['rate'] / one['rate']:.2f} |" for r in rows] + [
        f"\ngoal: close to 2x with 2 workers: {two['rate'] / one['rate']:.2f}x\n"]


def lead_figures(args, tmp: Path) -> list[str]:
    """The figures of issue 14 parts 2-4, printed after the others: the default method against the
    segregated scheme, ``validate`` against its serial time, sweep throughput with 1 and 2 workers
    (the last two not with --quick: about two minutes)."""
    lines = method_figures(args)
    if not args.quick:
        lines += validate_figures(args, tmp) + sweep_figures(args, tmp)
    return lines


# --------------------------------------------------------------------------- report

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", nargs="?", default=None, help="scene file or built-in name (default: the replica)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--repeats", type=int, default=3, help="timings are the median of this many (default 3)")
    ap.add_argument("--quick", action="store_true", help="only the scene's outputs end to end, one repeat")
    ap.add_argument("--before", metavar="DIR", default=None,
                    help="also time `run` with the package of this source tree (e.g. `git archive HEAD~1 | tar -x -C "
                         "DIR`): before/after ratios in the same run")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats = 1
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# speed benchmark: {args.scene or 'replica'} {' '.join(args.overrides)}; {os.cpu_count()} cores, "
          f"load average {load:.2f} at the start; medians of {args.repeats}\n")
    with tempfile.TemporaryDirectory(prefix="mfsi-bench-") as tmpdir:
        tmp = Path(tmpdir)

        rows = end_to_end(args, tmp)
        print("## `monolithic-fsi run`, from the command to its files\n")
        print("| outputs | cache | total (s) | solve (s) | overhead (s) | overhead / total | total / warm total |")
        print("|---|---|---|---|---|---|---|")
        for r in rows:
            warm = next(w["total"] for w in rows if w["outputs"] == r["outputs"] and w["cache"] == "warm")
            over = r["total"] - r["solve"]
            state = f"before ({args.before})" if r["cache"] == "before" else r["cache"]
            print(f"| {r['outputs']} | {state} | {r['total']:.2f} | {r['solve']:.2f} | {over:.2f} | "
                  f"{over / r['total']:.2f} | {r['total'] / warm:.2f} |")
        first = next(r for r in rows if r["cache"] == "warm")
        over = (first["total"] - first["solve"]) / first["total"]
        print(f"\ngoal (warm cache, the scene's outputs): total <= {GOAL_TOTAL_S:.1f} s: "
              f"{'met' if first['total'] <= GOAL_TOTAL_S else 'not met'} ({first['total']:.2f} s); overhead < "
              f"{GOAL_OVERHEAD:.2f} of the total: {'met' if over < GOAL_OVERHEAD else 'not met'} ({over:.2f})\n")

        b = builds(args, tmp)
        print(f"## the wall's build ({b['element']})\n")
        print("| build | time (s) | / warm |\n|---|---|---|")
        for label, key in (("WallModel cold (assembled, factorized, stored)", "wall_cold"),
                           ("WallModel warm (read, factorized)", "wall_warm"),
                           ("build(scene) cold (wall, probes, gap; flow model)", "scene_cold"),
                           ("build(scene) warm", "scene_warm")):
            print(f"| {label} | {b[key]:.3f} | {b[key] / b['wall_warm' if key.startswith('wall') else 'scene_warm']:.1f} |")
        print("\nwarm WallModel: " + ", ".join(f"{k} {v:.3f} s" for k, v in b["timings"].items() if k != "factor_check_residual"))
        if "assembly_loop" in b:
            print(f"assembly of the mixed forms: scikit-fem's loop {b['assembly_loop']:.3f} s, vectorized "
                  f"{b['assembly_vectorized']:.3f} s: {b['assembly_loop'] / b['assembly_vectorized']:.1f}x\n")

        print("## imports (fresh interpreter each)\n")
        rows_i = imports(args)
        base = rows_i[0][1]
        print("| import | process (s) | beyond the interpreter (s) |\n|---|---|---|")
        for label, t in rows_i:
            print(f"| {label} | {t:.3f} | {t - base:.3f} |")
        print()

        m = march(args)
        nx, ny = m["grid"]
        per = m["kernel"] / m["marches"]
        print(f"## one RNSP march ({nx} x {ny}), the {m['marches']} marches of one solve replayed\n")
        print(f"- kernel: {1e3 * per:.3f} ms a march; {m['iterations'] / m['marches'] / (nx - 1):.2f} station Newton "
              f"iterations a station; {1e9 * m['kernel'] / m['node_iterations']:.2f} ns a node iteration")
        gflops = FLOPS_PER_NODE_ITERATION * m["node_iterations"] / m["kernel"] / 1e9
        print(f"- arithmetic: {FLOPS_PER_NODE_ITERATION} flops a node iteration, "
              f"{FLOPS_PER_NODE_ITERATION * m['node_iterations'] / m['marches'] / 1e6:.2f} Mflop a march: "
              f"{gflops:.2f} GFlop/s (one core; the forward sweep is a recurrence through a division)")
        print(f"- around the kernel (RNSP._march: scaling, arrays, dispatch): "
              f"{1e6 * (m['wrapped'] - m['kernel']) / m['calls']:.1f} us a call of {m['marches'] / m['calls']:.1f} "
              f"slices, {(m['wrapped'] - m['kernel']) / m['kernel']:.1%} of the kernel")
        print(f"- in the coupled solve: {m['fluid_marches']} marches, kernel {m['in_solve_kernel']:.3f} s of the solve's "
              f"{m['solve']:.3f} s ({m['in_solve_kernel'] / m['solve']:.0%}); the flow solves' Python around the kernel "
              f"(root find, result arrays, separation points) "
              f"{1e6 * (m['in_solve_flow'] - m['in_solve_kernel']) / m['fluid_marches']:.0f} us a march, "
              f"{(m['in_solve_flow'] - m['in_solve_kernel']) / m['in_solve_kernel']:.1%} of the kernel\n")

        for line in lead_figures(args, tmp):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
