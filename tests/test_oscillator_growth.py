"""The ODE program's answer checked for growth as the wave program's is (issue 28, 6):
app.checks.growth.check_growth against the data's scale S = max |u0| + T max |v0| + T^2 max
|M^-1 f|, beyond GROWTH S exit 1 with one line naming the likely cause, before any output."""

import json

import numpy as np
import pytest

from app.checks.growth import GROWTH
from app.inputs.options import run_cli
from app.oscillator import PROG, main


def outcome(argv, tmp_path, capsys):
    """(exit code, the lines on stderr, the JSON report or None) of an oscillator run."""
    out = tmp_path / "r.json"
    code = run_cli(PROG, main, [*map(str, argv), "--quiet", "--json", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    return code, lines, json.loads(out.read_text()) if out.exists() else None


def blew_up(argv, tmp_path, capsys) -> str:
    code, lines, report = outcome(argv, tmp_path, capsys)
    assert code == 1 and len(lines) == 1 and report is None, lines
    assert lines[0].startswith(f"{PROG}: solve failed: the answer blew up: max |u(T)| = ")
    assert "Traceback" not in lines[0]
    return lines[0]


def test_a_negative_stiffness_that_blows_up_is_exit_1_naming_it(tmp_path, capsys):
    """k = -1 is taken as input (the guard sees no frequency); u = cosh(t) reaches 1.1e4
    at T = 10, 1.1e4 times the data's scale 1 (exit 0 before)."""
    line = blew_up(["--k", -1, "--t-end", 10], tmp_path, capsys)
    assert "1.11e+04 times the data's scale 1 (more than 100)" in line, line
    assert "likely a negative stiffness (K u = lambda M u has lambda = -1 < 0" in line, line
    assert "negative damping" not in line and "stability limit" not in line, line


def test_a_negative_damping_that_blows_up_is_exit_1_naming_it(tmp_path, capsys):
    line = blew_up(["--c", -2, "--t-end", 10], tmp_path, capsys)
    assert "likely a negative damping (C has the eigenvalue -2 < 0: it adds energy)" in line
    assert "negative stiffness" not in line, line


def test_a_system_with_a_negative_mode_is_named_by_its_pencil(tmp_path, capsys):
    """M = 2 I, K = diag(2, -8): lambda = -4 of K u = lambda M u (not K's -8)."""
    system = tmp_path / "s.toml"
    system.write_text("m = [[2.0, 0.0], [0.0, 2.0]]\nk = [[2.0, 0.0], [0.0, -8.0]]\n"
                      "u0 = [1.0, 1.0]\nv0 = [0.0, 0.0]\n")
    line = blew_up(["--system", system, "--t-end", 5, "--elements", 40], tmp_path, capsys)
    assert "lambda = -4 < 0: u grows like exp(2 t)" in line, line


@pytest.mark.parametrize("elements, blows_up", [(40, True), (80, False)])
def test_pwr_past_its_stability_limit_blows_up_and_just_inside_it_does_not(
        elements, blows_up, tmp_path, capsys):
    """Degree 1, k = 1: w h = 3.5 over 40 elements (past sqrt(12) = 3.4641, --allow-unstable)
    grows 4e3-fold, exit 1 naming the limit; w h = 3.4 over 80 elements stays bounded
    (max |u(T)| 7.6, within 100 S), exit 0."""
    wh = 3.5 if blows_up else 3.4
    argv = ["--degree", 1, "--elements", elements, "--t-end", wh * elements, "--allow-unstable"]
    if blows_up:
        line = blew_up(argv, tmp_path, capsys)
        assert "likely time elements past the stability limit (w_max h = 3.5 > 3.464, the " \
               "limit of degree 1, run with --allow-unstable)" in line, line
        return
    code, lines, report = outcome(argv, tmp_path, capsys)
    assert code == 0 and report is not None, lines
    assert report["stability_ratio"] < 1 and 5 < abs(report["u_end"]) < GROWTH


@pytest.mark.parametrize("growth", [60.0, 150.0])
def test_the_growth_threshold_from_both_sides(growth, tmp_path, capsys):
    """u'' = s^2 u, u0 = 1: u(T) = cosh(s T), set to 60 and 150 times the data's scale 1:
    60 (below GROWTH = 100) runs, exit 0, its answer right; 150 is refused, exit 1."""
    t_end = 5.0
    s = np.arccosh(growth) / t_end
    argv = ["--k", -s * s, "--t-end", t_end, "--elements", 40, "--degree", 2]
    if growth > GROWTH:
        line = blew_up(argv, tmp_path, capsys)
        assert "150 times the data's scale 1 (more than 100)" in line, line
        return
    code, lines, report = outcome(argv, tmp_path, capsys)
    assert code == 0 and report is not None, lines
    assert abs(report["u_end"] - growth) < 1e-3 * growth


def test_the_scale_counts_v0_and_the_force_over_the_mass(tmp_path, capsys):
    """S = |u0| + T |v0| + T^2 max |f/m|: u0 = 0, v0 = 1, T = 5, m = 0.25, f = 0.05 (f/m =
    0.2), so S = 5 + 5 = 10: u(T) = sinh(s T)/s + 0.2 (cosh(s T) - 1)/s^2 = 793 (79 S) runs;
    without the v0 term (S = 5), without the force's (S = 5) or with f not divided by m
    (S = 6.25) it is over 100 S and would be refused."""
    t_end, m, s = 5.0, 0.25, 1.535
    u_t = np.sinh(s * t_end) / s + 0.2 * (np.cosh(s * t_end) - 1) / s**2
    assert 75 * 10 < u_t < 80 * 10 and u_t > 100 * 6.25
    argv = ["--m", m, "--k", -s * s * m, "--u0", 0, "--v0", 1, "--force", 0.2 * m,
            "--t-end", t_end, "--elements", 40]
    code, lines, report = outcome(argv, tmp_path, capsys)
    assert code == 0 and report is not None, lines
    assert abs(report["u_end"] - u_t) < 5e-3 * u_t
