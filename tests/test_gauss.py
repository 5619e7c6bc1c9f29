"""The Gauss-Legendre baseline: its tableau, order 2s, energy, the matrix exponential, MPI.

Expected values come from the literature (the tableaux), from app/problems/exact.py's matrix
exponential of the ODE, or from the semi-discrete wave system assembled here, in the test,
and solved exactly by that exponential: never from the stepper itself.
"""

import csv
import json

import numpy as np
import pytest

from app.baselines.gauss import butcher_tableau, collocation, gauss_ode
from app.inputs.expressions import parse
from app.problems.exact import LinearODESolution, linear_ode_solution
from app.spacetime.ode import Oscillator
from app.wave import main
from tests.conftest import assert_same_to_round_off, run_module

R3, R15 = np.sqrt(3.0), np.sqrt(15.0)


def test_tableaux_are_the_gauss_legendre_ones():
    """Hairer, Norsett, Wanner, Solving ODEs I, Table II.7.3 and 7.4."""
    A, b, c = butcher_tableau(1)
    assert np.allclose(A, [[0.5]]) and np.allclose(b, [1.0]) and np.allclose(c, [0.5])
    # app.baselines.gauss.collocation works in exact arithmetic and rounds once (measured <= 0.25
    # ulp); the closed forms here are sqrt (correctly rounded) and <= 3 roundings of numbers <= 0.5:
    # atol 1e-15 is ~9 ulp of them on any CPU, no transcendental function, no BLAS
    A, b, c = butcher_tableau(2)
    assert np.allclose(c, [0.5 - R3 / 6, 0.5 + R3 / 6]) and np.allclose(b, [0.5, 0.5])
    assert np.allclose(A, [[0.25, 0.25 - R3 / 6], [0.25 + R3 / 6, 0.25]], atol=1e-15, rtol=0)
    A, b, c = butcher_tableau(3)
    assert np.allclose(c, [0.5 - R15 / 10, 0.5, 0.5 + R15 / 10])
    assert np.allclose(b, [5 / 18, 4 / 9, 5 / 18])
    assert np.allclose(A, [[5 / 36, 2 / 9 - R15 / 15, 5 / 36 - R15 / 30],
                           [5 / 36 + R15 / 24, 2 / 9, 5 / 36 - R15 / 24],
                           [5 / 36 + R15 / 30, 2 / 9 + R15 / 15, 5 / 36]], atol=1e-15, rtol=0)


@pytest.mark.parametrize("stages", [1, 2, 3])
def test_the_identities_the_steps_rely_on(stages):
    """D = A^-1, R(inf) = 1 - b.A^-1 1 = (-1)^s, and symplecticity, to round-off (a few
    units in the last place: the BLAS's summation order moves the last bit)."""
    A, b, c, D = (x.astype(float) for x in collocation(stages))
    assert np.abs(A @ D - np.eye(stages)).max() < 1e-15
    assert abs(1.0 - b @ D @ np.ones(stages) - (-1) ** stages) < 1e-14
    assert np.abs(np.diag(b) @ A + A.T @ np.diag(b) - np.outer(b, b)).max() < 1e-16


DAMPED_FORCED = Oscillator(np.eye(1), 0.3 * np.eye(1), 4.0 * np.eye(1), [1.0], [0.5],
                           [parse("sin(1.3*t) + t", ("t",))])
# two coupled DOFs, a full mass matrix, frequencies 0.7 and 2.2
TWO = dict(M=[[2.0, 0.5], [0.5, 1.0]], K=[[3.0, -1.0], [-1.0, 2.0]], u0=[1.0, -0.5],
           v0=[0.2, 0.7])


def step_errors(problem, dt, t_end, stages):
    """max |u - u_exact| and |v - v_exact| over the steps."""
    exact = linear_ode_solution(problem.M, problem.C, problem.K, problem.u0, problem.v0,
                                problem.forces)
    t, u, v = gauss_ode(problem, dt, t_end, stages)
    u_exact, v_exact = exact(t)
    return max(np.abs(u - u_exact).max(), np.abs(v - v_exact).max())


@pytest.mark.parametrize("stages", [1, 2, 3])
def test_order_2s_on_the_ode_with_damping_and_a_source(stages):
    errors = [step_errors(DAMPED_FORCED, 5.0 / n, 5.0, stages) for n in (10, 20, 40)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - 2 * stages) < 0.3), (errors, rates)


