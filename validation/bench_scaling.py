"""What scales is not assembled (issue 24 item 3): the cost of a run at a new E or h_c0 against a
repeated run, and of the accurate preset's wall cold against warm, as ratios measured in this one
run (docs/speed.md has a measured table and what it means).

1. A run at a new wall.E against a repeated run (the same scene again), in one process (build +
   solve: the wall read from the cache, its factor kept in the process, the gap compliance's
   response columns read; only the gap compliance at the new E is computed) and end to end
   (``python -m monolithic_fsi run replica --set wall.E=... --set output.png=false --set
   output.vtu=false -q``, a new process: the entry read and factorised either way). Goal <= 1.2.
2. The same for a new geometry.h_c0 (the window translated: the same wall entry, probe lines and
   response columns; the gap compliance keyed by h_c0 is computed).
3. The accurate preset's wall (30 x 20 x 2 Q2-Q1, 20 slices) cold (an empty cache) against warm,
   end to end, with the parts of the cold build (assembly, factorization, load operators, probe
   lines, store) from one in-process build. Goal <= 2. The default scene's cold and warm runs too
   (its cold run solves the 410 response columns of the gap compliance).

Every figure is the median of ``--repeats``; the runs of a comparison are interleaved (a busy
machine slows both alike), in a private MFSI_CACHE_DIR (a temporary directory); the load average
is printed at the start and the end. Each run has its wall time and its CPU time (user + system:
``time.process_time`` in the process, ``getrusage`` of a finished subprocess), which other work
sharing the cores moves less; the goals are judged on the CPU time. ``--before DIR``: also the end-to-end ratios of the package
in DIR (a copy of the source before this work), in its own cache directory.

    python validation/bench_scaling.py [--repeats 3] [--before DIR] [--skip-accurate]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GOAL_NEW_PARAMETER = 1.2  # issue 24: a run at a new E (or h_c0) within 1.2 x a repeated run
GOAL_COLD = 2.0  # issue 24: the accurate preset's cold run within 2 x its warm run
E0, HC0 = 1.68e6, 1.84e-3  # the replica's (scene/builtin/replica.toml)
QUIET = ["output.png=false", "output.vtu=false"]


def median(values) -> float:
    return float(statistics.median(values))


def load() -> str:
    return "load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())


def env_with(cache_dir: Path, source: str | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("MFSI_NO_CACHE", "MFSI_CACHE_DIR")}
    env["MFSI_CACHE_DIR"] = str(cache_dir)
    env.setdefault("MPLBACKEND", "Agg")
    if source:
        env["PYTHONPATH"] = os.pathsep.join([str(Path(source).resolve()), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def cli_run(overrides, out: Path, cache_dir: Path, preset: str | None = None, source: str | None = None) -> tuple:
    """(seconds from the command to its files, the run's totals: its solve's wall time, marches,
    iterations) of one ``run replica`` (a subprocess, outside the repository so that ``python -m``
    imports the package of ``source`` or the installed one)."""
    cmd = [sys.executable, "-m", "monolithic_fsi", "run", "replica", "-q", "--output-dir", str(out)]
    cmd += (["--preset", preset] if preset else []) + [a for o in QUIET + overrides for a in ("--set", o)]
    c0 = children_cpu()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env_with(cache_dir, source), capture_output=True, text=True, cwd=out.parent)
    total = time.perf_counter() - t0
    cpu = children_cpu() - c0
    if proc.returncode not in (0, 3):
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    name = next(out.glob("*.manifest.json")).name.removesuffix(".manifest.json")
    return total, cpu, json.loads((out / f"{name}.json").read_text())["totals"]


def children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes: a run's own work, less moved by
    what else the machine runs than its wall time (several benchmarks share 2 cores)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


# --------------------------------------------------------------------------- 1, 2: in one process

def in_process(args, tmp: Path) -> dict:
    """Build + solve of the replica in this process: repeated, at a new E, at a new h_c0."""
    os.environ["MFSI_CACHE_DIR"] = str(tmp / "in-process")
    os.environ.pop("MFSI_NO_CACHE", None)
    from monolithic_fsi.case.build import build
    from monolithic_fsi.case.simulation import solve
    from monolithic_fsi.scene import load_scene

    def run(overrides):
        t0, c0 = time.perf_counter(), time.process_time()
        models = build(load_scene(None, QUIET + overrides))
        t1, c1 = time.perf_counter(), time.process_time()
        res = solve(models)
        model = models.wall.model
        return ((time.perf_counter() - t0, time.process_time() - c0, t1 - t0, c1 - c0),
                {"assembled": "assemble" in model.timings, "factorized": not model.factor_reused,
                 "marches": res.totals.fluid_marches})

    run([f"wall.E={E0!r}"])  # fills the cache (and numba's)
    figures = {"repeated": [], "new E": [], "new h_c0": []}
    info = {}
    for r in range(args.repeats):
        for label, overrides in (("repeated", [f"wall.E={E0!r}"]), ("new E", [f"wall.E={E0 * (1 + 0.013 * (r + 1))!r}"]),
                                 ("new h_c0", [f"geometry.h_c0={HC0 * (1 + 0.011 * (r + 1))!r}"])):
            f, i = run(overrides)
            figures[label].append(f)
            info[label] = i
    names = ("wall", "cpu", "build wall", "build cpu")
    return {"figures": {k: {n: median([f[j] for f in v]) for j, n in enumerate(names)} for k, v in figures.items()},
            "info": info}


# --------------------------------------------------------------------------- 1, 2: end to end

def end_to_end(args, tmp: Path, source: str | None, tag: str) -> dict:
    cache = tmp / f"cli-{tag}"
    cli_run([f"wall.E={E0!r}"], tmp / f"prime-{tag}", cache, source=source)
    times = {"repeated": [], "new E": [], "new h_c0": []}
    cpu = {k: [] for k in times}
    outside = {k: [] for k in times}
    marches = {}
    for r in range(args.repeats):
        for label, overrides in (("repeated", [f"wall.E={E0!r}"]), ("new E", [f"wall.E={E0 * (1 + 0.017 * (r + 1))!r}"]),
                                 ("new h_c0", [f"geometry.h_c0={HC0 * (1 + 0.007 * (r + 1))!r}"])):
            total, c, totals = cli_run(overrides, tmp / f"{tag}-{label.replace(' ', '_')}-{r}", cache, source=source)
            times[label].append(total)
            cpu[label].append(c)
            outside[label].append(total - totals["wall_time_s"])
            marches[label] = totals["fluid_marches"]
    return {"times": {k: median(v) for k, v in times.items()}, "cpu": {k: median(v) for k, v in cpu.items()},
            "outside": {k: median(v) for k, v in outside.items()}, "marches": marches}


# --------------------------------------------------------------------------- 3: the accurate wall

def cold_warm(args, tmp: Path, source: str | None, tag: str, preset: str | None) -> dict:
    """Median (wall, cpu) of ``run replica`` with an empty cache (cold) and a filled one (warm)."""
    name = f"{preset or 'default'}-{tag}"
    warm = tmp / f"warm-cache-{name}"
    cli_run([], tmp / f"prime-{name}", warm, preset, source)
    runs = {"cold": [], "warm": []}
    for r in range(args.repeats):
        runs["cold"].append(cli_run([], tmp / f"cold-{name}-{r}", tmp / f"cold-cache-{name}-{r}", preset, source))
        runs["warm"].append(cli_run([], tmp / f"warm-{name}-{r}", warm, preset, source))
    return {k: {"wall": median([x[0] for x in v]), "cpu": median([x[1] for x in v])} for k, v in runs.items()}


def accurate_parts(tmp: Path) -> dict:
    """The parts of a cold and a warm in-process build of the accurate wall (one build each)."""
    os.environ["MFSI_CACHE_DIR"] = str(tmp / "acc-parts")
    os.environ.pop("MFSI_NO_CACHE", None)
    from monolithic_fsi.case.build import build
    from monolithic_fsi.scene import load_scene
    from monolithic_fsi.wall import elasticity

    scene = load_scene(None, QUIET, preset="accurate")
    out = {}
    for label in ("cold", "warm"):
        elasticity._FACTORS.clear()  # as in a new process
        t0 = time.perf_counter()
        models = build(scene)
        total = time.perf_counter() - t0
        model = models.wall.model
        out[label] = {"build": total, **{k: v for k, v in model.timings.items() if not k.startswith("factor_check")},
                      "cache MB": sum(p.stat().st_size for p in Path(os.environ["MFSI_CACHE_DIR"]).rglob("*.npz")) / 1e6}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3, help="timings are the median of this many (default 3)")
    ap.add_argument("--before", metavar="DIR", default=None,
                    help="a source tree (with monolithic_fsi/) of the package before this work: its end-to-end ratios too")
    ap.add_argument("--skip-accurate", action="store_true", help="without the accurate preset's cold/warm runs")
    args = ap.parse_args(argv)
    print(f"bench_scaling: {args.repeats} repeats, medians; start: {load()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="mfsi-bench-scaling-") as d:
        tmp = Path(d)
        ip = in_process(args, tmp)
        F = ip["figures"]
        print("\n1-2. in one process: build + solve, s (wall, cpu), and the build alone (wall, cpu):")
        for label in ("repeated", "new E", "new h_c0"):
            f, g, i = F[label], F["repeated"], ip["info"][label]
            print(f"  {label:9s} {f['wall']:6.3f} {f['cpu']:6.3f}  ratio {f['wall'] / g['wall']:4.2f} {f['cpu'] / g['cpu']:4.2f}"
                  f"   build {f['build wall']:6.3f} {f['build cpu']:6.3f}  ratio {f['build wall'] / g['build wall']:4.2f} "
                  f"{f['build cpu'] / g['build cpu']:4.2f}   (assembled: {i['assembled']}, factorized: "
                  f"{i['factorized']}, marches: {i['marches']})")
        rows = [("this code", end_to_end(args, tmp, None, "new"))]
        if args.before:
            rows.append(("before", end_to_end(args, tmp, args.before, "before")))
        print("\n1-2. end to end (python -m monolithic_fsi run replica ... -q), s: wall, cpu (the child's user + system), "
              "the wall time outside the solve (total less the solve's own wall time); ratios to the repeated run:")
        for tag, r in rows:
            for label in ("repeated", "new E", "new h_c0"):
                T, C, O = (r[k][label] / r[k]["repeated"] for k in ("times", "cpu", "outside"))
                print(f"  {tag:10s} {label:9s} wall {r['times'][label]:7.3f}  cpu {r['cpu'][label]:7.3f}  outside "
                      f"{r['outside'][label]:6.3f}   ratios {T:4.2f} {C:4.2f} {O:4.2f}   marches {r['marches'][label]}")
        r = rows[0][1]
        ok = all(r[k]["new E"] / r[k]["repeated"] <= GOAL_NEW_PARAMETER and
                 r[k]["new h_c0"] / r[k]["repeated"] <= GOAL_NEW_PARAMETER for k in ("cpu",))
        print(f"  goal: new E, new h_c0 <= {GOAL_NEW_PARAMETER} x repeated (cpu): {'met' if ok else 'NOT met'}")
        if not args.skip_accurate:
            acc = [("this code", "accurate", cold_warm(args, tmp, None, "new", "accurate")),
                   ("this code", "default", cold_warm(args, tmp, None, "new", None))]
            if args.before:
                acc += [("before", "accurate", cold_warm(args, tmp, args.before, "before", "accurate")),
                        ("before", "default", cold_warm(args, tmp, args.before, "before", None))]
            print("\n3. cold (an empty cache) and warm end to end, s: the accurate preset (30 x 20 x 2 Q2-Q1 wall, 20 "
                  "slices) and the default scene (its gap compliance: 410 solves cold):")
            for tag, preset, r in acc:
                c, w = r["cold"], r["warm"]
                print(f"  {tag:10s} {preset:9s} cold wall {c['wall']:7.3f} cpu {c['cpu']:7.3f}   warm wall {w['wall']:7.3f} "
                      f"cpu {w['cpu']:7.3f}   cold / warm {c['wall'] / w['wall']:4.2f} (cpu {c['cpu'] / w['cpu']:4.2f})")
            c, w = acc[0][2]["cold"], acc[0][2]["warm"]
            print(f"  goal: cold <= {GOAL_COLD} x warm: {'met' if max(c['wall'] / w['wall'], c['cpu'] / w['cpu']) <= GOAL_COLD else 'NOT met'}")
            parts = accurate_parts(tmp)
            print("  its build in one process (one build each; the parts of WallModel.timings), s:")
            for label, p in parts.items():
                print(f"  {label:5s} " + ", ".join(f"{k} {v:.3f}" for k, v in p.items()))
    print(f"\nend: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
