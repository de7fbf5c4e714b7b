"""Benchmark: the cost of the sweep points that cannot converge against those that converge, same scene.

The scene (default: the built-in replica with the overrides of SWEEP_CASE, whose inspiratory ramps
the default method cannot finish past about -2000 Pa) is solved at the inlet pressures of
``--points`` (each a load ramp to Pe_max, as a sweep over Pe_max does) on the same built models (one
wall factorization and one gap compliance of the model Jacobian, both built before the timing;
each point from a cold start). Every point runs with the fail-fast settings off (``before``:
coupling.march_budget, coupling.divergence_factor and coupling.stagnation_window at 0) and at their
defaults (``after``), in the same run (``--variant`` adds other values). Prints each point's wall
time, fluid marches, evaluations of the fixed-point map and outcome (the test that stopped a
failing point), then per settings the mean cost of the converging and of the failing points and
the ratios failing / converging (mean, and the costliest failing point against the mean
converging one). Print only: no timed assertion.

    python validation/bench_failfast.py [SCENE] [--points -3000,-2500,...] [--repeat 1]
                                        [--set section.key=value ...] [--variant NAME:key=value,...]

The ramp's algorithmic changes that come with the fail-fast keys (a cut keeps the sub-steps it
solved; RNSP's cold restart and its global Newton's trial) are in both rows: docs/coupling.md
("Failing fast") has the numbers of the code before them too.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace
from statistics import mean

from monolithic_fsi.case.build import build
from monolithic_fsi.case.simulation import solve
from monolithic_fsi.coupling.settings import CATALOGUE, CouplingCommon
from monolithic_fsi.foundation.errors import SolverError
from monolithic_fsi.scene import load_scene, with_values

# Half the latex's E under a constant outlet (Ps = 0) in 4 load steps, the latex free to cross the
# plate (no contact): the expiratory ramps converge, the inspiratory ones to -1500 Pa converge and
# those to -2000 Pa and beyond stop (the gap closes or the coupling stagnates): docs/coupling.md.
SWEEP_CASE = ["wall.E=8.4e5", "loading.outlet='constant'", "loading.Ps=0", "loading.steps=4", "wall.contact='none'"]
POINTS = (-3000.0, -2500.0, -2000.0, -1500.0, -1000.0, 1000.0, 2000.0, 3000.0)
OFF = {"march_budget": 0, "divergence_factor": 0.0, "stagnation_window": 0}


def defaults() -> dict:
    """The fail-fast keys at their defaults."""
    common = {f.name: f.default for f in CouplingCommon.__dataclass_fields__.values()}
    return {k: common[k] if k in common else CATALOGUE[k].default for k in OFF}


def parse_variant(text: str, base: dict) -> tuple[str, dict]:
    """(name, keys) of ``NAME:key=value,...``: the defaults with those keys changed."""
    name, _, pairs = text.partition(":")
    keys = dict(base)
    for pair in filter(None, pairs.split(",")):
        key, _, value = pair.partition("=")
        if key not in OFF:
            raise SystemExit(f"--variant {text!r}: {key!r} is not one of {', '.join(OFF)}")
        keys[key] = type(OFF[key])(float(value))
    return name, keys


def run_point(models, scene, Pe_max: float, keys: dict) -> dict:
    """One point from a cold start: its wall time, marches, evaluations and outcome."""
    sc = with_values(scene, loading={"Pe_max": Pe_max}, coupling=keys)
    problem = models.problem.fresh()
    fresh = replace(models, problem=problem, scene=sc)
    t0 = time.perf_counter()
    try:
        result = solve(fresh, sc.load_steps(), sc.coupling)
        ok, outcome = True, f"converged ({sum(s.load_cuts for s in result.steps)} cut(s))"
    except SolverError as exc:
        ok, outcome = False, f"{str(exc).split('; ', 1)[0]}: {exc.reason[:100]}"
    return dict(time=time.perf_counter() - t0, marches=problem.counters.fluid_marches,
                G=problem.counters.G_calls, ok=ok, outcome=outcome)


def best_of(models, scene, Pe_max: float, keys: dict, repeat: int) -> dict:
    runs = [run_point(models, scene, Pe_max, keys) for _ in range(repeat)]
    return min(runs, key=lambda r: r["time"])


def summary(label: str, runs: list[dict]) -> str:
    good, bad = [r for r in runs if r["ok"]], [r for r in runs if not r["ok"]]
    if not good or not bad:
        return f"{label}: {len(good)} converging and {len(bad)} failing point(s): no ratio"
    tg, tb = mean(r["time"] for r in good), mean(r["time"] for r in bad)
    mg, mb = mean(r["marches"] for r in good), mean(r["marches"] for r in bad)
    return (f"{label}: {len(good)} converging points, mean {tg:.2f} s and {mg:.0f} marches; {len(bad)} failing, mean "
            f"{tb:.2f} s and {mb:.0f} marches; failing / converging: wall time {tb / tg:.2f} (the costliest "
            f"failing point {max(r['time'] for r in bad) / tg:.2f}), fluid marches {mb / mg:.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", nargs="?", default=None)
    ap.add_argument("--points", default=",".join(f"{p:g}" for p in POINTS), help="the Pe_max of the points (Pa)")
    ap.add_argument("--repeat", type=int, default=1, help="solves of each point, the fastest kept")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--variant", action="append", default=[], help="NAME:key=value,... (fail-fast keys)")
    args = ap.parse_args(argv)
    points = [float(p) for p in args.points.split(",")]
    base = SWEEP_CASE if args.scene is None else []
    scene = load_scene(args.scene, base + args.overrides)
    t0 = time.perf_counter()
    models = build(scene)
    t1 = time.perf_counter()
    if models.problem.size:
        models.wall.gap_compliance(scene.loading.P_ext)
    after = defaults()
    print(f"# failing fast: {scene.name} {' '.join(base + args.overrides)}; method {scene.coupling.method}, "
          f"{scene.loading.steps} steps, max_cuts {scene.coupling.max_cuts}, max_iterations "
          f"{scene.coupling.max_iterations}; flow {scene.flow.model} {scene.flow.nx} x {scene.flow.ny}, "
          f"{scene.geometry.slices} slices (build {t1 - t0:.1f} s, gap compliance {time.perf_counter() - t1:.1f} s, "
          "both outside the timing)")
    print(f"# before: {OFF}; after (the defaults): {after}\n")
    print("| settings | Pe_max (Pa) | wall time (s) | fluid marches | G evaluations | outcome |")
    print("|---|---|---|---|---|---|")
    lines = []
    for label, keys in [("before", OFF), ("after", after)] + [parse_variant(v, after) for v in args.variant]:
        runs = []
        for pe in points:
            r = best_of(models, scene, pe, keys, args.repeat)
            runs.append(r)
            print(f"| {label} | {pe:g} | {r['time']:.2f} | {r['marches']} | {r['G']} | {r['outcome']} |", flush=True)
        lines.append(summary(label, runs))
    print()
    for line in lines:
        print(line)
    print(f"\ntotal benchmark time {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
