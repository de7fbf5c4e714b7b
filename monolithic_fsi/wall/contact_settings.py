"""The [wall] keys of the contact solvers (wall/contact.py), light to import: the scene composes
the [wall] section from them without importing the solvers."""
from __future__ import annotations

from dataclasses import dataclass

from ..foundation.params import param


@dataclass(frozen=True)
class ContactSettings:
    """The keys of every contact solver."""

    contact_tol: float = param(1e-12, "complementarity tolerance of the contact solve: the largest "
                               "|min(gap, D_ii lambda_i)| over the candidate points (gap >= 0, contact force >= 0, "
                               "their product 0)", unit="m", lo=0, lo_open=True,
                               source="assumed: about 5e-10 of the replica's gap h_c0 = 1.84 mm; both solvers end at the "
                                      "round-off of their last linear solve, far below it (docs/contact.md)")
    contact_max_iterations: int = param(500, "iteration cap of the contact solve (active-set updates, or Newton "
                                        "steps of the VI solver)", lo=1, hi=100000,
                                        source="assumed: the replica at P_ext = 1500 Pa takes fewer than 20 "
                                               "(docs/contact.md)")


@dataclass(frozen=True)
class VISettings(ContactSettings):
    """The keys of PETSc's VI solver."""

    contact_petsc_options: dict = param({}, "PETSc options of the VI contact solver (name without '-' and without "
                                        "the prefix wall_contact_: value), e.g. snes_type = 'vinewtonssls' or "
                                        "snes_monitor", kind=dict)
