"""The monolithic Newton system over the finite-strain wall against the nested forms (issue 15,
part 2): one ramp of the default replica (RNSP 100 x 140, 5 slices, 8 load steps to 800 Pa) with
wall.kinematics = "finite", per coupling method, in one process; prints wall time, its ratio to
Newton's, coupling iterations, the wall's nonlinear solves / Newton iterations / factorizations,
fluid marches and the largest difference of A_c from Newton's ramp.

    python validation/bench_newton.py [P_EXT ...]      (default: 300 700)
"""
from __future__ import annotations

import argparse
import os
import time

from monolithic_fsi.case.build import build
from monolithic_fsi.case.simulation import solve
from monolithic_fsi.scene import load_scene

METHODS = {
    "monolithic, inner newton": ["coupling.method='monolithic'", "coupling.inner='newton'", "coupling.jacobian='none'"],
    "iqnils + model Jacobian (default)": ["coupling.method='iqnils'"],
    "iqnils": ["coupling.method='iqnils'", "coupling.jacobian='none'"],
    "monolithic, inner iqnils": ["coupling.method='monolithic'", "coupling.jacobian='none'"],
    "segregated (it = 40)": ["coupling.method='segregated'", "coupling.iterations=40"],
}
CV = 1e-7  # m, every method


def main(p_exts) -> None:
    print(f"load average at the start: {os.getloadavg()[0]:.2f} (2 cores)")
    for P in p_exts:
        print(f"\nP_ext = {P:g} Pa, finite wall, cv = {CV:g} m")
        print("| method | wall time (s) | / Newton's | coupling iterations | wall nonlinear solves / Newton its / "
              "factorizations | fluid marches | nested fallbacks | max |A_c - A_c(Newton)| (mm^2) |")
        print("|---|---|---|---|---|---|---|---|")
        ref = None
        for name, ov in METHODS.items():
            scene = load_scene(None, ['wall.kinematics="finite"', "wall.contact='none'", f"loading.P_ext={P!r}",
                                      f"coupling.cv={CV!r}"] + ov)
            models = build(scene)
            wall = models.wall
            t0 = time.perf_counter()
            res = solve(models)
            t = time.perf_counter() - t0
            A = [s.A_c for s in res.steps]
            ref = ref or (t, A)
            dA = max(abs(a - b) for a, b in zip(A, ref[1])) * 1e6
            ok = all(s.converged for s in res.steps)
            print(f"| {name}{'' if ok else ' (not all steps converged)'} | {t:.2f} | {t / ref[0]:.2f} | "
                  f"{res.totals.iterations} | {wall.nonlinear_solves} / {wall.newton_iterations} / "
                  f"{wall.hyper.counts['factorizations']} | {res.totals.fluid_marches} | "
                  f"{res.totals.monolithic_fallbacks} | {dA:.1e} |")
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("p_ext", nargs="*", type=float, default=[300.0, 700.0], help="P_ext (Pa) of the ramps")
    main(parser.parse_args().p_ext)
