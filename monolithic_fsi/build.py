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
                inlet_profile=f.inlet_profile, solver=f.solver, tol=f.tol, newton_tol=f.newton_tol)


def build_wall_mesh(scene: Scene):
    """The hex mesh of the deformable window: the scene's mesh file, or generated."""
    from .mesh import ShellMeshSpec, read_mesh, shell_mesh

    if scene.wall.mesh:
        return read_mesh(scene.resolve(scene.wall.mesh))
    g, w = scene.geometry, scene.wall
    spec = ShellMeshSpec(R_outer=g.D / 2, thickness=w.thickness, a=g.window_a, b=g.window_b,
                         y_axis=g.h_c0 + g.D / 2, n_circ=w.n_circ, n_axial=w.n_axial, n_thick=w.n_thick)
    return shell_mesh(spec)


def build_fe_wall(scene: Scene, x, h0, slices):
    """The factorized scikit-fem wall and its coupling adapter (assembled once per scene)."""
    from .coupling.fe_wall import FEWall
    from .structure import Material, WallModel

    g, w = scene.geometry, scene.wall
    model = WallModel(build_wall_mesh(scene), Material(E=w.E, nu=w.nu), element=w.element)
    return FEWall(model, x, h0, slices, window_a=g.window_a, window_b=g.window_b, R=g.D / 2, h_c0=g.h_c0,
                  n_circ=w.n_circ, duct_width=g.duct_width)
