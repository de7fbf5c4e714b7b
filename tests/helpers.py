"""Values of the built-in replica scene that several tests use (the scene is their one source)."""
from monolithic_fsi.scene import load_scene
from monolithic_fsi.wall.registry import mesh_spec

REPLICA = load_scene()
R_OUTER = REPLICA.geometry.D / 2
HC0 = REPLICA.geometry.h_c0
THICKNESS = REPLICA.wall.thickness
WINDOW_A = REPLICA.geometry.window_a
WINDOW_B = REPLICA.geometry.window_b


def paper_mesh_spec(**changes):
    """The paper's mesh of the replica's window: 150 regular hexahedra, 15 around x 10 along z x 1
    through the thickness (other fields or counts through ``changes``)."""
    return mesh_spec(REPLICA, **{"n_circ": 15, "n_axial": 10, "n_thick": 1, **changes})
