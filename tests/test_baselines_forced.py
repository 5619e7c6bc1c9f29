"""The baselines' forced runs: Newmark and Gauss-Legendre with a source, ODE and wave, 1D and 2D.

Each is compared with an independent value: the same one-step recurrence written here in a
few lines of numpy (Newmark's predictor-corrector with the force at t_{n+1}; Gauss-Legendre's
stage equations with the force at t_n + c_i h, on the first-order form, with the tableaux
from the literature), and a manufactured exact solution for two-sided rates (Newmark
trapezoidal 2, Gauss-Legendre 2s). The wave cases are chosen so that space adds no error:
a displacement constant in space with free ends (every node follows the scalar recurrence of
u'' + c u' = f(t)), or g(t) x (L - x) (y (H - y)) with fixed sides, which Q2 holds exactly.
"""

import csv
import json

import numpy as np
import pytest

from app.baselines.gauss import gauss_ode
from app.baselines.newmark import newmark_ode
from app.inputs.expressions import parse
from app.spacetime.ode import Oscillator
from app.wave import main as wave_main
from tests.test_steppers2d import uniform

R3, R15 = np.sqrt(3.0), np.sqrt(15.0)
TABLEAUX = {  # (A, b, c) of s-stage Gauss-Legendre (Butcher, Hairer-Wanner II.7)
    1: ([[0.5]], [1.0], [0.5]),
    2: ([[0.25, 0.25 - R3 / 6], [0.25 + R3 / 6, 0.25]], [0.5, 0.5], [0.5 - R3 / 6, 0.5 + R3 / 6]),
    3: ([[5 / 36, 2 / 9 - R15 / 15, 5 / 36 - R15 / 30],
         [5 / 36 + R15 / 24, 2 / 9, 5 / 36 - R15 / 24],
         [5 / 36 + R15 / 30, 2 / 9 + R15 / 15, 5 / 36]],
        [5 / 18, 4 / 9, 5 / 18], [0.5 - R15 / 10, 0.5, 0.5 + R15 / 10])}

# g(t) = sin(1.3 t) + 0.5 cos(0.7 t) and its derivatives, for manufactured sources
G = "(sin(1.3*t) + 0.5*cos(0.7*t))"
G1 = "(1.3*cos(1.3*t) - 0.35*sin(0.7*t))"
G2 = "(-1.69*sin(1.3*t) - 0.245*cos(0.7*t))"


def g(t, derivative=0):
    return [lambda: np.sin(1.3 * t) + 0.5 * np.cos(0.7 * t),
            lambda: 1.3 * np.cos(1.3 * t) - 0.35 * np.sin(0.7 * t),
            lambda: -1.69 * np.sin(1.3 * t) - 0.245 * np.cos(0.7 * t)][derivative]()


def numpy_newmark(M, C, K, f, u0, v0, dt, steps, beta=0.25, gamma=0.5):
    """Newmark's recurrence for M u'' + C u' + K u = f(t): (t, u, v) at the steps."""
    u, v = np.array(u0, dtype=float), np.array(v0, dtype=float)
    a = np.linalg.solve(M, f(0.0) - C @ v - K @ u)
    E = M + gamma * dt * C + beta * dt**2 * K
    us, vs = [u], [v]
    for n in range(steps):
        u_pred = u + dt * v + (0.5 - beta) * dt**2 * a
        v_pred = v + (1 - gamma) * dt * a
        a = np.linalg.solve(E, f((n + 1) * dt) - C @ v_pred - K @ u_pred)
        u, v = u_pred + beta * dt**2 * a, v_pred + gamma * dt * a
        us.append(u)
        vs.append(v)
    return dt * np.arange(steps + 1), np.array(us), np.array(vs)


def numpy_gauss(M, C, K, f, u0, v0, dt, steps, stages):
    """s-stage Gauss-Legendre on y' = J y + (0, M^-1 f(t)), y = (u, v): the stage values
    Y_i = y_n + h sum_j a_ij Y'_j solved as one dense system; (t, u, v) at the steps."""
    A, b, c = (np.array(x) for x in TABLEAUX[stages])
    n = len(u0)
    Minv = np.linalg.inv(M)
    J = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    system = np.eye(2 * n * stages) - dt * np.kron(A, J)
    y = np.concatenate([u0, v0]).astype(float)
    ys = [y]
    for step in range(steps):
        t = step * dt
        forces = [np.concatenate([np.zeros(n), Minv @ f(t + ci * dt)]) for ci in c]
        rhs = np.tile(y, stages) + dt * np.kron(A, np.eye(2 * n)) @ np.concatenate(forces)
        Y = np.linalg.solve(system, rhs).reshape(stages, 2 * n)
        y = y + dt * sum(b[i] * (J @ Y[i] + forces[i]) for i in range(stages))
        ys.append(y)
    ys = np.array(ys)
    return dt * np.arange(steps + 1), ys[:, :n], ys[:, n:]


