"""The default coupling method's overhead: where the solve's time goes beyond the fluid marches,
before and after a change of the method's code, with one and two BLAS threads, in one run.

    python validation/bench_method.py                      # before = the last commit (HEAD)
    python validation/bench_method.py --before HEAD~1      # after the change is committed
    python validation/bench_method.py --rounds 3 --repeats 3 --threads 1,2

"Before" is the work tree with the coupling method's own files (``METHOD_FILES``) as they are at
the revision ``--before`` (read with ``git show``; git's state is not changed), "after" the work
tree as it is. Each (variant, thread count) runs in a process of its own (OPENBLAS_NUM_THREADS set
before numpy loads; unset: OpenBLAS takes one thread per core), interleaved round by round, so
that both variants meet the same load of a shared machine; every process builds the default replica
(``load_scene(None, [])``) from the same wall cache (a temporary MFSI_CACHE_DIR, filled first),
solves the ramp once to warm up (numba's first call) and then ``--repeats`` times, timed with the
split below (the median of the repeats; the lowest of the rounds):

- flow solves: RNSP's ``solve_pressure_drop`` (the marches and their flux root finds);
- model Jacobian update: the flow sensitivity (``model_sensitivity``), the spectral radius, the
  LU of I - M B, the rest of it (M B, the gap compliance's look-up, the recovery's calibration);
- model Jacobian solves (J^-1 R: two gap evaluations, an LU solve, a wall solve), its trust test;
- IQN-ILS's least squares;
- the rest of the solve (the wall's solve in G, the results of the steps).

It prints, per variant and thread count: fluid marches and their ratio to the paper's segregated
scheme's (solved once by each variant: the scheme uses none of the method's files), solve time
and its ratio to the flow solves' time, the split, and how far A_c, Q and P_c0 of every load step
are from the first variant's (relative), with the iterations per step. The load average is
printed at the start and the end.
"""
from __future__ import annotations

import argparse
import importlib.abc
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
METHOD_FILES = ("monolithic_fsi/coupling/model_jacobian.py", "monolithic_fsi/coupling/iqnils.py",
                "monolithic_fsi/coupling/predictors.py")
SPLIT = ("flow solves", "MJ update: model_sensitivity", "MJ update: spectral_radius", "MJ update: lu_factor",
         "MJ update: rest (M B, ...)", "MJ solves", "MJ trust test", "IQN-ILS least squares", "rest of the solve")
DENSE = SPLIT[1:8]  # the method's own work beyond the marches: the model Jacobian and the least squares


