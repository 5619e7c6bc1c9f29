"""The tensor benchmark's own figures (bench/tensor_search.py, bench/tensor_precision.py,
bench/one_run.py, bench/scaling.py, bench/exact_modes.py), on synthetic tables and hand
computations; no timing is asserted."""

import sys

import numpy as np
import pytest

from bench.exact_modes import box_mode, pulse_series, sine_coefficients
from bench.one_run import phases
from bench.scaling import _dofs, case_args, watched
from bench.tensor_precision import best_pwr_ratio, goal_rows
from bench.tensor_search import best_configs, paired_ratio


def _row(method, seconds, error, name=None):
    return {"scenario": "s", "method": method, "work_s": str(seconds),
            "error_final": str(error), "name": name or f"{method} {seconds}"}


def test_best_configs_picks_the_cheapest_run_reaching_each_target():
    rows = [_row("gauss", 1.0, 5e-5), _row("gauss", 0.5, 2e-4), _row("gauss", 3.0, 5e-7),
            _row("gauss", 2.0, 1e-5), _row("newmark", 0.1, 2e-4)]
    best = best_configs(rows, targets=(1e-4, 1e-5, 1e-6), methods=("gauss", "newmark"))
    assert best[("s", 1e-4, "gauss")]["name"] == "gauss 1.0"  # not 0.5 (2e-4 > 1e-4)
    assert best[("s", 1e-5, "gauss")]["name"] == "gauss 2.0"  # error equal to the target
    assert best[("s", 1e-6, "gauss")]["name"] == "gauss 3.0"
    assert ("s", 1e-4, "newmark") not in best  # never reaches 1e-4


def test_phases_split_the_set_up_out_of_the_steps():
    timings = {"mesh": 0.1, "compile": 0.2, "assemble": 0.5, "solve": 1.2,
               "postprocess": 0.05}  # the steps take 1.0 of the loop's 1.2 s
    log = {"setup": [0.15, 0.3, 0.05], "steps": [(0.5, 0.3), (0.1, 0.0), (0.4, 0.05)]}
    got = phases(timings, {}, log)
    expected = {"mesh_s": 0.1, "assembly_s": 0.7 - 0.15, "setup_s": 0.5,
                "first_slab_s": 0.2, "later_slabs_s": 1.2 - 0.5 - 0.05,
                "postprocess_s": 0.05, "work_s": 2.0}
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        assert got[key] == pytest.approx(value, abs=1e-12), key


def test_phases_of_a_spacetime_run_in_slabs():
    got = phases({"mesh": 0.1, "assemble": 0.4, "coupling": 0.1, "solve": 2.0},
                 {"slab_first_s": 0.8}, {"setup": [0.6], "steps": []})
    assert got["first_slab_s"] == pytest.approx(0.8, abs=1e-12)
    assert got["later_slabs_s"] == pytest.approx(1.2, abs=1e-12)
    assert got["assembly_s"] == pytest.approx(0.5, abs=1e-12)


def test_ratios_pair_the_rounds():
    runs = [{"label": "a", "round": 0, "work_s": 2.0}, {"label": "b", "round": 0, "work_s": 1.0},
            {"label": "a", "round": 1, "work_s": 3.0}, {"label": "b", "round": 1, "work_s": 6.0},
            {"label": "a", "round": 2, "work_s": 1.0}, {"label": "b", "round": 2, "work_s": 4.0},
            {"label": "a", "round": 3, "work_s": 9.0}]  # round 3 has no b: left out
    median, each = paired_ratio(runs, "a", "b")
    assert each == [2.0, 0.5, 0.25] and median == 0.5  # not the ratio of medians (1.0)
    runs += [{"label": "c", "round": n, "work_s": w} for n, w in ((0, 1.5), (1, 1.0), (2, 2.0))]
    median, each = best_pwr_ratio(runs, ["a", "c"], "b")
    assert each == [1.5, 1.0 / 6.0, 0.25] and median == 0.25


def test_goal_rows_per_level_and_fixed_cost():
    jobs = [("p", "s", []), ("g", "s", [])]
    # later slabs = work - mesh - assembly - set-up - first: 1.0 (PWR) and 2.0 (GL)
    runs = [{"label": label, "round": n, "time_levels": 11, "later_slabs_s": 9.0,
             "work_s": work, "mesh_s": 0.5, "assembly_s": 0.5, "setup_s": part,
             "first_slab_s": part, "peak_rss_mb": 100.0, "error_final": 1e-5,
             "loadavg_1min": 2.0}
            for n in range(3) for label, part, work in (("p", 0.5, 3.0), ("g", 0.25, 3.5))]
    entry, = goal_rows("s", jobs, runs)
    assert entry["pwr_later_per_level_s"] == pytest.approx(0.1, abs=1e-12)
    assert entry["ratio_later_per_level_s"] == pytest.approx(0.5, abs=1e-12)
    assert entry["ratio_fixed_s"] == pytest.approx(2.0 / 1.5, abs=1e-3)
    assert entry["goal_later_per_level_s_met"] and not entry["goal_fixed_s_met"]


