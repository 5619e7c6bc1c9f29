"""Fast diagonalization on product grids (app/algebra/separable.py) against PETSc's LU.

The structure is found from the DOF positions and checked against DOLFINx's matrices: its
solves must be the sparse factor's to round-off for a real shift, a complex pair's 2 x 2
block and the mass matrix, on the rectangle and in the box, with free and fixed sides; it
must not be taken where M and K are no Kronecker products (a coefficient that varies, data
on part of a side, positions that do not match, a short axis too long); and whole runs
(PWR, Gauss-Legendre, Newmark, ParaDiag windows, nested --adapt meshes) must give the runs
with the sparse solver (``--solver petsc``, which keeps it) to round-off.
"""

import numpy as np
import pytest
from mpi4py import MPI

from app.algebra.decoupled import eliminate_interleaved, kron_matrix
from app.algebra.separable import SeparableLines, product_of
from app.algebra.solver import LinearSolver
from app.cli.wave_options import expression_variables
from app.common.timing import Phases
from app.inputs.options import resolve
from app.problems.semidiscrete import semidiscrete_wave
from app.wave import OPTIONS, PROG, execute

RECTANGLE = ["--length", 3, "--height", 2, "--nx", 6, "--ny", 4]
BOX = ["--length", 2, "--height", 1, "--depth", 1, "--nx", 4, "--ny", 2, "--nz", 3]
FIXED = ["--boundary", "left=0", "--boundary", "top=0"]
BLOCKS = [np.array([[0.0]]), np.array([[0.37]]), np.array([[0.04, 0.07], [-0.07, 0.04]])]


def system_of(argv):
    values = resolve(OPTIONS, [str(a) for a in [*argv, "--quiet"]], PROG, "", "wave",
                     variables=expression_variables)
    return values, semidiscrete_wave(values, MPI.COMM_SELF, 0.0, Phases())


def lu_and_lines(system, block, product):
    """The system ``I (x) M + block (x) K`` with identity rows at the fixed DOFs, solved for
    one random right-hand side by PETSc's LU and by the lines."""
    s = len(block)
    A = kron_matrix([(system.M, np.eye(s)), (system.K, block)], system.M)
    eliminate_interleaved(A, system.fixed, s)
    b = A.createVecLeft()
    b.array[:] = np.random.default_rng(3).standard_normal(b.getSize())  # fixed rows too
    answers = []
    for solver in (LinearSolver(A, "petsc"),
                   LinearSolver(A, "petsc", lines=SeparableLines(block, product, system.fixed))):
        x = A.createVecRight()
        error = solver.solve(b, x)  # checked: the backward error below 1e-8
        answers.append((x.array.copy(), error))
        solver.destroy()
    A.destroy()
    return answers


@pytest.mark.parametrize("domain, sides, k", [(RECTANGLE, [], 1), (RECTANGLE, FIXED, 2),
                                              (RECTANGLE, [], 3), (BOX, [], 2),
                                              (BOX, ["--boundary", "front=0"], 1)])
def test_the_lines_solve_as_the_sparse_factor(domain, sides, k):
    """Every block on every grid: the answer of the sparse LU to 1e-12 of its size (the
    solves' round-off: the condition of M + mu K is below 1e3 here), the backward error
    at round-off; the stiffness's scale is a^2 (a = 1.7)."""
    values, system = system_of([*domain, *sides, "--degree", k, "--alpha", 1.7])
    product = product_of(system.M, system.K, system.coordinates, system.fixed, k)
    assert product is not None and product.scale == pytest.approx(1.7 ** 2, rel=1e-12)
    assert (len(system.fixed) > 0) == bool(sides)
    for block in BLOCKS:
        (sparse, _), (lines, backward) = lu_and_lines(system, block, product)
        assert np.abs(lines - sparse).max() < 1e-12 * np.abs(sparse).max(), (block, k)
        assert backward < 1e-14


def test_a_grid_that_is_no_product_keeps_the_sparse_solver():
    """None where M and K are not what the lines assume: a stiffness with one row scaled
    by 1 + 1e-7 (a coefficient that varies), a fixed set that is half of a side, DOF
    positions that do not match the matrices, a degree the nodes do not have."""
    values, system = system_of([*RECTANGLE, *FIXED, "--degree", 2])
    M, K, points, fixed = system.M, system.K, system.coordinates, system.fixed
    assert product_of(M, K, points, fixed, 2) is not None
    scaled = K.copy()
    scale = scaled.createVecLeft()
    scale.set(1.0)
    scale.array[7] = 1.0 + 1e-7
    scaled.diagonalScale(scale, None)
    assert product_of(M, scaled, points, fixed, 2) is None
    assert product_of(M, K, points, fixed[::2], 2) is None
    shuffled = points.copy()
    shuffled[[3, 11]] = shuffled[[11, 3]]
    assert product_of(M, K, shuffled, fixed, 2) is None
    assert product_of(M, K, points, fixed, 3) is None
    assert product_of(M, K, points[:, :1], fixed, 2) is None  # one axis: no lines to gain


