"""Every reported figure against a value computed here (issue 18, item 1).

Each CSV column and each JSON key that is no timing is compared with numpy: the closed-form
solutions at the points the report says it measures, the discrete solution rebuilt from the
CSV's nodes (Lagrange polynomials per element, written here), Gauss-Legendre quadrature of
the L2 errors, and the baselines stepped again in numpy. The wave runs take an "exact"
solution that is the true one plus a known offset g, so that their error figures are g's
(an O(1) figure with its maximum off the vertices), off by no more than the discretization
error (the same run against the true solution). Two ranks must report the serial figures,
and the peak memory the reduction it claims.
"""

import math
from importlib.metadata import version

import numpy as np
import pytest

from app.oscillator import main as oscillator
from meshes.grading import time_nodes
from tests.conftest import assert_same_figures, run_module
from tests.figures_reference import (
    OFFSET,
    PROBLEM,
    RUNS,
    SMOOTH_OFFSET,
    TRUE,
    WAVE,
    elementwise,
    fig7_exact,
    hermite_pieces,
    implicit_midpoint,
    offset_l2,
    on_pieces,
    p2_element_frequency,
    read_csv,
    read_json,
    run_case,
    trapezoidal,
    wave_run,
    zeros_of,
)

# the installed package's own version (its metadata), not what app.common.compat read
DOLFINX_RELEASE = version("fenics-dolfinx")

# ---------------------------------------------------------------------------- oscillator

@pytest.fixture(scope="module")
def fig7(tmp_path_factory):
    """fig7 (cubic, 32 elements: 0.3, 2.7, then 3) with the trapezoidal rule (dt = 0.5) and
    the midpoint rule (one-stage Gauss, dt = 0.5): (report, CSV rows, the node times, the
    rebuilt solution's slopes at each element's 4 nodes)."""
    tmp = tmp_path_factory.mktemp("fig7")
    out_csv, out_json = tmp / "u.csv", tmp / "u.json"
    assert oscillator(["--scene", "fig7", "--gauss-dt", 0.5, "--gauss-stages", 1,
                       "--csv", out_csv, "--json", out_json, "--quiet"]) == 0
    header, data = read_csv(out_csv)
    assert header == ["t", "u", "v", "exact"]
    vertices = np.concatenate([[0.0, 0.3], 3.0 * np.arange(1, 32)])
    nodes = np.concatenate([np.linspace(a, b, 4)[:-1] for a, b in
                            zip(vertices[:-1], vertices[1:])] + [[93.0]])
    slopes = on_pieces(elementwise(data[:, 0], data[:, 1], 3), np.linspace(0, 1, 4), 1)[1]
    return read_json(out_json), data, nodes, slopes.reshape(-1, 4)


def test_oscillator_csv_columns(fig7):
    """t: the nodes of the scene's axis; exact: the closed form; u near it; v the slope of
    the solution rebuilt from u, the mean of both sides at a vertex."""
    _, data, nodes, slopes = fig7
    t, u, v = data[:, 0], data[:, 1], data[:, 2]
    assert np.allclose(t, nodes, rtol=0, atol=1e-12)
    exact_u, exact_v = fig7_exact(nodes)
    assert np.allclose(data[:, 3], exact_u, rtol=0, atol=1e-10)
    # the discretization error (measured 0.55 in u, 0.77 in v, against sizes 12 and 4.9:
    # fig7's elements are long); the columns' own checks are those below
    assert np.abs(u - exact_u).max() < 0.8 and np.abs(v - exact_v).max() < 1.1
    slope = np.empty(len(t))
    slope[::3] = np.concatenate([[slopes[0, 0]], (slopes[:-1, 3] + slopes[1:, 0]) / 2,
                                 [slopes[-1, 3]]])
    slope[1::3], slope[2::3] = slopes[:, 1], slopes[:, 2]
    assert np.allclose(v, slope, rtol=0, atol=1e-7 * np.abs(v).max())


