"""PETSc SNES on the fixed-point residual R(d) = d - G(d), through petsc4py.

Every SNES type works as a coupling method (nrichardson, anderson, ngmres, qn, newtonls,
newtontr); the Newton types use a matrix-free Jacobian (JFNK: finite differences of R along the
Krylov directions, GMRES without preconditioner).

PETSc's own machinery is used throughout: one SNES per load ramp under the options prefix
``fsi_`` (reset between load steps, but for the Newton types: PetscSolver.solve), its options
(the method's defaults, then the scene's ``coupling.petsc_options``, then the command line after
``--``, parsed by PETSc itself in ``foundation.petsc.parse_options``, the last winning) in PETSc's
database under that prefix while the SNES is configured and while it solves
(``foundation.petsc.OptionsManager``; docs/petsc.md). The convergence test is ours only in what
it measures: max |R|, the same residual for every method of the package (a quasi-Newton SNES can
report a small norm of its own while the true residual is still large); its tolerances are PETSc's,
``-snes_atol`` (default: coupling.cv), ``-snes_rtol`` (default 0, relative to the first residual
of the step), ``-snes_max_it`` (default: coupling.max_iterations) and
``-snes_divergence_tolerance``. PETSc's converged reason is reported for every load step.
The guard of a step (criteria.StepGuard) acts inside the same test: a residual history that
diverges (coupling.divergence_factor) stops the SNES with DIVERGED_DTOL, one that stagnates
(coupling.stagnation_window) with DIVERGED_USER, and a spent march budget with
DIVERGED_FUNCTION_COUNT, each with our reason beside PETSc's; the budget is also checked at every
evaluation (a Newton-Krylov iteration evaluates many times), where it ends the solve at once
(BudgetExhausted, with the history).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..foundation.errors import InputError, SolverError
from ..foundation.petsc import OptionsManager, petsc, reason_name
from .criteria import DIVERGENCE_FACTOR, MARCH_BUDGET, STAGNATION_WINDOW, ResidualTest, StepGuard
from .problem import StepOutcome
from .registry import InnerSolver, StepSolver, register

PREFIX = "fsi_"

# our defaults for each SNES type (under the prefix; the scene and the command line override them)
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
SNES_TYPES = tuple(_DEFAULT_OPTIONS)
NEWTON_TYPES = ("newtonls", "newtontr")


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
    stopped: str = ""  # why the guard stopped the solve ("" if it did not)


@dataclass
class PetscSolver:
    """One SNES of a given type and size for a whole load ramp, under the options prefix ``fsi_``.

    ``solve(residual_fn, x0)`` solves residual_fn(x) = 0. ``residual_fn(x)`` returns (r, extra),
    or (r, extra, rmax) when the convergence test is on another residual than r (a preconditioned
    residual r = J^-1 R, tested on max |R| = rmax). Exceptions raised inside it (a closed gap, a
    flow solver failure) come out of ``solve`` unchanged. ``guard``: the StepGuard of the step
    (begun by the caller), asked in the convergence test and after every evaluation.
    """

    method: str
    size: int
    options: dict[str, str]
    atol: float
    max_it: int
    guard: StepGuard = field(default_factory=StepGuard)
    test: ResidualTest = field(init=False)

    def __post_init__(self):
        self.manager = OptionsManager(self.options, PREFIX)
        self._closed = False
        self._create()

    @property
    def used_options(self) -> set[str]:
        """The options PETSc used so far (``-options_left`` reports the others)."""
        return set(self.manager.used)

    def _create(self) -> None:
        PETSc = petsc()
        try:
            with self.manager.inserted():
                self._X = PETSc.Vec().createSeq(self.size, comm=PETSc.COMM_SELF)
                self._F = self._X.duplicate()
                snes = self.snes = PETSc.SNES().create(comm=PETSc.COMM_SELF)
                snes.setOptionsPrefix(PREFIX)
                snes.setFunction(self._function, self._F)
                snes.setTolerances(rtol=0.0, atol=self.atol, stol=0.0, max_it=self.max_it)
                snes.setType(self.method)
                if self.method in NEWTON_TYPES:
                    snes.setUseMF(True)
                snes.setFromOptions()
        except PETSc.Error as exc:
            self.close()
            raise InputError(rejection_message(self.method, self.options, exc)) from None
        # a type set from the options brings its own default iteration cap: ours unless the user set one
        user = set(self.options)
        rtol, atol, _, max_it = snes.getTolerances()
        snes.setTolerances(max_it=max_it if "snes_max_it" in user else self.max_it,
                           atol=atol if "snes_atol" in user else self.atol)
        rtol, atol, _, max_it = snes.getTolerances()
        self.test = ResidualTest(atol=atol, rtol=rtol)
        self.divtol = float(snes.getDivergenceTolerance())
        snes.setConvergenceTest(self._converged)
        self._solves = 0

    # -- PETSc callbacks ----------------------------------------------------------------------
    def _function(self, snes, X, F):
        x = X.getArray(readonly=True).copy()
        r, extra, rmax = _with_norm(self._residual_fn(x))
        if len(self._evaluated) > 16:
            self._evaluated.clear()
        self._evaluated[x.tobytes()] = (r, extra, rmax)
        F.setArray(r)
        self.guard.spend()  # a spent budget ends the solve (BudgetExhausted comes out of solve)

    def _converged(self, snes, it, norms):
        PETSc = petsc()
        at = self._evaluated.get(snes.getSolution().getArray(readonly=True).tobytes())
        rmax = at[2] if at is not None else snes.getFunction()[0].norm(PETSc.NormType.INFINITY)
        history = self._history
        if not np.isfinite(rmax):
            return PETSc.SNES.ConvergedReason.DIVERGED_FUNCTION_NANORINF
        if len(history) <= it:
            history.append(float(rmax))
        if self.test.met(rmax, history[0]):
            return PETSc.SNES.ConvergedReason.CONVERGED_FNORM_ABS
        if self.divtol > 0 and rmax > self.divtol * max(history[0], self.test.atol):
            return PETSc.SNES.ConvergedReason.DIVERGED_DTOL
        self._stopped = self.guard.check(history)
        if self._stopped:
            reasons = PETSc.SNES.ConvergedReason
            return (reasons.DIVERGED_FUNCTION_COUNT if self.guard.exhausted() else
                    reasons.DIVERGED_DTOL if self._stopped.startswith("diverged") else reasons.DIVERGED_USER)
        return PETSc.SNES.ConvergedReason.ITERATING

    # -- solves -------------------------------------------------------------------------------
    def solve(self, residual_fn, x0: np.ndarray) -> SNESRun:
        PETSc = petsc()
        self._residual_fn = residual_fn
        self._evaluated: dict[bytes, tuple[np.ndarray, object, float]] = {}
        self._history: list[float] = []
        self._stopped = ""
        self.guard.history = self._history  # the history the budget's error carries
        try:
            with self.manager.inserted():
                if self._solves and self.method not in NEWTON_TYPES:
                    # a new load step: no history of the previous one. The matrix-free Newton types
                    # are not reset: PETSc 3.26's SNESReset loses their matrix-free Jacobian (the
                    # next solve stops with DIVERGED_LINEAR_SOLVE), and they keep no history anyway
                    self.snes.reset()
                self._solves += 1
                self._X.setArray(x0)
                self.snes.solve(None, self._X)
        except PETSc.Error as exc:  # an exception raised in our callback comes back chained
            # a solve aborted inside a callback leaves PETSc's objects mid-iteration (the iterate
            # locked for reading): the next load step gets new ones
            self._destroy_objects()
            self._create()
            if isinstance(exc.__cause__, BaseException) and not isinstance(exc.__cause__, PETSc.Error):
                raise exc.__cause__ from None  # ours, Ctrl-C (KeyboardInterrupt) included
            raise SolverError(f"PETSc error in SNES {self.method}: {exc}", reason="PETSc error",
                              history=self._history) from exc
        code, iterations = int(self.snes.getConvergedReason()), int(self.snes.getIterationNumber())
        x = self._X.getArray().copy()
        # check the exit against our own residual (evaluate it if PETSc never did at this x)
        r, extra, rmax = self._evaluated[x.tobytes()] if x.tobytes() in self._evaluated else \
            _with_norm(residual_fn(x))
        return SNESRun(x=x, code=code, iterations=iterations, history=list(self._history), r=r, extra=extra,
                       rmax=rmax, stopped=self._stopped if code < 0 else "")

    def _destroy_objects(self) -> None:
        for obj in ("snes", "_X", "_F"):
            if getattr(self, obj, None) is not None:
                getattr(self, obj).destroy()
                setattr(self, obj, None)

    def close(self) -> None:
        """Destroy the SNES (its options are in PETSc's database only while it is configured and
        while it solves: nothing of them is left there)."""
        if self._closed:
            return
        self._closed = True
        self._destroy_objects()


def _petsc_messages(exc) -> str:
    """PETSc's own words in an error (its lines without the call trace)."""
    lines = [ln.removeprefix("[0]").strip() for ln in str(exc).splitlines()[1:]]
    words = [ln for ln in lines if ln and "() at " not in ln and not ln.startswith("Unknown type. Check")]
    return "; ".join(words) or str(exc).splitlines()[0]


