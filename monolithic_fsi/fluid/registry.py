"""The flow models a scene can name (``flow.model``): the registry ``FLOW_MODELS``.

An entry's factory ``factory(scene, fluid) -> FlowModel`` reads its settings from the scene's
[flow] section, whose keys the scene schema composes from the entries' ``settings`` (the common
keys, the model and the air's properties, are ``FlowCommon``); a registered model is selectable at
once, with its own keys (docs/architecture.md has a worked example). The built-in models are
imported only when built (RNSP's numba kernels compile on first use).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..foundation.params import param
from ..foundation.registry import Registry
from .base import FlowModel, Fluid
from .settings import CATALOGUE, BernoulliSettings, NavierStokesSettings, RNSPSettings  # noqa: F401 (CATALOGUE)

FLOW_MODELS = Registry("flow model", "flow.model")


@dataclass(frozen=True)
class FlowCommon:
    """The [flow] keys of every model: which model, and the air."""

    model: str = param("rnsp", "flow model of each slice's channel (FLOW_MODELS): rnsp (paper eq. 2), bernoulli (jet "
                       "at the minimum gap), bernoulli_poiseuille, navier_stokes (the reference; low drops only)",
                       choices=FLOW_MODELS.names, source="paper: RNSP")
    rho: float = param(1.2, "air density", unit="kg/m^3", lo=0, lo_open=True, source="assumed: standard air")
    nu_air: float = param(1.5e-5, "air kinematic viscosity", unit="m^2/s", lo=0, lo_open=True,
                          source="assumed: standard air")
    closed_gap: float = param(1e-5, "a slice whose narrowest gap is at or below this carries no flux (closed: the "
                              "latex on the plate); above the coupling's numerical floor", unit="m", lo=0,
                              lo_open=True, hi=1e-3,
                              source="assumed: the lubrication flux of such a gap is below 1e-4 of the replica's "
                                     "flow (docs/closure.md)")


@FLOW_MODELS.register("rnsp", settings=RNSPSettings, doc="RNSP (paper eq. 2): boundary layers and separation")
def _rnsp(scene, fluid: Fluid) -> FlowModel:
    from .rnsp import RNSP

    s = FLOW_MODELS["rnsp"].settings_from(scene.flow)
    return RNSP(fluid, nx=s.nx, ny=s.ny, x_cluster=s.x_cluster, y_cluster=s.y_cluster,
                inlet_profile=s.inlet_profile, solver=s.solver, tol=s.tol, newton_tol=s.newton_tol)


def _bernoulli(viscous: bool):
    def build(scene, fluid: Fluid) -> FlowModel:
        from .bernoulli import Bernoulli

        return Bernoulli(fluid, viscous=viscous, nx=scene.flow.nx)
    return build


FLOW_MODELS.add("bernoulli", _bernoulli(False), settings=BernoulliSettings,
                doc="quasi-1D Bernoulli flow with a jet at the minimum gap")
FLOW_MODELS.add("bernoulli_poiseuille", _bernoulli(True), settings=BernoulliSettings,
                doc="Bernoulli with a jet and a Poiseuille viscous loss")


def _navier_stokes(scene, fluid: Fluid) -> FlowModel:
    from .navier_stokes import build

    return build(scene, fluid)


FLOW_MODELS.add("navier_stokes", _navier_stokes, settings=NavierStokesSettings,
                doc="steady 2D Navier-Stokes (scikit-fem Taylor-Hood), the independent reference; low drops only "
                    "(docs/navier_stokes.md)")


def register_flow_model(name: str, factory, *, settings: type | None = None, **kwargs):
    """Make ``flow.model = name`` build ``factory(scene, fluid)``; ``settings``: a frozen
    dataclass of the [flow] keys it adds (made with params.param)."""
    return FLOW_MODELS.add(name, factory, settings=settings, **kwargs)


def flow_model_names() -> tuple[str, ...]:
    return FLOW_MODELS.names()


def make_flow_model(scene, fluid: Fluid) -> FlowModel:
    return FLOW_MODELS[scene.flow.model].factory(scene, fluid)
