"""The linear latex window resting on the plate: ``FEWall`` whose displacement is the
contact-constrained one (``wall.contact = "plate"``, docs/contact.md); and the finite-strain
window on the plate (``PlateFiniteFEWall``: the bounds in its own Newton solve).

Every displacement the coupling asks for (``rest``, ``displacement``) is the solve of the window's
contact with the plate y = 0 (``contact.WallContact``: an LCP in the contact forces over the
outer surface's nodes, frictionless, warm-started from the forces of the last solve); a load that
keeps the window off the plate gives the free wall's displacement exactly (no LCP is solved). The
gap, A_c, the probe lines and the load map are the free wall's. ``response`` stays the free
wall's tangent: the model Jacobian and the step scales that read it take the wall free of the
plate, an approximation of a preconditioner, not of the solution. The fields written add the
contact forces to the displacement and (``full``) the contact pressure on the outer surface.
"""
from __future__ import annotations

import numpy as np

from ..foundation.errors import SolverError
from .capabilities import FieldWriter, FiniteElementWall, PlateContact, Prestressed
from .contact import ContactSolver, WallContact, WallContactResult
from .fe import FEWall
from .finite import FiniteFEWall


class PlateFEWall(FEWall):
    """The linear FE window that rests on the plate instead of crossing it."""

    capabilities = frozenset({FieldWriter, FiniteElementWall, PlateContact})

    def __init__(self, model, x, h0, slices, *, contact_solver: ContactSolver, **adapter):
        super().__init__(model, x, h0, slices, **adapter)
        self.contact = WallContact(self, contact_solver)
        self._lam: np.ndarray | None = None  # the forces of the last contact solve: the next one starts there
        self.contact_solves = 0

    def _cache_key(self) -> str | None:
        key = super()._cache_key()  # the gap compliance is taken at the rest state, which the plate may hold
        return None if key is None else key + ":plate"

    def contact_state(self, P_ext: float, p: np.ndarray | None = None) -> WallContactResult:
        """The contact solve under the water P_ext and the air p (n_slices, nx; None: no flow).
        SolverError (the contact solver's reason and residual history) if it fails."""
        result = self.contact.solve(P_ext, p, lam0=self._lam)
        self.contact_solves += 1
        s = result.solution
        if not s.converged:
            raise SolverError(f"wall contact with the plate ({s.solver}) at P_ext = {P_ext:g} Pa: {s.reason} after "
                              f"{s.iterations} iterations (residual {s.residual:.3e} m)", reason=s.reason,
                              history=list(s.history))
        self._lam = s.lam.copy() if s.lam.any() else None
        return result

    def rest(self, P_ext: float) -> np.ndarray:
        return self.contact_state(P_ext).d

    def displacement(self, P_ext: float, p: np.ndarray) -> np.ndarray:
        if self._lam is None:  # the free wall's displacement when it stays off the plate: no contact solve
            d = self.free_displacement(P_ext, p)
            c = self.contact.candidates
            if np.all(c["g0"] + d[c["rows"]] >= -self.contact.solver.tol):
                return d
        return self.contact_state(P_ext, p).d

    def constriction_profile(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """FEWall's h_c(z), clipped at 0: a line across the contact patch may read a fraction of a
        micrometre below the plate between the nodes on it (the elements' interpolation)."""
        z, h_c = super().constriction_profile(d)
        return z, np.maximum(h_c, 0.0)

    def reset(self) -> None:
        self._lam = None

    def options_left(self) -> list[str]:
        return self.contact.solver.options_left()

    def _contact_load(self, state: WallContactResult) -> np.ndarray:
        """The nodal forces (N) of the contact on the full DOF vector: upwards at the candidates."""
        F = np.zeros(self.model.n_dofs)
        F[self.contact.candidates["dofs"]] = state.solution.lam
        return F

    def full_displacement(self, P_ext: float, p: np.ndarray) -> np.ndarray:
        state = self.contact_state(P_ext, p)
        u = FEWall.full_displacement(self, P_ext, p)
        return u + self._solve(self._contact_load(state)) if state.closed else u

    def field_state(self, P_ext: float, p: np.ndarray):
        return self.full_displacement(P_ext, p), None

    def contact_pressure_nodes(self, P_ext: float, p: np.ndarray) -> np.ndarray:
        """The contact pressure (Pa) at every node of the field (0 off the candidates)."""
        state = self.contact_state(P_ext, p)
        out = np.zeros(self.model.node_points().shape[0])
        out[self.contact.candidates["dofs"] // 3] = state.solution.pressure
        return out

    def write_fields(self, path, P_ext: float, p: np.ndarray, full: bool = False):
        """FEWall.write_fields with the contact forces in the displacement; ``full`` adds the point
        data 'contact_pressure' (Pa) beside the air and water pressures."""
        if not full:
            return super().write_fields(path, P_ext, p)
        from ..foundation.io import atomic_write_files

        u, vm = self.field_state(P_ext, p)
        air, water = self.node_pressures(P_ext, p)
        contact = self.contact_pressure_nodes(P_ext, p)
        return atomic_write_files(path, lambda tmp: self.model.write_fields(
            tmp, u, {"air_pressure": air, "water_pressure": water, "contact_pressure": contact}, full=True,
            von_mises=vm))


class PlateFiniteFEWall(FiniteFEWall):
    """The finite-strain window that rests on the plate: its Newton solve becomes the variational
    inequality with the plate's bounds when the free solve would cross it (wall/finite.py). It is
    not a NewtonSystemWall: the coupled Newton system (coupling.inner = "newton") solves the wall's
    equilibrium without the bounds."""

    capabilities = frozenset({FieldWriter, FiniteElementWall, Prestressed, PlateContact})

    def __init__(self, model, hyper, x, h0, slices, *, contact_solver: ContactSolver, **adapter):
        super().__init__(model, hyper, x, h0, slices, contact=contact_solver.settings, **adapter)

    def contact_state(self, P_ext: float, p: np.ndarray | None = None) -> WallContactResult:
        """FiniteFEWall.contact_state; SolverError when its complementarity residual is above
        wall.contact_tol (the reason and the Newton history)."""
        result = super().contact_state(P_ext, p)
        s = result.solution
        if not s.converged:
            raise SolverError(f"finite-strain wall on the plate at P_ext = {P_ext:g} Pa: {s.reason}", reason=s.reason,
                              history=list(s.history))
        return result