def test_oscillator_errors_and_end_state(fig7):
    """The errors over every node, the vertices (every third row) and 41 points an element
    of the rebuilt solution; u, u' at T and their exact values; u'(0) - v0; the header."""
    report, data, nodes, slopes = fig7
    t, u = data[:, 0], data[:, 1]
    exact_u = fig7_exact(nodes)[0]
    assert report["max_node_error"] == pytest.approx(np.abs(u - exact_u).max(), rel=1e-9)
    assert report["max_vertex_error"] == pytest.approx(np.abs(u - exact_u)[::3].max(),
                                                       rel=1e-9)
    t_fine, u_fine = on_pieces(elementwise(t, u, 3), np.linspace(0, 1, 41))
    assert report["max_error"] == pytest.approx(np.abs(u_fine - fig7_exact(t_fine)[0]).max(),
                                                rel=1e-6)
    assert report["u_end"] == pytest.approx(u[-1], rel=1e-12)
    assert report["v_end"] == pytest.approx(slopes[-1, 3], rel=1e-7)
    end_u, end_v = fig7_exact(np.array([93.0]))
    assert report["u_end_exact"] == pytest.approx(end_u[0], rel=1e-10)
    assert report["v_end_exact"] == pytest.approx(end_v[0], rel=1e-10)
    # u'(0) of the first element against v0 = 0.2 (eps = 1e-4: off by about 1e-4 |v|)
    assert report["v0_error"] == pytest.approx(abs(slopes[0, 0] - 0.2), rel=1e-5, abs=1e-12)
    assert {key: report[key] for key in ("problem", "scene", "dofs", "ranks", "degree", "eps",
                                         "penalty", "elements", "t_end", "stabilization")} \
        == {"problem": "oscillator", "scene": "fig7", "dofs": len(nodes), "ranks": 1,
            "degree": 3, "eps": 1e-4, "penalty": "identity", "elements": 32, "t_end": 93.0,
            "stabilization": "none"}
    assert report["dt_first"] == pytest.approx(0.3, rel=1e-12)
    # w = 1, elements of 3 at most, the limit of degree 3: 3.1425 (docs/method.md, Stability)
    assert report["stability_ratio"] == pytest.approx(3 / 3.1425, rel=2e-5)
    assert report["dolfinx"] == DOLFINX_RELEASE


def test_oscillator_baseline_blocks(fig7):
    """The trapezoidal and the midpoint rule stepped here: last state, steps, the error at
    the steps against the closed form."""
    report = fig7[0]
    force = lambda s: -10.0 * math.sin(0.2 * s)  # noqa: E731
    for name, stepper, extra in (("newmark", trapezoidal, {"beta": 0.25, "gamma": 0.5}),
                                 ("gauss", implicit_midpoint, {"stages": 1})):
        ts, us, vs = stepper(force, -2.0, 0.2, 0.5, 186)
        u_end, v_end = fig7_exact(93.0)
        assert report[name] == {"dt": 0.5, **extra, "steps": 186, "last_step": 0.5,
                                "t_last": 93.0,
                                "u_last": pytest.approx(us[-1], rel=1e-9),
                                "v_last": pytest.approx(vs[-1], rel=1e-9),
                                "max_step_error": pytest.approx(
                                    np.abs(us - fig7_exact(ts)[0]).max(), rel=1e-9),
                                "error_u_last": pytest.approx(abs(us[-1] - u_end), rel=1e-7),
                                "error_v_last": pytest.approx(abs(vs[-1] - v_end), rel=1e-7)
                                }, name


