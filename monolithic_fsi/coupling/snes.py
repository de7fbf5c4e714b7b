"""PETSc SNES on the fixed-point residual R(d) = d - G(d), through petsc4py.

Any SNES type works (``coupling.method``: nrichardson, anderson, ngmres, qn, newtonls, newtontr);
the Newton types use a matrix-free Jacobian (JFNK: finite differences of R along the Krylov
directions, GMRES without preconditioner). Every PETSc option passes through: the scene's
``coupling.petsc_options`` and the command line after ``--`` are put in PETSc's options database
for the duration of the solve, then ``setFromOptions`` applies them (command line last wins).

Convergence is judged on the same quantity as the paper's segregated scheme: max |R| < cv (the
largest displacement change of one more fixed-point pass), by our own convergence test; PETSc's
reason is reported for every load step, and every exit is checked against our own residual
(a quasi-Newton SNES can report convergence while the true residual is still large).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from .problem import StepOutcome

_DEFAULT_OPTIONS = {
    # Picard exactly: x <- x - R(x) = G(x), no line search
    "nrichardson": {"snes_linesearch_type": "basic"},
    "anderson": {"snes_anderson_m": "5"},
    "ngmres": {"snes_ngmres_m": "5"},
    "qn": {"snes_qn_type": "lbfgs", "snes_qn_m": "5", "snes_linesearch_type": "basic",
           "snes_qn_scale_type": "none"},
    "newtonls": {"snes_linesearch_type": "bt", "ksp_type": "gmres", "pc_type": "none", "ksp_rtol": "1e-3"},
    "newtontr": {"ksp_type": "gmres", "pc_type": "none", "ksp_rtol": "1e-3",
                 # the trust-region model needs J^T, which a matrix-free Jacobian lacks: PETSc's
                 # quasi-Newton model of the same Jacobian provides it
                 "snes_tr_qn": "same"},
}
NEWTON_TYPES = ("newtonls", "newtontr")


def petsc():
    import petsc4py

    petsc4py.init([])
    from petsc4py import PETSc

    return PETSc


def reason_name(code: int) -> str:
    PETSc = petsc()
    for name, value in vars(PETSc.SNES.ConvergedReason).items():
        if not name.startswith("_") and value == code and name != "ITERATING":
            return name
    return str(code)


def parse_petsc_args(args: list[str]) -> dict[str, str]:
    """['-snes_type', 'qn', '-snes_monitor'] -> {'snes_type': 'qn', 'snes_monitor': ''}."""
    out: dict[str, str] = {}
    i = 0
    while i < len(args):
        key = args[i]
        if not key.startswith("-"):
            raise SolverError(f"PETSc option expected, got {key!r}", reason="bad PETSc arguments")
        value = ""
        if i + 1 < len(args) and not (args[i + 1].startswith("-") and not _is_number(args[i + 1])):
            value = args[i + 1]
            i += 1
        out[key.lstrip("-")] = value
        i += 1
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


class _Options:
    """PETSc options set for the duration of one solve, then removed (no leaks between runs)."""

    def __init__(self, values: dict[str, str]):
        self.values = values
        self.db = petsc().Options()

    def __enter__(self):
        for k, v in self.values.items():
            self.db.setValue(k, v)
        return self

    def __exit__(self, *exc):
        for k in self.values:
            self.db.delValue(k)


@dataclass
class SNESRun:
    """What one SNES solve returns: the final iterate, PETSc's reason, our residual there."""

    x: np.ndarray
    code: int
    iterations: int
    history: list[float]
    r: np.ndarray  # our own residual at x
    extra: object  # what the residual function attached to its last evaluation at x
    rmax: float  # max |R| at x, the quantity of the convergence test