def rejection_message(method: str, options: dict[str, str], exc) -> str:
    """The message of options that PETSc rejected, naming the option at fault: the SNES type alone
    (the monolithic method takes it from -snes_type or coupling.inner), then each option alone on
    a throwaway SNES of that type."""
    culprits = []
    try:
        check_petsc_options(method, {}, explain=False)
    except InputError:
        culprits.append(f"-snes_type {method}")
    else:
        for k, v in options.items():
            try:
                check_petsc_options(method, {k: v}, explain=False)
            except InputError:
                culprits.append(f"-{k} {v}".rstrip())
    if not culprits:  # only together (or PETSc's own state): name them all
        culprits = [f"-{k} {v}".rstrip() for k, v in options.items()]
    return (f"PETSc option{'s' if len(culprits) != 1 else ''} {', '.join(culprits)} (SNES type {method}, prefix "
            f"-{PREFIX}): rejected by PETSc: {_petsc_messages(exc)}")


def check_petsc_options(method: str, options: dict[str, str], explain: bool = True) -> None:
    """Let PETSc parse and check the options of a SNES of type ``method`` (setFromOptions on a
    throwaway one-unknown SNES), before any solve: InputError naming the option PETSc rejects."""
    PETSc = petsc()
    snes = F = error = None
    try:
        with OptionsManager(options, PREFIX).inserted():
            snes = PETSc.SNES().create(comm=PETSc.COMM_SELF)
            F = PETSc.Vec().createSeq(1, comm=PETSc.COMM_SELF)
            snes.setOptionsPrefix(PREFIX)
            snes.setType(method)
            snes.setFunction(lambda snes, X, F: F.set(0.0), F)  # as a solver has it (the Newton types need one)
            if method in NEWTON_TYPES:
                snes.setUseMF(True)
            snes.setFromOptions()
    except PETSc.Error as exc:
        error = exc
    finally:
        for obj in (snes, F):
            if obj is not None:
                obj.destroy()
    if error is not None:
        raise InputError(rejection_message(method, options, error) if explain else str(error))


