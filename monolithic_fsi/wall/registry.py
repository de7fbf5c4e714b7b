"""The wall models a scene can name (``wall.model``): a name -> factory registry.

A factory ``factory(scene, x, h0, slices) -> Wall`` builds the wall over the flow stations x with
the undeformed gap h0 (n_slices, nx) and the slices; the scene schema takes the choices of
``wall.model`` from here. ``rigid`` assembles nothing; ``elastic`` builds the hex mesh of the
window (or reads ``wall.mesh``), assembles and factorizes the scikit-fem wall once.
"""
from __future__ import annotations

from typing import Callable

from ..errors import InputError
from .base import Wall


def mesh_spec(scene, **changes):
    """The ShellMeshSpec of the scene's latex window (``changes``: other element counts)."""
    from .mesh import ShellMeshSpec

    g, w = scene.geometry, scene.wall
    spec = ShellMeshSpec(R_outer=g.D / 2, thickness=w.thickness, a=g.window_a, b=g.window_b,
                         y_axis=g.h_c0 + g.D / 2, n_circ=w.n_circ, n_axial=w.n_axial, n_thick=w.n_thick)
    return spec.with_counts(**changes) if changes else spec


def wall_mesh(scene):
    """The hex mesh of the deformable window: the scene's mesh file, or generated."""
    from .mesh import read_mesh, shell_mesh

    if scene.wall.mesh:
        return read_mesh(scene.resolve(scene.wall.mesh))
    return shell_mesh(mesh_spec(scene))


def _rigid(scene, x, h0, slices) -> Wall:
    from .rigid import RigidWall

    return RigidWall(x, h0, slices.z, slices.width)


def _elastic(scene, x, h0, slices) -> Wall:
    from .elasticity import Material, WallModel
    from .fe import FEWall

    g, w = scene.geometry, scene.wall
    model = WallModel(wall_mesh(scene), Material(E=w.E, nu=w.nu), element=w.element)
    return FEWall(model, x, h0, slices, window_a=g.window_a, window_b=g.window_b, R=g.D / 2, h_c0=g.h_c0,
                  n_circ=w.n_circ, duct_width=g.duct_width)


_FACTORIES: dict[str, Callable] = {"rigid": _rigid, "elastic": _elastic}


def register_wall_model(name: str, factory: Callable) -> None:
    """Make ``wall.model = name`` build ``factory(scene, x, h0, slices)``."""
    if name in _FACTORIES:
        raise ValueError(f"wall model {name!r} is already registered")
    _FACTORIES[name] = factory


def wall_model_names() -> tuple[str, ...]:
    return tuple(_FACTORIES)


def make_wall(scene, x, h0, slices) -> Wall:
    name = scene.wall.model
    if name not in _FACTORIES:
        raise InputError(f"wall.model = {name!r}: unknown; allowed values are {', '.join(map(repr, _FACTORIES))}")
    return _FACTORIES[name](scene, x, h0, slices)
