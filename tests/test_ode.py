"""PWR on ODE systems against exact solutions and convergence rates (paper examples 1-4)."""

import numpy as np
import pytest

from app.baselines.newmark import hermite, newmark_ode
from app.inputs.expressions import parse
from app.inputs.options import load_scene
from app.spacetime.ode import Oscillator, period_ratio, solve_oscillator
from meshes.grading import time_nodes

pi = np.pi


def scene_run(name, **changes):
    """Solve a shipped scene of the paper (its parameters as written in scenes/NAME.toml)."""
    from app.inputs.options import convert
    from app.oscillator import OPTIONS, check

    table = {o.key: o for o in OPTIONS}
    values = {o.key: None if o.default is None else convert(o, o.default, True) for o in OPTIONS}
    scene = load_scene(name)
    scene.pop("problem"), scene.pop("description")
    for key, value in {**scene, **changes}.items():
        values[key] = convert(table[key], value, True)
    problem, nodes, _ = check(values)
    return problem, nodes, values


@pytest.mark.parametrize("eps", [1e-1, 1e-4, 1e-10])
def test_free_fall_one_quadratic_element_is_exact(eps):
    g, u0, v0, tf = 9.81, 10.0, 5.0, 2.0
    problem = Oscillator(1.0, 0.0, 0.0, u0, v0, [parse("-9.81", ("t",))])
    solution = solve_oscillator(problem, time_nodes(tf, 1), 2, eps)
    t, u, du = solution.nodes()
    expected = [u0, -g * tf**2 / 8 + v0 * tf / 2 + u0, -g * tf**2 / 2 + v0 * tf + u0]  # eq. 16
    assert np.allclose(t, [0.0, tf / 2, tf])
    assert np.allclose(u[:, 0], expected, rtol=0, atol=1e-12)
    s, us, dus = solution.sample(np.linspace(0, 1, 11))
    assert np.allclose(us[:, 0], -g * s**2 / 2 + v0 * s + u0, atol=1e-12, rtol=0)      # eq. 17
    assert np.allclose(dus[:, 0], -g * s + v0, atol=1e-11, rtol=0)


@pytest.mark.parametrize("scene, expected", [
    ("fig5-linear", 1.0419), ("fig5-quadratic", 1.0105), ("fig5-cubic", 1.00017)])
def test_fig5_period_ratios(scene, expected):
    """Against an independent implementation (DESIGN.md), to its last digit: the window is
    well below the elongation itself (0.042, 0.011 and 0.00017)."""
    problem, nodes, values = scene_run(scene)
    solution = solve_oscillator(problem, nodes, values["degree"], values["eps"])
    t, u, _ = solution.sample(np.linspace(0, 1, 41))
    window = 1e-5 if values["degree"] == 3 else 1e-4
    assert period_ratio(t, u[:, 0], 2 * pi) == pytest.approx(expected, abs=window)


def test_fig5_trapezoidal_period_ratio():
    problem, nodes, values = scene_run("fig5-cubic")
    t, u, v = newmark_ode(problem, values["newmark_dt"], nodes[-1])
    fine = np.linspace(0, t[-1], 20001)
    # theory: the trapezoidal rule turns w dt into 2 atan(w dt / 2) per step
    theory = (pi / 3) / (2 * np.arctan(pi / 6))
    assert period_ratio(fine, hermite(t, u, v, fine)[:, 0], 2 * pi) == pytest.approx(theory,
                                                                                       abs=1e-4)


def free_vibration_errors(degree, elements, t_end=10.0):
    """Vertex and interior-node max errors of u'' + u = 0 on an SFD grid, first element h^2/T.

    A first element that shrinks like h^2 keeps the initial-slope constraint from limiting
    the order; with a fixed ratio the first element's error dominates.
    """
    h = t_end / elements
    problem = Oscillator(1.0, 0.0, 1.0, 1.0, 0.5)
    solution = solve_oscillator(problem, time_nodes(t_end, elements + 1, dt_first=h * h / t_end),
                         degree, 1e-13)

    def exact(s):
        return np.cos(s) + 0.5 * np.sin(s)

    tv, uv = solution.vertices()
    t, u, _ = solution.nodes()
    interior = ~np.isin(t, tv)
    vertex_error = np.abs(uv[:, 0] - exact(tv)).max()
    interior_error = np.abs(u[interior, 0] - exact(t[interior])).max() if degree > 1 else None
    return vertex_error, interior_error


def rates(errors):
    errors = np.array(errors, dtype=float)
    return np.log2(errors[:-1] / errors[1:])


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_vertex_superconvergence(degree):
    elements = (20, 40, 80)
    vertex, interior = zip(*(free_vibration_errors(degree, n) for n in elements))
    assert rates(vertex)[-1] == pytest.approx(2 * degree, abs=0.3)
    if degree > 1:
        # k + 1 = 4 for k = 3; the quadratic's midpoint superconverges to 4 too (3.99)
        assert rates(interior)[-1] == pytest.approx(4.0, abs=0.3)


