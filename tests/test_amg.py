"""--solver amg: CG + AMG on the real shifted systems, PRESB-preconditioned FGMRES on a
complex pair's block system, against the direct solvers' answers (the same runs with
--solver petsc), with PRESB's iteration count bounded under refinement (its spectrum lies
in [1/2, 1]) and every answer accepted on its relative residual."""


import numpy as np
import pytest
from petsc4py import PETSc

from app.algebra.solver import LinearSolver
from app.common.errors import SolveError
from app.wave import execute
from tests.conftest import serial_and_two_ranks

# plain PWR beyond its stability limit on purpose (a short run, compared solver against
# solver, not against the exact solution): the shifts are those of the real runs' elements;
# short enough that the growth stays below the growth check's (app/checks/growth.py)
TWO_D = ["--allow-unstable", "--length", 2, "--height", 1, "--nx", 8, "--ny", 6, "--t-end", 0.9,
         "--u0", "sin(pi*x/2)*cos(pi*y)", "--v0", "y", "--left", "0", "--elements", 12]
ONE_D = ["--allow-unstable", "--length", 1, "--nx", 16, "--t-end", 0.65, "--u0", "sin(pi*x)",
         "--v0", "x", "--force", "cos(7*x)*t", "--right", "0", "--elements", 7]
GROUPS = {1: 1, 2: 1, 3: 2}  # spatial solves of a later element: real shifts and pairs


def run(args, solver, **extra):
    argv = [str(a) for a in args] + ["--quiet", "--solver", solver]
    for key, value in extra.items():
        argv += [f"--{key.replace('_', '-')}", str(value)]
    return execute(argv)[1]


def difference(direct, iterative, key=None):
    """max|u - u'| / max|u| at T (``key`` "v_final": of v; None: the larger of the two)."""
    if key is None:
        return max(difference(direct, iterative, k) for k in ("u_final", "v_final"))
    return np.abs(getattr(direct, key) - getattr(iterative, key)).max() \
        / np.abs(getattr(direct, key)).max()


def assert_close(direct, iterative):
    """u to 2e-9 of max|u|, v to 1e-7 of max|v| (measured at rtol 1e-12: up to 2e-10 and
    1.5e-8; v is u's time derivative on a short element, which amplifies u's error)."""
    assert difference(direct, iterative, "u_final") < 2e-9
    assert difference(direct, iterative, "v_final") < 1e-7


@pytest.mark.parametrize("space", ["1d", "2d"])
@pytest.mark.parametrize("degree", [1, 2, 3])
@pytest.mark.parametrize("stabilization", ["none", "projection"])
def test_tensor_amg_gives_the_direct_answer(space, degree, stabilization):
    args = [*(ONE_D if space == "1d" else TWO_D), "--degree", degree, "--assembly", "tensor",
            "--stabilization", stabilization, "--eps", "1e-12"]
    direct, iterative = run(args, "petsc"), run(args, "amg", solver_rtol=1e-12)
    assert_close(direct, iterative)
    iterations = iterative.report["solver_iterations"]
    later = int(args[args.index("--elements") + 1]) - 1
    assert iterations["solves"] >= GROUPS[degree] * later
    assert 0 < iterations["max"] < 30
    assert ("solver_inner_iterations" in iterative.report) is (degree > 1)
    assert "solver_iterations" not in direct.report


@pytest.mark.parametrize("method, stages", [("newmark", None), ("gauss", 2), ("gauss", 3)])
@pytest.mark.parametrize("space", ["1d", "2d"])
def test_baselines_with_amg_give_the_direct_answer(method, stages, space):
    args = [*(ONE_D if space == "1d" else TWO_D), "--degree", 2, "--method", method,
            "--damping", 0.3]
    if stages:
        args += ["--stages", stages]
    direct, iterative = run(args, "petsc"), run(args, "amg", solver_rtol=1e-12)
    assert_close(direct, iterative)
    assert 0 < iterative.report["solver_iterations"]["max"] < 30


