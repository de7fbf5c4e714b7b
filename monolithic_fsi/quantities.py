"""The quantities users read off a solution: sensor pressures, flux, h_c(z), A_c."""
from __future__ import annotations

import numpy as np

from .fluid.base import FlowSolution
from .geometry import Slices, constriction_area_slices, constriction_height


def sensor_pressure(sol: FlowSolution, slices: Slices, x0: float, z0: float = 0.0) -> float:
    """Pressure at the plate sensor (x0, z0), Pa: linear in x along each slice, then linear in z
    between slice centres (the sensors of the paper sit on the duct's centre line, z = 0)."""
    p_slices = sol.pressure_at(x0)
    if slices.count == 1:
        return float(p_slices[0])
    return float(np.interp(z0, slices.z, p_slices))


def total_flux(sol: FlowSolution, slices: Slices) -> float:
    """Volume flow rate Q = sum of q_k times the slice width (m^3/s)."""
    return float(np.sum(sol.q * slices.width))


def step_record(Pe: float, Ps: float, sol: FlowSolution, x: np.ndarray, h: np.ndarray, slices: Slices,
                x_c16: float) -> dict:
    """One load step of the results file (the flow part; the coupling adds its own keys)."""
    h_c, x_c = constriction_height(x, h)
    return {
        "Pe": Pe, "Ps": Ps, "Q": total_flux(sol, slices),
        "P_c0": sensor_pressure(sol, slices, 0.0), "P_c16": sensor_pressure(sol, slices, x_c16),
        "A_c": constriction_area_slices(h_c, slices), "h_c": h_c.tolist(), "x_c": x_c.tolist(),
        "z": slices.z.tolist(),
        "flow": [{"x": sol.x.tolist(), "p": sol.p[k].tolist(), "h": h[k].tolist(), "q": float(sol.q[k]),
                  "tau_lower": sol.tau_lower[k].tolist(), "tau_upper": sol.tau_upper[k].tolist(),
                  "separation_x": sol.separation_x[k] if sol.separation_x else [],
                  "reattachment_x": sol.reattachment_x[k] if sol.reattachment_x else []}
                 for k in range(slices.count)],
        "fluid_marches": sol.marches,
    }
