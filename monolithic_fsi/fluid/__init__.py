"""Flow models of the 2D channel between the flat plate (y = 0) and the wall y = h(x).

Every model implements :class:`monolithic_fsi.fluid.base.FlowModel`; the scene picks one with
``flow.model`` ("rnsp", "bernoulli", "bernoulli_poiseuille").
"""