@pytest.mark.parametrize("stages", [1, 2, 3])
def test_energy_is_kept_to_round_off_for_any_step(stages):
    """Undamped and free: v.M v / 2 + u.K u / 2 is a quadratic invariant, which Gauss-Legendre
    keeps exactly, at steps far beyond the highest frequency (w h = 2.2 x 3). In floating
    point the kept factor is a fixed perturbation of the one-step map of relative size
    ~1e-16, so the energy may drift by that much a step (measured: up to 1.4e-15 a step):
    the bound is 5e-15 a step over 1000 steps."""
    problem = Oscillator(TWO["M"], np.zeros((2, 2)), TWO["K"], TWO["u0"], TWO["v0"])
    _, u, v = gauss_ode(problem, 3.0, 3000.0, stages)
    energy = 0.5 * (np.einsum("ni,ij,nj->n", v, problem.M, v)
                    + np.einsum("ni,ij,nj->n", u, problem.K, u))
    assert np.abs(energy / energy[0] - 1.0).max() < 1000 * 5e-15
    assert np.abs(u).max() > 0.5  # it moves


@pytest.mark.parametrize("stages", [2, 3])
def test_matches_the_matrix_exponential_at_small_steps(stages):
    """At h = 1e-3 the method's error (h^2s) is below round-off: 2000 steps must give the
    exponential's answer to round-off (5e-15 a step), without digits lost to the small
    step (solving for stage displacements rather than increments loses eps / h a step)."""
    problem = Oscillator(TWO["M"], [[0.1, 0.0], [0.0, 0.2]], TWO["K"], TWO["u0"], TWO["v0"])
    assert step_errors(problem, 1e-3, 2.0, stages) < 2000 * 5e-15


def semidiscrete(nx, degree, length, dirichlet):
    """Mass and stiffness of P_k on [0, L] (a = 1), assembled here, in x order, with the DOF
    coordinates, on the interior DOFs only when the ends are fixed."""
    import dolfinx.fem.petsc
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import compile_forms, function_space

    mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, nx, [0.0, length])
    V = function_space(mesh, lagrange_element("interval", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    x = ufl.SpatialCoordinate(mesh)[0]
    forms = compile_forms({"m": u * v * ufl.dx, "k": u.dx(0) * v.dx(0) * ufl.dx,
                           "b": x * (length - x) / 100 * v * ufl.dx})
    dense = []
    for key in ("m", "k"):
        A = dolfinx.fem.petsc.assemble_matrix(forms[key])
        A.assemble()
        dense.append(A.convert("dense").getDenseArray().copy())
    b = dolfinx.fem.petsc.assemble_vector(forms["b"]).array.copy()
    xs = V.tabulate_dof_coordinates()[:, 0]
    order = np.argsort(xs)
    if dirichlet:
        order = order[1:-1]
    M, K = (X[np.ix_(order, order)] for X in dense)
    return xs[order], M, K, b[order]


HOMOGENEOUS = {
    # free ends, no source: a pulse
    "free": (["--u0", "exp(-(x - 8)**2/4)", "--v0", "0.1*sin(x/3)"], False, 0.0),
    # fixed zero ends, a source and damping
    "fixed": (["--u0", "x*(20 - x)/100", "--left", "0", "--right", "0", "--damping", "0.3",
               "--force", "x*(20 - x)/100*cos(2*t)"], True, 0.3),
}


def final_state(tmp_path, args):
    out = tmp_path / "final.csv"
    assert main([*map(str, args), "--final-csv", str(out), "--quiet", "--overwrite"]) == 0
    with open(out) as stream:
        rows = np.array(list(csv.reader(stream))[1:], dtype=float)
    return rows[:, 0], rows[:, 1], rows[:, 2]


@pytest.mark.parametrize("case", sorted(HOMOGENEOUS))
@pytest.mark.parametrize("stages", [1, 2, 3])
def test_order_2s_on_homogeneous_wave_cases(case, stages, tmp_path):
    """P2 on 5 elements (every mode resolved in time: w_max h <= 0.4), refined in time only,
    against the exact solution of the semi-discrete system assembled here."""
    args, dirichlet, damping = HOMOGENEOUS[case]
    x, M, K, b = semidiscrete(5, 2, 20.0, dirichlet)
    data = {"x": x}
    u0, v0 = (parse(a, ("x",)).evaluate(**data) + 0.0 * x
              for a in (args[1], args[3] if not dirichlet else "0"))
    generators = [(np.array([[0.0, -2.0], [2.0, 0.0]]), np.array([bi, 0.0]),
                   np.array([1.0, 0.0])) if dirichlet else None for bi in b]
    exact = LinearODESolution(M, damping * M, K, u0, v0, generators)
    u_T, v_T = (z[0] for z in exact([4.0]))
    errors = []
    for steps in (20, 40, 80):
        xs, u, v = final_state(tmp_path, [*args, "--method", "gauss", "--stages", stages,
                                          "--degree", 2, "--nx", 5, "--t-end", 4,
                                          "--elements", steps, "--dt-first", 4 / steps])
        inner = slice(1, -1) if dirichlet else slice(None)
        assert np.allclose(xs[inner], x)
        errors.append(max(np.abs(u[inner] - u_T).max(), np.abs(v[inner] - v_T).max()))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - 2 * stages) < 0.3), (errors, rates)


