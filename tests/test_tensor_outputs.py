"""The tensor path's outputs and which path runs (issue 19, item 5): --assembly auto.

A tensor run writes the files a space-time run writes: the u(x) series (times and values,
read with h5py), the whole field on the refined (x, t) mesh (read with meshio), and the plot
is drawn from the same field; each compared with a space-time run of the same problem to
1e-9 of max|u| (eps = 1e-12, where the two paths agree to round-off). ``auto`` takes the
tensor path for the default scene and the space-time path under each condition that does
not separate, naming it in the JSON.
"""

import importlib.util
import json

import numpy as np
import pytest

from app.wave import execute, main
from tests.conftest import REPO, read_series, run_module
from tests.test_wave import read_xdmf_field

CASE_1D = ["--degree", 2, "--nx", 6, "--elements", 30, "--t-end", 8, "--eps", 1e-12,
           "--force", "sin(x) * t", "--quiet"]
CASE_2D = ["--degree", 1, "--nx", 4, "--ny", 3, "--height", 1.5, "--length", 2,
           "--elements", 12, "--t-end", 1.5, "--eps", 1e-12, "--quiet"]


def files_of(tmp_path, name, args, assembly, *extra):
    """Run the CLI in-process with --xdmf and --json; (series, whole field or None, JSON)."""
    folder = tmp_path / f"{name}-{assembly}"
    folder.mkdir()
    argv = [str(a) for a in args] + ["--assembly", assembly, "--xdmf", str(folder / "u.xdmf"),
                                     "--json", str(folder / "r.json"), *map(str, extra)]
    assert main(argv) == 0
    whole = folder / "u.xdmf"
    return (read_series(folder / "u-series.h5"),
            read_xdmf_field(whole) if whole.exists() else None,
            json.loads((folder / "r.json").read_text()))


def assert_same_series(reference, result):
    """The same points and times (to round-off) and values to 1e-9 of max|u|."""
    (points, times, rows), (points_b, times_b, rows_b) = reference, result
    # one mesh written by both paths' one writer: the same coordinates, bit for bit
    assert points.shape == points_b.shape and np.array_equal(points, points_b)
    assert times.shape == times_b.shape and len(rows_b) == len(times_b)
    assert np.allclose(times, times_b, rtol=0, atol=1e-12 * times[-1])
    assert rows.shape == rows_b.shape
    assert np.abs(rows - rows_b).max() <= 1e-9 * np.abs(rows).max()


@pytest.mark.parametrize("name, args, levels", [("1d", CASE_1D, 2 * 30 + 1),
                                                ("2d", CASE_2D, 12 + 1)])
def test_series_and_whole_field_equal_the_space_time_run(tmp_path, name, args, levels):
    series, field, report = files_of(tmp_path, name, args, "spacetime")
    series_t, field_t, report_t = files_of(tmp_path, name, args, "tensor")
    assert report["assembly"] == "spacetime" and report_t["assembly"] == "tensor"
    assert len(series[1]) == levels  # k x elements + 1
    assert_same_series(series, series_t)
    (points, cells, u), (points_t, cells_t, u_t) = field, field_t
    assert points.shape == points_t.shape and [c.data.shape for c in cells] == \
        [c.data.shape for c in cells_t]
    # the same vertices (x, t), possibly numbered otherwise: compare in sorted order
    order, order_t = (np.lexsort(p[:, ::-1].T) for p in (points, points_t))
    assert np.allclose(points[order], points_t[order_t], rtol=0, atol=1e-12)
    assert np.abs(u[order] - u_t[order_t]).max() <= 1e-9 * np.abs(u).max()
    # and the whole field's last level is the series' last
    top = np.isclose(points_t[:, -1], series[1][-1], rtol=0, atol=1e-12)
    x = points_t[top, 0] if name == "1d" else None
    if x is not None:
        assert np.allclose(u_t[top][np.argsort(x)], series_t[2][-1], rtol=0,
                           atol=1e-12 * np.abs(u).max())


def test_tensor_slabs_series_equals_the_space_time_slabs(tmp_path):
    """In slabs (asked for with --assembly tensor) the series and the whole field written
    slab by slab (app/io/series.py): those of the space-time path's slabs."""
    series, field, _ = files_of(tmp_path, "slabs", CASE_1D, "spacetime", "--slabs", 4)
    series_t, field_t, report = files_of(tmp_path, "slabs", CASE_1D, "tensor", "--slabs", 4)
    assert report["slabs"] == 4
    assert_same_series(series, series_t)
    (points, cells, u), (points_t, cells_t, u_t) = field, field_t
    assert np.array_equal(points, points_t) and np.array_equal(cells[0].data, cells_t[0].data)
    assert np.abs(u - u_t).max() <= 1e-9 * np.abs(u).max()


@pytest.mark.parametrize("args, drawer", [(CASE_1D, "plot_spacetime"),
                                          (CASE_2D, "plot_snapshots")])
