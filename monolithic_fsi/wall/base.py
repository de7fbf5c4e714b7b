"""The wall as the coupling sees it: the interface every wall model implements.

The interface displacement under the water pressure P_ext and the air pressure p of every slice on
the flow stations is ``displacement(P_ext, p)``; for a wall linear in the loads (small
displacements, paper eq. 1) it is d = rest(P_ext) + response(p), the default. The gap that the
flow sees is a (mildly nonlinear) function of d. Implementations: ``RigidWall`` (no unknowns: a
flow-only scene runs the same ramp), ``SpringWall`` (local springs with known coupled solutions,
to verify the coupling), ``FEWall`` (the factorized scikit-fem latex window, ``wall/fe.py``) and
``FiniteFEWall`` (the finite-strain window, ``wall/finite.py``: its displacement is a Newton
solve, ``rest`` the state under the water alone, ``response`` the tangent response about the
current state).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from ..foundation.errors import GapClosedError
from ..foundation.geometry import constriction_height


class Wall(ABC):
    """Interface of a deformable wall for the coupling.

    Attributes every wall has: ``x`` (nx,) the flow stations (m); ``h0`` (n_slices, nx) the
    undeformed gap on them (m); ``slice_z`` (n_slices,) the slice centres and ``slice_width``
    (scalar or (n_slices,)) their widths (m; 1: a plain 2D channel per unit width); ``size`` the
    length of the interface vector d; ``structure_solves`` the wall solves spent so far.
    """

    size: int
    # the protocols of wall/capabilities.py this class provides (its registry entry declares the same)
    capabilities: ClassVar[frozenset[type]] = frozenset()

    def __init__(self, x: np.ndarray, h0: np.ndarray, slice_z: np.ndarray | None = None,
                 slice_width: float | np.ndarray = 1.0):
        self.x = np.asarray(x, dtype=float)
        self.h0 = np.atleast_2d(np.asarray(h0, dtype=float)).copy()
        self.slice_z = np.zeros(self.h0.shape[0]) if slice_z is None else np.asarray(slice_z, dtype=float)
        self.slice_width = slice_width
        self.structure_solves = 0
        self._gap_compliance: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    @classmethod
    def has(cls, capability: type) -> bool:
        """Whether the wall provides ``capability`` (a protocol of wall/capabilities.py)."""
        return capability in cls.capabilities

    def options_left(self) -> list[str]:
        """The wall's own PETSc options (wall.petsc_options) that its solver never used; a wall
        without a PETSc solver has none."""
        return []

    def close(self) -> None:
        """Release what the wall holds beyond memory (a PETSc solver); nothing by default."""

    @property
    def pressure_shape(self) -> tuple[int, int]:
        """Shape (n_slices, nx) of the air pressure the wall is loaded with (and of its gap)."""
        return self.h0.shape

    @abstractmethod
    def rest(self, P_ext: float) -> np.ndarray:
        """Interface displacement under the water pressure alone (no air flow), m."""

    @abstractmethod
    def response(self, p: np.ndarray) -> np.ndarray:
        """Interface displacement due to the air pressure p (n_slices, nx) on the stations, m (linear;
        for a nonlinear wall the tangent response about its current state)."""

    def model_response(self, p: np.ndarray) -> np.ndarray:
        """The response that the coupling's model Jacobian applies (a model, not the wall's exact
        answer): ``response(p)``; a nonlinear wall may answer with the tangent of a converged state
        near the current one, to spare a factorization per state (finite.py)."""
        return self.response(p)

    def displacement(self, P_ext: float, p: np.ndarray) -> np.ndarray:
        """Interface displacement under the water pressure P_ext and the air pressure p
        (n_slices, nx), m. Default (a wall linear in the loads): rest(P_ext) + response(p)."""
        return self.rest(P_ext) + self.response(p)

    @abstractmethod
    def gap(self, d: np.ndarray, check: bool = True) -> np.ndarray:
        """Gap h (n_slices, nx) on the flow stations for the interface displacement d.

        With ``check`` a closed gap (h <= 0) raises GapClosedError."""

    def reset(self) -> None:
        """Forget every state carried from one solve to the next (a nonlinear wall's last
        equilibrium, from which its next Newton solve starts), so that a new coupled problem on
        this wall solves as on a new build (CoupledProblem.fresh). A linear wall has none."""

    def loaded_columns(self) -> np.ndarray:
        """Flat indices of the pressure stations (n_slices, nx) that load the wall; default: all."""
        return np.arange(self.h0.size)

    def response_columns(self, columns: np.ndarray) -> np.ndarray:
        """The response to a unit pressure on each of the flat stations ``columns``: (size, len)."""
        out = np.empty((self.size, len(columns)))
        for j, c in enumerate(columns):
            e = np.zeros(self.h0.size)
            e[c] = 1.0
            out[:, j] = self.response(e.reshape(self.h0.shape))
        return out

    def constriction_profile(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(z, h_c(z)) sampled across the duct for A_c; default: the slice centres."""
        h_c, _ = constriction_height(self.x, self.gap(d, check=False))
        return self.slice_z, h_c

    def area(self, d: np.ndarray, profile: tuple[np.ndarray, np.ndarray] | None = None) -> float:
        """A_c (m^2); default: h_c of each slice times its width."""
        _, h_c = self.constriction_profile(d) if profile is None else profile
        return float(np.sum(h_c * self.slice_width))

    def write_fields(self, path, P_ext: float, p: np.ndarray):
        """Write the wall's fields under the water pressure P_ext and the air pressure p
        (n_slices, nx) to ``path`` (VTU) and return the path; None for a wall without fields."""
        return None

    def gap_compliance(self, P_ext: float, probe_displacement: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
        """(M, rows): M[i, j] = d h_rows[i] / d p_columns[j] (m/Pa) at the rest state under P_ext,
        restricted to the gap stations that move (``rows``, flat indices of the (n_slices, nx)
        gap; the columns are ``loaded_columns()``). Kept per P_ext: it depends on nothing else,
        and every coupled problem built on this wall shares it.

        The gap is nearly linear in d (the deformed curve is resampled): a difference over a
        displacement of ``probe_displacement`` keeps the linearization error at that scale."""
        if P_ext not in self._gap_compliance:
            columns = self.loaded_columns()
            C = self.response_columns(columns)  # (size, n_columns), m/Pa
            d_ref = self.rest(P_ext)
            h_ref = self.gap(d_ref, check=False).ravel()
            M = np.empty((h_ref.size, columns.size))
            for j in range(columns.size):
                t = probe_displacement / max(float(np.max(np.abs(C[:, j]))), 1e-300)
                M[:, j] = (self.gap(d_ref + t * C[:, j], check=False).ravel() - h_ref) / t
            rows = np.nonzero(np.any(M != 0.0, axis=1))[0]
            self._gap_compliance[P_ext] = (M[rows], rows)
        return self._gap_compliance[P_ext]


def check_open(h: np.ndarray, x: np.ndarray, what: str = "wall") -> np.ndarray:
    """Raise GapClosedError if the deformed wall touches the plate anywhere."""
    if not np.all(np.isfinite(h)):
        raise GapClosedError(f"{what}: non-finite gap (the displacement diverged)", reason="gap not finite")
    if np.any(h <= 0):
        k, i = np.unravel_index(int(np.argmin(h)), h.shape)
        raise GapClosedError(f"{what}: the gap closes (h = {h[k, i]:.3e} m <= 0) at slice {k}, x = {x[i]:.4g} m",
                             reason="gap closed")
    return h