@pytest.mark.parametrize("stages", [1, 2, 3])
def test_wave_energy_is_kept_at_large_steps(stages, tmp_path):
    """Free ends, no source or damping: the semi-discrete energy at T is the initial one to
    round-off, with steps of 2 h_x on P3 (w_max h = 26). The round-off of a step is that of
    the stage solve, whose condition grows like (w_max h)^2: the bound is 1e-15 (w_max h)^2
    a step (measured: 2.5e-12 after the 50 steps for s = 3, 1e-13 for s = 1, 2)."""
    x, M, K, _ = semidiscrete(40, 3, 20.0, False)
    u0 = np.exp(-(x - 8) ** 2 / 4)
    v0 = 0.1 * np.sin(x / 3)
    xs, u, v = final_state(tmp_path, ["--u0", "exp(-(x - 8)**2/4)", "--v0", "0.1*sin(x/3)",
                                      "--method", "gauss", "--stages", stages, "--degree", 3,
                                      "--nx", 40, "--t-end", 50, "--elements", 50,
                                      "--dt-first", 1])
    assert np.allclose(xs, x)

    def energy(u, v):
        return 0.5 * (v @ M @ v + u @ K @ u)

    assert abs(energy(u, v) / energy(u0, v0) - 1.0) < 50 * 26.0**2 * 1e-15


def test_stages_default_to_the_degree_and_the_report_says_so(tmp_path):
    out = tmp_path / "r.json"
    assert main(["--scene", "manufactured", "--method", "gauss", "--degree", "3", "--nx", "20",
                 "--t-end", "1", "--elements", "10", "--json", str(out), "--quiet"]) == 0
    report = json.loads(out.read_text())
    assert report["method"] == "gauss" and report["stages"] == 3 and report["steps"] == 10
    assert report["max_error_final"] < 1e-3 and report["l2_error"] < 3e-3  # 1.7e-4, 8.0e-4


@pytest.mark.mpi
@pytest.mark.parametrize("stages", [2, 3])
def test_two_ranks_give_the_serial_answer(stages, tmp_path):
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", "--scene", "manufactured", "--method", "gauss",
                            "--stages", stages, "--degree", 2, "--nx", 30, "--t-end", 2,
                            "--elements", 40, "--damping", 0.2, "--final-csv", out, "--quiet",
                            ranks=ranks)
        assert result.returncode == 0, result.stderr
        with open(out) as stream:
            finals.append(np.array(list(csv.reader(stream))[1:], dtype=float))
    assert_same_to_round_off(finals[0], finals[1])


@pytest.mark.parametrize("degree", [1, 2, 3])
@pytest.mark.parametrize("h", [0.7, 2.0, 5.0])
def test_stabilized_pwr_and_gauss_legendre_share_their_recurrence(degree, h):
    """Stabilized PWR(k) and s = k Gauss-Legendre, on u'' + u = 0 through the same vertices
    (PWR after its first element of 0.01): the same phase per element, cos(theta) of the
    three-term recurrence u_{n+1} + u_{n-1} = 2 cos(theta) u_n, and the same conserved
    amplitude, u_n^2 - 2 cos(theta) u_n u_{n-1} + u_{n-1}^2 (its invariant)."""
    from app.inputs.expressions import parse
    from app.baselines.gauss import gauss_ode
    from app.spacetime.ode import Oscillator, solve_oscillator
    from meshes.grading import time_nodes

    problem = Oscillator([[1.0]], [[0.0]], [[1.0]], [1.0], [0.0], [parse("0", ("t",))])
    nodes = time_nodes(0.01 + 40 * h, 41, dt_first=0.01)
    t, u = solve_oscillator(problem, nodes, degree, 1e-12,
                            stabilization="projection").vertices()
    pwr = np.unique(np.round(t, 9), return_index=True)[1]
    pwr = u[pwr, 0][1:]  # from the end of the first element on: steps of h
    gl = gauss_ode(problem, h, 40 * h, degree)[1][:, 0]

    def recurrence(u):
        """cos(theta) by least squares over every triple, and the invariant it keeps."""
        cos = (u[1:-1] @ (u[2:] + u[:-2])) / (2.0 * u[1:-1] @ u[1:-1])
        return cos, u[1:] ** 2 - 2.0 * cos * u[1:] * u[:-1] + u[:-1] ** 2

    cos_pwr, invariant_pwr = recurrence(pwr)
    cos_gl, invariant_gl = recurrence(gl)
    assert cos_pwr == pytest.approx(cos_gl, abs=1e-12)
    for invariant in (invariant_pwr, invariant_gl):
        assert np.ptp(invariant) < 1e-12 * np.abs(invariant).max()  # measured <= 5.5e-14


