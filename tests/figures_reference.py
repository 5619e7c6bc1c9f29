"""The runs and the reference computations of tests/test_reported_figures.py: the cases
(also run under mpirun by tests/scripts/reported_figures.py), the readers of their outputs,
and numpy written apart from the program: closed forms, Gauss-Legendre rules, a solution
rebuilt from its nodal values (one polynomial per element), its zeros, and the two
baselines' steps on one degree of freedom."""

import csv
import json
import math

import numpy as np

# the wave case: u = sin(pi x) cos(pi t) on [0, 1] with fixed ends, Q2 on 8 x 30 elements
# (PROBLEM as the baselines take it, WAVE with PWR's penalty)
PROBLEM = ["--length", 1, "--nx", 8, "--degree", 2, "--t-end", 1.3, "--elements", 30,
           "--dt-first", 0.02, "--u0", "sin(pi*x)", "--left", 0, "--right", 0]
WAVE = [*PROBLEM, "--eps", 1e-10]
TRUE = "sin(pi*x)*cos(pi*t)"
# zero at the vertices (x = i/8), 0.3 t at the midpoints: the node and vertex errors differ
OFFSET = "0.3*t*sin(8*pi*x)"
# the baselines' offset: P4 (their exact solution's interpolation) holds it exactly
SMOOTH_OFFSET = "2*t*x*(1 - x)"
# the runs of tests/scripts/reported_figures.py, (name, [program, arguments]) (the whole
# domain with a weak penalty and an initial velocity: v0_error is a figure, not round-off)
WEAK = ["--v0", "sin(2*pi*x)", "--eps", 1e-2, "--exact", f"{TRUE} + {OFFSET}"]
RUNS = [
    ("fig7", ["oscillator", "--scene", "fig7", "--gauss-dt", 0.5]),
    ("fig5", ["oscillator", "--scene", "fig5-quadratic", "--gauss-dt", "pi/3"]),
    ("whole", ["wave", *WAVE, *WEAK, "--assembly", "spacetime"]),  # its peak_rss_mb
    ("tensor", ["wave", *WAVE, *WEAK]),  # auto: the tensor path
    ("slabs", ["wave", *WAVE, *WEAK, "--slabs", 3]),
    ("newmark", ["wave", *PROBLEM, "--method", "newmark", "--exact",
                 f"{TRUE} + {SMOOTH_OFFSET}"]),
]
GAUSS_POINTS = 12  # per element and direction: exact for every integrand of the tests


def read_csv(path):
    with open(path) as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def read_json(path):
    return json.loads(path.read_text())


def fig7_exact(t):
    """u and u' of fig7: m = k = 1, f = -10 sin(0.2 t), u(0) = -2, u'(0) = 0.2."""
    A, W = -10.0, 0.2
    B = 0.2 - A * W / (1 - W**2)
    u = -2 * np.cos(t) + B * np.sin(t) + A / (1 - W**2) * np.sin(W * t)
    v = 2 * np.sin(t) + B * np.cos(t) + A * W / (1 - W**2) * np.cos(W * t)
    return u, v


def offset_l2(t_nodes):
    """The space-time L2 norm of OFFSET over [0, 1] x [0, T], by Gauss-Legendre per element
    of the x mesh (8 elements) and the time axis."""
    x, wx = gauss_rule(np.arange(8) / 8, np.arange(1, 9) / 8)
    t, wt = gauss_rule(t_nodes[:-1], t_nodes[1:])
    g = 0.3 * t[:, None] * np.sin(8 * np.pi * x)[None, :]
    return math.sqrt(wt @ g**2 @ wx)


def gauss_rule(a, b, n=GAUSS_POINTS):
    """Points and weights of n-point Gauss-Legendre on each interval [a_i, b_i]."""
    x, w = np.polynomial.legendre.leggauss(n)
    a, b = np.atleast_1d(a)[:, None], np.atleast_1d(b)[:, None]
    return ((a + b) / 2 + (b - a) / 2 * x).ravel(), ((b - a) / 2 * w).ravel()


def elementwise(t, u, degree):
    """The nodal values (t equispaced per element, degree + 1 nodes each, shared vertices)
    as one polynomial per element: a list of (t0, t1, coefficients in t - t0)."""
    pieces = []
    for e in range(0, len(t) - 1, degree):
        s = t[e:e + degree + 1]
        pieces.append((s[0], s[-1], np.polyfit(s - s[0], u[e:e + degree + 1], degree)))
    return pieces