def test_presb_iterations_stay_bounded_under_refinement():
    """k = 2 (one complex pair): the outer FGMRES count of a pair's solve on meshes refined
    twice stays small and nearly constant (PRESB's spectrum lies in [1/2, 1])."""
    counts = []
    for n in (8, 16, 32):
        args = ["--length", 1, "--height", 1, "--nx", n, "--ny", n, "--t-end", 0.2,
                "--u0", "sin(pi*x)*sin(pi*y)", "--elements", 4, "--degree", 2,
                "--assembly", "tensor", "--eps", 1e-12, "--allow-unstable"]
        counts.append(run(args, "amg").report["solver_iterations"]["max"])
    assert max(counts) < 20 and max(counts) - min(counts) <= 3, counts


def test_a_loose_rtol_costs_digits():
    args = [*TWO_D, "--degree", 3, "--assembly", "tensor", "--eps", "1e-12"]
    direct = run(args, "petsc")
    tight = difference(direct, run(args, "amg", solver_rtol=1e-10), "u_final")
    loose = difference(direct, run(args, "amg", solver_rtol=1e-2), "u_final")
    assert tight < 1e-7 and loose > 1e3 * tight, (tight, loose)


def laplacian(n):
    """The 1D Dirichlet Laplacian plus a small mass (SPD), n x n, as PETSc AIJ."""
    A = PETSc.Mat().createAIJ((n, n), nnz=3, comm=PETSc.COMM_SELF)
    for i in range(n):
        A.setValue(i, i, 2.0 + 1e-3)
        if i:
            A.setValue(i, i - 1, -1.0)
            A.setValue(i - 1, i, -1.0)
    A.assemble()
    return A


@pytest.mark.parametrize("b", [0.3, -0.3])
def test_presb_applies_the_inverse_of_its_block_preconditioner(b):
    """y = PRESB(x) solves [[A, s E], [-s E, A + 2E]] y = x (interleaved), A = M + a K,
    E = |b| K, s the sign of b: checked with dense numpy blocks, both signs."""
    from app.algebra.amg import PRESB

    n, a = 50, 0.05
    K = laplacian(n)
    M = PETSc.Mat().createAIJ((n, n), nnz=1, comm=PETSc.COMM_SELF)
    for i in range(n):
        M.setValue(i, i, 1.0 + i / n)
    M.assemble()
    presb = PRESB(M, K, np.array([[a, b], [-b, a]]), np.zeros(0, dtype=PETSc.IntType),
                  inner_rtol=1e-13)
    x, y = PETSc.Vec().createSeq(2 * n), PETSc.Vec().createSeq(2 * n)
    x.array[:] = np.random.default_rng(1).standard_normal(2 * n)
    presb.apply(None, x, y)
    Md, Kd = M.convert("dense").getDenseArray(), K.convert("dense").getDenseArray()
    A, E, s = Md + a * Kd, abs(b) * Kd, np.sign(b)
    P = np.block([[A, s * E], [-s * E, A + 2 * E]])
    order = np.r_[0:2 * n:2, 1:2 * n:2]  # interleaved -> (first, second) component
    assert np.abs(P @ y.array[order] - x.array[order]).max() < 1e-10 * np.abs(x.array).max()
    presb.release()


def test_an_iteration_stopped_short_is_refused():
    """The answer check is the relative residual: a KSP stopped at 1e-3 (here CG with
    Jacobi, which needs many iterations) cannot pass 1e-10."""
    A = laplacian(400)
    solver = LinearSolver(A, "amg", refinements=0, rtol=1e-10)
    solver.ksp.getPC().setType("jacobi")
    solver.ksp.setTolerances(rtol=1e-3)
    b, x = A.createVecLeft(), A.createVecRight()
    b.setRandom()
    with pytest.raises(SolveError, match="relative residual"):
        solver.solve(b, x)
    solver.ksp.setTolerances(rtol=1e-11)
    assert solver.solve(b, x) < 1e-10
    r = b.duplicate()
    A.mult(x, r)
    r.aypx(-1.0, b)
    assert r.norm() / b.norm() < 1e-10  # an independent residual


