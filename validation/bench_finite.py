"""Where a finite-strain replica ramp's time goes, and what it costs against the linear wall
(issue 24, items 1-2): every figure measured in this one run, as ratios on the same machine state.

One ramp of the default replica (RNSP 100 x 140, 5 slices, 8 load steps to 800 Pa, the default
coupling IQN-ILS with the model Jacobian), in one process, with a private warm wall cache (a first
untimed pass of each case fills it): the linear wall (``wall.kinematics = "small"``), the finite
wall with its default nonlinear solver (``wall.nonlinear_solver = "chord"``) and with Newton
every solve (``"newton"``, the solver before the chord). The cases are interleaved ``--repeats``
times; the figures are medians. Printed: CPU time (process time: the BLAS threads count) and wall
time per ramp and their ratios to the linear wall's; the finite wall's split (residual evaluations,
tangent assemblies, factorizations, and their counts; the flow solves' time); coupling iterations; the
largest difference of A_c along the ramp from the Newton-solved ramp's (relative).

    python validation/bench_finite.py [--repeats 3] [--set section.key=value ...] [--cold]

``--cold`` also times one ramp of each finite case with an empty cache (the rest state, the gap
compliance and the contact's point compliance solved, not read).
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

CASES = {
    "linear wall (small)": ["wall.kinematics='small'"],
    "finite wall, chord (default)": ["wall.kinematics='finite'", "wall.nonlinear_solver='chord'"],
    "finite wall, Newton every solve": ["wall.kinematics='finite'", "wall.nonlinear_solver='newton'"],
}
GOAL_RATIO = 3.0  # issue 24: finite / linear CPU per replica ramp at most 3x


def ramp(overrides: list[str]) -> dict:
    """One ramp on a new build: CPU and wall time of the solve, counts, the A_c curve."""
    from monolithic_fsi.case.build import build
    from monolithic_fsi.case.simulation import solve
    from monolithic_fsi.scene import load_scene

    models = build(load_scene(None, overrides))
    wall, problem = models.wall, models.problem
    hyper = getattr(wall, "hyper", None)
    clock = getattr(problem.flow, "clock", None)  # RNSP's MarchClock
    flow0 = clock.solve_seconds if clock is not None else 0.0
    c0, t0 = time.process_time(), time.perf_counter()
    res = solve(models)
    out = {"cpu": time.process_time() - c0, "wall": time.perf_counter() - t0, "A_c": [s.A_c for s in res.steps],
           "iterations": res.totals.iterations, "marches": res.totals.fluid_marches,
           "flow_s": clock.solve_seconds - flow0 if clock is not None else float("nan"),
           "converged": all(s.converged for s in res.steps)}
    if hyper is not None:
        out.update({f"t_{k}": v for k, v in hyper.timings.items()})
        out.update({f"n_{k}": v for k, v in hyper.counts.items()})
    models.problem.wall.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--cold", action="store_true", help="also one ramp of each finite case with an empty cache")
    args = ap.parse_args(argv)
    print(f"load average at the start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    extra = [o for o in args.overrides]
    with tempfile.TemporaryDirectory(prefix="mfsi_bench_finite_") as tmp:
        os.environ.pop("MFSI_NO_CACHE", None)
        os.environ["MFSI_CACHE_DIR"] = tmp
        cold = {}
        for name, ov in CASES.items():  # fills the cache (and, with --cold, is the cold figure)
            cold[name] = ramp(ov + extra)
        runs = {name: [] for name in CASES}
        for _ in range(args.repeats):
            for name, ov in CASES.items():
                runs[name].append(ramp(ov + extra))
    med = {name: {k: statistics.median(r[k] for r in rs) for k in rs[0] if isinstance(rs[0][k], (int, float))}
           for name, rs in runs.items()}
    base = med["linear wall (small)"]
    ref = runs["finite wall, Newton every solve"][0]["A_c"]
    print(f"\nwarm cache, medians of {args.repeats} interleaved ramps")
    print("| case | CPU (s) | / linear | wall (s) | / linear | coupling its | marches | flow solves (s) | "
          "max |dA_c| / A_c vs Newton | all converged |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, rs in runs.items():
        m = med[name]
        dA = max(abs(a - b) / abs(b) for a, b in zip(rs[0]["A_c"], ref)) if "finite" in name else float("nan")
        print(f"| {name} | {m['cpu']:.2f} | {m['cpu'] / base['cpu']:.2f} | {m['wall']:.2f} | "
              f"{m['wall'] / base['wall']:.2f} | {m['iterations']:.0f} | {m['marches']:.0f} | {m['flow_s']:.2f} | "
              f"{dA:.1e} | {all(r['converged'] for r in rs)} |")
    print("\nthe finite wall's split (medians; seconds of wall time, counts)")
    print("| case | residuals (s / n) | tangents (s / n) | factorizations (s / n) | Newton its | chord its | "
          "chord solves / fallbacks |")
    print("|---|---|---|---|---|---|---|")
    for name, m in med.items():
        if "t_residual" not in m:
            continue
        print(f"| {name} | {m['t_residual']:.2f} / {m['n_residuals']:.0f} | {m['t_tangent']:.2f} / "
              f"{m['n_tangents']:.0f} | {m['t_factor']:.2f} / {m['n_factorizations']:.0f} | {m['n_newton']:.0f} | "
              f"{m['n_chord']:.0f} | {m['n_chord_solves']:.0f} / {m['n_chord_fallbacks']:.0f} |")
    chord = med["finite wall, chord (default)"]["cpu"] / base["cpu"]
    print(f"\nfinite (chord) / linear CPU per ramp: {chord:.2f} (goal <= {GOAL_RATIO:g}: "
          f"{'met' if chord <= GOAL_RATIO else 'not met'})")
    if args.cold:
        print("\ncold cache (one ramp each, the first of the run)")
        for name, r in cold.items():
            print(f"  {name}: CPU {r['cpu']:.2f} s, wall {r['wall']:.2f} s")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
