"""The tensor slab engine (--assembly tensor): PWR on the semi-discrete system, element by
element, against the space-time path (whole domain and slabs), its pencil against an exact
(rational) computation and Gauss-Legendre, its fallbacks against its own diagonalized path."""

from fractions import Fraction
from math import factorial

import numpy as np
import pytest

from app.common.errors import InputError
from app.wave import execute
from tests.conftest import serial_and_two_ranks

ONE_D = ["--length", 1, "--nx", 8, "--t-end", 1.3, "--u0", "sin(pi*x)"]
TWO_D = ["--length", 2, "--height", 1, "--nx", 4, "--ny", 3, "--t-end", 0.9,
         "--u0", "sin(pi*x/2)*cos(pi*y)"]
EXACT_1D = ["--exact", "sin(pi*x)*cos(pi*t) + t*t*x*(1 - x)/2",
            "--force", "x*(1 - x) + t*t", "--left", "0", "--right", "0"]
EXACT_2D = ["--exact", "sin(pi*x/2)*cos(pi*y)*cos(pi*t*sqrt(5)/2) + t*t*t",
            "--force", "6*t", "--left", "t*t*t", "--right", "t*t*t"]
CASES = {  # name: (arguments, time elements, compare the reported errors)
    "1d-q1-free": ([*ONE_D, "--degree", 1, "--v0", "x", "--force", "cos(7*x)*t"], 12, False),
    "1d-q2-dirichlet-source": ([*ONE_D, "--degree", 2, *EXACT_1D], 40, True),
    "1d-q3-stabilized-damped": ([*ONE_D, "--degree", 3, "--stabilization", "projection",
                                 "--damping", 0.7, "--left", "cos(3*t)-1", "--force",
                                 "cos(3*x)*sin(9*t)", "--v0", "sin(2*x)"], 9, False),
    "2d-q1-stabilized-damped": ([*TWO_D, "--degree", 1, "--stabilization", "projection",
                                 "--damping", 0.4, "--v0", "x*y", "--left", "0"], 7, False),
    "2d-q2-dirichlet-source": ([*TWO_D, "--degree", 2, *EXACT_2D], 16, True),
    "2d-q3-plain": ([*TWO_D, "--degree", 3, "--v0", "y"], 24, False),
}


def run(args, eps=1e-12, **extra):
    """(values, WaveResult) of an in-process run with the given options."""
    argv = [str(a) for a in args] + ["--eps", str(eps), "--quiet"]
    for key, value in extra.items():
        argv += [f"--{key.replace('_', '-')}", str(value)]
    return execute(argv)


# Two solvers of one discrete problem (the tensor path, the whole-domain LU) differ by round-off,
# carried through 7-40 elements and a LU of condition ~1e2-2e4 (MUMPS's estimate, ICNTL(11)):
# how much depends on the case. Its size is measured as the largest difference over six runs
# whose last bits differ as on other machines: as is, numpy's AVX-512 off (make test-simd),
# numpy's functions an ulp off with four seeds (tools/ulp_jitter). Each case's tolerance is 25x
# that, relative to max|u| and max|v| (v is u's levels differentiated: 4-20x u's spread):
#   case                       spread u, v          rtol u, v
#   1d-q1-free                 9.5e-14, 4.0e-13     1e-11, 2e-11
#   1d-q2-dirichlet-source     6.1e-12, 3.1e-11     2e-10, 1e-9
#   1d-q3-stabilized-damped    9.4e-13, 4.0e-12     5e-11, 1e-10
#   2d-q1-stabilized-damped    1.4e-13, 3.5e-13     5e-12, 1e-11
#   2d-q2-dirichlet-source     1.5e-13, 2.4e-12     5e-12, 1e-10
#   2d-q3-plain                5.7e-11, 9.9e-10     2e-9, 3e-8   (the issue's jitter: v 1.2e-9)
# MUMPS's own a-posteriori bound (backward error x condition) is 10-1000x above the spread, too
# loose to test with: a load rule one point short moves 1d-q3's v by 1.1e-9 (10x its rtol). The
# slab runs and the one-element slabs keep 1e-9, >= 600x their spread (<= 1.5e-12).
STATE_RTOL = {"1d-q1-free": (1e-11, 2e-11), "1d-q2-dirichlet-source": (2e-10, 1e-9),
              "1d-q3-stabilized-damped": (5e-11, 1e-10), "2d-q1-stabilized-damped": (5e-12, 1e-11),
              "2d-q2-dirichlet-source": (5e-12, 1e-10), "2d-q3-plain": (2e-9, 3e-8)}


