"""Walls: what the coupling needs to know of the structure.

A wall is linear in the loads (small displacements, paper eq. 1), so the interface displacement
is d = d_ext(P_ext) + C p, with p the air pressure of every slice on the flow stations; the gap
that the flow sees is a (mildly nonlinear) function of d. ``SpringWall`` is a local-spring
(Winkler) wall with known coupled solutions, used to verify every coupling method.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..errors import GapClosedError


class Wall(ABC):
    """Interface of a deformable wall for the coupling.

    ``size`` is the length of the interface vector d (m). ``x`` are the flow stations.
    """

    size: int
    structure_solves: int = 0
    slice_width: float | np.ndarray = 1.0  # m; 1: a plain 2D channel, per unit width

    @abstractmethod
    def rest(self, P_ext: float) -> np.ndarray:
        """Interface displacement under the water pressure alone (no air flow), m."""

    @abstractmethod
    def response(self, p: np.ndarray) -> np.ndarray:
        """Interface displacement due to the air pressure p (ns, nx) on the stations, m (linear)."""

    @abstractmethod
    def gap(self, d: np.ndarray, check: bool = True) -> np.ndarray:
        """Gap h (ns, nx) on the flow stations for the interface displacement d.

        With ``check`` a closed gap (h <= 0) raises GapClosedError."""

    def loaded_columns(self, shape: tuple[int, int]) -> np.ndarray:
        """Flat indices of the pressure stations (n_slices, nx) that load the wall; default: all."""
        return np.arange(shape[0] * shape[1])

    def response_columns(self, columns: np.ndarray) -> np.ndarray:
        """The response to a unit pressure on each of the flat stations ``columns``: (size, len)."""
        shape = self.gap(self.rest(0.0), check=False).shape
        out = np.empty((self.size, len(columns)))
        for j, c in enumerate(columns):
            e = np.zeros(shape[0] * shape[1])
            e[c] = 1.0
            out[:, j] = self.response(e.reshape(shape))
        return out

    def constriction_profile(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(z, h_c(z)) sampled across the duct for A_c; default: the slice centres."""
        from ..geometry import constriction_height

        h_c, _ = constriction_height(self.x, self.gap(d))
        return self.slice_z, h_c

    def area(self, d: np.ndarray, profile: tuple[np.ndarray, np.ndarray] | None = None) -> float:
        """A_c (m^2); default: h_c of each slice times its width."""
        _, h_c = self.constriction_profile(d) if profile is None else profile
        return float(np.sum(h_c * self.slice_width))


def check_open(h: np.ndarray, x: np.ndarray, what: str = "wall") -> np.ndarray:
    """Raise GapClosedError if the deformed wall touches the plate anywhere."""
    if not np.all(np.isfinite(h)):
        raise GapClosedError(f"{what}: non-finite gap (the displacement diverged)", reason="gap not finite")
    if np.any(h <= 0):
        k, i = np.unravel_index(int(np.argmin(h)), h.shape)
        raise GapClosedError(f"{what}: the gap closes (h = {h[k, i]:.3e} m <= 0) at slice {k}, x = {x[i]:.4g} m",
                             reason="gap closed")
    return h


class SpringWall(Wall):
    """Local springs (Winkler): the wall moves towards the plate by (P_ext - p) / k.

    d is that displacement on the stations, shape (ns * nx,); h = h0 - d. ``mask`` (nx,) limits
    the deformable part (1 inside the window, 0 outside).
    """

    def __init__(self, x: np.ndarray, h0: np.ndarray, stiffness: float, mask: np.ndarray | None = None,
                 slice_z: np.ndarray | None = None):
        self.x = np.asarray(x, dtype=float)
        self.h0 = np.atleast_2d(h0).astype(float)
        self.k = float(stiffness)
        self.mask = np.ones_like(self.x) if mask is None else np.asarray(mask, dtype=float)
        self.size = self.h0.size
        self.slice_z = np.zeros(self.h0.shape[0]) if slice_z is None else slice_z

    def rest(self, P_ext: float) -> np.ndarray:
        return (P_ext / self.k * self.mask * np.ones_like(self.h0)).ravel()

    def response(self, p: np.ndarray) -> np.ndarray:
        self.structure_solves += 1
        return (-np.asarray(p) / self.k * self.mask).ravel()

    def gap(self, d: np.ndarray, check: bool = True) -> np.ndarray:
        h = self.h0 - np.reshape(d, self.h0.shape)
        return check_open(h, self.x, "spring wall") if check else h

    def loaded_columns(self, shape: tuple[int, int]) -> np.ndarray:
        return np.nonzero(np.broadcast_to(self.mask, shape).ravel())[0]

    def response_columns(self, columns: np.ndarray) -> np.ndarray:
        out = np.zeros((self.size, len(columns)))
        out[columns, np.arange(len(columns))] = -np.broadcast_to(self.mask, self.h0.shape).ravel()[columns] / self.k
        return out