def on_pieces(pieces, reference, derivative=0):
    """(t, value) at reference points in [0, 1] of every element, in element order."""
    ts, us = [], []
    for t0, t1, p in pieces:
        tau = reference * (t1 - t0)
        ts.append(t0 + tau)
        us.append(np.polyval(np.polyder(p, derivative), tau))
    return np.concatenate(ts), np.concatenate(us)


def zeros_of(pieces):
    """Every zero of a piecewise polynomial, sorted (roots inside each element)."""
    found = []
    for t0, t1, p in pieces:
        for r in np.roots(p):
            if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= t1 - t0 + 1e-12:
                found.append(t0 + r.real)
    return np.unique(np.round(found, 12))


def trapezoidal(force, u, v, dt, steps, m=1.0, k=1.0, beta=0.25, gamma=0.5, t_end=None):
    """Newmark (average acceleration) on m u'' + k u = f(t), in numpy: (t, u, v); with
    ``t_end`` the last step is shortened to end there."""
    a = (force(0.0) - k * u) / m
    ts, us, vs = [0.0], [u], [v]
    for i in range(1, steps + 1):
        t = t_end if t_end is not None and i == steps else i * dt
        h = t - ts[-1]
        up, vp = u + h * v + (0.5 - beta) * h**2 * a, v + (1 - gamma) * h * a
        a = (force(t) - k * up) / (m + beta * h**2 * k)
        u, v = up + beta * h**2 * a, vp + gamma * h * a
        ts.append(t)
        us.append(u)
        vs.append(v)
    return np.array(ts), np.array(us), np.array(vs)


def implicit_midpoint(force, u, v, dt, steps):
    """One-stage Gauss-Legendre on u' = v, v' = f(t) - u, in numpy: (t, u, v)."""
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    left, right = np.eye(2) - dt / 2 * A, np.eye(2) + dt / 2 * A
    y, ys = np.array([u, v]), [np.array([u, v])]
    for i in range(steps):
        y = np.linalg.solve(left, right @ y + dt * np.array([0.0, force((i + 0.5) * dt)]))
        ys.append(y)
    ys = np.array(ys)
    return dt * np.arange(steps + 1), ys[:, 0], ys[:, 1]


def p2_element_frequency(h):
    """The largest frequency of the P2 element pencil K x = w^2 M x on [0, h] (u_xx with
    a = 1), from its Lagrange basis integrated here."""
    x, w = gauss_rule(0.0, h, 4)
    nodes = np.array([0.0, h / 2, h])
    basis = [np.polyfit(nodes, np.eye(3)[i], 2) for i in range(3)]
    values = np.array([np.polyval(p, x) for p in basis])
    slopes = np.array([np.polyval(np.polyder(p), x) for p in basis])
    M, K = values * w @ values.T, slopes * w @ slopes.T
    return float(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real.max()))


def hermite_pieces(t, u, v):
    """The cubic Hermite interpolant of a stepped trajectory (u and u' at the steps) as
    :func:`elementwise` pieces."""
    pieces = []
    for i in range(len(t) - 1):
        h = t[i + 1] - t[i]
        p = np.linalg.solve([[0, 0, 0, 1], [0, 0, 1, 0], [h**3, h**2, h, 1],
                             [3 * h**2, 2 * h, 1, 0]], [u[i], v[i], u[i + 1], v[i + 1]])
        pieces.append((t[i], t[i + 1], p))
    return pieces


def run_case(out, name, program, *argv, read=True):
    """Run one of RUNS in this process (``program`` "oscillator" or "wave"): writes
    out/NAME.json and out/NAME.csv; returns (report, CSV rows) when it is to ``read``."""
    from app.oscillator import main as oscillator
    from app.wave import main as wave

    run, table = (oscillator, "--csv") if program == "oscillator" else (wave, "--final-csv")
    assert run([*map(str, argv), "--json", str(out / f"{name}.json"), table,
                str(out / f"{name}.csv"), "--quiet", "--overwrite"]) == 0
    if read:
        return read_json(out / f"{name}.json"), read_csv(out / f"{name}.csv")[1]


def wave_run(tmp_path, name, *args):
    """Run the wave program in this process; (report, CSV header, rows)."""
    from app.wave import main as wave

    out_json, out_csv = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
    assert wave([*map(str, args), "--json", str(out_json), "--final-csv", str(out_csv),
                 "--quiet", "--overwrite"]) == 0
    return (read_json(out_json), *read_csv(out_csv))
