"""Walls of the duct: the interface the coupling needs (``base.Wall``) and its implementations,
rigid, local springs, and the scikit-fem latex window (``fe.FEWall`` over ``elasticity.WallModel``
on the hexahedral meshes of ``mesh``); ``registry`` builds the one a scene names."""

ELEMENTS = ("hex1", "hex2", "q2q1")  # finite elements of the elastic wall (elasticity.py)
