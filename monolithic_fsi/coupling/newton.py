"""The monolithic Newton system over the finite-strain wall (``coupling.method = "monolithic"``,
``coupling.inner = "newton"``; docs/coupling.md, "Newton over the finite wall").

Unknowns X = [x, q]: the wall's free unknowns x (displacements and the mixed element's pressures,
``FiniteFEWall.equilibrium_residual``) and the slice fluxes q. Residual

    F_w(X) = R(x; P_ext, p(d(x), q))                the wall's equilibrium (N), d(x) the interface
    F_q(X) = c (p_out(d(x), q) - Ps)                the outlet mismatch of each slice, c in m^2 (N)

with p the flow marched for the fluxes q on the gap of d (no root find: one march per slice), so
an evaluation costs one march per slice and one residual of the wall, and no nested solve. c is
the outer surface's area per interface node, so F_q is the nodal force the mismatch would put on
a node, in the units of F_w.

Newton's method (PETSc SNES newtonls) with the Jacobian applied matrix-free (a python Mat):

    J [v_x, v_q] = [K_T v_x + dR/dp dp,  c dp_out],   dp = (p(d + e d(v_x), q + e v_q) - p) / e

K_T the wall's exact tangent at fixed pressures (material, geometric and load stiffness), dR/dp
the follower load of the deformed surface (exact, linear), and the flow's part by one directional
difference of the march (exact up to the difference's error). GMRES solves J dX = -F, with a
block-diagonal preconditioner: the SuperLU factor of K_T on the wall's rows and the measured
outlet sensitivity c dp_out/dq of each slice on the flux rows. A Newton iteration thus costs one
tangent assembly and factorization, and per GMRES iteration one march per slice and one
back-substitution.

Convergence: the Newton update of the interface displacement and the outlet mismatch (as the
displacement s |p_out - Ps| it would cause, s the wall's largest displacement per pascal) both
below cv / 10; then the accepted state is judged by the residual of every method, max |d - G(d)| <
cv (one nested evaluation: the flux root find and a wall solve from the accepted state), so the
step is accepted on the same test as the nested forms. A step that does not converge within the
iteration budget, or breaks down (no flow for an iterate's fluxes, an inverted element, a linear
solve that fails), is reported to the caller, which solves it nested. The step's march budget
(criteria.StepGuard, the monolithic step's) is checked at every flow solve: once it is spent the
solve breaks down, and the convergence test stops with DIVERGED_FUNCTION_COUNT.

The pieces: ``NewtonSystem`` (the residual F and the flow of an iterate, cached by X),
``MatrixFreeJacobian`` (the action of J and the Jacobian callback that moves it to an iterate),
``BlockPreconditioner`` and ``ConvergenceMonitor`` (the history of ||F|| and the test above);
``WallFlowNewton`` puts them into one SNES per load step under the options prefix ``fsi_newton_``
(our DEFAULTS, then coupling.petsc_options with the command line after ``--``: docs/petsc.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..foundation.errors import GapClosedError, InputError, SolverError
from ..foundation.petsc import OptionsManager, petsc, reason_name
from ..wall.capabilities import NewtonSystemWall
from .criteria import StepGuard
from .problem import CoupledProblem, LoadStep, StepOutcome

PREFIX = "fsi_newton_"
# our defaults of the Newton solve (the scene's coupling.petsc_options override them)
DEFAULTS = {"snes_linesearch_type": "basic", "ksp_type": "gmres", "ksp_gmres_restart": "60", "ksp_rtol": "1e-8",
            "ksp_max_it": "300"}
LAG_ITERATIONS = 15  # GMRES iterations per Newton iteration above which the tangent is factorized again
INNER_TOLERANCE = 0.1  # the Newton updates must fall below this fraction of cv before the common test
CACHED_EVALUATIONS = 9  # the residuals kept by X: the SNES asks again for those of its last iterates


@dataclass
class NewtonStats:
    """What one step's Newton solve did."""

    iterations: int = 0
    linear_iterations: int = 0
    factorizations: int = 0
    evaluations: int = 0
    reason: str = ""
    history: list = field(default_factory=list)  # ||F||_2 per iteration, N


class NewtonBreakdown(Exception):
    """The Newton system cannot go on (no flow for an iterate's fluxes, an inverted element, a
    failed linear solve): the caller solves the step nested."""