def assert_same_state(reference, result, rtol=(1e-9, 1e-9)):
    """Final u and v to ``rtol`` (u's, v's) of max|u|, max|v|; the errors to 1e-6 relative
    (1e-12 abs): measured <= 1.4e-8, they are discretization errors of ~1e-4 themselves."""
    for key, tolerance in zip(("u_final", "v_final"), rtol):
        a, b = getattr(reference, key), getattr(result, key)
        assert a.shape == b.shape
        assert np.abs(a - b).max() <= tolerance * np.abs(a).max(), key
    for key in ("max_error_final", "max_error_final_vertices", "l2_error"):
        if key in reference.report:
            assert result.report[key] == pytest.approx(reference.report[key], rel=1e-6,
                                                       abs=1e-12), key


@pytest.mark.parametrize("name", CASES)
def test_tensor_path_gives_the_space_time_solution(name):
    args, elements, errors = CASES[name]
    whole = run(args, elements=elements, assembly="spacetime")[1]
    tensor = run(args, elements=elements, assembly="tensor")[1]
    assert_same_state(whole, tensor, STATE_RTOL[name])
    assert ("l2_error" in tensor.report) is errors
    report = tensor.report
    assert report["assembly"] == "tensor" and report["later_elements"] == "diagonalized"
    assert report["dofs"] == whole.report["dofs"]  # positions x levels
    # |u'(0) - v0|: where eps = 1e-12 holds it, both are round-off of v's size (the space-time
    # path's up to 1.9e-10 in 2d-q3, jittered): v's tolerance in absolute terms; where the
    # stabilization loosens it (6e-6, 5e-5) they agree to 1e-16 and a wrong penalty is O(1e-6)
    assert report["v0_error"] == pytest.approx(
        whole.report["v0_error"], abs=STATE_RTOL[name][1] * np.abs(whole.v_final).max())


@pytest.mark.parametrize("name", ["1d-q2-dirichlet-source", "2d-q1-stabilized-damped"])
def test_tensor_path_gives_the_slabs_solution(name):
    args, elements, _ = CASES[name]
    slabs = run(args, elements=elements, slabs=3, assembly="spacetime")[1]
    tensor = run(args, elements=elements, slabs=3, assembly="tensor")[1]
    assert_same_state(slabs, tensor)
    assert tensor.report["slabs"] == 3


@pytest.mark.parametrize("name", ["1d-q2-dirichlet-source", "2d-q1-stabilized-damped"])
def test_tensor_path_is_the_one_element_slab_run_for_any_eps(name):
    """With one-element slabs the space-time first slab is the tensor path's first element,
    a_final and the penalty included: the same numbers at a large eps too (with small eps
    the penalty's rows hide a_final)."""
    args, elements, _ = CASES[name]
    slabs = run(args, eps=1.0, elements=elements, slabs=elements, assembly="spacetime")[1]
    tensor = run(args, eps=1.0, elements=elements, assembly="tensor")[1]
    assert_same_state(slabs, tensor)
    assert tensor.report["v0_error"] > 1e-6  # the penalty is loose: a_final counts