def test_the_default_switches_to_amg_at_the_documented_size():
    """choose_solver against the threshold that --help and docs/solvers.md state."""
    from app.algebra.solver import AMG_FROM, choose_solver
    from app.cli.wave_options import OPTIONS
    from tests.conftest import REPO

    text = next(option.help for option in OPTIONS if option.key == "solver")
    assert f"amg from {AMG_FROM} spatial DOFs" in text
    assert f"from {AMG_FROM} spatial DOFs" in (REPO / "docs" / "solvers.md").read_text()
    for ranks, direct in ((1, "petsc"), (2, "mumps")):
        assert choose_solver(None, ranks, stepping=True, size=AMG_FROM - 1) == direct
        assert choose_solver(None, ranks, stepping=True, size=AMG_FROM) == "amg"
        assert choose_solver(None, ranks, stepping=False, size=10 * AMG_FROM) == "mumps"
    assert choose_solver("petsc", 1, stepping=True, size=10 * AMG_FROM) == "petsc"


def test_the_default_is_mumps_in_3d_from_the_documented_size():
    """On one rank a 3D run's spatial systems go to MUMPS from MUMPS_3D_FROM DOFs, as
    --help and docs/solvers.md say; 1D and 2D keep PETSc's LU at any size below AMG's."""
    from app.algebra.solver import AMG_FROM, MUMPS_3D_FROM, choose_solver
    from app.cli.wave_options import OPTIONS
    from tests.conftest import REPO

    text = next(option.help for option in OPTIONS if option.key == "solver")
    assert f"in 3D from {MUMPS_3D_FROM} spatial DOFs" in text
    assert f"in 3D from {MUMPS_3D_FROM} spatial DOFs" in (REPO / "docs" / "solvers.md").read_text()
    for dimension, below, at in ((1, "petsc", "petsc"), (2, "petsc", "petsc"),
                                 (3, "petsc", "mumps")):
        assert choose_solver(None, 1, True, MUMPS_3D_FROM - 1, dimension) == below
        assert choose_solver(None, 1, True, MUMPS_3D_FROM, dimension) == at
        assert choose_solver(None, 1, True, AMG_FROM, dimension) == "amg"
        assert choose_solver(None, 2, True, MUMPS_3D_FROM - 1, dimension) == "mumps"


def test_a_3d_run_takes_mumps_and_a_small_one_petsc(monkeypatch):
    """The rule reaches the runs: the 3D box of 4 x 4 x 4 Q2 cells (729 DOFs) is solved with
    PETSc's LU, 6 x 6 x 6 (2197) with MUMPS, on the tensor path and by Gauss-Legendre,
    where the box's product grid is not used (app/algebra/separable.py, tested there)."""
    import app.problems.semidiscrete as semidiscrete

    used = []
    original = LinearSolver.__init__

    def recording(self, A, solver="mumps", *args, **kwargs):
        used.append(solver)
        original(self, A, solver, *args, **kwargs)

    monkeypatch.setattr(LinearSolver, "__init__", recording)
    monkeypatch.setattr(semidiscrete, "product_of", lambda *args: None)
    for n, package in ((4, "petsc"), (6, "mumps")):
        for method in (["--assembly", "tensor", "--stabilization", "projection"],
                       ["--method", "gauss", "--stages", "2"]):
            used.clear()
            execute([str(a) for a in ["--length", 1, "--height", 1, "--depth", 1, "--nx", n,
                                      "--ny", n, "--nz", n, "--degree", 2, "--t-end", 0.2,
                                      "--elements", 4, "--u0", "sin(pi*x)", *method,
                                      "--quiet"]])
            assert set(used) - {"jacobi"} == {package}, (n, method, used)


@pytest.mark.mpi
def test_two_ranks_give_the_serial_amg_run(tmp_path):
    argv = [*map(str, TWO_D), "--degree", "3", "--assembly", "tensor", "--eps", "1e-12",
            "--solver", "amg", "--solver-rtol", "1e-12", "--quiet"]
    serial, parallel, report = serial_and_two_ranks(argv, tmp_path)
    assert report["ranks"] == 2 and report["solver_iterations"]["max"] < 30
    for column, reference, bound in ((2, serial.u_final[0], 2e-9), (3, serial.v_final, 1e-7)):
        assert np.abs(parallel[:, column] - reference).max() < \
            bound * np.abs(reference).max()  # assert_close's bounds