@pytest.mark.parametrize("shape", [(2, 2), (3, 1), (1, 3), (1, 1)])  # 1 x 1: by AXPY
def test_kron_matrix_is_numpys_kron(shape):
    """The block operators of the tensor and Gauss steps: sum A (x) B over M, K and the
    identity (one sparsity pattern: laid out by formula), over M and a diagonal-only
    matrix, and over M and one with M's row lengths but other columns (two patterns:
    merged by sorting), and the identity alone (laid out by formula), against numpy's kron
    of the dense matrices."""
    import dolfinx.mesh
    from mpi4py import MPI
    from petsc4py import PETSc

    from app.algebra.decoupled import _kron_on_pattern, kron_matrix
    from tests.conftest import mass_and_stiffness

    mesh = dolfinx.mesh.create_rectangle(MPI.COMM_SELF, [[0, 0], [1, 1]], [3, 2],
                                         dolfinx.mesh.CellType.triangle)
    M, K = mass_and_stiffness(mesh, "triangle", 2)
    n = M.getSize()[0]
    D = PETSc.Mat().createAIJ((n, n), nnz=1, comm=MPI.COMM_SELF)
    D.setDiagonal(M.getDiagonal())
    D.assemble()
    rng = np.random.default_rng(5)
    indptr, columns, _ = M.getValuesCSR()  # E: M's row lengths, the first columns instead
    counts = np.diff(indptr)
    shifted = np.concatenate([np.arange(c) for c in counts]).astype(PETSc.IntType)
    E = PETSc.Mat().createAIJ((n, n), csr=(indptr, shifted, rng.standard_normal(len(shifted))),
                              comm=MPI.COMM_SELF)
    E.assemble()
    blocks = [rng.standard_normal(shape) for _ in range(3)]
    def dense(A):  # getValues: PETSc 3.22's convert("dense") of a copy loses entries
        rows, columns = A.getSize()
        return A.getValues(range(rows), range(columns))

    dense_of = {id(A): dense(A) for A in (M, K, E)}
    dense_of[id(D)] = np.diag(M.getDiagonal().array)
    for terms, by_formula in (([(M, blocks[0]), (K, blocks[1]), (None, blocks[2])], True),
                              ([(M, blocks[0]), (D, blocks[1])], False),
                              ([(M, blocks[0]), (E, blocks[1])], False),
                              ([(None, blocks[0]), (None, blocks[1])], False)):  # I (x) B
        assert (_kron_on_pattern(terms, M) is not None) == by_formula
        expected = sum(np.kron(np.eye(n) if A is None else dense_of[id(A)], B)
                       for A, B in terms)
        found = dense(kron_matrix(terms, M))
        assert np.abs(found - expected).max() < 1e-14 * np.abs(expected).max()


def test_a_destroyed_decoupled_solve_gives_its_factors_back():
    """Made and destroyed eight times, the decoupled solve of a Q2 rectangle (a factor of
    about 16 MB each) leaves the resident memory within 40 MB of where it was: the bare
    solve's reference to the LU factor used to keep every factor alive (128 MB here, and
    gigabytes over the runs of a benchmark in one process)."""
    import dolfinx.mesh
    from mpi4py import MPI

    from app.algebra.decoupled import DecoupledSolve
    from app.tensor.tensor import ElementBlocks
    from app.tensor.time_pencil import LaterPencil
    from tests.conftest import mass_and_stiffness, resident_mb

    mesh = dolfinx.mesh.create_rectangle(MPI.COMM_SELF, [[0, 0], [60, 2]], [240, 8],
                                         dolfinx.mesh.CellType.quadrilateral)
    M, K = mass_and_stiffness(mesh, "quadrilateral", 2)
    pencil = LaterPencil(ElementBlocks(2, 0.05, False, None, None))

    DecoupledSolve(pencil, M, K, [], "petsc").destroy()  # the first one's lasting buffers
    before = resident_mb()
    for _ in range(8):
        DecoupledSolve(pencil, M, K, [], "petsc").destroy()
    assert resident_mb() - before < 40


def test_runs_in_one_process_give_their_factors_back():
    """Five Gauss-Legendre runs of 4753 Q2 positions in one process (a benchmark's, a
    script's) leave the resident memory within 60 MB of where the first left it: each used
    to keep its stage factors, 44 MB a run."""
    from app.wave import execute
    from tests.conftest import resident_mb

    argv = ["--length", 4, "--height", 2, "--u0", "exp(-(x - 2)**2)", "--t-end", 2,
            "--nx", 48, "--ny", 24, "--degree", 2, "--elements", 120, "--quiet",
            "--exact", "none", "--method", "gauss"]

    execute([str(a) for a in argv])
    before = resident_mb()
    for _ in range(5):
        execute([str(a) for a in argv])
    assert resident_mb() - before < 60