def test_system_columns_and_vector_figures(tmp_path):
    """Two DOFs (M = diag(1, 2), K = [[2, -1], [-1, 2]]): the CSV's u0, u1, v0, v1, exact0,
    exact1 columns, in that order, and the vector figures against the modal solution."""
    system = tmp_path / "two.toml"
    system.write_text("m = [[1.0, 0.0], [0.0, 2.0]]\nk = [[2.0, -1.0], [-1.0, 2.0]]\n"
                      "u0 = [1.0, 0.0]\nv0 = [0.0, 0.5]\n")
    out_csv, out_json = tmp_path / "s.csv", tmp_path / "s.json"
    assert oscillator(["--system", system, "--degree", 2, "--t-end", 6, "--elements", 24,
                       "--csv", out_csv, "--json", out_json, "--quiet"]) == 0
    header, data = read_csv(out_csv)
    report = read_json(out_json)
    assert header == ["t", "u0", "u1", "v0", "v1", "exact0", "exact1"]
    t = data[:, 0]
    assert np.allclose(t, np.linspace(0, 6, 49), rtol=0, atol=1e-12)
    # modes of K x = w^2 M x, M-normalized: u(t) = X (cos(w t) X^T M u0 + sin(w t)/w X^T M v0)
    M, K = np.diag([1.0, 2.0]), np.array([[2.0, -1.0], [-1.0, 2.0]])
    L = np.linalg.cholesky(M)
    w2, Y = np.linalg.eigh(np.linalg.solve(L, np.linalg.solve(L, K).T))
    X, w = np.linalg.solve(L.T, Y), np.sqrt(w2)
    a, b = X.T @ M @ [1.0, 0.0], X.T @ M @ [0.0, 0.5] / w

    def exact(s):
        s = np.atleast_1d(s)[:, None]
        return ((np.cos(w * s) * a + np.sin(w * s) * b) @ X.T,
                ((-w * np.sin(w * s) * a + w * np.cos(w * s) * b) @ X.T))
    exact_u, exact_v = exact(t)
    assert np.allclose(data[:, 5:7], exact_u, rtol=0, atol=1e-10)
    # discretization errors (measured 6e-3 in u, 1.1e-2 in v) against sizes ~1
    assert np.abs(data[:, 1:3] - exact_u).max() < 0.015
    assert np.abs(data[:, 3:5] - exact_v).max() < 0.03
    for i in range(2):  # v_i is u_i's slope (mid-element nodes: no vertex average)
        pieces = elementwise(t, data[:, 1 + i], 2)
        assert np.allclose(on_pieces(pieces, np.array([0.5]), 1)[1], data[1::2, 3 + i],
                           rtol=0, atol=1e-8)
    end_u, end_v = exact(6.0)
    assert report["u_end"] == pytest.approx(list(data[-1, 1:3]), rel=1e-12)
    assert report["u_end_exact"] == pytest.approx(list(end_u[0]), rel=1e-10)
    assert report["v_end_exact"] == pytest.approx(list(end_v[0]), rel=1e-10)
    pieces = [elementwise(t, data[:, 1 + i], 2)[-1] for i in range(2)]
    assert report["v_end"] == pytest.approx([np.polyval(np.polyder(p), t1 - t0)
                                             for t0, t1, p in pieces], rel=1e-7)
    assert report["max_node_error"] == pytest.approx(np.abs(data[:, 1:3] - exact_u).max(),
                                                     rel=1e-9)
    assert report["max_vertex_error"] == pytest.approx(
        np.abs(data[::2, 1:3] - exact_u[::2]).max(), rel=1e-9)
    assert report["dofs"] == 2 * len(t) and "period_ratio" not in report


def test_period_ratios_of_pwr_and_the_trapezoidal_rule(tmp_path):
    """fig5-quadratic (m = k = 1, u(0) = 1) with the trapezoidal and the midpoint rule (dt =
    pi/3): twice the mean spacing of the zeros over 2 pi, the zeros found here as roots of
    the element polynomials of the rebuilt PWR solution and of the cubic Hermite
    interpolant of the trapezoidal rule stepped here."""
    out_csv, out_json = tmp_path / "p.csv", tmp_path / "p.json"
    assert oscillator(["--scene", "fig5-quadratic", "--gauss-dt", "pi/3", "--gauss-stages", 1,
                       "--csv", out_csv, "--json", out_json, "--quiet"]) == 0
    _, data = read_csv(out_csv)
    report = read_json(out_json)
    zeros = zeros_of(elementwise(data[:, 0], data[:, 1], 2))
    assert len(zeros) > 10
    # the program's zeros interpolate linearly between 41 samples an element: measured
    # 3e-7 off; a crossing of one sign only doubles the ratio, no interpolation is 5e-4 off
    assert report["period_ratio"] == pytest.approx(2 * np.diff(zeros).mean() / (2 * np.pi),
                                                   abs=5e-6)
    dt = math.pi / 3
    ts, us, vs = trapezoidal(lambda s: 0.0, 1.0, 0.0, dt, report["newmark"]["steps"],
                             t_end=report["t_end"])  # the last step ends at T
    zeros = zeros_of(hermite_pieces(ts, us, vs))
    # the trapezoidal rule's period is dt w / (2 arctan(dt w / 2)) = 1.0856 of the exact one
    expected = 2 * np.diff(zeros).mean() / (2 * np.pi)
    assert expected == pytest.approx(dt / (2 * math.atan(dt / 2)), abs=5e-3)
    # measured 9e-7 off (linear between 40 samples a step); linear between the steps
    # themselves is 1e-3 off
    assert report["newmark"]["period_ratio"] == pytest.approx(expected, abs=1e-5)
    # the midpoint rule's step is the trapezoidal rule's on a linear free system
    assert report["gauss"]["period_ratio"] == pytest.approx(expected, abs=1e-5)
    assert report["newmark"]["u_last"] == pytest.approx(us[-1], rel=1e-9, abs=1e-12)