def exact_pencil(k, stabilized):
    """P and Q of the unit later element from exact rational integrals of the Lagrange
    basis on the nodes j / k (polynomials as Fraction coefficients, lowest power first):
    rows the test levels 0..k-1, columns the unknown levels 1..k."""
    nodes = [Fraction(j, k) for j in range(k + 1)]

    def times(p, q):
        out = [Fraction(0)] * (len(p) + len(q) - 1)
        for i, a in enumerate(p):
            for j, b in enumerate(q):
                out[i + j] += a * b
        return out

    def derivative(p, order=1):
        for _ in range(order):
            p = [i * c for i, c in enumerate(p)][1:] or [Fraction(0)]
        return p

    def integral(p):  # over [0, 1]
        return sum(c / (i + 1) for i, c in enumerate(p))

    basis = []
    for n in nodes:
        p = [Fraction(1)]
        for m in nodes:
            if m != n:
                p = times(p, [-m / (n - m), 1 / (n - m)])
        basis.append(p)
    beta = Fraction(factorial(k), factorial(2 * k)) ** 2 / (2 * k + 1)
    P = [[-integral(times(derivative(basis[i]), derivative(basis[j + 1])))
          for j in range(k)] for i in range(k)]
    Q = [[integral(times(basis[i], basis[j + 1])) - (beta * integral(times(
        derivative(basis[i], k), derivative(basis[j + 1], k))) if stabilized else 0)
          for j in range(k)] for i in range(k)]
    return np.array(P, dtype=float), np.array(Q, dtype=float)


DESIGN_SHIFTS = {  # DESIGN.md section 7 (4 digits)
    (1, False): [1 / 6], (1, True): [1 / 4],
    (2, False): [0.0333 + 0.0553j, 0.0333 - 0.0553j],
    (2, True): [0.0417 + 0.0722j, 0.0417 - 0.0722j],
    (3, False): [0.0021 + 0.0320j, 0.0021 - 0.0320j, 0.0386],
    (3, True): [0.0018 + 0.0387j, 0.0018 - 0.0387j, 0.0464],
}


def sorted_shifts(values):
    values = np.asarray(values, dtype=complex)
    return values[np.lexsort((values.imag, values.real))]


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("stabilized", [False, True])
def test_pencil_shifts(k, stabilized):
    from app.baselines.gauss import collocation
    from app.tensor.time_pencil import ElementBlocks, LaterPencil

    h = 0.37
    pencil = LaterPencil(ElementBlocks(k, h, stabilized))
    P, Q = exact_pencil(k, stabilized)
    exact = sorted_shifts(np.linalg.eigvals(np.linalg.solve(P, Q)))
    mine = sorted_shifts(pencil.shifts / h**2)
    assert np.abs(mine - exact).max() < 1e-13
    assert np.abs(mine - sorted_shifts(DESIGN_SHIFTS[k, stabilized])).max() < 6e-5
    if stabilized:  # the shifts of a Gauss-Legendre step, (I (x) M + h^2 A^2 (x) K)
        A = np.array(collocation(k)[0], dtype=float)
        assert np.abs(mine - sorted_shifts(np.linalg.eigvals(A @ A))).max() < 1e-13
    # the real blocks rebuild the pencil: P T B T^-1 = Q
    assert np.abs(pencil.P @ pencil.T @ pencil.B - pencil.Q @ pencil.T).max() < 1e-14 / h
    values, vectors = np.linalg.eig(np.linalg.solve(P, Q))
    assert pencil.condition == pytest.approx(np.linalg.cond(vectors / np.linalg.norm(
        vectors, axis=0)), rel=1e-8)


def test_stabilized_pencil_with_damping_is_the_damped_gauss_step():
    """With C = c M the later element of the stabilized form decouples as GL(k)'s stage
    system does, (I + h c A) (x) M + h^2 A^2 (x) K: the shifts are those of the pencil
    (I + h c A, h^2 A^2), since both methods share the vertex recurrence (DESIGN.md 3)."""
    from app.baselines.gauss import collocation
    from app.tensor.time_pencil import ElementBlocks, LaterPencil

    k, h, c = 2, 0.3, 0.8
    A = np.array(collocation(k)[0], dtype=float)
    gauss = np.linalg.eigvals(np.linalg.solve(np.eye(k) + h * c * A, h * h * A @ A))
    mine = LaterPencil(ElementBlocks(k, h, True, damping=c)).shifts
    assert np.abs(sorted_shifts(mine) - sorted_shifts(gauss)).max() < 1e-12 * h * h


