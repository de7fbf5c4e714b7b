"""Build the models a scene needs, and only those: a rigid-wall scene assembles no finite
elements, a Bernoulli scene marches nothing."""
from __future__ import annotations

from .fluid.base import FlowModel, Fluid
from .scene import Scene


def fluid_of(scene: Scene) -> Fluid:
    return Fluid(rho=scene.flow.rho, nu=scene.flow.nu_air)


def build_flow_model(scene: Scene) -> FlowModel:
    f = scene.flow
    if f.model in ("bernoulli", "bernoulli_poiseuille"):
        from .fluid.bernoulli import Bernoulli

        return Bernoulli(fluid_of(scene), viscous=f.model == "bernoulli_poiseuille", nx=f.nx)
    from .fluid.rnsp import RNSP  # imported here: the numba kernels compile only when needed

    return RNSP(fluid_of(scene), nx=f.nx, ny=f.ny, x_cluster=f.x_cluster, y_cluster=f.y_cluster,
                inlet_profile=f.inlet_profile, solver=f.solver)
