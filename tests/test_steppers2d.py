"""The time-stepping baselines on a rectangle: Newmark and Gauss-Legendre with Q_k in (x, y).

The time rates are measured against the exact solution of the semi-discrete system, built
here from 1D matrices (the Q_k rectangle's mass and stiffness are Kronecker products of the
interval's P_k ones) and solved by its eigenvectors: never from a stepper. The space rates
against the standing mode, a run whose data do not depend on y against the 1D run, 2 ranks
against serial, and the Newmark stability check with the 2D frequency bound.
"""

import csv
import json

import numpy as np
import pytest

from app.checks.stability import wave_frequency_bound
from app.inputs.options import run_cli
from app.wave import PROG, main
from tests.conftest import (
    assert_same_figures,
    assert_same_to_round_off,
    blown_up,
    dense_matrices,
    reports_by_rank,
    run_module,
)

# u = sin(pi x / L) sin(pi y / H) cos(w t), w = a pi sqrt(L^-2 + H^-2), a = 1, fixed sides
LENGTH, HEIGHT = 2.0, 1.0
OMEGA = float(np.pi * np.sqrt(LENGTH**-2 + HEIGHT**-2))  # a float: its repr is a number
MODE = f"sin(pi*x/{LENGTH})*sin(pi*y/{HEIGHT})"
STANDING = ["--length", LENGTH, "--height", HEIGHT, "--u0", MODE,
            "--exact", f"{MODE}*cos({OMEGA!r}*t)", "--left", 0, "--right", 0,
            "--bottom", 0, "--top", 0]


def uniform(t_end, steps):
    """Options of a time axis of equal steps (the first element as long as the others)."""
    return ["--t-end", t_end, "--elements", steps, "--dt-first", t_end / steps]


def run(args, tmp_path, name="r"):
    """Run in this process; returns (report, final CSV header, final CSV rows)."""
    report, final = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
    assert main([*map(str, args), "--json", str(report), "--final-csv", str(final),
                 "--quiet", "--overwrite"]) == 0
    with open(final) as stream:
        rows = list(csv.reader(stream))
    return json.loads(report.read_text()), rows[0], np.array(rows[1:], dtype=float)