# ---------------------------------------------------------------------------- the wave

@pytest.fixture(scope="module")
def wave_runs(tmp_path_factory):
    """The wave case against the true solution, against the true one plus OFFSET (whole
    domain and 3 slabs, both space-time), and refined by 2 in x and t (these two by auto:
    the tensor path), and against the reflections' numpy solution (here the same true one)
    on both paths."""
    tmp = tmp_path_factory.mktemp("wave")
    return {"true": wave_run(tmp, "true", *WAVE, "--exact", TRUE),
            **{f"reflections-{path}": wave_run(tmp, f"reflections-{path}", *WAVE, "--exact",
                                               "reflections", "--assembly", path)
               for path in ("tensor", "spacetime")},
            "whole": wave_run(tmp, "whole", *WAVE, "--exact", f"{TRUE} + {OFFSET}",
                              "--assembly", "spacetime"),
            "slabs": wave_run(tmp, "slabs", *WAVE, "--exact", f"{TRUE} + {OFFSET}",
                              "--slabs", 3),
            "fine": wave_run(tmp, "fine", *WAVE, "--exact", TRUE, "--nx", 16,
                             "--elements", 60, "--dt-first", 0.01)}


def test_wave_final_csv_columns(wave_runs):
    """x, u, v at T: the node positions, u and u_t of the true solution (discretization
    errors measured 4.9e-5 and 4.6e-3, against sizes 0.8 and 2.6)."""
    _, header, rows = wave_runs["whole"]
    assert header == ["x", "u", "v"]
    x = np.linspace(0, 1, 17)
    # nodes <= 1 by dolfinx and by numpy: a few roundings (ulp 2.2e-16); the effect is h = 1/16
    assert np.allclose(rows[:, 0], x, rtol=0, atol=1e-14)
    assert np.abs(rows[:, 1] - np.sin(np.pi * x) * np.cos(1.3 * np.pi)).max() < 1e-4
    assert np.abs(rows[:, 2] + np.pi * np.sin(np.pi * x) * np.sin(1.3 * np.pi)).max() < 1e-2


def test_wave_errors_are_taken_where_they_say(wave_runs):
    """max |u_h - u| at T over every node and over the vertices, from the CSV's u (checked
    above against the true solution): the offset puts 0.3 T on the midpoints, 0 on the
    vertices. The space-time L2 error is the offset's norm, off by the cross term with the
    discretization error; the true solution's L2 error converges at order 3."""
    report, _, rows = wave_runs["whole"]
    x = rows[:, 0]
    error = np.abs(rows[:, 1] - np.sin(np.pi * x) * np.cos(1.3 * np.pi)
                   - 0.3 * 1.3 * np.sin(8 * np.pi * x))
    assert report["max_error_final"] == pytest.approx(error.max(), rel=1e-9)
    assert report["max_error_final"] == pytest.approx(0.39, abs=1e-4)
    assert report["max_error_final_vertices"] == pytest.approx(error[::2].max(), rel=1e-6)
    assert report["max_error_final_vertices"] < 1e-4
    nodes = time_nodes(1.3, 30, 0.02, None, None)
    norm = offset_l2(nodes)
    assert norm == pytest.approx(math.sqrt(0.09 * 1.3**3 / 6), rel=1e-12)
    true = wave_runs["true"][0]["l2_error"]
    # measured 2.7e-6 off sqrt(|g|^2 + |e|^2) (|e| = 2.1e-4): a lower quadrature or a
    # missing root is 1e-4 to 0.15 off
    assert report["l2_error"] == pytest.approx(math.sqrt(norm**2 + true**2), abs=1.5e-5)
    rate = math.log2(true / wave_runs["fine"][0]["l2_error"])
    assert abs(rate - 3) < 0.2, rate