class NewtonSystem:
    """The residual F(X) of one load step, X = [x, q] (module docstring), and the flow of an
    iterate. ``failures``: the breakdowns met inside PETSc's callbacks, in the order met (PETSc
    reports them as its own error: the solve names the first)."""

    def __init__(self, problem: CoupledProblem, step: LoadStep, guard: StepGuard | None = None):
        self.problem, self.step, self.wall = problem, step, problem.wall
        self.guard = guard or StepGuard()  # its march budget (begun by the caller)
        self.nw = self.wall.n_free
        self.c = self.wall.area_per_interface_node()  # m^2 per interface node
        self.stats = NewtonStats()
        self.failures: list[BaseException] = []
        self._cache: dict[bytes, tuple] = {}

    def flow(self, x: np.ndarray, q: np.ndarray):
        """The flow of the fluxes q on the gap of the wall's unknowns x (one march per slice)."""
        try:
            sol = self.problem.solve_flow_flux(self.wall.interface_of(x), self.step, q)
        except GapClosedError:
            raise
        except SolverError as exc:
            raise NewtonBreakdown(f"no flow for the iterate's fluxes ({exc})") from exc
        spent = self.guard.exhausted()
        if spent:
            raise NewtonBreakdown(spent)
        return sol

    def evaluate(self, X: np.ndarray):
        """(the flow of X, F(X)), kept for the last CACHED_EVALUATIONS iterates."""
        key = X.tobytes()
        if key not in self._cache:
            nw = self.nw
            x, q = X[:nw], X[nw:]
            sol = self.flow(x, q)
            Rw, _ = self.wall.equilibrium_residual(x, self.step.P_ext, sol.p)
            if Rw is None:
                raise NewtonBreakdown("an element inverted at a Newton iterate")
            self.problem.counters.G_calls += 1
            self.stats.evaluations += 1
            if len(self._cache) >= CACHED_EVALUATIONS:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = (sol, np.concatenate([Rw, self.c * (sol.p[:, -1] - self.step.Ps)]))
        return self._cache[key]

    def function(self, snes, Xv, F) -> None:
        """SNES's function callback. A breakdown makes F infinite: PETSc stops the solve
        (DIVERGED_FUNCTION_NANORINF) and ``failures`` says why."""
        try:
            F.setArray(self.evaluate(Xv.getArray(readonly=True).copy())[1])
        except (NewtonBreakdown, GapClosedError) as exc:
            self.failures.append(exc)
            F.set(np.inf)


class MatrixFreeJacobian:
    """The python Mat of J at the state of the last ``update`` (module docstring)."""

    def __init__(self, system: NewtonSystem):
        self.system = system
        self.K = self.lu = self.X = self.sol = self.Dp = None
        self.S_out = None  # dp_out/dq of each slice at X
        self._linear_at_factor = self._iteration_at_factor = 0

    def update(self, X: np.ndarray, counts: tuple[int, int] = (0, 0)) -> None:
        """J at X; ``counts``: (GMRES iterations, Newton iterations) of the solve so far."""
        system = self.system
        wall, nw = system.wall, system.nw
        self.X = X
        self.sol, _ = system.evaluate(X)
        _, K = wall.equilibrium_residual(X[:nw], system.step.P_ext, self.sol.p, tangent=True)
        if K is None:
            raise NewtonBreakdown("an element inverted at a Newton iterate")
        self.K = K
        # the factor preconditions only (the action uses K itself): the previous iteration's serves
        # while GMRES needs few iterations with it (LAG_ITERATIONS)
        linear, it = counts
        if self.lu is None or linear - self._linear_at_factor > LAG_ITERATIONS * max(it - self._iteration_at_factor, 1):
            self.lu = wall.factor(K)
            system.stats.factorizations += 1
            self._linear_at_factor, self._iteration_at_factor = linear, it
        self.Dp = wall.pressure_derivative(X[:nw])
        # the outlet sensitivity of each slice (the slices are independent: one march for all)
        q = X[nw:]
        dq = 1e-4 * np.maximum(np.abs(q), 1e-3 * max(float(np.max(np.abs(q))), 1e-6))
        p1 = system.flow(X[:nw], q + dq).p
        S = (p1[:, -1] - self.sol.p[:, -1]) / dq
        self.S_out = np.where(np.isfinite(S) & (np.abs(S) > 0), S, -1.0)

    def jacobian(self, snes, Xv, Jm, P) -> None:
        """SNES's Jacobian callback: J (and its preconditioner) at the iterate."""
        try:
            self.update(Xv.getArray(readonly=True).copy(), (snes.getLinearSolveIterations(), snes.getIterationNumber()))
        except (NewtonBreakdown, GapClosedError, SolverError) as exc:
            self.system.failures.append(exc)
            raise

    def mult(self, mat, xv, yv) -> None:
        v = xv.getArray(readonly=True)
        system, X = self.system, self.X
        nw = system.nw
        vx, vq = v[:nw], v[nw:]
        dd = system.wall.interface_of(vx)
        size = max(float(np.max(np.abs(dd))) / 1e-3, float(np.max(np.abs(vq))) / max(float(np.max(np.abs(X[nw:]))),
                                                                                   1e-12), 1e-300)
        e = 1e-6 / size  # a directional step of ~1 nm of displacement or 1e-6 of the fluxes
        try:
            p_e = system.flow(X[:nw] + e * vx, X[nw:] + e * vq).p
        except (NewtonBreakdown, GapClosedError) as exc:
            system.failures.append(exc)
            raise
        dp = (p_e - self.sol.p) / e
        yv.setArray(np.concatenate([self.K @ vx + self.Dp @ dp.ravel(), system.c * dp[:, -1]]))


