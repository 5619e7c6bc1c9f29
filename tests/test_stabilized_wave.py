"""The projection-stabilized wave program: orders in time, no time limit, slabs, options."""

import re

import numpy as np
import pytest

from app.inputs.options import run_cli
from app.wave import PROG, main
from tests.test_slabs import final_state
from tests.test_wave import MANUFACTURED, report_of

LENGTH, SPEED, DAMPING = 2.0, 1.0, 0.5


def polynomial(coefficients, x="x"):
    return "(" + " + ".join(f"{c}*({x})**{j}" for j, c in enumerate(coefficients)) + ")"


def manufactured(parts):
    """Options of u = sum P(x) cos(w t + p), P of degree <= k (no spatial error), with
    Dirichlet ends, damping and the source f = u_tt + c u_t - a^2 u_xx."""
    def u(x="x", t="t"):
        return " + ".join(f"{polynomial(P, x)}*cos({w}*{t} + {p})" for P, w, p in parts)

    def source(P, w, p):
        second = [j * (j - 1) * P[j] for j in range(2, len(P))] or [0.0]
        return (f"{polynomial(P)}*(-{w * w}*cos({w}*t + {p}) - {DAMPING * w}*sin({w}*t + {p}))"
                f" - {SPEED**2}*{polynomial(second)}*cos({w}*t + {p})")

    return ["--alpha", SPEED, "--damping", DAMPING, "--length", LENGTH, "--u0", u(t="0"),
            "--v0", " + ".join(f"-{w}*{polynomial(P)}*sin({p})" for P, w, p in parts),
            "--force", " + ".join(source(*part) for part in parts), "--left", u(x="0"),
            "--right", u(x=str(LENGTH)), "--exact", u()]


# Time-dependent end data for k = 1, 2 (k = 1 tests all but the stiffness term: see the
# next test). For k = 3 the ends are held (at 1 and 2): with end data that vary in t, their
# interpolation in t caps the vertex order of Q3 at k + 1 = 4, stabilized or not (docs/method.md,
# *Stabilization*).
CASES = {
    1: [([1.0, 0.5], 1.0, 0.3), ([0.0, -0.4], 2.0, 0.5)],
    2: [([1.0, 0.5, -0.25], 1.0, 0.3), ([0.0, 2.0, -1.0], 1.5, 0.5)],
    3: [([1.0, 0.5], 0.0, 0.0), ([0.0, 2.0, -1.0], 1.0, 0.3), ([0.0, 0.0, 2.0, -1.0], 1.5, 0.5)],
}


@pytest.mark.parametrize("degree, elements", [(1, (40, 80)), (2, (20, 40)), (3, (20, 40))])
def test_stabilized_vertex_rate_in_time_is_2k(degree, elements, tmp_path):
    errors = [report_of([*manufactured(CASES[degree]), "--degree", degree, "--nx", 2,
                         "--t-end", 4.0, "--elements", n, "--eps", 1e-12,
                         "--stabilization", "projection"], tmp_path)["max_error_final"]
              for n in elements]
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2 * degree, abs=0.3), errors


def test_stabilized_q1_vertex_rate_in_time_is_2(tmp_path):
    """Q1: u linear in x never meets the stiffness term (its discrete Laplacian vanishes).
    The discrete sine mode s_j = sin(pi x_j / L) does, and is exact in x: on a uniform P1
    mesh K s = w_h^2 M s and int sin(pi x / L) phi_j = gamma (M s)_j, so with zero
    Dirichlet ends, damping c and f = sin(pi x / L) g(t), the semi-discrete solution is
    s_j cos(2t) at the nodes when g = ((w_h^2 - 4) cos(2t) - 2 c sin(2t)) / gamma."""
    nx = 20
    theta = np.pi / nx  # pi h / L
    w2 = SPEED**2 * 6 * (1 - np.cos(theta)) / (2 + np.cos(theta)) * (nx / LENGTH) ** 2
    gamma = 2 * (1 - np.cos(theta)) / theta**2 / ((2 + np.cos(theta)) / 3)
    mode = f"sin(pi*x/{LENGTH})"
    force = f"{mode}*({(w2 - 4) / gamma}*cos(2*t) - {2 * DAMPING / gamma}*sin(2*t))"
    args = ["--alpha", SPEED, "--damping", DAMPING, "--length", LENGTH, "--nx", nx,
            "--u0", mode, "--force", force, "--left", 0, "--right", 0,
            "--exact", f"{mode}*cos(2*t)", "--degree", 1, "--t-end", 4.0, "--eps", 1e-12,
            "--stabilization", "projection"]
    errors = [report_of([*args, "--elements", n], tmp_path)["max_error_final"]
              for n in (40, 80)]
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2.0, abs=0.3), errors