RUNS = {
    "pwr 2D fixed": [*RECTANGLE, *FIXED, "--degree", 3, "--stabilization", "projection"],
    "pwr 3D": [*BOX, "--degree", 2, "--stabilization", "projection"],
    "gauss 2D": [*RECTANGLE, "--degree", 2, "--method", "gauss", "--damping", 0.3],
    "newmark 2D fixed": [*RECTANGLE, *FIXED, "--degree", 2, "--method", "newmark"],
    "window 2D": [*RECTANGLE, *FIXED, "--degree", 2, "--stabilization", "projection",
                  "--window", 5],
    "adapt 2D": ["--length", 24, "--height", 2, "--nx", 48, "--ny", 4, "--degree", 2,
                 "--u0", "exp(-(x - 6)**2)", "--v0", "2*(x - 6)*exp(-(x - 6)**2)",
                 "--adapt", "--adapt-coarse", 4, "--adapt-margin", 1, "--slabs", 10,
                 "--stabilization", "projection"],
}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_runs_on_the_product_grid_are_the_sparse_runs(name):
    """The default (the lines) against ``--solver petsc`` (the sparse factors): u and v at
    T to 1e-10 of their size, and the report says which solved (u0 vanishes on the
    fixed sides, x = 0 and y = 2)."""
    common = [*RUNS[name], "--u0", "x*(2 - y)*exp(-(x - 1)**2 - (y - 1)**2)", "--t-end", 2,
              "--elements", 20, "--quiet", "--exact", "none"]
    if name.startswith("adapt"):
        common = [*RUNS[name], "--t-end", 8, "--elements", 40, "--quiet", "--exact", "none"]
    results = [execute([str(a) for a in [*common, *extra]])[1] for extra in ([], ["--solver",
                                                                               "petsc"])]
    (lines, sparse) = results
    assert lines.report["separable"] is True and sparse.report["separable"] is False
    for a, b in ((lines.u_final[0], sparse.u_final[0]), (lines.v_final, sparse.v_final)):
        assert np.abs(a - b).max() < 1e-10 * np.abs(b).max(), name
    if name.startswith("adapt"):
        assert lines.report["remesh_times"] == sparse.report["remesh_times"]
        assert lines.report["remeshes"] >= 1


def test_the_scale_check_reads_the_matrices_it_is_given():
    """A mass matrix scaled by 2 is no product of the 1D masses of these nodes: None."""
    _, system = system_of([*RECTANGLE, "--degree", 1])
    doubled = system.M.copy()
    doubled.scale(2.0)
    assert product_of(doubled, system.K, system.coordinates, system.fixed, 1) is None


def test_a_short_axis_too_long_to_diagonalize_keeps_the_sparse_solver(monkeypatch):
    """Every axis but the longest is diagonalized densely (n^3 once, n flops a DOF each
    solve): beyond MAX_TRANSFORMED free nodes the sparse solver stays. The rectangle's
    short axis has 9 nodes (Q2, 4 cells)."""
    import app.algebra.separable as separable

    _, system = system_of([*RECTANGLE, "--degree", 2])
    arguments = (system.M, system.K, system.coordinates, system.fixed, 2)
    monkeypatch.setattr(separable, "MAX_TRANSFORMED", 7)
    assert separable.product_of(*arguments) is not None
    monkeypatch.setattr(separable, "MAX_TRANSFORMED", 6)
    assert separable.product_of(*arguments) is None


def test_a_checked_answer_of_the_lines_that_fails_takes_the_sparse_factor(monkeypatch):
    """Should the lines' answer fail its check (its backward error), the decoupled solve
    sets up the run's sparse solver for that system and answers with it."""
    from app.algebra.decoupled import DecoupledSolve
    from app.algebra.pencil import Pencil

    _, system = system_of([*RECTANGLE, *FIXED, "--degree", 2])
    product = product_of(system.M, system.K, system.coordinates, system.fixed, 2)
    block = np.array([[0.37]])
    solve = DecoupledSolve(Pencil(np.eye(1), block), system.M, system.K, system.fixed,
                           "petsc", product=product)
    assert solve.kinds == ["separable"]
    A = kron_matrix([(system.M, np.eye(1)), (system.K, block)], system.M)
    eliminate_interleaved(A, system.fixed, 1)
    rhs = A.createVecLeft()
    rhs.array[:] = np.random.default_rng(5).standard_normal(rhs.getSize())
    rhs.array[np.asarray(system.fixed)] = 0.0
    reference, out = A.createVecRight(), A.createVecRight()
    LinearSolver(A, "petsc").solve(rhs, reference)
    monkeypatch.setattr(SeparableLines, "solve", lambda self, b, x: x.set(1.0))
    solve.solve(rhs, out, checked=True)
    assert solve.kinds == ["petsc"]
    assert np.abs(out.array - reference.array).max() < 1e-12 * np.abs(reference.array).max()
    solve.destroy()