class BlockPreconditioner:
    """The python PC: the block-diagonal preconditioner, K_T's factor on the wall's rows and
    c dp_out/dq on the fluxes', both of the Jacobian's last ``update``."""

    def __init__(self, jac: MatrixFreeJacobian):
        self.jac = jac

    def apply(self, pc, xv, yv) -> None:
        r = xv.getArray(readonly=True)
        jac, nw = self.jac, self.jac.system.nw
        yv.setArray(np.concatenate([jac.lu.solve(np.ascontiguousarray(r[:nw])),
                                    r[nw:] / (jac.system.c * jac.S_out)]))


class ConvergenceMonitor:
    """SNES's convergence test: records ||F||_2 of every iteration (``stats.history``) and stops
    when the Newton update of the interface displacement and the outlet mismatch as a
    displacement are both below INNER_TOLERANCE cv (module docstring), or at ``max_it``."""

    def __init__(self, system: NewtonSystem, cv: float, max_it: int, scale: float):
        self.system, self.cv, self.max_it, self.scale = system, cv, max_it, scale

    def test(self, snes, it, norms):
        reasons = petsc().SNES.ConvergedReason
        system = self.system
        system.stats.history.append(float(norms[2]))
        if it == 0:
            return reasons.ITERATING
        nw = system.nw
        Y = snes.getSolutionUpdate().getArray(readonly=True)
        Xa = snes.getSolution().getArray(readonly=True).copy()
        sol, F = system.evaluate(Xa)
        step_d = float(np.max(np.abs(system.wall.interface_of(Y[:nw]))))
        mismatch = self.scale * float(np.max(np.abs(F[nw:] / system.c)))
        if max(step_d, mismatch) < INNER_TOLERANCE * self.cv:
            return reasons.CONVERGED_USER
        if system.guard.exhausted():
            return reasons.DIVERGED_FUNCTION_COUNT
        if it >= self.max_it:
            return reasons.DIVERGED_MAX_IT
        return reasons.ITERATING


