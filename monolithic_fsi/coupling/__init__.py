"""Coupling of the flow and the wall: the wall-displacement fixed point d = G(d).

Small swappable pieces (in the spirit of CoCoNuT): a *wall* maps air pressures to interface
displacements and displacements to channel gaps (``interface.py``); a ``CoupledProblem`` holds
one wall, one flow model and the counters (``problem.py``); solvers iterate on it:
the paper's segregated scheme and Aitken relaxation (``segregated.py``), PETSc SNES
(``snes.py``) and the flux-augmented monolithic system (``monolithic.py``); ``driver.py`` runs
a scene's load ramp with any of them.
"""