def snes_solve(residual_fn, x0: np.ndarray, method: str, cv: float, max_it: int,
               options: dict[str, str]) -> SNESRun:
    """Solve residual_fn(x) = 0 with SNES ``method``; stop when max |residual| < cv.

    ``residual_fn(x)`` returns (r, extra), or (r, extra, rmax) when the convergence test is on
    another residual than r (a preconditioned residual r = J^-1 R, tested on max |R| = rmax).
    Exceptions raised inside it (a closed gap, a flow solver failure) come out of this function
    unchanged.
    """
    PETSc = petsc()
    evaluated: dict[bytes, tuple[np.ndarray, object, float]] = {}  # (r, extra, max |R|) by iterate
    history: list[float] = []

    def function(snes, X, F):
        x = X.getArray(readonly=True).copy()
        r, extra, rmax = _with_norm(residual_fn(x))
        if len(evaluated) > 16:
            evaluated.clear()
        evaluated[x.tobytes()] = (r, extra, rmax)
        F.setArray(r)

    def converged(snes, it, norms):
        at = evaluated.get(snes.getSolution().getArray(readonly=True).tobytes())
        rmax = at[2] if at is not None else snes.getFunction()[0].norm(PETSc.NormType.INFINITY)
        if not np.isfinite(rmax):
            return PETSc.SNES.ConvergedReason.DIVERGED_FUNCTION_NANORINF
        if len(history) <= it:
            history.append(float(rmax))
        if rmax < cv:
            return PETSc.SNES.ConvergedReason.CONVERGED_FNORM_ABS
        if rmax > 1e4 * max(history[0], cv):
            return PETSc.SNES.ConvergedReason.DIVERGED_DTOL
        return PETSc.SNES.ConvergedReason.ITERATING

    X = PETSc.Vec().createSeq(x0.size, comm=PETSc.COMM_SELF)
    F = X.duplicate()
    X.setArray(x0)
    snes = PETSc.SNES().create(comm=PETSc.COMM_SELF)
    try:
        with _Options(options):
            snes.setType(method)
            snes.setFunction(function, F)
            snes.setTolerances(rtol=0.0, atol=0.0, stol=0.0, max_it=max_it)
            snes.setConvergenceTest(converged)
            if method in NEWTON_TYPES:
                snes.setUseMF(True)
            snes.setFromOptions()
            try:
                snes.solve(None, X)
            except PETSc.Error as exc:  # an exception raised in our callback comes back chained
                if isinstance(exc.__cause__, Exception) and not isinstance(exc.__cause__, PETSc.Error):
                    raise exc.__cause__ from None
                raise SolverError(f"PETSc error in SNES {method}: {exc}", reason="PETSc error",
                                  history=history) from exc
        code, iterations = int(snes.getConvergedReason()), int(snes.getIterationNumber())
    finally:
        snes.destroy()
    x = X.getArray().copy()
    # check the exit against our own residual (evaluate it if PETSc never did at this x)
    r, extra, rmax = evaluated[x.tobytes()] if x.tobytes() in evaluated else _with_norm(residual_fn(x))
    return SNESRun(x=x, code=code, iterations=iterations, history=history, r=r, extra=extra, rmax=rmax)


def _with_norm(result: tuple) -> tuple:
    r, extra, *true_norm = result
    return r, extra, true_norm[0] if true_norm else float(np.max(np.abs(r)))


def outcome_of(run: SNESRun, d: np.ndarray, flow, cv: float) -> StepOutcome:
    rmax = run.rmax
    ok = run.code > 0 and rmax < cv
    reason = reason_name(run.code)
    if run.code > 0 and not ok:
        reason += f" (rejected: own residual max|R| = {rmax:.3e} m >= cv)"
    return StepOutcome(d=d, flow=flow, converged=ok, reason=reason, iterations=run.iterations, residual=rmax,
                       history=run.history)


def merged_options(method: str, options: dict | None, extra_args: list[str] | None) -> dict[str, str]:
    """Our defaults for the method, then the scene's options, then the command line (last wins)."""
    merged = dict(_DEFAULT_OPTIONS.get(method, {}))
    merged.update(options or {})
    merged.update(parse_petsc_args(extra_args or []))
    return merged


class SNESFixedPoint:
    """SNES on R(d) = d - G(d); ``solve_step`` solves one load step from ``d0``."""

    def __init__(self, method: str, cv: float, max_it: int, options: dict[str, str] | None = None,
                 extra_args: list[str] | None = None, jacobian: str = "none"):
        self.method, self.cv, self.max_it = method, cv, max_it
        self.options = merged_options(method, options, extra_args)
        self.pre = None
        if jacobian != "none":
            from .model_jacobian import StepPreconditioner

            self.pre = StepPreconditioner()

    def solve_step(self, problem, step, d0: np.ndarray) -> StepOutcome:
        if self.pre is not None:
            self.pre.start(problem, step)

        def residual(d):
            R = problem.residual(d, step)
            if self.pre is None:
                return R, problem.last_flow
            # nonlinear left preconditioning: SNES sees J^-1 R, the test is on max |R|
            return self.pre.apply(d, R, problem.last_flow), problem.last_flow, float(np.max(np.abs(R)))

        run = snes_solve(residual, d0, self.method, self.cv, self.max_it, self.options)
        return outcome_of(run, run.x, run.extra, self.cv)
