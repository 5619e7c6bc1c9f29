"""The wave equation on a rectangle: (x, y, t) hexahedra, Q1-Q3 (issue 14, item 1).

Rates against a standing mode, the 1D run reproduced by data that do not depend on y, serial
against 2 ranks, slabs against the whole domain, the stabilized method past the plain limit,
and the refusals of the two dimensions' options.
"""

import csv
import json

import numpy as np
import pytest

from app.checks.stability import largest_stable_step, wave_frequency_bound
from app.inputs.options import run_cli
from app.wave import PROG, main
from tests.conftest import (
    assert_same_figures,
    assert_same_to_round_off,
    blown_up,
    largest_frequency,
    read_series,
    reports_by_rank,
    run_module,
)

# u = sin(pi x / L) sin(pi y / H) cos(w t), w = a pi sqrt(L^-2 + H^-2), a = 1, fixed sides
LENGTH, HEIGHT = 2.0, 1.0
OMEGA = float(np.pi * np.sqrt(LENGTH**-2 + HEIGHT**-2))  # a float: its repr is a number
MODE = f"sin(pi*x/{LENGTH})*sin(pi*y/{HEIGHT})"
STANDING = ["--length", LENGTH, "--height", HEIGHT, "--u0", MODE,
            "--exact", f"{MODE}*cos({OMEGA!r}*t)", "--left", 0, "--right", 0,
            "--bottom", 0, "--top", 0, "--eps", 1e-12]


def axis_2d(degree, nx, ny, t_end, length=LENGTH, height=HEIGHT, safety=0.8, refine=1):
    """Mesh and time-axis options at ``safety`` of the 2D stability limit of the nx x ny
    mesh, first element h^2/T (SFD); ``refine`` divides every element of both (h_t / h_x
    stays exactly the same, so that the errors of space and time keep their ratio)."""
    w_max = wave_frequency_bound(degree, 1.0, length / nx, height / ny)
    n = int(np.ceil(t_end / (safety * largest_stable_step(w_max, degree)))) * refine
    return ["--degree", degree, "--nx", nx * refine, "--ny", ny * refine, "--t-end", t_end,
            "--elements", n + 1, "--dt-first", (t_end / n) ** 2 / t_end]


def run(args, tmp_path, name="r"):
    """Run in this process; returns (report, final CSV header, final CSV rows)."""
    report, final = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
    assert main([*map(str, args), "--json", str(report), "--final-csv", str(final),
                 "--quiet", "--overwrite"]) == 0
    header, rows = read_csv(final)
    return json.loads(report.read_text()), header, rows


def read_csv(path):
    with open(path) as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("degree, mesh", [(1, (8, 4)), (2, (4, 2)), (3, (4, 2))])
