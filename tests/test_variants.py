"""Options that name a variant, each tested where the variants differ, against a value that
tells which is which: the penalty weight and the stabilization (a linear-element PWR system
assembled here in numpy; the wave's on a P1 eigenmode), the slab hand-offs (a solution of the
space every hand-off must keep, whole-domain runs chained by hand, two-sided rates), the
direct solvers (agreeing, and the factor package named is the one that ran), the
elastodynamics example's --mode and --start, and --exact reflections at free and fixed ends.
"""

import json

import numpy as np
import pytest

from app.spacetime.ode import Oscillator, solve_oscillator
from tests.test_baselines_forced import oscillator_report, wave_final

# a 2-DOF damped system whose mass is far from the identity: the two penalty weights differ
M2 = np.diag([1.0, 3.0])
K2 = np.array([[2.0, -1.0], [-1.0, 1.5]])
C2 = 0.1 * K2
U0, V0 = np.array([1.0, -0.5]), np.array([0.3, 0.8])


def numpy_pwr_linear(M, C, K, W, u0, v0, nodes, eps, projected=False):
    """Nodal values of the PWR solution with linear time elements (paper eq. 7), assembled
    here: per element of size h, -M/h [[1, -1], [-1, 1]] + C/2 [[-1, 1], [-1, 1]] + the K
    term, h/6 [[2, 1], [1, 2]] K, or with ``projected`` (P onto constants) h/4 [[1, 1], [1, 1]] K;
    the last row adds M u'(tf) and (1/eps) W (u'(t0) - v0); u(t0) = u0 is eliminated."""
    n, N = len(u0), len(nodes) - 1
    A = np.zeros(((N + 1) * n, (N + 1) * n))
    b = np.zeros((N + 1) * n)

    def block(i, j):
        return slice(i * n, (i + 1) * n), slice(j * n, (j + 1) * n)

    stiffness = np.array([[1.0, 1.0], [1.0, 1.0]]) / 4 if projected else \
        np.array([[2.0, 1.0], [1.0, 2.0]]) / 6
    for e, h in enumerate(np.diff(nodes)):
        for a in range(2):
            for c in range(2):
                sign = 1.0 if a == c else -1.0
                A[block(e + a, e + c)] += -sign * M / h + stiffness[a, c] * h * K \
                    + (1.0 if c == 1 else -1.0) * C / 2
    h_first, h_last = nodes[1] - nodes[0], nodes[-1] - nodes[-2]
    A[block(N, N)] += M / h_last
    A[block(N, N - 1)] -= M / h_last
    A[block(N, 1)] += W / (eps * h_first)
    A[block(N, 0)] -= W / (eps * h_first)
    b[N * n:] += W @ v0 / eps
    free = slice(n, None)
    b_free = b[free] - A[free, :n] @ u0
    return np.vstack([u0, np.linalg.solve(A[free, free], b_free).reshape(N, n)])


def nodes_of(t_end, elements, dt_first):
    rest = (t_end - dt_first) / (elements - 1)
    return np.concatenate([[0.0], dt_first + rest * np.arange(elements)])


@pytest.mark.parametrize("penalty", ["identity", "mass"])
def test_penalty_weight_is_the_one_named(penalty):
    """At eps = 1 the penalty leaves a large u'(t0) defect whose direction depends on W: the
    run equals the numpy system with its own W (identity: the nodal values of u', mass:
    M u') and is far from the one with the other W."""
    nodes = nodes_of(6.0, 12, 0.5)
    problem = Oscillator(M2, C2, K2, U0, V0)
    t, u, _ = solve_oscillator(problem, nodes, 1, 1.0, penalty=penalty).nodes()
    assert np.allclose(t, nodes, rtol=0, atol=1e-12)
    weights = {"identity": np.eye(2), "mass": M2}
    expected = {key: numpy_pwr_linear(M2, C2, K2, W, U0, V0, nodes, 1.0)
                for key, W in weights.items()}
    other = "mass" if penalty == "identity" else "identity"
    assert np.abs(u - expected[penalty]).max() < 1e-13 * np.abs(u).max()
    assert np.abs(expected[other] - expected[penalty]).max() > 1e-2  # they differ


def floats(values):
    """Python floats (numpy 2 writes its own scalars as ``np.float64(0.5)``)."""
    return [float(v) for v in values]


