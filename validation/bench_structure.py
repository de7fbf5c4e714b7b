"""Benchmark and studies of the structural model (prints; no timed asserts).

    python validation/bench_structure.py [--quick] [--skip-window] [--skip-locking]

Sections:
  1. factorisation time, one load+solve time, factor memory, per mesh and element;
  2. dense interface compliance C = P K^-1 G: build and apply times, crossover with the
     per-iteration factor solve;
  3. locking table: centre deflection of the replica window (E = 1.68 MPa, nu = 0.499,
     e = 0.3 mm, P_ext = 100 Pa) per element / layers, against a converged Q2-Q1 reference;
  4. window default-size study: centre deflection and the A_c change over the window.
Numbers go to docs/structure.md.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from monolithic_fsi.scene import load_scene  # noqa: E402
from monolithic_fsi.wall.elasticity import Material, WallModel  # noqa: E402
from monolithic_fsi.wall.mesh import shell_mesh  # noqa: E402
from monolithic_fsi.wall.registry import mesh_spec  # noqa: E402


WINDOW_B = 9.5e-3  # m: the window half-width of the measurements in docs/structure.md (the scene's is 9 mm)


def paper_mesh_spec(**changes):
    """The replica's window on the paper's layout (15 x 10 x 1 hexahedra) with b = WINDOW_B, other
    counts or sizes by ``changes``."""
    return mesh_spec(load_scene(), **{"n_circ": 15, "n_axial": 10, "n_thick": 1, "b": WINDOW_B, **changes})

E, NU, P_EXT = 1.68e6, 0.499, 100.0


def best_of(fn, n=5):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def slice_probe_points(w, spec, n_slices=5, nx=41):
    """Outer-surface points on n_slices lines z = z_k (slice centres), nx stations in x."""
    zk = -spec.b + (np.arange(n_slices) + 0.5) * 2 * spec.b / n_slices
    a = spec.R_outer * np.sin(spec.thetas[1])
    x = np.linspace(-0.999 * a, 0.999 * a, nx)
    X, Z = np.meshgrid(x, zk)
    return w.surface_points(X.ravel(), Z.ravel())


def build_wall(el, nc, na, nt):
    """The window mesh spec and its factorized wall for one benchmark case."""
    spec = paper_mesh_spec(n_circ=nc, n_axial=na, n_thick=nt)
    return spec, WallModel(shell_mesh(spec), Material(E, NU), el)


def bench_factor(cases):
    print("\n## 1. Factorisation and solve (SuperLU, SymmetricMode, MMD_AT_PLUS_A)")
    print(f"{'element':7s} {'mesh':>9s} {'DOFs':>7s} {'assemble s':>10s} {'factor s':>9s} "
          f"{'nnz(L+U)':>10s} {'MB':>7s} {'load+solve ms':>13s}")
    rows = []
    for el, nc, na, nt in cases:
        spec, w = build_wall(el, nc, na, nt)
        pq = np.full(w.quadrature_points().shape[1], 50.0)
        t = best_of(lambda: w.solve(w.water_load(P_EXT) + w.air_load_qp(pq)))
        r = dict(element=el, mesh=f"{nc}x{na}x{nt}", dofs=w.n_dofs,
                 assemble=w.timings["assemble"] + w.timings["load_operators"],
                 factor=w.timings["factorize"], nnz=w.factor_nnz, MB=w.factor_bytes / 1e6,
                 solve_ms=1e3 * t, fallback="factor_fallback" in w.timings)
        rows.append(r)
        print(f"{el:7s} {r['mesh']:>9s} {r['dofs']:7d} {r['assemble']:10.3f} {r['factor']:9.3f} "
              f"{r['nnz']:10d} {r['MB']:7.1f} {r['solve_ms']:13.2f}"
              + ("  (pivoting fallback)" if r["fallback"] else ""), flush=True)
    return rows


def bench_orderings(el, nc, na, nt):
    print(f"\n## 1b. SuperLU orderings on {el} {nc}x{na}x{nt}")
    _, w = build_wall(el, nc, na, nt)
    K = w.K[w.free][:, w.free].tocsc()
    b = w.water_load(P_EXT)[w.free]
    out = []
    for name, kw in [("MMD_AT_PLUS_A sym", dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                                options={"SymmetricMode": True})),
                     ("COLAMD sym", dict(permc_spec="COLAMD", diag_pivot_thresh=0.0,
                                         options={"SymmetricMode": True})),
                     ("COLAMD pivoting", dict(permc_spec="COLAMD")),
                     ("MMD_ATA pivoting", dict(permc_spec="MMD_ATA"))]:
        t0 = time.perf_counter()
        lu = spla.splu(K, **kw)
        tf = time.perf_counter() - t0
        ts = best_of(lambda: lu.solve(b))
        out.append(dict(ordering=name, factor=tf, nnz=lu.L.nnz + lu.U.nnz, solve_ms=1e3 * ts))
        print(f"{name:20s} factor {tf:7.3f} s  nnz {lu.L.nnz + lu.U.nnz:10d}  "
              f"solve {1e3 * ts:8.2f} ms", flush=True)
    return out


def bench_compliance(cases):
    print("\n## 2. Dense interface compliance vs factor solve per iteration")
    print("interface: u_y at 5 slices x 41 stations on the outer surface (205 rows); "
          "columns: outer quadrature-point pressures")
    print(f"{'element':7s} {'mesh':>9s} {'nq':>6s} {'build s':>8s} {'apply ms':>9s} "
          f"{'factor path ms':>14s} {'crossover iters':>15s}")
    rows = []
    for el, nc, na, nt in cases:
        spec, w = build_wall(el, nc, na, nt)
        P = w.probe(slice_probe_points(w, spec))[1::3]  # u_y rows only
        nq = w.quadrature_points().shape[1]
        pq = np.full(nq, 50.0)
        t0 = time.perf_counter()
        C = w.compliance(P)
        tb = time.perf_counter() - t0
        ta = best_of(lambda: C @ pq, 20)
        tf = best_of(lambda: P @ w.solve(w.air_load_qp(pq)), 5)
        gain = tf - ta
        cross = tb / gain if gain > 0 else float("inf")
        err = np.max(np.abs(C @ pq - P @ w.solve(w.air_load_qp(pq))))
        r = dict(element=el, mesh=f"{nc}x{na}x{nt}", nq=nq, build=tb, apply_ms=1e3 * ta,
                 factor_ms=1e3 * tf, crossover=cross, maxdiff=float(err))
        rows.append(r)
        print(f"{el:7s} {r['mesh']:>9s} {nq:6d} {tb:8.3f} {1e3 * ta:9.3f} {1e3 * tf:14.2f} "
              f"{cross:15.1f}   (|C p - P K^-1 G p| = {err:.1e} m)", flush=True)
    return rows


def centre(w):
    return float(-(w.probe(w.surface_points(0.0, 0.0)) @ w.solve(w.water_load(P_EXT)))[1])


def bench_locking(quick):
    print(f"\n## 3. Locking: centre deflection (mm), window a = 12 mm, b = {WINDOW_B * 1e3:g} mm, "
          f"E = {E / 1e6} MPa, nu = {NU}, P_ext = {P_EXT} Pa")
    ref_cases = [("q2q1", 15, 10, 1), ("q2q1", 30, 20, 1), ("q2q1", 45, 30, 1), ("q2q1", 30, 20, 2)]
    if not quick:
        ref_cases += [("q2q1", 60, 40, 1), ("hex2", 60, 40, 1)]
    cases = [("hex1", 15, 10, 1), ("hex1", 15, 10, 2), ("hex1", 15, 10, 4), ("hex2", 15, 10, 1),
             ("q2q1", 15, 10, 1), ("hex1", 30, 20, 1), ("hex1", 30, 20, 2), ("hex1", 30, 20, 4),
             ("hex1", 60, 40, 1), ("hex1", 60, 40, 4), ("hex2", 30, 20, 1), ("hex2", 15, 10, 2)]
    res = {}
    for c in dict.fromkeys(ref_cases + cases):
        el, nc, na, nt = c
        t0 = time.perf_counter()
        w = WallModel(shell_mesh(paper_mesh_spec(n_circ=nc, n_axial=na, n_thick=nt)),
                      Material(E, NU), el)
        res[c] = (centre(w), w.n_dofs, time.perf_counter() - t0)
        print(f"  {el} {nc}x{na}x{nt}: {1e3 * res[c][0]:.5f} mm  ({res[c][1]} DOFs, "
              f"{res[c][2]:.1f} s)", flush=True)
    ref_key = ("q2q1", 60, 40, 1) if not quick else ("q2q1", 45, 30, 1)
    ref = res[ref_key][0]
    print(f"reference {ref_key}: {1e3 * ref:.5f} mm")
    print(f"{'element':7s} {'mesh':>9s} {'DOFs':>7s} {'deflection mm':>13s} {'% of ref':>9s}")
    table = []
    for c, (d, n, t) in res.items():
        el, nc, na, nt = c
        table.append(dict(element=el, mesh=f"{nc}x{na}x{nt}", dofs=n, defl_mm=1e3 * d,
                          pct_ref=100 * d / ref, seconds=t))
        print(f"{el:7s} {nc}x{na}x{nt:<3d} {n:7d} {1e3 * d:13.5f} {100 * d / ref:9.1f}")
    return dict(reference=dict(case=list(ref_key), defl_mm=1e3 * ref), table=table)


def bench_window(quick, h=1.0e-3):
    hoop = P_EXT * 0.0245**2 / (E * 0.3e-3)
    print(f"\n## 4. Window study (Q2-Q1, in-plane h ~ {1e3 * h:.1f} mm, 1 layer; "
          f"Hex1 15x10x1 for comparison)")
    print(f"hoop P R^2/(E e) = {1e3 * hoop:.4f} mm, plane strain (1 - nu^2) x = "
          f"{1e3 * (1 - NU**2) * hoop:.4f} mm")
    print(f"{'a mm':>5s} {'b mm':>5s} {'q2q1 mm':>8s} {'/hoop':>6s} {'/pl.strain':>10s} "
          f"{'dA_c mm2':>9s} {'hex1-150 mm':>11s} {'hex1 dA_c':>9s}")
    rows = []
    As = (8e-3, 12e-3, 16e-3, 20e-3)
    Bs = (8e-3, 9.5e-3, 12e-3)
    if quick:
        As, Bs = (8e-3, 12e-3), (9.5e-3,)
    for a in As:
        for b in Bs:
            out = {}
            for el, nc, na in (("q2q1", max(15, round(2 * a / h)), max(10, round(2 * b / h))),
                               ("hex1", 15, 10)):
                w = WallModel(shell_mesh(paper_mesh_spec(a=a, b=b, n_circ=nc, n_axial=na)),
                              Material(E, NU), el)
                u = w.solve(w.water_load(P_EXT))
                z = np.linspace(-b, b, 201)
                d = -(w.probe(w.surface_points(np.zeros_like(z), z)) @ u)[1::3]
                out[el] = (float(d[100]), float(np.trapezoid(d, z)))
            r = dict(a_mm=1e3 * a, b_mm=1e3 * b, q2q1_mm=1e3 * out["q2q1"][0],
                     ratio_hoop=out["q2q1"][0] / hoop,
                     ratio_plane_strain=out["q2q1"][0] / ((1 - NU**2) * hoop),
                     dAc_mm2=1e6 * out["q2q1"][1], hex1_150_mm=1e3 * out["hex1"][0],
                     hex1_dAc_mm2=1e6 * out["hex1"][1])
            rows.append(r)
            print(f"{r['a_mm']:5.1f} {r['b_mm']:5.1f} {r['q2q1_mm']:8.4f} {r['ratio_hoop']:6.3f} "
                  f"{r['ratio_plane_strain']:10.3f} {r['dAc_mm2']:9.3f} {r['hex1_150_mm']:11.4f} "
                  f"{r['hex1_dAc_mm2']:9.3f}", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller meshes and fewer cases")
    ap.add_argument("--skip-window", action="store_true")
    ap.add_argument("--skip-locking", action="store_true")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = ap.parse_args(argv)
    cases = [("hex1", 15, 10, 1), ("hex1", 30, 20, 2), ("hex1", 60, 40, 4), ("hex2", 15, 10, 1),
             ("hex2", 30, 20, 1), ("q2q1", 15, 10, 1), ("q2q1", 30, 20, 1)]
    if not args.quick:
        cases += [("hex2", 60, 40, 1), ("q2q1", 45, 30, 1)]
    out = {"factor": bench_factor(cases)}
    out["orderings_hex2"] = bench_orderings("hex2", 30, 20, 1)
    ccases = [("hex1", 15, 10, 1), ("hex2", 15, 10, 1), ("q2q1", 15, 10, 1), ("hex1", 60, 40, 4),
              ("q2q1", 30, 20, 1)]
    out["compliance"] = bench_compliance(ccases)
    if not args.skip_locking:
        out["locking"] = bench_locking(args.quick)
    if not args.skip_window:
        out["window"] = bench_window(args.quick)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
