"""RNSP (march and global) against the steady Navier-Stokes reference on the replica channel.

Tolerances and their justification: docs/rnsp_vs_ns.md. The comparison code is
validation/compare_rnsp_ns.py (same functions). Default: Re = 100 with the NS reference on the
cheap 80 x 16 mesh (its plate pressures are within 1e-4 of the drop of the 160 x 32 ones,
docs/navier_stokes.md). ``-m slow``: Re = 100 and 200 on the recommended 160 x 32 NS mesh, RNSP on
its recommended and on a fine grid.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[1] / "validation" / "compare_rnsp_ns.py"
_spec = importlib.util.spec_from_file_location("compare_rnsp_ns", _PATH)
cmp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cmp)

# Stated tolerances (docs/rnsp_vs_ns.md, valid for 50 <= Re <= 300 on the replica), all pressures
# relative to the NS drop dp = p(x_in) - p(16 mm):
TOL_DROP = 0.015  # total drop at the same q (= the pressure at 16 mm)
TOL_FLUX = 0.01  # flux at the NS drop imposed
TOL_P_ATTACHED = 0.10  # plate pressure p(x) - p(x_in), x < x_sep(NS), includes P_c^0
TOL_P_SEPARATED = 0.05  # plate pressure, x_sep(NS) < x <= 16 mm
SEP_DELAY_MM = (0.5, 2.0)  # RNSP separates this much downstream of NS (upper wall)
# march and global: same discrete equations upstream of separation
TOL_SOLVERS_ATTACHED = 1e-4


def _check(ns, Re, grid, solvers=cmp.SOLVERS):
    res = {}
    for solver in solvers:
        rn = cmp.rnsp_solution(solver, grid, Re)
        c = cmp.compare(ns, rn)
        rq = cmp.rnsp_solution(solver, grid, Re, dp=c["dp_ns"])
        c["q_err"] = rq["q"] / ns["q"] - 1.0
        msg = f"Re {Re}, {solver}, {grid}: {c}"
        assert abs(c["dp_err"]) <= TOL_DROP, msg
        assert abs(c["q_err"]) <= TOL_FLUX, msg
        assert c["max_err_att"] <= TOL_P_ATTACHED, msg
        assert abs(c["pc0_err"]) <= TOL_P_ATTACHED, msg
        assert c["max_err_sep"] <= TOL_P_SEPARATED, msg
        assert SEP_DELAY_MM[0] <= 1e3 * c["dsep"] <= SEP_DELAY_MM[1], msg
        # the flux error at an imposed drop follows the drop error at an imposed flux
        # (opposite sign, smaller: dp grows faster than linearly with q)
        assert np.sign(c["q_err"]) == -np.sign(c["dp_err"]) or abs(c["q_err"]) < 1e-3, msg
        assert abs(c["q_err"]) <= abs(c["dp_err"]) + 1e-3, msg
        res[solver] = (rn, c)
    if len(res) == 2:
        (rm, cm), (rg, cg) = res["march"], res["global"]
        att = rm["x"] < ns["sep_upper"] - 1e-3  # 1 mm upstream of the NS separation
        assert np.max(np.abs(rm["p"][att] - rg["p"][att])) <= TOL_SOLVERS_ATTACHED * cm["dp_ns"]
    return res


@pytest.fixture(scope="module")
def ns100_coarse():
    return cmp.ns_reference(100, grids=("recommended",), mesh=(80, 16), extend_outlet=0.1)


def test_rnsp_matches_ns_at_re100(ns100_coarse):
    ns = ns100_coarse
    assert ns["sep_lower"] == []  # NS: the jet stays on the plate
    assert 7e-3 < ns["sep_upper"] < 9e-3
    res = _check(ns, 100, cmp.GRIDS["recommended"])
    # the reduced model (p_y = 0, symmetric Prandtl mapping) separates on both walls at the
    # same x, where the NS plate stays attached: a model property documented in rnsp_vs_ns.md
    for rn, c in res.values():
        assert len(rn["sep_lower"]) == 1
        assert abs(rn["sep_lower"][0] - rn["sep_upper"]) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("Re", [100, 200])
def test_rnsp_matches_ns_recommended_mesh(Re):
    ns = cmp.ns_reference(Re, grids=("recommended", "fine"), mesh=(160, 32))
    rec = _check(ns, Re, cmp.GRIDS["recommended"])
    fine = _check(ns, Re, cmp.GRIDS["fine"])
    # RNSP's grid error is far below its model error: the grid does not explain the discrepancy
    for s in cmp.SOLVERS:
        (_, cr), (_, cf) = rec[s], fine[s]
        assert abs(cr["pc0_err"] - cf["pc0_err"]) < 0.1 * abs(cf["pc0_err"])
        assert abs(cr["max_err_att"] - cf["max_err_att"]) < 0.1 * cf["max_err_att"]