def test_sine_coefficients_of_a_mode_and_the_pulse_at_rest():
    b = sine_coefficients(lambda x: np.sin(3 * np.pi * x / 2.5), 2.5, 6)
    # a 600-point Gauss rule (LAPACK's nodes) of sin against sin, one BLAS product each: the
    # sum bound n EPS sum|terms| = 600 EPS x 2 = 2.7e-13 (any BLAS, any blocking), numpy's
    # sin 4 ulp on top; measured ~1e-15. A wrong mode or weight is O(1).
    assert np.allclose(b, [0, 0, 1, 0, 0, 0], rtol=0, atol=600 * 2.0 * np.finfo(float).eps)
    exact = pulse_series(2.4, 1.8, (1.0, 0.85), 0.15)
    x, y = np.random.default_rng(1).uniform((0, 0), (2.4, 1.8), (200, 2)).T
    gauss = np.exp(-((x - 1.0) ** 2 + (y - 0.85) ** 2) / 0.15 ** 2)
    assert np.abs(exact(x, 0.0, y) - gauss).max() < 1e-12


def test_the_pulse_series_solves_the_wave_equation():
    exact, h = pulse_series(2.4, 1.8, (1.0, 0.85), 0.15), 1e-3
    x, y, t = np.array([0.8, 1.3]), np.array([0.7, 1.1]), 0.4
    u_tt = (exact(x, t + h, y) - 2 * exact(x, t, y) + exact(x, t - h, y)) / h ** 2
    lap = (exact(x + h, t, y) + exact(x - h, t, y) + exact(x, t, y + h) + exact(x, t, y - h)
           - 4 * exact(x, t, y)) / h ** 2
    assert np.abs(u_tt - lap).max() < 1e-3 * np.abs(lap).max()
    assert np.abs(exact(np.array([0.0, 2.4]), 0.9, np.array([0.5, 0.5]))).max() < 1e-12


def test_box_mode_solves_the_wave_equation():
    exact, h = box_mode(1.0, 1.0, 1.0), 1e-3
    p = (0.3, 0.6, 0.45)
    u = exact(p[0], 0.2, p[1], p[2])
    u_tt = (exact(p[0], 0.2 + h, p[1], p[2]) - 2 * u + exact(p[0], 0.2 - h, p[1], p[2])) / h ** 2
    assert u_tt == pytest.approx(-3 * np.pi ** 2 * u, rel=1e-5)


def test_scaling_dofs_are_positions_times_levels():
    # nx = 16 in 2D: a 16 x 8 Q2 grid, 33 x 17 positions; h_t = 2 h_x = 0.25: 8 elements and
    # the first one, 19 levels
    assert _dofs(2, 16) == 33 * 17 * 19
    args = case_args(2, 16, "amg")
    assert args[args.index("--elements") + 1] == 9
    assert _dofs(3, 6) == 13 ** 3 * (2 * 5 + 1)  # 6^3 Q2; h_t = 2/6: 3 -> at least 4, + 1


def test_watchdog_ends_a_run_at_either_cap():
    grow = [sys.executable, "-c", "import time; x = bytearray(300 * 2**20); time.sleep(20)"]
    status, figures, wall, _ = watched(grow, memory_mb=200, seconds=8)
    assert status == "memory cap" and figures is None and wall < 10
    status, _, wall, _ = watched([sys.executable, "-c", "import time; time.sleep(20)"],
                                 memory_mb=1000, seconds=0.5)
    assert status == "time cap" and wall < 10


def test_the_adaptive_cells_figures_against_hand_values():
    """bench.adaptive_cells: the Q3 reference's Lagrange form is x^3 y^2 - 2 x y^3 + 1 at
    any point (exact for Q3 on cells of 0.5 x 0.25) and random nodal values at their
    nodes, and each ratio to the uniform run is its quotient by hand."""
    from bench.adaptive_cells import lagrange_at, with_ratios

    h = (0.5, 0.25)
    X, Y = np.meshgrid(np.arange(13) * h[0] / 3, np.arange(10) * h[1] / 3, indexing="ij")
    nodes = np.column_stack([X.ravel(), Y.ravel()])

    def f(x, y):
        return x**3 * y**2 - 2 * x * y**3 + 1

    rng = np.random.default_rng(1)
    at = rng.uniform([0, 0], [2, 0.75], size=(50, 2))
    found = lagrange_at(nodes, f(nodes[:, 0], nodes[:, 1]), h, at)
    assert np.abs(found - f(at[:, 0], at[:, 1])).max() < 1e-12
    # random nodal values (no polynomial across cells): each node's own value, which only
    # the node's own cell gives
    noise = rng.standard_normal(len(nodes))
    assert np.abs(lagrange_at(nodes, noise, h, nodes) - noise).max() < 1e-12
    rows = with_ratios([{"case": "a", "cells": "uniform", "dof_levels": 10, "work_s": 2.0,
                         "peak_rss_mb": 100.0},
                        {"case": "a", "cells": "triangle", "dof_levels": 4, "work_s": 3.0,
                         "peak_rss_mb": 80.0}])
    assert [rows[1][f"{key}_over_uniform"] for key in
            ("dof_levels", "work_s", "peak_rss_mb")] == [0.4, 1.5, 0.8]