def test_coupled_later_elements_give_the_diagonalized_solution(monkeypatch):
    """A condition bound of 0 sends every later element to the coupled k N solve, which
    must say so and give the same numbers."""
    import app.tensor.tensor

    args, elements, _ = CASES["2d-q2-dirichlet-source"]
    diagonal = run(args, elements=elements, assembly="tensor")[1]
    monkeypatch.setattr(app.tensor.tensor, "MAX_CONDITION", 0.0)
    coupled = run(args, elements=elements, assembly="tensor")[1]
    assert coupled.report["later_elements"] == "coupled"
    assert_same_state(diagonal, coupled)


def test_general_damping_matrix_and_identity_penalty_match_the_ode_solver():
    """A C that is no multiple of M takes the coupled solve with its own time block; the
    identity penalty W = I enters as the ODE's; against app.spacetime.ode's whole-domain PWR."""
    from app.spacetime.ode import Oscillator, solve_oscillator
    from app.problems.semidiscrete import ode_system
    from app.tensor.tensor import TensorPWR

    problem = Oscillator(M=[[2.0, 0.5], [0.5, 1.0]], C=[[0.3, 0.1], [0.1, 0.0]],
                         K=[[5.0, -1.0], [-1.0, 3.0]], u0=[1.0, -0.5], v0=[0.2, 0.7])
    nodes = np.concatenate([[0.0, 0.01], np.linspace(0.1, 4.0, 21)])
    for k in (1, 2, 3):
        reference = solve_oscillator(problem, nodes, k, 1e-12, penalty="identity")
        u_end, v_end = reference.end_state()
        stepper = TensorPWR(ode_system(problem), k, 1e-12, penalty="identity")
        stepper.start(0.0)
        for n in range(len(nodes) - 1):
            stepper.step(nodes[n], nodes[n + 1] - nodes[n], first=n == 0)
        assert stepper.later_path == "coupled"
        assert np.abs(stepper.u.array - u_end).max() < 1e-9 * np.abs(u_end).max()
        assert np.abs(stepper.v.array - v_end).max() < 1e-9 * np.abs(v_end).max()
        stepper.destroy()


@pytest.mark.parametrize("penalty", ["identity", "mass"])
def test_first_element_is_the_ode_solvers_one_element_system_at_a_loose_eps(penalty):
    """One element is the whole domain: at eps = 1 the penalty's weight W, a_final and the
    penalty's data all count; against app.spacetime.ode on that element."""
    from app.spacetime.ode import Oscillator, solve_oscillator
    from app.problems.semidiscrete import ode_system
    from app.tensor.tensor import TensorPWR

    problem = Oscillator(M=[[2.0, 0.5], [0.5, 1.0]], C=[[0.0, 0.0], [0.0, 0.0]],
                         K=[[5.0, -1.0], [-1.0, 3.0]], u0=[1.0, -0.5], v0=[0.2, 0.7])
    for k in (1, 2, 3):
        reference = solve_oscillator(problem, np.array([0.0, 0.3]), k, 1.0, penalty=penalty)
        u_end, v_end = reference.end_state()
        stepper = TensorPWR(ode_system(problem), k, 1.0, penalty=penalty)
        stepper.start(0.0)
        stepper.step(0.0, 0.3, first=True)
        assert np.abs(stepper.u.array - u_end).max() < 1e-12 * np.abs(u_end).max()
        assert np.abs(stepper.v.array - v_end).max() < 1e-12 * np.abs(v_end).max()
        # the loose penalty leaves u_h'(0) visibly off v0: W matters
        assert np.abs(stepper.initial_rate - problem.v0).max() > 1e-3
        stepper.destroy()


