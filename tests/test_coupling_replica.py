"""The coupled replica (RNSP flow in slices, scikit-fem wall) solved by every coupling method.

A coarse flow grid keeps the test fast; the methods must agree with each other within what the
stopping test max |R| < cv allows, which is derived here from cv rather than chosen:
  A_c:   |dA_c|  <= 2 W cv / (1 - rho)      with rho = 0.75 bounding the contraction of the
         fixed-point map (Picard residual ratios measured on this scene, P_ext = 100-700 Pa:
         0.12-0.73 above the flow solver's noise level of ~1e-9 m)
  P_c^0: |dP_c0| <= 2 cv (Pe_max / h_c0) / (1 - rho)   (P_c^0 moves by ~Pe_max per h_c0 of gap)
"""
import json

import numpy as np
import pytest

from monolithic_fsi.commands import main
from monolithic_fsi.case.build import build
from monolithic_fsi.studies.compare import compare_methods
from monolithic_fsi.case.simulation import run_scene
from monolithic_fsi.scene import load_scene

COARSE = ["flow.nx=150", "flow.ny=40", "loading.P_ext=300"]


@pytest.fixture(scope="module")
def comparison():
    scene = load_scene(None, COARSE)
    methods = ["segregated", "aitken", "nrichardson", "anderson", "ngmres", "qn", "newtonls", "iqnils", "monolithic",
               "iqnils+bernoulli", "anderson+bernoulli", "monolithic+bernoulli"]
    return scene, *compare_methods(scene, methods)


def test_every_method_converges_to_the_same_curves(comparison):
    scene, ref, runs = comparison
    cv, W, rho = scene.coupling.cv, scene.geometry.duct_width, 0.75
    tol_A = 2 * W * cv / (1 - rho)
    tol_P = 2 * cv * scene.loading.Pe_max / scene.geometry.h_c0 / (1 - rho)
    for run in runs:
        if run.label == "segregated":
            continue
        assert run.steps is not None, f"{run.label} failed: {run.error}"
        assert all(s.converged for s in run.steps), run.label
        assert np.max(np.abs(run.A_c - ref.A_c)) < tol_A, run.label
        assert np.max(np.abs(run.P_c0 - ref.P_c0)) < tol_P, run.label


def test_papers_segregated_scheme_is_as_close_as_its_residuals_allow(comparison):
    # st = 8, it = 6, cv = 1e-3 mm: the paper accepts a step after 6 passes; the residual it reports
    # is that of the displacement it accepts, so its error is bounded like every method's, with its
    # own residual in place of cv (the bounds of the module docstring)
    scene, ref, runs = comparison
    seg = next(r for r in runs if r.label == "segregated")
    assert [s.iterations for s in seg.steps][1:] == [min(6, s.iterations) for s in seg.steps][1:]
    W, rho, cv_ref = scene.geometry.duct_width, 0.75, scene.coupling.cv / 1e3
    res = seg.result.curve("residual")
    assert np.all(np.abs(seg.A_c - ref.A_c) <= 2 * W * (res + cv_ref) / (1 - rho))
    assert np.all(np.abs(seg.P_c0 - ref.P_c0) <= 2 * (res + cv_ref) * scene.loading.Pe_max / scene.geometry.h_c0
                  / (1 - rho))
    assert np.any(res > scene.coupling.cv)  # (and the cap does leave steps unconverged here)


def test_closure_and_physics_of_the_coupled_curves(comparison):
    scene, ref, _ = comparison
    A0 = ref.A_c[0]
    # at Pe = 0 only the water acts: the window bulges into the duct (A_c below W h_c0)
    assert A0 < scene.geometry.duct_width * scene.geometry.h_c0
    # the Venturi suction closes the duct further as Pe rises (to the maximum of the ramp)
    assert np.min(ref.A_c) < A0
    assert all(np.isfinite(s.Q) and s.Q >= 0 for s in ref.steps)
    Q = ref.result.curve("Q")
    assert np.all(np.diff(Q) > 0)  # more inlet pressure, more flow


def test_a_method_that_cannot_converge_fails_clearly_and_keeps_the_solved_steps(tmp_path, capsys):
    out = tmp_path / "r.json"
    code = main(["run", "--quiet", *sum((["--set", o] for o in COARSE), []), "--set", "coupling.method=anderson",
                 "--set", "coupling.max_iterations=1", "--set", "coupling.max_cuts=1",
                 "--output-dir", str(tmp_path), "--json", str(out)])
    err = capsys.readouterr().err
    assert code == 3
    assert "load step 2" in err and "DIVERGED_MAX_IT" in err and "residual history" in err
    data = json.loads(out.read_text())
    assert data["complete"] is False and len(data["steps"]) == 1


def test_run_json_has_the_coupled_keys(tmp_path):
    scene = load_scene(None, COARSE + ["loading.steps=3", "loading.Pe_max=400"])
    res = run_scene(scene).to_dict()
    step = res["steps"][-1]
    for key in ("Pe", "Ps", "Q", "P_c0", "P_c16", "A_c", "iterations", "fluid_marches", "residual", "converged",
                "reason", "h_c", "z", "flow"):
        assert key in step
    for key in ("method", "fluid_marches", "structure_solves", "wall_time_s"):
        assert key in res["totals"]
    assert len(step["h_c"]) == len(step["z"]) == scene.geometry.slices