def write_system(tmp_path):
    path = tmp_path / "system.toml"
    rows = ", ".join
    path.write_text(
        f"m = [{rows(str(floats(r)) for r in M2)}]\nc = [{rows(str(floats(r)) for r in C2)}]\n"
        f"k = [{rows(str(floats(r)) for r in K2)}]\nu0 = {floats(U0)}\nv0 = {floats(V0)}\n")
    return path


@pytest.mark.parametrize("penalty, stabilization", [
    ("identity", "none"), ("mass", "none"), ("identity", "projection"), ("mass", "projection")])
def test_oscillator_penalty_and_stabilization_options(penalty, stabilization, tmp_path):
    """``--penalty`` and ``--stabilization`` of the command line: u_end, v_end and the
    v0 defect of the JSON against the numpy system (the projected K of linear elements is
    the midpoint rule's h/4 [[1, 1], [1, 1]] K, written here, not from beta_1)."""
    t_end, elements, dt_first, eps = 6.0, 12, 0.5, 1.0
    report = oscillator_report(["--system", write_system(tmp_path), "--degree", 1,
                                "--t-end", t_end, "--elements", elements, "--dt-first",
                                dt_first, "--eps", eps, "--penalty", penalty,
                                "--stabilization", stabilization], tmp_path)
    nodes = nodes_of(t_end, elements, dt_first)
    u = numpy_pwr_linear(M2, C2, K2, np.eye(2) if penalty == "identity" else M2, U0, V0,
                         nodes, eps, projected=stabilization == "projection")
    v_end = (u[-1] - u[-2]) / (nodes[-1] - nodes[-2])
    defect = np.abs((u[1] - u[0]) / (nodes[1] - nodes[0]) - V0).max()
    assert report["penalty"] == penalty and report["stabilization"] == stabilization
    # LAPACK's dense solve here against the app's sparse LU of the same 26-row system: its
    # 2-norm condition number is 89-120 (np.linalg.cond, eps = 1), so u agrees to about
    # kappa EPS = 2.7e-14 (measured 8e-15 to 2.7e-14); v_end is a difference of two levels
    # over h = 0.5: up to 4 kappa EPS = 1.1e-13 (measured 1e-15). Both get a safety factor
    # ~10 over the bound; a wrong K term or penalty weight moves them by O(h^2) = O(0.1).
    assert np.allclose(report["u_end"], u[-1], rtol=1e-12, atol=0)
    assert np.allclose(report["v_end"], v_end, rtol=1e-12, atol=0)
    assert report["v0_error"] == pytest.approx(defect, rel=1e-12)
    assert defect > 1e-3  # eps = 1 leaves a defect the weight shapes


def final_csv(args, tmp_path, name="final"):
    """(x, u, v) columns of a wave run's final CSV (1D)."""
    rows = wave_final(args, tmp_path, name)[1]
    return rows[:, 0], rows[:, 1], rows[:, 2]


# u = 1 + x t + t^2 / 2 + x^2 / 4, in Q2: f = u_tt - u_xx = 1/2, ends fixed to its values
POLYNOMIAL = ["--length", 2.0, "--nx", 2, "--degree", 2, "--alpha", 1.0,
              "--u0", "1 + x**2/4", "--v0", "x", "--force", "0.5",
              "--left", "1 + t**2/2", "--right", "1 + 2*t + t**2/2 + 1",
              "--t-end", 2.0, "--elements", 8, "--dt-first", 0.1, "--eps", 1e-10]


@pytest.mark.parametrize("handoff", ["weak", "residual", "derivative"])
def test_every_handoff_keeps_an_exact_solution_of_the_space(handoff, tmp_path):
    """A solution in the space-time Q2 space is the discrete solution of every slab, whatever
    velocity is handed on, so long as it is u_t: slabs end on it to round-off (a hand-off
    scaled by 0.999 is off by about 1e-3)."""
    x, u, v = final_csv([*POLYNOMIAL, "--slabs", 4, "--handoff", handoff], tmp_path)
    t = 2.0
    assert np.abs(u - (1 + x * t + t**2 / 2 + x**2 / 4)).max() < 1e-12
    assert np.abs(v - (x + t)).max() < 1e-12


