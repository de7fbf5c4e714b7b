"""Run a scene: the load ramp, the solves, the results dict. Writing files is in output.py."""
from __future__ import annotations

import time

import numpy as np

from .build import build_flow_model
from .geometry import make_slices, undeformed_gap
from .progress import silent
from .quantities import step_record
from .scene import Scene


def run_rigid(scene: Scene, progress=silent) -> dict:
    """Flow only (a rigid wall): one flow solve per load step, warm-started from the previous."""
    t0 = time.perf_counter()
    g = scene.geometry
    model = build_flow_model(scene)
    slices = make_slices(g.duct_width, g.slices)
    x = model.stations(g.x_in, g.x_out)
    h = undeformed_gap(scene, x)
    steps, q_guess, marches = [], None, 0
    for i, Pe in enumerate(scene.ramp()):
        Ps = scene.outlet_pressure(Pe)
        sol = model.solve_pressure_drop(x, h, Pe, Ps, q_guess=q_guess)
        q_guess = sol.q
        marches += sol.marches
        rec = step_record(Pe, Ps, sol, x, h, slices, g.x_c16)
        rec.update(converged=True, reason="rigid wall: flow solve only", iterations=0)
        steps.append(rec)
        progress(f"step {i + 1}/{len(scene.ramp())}: Pe = {Pe:7.1f} Pa, Ps = {Ps:6.1f} Pa, "
                 f"Q = {rec['Q'] * 6e4:6.2f} l/min, P_c0 = {rec['P_c0']:8.2f} Pa")
    return {"scene": scene.name, "method": "rigid", "flow_model": model.name, "steps": steps,
            "totals": {"method": "rigid", "fluid_marches": marches, "structure_solves": 0,
                       "wall_time_s": time.perf_counter() - t0}}


def run_scene(scene: Scene, progress=silent, petsc_args: list[str] | None = None) -> dict:
    if scene.wall.model == "rigid":
        return run_rigid(scene, progress)
    from .coupling.driver import run_coupled  # builds the finite elements only when needed

    return run_coupled(scene, progress, petsc_args=petsc_args or [])