# -- the worker: one variant, one thread count, in a process of its own ---------------------------------------
class _Sources(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Serves the given modules from source text (the method's files at another revision)."""

    def __init__(self, sources: dict[str, str]):
        self.sources = sources

    def find_spec(self, name, path=None, target=None):
        if name in self.sources:
            return importlib.util.spec_from_loader(name, self, origin=f"<{name} at the 'before' revision>")
        return None

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        exec(compile(self.sources[module.__name__], module.__spec__.origin, "exec"), module.__dict__)


def _instrument(models):
    """Wrap the split's functions with timers; returns (totals, counts) dicts filled by the solves."""
    import functools

    import monolithic_fsi.coupling.iqnils as IQ
    import monolithic_fsi.coupling.model_jacobian as MJ

    totals: dict[str, float] = {}

    def timed(name, fn):
        @functools.wraps(fn)
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                totals[name] = totals.get(name, 0.0) + time.perf_counter() - t0
        return wrapper

    class _Linalg:  # scipy.linalg as model_jacobian sees it, its LU timed
        def __getattr__(self, name):
            return getattr(MJ_la, name)

    MJ_la = MJ.la
    proxy = _Linalg()
    proxy.lu_factor = timed("MJ update: lu_factor", MJ_la.lu_factor)
    MJ.la = proxy
    MJ.model_sensitivity = timed("MJ update: model_sensitivity", MJ.model_sensitivity)
    MJ.spectral_radius = timed("MJ update: spectral_radius", MJ.spectral_radius)
    MJ.ModelJacobian.update = timed("MJ update", MJ.ModelJacobian.update)
    MJ.ModelJacobian.solve = timed("MJ solves", MJ.ModelJacobian.solve)
    MJ.ModelJacobian.trusted = timed("MJ trust test", MJ.ModelJacobian.trusted)
    IQ.IQNILS._step = timed("IQN-ILS least squares", IQ.IQNILS._step)
    models.flow.solve_pressure_drop = timed("flow solves", models.flow.solve_pressure_drop)
    return totals


def worker(variant: str, before: str | None, repeats: int) -> dict:
    if before is not None:  # the method's files at the 'before' revision, served from their text
        sources = json.loads(Path(before).read_text())
        sys.meta_path.insert(0, _Sources(sources))
    import dataclasses

    import numpy as np

    from monolithic_fsi.case.build import build
    from monolithic_fsi.case.simulation import solve
    from monolithic_fsi.scene import load_scene
    from monolithic_fsi.studies.compare import method_settings

    scene = load_scene(None, [])
    models = build(scene)
    seg = solve(dataclasses.replace(models, problem=models.problem.fresh()),
                coupling=method_settings(scene, "segregated"))
    solve(dataclasses.replace(models, problem=models.problem.fresh()))  # warm-up: numba's first call
    totals = _instrument(models)
    runs = []
    for _ in range(repeats):
        totals.clear()
        fresh = dataclasses.replace(models, problem=models.problem.fresh())
        t0 = time.perf_counter()
        res = solve(fresh)
        wall = time.perf_counter() - t0
        split = dict(totals)
        upd = split.pop("MJ update", 0.0)
        split["MJ update: rest (M B, ...)"] = upd - sum(split.get(k, 0.0) for k in SPLIT[1:4])
        split["rest of the solve"] = wall - sum(split.get(k, 0.0) for k in SPLIT if k != "rest of the solve")
        runs.append({"solve": wall, **split})
    median = {k: statistics.median(r.get(k, 0.0) for r in runs) for k in runs[0]}
    steps = [{"Pe": s.Pe, "A_c": s.A_c, "Q": s.Q, "P_c0": s.P_c0, "iterations": s.iterations,
              "converged": s.converged} for s in res.steps]
    return {"variant": variant, "threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
            "marches": res.totals.fluid_marches, "segregated_marches": seg.totals.fluid_marches,
            "median": median, "steps": steps, "numpy": np.__version__}


# -- the driver ---------------------------------------------------------------------------------------------
def _before_sources(rev: str) -> dict[str, str]:
    out = {}
    for path in METHOD_FILES:
        text = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, capture_output=True, text=True, check=True)
        out[path[:-3].replace("/", ".")] = text.stdout
    return out


def _run_worker(variant, before_file, repeats, threads, cache) -> dict:
    env = dict(os.environ, MFSI_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    env.pop("MFSI_NO_CACHE", None)
    env.pop("OPENBLAS_NUM_THREADS", None)
    if threads != "default":
        env["OPENBLAS_NUM_THREADS"] = threads
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", variant, "--repeats", str(repeats)]
    if variant == "before":
        cmd += ["--before-file", str(before_file)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise RuntimeError(f"worker {variant} ({threads} threads) failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def report(results: list[dict], load: tuple[tuple, tuple]) -> list[str]:
    """The tables of the runs (the lowest median of the rounds per variant and thread count)."""
    best: dict[tuple[str, str], dict] = {}
    for r in results:
        key = (r["variant"], r["threads"])
        if key not in best or r["median"]["solve"] < best[key]["median"]["solve"]:
            best[key] = r
    keys = sorted(best, key=lambda k: (k[1], k[0] != "before"))
    out = [f"load average at the start {load[0][0]:.2f} {load[0][1]:.2f} {load[0][2]:.2f}, at the end "
           f"{load[1][0]:.2f} {load[1][1]:.2f} {load[1][2]:.2f} ({os.cpu_count()} cores)\n",
           "| variant | BLAS threads | marches | / segregated | solve (s) | flow solves (s) | solve / flow solves | "
           "model Jacobian + least squares (s) | / flow solves |",
           "|---|---|---|---|---|---|---|---|---|"]
    for k in keys:
        r = best[k]
        m = r["median"]
        dense = sum(m.get(part, 0.0) for part in DENSE)
        out.append(f"| {k[0]} | {k[1]} | {r['marches']} | {r['marches'] / r['segregated_marches']:.3f} "
                   f"({r['segregated_marches']}) | {m['solve']:.3f} | {m['flow solves']:.3f} | "
                   f"{m['solve'] / m['flow solves']:.2f} | {dense:.3f} | {dense / m['flow solves']:.2f} |")
    out += ["", "| part of the solve (s) | " + " | ".join(f"{v} {t}" for v, t in keys) + " |",
            "|---|" + "---|" * len(keys)]
    for part in ("solve",) + SPLIT:
        out.append(f"| {part} | " + " | ".join(f"{best[k]['median'].get(part, 0.0):.4f}" for k in keys) + " |")
    ref_key = keys[0]
    ref = best[ref_key]["steps"]
    out += ["", f"results against {ref_key[0]} {ref_key[1]} (max relative difference over the load steps):", "",
            "| variant | BLAS threads | A_c | Q | P_c0 | iterations per step | converged steps |",
            "|---|---|---|---|---|---|---|"]
    for k in keys:
        s = best[k]["steps"]
        same = len(s) == len(ref)
        dif = {q: max(_rel(a[q], b[q]) for a, b in zip(s, ref)) if same else float("nan") for q in ("A_c", "Q", "P_c0")}
        its = " ".join(str(x["iterations"]) for x in s)
        out.append(f"| {k[0]} | {k[1]} | {dif['A_c']:.1e} | {dif['Q']:.1e} | {dif['P_c0']:.1e} | {its} | "
                   f"{sum(x['converged'] for x in s)} of {len(s)} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", default="HEAD", help="git revision of the method's files for 'before' (default HEAD)")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds of every (variant, threads) process")
    ap.add_argument("--repeats", type=int, default=3, help="timed solves per process (their median is taken)")
    ap.add_argument("--threads", default="1,default", help="OPENBLAS_NUM_THREADS values, comma-separated "
                                                          "('default': unset, one thread per core)")
    ap.add_argument("--json", type=Path, help="also write the raw results to this file")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--before-file", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.worker, args.before_file, args.repeats)))
        return 0
    threads = [t.strip() for t in args.threads.split(",") if t.strip()]
    load0 = os.getloadavg()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_method-") as tmp:
        tmp = Path(tmp)
        before_file = tmp / "before.json"
        before_file.write_text(json.dumps(_before_sources(args.before)))
        cache = tmp / "cache"
        for rnd in range(args.rounds):
            for t in threads:
                for variant in ("before", "after"):
                    r = _run_worker(variant, before_file, args.repeats, t, cache)
                    results.append(r)
                    print(f"round {rnd + 1}: {variant}, {t} threads: solve {r['median']['solve']:.3f} s, "
                          f"{r['marches']} marches, load {os.getloadavg()[0]:.2f}", file=sys.stderr, flush=True)
    load1 = os.getloadavg()
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    print(f"## the default method's overhead: before ({args.before}'s {', '.join(Path(p).name for p in METHOD_FILES)}) "
          f"and after (the work tree)\n")
    print("\n".join(report(results, (load0, load1))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