def test_standing_mode_converges_at_order_k_plus_1(degree, mesh, tmp_path):
    """The mesh and its refinement by 2 in x, y and t (T = 1: 1.4 periods)."""
    reports = [run([*STANDING, *axis_2d(degree, *mesh, 1.0, refine=refine)], tmp_path)[0]
               for refine in (1, 2)]
    final = np.log2(reports[0]["max_error_final"] / reports[1]["max_error_final"])
    l2 = np.log2(reports[0]["l2_error"] / reports[1]["l2_error"])
    assert l2 == pytest.approx(degree + 1, abs=0.3), (l2, reports)
    assert degree + 1 - 0.3 <= final <= 2 * degree + 0.5, (final, reports)  # 1.99, 3.68, 4.45


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_guard_bound_is_the_largest_frequency_of_a_free_rectangle(degree):
    """Dense generalized eigenvalues of Q_k mass and stiffness, assembled by DOLFINx on a
    free 3 x 2 rectangle of 0.5 x 0.25 elements: the bound c_k sqrt(h_x^-2 + h_y^-2) is
    exact there."""
    import dolfinx.fem.petsc
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    mesh = dolfinx.mesh.create_rectangle(MPI.COMM_SELF, [[0.0, 0.0], [1.5, 0.5]], [3, 2],
                                         dolfinx.mesh.CellType.quadrilateral)
    V = function_space(mesh, lagrange_element("quadrilateral", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    w_max = largest_frequency(u * v * ufl.dx, ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)
    assert w_max == pytest.approx(wave_frequency_bound(degree, 1.0, 0.5, 0.25), rel=1e-9)


def test_final_csv_and_json_of_a_rectangle(tmp_path):
    nx, ny, k = 4, 3, 2
    report, header, rows = run([*STANDING, *axis_2d(k, nx, ny, 0.3)], tmp_path)
    positions = (nx * k + 1) * (ny * k + 1)
    assert header == ["x", "y", "u", "v"] and len(rows) == positions
    x, y = rows[:, 0], rows[:, 1]
    assert np.all(np.lexsort((x, y)) == np.arange(len(rows)))  # sorted by y, then x
    assert len(np.unique(x)) == nx * k + 1 and len(np.unique(y)) == ny * k + 1
    assert report["ny"] == ny and report["height"] == HEIGHT
    assert report["dofs"] == positions * ((report["elements"]) * k + 1)
    exact = np.sin(np.pi * x / LENGTH) * np.sin(np.pi * y / HEIGHT)
    assert np.abs(rows[:, 2] - exact * np.cos(OMEGA * 0.3)).max() < 2e-3
    assert np.abs(rows[:, 3] + OMEGA * exact * np.sin(OMEGA * 0.3)).max() < 2e-2


def read_h5(path):
    """(geometry, {time: u}) of an XDMF's HDF5 file: the u(x, y) series' (its times in
    /time) or DOLFINx's whole field (its time in the dataset's name)."""
    import h5py

    with h5py.File(path) as h5:
        if "time" in h5:
            points, times, rows = read_series(path)
            return points, dict(zip(times, rows))
        return h5["Mesh/mesh/geometry"][:], {float(name.replace("_", ".")): data[:].ravel()
                                            for name, data in h5["Function/u"].items()}


@pytest.mark.parametrize("slabs", [None, 2])
def test_xdmf_field_and_series_hold_every_node(slabs, tmp_path):
    """The space-time field on refined Q1 hexahedra (whole domain and slabs) and u(x, y) at every
    time level on refined Q1 quadrilaterals: at T both are the final CSV."""
    nx, ny, k = 2, 2, 2
    args = [*STANDING, *axis_2d(k, nx, ny, 0.3), "--xdmf", tmp_path / "u.xdmf"]
    report, _, final = run([*args, *(["--slabs", slabs] if slabs else [])], tmp_path)
    levels = report["elements"] * k + 1

    def at_final(points, u):  # the values at the points of the final CSV's rows
        order = np.lexsort((points[:, 0], points[:, 1]))
        # the same nodes written by two writers (HDF5, CSV); the values below likewise: equal
        # but for the refined mesh's coordinates, a few roundings of numbers <= 2
        assert np.allclose(points[order, :2], final[:, :2], atol=1e-14, rtol=0)
        return u[order]

    points, series = read_h5(tmp_path / "u-series.h5")
    assert points.shape[0] == len(final) and len(series) == levels
    assert np.allclose(at_final(points, series[max(series)]), final[:, 2], atol=1e-14, rtol=0)
    # the field (in slabs written slab by slab: app/io/series.py), at T the final CSV
    points, fields = read_h5(tmp_path / "u.h5")
    (field,) = fields.values()
    assert len(points) == len(final) * levels
    top = np.isclose(points[:, 2], 0.3)
    assert np.allclose(at_final(points[top], field[top]), final[:, 2], atol=1e-14, rtol=0)


def test_data_independent_of_y_give_the_1d_run(tmp_path):
    """Free bottom and top, data in x and t only: every row of the rectangle is the 1D
    solution, on a time axis within the 2D limit (which is stricter)."""
    data = ["--length", 10, "--nx", 10, "--u0", "x*exp(-(x - 4)**2)", "--v0", "0.1*x",
            "--force", "sin(x)*cos(t)", "--damping", 0.1, "--left", "sin(t)",
            "--eps", 1e-12]
    plane = axis_2d(2, 10, 3, 2.0, length=10.0, height=2.0)
    at = plane.index("--ny")
    _, _, line = run([*data, *plane[:at], *plane[at + 2:]], tmp_path, "1d")
    report, _, rect = run([*data, *plane, "--height", 2.0], tmp_path, "2d")
    assert report["stability_ratio"] <= 1.0
    rows = rect.reshape(-1, len(line), 4)  # by y, then x
    assert rows.shape[0] == 3 * 2 + 1
    for row in rows:  # v, a difference quotient over the last element, amplifies round-off
        # node x of two meshes (interval, rectangle) built by different code: a few roundings
        assert np.allclose(row[:, 0], line[:, 0], rtol=0, atol=1e-14)
        assert_same_to_round_off(line[:, 1], row[:, 2], relative=1e-10)  # measured 1.1e-11
        assert_same_to_round_off(line[:, 2], row[:, 3], relative=1e-9)  # measured 1.7e-10


@pytest.mark.mpi
def test_two_ranks_give_the_serial_final_state(tmp_path):
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", *STANDING, *axis_2d(2, 4, 4, 0.4), "--final-csv", out,
                            "--json", tmp_path / f"{ranks}.json", "--quiet", ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals.append(read_csv(out)[1])
    serial, parallel = finals
    # the coordinates are the mesh's geometry, copied to the ranks: the same bits
    assert np.array_equal(serial[:, :2], parallel[:, :2])
    # eps = 1e-12 makes the system's condition number ~1e12: measured 4.9e-11 (u, whose
    # largest value at T is 0.17) and 2.6e-11 (v) of their sizes
    assert_same_to_round_off(serial[:, 2:], parallel[:, 2:], relative=1e-10)
    assert_same_figures(*reports_by_rank(tmp_path), "2D", absolute=1e-10)


@pytest.mark.parametrize("case", ["fixed sides, 3 slabs", "free sides, one-element slabs"])
def test_slabs_equal_the_whole_domain(case, tmp_path):
    if case.startswith("fixed"):
        args, slabs = [*STANDING, *axis_2d(2, 4, 2, 0.5)], 3
    else:  # the case the 1D level map takes: here the general path
        args = ["--length", 4, "--height", 2, "--u0", "exp(-(x - 1.5)**2 - (y - 1)**2)",
                "--eps", 1e-12, *axis_2d(1, 4, 2, 2.0, length=4.0, height=2.0)]
        slabs = int(args[args.index("--elements") + 1])
    whole_report, _, whole = run([*args, "--assembly", "spacetime"], tmp_path, "whole")
    report, _, sliced = run([*args, "--slabs", slabs, "--assembly", "spacetime"], tmp_path,
                            "slabs")
    assert report["slabs"] == slabs and report["slabs_on_level_map"] == 0
    assert whole_report["assembly"] == report["assembly"] == "spacetime"
    assert np.abs(whole - sliced).max() < 1e-12 * max(1.0, np.abs(whole).max())  # 1.2e-13
    assert_same_figures(whole_report, report, case,
                        absolute=1e-10 * max(1.0, np.abs(whole).max()), common=True)


def test_stabilized_stays_bounded_where_plain_is_refused(tmp_path, capsys):
    """h_t = 4 h_x on a square of free sides; a bump excites every mode of the mesh."""
    args = ["--length", 6, "--height", 6, "--nx", 6, "--ny", 6, "--t-end", 400,
            "--elements", 100, "--u0", "exp(-((x - 2)**2 + (y - 3)**2)/2)"]
    assert run_cli(PROG, main, [*map(str, args), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unstable" in err[0] and "--stabilization projection" in err[0]
    # the refusal is right: it blows up, and let through it ends with exit 1
    assert blown_up(PROG, main, [*args, "--allow-unstable"], capsys, tmp_path / "p.json") > 100
    stabilized = run([*args, "--stabilization", "projection"], tmp_path, "stabilized")[2]
    assert np.abs(stabilized[:, 2]).max() < 1.5  # |u0| <= 1, and the energy is kept


BAD = [
    (["--ny", 4], "--ny"),
    (["--height", 1], "--height"),
    (["--bottom", "0"], "--bottom"),
    (["--top", "sin(t)"], "--top"),
    (["--u0", "exp(-y)"], "--u0"),
    (["--left", "x*t"], "--left"),
    (["--force", "y*t"], "--force"),
    (["--exact", "reflections", "--height", 1, "--ny", 2], "--exact"),
    (["--height", 1, "--ny", 2, "--u0", "x*y", "--bottom", "1"], "--bottom"),
    (["--height", 1, "--ny", 2, "--u0", "1/y", "--stabilization", "projection"], "--u0"),
    (["--height", 1, "--ny", 2, "--nx", 20, "--elements", 20], "unstable"),
]


@pytest.mark.parametrize("argv, key", BAD)
def test_bad_input_is_one_line_and_exit_2(argv, key, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "r.json"
    assert run_cli(PROG, main, [*map(str, argv), "--json", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not list(tmp_path.iterdir())