@pytest.mark.parametrize("option, extra", [
    ("method", {"method": "newmark"}), ("handoff", {"handoff": "residual", "slabs": 2}),
    ("petsc_option", {"petsc_option": "mat_mumps_icntl_14=50"})])
def test_tensor_refuses_what_it_cannot_do(option, extra, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as caught:
        run(CASES["1d-q1-free"][0], elements=12, assembly="tensor", **extra)
    assert caught.value.key == option
    assert list(tmp_path.iterdir()) == []


def test_tensor_on_a_quadrilateral_file_is_the_space_time_run(tmp_path):
    """A gmsh file of 3 x 2 squares, Q2, the walls fixed with data in t, v0 and damping: the
    tensor path's final u and v are the space-time path's on the same file."""
    from tests.test_mesh_file import gmsh_rectangle

    path = gmsh_rectangle(tmp_path / "r.msh", nx=3, ny=2)
    argv = ["--mesh", str(path), "--degree", 2, "--elements", 7, "--t-end", 0.4, "--eps", 1e-12,
            "--u0", "x*(2 - x)", "--v0", "sin(y)", "--damping", 0.3, "--boundary", "left=0",
            "--boundary", "right=sin(3*t)", "--quiet"]
    spacetime = execute([*map(str, argv)])[1]
    tensor = execute([*map(str, argv), "--assembly", "tensor"])[1]
    assert np.abs(tensor.x_levels - spacetime.x_levels).max() < 1e-12
    for a, b in ((tensor.u_final[0], spacetime.u_final[0]), (tensor.v_final, spacetime.v_final)):
        assert np.abs(a - b).max() < 1e-9 * np.abs(b).max()


def test_tensor_refuses_a_scripts_own_forms():
    with pytest.raises(InputError) as caught:
        execute(["--assembly", "tensor", "--quiet"], forms=lambda problem: problem.default_forms())
    assert caught.value.key == "assembly"


def test_space_time_report_names_its_assembly():
    report = run(CASES["1d-q1-free"][0], elements=12, assembly="spacetime")[1].report
    assert report["assembly"] == "spacetime" and "asked" in report["assembly_reason"]
    assert "later_elements" not in report


@pytest.mark.mpi
def test_two_ranks_give_the_serial_tensor_run(tmp_path):
    args, elements, _ = CASES["2d-q2-dirichlet-source"]
    argv = [*map(str, args), "--elements", elements, "--eps", 1e-12, "--damping", 0.3,
            "--assembly", "tensor", "--quiet"]
    serial, parallel, report = serial_and_two_ranks(argv, tmp_path)
    assert report["ranks"] == 2 and report["later_elements"] == "diagonalized"
    assert np.abs(parallel[:, 2] - serial.u_final[0]).max() < 1e-11 * np.abs(parallel[:, 2]).max()
    assert np.abs(parallel[:, 3] - serial.v_final).max() < 1e-11 * np.abs(parallel[:, 3]).max()
    for key in ("max_error_final", "l2_error", "v0_error", "time_pencil_condition"):
        # 1 and 2 ranks eliminate in different orders: round-off of the figures, which the
        # space-time comparison above bounds by 1e-9 relative at most (1d-q2's v)
        assert report[key] == pytest.approx(serial.report[key], rel=1e-9, abs=1e-13), key


@pytest.mark.parametrize("method", ["newmark", "gauss"])
def test_a_baseline_refuses_a_scripts_own_forms(method):
    """A baseline steps the built-in wave: given a script's forms it would solve another
    problem than the script's, so it says so (the key it names: --method)."""
    with pytest.raises(InputError) as caught:
        execute(["--method", method, "--quiet"], forms=lambda problem: problem.default_forms())
    assert caught.value.key == "method"