# h_t = 4 h_x; a pulse excites every mode of the mesh (the plain run, let through with
# --allow-unstable, ends at |u| ~ 1e6 - 1e7)
COARSE = ["--nx", 10, "--length", 20, "--t-end", 8000, "--elements", 1000,
          "--u0", "exp(-(x - 7)**2/8)"]


@pytest.mark.parametrize("degree, plain_ratio", [(1, 4.0), (2, 9.8), (3, 16.6)])
def test_h_t_4_h_x_is_bounded_stabilized_and_refused_plain(degree, plain_ratio, tmp_path,
                                                           capsys):
    args = [*COARSE, "--degree", degree]
    final = final_state([*args, "--stabilization", "projection"], tmp_path)
    assert np.abs(final[:, 1]).max() < 1.5  # |u0| <= 1, and the energy is kept
    assert run_cli(PROG, main, [*map(str, args), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--stabilization projection" in err[0], err
    w_h, limit = map(float, re.search(r"w_max \* h_t = ([\d.]+) exceeds ([\d.]+)",
                                      err[0]).groups())
    assert w_h / limit == pytest.approx(plain_ratio, rel=2e-3)  # 4 c_k / limit, 4 digits


@pytest.mark.parametrize("degree, slabs", [(2, 3), (3, "one-element")])
def test_slabs_equal_the_whole_domain_stabilized(degree, slabs, tmp_path):
    """Past the plain limit (h_t = 2 h_x), with the small first element of the default."""
    args = [*MANUFACTURED, "--degree", degree, "--nx", 8, "--t-end", 30, "--elements", 6,
            "--eps", 1e-12, "--stabilization", "projection"]
    whole = final_state(args, tmp_path)
    count = 6 if slabs == "one-element" else slabs
    sliced = final_state([*args, "--slabs", count], tmp_path, "slabs.csv")
    assert np.abs(whole - sliced).max() < 3e-13 * max(1.0, np.abs(whole).max())  # 3.2e-14


def test_json_says_the_stabilization_and_the_first_element(tmp_path):
    base = [*MANUFACTURED, "--degree", 1, "--nx", 8, "--t-end", 4, "--elements", 9]
    plain = report_of(base, tmp_path)
    assert plain["stabilization"] == "none" and plain["dt_first"] == pytest.approx(0.01)
    # Q1: w_max h_t / sqrt(12) with w_max = sqrt(12) a / h_x is h_t / h_x (a = 1, L = 20)
    assert plain["stability_ratio"] == pytest.approx((4 - 0.01) / 8 / (20 / 8), rel=1e-9)
    stabilized = report_of([*base, "--stabilization", "projection"], tmp_path)
    assert stabilized["stabilization"] == "projection"
    assert stabilized["stability_ratio"] is None
    assert stabilized["dt_first"] == pytest.approx(0.5**2 / 4, rel=1e-12)  # h = 4 / 8
    given = report_of([*base, "--stabilization", "projection", "--dt-first", 0.1], tmp_path)
    assert given["dt_first"] == pytest.approx(0.1)


def test_a_custom_w_max_keeps_its_limit(capsys):
    """A form that adds unprojected terms bounds them by its own w_max."""
    def custom(argv):
        return main(argv, w_max=lambda values: 100.0)

    code = run_cli(PROG, custom, ["--stabilization", "projection", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "unstable" in err and "--stabilization projection" not in err


def test_newmark_has_no_stabilization(capsys):
    assert run_cli(PROG, main, ["--method", "newmark", "--stabilization", "projection"]) == 2
    assert "--stabilization: is for the PWR method" in capsys.readouterr().err


@pytest.mark.mpi
def test_two_ranks_give_the_serial_stabilized_state(tmp_path):
    from tests.conftest import (
        assert_same_figures,
        assert_same_to_round_off,
        reports_by_rank,
        run_module,
    )
    from tests.test_wave import read_csv

    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", *MANUFACTURED, "--degree", 2, "--nx", 16,
                            "--t-end", 3.0, "--elements", 6, "--stabilization", "projection",
                            "--final-csv", out, "--json", tmp_path / f"{ranks}.json",
                            "--quiet", ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals.append(read_csv(out)[1])
    assert_same_to_round_off(finals[0], finals[1])
    assert_same_figures(*reports_by_rank(tmp_path), "projection", absolute=1e-9)