def two_dof():
    """A damped, forced 2-DOF system (non-diagonal K and C, M not the identity)."""
    M = np.diag([1.0, 2.0])
    K = np.array([[3.0, -1.0], [-1.0, 2.0]])
    C = 0.1 * M + 0.05 * K
    texts = ["cos(0.9*t) + t/4", "sin(2*t)*exp(-t/5)"]
    forces = [parse(text, ("t",)) for text in texts]
    problem = Oscillator(M, C, K, [1.0, -0.5], [0.2, 0.7], forces)
    return problem, lambda t: problem.force_values(t)[0]


@pytest.mark.parametrize("method", ["newmark", "gauss1", "gauss2", "gauss3"])
def test_ode_baseline_is_the_numpy_recurrence(method):
    """newmark_ode / gauss_ode on a damped forced 2-DOF system: the recurrence written here,
    to round-off (a force taken at t_n, or stage times shifted, is off by O(dt))."""
    problem, f = two_dof()
    dt, t_end, steps = 0.1, 3.0, 30
    args = (problem.M, problem.C, problem.K, f, problem.u0, problem.v0, dt, steps)
    if method == "newmark":
        t, u, v = newmark_ode(problem, dt, t_end)
        t_ref, u_ref, v_ref = numpy_newmark(*args)
    else:
        t, u, v = gauss_ode(problem, dt, t_end, int(method[-1]))
        t_ref, u_ref, v_ref = numpy_gauss(*args, int(method[-1]))
    assert len(t) == steps + 1 and np.allclose(t, t_ref, rtol=0, atol=1e-12)
    assert np.abs(u - u_ref).max() < 1e-12 * np.abs(u_ref).max()
    assert np.abs(v - v_ref).max() < 1e-12 * np.abs(v_ref).max()


def manufactured_ode(m=1.5, c=0.2, k=2.0):
    """m u'' + c u' + k u = f with u = g(t): the Oscillator and the exact u."""
    force = parse(f"{m}*{G2} + {c}*{G1} + {k}*{G}", ("t",))
    return Oscillator(m, c, k, g(0.0), g(0.0, 1), [force])


@pytest.mark.parametrize("method, steps, rate", [
    ("newmark", (40, 80), 2), ("gauss1", (40, 80), 2), ("gauss2", (10, 20), 4),
    ("gauss3", (5, 10), 6)])
def test_ode_baseline_converges_at_its_order_on_a_forced_damped_case(method, steps, rate):
    problem = manufactured_ode()
    t_end, errors = 4.0, []
    for n in steps:
        if method == "newmark":
            t, u, _ = newmark_ode(problem, t_end / n, t_end)
        else:
            t, u, _ = gauss_ode(problem, t_end / n, t_end, int(method[-1]))
        errors.append(np.abs(u[:, 0] - g(t)).max())
    assert np.log2(errors[0] / errors[1]) == pytest.approx(rate, abs=0.2), errors