def _with_norm(result: tuple) -> tuple:
    r, extra, *true_norm = result
    return r, extra, true_norm[0] if true_norm else float(np.max(np.abs(r)))


def outcome_of(run: SNESRun, d: np.ndarray, flow, test: ResidualTest) -> StepOutcome:
    rmax = run.rmax
    ok = run.code > 0 and test.met(rmax, run.history[0] if run.history else None)
    reason = reason_name(run.code)
    if run.stopped:
        reason += f" ({run.stopped})"
    if run.code > 0 and not ok:
        reason += f" (rejected: own residual max|R| = {rmax:.3e} m, not {test.describe()})"
    return StepOutcome(d=d, flow=flow, converged=ok, reason=reason, iterations=run.iterations, residual=rmax,
                       history=run.history)


def merged_options(method: str, options: dict | None) -> dict[str, str]:
    """Our defaults for the SNES type, then the given options (the scene's, with the command
    line's merged in), the last winning."""
    return {**_DEFAULT_OPTIONS.get(method, {}), **{k: str(v) for k, v in (options or {}).items()}}


class SNESFixedPoint(StepSolver):
    """SNES of type ``snes_type`` on R(d) = d - G(d), optionally left-preconditioned by a model
    Jacobian (SNES then sees J^-1 R; the test stays on max |R|)."""

    @dataclass(frozen=True)
    class Settings:
        cv: float = 1e-6
        max_iterations: int = 50
        jacobian: str = "none"
        petsc_options: dict = field(default_factory=dict)
        divergence_factor: float = DIVERGENCE_FACTOR
        stagnation_window: int = STAGNATION_WINDOW
        march_budget: int = MARCH_BUDGET

    def __init__(self, settings, snes_type: str):
        from .model_jacobian import make_preconditioner

        super().__init__(settings)
        self.snes_type = snes_type
        self.guard = StepGuard.of(settings)
        self.options = merged_options(snes_type, settings.petsc_options)
        self.pre = make_preconditioner(settings.jacobian)
        self._solver: PetscSolver | None = None
        self._used: set[str] = set()  # the options PETSc used, noted when the solver closes

    def check(self) -> None:
        check_petsc_options(self.snes_type, self.options)

    def options_left(self, options: dict) -> list[str]:
        return sorted(k for k in options if k not in self._used)

    def start(self, problem) -> None:
        self._solver = PetscSolver(self.snes_type, problem.size, self.options, self.settings.cv,
                                   self.settings.max_iterations, guard=self.guard)

    def solve_step(self, problem, step, d0: np.ndarray) -> StepOutcome:
        if self.pre is not None:
            self.pre.start(problem, step)
        self.guard.begin(problem)

        def residual(d):
            R = problem.residual(d, step)
            if self.pre is None:
                return R, problem.last_flow
            # nonlinear left preconditioning: SNES sees J^-1 R, the test is on max |R|
            return self.pre.apply(d, R, problem.last_flow), problem.last_flow, float(np.max(np.abs(R)))

        run = self._solver.solve(residual, d0)
        return outcome_of(run, run.x, run.extra, self._solver.test)

    def close(self) -> None:
        if self._solver is not None:
            self._solver.close()
            self._used |= self._solver.used_options
            self._solver = None