def test_numpy_exact_solution_gives_the_expressions_errors(wave_runs):
    """d'Alembert's reflections of sin(pi x) between fixed ends are the true solution: its
    errors, interpolated two degrees higher at each quadrature time, are the UFL
    expression's (measured 1.6e-4 apart relative, the interpolation's; the tensor path's
    exact solution at one time for all of an element's gives 0.04, at nodes out of order
    0.12, against 2.1e-4)."""
    true = wave_runs["true"][0]
    for path in ("tensor", "spacetime"):
        report = wave_runs[f"reflections-{path}"][0]
        assert report["assembly"] == path
        assert report["l2_error"] == pytest.approx(true["l2_error"], rel=1e-3), path
        assert report["max_error_final"] == pytest.approx(true["max_error_final"], rel=1e-9)


def test_wave_report_keys(wave_runs):
    """The header keys of the whole-domain and the slab report: the options and sizes."""
    for name in ("whole", "slabs"):
        report = wave_runs[name][0]
        assert {key: report[key] for key in ("problem", "method", "scene", "ranks", "degree",
                                             "nx", "length", "elements", "t_end", "alpha",
                                             "eps", "stabilization")} == \
            {"problem": "wave", "method": "pwr", "scene": None, "ranks": 1, "degree": 2,
             "nx": 8, "length": 1.0, "elements": 30, "t_end": 1.3, "alpha": 1.0,
             "eps": 1e-10, "stabilization": "none"}, name
        assert report["dofs"] == 17 * 61 and report["dt_first"] == pytest.approx(0.02)
        # the element bound of P2 (sqrt(60) / h) and the limit of degree 2, sqrt(10)
        # (docs/method.md, Stability), at the longest time element
        longest = np.diff(time_nodes(1.3, 30, 0.02, None, None)).max()
        assert report["w_max"] == pytest.approx(p2_element_frequency(0.125), rel=1e-10)
        assert report["stability_ratio"] == pytest.approx(
            report["w_max"] * longest / math.sqrt(10), rel=1e-10)
        assert report["dolfinx"] == DOLFINX_RELEASE
    whole, slabs = wave_runs["whole"][0], wave_runs["slabs"][0]
    assert len(whole["peak_rss_mb"]) == 1 and whole["v0_error"] < 1e-9
    # 3 slabs of 10 elements: 17 x 21 DOFs, the first slab a shape, the others another
    assert {key: slabs[key] for key in ("slabs", "slab_dofs", "handoff", "slab_shapes",
                                        "slabs_on_level_map")} == \
        {"slabs": 3, "slab_dofs": 17 * 21, "handoff": "weak", "slab_shapes": 2,
         "slabs_on_level_map": 0}


@pytest.mark.parametrize("assembly", ["spacetime", "tensor"])
def test_wave_initial_velocity_error(assembly, tmp_path):
    """v0_error, max |u_h,t(x, 0) - v0(x)|, with v0 = sin(2 pi x) and a weak penalty (eps =
    1e-2: measured 2.5e-3): the slope at t = 0 of the parabola through the first element's
    three time levels at each node, from the field of every level (the plot's), on both
    PWR paths (each computes the figure its own way)."""
    from app.wave import execute

    values, result = execute([*map(str, WAVE), "--eps", 1e-2, "--v0", "sin(2*pi*x)",
                              "--assembly", assembly, "--plot", str(tmp_path / "u.png"),
                              "--quiet"])
    result.files.discard()
    t, field = result.plot_field
    assert np.allclose(t[:3], [0.0, 0.01, 0.02], rtol=0, atol=1e-14)  # levels: a few roundings
    slope = np.polyfit(t[:3], field[:3], 2)[1]
    error = np.abs(slope - np.sin(2 * np.pi * result.x_levels)).max()
    assert error > 1e-3 and result.report["v0_error"] == pytest.approx(error, rel=1e-8)