def test_trapezoidal_rule_is_second_order():
    problem = Oscillator(1.0, 0.0, 1.0, 1.0, 0.5)
    errors = []
    for dt in (0.1, 0.05, 0.025):
        t, u, _ = newmark_ode(problem, dt, 10.0)
        errors.append(np.abs(u[:, 0] - (np.cos(t) + 0.5 * np.sin(t))).max())
    assert rates(errors) == pytest.approx([2.0, 2.0], abs=0.1)


def max_error_against_exact(problem, nodes, degree, eps=1e-4):
    from app.problems.exact import linear_ode_solution

    solution = solve_oscillator(problem, nodes, degree, eps)
    exact = linear_ode_solution(problem.M, problem.C, problem.K, problem.u0, problem.v0,
                                problem.forces)
    t, u, _ = solution.sample(np.linspace(0, 1, 21))
    return np.abs(u - exact(t)[0]).max(), np.abs(exact(t)[0]).max()


@pytest.mark.parametrize("scene, level", [("fig6", 0.06), ("fig7", 0.05)])
def test_damped_and_forced_cases_match_exact_and_beat_trapezoidal(scene, level):
    from app.problems.exact import linear_ode_solution

    problem, nodes, values = scene_run(scene)
    error, amplitude = max_error_against_exact(problem, nodes, values["degree"])
    assert error < level * amplitude
    exact = linear_ode_solution(problem.M, problem.C, problem.K, problem.u0, problem.v0,
                                problem.forces)
    t, u, _ = newmark_ode(problem, values["newmark_dt"], nodes[-1])
    newmark_error = np.abs(u[t <= nodes[-1]] - exact(t[t <= nodes[-1]])[0]).max()
    assert error < newmark_error / 4


@pytest.mark.parametrize("scene", ["fig6", "fig7"])
def test_damped_and_forced_cases_converge(scene):
    problem, nodes, values = scene_run(scene)
    errors = []
    for refine in (1, 2, 4):
        fine = np.concatenate([np.linspace(a, b, refine + 1)[:-1]
                               for a, b in zip(nodes[:-1], nodes[1:])] + [nodes[-1:]])
        errors.append(max_error_against_exact(problem, fine, values["degree"], eps=1e-12)[0])
    # the max over all points converges at the interior nodes' order k + 1 (asymptotically:
    # the last refinement; measured 3.1 and 5.0)
    assert values["degree"] + 1 - 0.2 < rates(errors)[-1] < values["degree"] + 2.3


def test_two_dof_system_converges_with_either_penalty_weight():
    M = np.diag([1.0, 2.0])
    K = np.array([[2.0, -1.0], [-1.0, 1.0]])
    problem = Oscillator(M, 0.05 * K, K, [1.0, 0.0], [0.0, 1.0],
                         [None, parse("cos(0.5*t)", ("t",))])
    for penalty in ("identity", "mass"):
        errors = [max_error_against_exact(problem, time_nodes(8.0, n + 1, dt_first=0.1 / n),
                                          3, eps=1e-12)[0] for n in (8, 16, 32)]
        # measured 9.7e-6; rates 3.94, 4.03 (k + 1 = 4, the interior nodes')
        assert errors[-1] < 3e-5 and np.all(np.abs(rates(errors) - 4) < 0.3), (penalty, errors)


def test_penalty_solution_converges_linearly_as_eps_goes_to_zero():
    """Fig. 4: u_eps tends to the eps -> 0 solution, the gap shrinking like eps."""
    problem, nodes, values = scene_run("fig4-eps1")
    limit = solve_oscillator(problem, nodes, 2, 1e-12)
    t, u_limit, du_limit = limit.sample(np.array([0.0, 0.5, 1.0]))
    assert du_limit[0, 0] == pytest.approx(problem.v0[0], abs=1e-9)
    gaps = [np.abs(solve_oscillator(problem, nodes, 2, eps).sample(np.array([0.0, 0.5, 1.0]))[1]
                   - u_limit).max() for eps in (1e-2, 1e-3, 1e-4, 1e-5)]
    assert rates(gaps) / np.log2(10) == pytest.approx([1.0, 1.0, 1.0], abs=0.05)


def test_eps_1e14_is_harmless_with_a_direct_solver():
    problem, nodes, values = scene_run("fig5-cubic")
    a = solve_oscillator(problem, nodes, 3, 1e-8).nodes()[1]
    b = solve_oscillator(problem, nodes, 3, 1e-14).nodes()[1]
    assert np.abs(a - b).max() < 5e-9  # the O(eps) gap of eps = 1e-8: measured 4.4e-10
