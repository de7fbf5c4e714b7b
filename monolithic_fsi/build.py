"""Build the models a scene needs, and only those: a rigid-wall scene assembles no finite
elements, a Bernoulli scene marches nothing.

``build(scene)`` returns the ``Models`` of a scene: the flow model, the slices, the stations, the
undeformed gap, the wall and the coupled problem over them. Everything that turns a scene into
numbers passes through here; the coupling below receives built models and load steps.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .coupling.problem import CoupledProblem
from .errors import InputError
from .fluid.base import FlowModel, Fluid
from .fluid.registry import make_flow_model
from .geometry import Slices, make_slices, pipe_height, replica_gap
from .scene import Scene, check_profile, profile_table
from .wall.base import Wall
from .wall.registry import make_wall

H_FLOOR = 1e-3  # the admissible gap inside an evaluation, relative to the smallest undeformed gap


@dataclass
class Models:
    """What a scene is solved with."""

    scene: Scene
    flow: FlowModel
    slices: Slices
    wall: Wall
    problem: CoupledProblem
    build_time_s: float

    @property
    def x(self) -> np.ndarray:
        return self.problem.x


def fluid_of(scene: Scene) -> Fluid:
    return Fluid(rho=scene.flow.rho, nu=scene.flow.nu_air)


def build_flow_model(scene: Scene) -> FlowModel:
    return make_flow_model(scene, fluid_of(scene))


def undeformed_gap(scene: Scene, x: np.ndarray) -> np.ndarray:
    """The gap of every slice on the stations x, shape (n_slices, nx), for the scene's geometry."""
    g = scene.geometry
    if g.kind == "replica":
        h = replica_gap(x, g.h_c0, g.D / 2, pipe_height(g.pipe_diameter, g.duct_width))
    else:
        xs, hs = profile_table(scene)
        check_profile(xs, hs)
        x = np.asarray(x, dtype=float)
        if x[0] < xs[0] - 1e-12 or x[-1] > xs[-1] + 1e-12:
            raise InputError(f"geometry.profile_x covers [{xs[0]:g}, {xs[-1]:g}] m but the fluid domain is "
                             f"[{x[0]:g}, {x[-1]:g}] m (geometry.x_in, geometry.x_out): extend the table")
        h = np.interp(x, xs, hs)
    return np.broadcast_to(h, (g.slices, np.size(x))).copy()


def build(scene: Scene) -> Models:
    """Flow model, slices, stations, wall and the coupled problem of a scene."""
    t0 = time.perf_counter()
    g = scene.geometry
    flow = build_flow_model(scene)
    slices = make_slices(g.duct_width, g.slices)
    x = flow.stations(g.x_in, g.x_out)
    h0 = undeformed_gap(scene, x)
    wall = make_wall(scene, x, h0, slices)
    problem = CoupledProblem(flow, wall, h_floor=H_FLOOR * float(h0.min()))
    return Models(scene, flow, slices, wall, problem, time.perf_counter() - t0)