def interval_matrices(cells, degree, length):
    """Dense P_k mass and stiffness on [0, L] and the node coordinates, in x order, on the
    interior nodes (the ends fixed)."""
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, cells, [0.0, length])
    V = function_space(mesh, lagrange_element("interval", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    dense = dense_matrices({"m": u * v * ufl.dx, "k": u.dx(0) * v.dx(0) * ufl.dx}).values()
    x = V.tabulate_dof_coordinates()[:, 0]
    inner = np.argsort(x)[1:-1]
    return x[inner], [A[np.ix_(inner, inner)] for A in dense]


def semidiscrete_standing_mode(degree, nx, ny, t_end):
    """(x, y, u, v) at T of the Q_k semi-discrete standing mode, interior nodes sorted by y,
    then x: M = My (x) Mx, K = Ky (x) Mx + My (x) Kx, u0 the mode at the nodes, v0 = 0,
    solved exactly through the eigenvectors of the pencil (K, M)."""
    x, (Mx, Kx) = interval_matrices(nx, degree, LENGTH)
    y, (My, Ky) = interval_matrices(ny, degree, HEIGHT)
    M, K = np.kron(My, Mx), np.kron(Ky, Mx) + np.kron(My, Kx)
    X, Y = (grid.ravel() for grid in np.meshgrid(x, y))  # x fastest
    u0 = np.sin(np.pi * X / LENGTH) * np.sin(np.pi * Y / HEIGHT)
    L = np.linalg.cholesky(M)
    lam, Q = np.linalg.eigh(np.linalg.solve(L, np.linalg.solve(L, K).T))
    w = np.sqrt(lam)
    modes = np.linalg.solve(L.T, Q)  # M-orthonormal eigenvectors
    c = modes.T @ M @ u0
    return X, Y, modes @ (c * np.cos(w * t_end)), modes @ (-c * w * np.sin(w * t_end))


def interior(rows):
    """The rows of a fixed-sides final CSV off the boundary (x, y, u, v)."""
    x, y = rows[:, 0], rows[:, 1]
    return rows[(x > 0) & (x < LENGTH) & (y > 0) & (y < HEIGHT)]


METHODS = {"newmark": (["--method", "newmark"], 2), "gauss s=1": (["--method", "gauss",
           "--stages", 1], 2), "gauss s=2": (["--method", "gauss", "--stages", 2], 4),
           "gauss s=3": (["--method", "gauss", "--stages", 3], 6)}


@pytest.mark.parametrize("method", sorted(METHODS))
def test_time_rate_against_the_semidiscrete_solution(method, tmp_path):
    """Q2 on 4 x 2, T = 1, steps halved twice: the error at T in u and v against the exact
    semi-discrete solution is of the method's order (Newmark 2, Gauss-Legendre 2s)."""
    option, order = METHODS[method]
    degree, nx, ny, t_end = 2, 4, 2, 1.0
    X, Y, u_T, v_T = semidiscrete_standing_mode(degree, nx, ny, t_end)
    errors = []
    for steps in STEPS[method]:
        rows = interior(run([*STANDING, *option, "--degree", degree, "--nx", nx, "--ny", ny,
                             *uniform(t_end, steps)], tmp_path)[2])
        # coordinates <= 2 by the mesh and by numpy: a few roundings (ulp 4.4e-16)
        assert np.allclose(rows[:, 0], X, rtol=0, atol=1e-14) and \
            np.allclose(rows[:, 1], Y, rtol=0, atol=1e-14)
        errors.append(max(np.abs(rows[:, 2] - u_T).max(), np.abs(rows[:, 3] - v_T).max()))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # measured: 2.001, 2.000 (Newmark and s = 1 alike: for a linear system the trapezoidal
    # rule is the implicit midpoint rule), 3.96, 3.99 (s = 2), 5.94, 5.99 (s = 3)
    assert np.all(np.abs(rates - order) < 0.1), (errors, rates)


STEPS = {"newmark": (20, 40, 80), "gauss s=1": (20, 40, 80), "gauss s=2": (10, 20, 40),
         "gauss s=3": (10, 20, 40)}


@pytest.mark.parametrize("degree, mesh", [(1, (8, 4)), (2, (4, 2)), (3, (4, 2))])
def test_space_rate_against_the_standing_mode(degree, mesh, tmp_path):
    """Gauss-Legendre s = 3 in steps of 0.01 (its error far below the space error), the mesh
    and its refinement by 2: the errors at T and in L2 over space-time against the exact
    mode (the report's error block) fall at order k + 1."""
    reports = []
    for refine in (1, 2):
        nx, ny = (n * refine for n in mesh)
        reports.append(run([*STANDING, "--method", "gauss", "--stages", 3, "--degree", degree,
                            "--nx", nx, "--ny", ny, *uniform(1.0, 100)], tmp_path)[0])
    final = np.log2(reports[0]["max_error_final"] / reports[1]["max_error_final"])
    l2 = np.log2(reports[0]["l2_error"] / reports[1]["l2_error"])
    # measured: L2 1.99, 2.99, 3.99; at T 2.11, 3.67, 4.44 (as the PWR run's, docs/cli.md)
    assert l2 == pytest.approx(degree + 1, abs=0.1), (l2, reports)
    assert degree + 1 - 0.2 <= final <= 2 * degree + 0.5, (final, reports)


@pytest.mark.parametrize("method", ["newmark", "gauss"])
def test_data_independent_of_y_give_the_1d_run(method, tmp_path):
    """Free bottom and top, data in x and t only, a source, damping and a moving left end:
    every row of the rectangle is the 1D run's final profile, u and v."""
    data = ["--length", 10, "--nx", 10, "--u0", "x*exp(-(x - 4)**2)", "--v0", "0.1*x",
            "--force", "sin(x)*cos(t)", "--damping", 0.1, "--left", "sin(t)",
            "--method", method, "--degree", 2, *uniform(2.0, 40)]
    _, _, line = run(data, tmp_path, "1d")
    report, header, rect = run([*data, "--height", 2.0, "--ny", 3], tmp_path, "2d")
    assert header == ["x", "y", "u", "v"] and report["ny"] == 3
    rows = rect.reshape(-1, len(line), 4)  # by y, then x
    assert rows.shape[0] == 3 * 2 + 1
    for y, row in zip(np.linspace(0.0, 2.0, 7), rows):
        # node coordinates of two meshes (interval, rectangle) built by different code: a few
        # roundings of numbers <= 2 (ulp 4.4e-16), not the same bits by construction
        assert np.allclose(row[:, 0], line[:, 0], rtol=0, atol=1e-14) and \
            np.allclose(row[:, 1], y, rtol=0, atol=1e-14)
        # measured: 2.7e-15 (Newmark), 9.3e-15 (Gauss) in u; 2.1e-14 in v
        assert_same_to_round_off(line[:, 1], row[:, 2], relative=1e-12)
        assert_same_to_round_off(line[:, 2], row[:, 3], relative=1e-12)


@pytest.mark.mpi
@pytest.mark.parametrize("method", ["newmark", "gauss"])
def test_two_ranks_give_the_serial_final_state(method, tmp_path):
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", *STANDING, "--method", method, "--degree", 2,
                            "--nx", 6, "--ny", 4, "--damping", 0.2, "--force", "x*y*sin(t)",
                            *uniform(1.0, 20), "--final-csv", out, "--json",
                            tmp_path / f"{ranks}.json", "--quiet", ranks=ranks)
        assert result.returncode == 0, result.stderr
        with open(out) as stream:
            finals.append(np.array(list(csv.reader(stream))[1:], dtype=float))
    serial, parallel = finals
    # the coordinates are the mesh's geometry, copied to the ranks: the same bits
    assert np.array_equal(serial[:, :2], parallel[:, :2])
    # measured: 4.6e-15 (Newmark), 1.5e-14 (Gauss) of the size
    assert_same_to_round_off(serial[:, 2:], parallel[:, 2:], relative=1e-12)
    assert_same_figures(*reports_by_rank(tmp_path), method, absolute=1e-12)


# Q1 on 0.5 x 0.5 squares, free sides: w_max = sqrt(12) sqrt(2) / 0.5 = 9.80 (exact), 6.93 by
# the 1D bound; Newmark beta = 0.1, gamma = 0.5 is stable while w dt <= 2.58: steps of 0.3
# pass the 1D bound (0.373) and not the 2D one (0.264)
SQUARE = ["--length", 4, "--height", 4, "--nx", 8, "--ny", 8, "--degree", 1,
          "--u0", "exp(-(x - 1.5)**2 - (y - 2)**2)", "--method", "newmark",
          "--newmark-beta", 0.1, *uniform(30.0, 100)]


def test_newmark_steps_past_the_2d_limit_are_refused_and_blow_up(tmp_path, capsys):
    assert run_cli(PROG, main, [*map(str, SQUARE), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--elements" in err[0] and "unstable Newmark steps" in err[0], err
    w_max = wave_frequency_bound(1, 1.0, 0.5, 0.5)
    assert f"w_max = {w_max:.4g}" in err[0]
    # the refusal is right: it blows up, and let through it ends with exit 1
    assert blown_up(PROG, main, [*SQUARE, "--allow-unstable"], capsys, tmp_path / "p.json") > 100
    at = SQUARE.index("--elements")  # 20 % more steps, within the limit: bounded
    _, _, rows = run([*SQUARE[:at], *uniform(30.0, 120)], tmp_path)
    assert np.abs(rows[:, 2]).max() < 1.5


BAD = [
    # beta = 0 cannot prescribe a displacement: a fixed side in y counts as one in x does
    (["--newmark-beta", 0, "--bottom", 0], "--newmark-beta"),
    (["--newmark-gamma", 0.4], "--newmark-gamma"),
    (["--xdmf", "u.xdmf"], "--xdmf"),
    (["--stages", 2], "--stages"),
]


@pytest.mark.parametrize("argv, key", BAD)
def test_bad_input_is_one_line_and_exit_2(argv, key, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["--height", 1, "--ny", 2, "--u0", "0", "--method", "newmark", *argv]
    assert run_cli(PROG, main, [*map(str, args), "--json", "r.json", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("method", ["newmark", "gauss", "pwr"])
def test_boundary_option_fixes_the_sides_of_every_method(method, tmp_path):
    """--boundary NAME=0 on the rectangle is --left 0 etc. for the baselines too (they read
    the side options), and differs from the free sides (a test that can fail)."""
    mode = STANDING[:STANDING.index("--left")]  # the rectangle, u0 and the exact solution
    common = ["--method", method, "--nx", 8, "--ny", 4, "--degree", 2, *uniform(0.5, 40),
              *mode]
    named = [arg for side in ("left", "right", "bottom", "top")
             for arg in ("--boundary", f"{side}=0")]
    by_option = run([*common, "--left", 0, "--right", 0, "--bottom", 0, "--top", 0], tmp_path,
                    "options")
    by_name = run([*common, *named], tmp_path, "names")
    free = run(common, tmp_path, "free")
    # the same boundary conditions by two spellings: one code path, the same bits
    np.testing.assert_array_equal(by_name[2], by_option[2])
    assert by_name[0]["max_error_final"] < 1e-3 < free[0]["max_error_final"]