class SnesInner(InnerSolver):
    """A PETSc SNES type on the residual of the flux-augmented system (made at the first step:
    its size; closed with the ramp)."""

    def __init__(self, *, mono, settings, method, options):
        super().__init__(mono=mono, settings=settings, method=method, options=options)
        self.options = merged_options(method, options)
        self._snes: PetscSolver | None = None
        self._used: set[str] = set()  # the PETSc options it used, noted when it closes

    def check(self) -> None:
        check_petsc_options(self.method, self.options)

    def used_options(self) -> set[str]:
        return set(self._used)

    def close(self) -> None:
        if self._snes is not None:
            self._snes.close()
            self._used |= self._snes.used_options
            self._snes = None

    def solve_step(self, problem, step, d0):
        system = self.mono.flux_system(problem, step, d0)
        if self._snes is None:
            self._snes = PetscSolver(self.method, system.X0.size, self.options, self.mono.cv, self.mono.budget,
                                     guard=self.mono.guard)
        run = self._snes.solve(system.residual, system.X0)
        self.mono.accepted(problem, step, run.x[:system.n], run.extra.q, run.code > 0)
        return outcome_of(run, run.x[:system.n], run.extra, self._snes.test)


for _type in SNES_TYPES:
    register(_type, inner=SnesInner, snes_type=_type)(SNESFixedPoint)
