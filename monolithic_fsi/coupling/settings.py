"""The [coupling] keys: those of every method (``CouplingCommon``) and the documentation of the
keys several methods share (``CATALOGUE``).

The scene schema composes the [coupling] section from these and the ``Settings`` of every
registered method (registry.py: a method's own new key is declared in its Settings with
``params.param`` and needs no edit here); each method then takes the fields it names
(``registry.settings_for``). PETSc options are a dict (name without the dash: value) that the
PETSc-based methods put under their own options prefix; the command line's options after ``--``
are merged into it (they win). ``coupling_settings(**values)`` builds a [coupling] section outside a
scene (tests, studies).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..foundation.params import param
from ..foundation.registry import compose_section
from .criteria import DIVERGENCE_FACTOR, DIVERGENCE_RUN, MARCH_BUDGET, STAGNATION_RATIO, STAGNATION_WINDOW
from .predictors import PREDICTORS
from .registry import INNER, JACOBIANS, METHODS


@dataclass(frozen=True)
class CouplingCommon:
    """The [coupling] keys of every method."""

    method: str = param("iqnils", "fixed-point solver of the wall displacement (METHODS): segregated (the paper's "
                        "scheme), aitken, iqnils, a PETSc SNES type (nrichardson, anderson, ngmres, qn, newtonls, "
                        "newtontr), or monolithic (the slice fluxes as unknowns beside d)",
                        choices=METHODS.names,
                        source="measured: the fewest fluid marches among the methods that converge on every "
                               "extreme case where any method does (with jacobian = auto: its model Jacobian), "
                               "docs/coupling.md; the paper's segregated scheme is the cross-check and validate's")
    cv: float = param(1e-6, "convergence: largest displacement change between iterations", unit="m",
                      lo=0, lo_open=True, source="paper: cv ~ 1e-3 mm")
    iterations: int = param(6, "iterations it per load step of the paper's segregated scheme (also validate's "
                            "cross-check of the paper's scheme, whatever the method)",
                            lo=1, hi=100000, source="paper: it = 6")
    predictor: str = param("auto", "initial guess of a load step (PREDICTORS): the previous solution (constant), the "
                           "linear extrapolation of the last two (linear), or auto: constant for the paper's "
                           "segregated scheme, linear for the others",
                           choices=lambda: ("auto",) + PREDICTORS.names())
    max_cuts: int = param(3, "halvings of a load step that fails (not converged or the gap closes) before "
                          "the run stops with an error; the segregated scheme accepts its it iterations as "
                          "the paper does", lo=0, hi=20)
    march_budget: int = param(MARCH_BUDGET, "fluid marches per slice that one solve of a load step (or of one of "
                              "its halves) may spend before it is given up as not converged, its reason 'march "
                              "budget ... reached' (the ramp still halves it); every method, the paper's scheme "
                              "too (0 = no budget)", lo=0, hi=10**7,
                              source="measured: a converging solve spent at most 498 per slice (ngmres; newtonls "
                                     "420, iqnils 121) on the stability cases, docs/coupling.md (Failing fast)")


CATALOGUE = {
    "relaxation": param(1.0, "under-relaxation of the segregated update (1 = none)", lo=0, hi=1, lo_open=True),
    "max_iterations": param(50, "iteration cap per load step of every method but segregated", lo=1, hi=100000),
    "divergence_factor": param(DIVERGENCE_FACTOR, f"every method but segregated: a load step whose max abs(R) is "
                               f"above this multiple of its first on {DIVERGENCE_RUN} iterations in a row (or is not "
                               "finite) is stopped as diverged (0 = never)", lo=0,
                               source="measured: no converging step of the stability cases stayed above 100 x its "
                                      "first for two iterations (IQN-ILS recovers from single ones, up to 3e8 x; qn "
                                      "stayed above 10 x for 13), docs/coupling.md (Failing fast)"),
    "stagnation_window": param(STAGNATION_WINDOW, "every method but segregated: a load step whose smallest max "
                               f"abs(R) of the last this many iterations is not below {STAGNATION_RATIO:g} of the "
                               "smallest before them is stopped as stagnated (0 = never)", lo=0, hi=100000,
                               source="measured: the longest plateau of a converging IQN-ILS step was 19 iterations "
                                      "on the stability cases (qn's up to 48, at its cap), docs/coupling.md "
                                      "(Failing fast)"),
    "reuse": param(1, "iqnils: load steps whose secant information is kept for the next step (0 = none)",
                   lo=0, hi=50),
    "inner": param("iqnils", "monolithic: solver of the flux-augmented system (INNER): iqnils or a SNES type; newton: "
                   "the finite-strain wall's unknowns and equilibrium in the system, solved by Newton "
                   "(docs/coupling.md)", choices=INNER.names),
    "jacobian": param("auto", "model Jacobian of the coupled residual, a preconditioner of every method but "
                      "segregated and aitken: none, bernoulli (the flow sensitivity of a quasi-1D Bernoulli "
                      "flow whose pressure recovery is calibrated on the real flow: fewer marches on the "
                      "replica, worse near a critical coupling: docs/coupling.md), or auto: the method's own "
                      "default (bernoulli for iqnils, none for the others)", choices=("auto",) + JACOBIANS),
    "petsc_options": param({}, "PETSc options of the PETSc-based methods (name without '-': value), under the "
                           "options prefix fsi_; the command line after -- adds to them", kind=dict),
}


def coupling_section() -> type:
    """The [coupling] section's dataclass for the methods registered now."""
    return compose_section("Coupling", CouplingCommon, (METHODS,), CATALOGUE, module=__name__)


def coupling_settings(**values):
    """A [coupling] section with ``values`` (the others at their defaults), outside a scene."""
    return coupling_section()(**values)


def __getattr__(name: str):
    # the composed class by its title (how pickling finds a [coupling] section's class)
    if name == "Coupling":
        return coupling_section()
    raise AttributeError(name)
