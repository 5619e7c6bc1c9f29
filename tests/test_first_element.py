"""The penalized first element diagonalized (issue 29): its pencil, the penalty row scaled
by eps (app/tensor/time_pencil.py: FirstPencil), decouples into k spatial systems, each
solved by CG + Jacobi (close to M on a short first element) or, where that does not
converge within its iterations, by the run's own solver. Against the coupled k N solve
of the same element, which it replaced: the same answer to the solvers' spread."""

import numpy as np
import pytest

from app.tensor.time_pencil import ElementBlocks, FirstPencil
from tests.test_tensor import CASES, STATE_RTOL, assert_same_state, run

# eigenvector condition numbers of the scaled pencil (unit columns), numpy's eig; they do not
# move with eps below 1e-8 (the scaled row's eps terms are below round-off of its slopes)
CONDITION = {(1, False): 1.0, (2, False): 5.35, (3, False): 13.6,
             (1, True): 1.0, (2, True): 4.0, (3, True): 8.88}


@pytest.mark.parametrize("k, stabilized", list(CONDITION))
@pytest.mark.parametrize("eps", [1e-8, 1e-12, 1e-14])
def test_the_scaled_pencil_solves_the_penalized_element(k, stabilized, eps):
    """One spatial mode (M = m, K = kappa): the pencil's decoupled answer, U = T (m + B
    kappa)^-1 S rhs, is numpy's solve of the unscaled k x k system with its 1/eps row, to
    1e-12; its condition is the table's; one shift is O(eps h^2): a mass solve."""
    h, m, kappa = 0.37, 1.3, 40.0
    blocks = ElementBlocks(k, h, stabilized)
    of_m = blocks.of_m.copy()  # level k's row with a_final and the penalty, as the stepper's
    of_m[k] += blocks.slopes(end=True) + blocks.slopes(end=False) / eps
    pencil = FirstPencil(of_m, blocks.of_k, eps)
    rows = [k] + list(range(1, k))
    P, Q = of_m[rows, 1:], blocks.of_k[rows, 1:]
    rhs = np.random.default_rng(k).standard_normal(k)
    rhs[0] /= eps  # the penalty's data, (1/eps) W v0, as the run's right-hand side has it
    expected = np.linalg.solve(P * m + Q * kappa, rhs)
    found = pencil.T @ np.linalg.solve(m * np.eye(k) + kappa * pencil.B, pencil.S @ rhs)
    assert np.abs(found - expected).max() <= 1e-12 * np.abs(expected).max()
    assert pencil.condition == pytest.approx(CONDITION[k, stabilized], rel=1e-2)
    assert np.abs(pencil.shifts).min() <= 10 * eps * h * h


def coupled_first(monkeypatch):
    """Every first element to the coupled solve it had before (a pencil it must refuse)."""
    import app.tensor.tensor
    from types import SimpleNamespace

    monkeypatch.setattr(app.tensor.tensor, "FirstPencil",
                        lambda of_m, of_k, eps: SimpleNamespace(condition=np.inf))


@pytest.mark.parametrize("name", CASES)
def test_the_diagonalized_first_element_is_the_coupled_one(name, monkeypatch):
    """1D and 2D, k = 1-3, plain and stabilized, damping, sources and Dirichlet data: the
    same u, v and errors as the coupled first element (measured <= 9e-13 of u and 2e-11
    of v, the tolerances those of the tensor path against the whole domain), each of its
    k systems by CG + Jacobi (the real shifts and the pair of k = 3: 1, 2, 2 of them)."""
    args, elements, _ = CASES[name]
    diagonal = run(args, elements=elements, assembly="tensor")[1]
    coupled_first(monkeypatch)
    coupled = run(args, elements=elements, assembly="tensor")[1]
    assert_same_state(coupled, diagonal, STATE_RTOL[name])
    k = int(args[args.index("--degree") + 1])
    assert diagonal.report["first_element"] == "diagonalized"
    assert diagonal.report["first_element_solvers"] == ["jacobi"] * {1: 1, 2: 2, 3: 2}[k]
    assert coupled.report["first_element"] == "coupled"
    assert coupled.report["first_element_solvers"] is None


