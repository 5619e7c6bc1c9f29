"""The stopping test of --solver amg (app/algebra/amg.py, app/algebra/solver.py): each Krylov solve
stops on the true relative residual ||b - A x|| / ||b|| at rtol (default 1e-10, docs/solvers.md),
with no absolute floor, within its iteration limit, and one stopped short (its converged
reason negative) is an error even where the answers are not checked.

The residuals are computed here with dense numpy matrices; whole runs are compared with
the direct solver's answers (LU, backward stable), which differ from an iterative answer
by the iterative solves' residuals amplified by the conditions of M + mu K."""

import numpy as np
import pytest
import ufl
from dolfinx import mesh as dmesh
from mpi4py import MPI
from petsc4py import PETSc

from app.algebra.amg import PRESB, amg_ksp
from app.algebra.solver import LinearSolver
from app.common.compat import lagrange_element
from app.common.errors import SolveError
from app.common.jit import function_space
from app.tensor.integrator import PWRIntegrator
from tests.test_amg import TWO_D, difference, run


def shifted_laplacian(n, shift=1e-2):
    """The 2D five-point Laplacian on an n x n grid plus ``shift`` times the identity
    (SPD, condition about 8 / (pi^2 / n^2 + shift)), sequential AIJ, and dense."""
    size = n * n
    A = PETSc.Mat().createAIJ((size, size), nnz=5, comm=PETSc.COMM_SELF)
    for i in range(n):
        for j in range(n):
            row = i * n + j
            A.setValue(row, row, 4.0 + shift)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                if 0 <= i + di < n and 0 <= j + dj < n:
                    A.setValue(row, (i + di) * n + j + dj, -1.0)
    A.assemble()
    return A, A.convert("dense").getDenseArray().copy()


def vectors(A, scale=1.0, seed=3):
    b, x = A.createVecLeft(), A.createVecRight()
    b.array[:] = scale * np.random.default_rng(seed).standard_normal(b.getLocalSize())
    return b, x


def true_relative_residual(dense, b, x):
    return np.linalg.norm(b.array - dense @ x.array) / np.linalg.norm(b.array)


@pytest.mark.parametrize("rtol", [1e-6, 1e-10])
@pytest.mark.parametrize("scale", [1.0, 1e-9])
def test_cg_amg_stops_on_the_true_relative_residual(rtol, scale):
    """Below rtol whatever the size of b (no absolute floor), and the norm the KSP stopped
    on is the true residual's (not the preconditioned one's), to round-off."""
    A, dense = shifted_laplacian(24)
    ksp = amg_ksp(A, rtol)
    b, x = vectors(A, scale)
    ksp.solve(b, x)
    assert ksp.getConvergedReason() > 0
    found = true_relative_residual(dense, b, x)
    assert found <= rtol
    # the KSP's last residual norm is ||b - A x|| (1e-6 relative: the recurrence's drift)
    assert ksp.getResidualNorm() == pytest.approx(found * np.linalg.norm(b.array), rel=1e-6)
    ksp.destroy()


def test_linear_solver_default_rtol_is_1e_10():
    A, dense = shifted_laplacian(24)
    solver = LinearSolver(A, "amg")
    b, x = vectors(A)
    assert solver.solve(b, x) <= 1e-10
    assert true_relative_residual(dense, b, x) <= 1e-10
    solver.destroy()


def test_an_unchecked_solve_stopped_at_its_iteration_limit_is_an_error():
    """The time stepping's solves are unchecked (their residual is not computed): a Krylov
    solve that ends on its iteration limit (DIVERGED_ITS) still raises, through the bare
    solve the steppers call too."""
    A, _ = shifted_laplacian(24)
    solver = LinearSolver(A, "amg", checked=False)
    solver.ksp.getPC().setType("jacobi")  # many iterations, more than the 3 allowed here
    solver.ksp.setTolerances(max_it=3)
    b, x = vectors(A)
    with pytest.raises(SolveError, match="DIVERGED_(MAX_IT|ITS)"):
        solver.solve(b, x)
    with pytest.raises(SolveError, match="DIVERGED_(MAX_IT|ITS)"):
        solver.bare()(b, x)
    solver.destroy()


def test_a_solve_needing_over_a_hundred_iterations_converges():
    """The iteration limit (1000) is no stopping test of its own: CG with Jacobi on the
    shifted Laplacian, which needs more than a hundred iterations to 1e-10, reaches it."""
    A, dense = shifted_laplacian(40, shift=1e-4)
    solver = LinearSolver(A, "amg", refinements=0)
    solver.ksp.getPC().setType("jacobi")
    b, x = vectors(A)
    assert solver.solve(b, x) <= 1e-10
    assert solver.iterations[-1] > 100
    assert true_relative_residual(dense, b, x) <= 1e-10
    solver.destroy()


def test_presb_inner_solve_stopped_short_is_an_error():
    A, _ = shifted_laplacian(16)
    n = A.getSize()[0]
    M = PETSc.Mat().createAIJ((n, n), nnz=1, comm=PETSc.COMM_SELF)
    for i in range(n):
        M.setValue(i, i, 1.0)
    M.assemble()
    presb = PRESB(M, A, np.array([[0.05, 0.3], [-0.3, 0.05]]), np.zeros(0, PETSc.IntType))
    presb.ksp.getPC().setType("jacobi")
    presb.ksp.setTolerances(max_it=2)
    x, y = PETSc.Vec().createSeq(2 * n), PETSc.Vec().createSeq(2 * n)
    x.array[:] = np.random.default_rng(2).standard_normal(2 * n)
    with pytest.raises(SolveError, match="did not converge"):
        presb.apply(None, x, y)
    presb.release()


# the answers of whole runs at the default rtol 1e-10: each element's spatial solves leave
# a relative residual below it, amplified by the conditions of M + mu K (about 10 here)
# and accumulated over the 12 elements: u within 100 rtol of the direct answer (measured
# 2e-10 for k = 1, 1.4e-9 for k = 2; at rtol 1e-6 5e-7 and 8e-6)
DEFAULT_BOUND = 100 * 1e-10


@pytest.mark.parametrize("degree", [1, 2])
def test_the_command_line_default_rtol_gives_the_direct_answer(degree):
    args = [*TWO_D, "--degree", degree, "--assembly", "tensor", "--eps", "1e-12"]
    direct, iterative = run(args, "petsc"), run(args, "amg")
    assert difference(direct, iterative, "u_final") < DEFAULT_BOUND


def _integrator_run(solver):
    V = function_space(dmesh.create_rectangle(MPI.COMM_WORLD, [[0.0, 0.0], [2.0, 1.0]],
                                              [16, 8], dmesh.CellType.quadrilateral),
                       lagrange_element("quadrilateral", 1))
    integrator = PWRIntegrator(
        V, lambda u, w: u * w * ufl.dx,
        lambda u, w: ufl.inner(ufl.grad(u), ufl.grad(w)) * ufl.dx,
        u0=lambda X: np.sin(np.pi * X[0] / 2) * np.cos(np.pi * X[1]),
        v0=lambda X: X[1], degree=2, h=0.05, stabilization="projection", solver=solver)
    integrator.run(0.6)
    u = integrator.u.x.array.copy()
    integrator.destroy()
    return u


def test_the_integrators_amg_solves_stop_at_1e_10():
    """The integrator's engine at its default rtol (1e-10), k = 2 (PRESB's pairs): the
    direct answer within DEFAULT_BOUND."""
    direct, iterative = _integrator_run("petsc"), _integrator_run("amg")
    assert np.abs(iterative - direct).max() < DEFAULT_BOUND * np.abs(direct).max()
