"""The exact-solution engine against the paper's closed forms (eqs. 14, 19, 21, 23)."""

import numpy as np
import pytest

from app.inputs.expressions import parse
from app.problems.exact import expm, free_vibration_period, linear_ode_solution

t = np.linspace(0.0, 40.0, 161)


def force(text):
    return parse(text, ("t",))


def test_expm_of_a_rotation_generator_is_the_rotation():
    w = 1.7
    A = np.array([[0.0, -w], [w, 0.0]])
    for s in (0.1, 3.0, 60.0):
        R = expm((A * s)[None])[0]
        expected = np.array([[np.cos(w * s), -np.sin(w * s)], [np.sin(w * s), np.cos(w * s)]])
        # expm by scaling and squaring of ||A s|| <= 102: ~ ||A s|| x 7 squarings x EPS =
        # 1.6e-13, numpy's cos, sin 4 ulp (measured 4e-15); a wrong angle is O(1)
        assert np.allclose(R, expected, atol=1e-12, rtol=0)


def test_expm_of_a_nilpotent_matrix_is_its_finite_series():
    N = np.diag([1.0, 2.0, 3.0], k=1)
    expected = np.eye(4) + N + N @ N / 2 + N @ N @ N / 6
    # entries <= 3, no transcendental function: ~15 roundings of them (1e-14); a term of the
    # series dropped is >= 1
    assert np.allclose(expm(N[None])[0], expected, atol=1e-14, rtol=0)


def test_free_fall_eq14():
    g, u0, v0 = 9.81, 10.0, 5.0
    u, v = linear_ode_solution(1.0, 0.0, 0.0, u0, v0, [force("-9.81")])(t)
    # polynomials up to 7850 at t = 40: 1e-10 is 60 EPS of that, rtol 1e-13 450 EPS
    assert np.allclose(u[:, 0], -0.5 * g * t**2 + v0 * t + u0, rtol=1e-13, atol=1e-10)
    assert np.allclose(v[:, 0], -g * t + v0, rtol=1e-13, atol=1e-10)


def test_free_oscillation_eq19():
    m, k, u0, v0 = 2.0, 3.0, 0.7, -0.4
    w = np.sqrt(k / m)
    u, _ = linear_ode_solution(m, 0.0, k, u0, v0, [None])(t)
    # phases up to w t = 49: expm's ~ 49 x 7 x EPS = 8e-14 and numpy's 4 ulp (measured 6e-15)
    assert np.allclose(u[:, 0], u0 * np.cos(w * t) + v0 / w * np.sin(w * t), atol=1e-12, rtol=0)


def test_damped_oscillation_eq21():
    m, c, k, v0 = 1.0, 0.3, 1.0, 1.0
    wn = np.sqrt(k / m)
    zeta = c / (2 * m * wn)
    wd = wn * np.sqrt(1 - zeta**2)
    u, _ = linear_ode_solution(m, c, k, 0.0, v0, [None])(t)
    # |u| <= 1 decaying: expm's ~ ||A t|| x EPS x e^(-zeta t) plus numpy's exp, sin (4 ulp):
    # measured 5e-16; 1e-13 is far under a wrong zeta (O(1e-2))
    assert np.allclose(u[:, 0], v0 / wd * np.exp(-zeta * wn * t) * np.sin(wd * t), rtol=0,
                       atol=1e-13)


def test_forced_vibration_eq23():
    m, k, u0, v0, A, W = 1.0, 1.0, -2.0, 0.2, -10.0, 0.2
    u, _ = linear_ode_solution(m, 0.0, k, u0, v0, [force("-10*sin(0.2*t)")])(t)
    wn = np.sqrt(k / m)
    expected = (u0 * np.cos(wn * t) + np.sqrt(m / k) * (v0 - A * W / (k - m * W**2))
                * np.sin(wn * t) + A / (k - m * W**2) * np.sin(W * t))
    assert np.allclose(u[:, 0], expected, atol=1e-11, rtol=0)


def test_resonance_grows_linearly():
    u, _ = linear_ode_solution(1.0, 0.0, 1.0, 0.0, 0.0, [force("sin(t)")])(t)
    assert np.allclose(u[:, 0], (np.sin(t) - t * np.cos(t)) / 2, atol=1e-11, rtol=0)


def test_two_dof_system_satisfies_its_equations():
    M = np.diag([1.0, 2.0])
    K = np.array([[2.0, -1.0], [-1.0, 1.0]])
    C = 0.05 * K
    forces = [None, force("cos(0.5*t)")]
    solution = linear_ode_solution(M, C, K, [1.0, 0.0], [0.0, 1.0], forces)
    s = np.linspace(0.0, 10.0, 41)
    h = 1e-4
    u, v = solution(s)
    _, v_plus = solution(s + h)
    _, v_minus = solution(s - h)
    a = (v_plus - v_minus) / (2 * h)
    residual = a @ M.T + v @ C.T + u @ K.T - np.stack([0 * s, np.cos(0.5 * s)], axis=1)
    assert np.abs(residual).max() < 1e-7
    assert np.allclose(u[0], [1.0, 0.0]) and np.allclose(v[0], [0.0, 1.0])


def test_no_exact_solution_for_other_forces():
    assert linear_ode_solution(1.0, 0.0, 1.0, 0.0, 0.0, [force("sqrt(1 + t)")]) is None


def test_period_only_for_undamped_free_single_dof():
    assert free_vibration_period(4.0, 0.0, 1.0, [None]) == pytest.approx(4 * np.pi)
    assert free_vibration_period(1.0, 0.1, 1.0, [None]) is None
    assert free_vibration_period(1.0, 0.0, 1.0, [force("sin(t)")]) is None


def test_the_generator_is_built_up_to_its_cap_and_refused_beyond():
    """sin(t)**5 has a generator of 32 rows (the cap): built, it reproduces the force;
    sin(t)**3*cos(t)**3 (64 rows) is refused before anything of that size is made."""
    from app.inputs.expression_tree import MAX_GENERATOR, GeneratorTooLarge

    S, c, w0 = force("sin(t)**5").exponential_polynomial("t")
    assert len(w0) == MAX_GENERATOR == 32
    t = np.linspace(0.0, 3.0, 7)
    values = np.array([c @ expm((S * s)[None])[0] @ w0 for s in t])
    # a 32-row generator's expm at ||S t|| <= 15 and numpy's sin (4 ulp): measured 3.5e-16
    assert np.allclose(values, np.sin(t) ** 5, rtol=0, atol=1e-13)
    with pytest.raises(GeneratorTooLarge, match="64 dimensions"):
        linear_ode_solution(1.0, 0.0, 1.0, 0.0, 0.0, [force("sin(t)**3*cos(t)**3")])