def test_plot_is_drawn_from_the_same_field(tmp_path, monkeypatch, args, drawer):
    """What the plot function is handed: the same times and values from both paths."""
    import app.cli.wave_output  # where the run's outputs look the drawer up

    handed = {}

    def capture(path, title, *arrays):
        handed[assembly] = arrays

    monkeypatch.setattr(app.cli.wave_output, drawer, capture)
    for assembly in ("spacetime", "tensor"):
        assert main([str(a) for a in args] + ["--assembly", assembly,
                                              "--plot", str(tmp_path / f"{assembly}.png")]) == 0
    reference, result = handed["spacetime"], handed["tensor"]
    if drawer == "plot_spacetime":  # x, t, field, final u, exact profile
        for a, b in zip(reference[:4], result[:4]):
            assert a.shape == b.shape
            assert np.abs(a - b).max() <= 1e-9 * np.abs(reference[2]).max()
        assert len(reference[1]) == 61
    else:  # x, y, panels (label, values, shared scale)
        panels, panels_t = reference[2], result[2]
        assert [p[0] for p in panels] == [p[0] for p in panels_t] and len(panels) >= 6
        scale = max(np.abs(p[1]).max() for p in panels)
        for (_, a, _), (_, b, _) in zip(panels, panels_t):
            assert np.abs(a - b).max() <= 1e-9 * scale


def example(name):
    """A script of examples/ as a module."""
    spec = importlib.util.spec_from_file_location(name, REPO / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FAST = ["--nx", 4, "--elements", 30, "--t-end", 2, "--quiet"]


@pytest.mark.parametrize("extra, assembly, reason", [
    ([], "tensor", "auto: the problem separates"),
    (["--slabs", 3], "spacetime", "auto: slabs asked (--slabs)"),
    (["--slab-length", 1.0], "spacetime", "auto: slabs asked (--slab-length)"),
    (["--handoff", "residual", "--slabs", 3], "spacetime", "auto: --handoff residual"),
    (["--petsc-option", "pc_factor_mat_ordering_type=nd"], "spacetime",
     "auto: --petsc-option"),
    (["--assembly", "tensor"], "tensor", "asked for (--assembly tensor)"),
    (["--assembly", "spacetime"], "spacetime", "asked for (--assembly spacetime)"),
])
def test_auto_picks_the_path_and_says_why(tmp_path, extra, assembly, reason):
    path = tmp_path / "r.json"
    assert main([str(a) for a in FAST + extra] + ["--json", str(path)]) == 0
    report = json.loads(path.read_text())
    assert report["assembly"] == assembly and report["assembly_reason"].startswith(reason)
    assert ("later_elements" in report) == (assembly == "tensor")


def test_auto_takes_spacetime_for_a_mesh_file(tmp_path):
    from tests.test_mesh_file import gmsh_rectangle

    path = gmsh_rectangle(tmp_path / "r.msh", nx=3, ny=2)
    _, result = execute(["--mesh", str(path), "--elements", 20, "--t-end", 1, "--quiet"])
    assert result.report["assembly"] == "spacetime"
    assert result.report["assembly_reason"] == "auto: a mesh file of quadrilaterals (--mesh); " \
                                               f"2D, the quadrilateral cells of {path}"


@pytest.mark.parametrize("script, argv, reason", [
    ("klein_gordon", FAST, "auto: a script's own space-time forms; 1D, a uniform mesh in x"),
    ("elastodynamics", ["--nx", 2, "--ny", 2, "--height", 1, "--elements", 10, "--t-end",
                        0.5, "--quiet"], "auto: a script's own problem; 2D, a uniform mesh in "
                                         "(x, y)"),
])
def test_auto_takes_spacetime_for_a_scripts_forms_or_problem(tmp_path, script, argv, reason):
    path = tmp_path / "r.json"
    assert example(script).main([str(a) for a in argv] + ["--json", str(path)]) == 0
    report = json.loads(path.read_text())
    assert report["assembly"] == "spacetime" and report["assembly_reason"] == reason


def test_tensor_with_a_scripts_forms_is_one_line(tmp_path):
    done = run_module("examples.klein_gordon", "--assembly", "tensor", "--json",
                      tmp_path / "r.json", cwd=REPO)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "--assembly" in lines[0] and "own forms" in lines[0]
    assert not (tmp_path / "r.json").exists()


@pytest.mark.mpi
def test_two_ranks_write_the_serial_space_time_files(tmp_path):
    """The tensor run on 2 ranks (each rank's levels gathered into the series by rank 0,
    the whole field written collectively) writes the serial space-time run's files."""
    series, field, _ = files_of(tmp_path, "serial", CASE_2D, "spacetime")
    folder = tmp_path / "parallel"
    folder.mkdir()
    done = run_module("app.wave", *CASE_2D, "--assembly", "tensor", "--xdmf",
                      folder / "u.xdmf", ranks=2)
    assert done.returncode == 0, done.stderr
    assert_same_series(series, read_series(folder / "u-series.h5"))
    (points, _, u), (points_p, _, u_p) = field, read_xdmf_field(folder / "u.xdmf")
    order, order_p = (np.lexsort(p[:, ::-1].T) for p in (points, points_p))
    assert np.allclose(points[order], points_p[order_p], rtol=0, atol=1e-12)
    assert np.abs(u[order] - u_p[order_p]).max() <= 1e-9 * np.abs(u).max()
