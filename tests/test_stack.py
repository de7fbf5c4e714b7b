"""Smoke tests of the numerical stack, each asserting a real result."""
import numpy as np
import pytest


def test_petsc_snes_anderson_solves_x_equals_cos_x():
    import petsc4py

    petsc4py.init([])
    from petsc4py import PETSc

    def residual(snes, x, f):
        xa = x.getArray(readonly=True)
        f.setArray(xa - np.cos(xa))

    x = PETSc.Vec().createSeq(1)
    f = x.duplicate()
    snes = PETSc.SNES().create(comm=PETSc.COMM_SELF)
    snes.setType("anderson")
    snes.setFunction(residual, f)
    snes.setTolerances(rtol=1e-14, atol=1e-14, stol=1e-16, max_it=100)
    x.set(0.0)
    snes.solve(None, x)
    root = 0.7390851332151607  # the Dottie number
    assert snes.getConvergedReason() > 0
    assert x.getArray()[0] == pytest.approx(root, abs=1e-12)
    assert snes.getIterationNumber() < 30
    snes.destroy()


def test_sundials_ida_and_cvode_on_an_oscillator():
    # y'' + y = 0, y(0) = 1, y'(0) = 0: y = cos t
    from sksundae.cvode import CVODE
    from sksundae.ida import IDA

    t = np.linspace(0.0, 2 * np.pi, 41)

    def rhs(t, y, yp):
        yp[0] = y[1]
        yp[1] = -y[0]

    def res(t, y, yp, r):
        r[0] = yp[0] - y[1]
        r[1] = yp[1] + y[0]

    cv = CVODE(rhs, rtol=1e-10, atol=1e-12).solve(t, np.array([1.0, 0.0]))
    ida = IDA(res, rtol=1e-10, atol=1e-12).solve(t, np.array([1.0, 0.0]), np.array([0.0, -1.0]))
    for sol in (cv, ida):
        assert sol.success
        np.testing.assert_allclose(sol.y[:, 0], np.cos(t), atol=1e-7)


def test_scikit_fem_mass_of_unit_square_and_laplace_patch():
    from skfem import Basis, BilinearForm, ElementQuad1, MeshQuad, asm, condense, solve
    from skfem.helpers import dot, grad

    mesh = MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 2, 3))
    basis = Basis(mesh, ElementQuad1())

    @BilinearForm
    def mass(u, v, w):
        return u * v

    @BilinearForm
    def laplace(u, v, w):
        return dot(grad(u), grad(v))

    M = asm(mass, basis)
    assert M.sum() == pytest.approx(2.0, rel=1e-13)  # the area of [0,1]x[0,2]
    # a linear field is harmonic: Q1 reproduces it exactly from its boundary values
    K = asm(laplace, basis)
    exact = 1.0 + 2.0 * mesh.p[0] - 0.5 * mesh.p[1]
    u = solve(*condense(K, np.zeros(basis.N), x=exact, D=basis.get_dofs()))
    np.testing.assert_allclose(u, exact, atol=1e-12)


def test_meshio_round_trip_of_a_hex_mesh(tmp_path):
    import meshio

    points = np.array([[i, j, k] for k in (0, 1) for j in (0, 1) for i in (0, 1)], dtype=float)
    cells = [("hexahedron", np.array([[0, 1, 3, 2, 4, 5, 7, 6]]))]
    mesh = meshio.Mesh(points, cells, point_data={"u": points * 2.0}, cell_data={"tag": [np.array([7])]})
    for suffix in (".vtu", ".xdmf"):
        path = tmp_path / f"cube{suffix}"
        mesh.write(path)
        back = meshio.read(path)
        np.testing.assert_allclose(back.points, points)
        assert back.cells[0].type == "hexahedron"
        np.testing.assert_array_equal(back.cells[0].data, cells[0][1])
        np.testing.assert_allclose(back.point_data["u"], points * 2.0)