@pytest.mark.parametrize("solver", ["petsc", "amg"])
def test_a_system_jacobi_does_not_solve_goes_to_the_runs_solver(solver, monkeypatch):
    """With CG + Jacobi allowed one iteration, each system of the first element is solved
    by the run's solver instead (the AMG path stays without a factor), to the same answer."""
    import app.algebra.amg

    args, elements, _ = CASES["2d-q2-dirichlet-source"]
    extra = {"solver": solver} if solver == "petsc" else {"solver": solver, "solver_rtol": 1e-12}
    quick = run(args, elements=elements, assembly="tensor", **extra)[1]
    monkeypatch.setattr(app.algebra.amg, "JACOBI_ITERATIONS", 1)
    fallen = run(args, elements=elements, assembly="tensor", **extra)[1]
    assert quick.report["first_element_solvers"] == ["jacobi", "jacobi"]
    assert fallen.report["first_element_solvers"] == [solver, solver]
    assert_same_state(quick, fallen, STATE_RTOL["2d-q2-dirichlet-source"])


@pytest.mark.parametrize("shape", [(2, 2), (3, 1), (1, 3), (2, 3)])
def test_the_level_map_and_the_shell_apply_kron_matrix(shape):
    """LevelMap (both of its branches: q <= p and q > p, the identity too) and the shell
    matrix (square blocks, with identity rows and columns at fixed DOFs) against the
    assembled kron_matrix and eliminate_interleaved, on random vectors: to round-off, and
    the shell's diagonal exactly (a reused work vector once gave every column the last)."""
    import dolfinx.mesh
    from mpi4py import MPI

    from app.algebra.decoupled import eliminate_interleaved, kron_matrix
    from app.algebra.level_map import LevelMap, shell_matrix
    from tests.conftest import mass_and_stiffness

    mesh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 3, 2)
    M, K = mass_and_stiffness(mesh, "triangle", 2)
    rng = np.random.default_rng(sum(shape))
    terms = [(M, rng.standard_normal(shape)), (K, rng.standard_normal(shape)),
             (None, rng.standard_normal(shape))]
    maps = [(kron_matrix(terms, M), LevelMap(terms, M))]
    if shape[0] == shape[1]:
        first = M.getOwnershipRange()[0]
        fixed = np.array([first, first + 3], dtype=np.int32)
        assembled = kron_matrix(terms, M)
        eliminate_interleaved(assembled, fixed, shape[0])
        shell = shell_matrix(terms, M, fixed)
        maps.append((assembled, shell))
        diagonal = shell.createVecLeft()
        shell.getDiagonal(diagonal)
        assert np.array_equal(diagonal.array_r, assembled.getDiagonal().array_r)
    for assembled, applied in maps:
        x, y, z = assembled.createVecRight(), assembled.createVecLeft(), assembled.createVecLeft()
        x.array[:] = rng.standard_normal(len(x.array))
        assembled.mult(x, y)
        applied.mult(x, z)
        assert np.abs(z.array_r - y.array_r).max() <= 1e-13 * np.abs(y.array_r).max()


def test_a_run_without_loads_makes_no_one_cell_space_time_mesh(monkeypatch):
    """The loads' quadrature degrees come from the space-time forms on a one-cell mesh
    (6-12 ms a run once DOLFINx is warm); without a source and v0 neither form exists, and
    no mesh is made: the same run, with a source, still asks for it."""
    import app.tensor.tensor_wave

    made = []
    original = app.tensor.tensor_wave.create_spacetime_mesh
    monkeypatch.setattr(app.tensor.tensor_wave, "create_spacetime_mesh",
                        lambda *a, **k: made.append(1) or original(*a, **k))
    args = ["--length", 1, "--nx", 8, "--t-end", 1, "--u0", "sin(pi*x)", "--degree", 2]
    run(args, elements=30, assembly="tensor")
    assert made == []
    run(args + ["--force", "x*t"], elements=30, assembly="tensor")
    assert made == [1]