def test_slabs_report_the_whole_domain_figures(wave_runs):
    """The weak hand-off reproduces the whole-domain solution: the same CSV and the same
    error figures (the slabs' L2 error is the root of the sum of their squares)."""
    whole, _, rows = wave_runs["whole"]
    slabs, _, sliced = wave_runs["slabs"]
    assert np.abs(rows - sliced).max() < 1e-9 * np.abs(rows).max()
    for key in ("max_error_final", "max_error_final_vertices", "l2_error"):
        assert slabs[key] == pytest.approx(whole[key], rel=1e-7), key


@pytest.mark.parametrize("method", ["newmark", "gauss"])
def test_baseline_columns_and_l2_error(method, tmp_path):
    """P2 in x, the trapezoidal rule or 2-stage Gauss through the 31 vertices of the time
    axis, against the true solution plus SMOOTH_OFFSET: x, u, v at T, and the L2 error as
    the trapezoidal rule in t of the spatial L2 errors at the steps (|g(t)|^2 = 2 t^2 / 15
    here) with the discretization error as bound."""
    true = wave_run(tmp_path, "t", *PROBLEM, "--method", method, "--exact", TRUE)[0]
    report, header, rows = wave_run(tmp_path, "g", *PROBLEM, "--method", method, "--exact",
                                    f"{TRUE} + {SMOOTH_OFFSET}")
    assert header == ["x", "u", "v"]
    x = np.linspace(0, 1, 17)
    assert np.allclose(rows[:, 0], x, rtol=0, atol=1e-14)
    exact = np.sin(np.pi * x) * np.cos(1.3 * np.pi)
    # measured: Newmark 5.2e-3 in u, 1.2e-2 in v; Gauss 5.7e-5, 2.1e-4
    limits = {"newmark": (1e-2, 3e-2), "gauss": (1.5e-4, 6e-4)}[method]
    assert np.abs(rows[:, 1] - exact).max() < limits[0]
    assert np.abs(rows[:, 2] + np.pi * np.sin(np.pi * x) * np.sin(1.3 * np.pi)).max() \
        < limits[1]
    error = np.abs(rows[:, 1] - exact - 2 * 1.3 * x * (1 - x))
    assert report["max_error_final"] == pytest.approx(error.max(), rel=1e-9)
    assert report["max_error_final_vertices"] == pytest.approx(error[::2].max(), rel=1e-9)
    t = time_nodes(1.3, 30, 0.02, None, None)
    squares = 2 * t**2 / 15
    norm = math.sqrt(np.sum(np.diff(t) * (squares[1:] + squares[:-1]) / 2))
    # measured 4.3e-6 (Newmark) and 1.0e-5 (Gauss) off sqrt(|g|^2 + |e|^2); a rectangle
    # rule in t is 7.9e-3 off, a missing root 0.2
    assert report["l2_error"] == pytest.approx(math.sqrt(norm**2 + true["l2_error"]**2),
                                               abs=3e-5)
    assert report["dofs"] == 17 and report["steps"] == 30 and report["method"] == method
    extra = {"gauss": {"stages": 2}, "newmark": {"beta": 0.25, "gamma": 0.5}}[method]
    assert {key: report.get(key) for key in ("stages", "beta", "gamma")} == \
        {"stages": None, "beta": None, "gamma": None, **extra}
    assert report["dolfinx"] == DOLFINX_RELEASE