def polynomial_through(x, values):
    """An expression in x of the polynomial through (x_i, values_i)."""
    coefficients = np.polyfit(x, values, len(x) - 1)
    return " + ".join(f"({float(c)!r})*x**{len(x) - 1 - i}" for i, c in enumerate(coefficients))


# one Q3 element in x, free ends, a bump: the state at a slab's end is a cubic in x, which
# an expression can hand to a fresh whole-domain run exactly
CHAIN = ["--length", 4.0, "--nx", 1, "--degree", 3, "--u0", "exp(-(x - 1.5)**2)",
         "--v0", "0", "--eps", 1e-10]


def test_derivative_handoff_is_whole_domain_runs_chained_by_hand(tmp_path):
    """``--handoff derivative``: each slab is a whole-domain run started from the earlier
    slab's final u and u_h'(t_end) (regraded slabs: every slab the same axis)."""
    slabs, per_slab, dt_first, length = 3, 4, 0.05, 0.6
    axis = ["--elements", slabs * per_slab, "--dt-first", length / per_slab]
    x, u, v = final_csv([*CHAIN, "--t-end", slabs * length, *axis, "--slabs", slabs,
                         "--slab-dt-first", dt_first, "--handoff", "derivative"], tmp_path)
    u0, v0 = CHAIN[CHAIN.index("--u0") + 1], "0"
    for i in range(slabs):
        xs, us, vs = final_csv([*CHAIN, "--u0", u0, "--v0", v0, "--t-end", length,
                                "--elements", per_slab, "--dt-first", dt_first], tmp_path,
                               f"run{i}")
        u0, v0 = polynomial_through(xs, us), polynomial_through(xs, vs)
    assert np.allclose(xs, x, rtol=0, atol=1e-12)
    scale = np.abs(u).max()
    assert np.abs(us - u).max() < 1e-12 * scale and np.abs(vs - v).max() < 1e-12 * scale
    # and the hand-off matters here: the weak one is another solution
    _, u_weak, _ = final_csv([*CHAIN, "--t-end", slabs * length, *axis, "--slabs", slabs,
                              "--slab-dt-first", dt_first], tmp_path, "weak")
    assert np.abs(u_weak - u).max() > 1e-4 * scale


class FactorSpy:
    """Records the factor package of every LinearSolver factorization (read back from the
    PETSc PC, not from the name asked for)."""

    def __init__(self, monkeypatch):
        from app.algebra.solver import LinearSolver

        self.packages = []
        original = LinearSolver._factor

        def spied(solver, package, *args, **kwargs):
            ksp = original(solver, package, *args, **kwargs)
            self.packages.append(ksp.getPC().getFactorSolverType())
            return ksp
        monkeypatch.setattr(LinearSolver, "_factor", spied)


@pytest.mark.parametrize("program", ["wave pwr spacetime", "wave pwr tensor", "wave newmark",
                                     "wave gauss", "oscillator"])
def test_solvers_agree_and_the_one_named_runs(program, monkeypatch, tmp_path):
    """``--solver`` mumps, superlu_dist and petsc: the same answer to round-off, each
    computed by the factor package named."""
    results = {}
    for solver in ("mumps", "superlu_dist", "petsc"):
        spy = FactorSpy(monkeypatch)
        if program == "oscillator":
            report = oscillator_report(["--system", write_system(tmp_path), "--degree", 3,
                                        "--elements", 10, "--t-end", 5.0, "--dt-first", 0.1,
                                        "--solver", solver], tmp_path)
            results[solver] = np.array(report["u_end"] + report["v_end"])
        else:
            method, *assembly = program.split()[1:]
            x, u, v = final_csv(["--scene", "manufactured", "--degree", 2, "--nx", 6,
                                 "--t-end", 1.0, "--elements", 6, "--method", method,
                                 *(["--assembly", *assembly] if assembly else []),
                                 "--solver", solver], tmp_path)
            results[solver] = np.concatenate([u, v])
        assert spy.packages and set(spy.packages) == {solver}, (solver, spy.packages)
    reference = results["mumps"]
    for solver, result in results.items():
        assert np.abs(result - reference).max() < 1e-12 * np.abs(reference).max(), solver