class WallFlowNewton:
    """The Newton solve of one load step of the whole system (module docstring); ``options``: the
    PETSc options over our DEFAULTS, under the prefix ``fsi_newton_``."""

    def __init__(self, cv: float, max_iterations: int, options: dict | None = None, guard: StepGuard | None = None):
        self.cv, self.max_it = float(cv), int(max_iterations)
        self.guard = guard  # the step's march budget (begun by the caller), or None
        self.manager = OptionsManager({**DEFAULTS, **{k: str(v) for k, v in (options or {}).items()}}, PREFIX)

    @property
    def options(self) -> dict[str, str]:
        return self.manager.options

    @property
    def used(self) -> set[str]:
        """The options PETSc used in the solves so far."""
        return set(self.manager.used)

    @staticmethod
    def check_wall(problem: CoupledProblem) -> None:
        """The wall must join the Newton system (the scene check refuses the others first)."""
        if not problem.wall.has(NewtonSystemWall):
            raise InputError("coupling.inner = 'newton' needs wall.kinematics = 'finite' (the linear wall's nested "
                             "solve is one back-substitution: use the monolithic method with another inner solver)")

    def solve(self, problem: CoupledProblem, step: LoadStep, q0: np.ndarray, scale: float):
        """(StepOutcome, NewtonStats) from the wall's last converged state and the fluxes q0;
        ``scale``: the wall's largest displacement per pascal (m/Pa). (None, stats) if Newton did
        not converge; NewtonBreakdown (or GapClosedError) if it broke down."""
        system = NewtonSystem(problem, step, self.guard)
        X0 = np.concatenate([problem.wall.current_unknowns(), q0])
        Xs = self._snes_solve(system, X0, ConvergenceMonitor(system, self.cv, self.max_it, scale))
        if Xs is None:
            return None, system.stats
        return self._common_test(system, Xs), system.stats

    def _snes_solve(self, system: NewtonSystem, X0: np.ndarray, monitor: ConvergenceMonitor) -> np.ndarray | None:
        """The SNES's solution from X0, None if it did not converge."""
        PETSc = petsc()
        n = X0.size
        jac = MatrixFreeJacobian(system)
        X = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        Fv = X.duplicate()
        J = PETSc.Mat().createPython([n, n], comm=PETSc.COMM_SELF)
        J.setPythonContext(jac)
        J.setUp()
        snes = PETSc.SNES().create(comm=PETSc.COMM_SELF)
        try:
            with self.manager.inserted():
                self._configure(snes, system, jac, J, Fv, monitor)
                X.setArray(X0)
                code = self._run(snes, X, system)
            failures = system.failures
            if failures and isinstance(failures[0], GapClosedError):
                raise failures[0]
            if code <= 0:
                if failures:
                    raise NewtonBreakdown(str(failures[0]))
                return None
            return X.getArray(readonly=True).copy()
        finally:
            for obj in (snes, J, X, Fv):
                obj.destroy()

    def _configure(self, snes, system: NewtonSystem, jac: MatrixFreeJacobian, J, Fv,
                   monitor: ConvergenceMonitor) -> None:
        snes.setOptionsPrefix(PREFIX)
        snes.setType("newtonls")
        snes.setFunction(system.function, Fv)
        snes.setJacobian(jac.jacobian, J, J)
        pc = snes.getKSP().getPC()
        pc.setType("python")
        pc.setPythonContext(BlockPreconditioner(jac))
        snes.setTolerances(rtol=0.0, atol=0.0, stol=0.0, max_it=self.max_it)
        snes.setConvergenceTest(monitor.test)
        snes.setFromOptions()

    @staticmethod
    def _run(snes, X, system: NewtonSystem) -> int:
        """Solve; PETSc's converged reason. A PETSc error (a failure raised in a callback) is a
        breakdown, named by the first failure met."""
        PETSc = petsc()
        try:
            snes.solve(None, X)
        except PETSc.Error as exc:
            if system.failures:
                raise NewtonBreakdown(str(system.failures[0])) from None
            raise NewtonBreakdown(f"PETSc error: {str(exc).splitlines()[0]}") from None
        stats = system.stats
        code = int(snes.getConvergedReason())
        stats.iterations = int(snes.getIterationNumber())
        stats.linear_iterations = int(snes.getLinearSolveIterations())
        stats.reason = reason_name(code)
        return code

    def _common_test(self, system: NewtonSystem, Xs: np.ndarray) -> StepOutcome:
        """The accepted state judged by the residual d - G(d) of every method, from that state."""
        problem, step, wall, stats = system.problem, system.step, system.wall, system.stats
        x, q = Xs[:system.nw], Xs[system.nw:]
        sol, _ = system.evaluate(Xs)
        wall.accept(x, step.P_ext, sol.p)
        problem.remember_fluxes(q)
        d = wall.interface_of(x)
        Gd = problem.G(d, step)
        r = float(np.max(np.abs(d - Gd)))
        ok = r < self.cv
        reason = (f"Newton over the wall and the fluxes: {stats.reason} after {stats.iterations} iterations "
                  f"({stats.linear_iterations} GMRES iterations, {stats.factorizations} tangent factorizations); "
                  f"max|d - G(d)| = {r:.3g} m {'<' if ok else '>='} cv")
        return StepOutcome(d=Gd, flow=problem.last_flow, converged=ok, reason=reason, iterations=stats.iterations,
                           residual=r, history=stats.history)