def oscillator_report(args, tmp_path):
    from app.oscillator import main

    out = tmp_path / "osc.json"
    assert main([*map(str, args), "--json", str(out), "--quiet", "--overwrite"]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("stages", [1, 3])
def test_oscillator_cli_baselines_are_the_numpy_recurrences(stages, tmp_path):
    """--newmark-dt (with non-default beta, gamma) and --gauss-dt --gauss-stages on a forced
    damped oscillator: u_last, v_last and max_step_error against the recurrences here and
    the manufactured exact solution."""
    m, c, k = 1.5, 0.2, 2.0
    force = f"{m}*{G2} + {c}*{G1} + {k}*{G}"
    dt, t_end, beta, gamma = 0.2, 4.0, 0.3, 0.6
    report = oscillator_report(
        ["--m", m, "--c", c, "--k", k, "--u0", g(0.0), "--v0", g(0.0, 1), "--force", force,
         "--t-end", t_end, "--elements", 40, "--degree", 2, "--newmark-dt", dt,
         "--newmark-beta", beta, "--newmark-gamma", gamma, "--gauss-dt", dt,
         "--gauss-stages", stages], tmp_path)
    M, C, K = (np.array([[x]]) for x in (m, c, k))
    parsed = parse(force, ("t",))

    def f(t):
        return np.atleast_1d(parsed.evaluate(t=np.atleast_1d(t)))
    data = (M, C, K, f, [g(0.0)], [g(0.0, 1)], dt, 20)
    for key, (t, u, v) in {"newmark": numpy_newmark(*data, beta=beta, gamma=gamma),
                           "gauss": numpy_gauss(*data, stages)}.items():
        block = report[key]
        assert block["steps"] == 20 and block["t_last"] == pytest.approx(t_end, rel=1e-12)
        assert block["u_last"] == pytest.approx(u[-1, 0], rel=1e-12, abs=0)
        assert block["v_last"] == pytest.approx(v[-1, 0], rel=1e-12, abs=0)
        assert block["max_step_error"] == pytest.approx(np.abs(u[:, 0] - g(t)).max(),
                                                       rel=1e-6, abs=0)  # s = 3: ~1e-10 itself
    assert report["gauss"]["stages"] == stages


def wave_final(args, tmp_path, name="w"):
    """(header, rows) of a wave run's final CSV."""
    out = tmp_path / f"{name}.csv"
    assert wave_main([*map(str, args), "--final-csv", str(out), "--quiet", "--overwrite"]) == 0
    with open(out) as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


METHODS = {"newmark": ["--method", "newmark"],
           "newmark beta=0.3": ["--method", "newmark", "--newmark-beta", 0.3,
                                "--newmark-gamma", 0.6],
           "gauss1": ["--method", "gauss", "--stages", 1],
           "gauss2": ["--method", "gauss", "--stages", 2],
           "gauss3": ["--method", "gauss", "--stages", 3]}
SPACES = {"1d": ["--length", 3.0, "--nx", 3, "--degree", 2],
          "2d": ["--length", 2.0, "--height", 1.0, "--nx", 2, "--ny", 2, "--degree", 1]}


@pytest.mark.parametrize("space", sorted(SPACES))
@pytest.mark.parametrize("method", sorted(METHODS))
def test_wave_baseline_follows_the_scalar_recurrence_of_a_uniform_state(method, space,
                                                                        tmp_path):
    """u = g(t) constant in space, free ends, damping c, f = g'' + c g': the semi-discrete
    system moves every node alike by the scalar recurrence of u'' + c u' = f(t)."""
    damping, t_end, steps = 0.3, 2.0, 16
    _, rows = wave_final([*SPACES[space], *METHODS[method], *uniform(t_end, steps),
                          "--u0", g(0.0), "--v0", g(0.0, 1), "--damping", damping,
                          "--force", f"{G2} + {damping}*{G1}"], tmp_path)
    one = np.ones((1, 1))

    def f(t):
        return np.atleast_1d(g(t, 2) + damping * g(t, 1))
    data = (one, damping * one, 0 * one, f, [g(0.0)], [g(0.0, 1)], t_end / steps, steps)
    if method.startswith("newmark"):
        options = METHODS[method]
        beta, gamma = (0.3, 0.6) if "--newmark-beta" in options else (0.25, 0.5)
        _, u, v = numpy_newmark(*data, beta=beta, gamma=gamma)
    else:
        _, u, v = numpy_gauss(*data, int(method[-1]))
    columns = rows[:, -2:]  # u, v
    assert np.abs(columns[:, 0] - u[-1, 0]).max() < 1e-12
    assert np.abs(columns[:, 1] - v[-1, 0]).max() < 1e-12


FIXED = {"1d": (["--length", 2.0, "--nx", 2, "--degree", 2, "--left", 0, "--right", 0],
                "x*(2 - x)", "2"),
         "2d": (["--length", 2.0, "--height", 1.0, "--nx", 2, "--ny", 2, "--degree", 2,
                 "--left", 0, "--right", 0, "--bottom", 0, "--top", 0],
                "x*(2 - x)*y*(1 - y)", "2*(y*(1 - y) + x*(2 - x))")}


@pytest.mark.parametrize("space", sorted(FIXED))
@pytest.mark.parametrize("method, steps, rate", [
    ("newmark", (40, 80), 2), ("gauss1", (40, 80), 2), ("gauss2", (16, 32), 4),
    ("gauss3", (8, 16), 6)])
def test_wave_baseline_time_rate_with_a_source_and_fixed_sides(method, steps, rate, space,
                                                              tmp_path):
    """u = g(t) p with p = x (L - x) (y (H - y)), exact in Q2 and zero on the sides,
    f = g'' p - g lap(p): the semi-discrete solution is exact, so the error at T is the
    stepper's alone and falls at its order."""
    options, p, minus_laplacian = FIXED[space]
    t_end = 2.0
    stepper = METHODS["newmark" if method == "newmark" else method]
    errors = []
    for n in steps:
        _, rows = wave_final([*options, *stepper, *uniform(t_end, n),
                              "--u0", f"{p}*{float(g(0.0))!r}",
                              "--v0", f"{p}*{float(g(0.0, 1))!r}",
                              "--force", f"{G2}*{p} + {G}*{minus_laplacian}"], tmp_path)
        x = rows[:, 0]
        y = rows[:, 1] if space == "2d" else 0.0
        p_values = x * (2 - x) * (y * (1 - y) if space == "2d" else 1.0)
        errors.append(np.abs(rows[:, -2] - g(t_end) * p_values).max())
    assert np.log2(errors[0] / errors[1]) == pytest.approx(rate, abs=0.2), errors