@pytest.mark.parametrize("stabilization", ["none", "projection"])
def test_wave_stabilization_is_the_one_named(stabilization, tmp_path):
    """Q1 with fixed ends from the nodal mode sin(j pi x / L): an eigenvector of the P1
    pencil, w^2 = 6 (1 - cos th) / (h^2 (2 + cos th)), th = j pi h / L, so the space-time
    solution is the mode times the linear-element PWR solution of q'' + w^2 q = 0 (penalty
    weight M_x: the mode's own mass, 1 once divided out), computed by the numpy system here
    with the plain or the projected K term."""
    length, nx, j, h_t, elements, eps = 8.0, 8, 5, 0.9, 10, 1e-6
    h = length / nx
    theta = j * np.pi * h / length
    w2 = 6 * (1 - np.cos(theta)) / (h**2 * (2 + np.cos(theta)))
    x, u, v = final_csv(["--length", length, "--nx", nx, "--degree", 1, "--left", 0,
                         "--right", 0, "--u0", f"sin({j}*pi*x/{length})", "--v0", 0,
                         "--t-end", h_t * elements, "--elements", elements, "--dt-first", h_t,
                         "--eps", eps, "--stabilization", stabilization,
                         "--assembly", "spacetime"], tmp_path)  # the whole-domain system
    nodes = h_t * np.arange(elements + 1)
    one = np.ones((1, 1))
    q = {projected: numpy_pwr_linear(one, 0 * one, w2 * one, one, np.ones(1), np.zeros(1),
                                     nodes, eps, projected)[:, 0] for projected in (False, True)}
    mode = np.sin(j * np.pi * x / length)
    mine = q[stabilization == "projection"]
    assert np.abs(u - mode * mine[-1]).max() < 1e-11
    assert np.abs(v - mode * (mine[-1] - mine[-2]) / h_t).max() < 1e-11
    assert np.abs(q[True][-1] - q[False][-1]) > 0.1  # the variants differ here


@pytest.mark.parametrize("handoff", ["residual", "derivative"])
def test_residual_and_derivative_handoffs_are_second_order_with_one_element_slabs(handoff,
                                                                                  tmp_path):
    """One Q3 element a slab, the manufactured case: either hand-off restarts the velocity
    each slab and falls to second order overall (DESIGN.md section 2; measured 2.01 and 1.97
    from 20 to 40 elements, 2.01 and 2.00 from 40 to 80), below the weak hand-off's 4."""
    from tests.test_wave import MANUFACTURED, report_of, stable_axis

    errors = []
    for nx in (20, 40):
        args = [*MANUFACTURED, "--degree", 3, "--eps", 1e-12, *stable_axis(3, nx, 4.0)]
        args += ["--slabs", args[args.index("--elements") + 1], "--handoff", handoff]
        errors.append(report_of(args, tmp_path)["max_error_final"])
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2.0, abs=0.1), errors


ELASTIC = {"rho": 1.5, "lambda": 2.0, "mu": 1.0, "length": 2.0, "height": 1.0}


def standing_mode(kind, start, x, y, t):
    """(u, u_t) at t of the roller rectangle's (1, 1) mode, undamped, written here: S =
    (a sin(a x) cos(b y), b cos(a x) sin(b y)) / k (pressure, w = c_p k) or (-b sin(a x)
    cos(b y), a cos(a x) sin(b y)) / k (shear, w = c_s k); T = cos(w t) from u0 = S, or
    sin(w t) from v0 = w S."""
    a, b = np.pi / ELASTIC["length"], np.pi / ELASTIC["height"]
    k = np.hypot(a, b)
    modulus = ELASTIC["lambda"] + 2 * ELASTIC["mu"] if kind == "pressure" else ELASTIC["mu"]
    w = np.sqrt(modulus / ELASTIC["rho"]) * k
    sx, sy = np.sin(a * x) * np.cos(b * y), np.cos(a * x) * np.sin(b * y)
    shape = np.column_stack([a * sx, b * sy] if kind == "pressure" else [-b * sx, a * sy]) / k
    T, dT = (np.cos(w * t), -w * np.sin(w * t)) if start == "displacement" else \
        (np.sin(w * t), w * np.cos(w * t))
    return shape * T, shape * dT