def test_fewest_marches_with_the_model_preconditioned_monolithic_system(comparison):
    # the monolithic system (one march per slice per evaluation) preconditioned by the model
    # Jacobian needs at most a third of the paper's scheme's marches, at a tighter accuracy
    # (measured on the default grid: 160-165 of 613, docs/coupling.md)
    scene, ref, runs = comparison
    by = {r.label: r for r in runs}
    seg, best = by["segregated"], by["monolithic+bernoulli"]
    assert 3 * best.fluid_marches <= seg.fluid_marches
    for q in ("A_c", "P_c0"):
        err = lambda r: np.max(np.abs(getattr(r, q) - getattr(ref, q)))
        assert err(best) <= err(seg), q


def test_on_a_soft_replica_picard_fails_where_anderson_converges():
    # E = 0.5 MPa (a third of the latex's), no load-step cuts. The loop gain of the coupling is
    # rho = 0.67 there (docs/coupling.md): Picard removes a third of the error per pass, so it cannot
    # reach cv in the paper's it = 6 passes. The paper's scheme accepts its steps at the cap, their
    # error bounded by what the reported residual of the accepted state allows,
    # |dA_c| <= W (max|R| + cv) / (1 - rho), and above what a converged step allows; SNES
    # nrichardson (Picard without the cap) converges, in more passes than six (it met a
    # constriction RNSP could not solve at load step 3 before the RNSP fallback's fail-fast and the
    # closed slices); PETSc's Anderson converges at every load step. The paper's scheme may meet such
    # a constriction too within its six passes (round-off decides: it did on one machine at load
    # step 3), so it runs with the default load-step cuts; the bound holds for every accepted state.
    from dataclasses import replace

    from monolithic_fsi.coupling.ramp import solve_ramp
    from monolithic_fsi.case.simulation import solve

    scene = load_scene(None, ["wall.E=5e5", "coupling.max_cuts=0", "wall.contact='none'"])  # (no obstacle)
    models = build(scene)
    rho, W, cv = 0.67, scene.geometry.duct_width, scene.coupling.cv
    # SNES nrichardson (Picard without the cap) needs more passes than the paper's six at some step
    picard = solve_ramp(models.problem.fresh(), scene.load_steps(), replace(scene.coupling, method="nrichardson"))
    assert all(r.outcome.converged for r in picard)
    assert max(r.outcome.iterations for r in picard) > scene.coupling.iterations
    ref = solve(replace(models, problem=models.problem.fresh()), coupling=replace(scene.coupling, method="anderson"))
    assert all(s.converged and s.load_cuts == 0 for s in ref.steps)
    seg = solve(replace(models, problem=models.problem.fresh()),
                coupling=replace(scene.coupling, method="segregated", max_cuts=3))
    assert sum(not s.converged for s in seg.steps) >= 5
    dA = np.abs(seg.curve("A_c") - ref.curve("A_c"))
    assert np.all(dA <= W * (seg.curve("residual") + cv) / (1 - rho))
    assert dA.max() > W * cv / (1 - rho)


def test_fe_wall_response_columns_are_its_responses_to_unit_pressures():
    problem = build(load_scene(None, ["wall.n_circ=6", "wall.n_axial=4", "flow.nx=60", "flow.ny=30"])).problem
    wall = problem.wall
    shape = wall.pressure_shape
    cols = wall.loaded_columns()
    inside = np.nonzero(np.abs(problem.x) < scene_window_a())[0]
    stations = np.divmod(cols, shape[1])[1]  # the window, and the neighbours its loads interpolate from
    assert stations.min() >= inside[0] - 1 and stations.max() <= inside[-1] + 1
    pick = cols[[0, cols.size // 2, -1]]
    C = wall.response_columns(pick)
    for j, c in enumerate(pick):
        e = np.zeros(shape[0] * shape[1])
        e[c] = 1.0
        np.testing.assert_allclose(C[:, j], wall.response(e.reshape(shape)), rtol=1e-9,
                                   atol=1e-12 * np.abs(C[:, j]).max())


def scene_window_a() -> float:
    return load_scene(None).geometry.window_a


def test_slices_beyond_a_narrow_window_run_over_the_rigid_support():
    # b = 7 mm < 7.2 mm, the centre of the outer slices of a 5-slice 18 mm duct: their gap is the
    # undeformed one whatever the wall does, the inner slices' gap moves
    models = build(load_scene(None, ["geometry.window_b=0.007", "wall.n_circ=6", "wall.n_axial=4",
                                     "flow.nx=60", "flow.ny=30"]))
    problem, slices = models.problem, models.slices
    assert np.all(np.abs(slices.z[[0, -1]]) > 0.007)
    d = problem.rest(700.0)
    h = problem.wall.gap(d)
    np.testing.assert_array_equal(h[[0, -1]], problem.wall.h0[[0, -1]])
    assert np.all(np.min(h[1:-1], axis=1) < np.min(problem.wall.h0[1:-1], axis=1))
