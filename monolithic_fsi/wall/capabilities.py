"""What a wall can do beyond the ``Wall`` interface: small declared protocols.

A wall class declares the capabilities it provides (``Wall.capabilities``, a frozenset of the
protocol classes below) and so does its registry entry (``wall/registry.py``); a coupling method,
an inner solver or a study declares what it requires. The scene check compares the two
declarations before anything is built, and code that needs a capability asks
``wall.has(Capability)``: nothing probes a wall for an attribute or tests its concrete class.
``tests/test_contracts.py`` holds every registered wall to the members of what it declares.

* ``LinearResponse``: d = rest(P_ext) + response(p) holds exactly (small displacements, paper
  eq. 1): the nested coupling map of such a wall is one back-substitution.
* ``FieldWriter``: the wall writes its displacement, strain and stress fields (VTU).
* ``FiniteElementWall``: a finite-element wall whose mass, stiffness and load map the dynamics use.
* ``Prestressed``: the wall's dynamics linearize about a loaded static state (its tangent), not
  about the unloaded stiffness.
* ``NewtonSystemWall``: the wall's own unknowns and equilibrium residual can join the coupled
  Newton system (``coupling.inner = "newton"``).
* ``PlateContact``: the wall rests on the plate instead of crossing it (``wall.contact =
  "plate"``): its displacement is the contact-constrained one and ``contact_state`` gives the
  contact region and forces (docs/contact.md).
"""
from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class LinearResponse(Protocol):
    """A wall linear in its loads: ``displacement(P_ext, p) = rest(P_ext) + response(p)`` exactly."""

    def rest(self, P_ext: float) -> np.ndarray: ...

    def response(self, p: np.ndarray) -> np.ndarray: ...


class FieldWriter(Protocol):
    """A wall that writes its fields under the water pressure P_ext and the air pressure p."""

    def write_fields(self, path, P_ext: float, p: np.ndarray, full: bool = False): ...


class FiniteElementWall(Protocol):
    """A finite-element wall: ``model`` (mass, stiffness, boundary conditions), the full-vector
    indices of the interface unknowns, the load map from station pressures to nodal forces and
    the full displacement vector of a load."""

    model: Any
    interface_dofs: np.ndarray
    load_matrix: Any

    def full_displacement(self, P_ext: float, p: np.ndarray) -> np.ndarray: ...


class Prestressed(Protocol):
    """A wall whose small motions are those of its tangent about a loaded static state."""

    def static_state(self, P_ext: float, p: np.ndarray | None = None, start: Any = None) -> Any: ...

    def tangent_stiffness(self, state) -> Any: ...

    def station_loads(self, state) -> Any: ...

    def interface_displacement(self, state) -> np.ndarray: ...


class NewtonSystemWall(Protocol):
    """A wall whose unknowns x (``n_free`` of them) and equilibrium residual take part in the
    coupled Newton system of the wall and the slice fluxes."""

    n_free: int

    def current_unknowns(self) -> np.ndarray: ...

    def interface_of(self, x: np.ndarray) -> np.ndarray: ...

    def equilibrium_residual(self, x: np.ndarray, P_ext: float, p: np.ndarray, tangent: bool = False): ...

    def pressure_derivative(self, x: np.ndarray): ...

    def factor(self, K): ...

    def accept(self, x: np.ndarray, P_ext: float, p: np.ndarray) -> None: ...

    def area_per_interface_node(self) -> float: ...


class PlateContact(Protocol):
    """A wall that rests on the plate y = 0 instead of crossing it: ``displacement`` and ``rest``
    are the contact-constrained ones; ``contact_state(P_ext, p)`` is the contact solve under the
    water P_ext and the air p (n_slices, nx; None: no flow), a ``wall.contact.WallContactResult``
    (its points in contact, forces, pressures, gaps, residual)."""

    def contact_state(self, P_ext: float, p: np.ndarray | None = None) -> Any: ...


CAPABILITIES: tuple[type, ...] = (LinearResponse, FieldWriter, FiniteElementWall, Prestressed, NewtonSystemWall,
                                  PlateContact)


def capability_name(capability: type) -> str:
    """The name a capability is shown by in messages and docs."""
    return capability.__name__


def missing_members(obj, capability: type) -> list[str]:
    """The members of ``capability`` that ``obj`` lacks (the contract tests' check of a wall's
    declaration; not for use at run time, where the declaration is trusted)."""
    names = set(getattr(capability, "__annotations__", {})) | {
        n for n, v in vars(capability).items() if callable(v) and not n.startswith("_")}
    return sorted(n for n in names if not hasattr(obj, n))