@pytest.mark.parametrize("kind", ["pressure", "shear"])
@pytest.mark.parametrize("start", ["displacement", "velocity"])
def test_elastodynamics_mode_and_start_are_the_ones_named(kind, start, tmp_path):
    """examples/elastodynamics.py ``--mode`` and ``--start``: u and u_t at T against the
    mode written here, far closer to it than to any other of the four (mode, start)."""
    from tests.test_elastodynamics import axis, run

    t_end = 0.6
    material = ["--rho", ELASTIC["rho"], "--lame-lambda", ELASTIC["lambda"], "--lame-mu",
                ELASTIC["mu"], "--length", ELASTIC["length"], "--height", ELASTIC["height"],
                "--eps", 1e-12]
    _, header, rows = run([*material, "--mode", kind, "--start", start,
                           *axis(2, 6, 3, t_end)], tmp_path)
    assert header == ["x", "y", "ux", "uy", "vx", "vy"]
    x, y = rows[:, 0], rows[:, 1]
    misfit = {}
    for other_kind in ("pressure", "shear"):
        for other_start in ("displacement", "velocity"):
            u, v = standing_mode(other_kind, other_start, x, y, t_end)
            misfit[other_kind, other_start] = (np.abs(rows[:, 2:4] - u).max(),
                                               np.abs(rows[:, 4:6] - v).max())
    mine = misfit.pop((kind, start))
    # measured at most 2.6e-3 (u) and 4.9e-2 (u_t, the last element's slope) on Q2 6 x 3;
    # the other modes and starts are off by 1.7 and more
    assert mine[0] < 5e-3 and mine[1] < 0.1, mine
    assert min(max(m) for m in misfit.values()) > 1.0, misfit


def reflected(x, t, length, fixed):
    """d'Alembert's solution of a pulse exp(-(x - 5)^2) at rest on [0, L], a = 1, with the
    2L-periodic even (free ends) or odd (fixed ends) extension, written here."""
    def extension(s):
        s = np.mod(s, 2 * length)
        mirrored = s > length
        values = np.exp(-(np.where(mirrored, 2 * length - s, s) - 5) ** 2)
        return np.where(mirrored, -values, values) if fixed else values
    return (extension(x - t) + extension(x + t)) / 2


@pytest.mark.parametrize("fixed", [False, True])
def test_exact_reflections_reflects_as_the_ends_say(fixed, tmp_path):
    """``--exact reflections`` after both halves of the pulse have met an end: the reported
    error is the one against the even extension (free ends) or the odd one (fixed ends),
    computed here from the final CSV, and the other extension is off by the halves' size."""
    from tests.test_wave import stable_axis

    length, t_end = 10.0, 7.0
    ends = ["--left", 0, "--right", 0] if fixed else []
    args = ["--u0", "exp(-(x - 5)**2)", "--exact", "reflections", *ends, "--degree", 2,
            "--eps", 1e-12, *stable_axis(2, 40, t_end, length=length)]
    report = tmp_path / "r.json"
    x, u, _ = final_csv([*args, "--json", report], tmp_path)
    error = json.loads(report.read_text())["max_error_final"]
    assert error == pytest.approx(np.abs(u - reflected(x, t_end, length, fixed)).max(),
                                  rel=1e-12, abs=0)
    assert error < 1e-3  # measured 2.9e-4 (Q2, 40 elements)
    assert np.abs(u - reflected(x, t_end, length, not fixed)).max() > 0.9


@pytest.mark.parametrize("method", ["pwr", "newmark"])
def test_cubic_nodes_are_equispaced(method, tmp_path):
    """Degree 3 takes basix's equispaced variant (its default is GLL-warped): the final
    CSV's positions are the equispaced nodes x = j h / 3, and the solution there is the
    standing mode's (a GLL-warped node would sit about 0.02 h off)."""
    length, nx = 2.0, 4
    x, u, _ = final_csv(["--length", length, "--nx", nx, "--degree", 3, "--left", 0,
                         "--right", 0, "--u0", f"sin(pi*x/{length})", "--method", method,
                         "--t-end", 0.1, "--elements", 4, "--dt-first", 0.025], tmp_path)
    # nodes <= 2 by dolfinx and by numpy: a few roundings (ulp 4.4e-16); a warped node
    # sits 0.02 h = 0.01 off
    assert np.allclose(x, np.linspace(0.0, length, 3 * nx + 1), rtol=0, atol=1e-14)
    mode = np.sin(np.pi * x / length) * np.cos(np.pi / length * 0.1)
    assert np.abs(u - mode).max() < 2e-4  # measured 6.1e-5 (pwr), 6.3e-5 (newmark)