def test_two_dimensional_columns_and_vertex_errors(tmp_path):
    """Q2 on a 4 x 2 rectangle [0, 1] x [0, 0.5], fixed sides, the (1, 2) mode: x, y (sorted
    by y, then x), u, v at T; errors against the mode plus 0.3 t (sin^2(4 pi x) +
    sin^2(4 pi y)), zero at the vertices only (0.3 T where one coordinate is a midpoint)."""
    mode = "sin(pi*x)*sin(2*pi*y)*cos(sqrt(5)*pi*t)"
    offset = "0.3*t*(sin(4*pi*x)**2 + sin(4*pi*y)**2)"
    report, header, rows = wave_run(
        tmp_path, "r", "--length", 1, "--height", 0.5, "--nx", 4, "--ny", 2, "--degree", 2,
        "--t-end", 0.6, "--elements", 12, "--dt-first", 0.01, "--u0", "sin(pi*x)*sin(2*pi*y)",
        *[a for side in ("left", "right", "bottom", "top") for a in (f"--{side}", 0)],
        "--eps", 1e-10, "--exact", f"{mode} + {offset}")
    assert header == ["x", "y", "u", "v"]
    y, x = np.meshgrid(np.linspace(0, 0.5, 5), np.linspace(0, 1, 9), indexing="ij")
    x, y = x.ravel(), y.ravel()
    assert np.allclose(rows[:, :2], np.column_stack([x, y]), rtol=0, atol=1e-14)
    w = math.sqrt(5) * math.pi
    shape = np.sin(np.pi * x) * np.sin(2 * np.pi * y)
    # discretization errors measured 1.1e-2 (u) and 0.13 (v), against 0.67 and 0.86
    assert np.abs(rows[:, 2] - shape * math.cos(0.6 * w)).max() < 0.02
    assert np.abs(rows[:, 3] + w * shape * math.sin(0.6 * w)).max() < 0.25
    error = np.abs(rows[:, 2] - shape * math.cos(0.6 * w)
                   - 0.18 * (np.sin(4 * np.pi * x)**2 + np.sin(4 * np.pi * y)**2))
    vertex = (np.arange(9)[None, :] % 2 == 0) & (np.arange(5)[:, None] % 2 == 0)
    assert report["max_error_final"] == pytest.approx(error.max(), rel=1e-9)
    assert report["max_error_final_vertices"] == pytest.approx(error[vertex.ravel()].max(),
                                                               rel=1e-9)
    assert report["max_error_final_vertices"] < 0.02 < 0.15 < report["max_error_final"]
    assert report["ny"] == 2 and report["height"] == 0.5 and report["dofs"] == 45 * 25


# ---------------------------------------------------------------------------- two ranks

@pytest.mark.mpi
def test_two_ranks_report_the_serial_figures(tmp_path):
    """One mpirun -n 2 of tests/scripts/reported_figures.py (fig7 and fig5-quadratic with
    both baselines, the wave case whole and in slabs, its Newmark run): every figure and
    every CSV as in serial; the peak memory of a whole-domain run is each rank's (its own
    figure between the rank's peak before and after the run), that of a slab run the
    largest rank's (between the largest peak before and after)."""
    result = run_module("tests.scripts.reported_figures", tmp_path, ranks=2)
    assert result.returncode == 0, result.stderr
    peaks = read_json(tmp_path / "peaks.json")
    (tmp_path / "serial").mkdir()
    serial = {name: run_case(tmp_path / "serial", name, *argv) for name, argv in RUNS}
    for name, _ in RUNS:
        report, rows = read_json(tmp_path / f"{name}.json"), read_csv(tmp_path /
                                                                      f"{name}.csv")[1]
        assert report["ranks"] == 2
        assert_same_figures(serial[name][0], report, name)
        assert rows.shape == serial[name][1].shape, name
        assert np.abs(rows - serial[name][1]).max() < 1e-8 * np.abs(rows).max(), name
    before, after = np.array(peaks["whole"]["before"]), np.array(peaks["whole"]["after"])
    figure = np.array(read_json(tmp_path / "whole.json")["peak_rss_mb"])
    assert len(figure) == 2 and np.all(before - 0.1 <= figure) and np.all(figure <= after + 0.1)
    before, after = peaks["slabs"]["before"], peaks["slabs"]["after"]
    slabs = read_json(tmp_path / "slabs.json")
    for key in ("peak_rss_mb_slab2", "peak_rss_mb_end"):
        assert max(before) - 0.1 <= slabs[key] <= max(after) + 0.1, (key, before, after)
