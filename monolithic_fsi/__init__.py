"""monolithic_fsi: flow-induced collapse of the pharyngeal airway (Chouly et al. 2009 replica)."""
__version__ = "0.1.0"
