"""The u(x) XDMF time series (app/io/series.py): read back with h5py and with meshio.

Its times are the run's time levels (computed here from the uniform axis), in order; its
values at T are the final CSV's u, at t = 0 the initial displacement; 2 ranks and slabs
write the series of the serial whole-domain run. The time estimate counts the series.
"""

import numpy as np
import pytest

from app.wave import main
from tests.conftest import assert_same_to_round_off, read_series, run_module
from tests.test_wave import read_csv

# a pulse on [0, 20], Q2 on 10 cells; 6 elements of 1/6 on [0, 1]: the times k/12 are no
# short decimals, so that a rounded time value shows
PULSE_1D = ["--length", 20, "--u0", "exp(-(x - 10)**2/2)", "--v0", "0", "--left", "free",
            "--right", "free", "--degree", 2, "--nx", 10, "--t-end", 1, "--elements", 6,
            "--dt-first", 1 / 6, "--eps", 1e-12]
LEVELS_1D = np.linspace(0.0, 1.0, 2 * 6 + 1)
# a standing mode on [0, 2] x [0, 1] with fixed sides, Q2 on 2 x 2 cells, 4 elements of 1/12
LENGTH, HEIGHT = 2.0, 1.0
MODE_2D = "sin(pi*x/2)*sin(pi*y)"
STANDING_2D = ["--length", LENGTH, "--height", HEIGHT, "--u0", MODE_2D, "--v0", "0",
               "--left", 0, "--right", 0, "--bottom", 0, "--top", 0, "--degree", 2,
               "--nx", 2, "--ny", 2, "--t-end", 1 / 3, "--elements", 4, "--dt-first", 1 / 12,
               "--eps", 1e-12]
LEVELS_2D = np.linspace(0.0, 1 / 3, 2 * 4 + 1)


def series_run(args, folder, ranks=None):
    """Run with --xdmf and --final-csv into ``folder``; (h5py's points, times, values),
    meshio's (points, cells, [(t, u)]), the final CSV rows and the series' XDMF text."""
    import meshio

    folder.mkdir(exist_ok=True)
    argv = [*map(str, args), "--xdmf", str(folder / "u.xdmf"), "--final-csv",
            str(folder / "final.csv"), "--quiet"]
    if ranks is None:
        assert main(argv) == 0
    else:
        result = run_module("app.wave", *argv, ranks=ranks)
        assert result.returncode == 0, result.stderr
    with meshio.xdmf.TimeSeriesReader(folder / "u-series.xdmf") as reader:
        points, cells = reader.read_points_cells()
        steps = [reader.read_data(k) for k in range(reader.num_steps)]
    read = [(t, data["u"].ravel()) for t, data, _ in steps]
    return (read_series(folder / "u-series.h5"), (points, cells, read),
            read_csv(folder / "final.csv")[1], (folder / "u-series.xdmf").read_text())


def assert_same_in_both_readers(h5, xdmf):
    """meshio (through the XDMF text) reads what h5py reads (the HDF5 datasets in order):
    equal, since both return the doubles the file holds."""
    (points, times, values), (mesh_points, _, steps) = h5, xdmf
    assert np.array_equal(mesh_points, points)
    assert len(steps) == len(times)
    assert np.array_equal([t for t, _ in steps], times)
    assert np.array_equal(np.array([u for _, u in steps]), values)


def test_1d_series_holds_every_level_in_order(tmp_path):
    h5, xdmf, final, _ = series_run(PULSE_1D, tmp_path / "whole")
    points, times, values = h5
    assert_same_in_both_readers(h5, xdmf)
    # levels <= 1 by the app's and the test's arithmetic (a few roundings, ulp 2.2e-16)
    assert np.allclose(times, LEVELS_1D, rtol=0, atol=1e-14)  # measured 2e-16
    x = points[:, 0]
    assert np.allclose(np.sort(x), np.linspace(0.0, 20.0, 21), rtol=0, atol=1e-13)
    assert np.array_equal(points[:, 1], np.zeros(21))
    (block,) = xdmf[1]
    # 20 intervals, each between neighbouring nodes (spacing h / k = 1)
    assert block.type == "line" and len(block.data) == 20
    assert np.allclose(np.abs(np.diff(x[block.data], axis=1)), 1.0, rtol=0, atol=1e-13)
    order = np.argsort(x)
    # the last level and the final CSV are the same doubles (repr() round-trips)
    assert np.array_equal(values[-1][order], final[:, 1])
    # the initial displacement at the nodes (measured: exactly)
    assert np.abs(values[0] - np.exp(-(x - 10) ** 2 / 2)).max() < 1e-14


def quad_areas(points, cells):
    """Signed areas of quadrilaterals (shoelace): positive when counter-clockwise."""
    x, y = points[cells, 0], points[cells, 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)


def test_2d_series_holds_every_level_on_quadrilaterals(tmp_path):
    h5, xdmf, final, _ = series_run(STANDING_2D, tmp_path / "whole")
    points, times, values = h5
    assert_same_in_both_readers(h5, xdmf)
    assert np.allclose(times, LEVELS_2D, rtol=0, atol=1e-14)
    (block,) = xdmf[1]
    # 4 x 4 quadrilaterals of 0.5 x 0.25 through the Q2 nodes, counter-clockwise
    assert block.type == "quad" and len(block.data) == 16
    assert np.allclose(quad_areas(points, block.data), 0.125, rtol=0, atol=1e-14)
    order = np.lexsort((points[:, 0], points[:, 1]))  # the CSV's: by y, then x
    assert np.allclose(points[order], final[:, :2], rtol=0, atol=1e-14)
    assert np.array_equal(values[-1][order], final[:, 2])
    x, y = points[:, 0], points[:, 1]
    exact = np.sin(np.pi * x / LENGTH) * np.sin(np.pi * y / HEIGHT)
    assert np.abs(values[0] - exact).max() < 1e-14  # measured 3e-16


def test_slabs_write_the_whole_domain_series(tmp_path):
    whole = series_run(PULSE_1D, tmp_path / "whole")[0]
    sliced, _, final, _ = series_run([*PULSE_1D, "--slabs", 3], tmp_path / "slabs")
    assert np.array_equal(sliced[0], whole[0])
    # a slab's times are its mesh's plus its offset: a few roundings of levels <= 1 (ulp
    # 2.2e-16) apart from the whole run's, no transcendental function
    assert np.allclose(sliced[1], whole[1], rtol=0, atol=1e-15)
    assert_same_to_round_off(whole[2], sliced[2], relative=1e-13)  # measured 6e-15
    assert np.array_equal(sliced[2][-1][np.argsort(sliced[0][:, 0])], final[:, 1])


@pytest.mark.mpi
@pytest.mark.parametrize("assembly", ["spacetime", "tensor"])
def test_two_ranks_write_the_serial_series(assembly, tmp_path):
    """Both PWR paths gather their levels differently (the space-time grid, the tensor
    path's levels): the series' file is the same on 1 and 2 ranks."""
    args = [*STANDING_2D, "--assembly", assembly]
    serial, _, _, text = series_run(args, tmp_path / "serial")
    parallel, _, _, parallel_text = series_run(args, tmp_path / "parallel", ranks=2)
    # points and times are copies (geometry, the level axis): the same bits on 1 and 2 ranks
    assert np.array_equal(parallel[0], serial[0]) and np.array_equal(parallel[1], serial[1])
    assert_same_to_round_off(serial[2], parallel[2], relative=1e-13)  # measured 8e-15
    assert parallel_text == text  # the same mesh, times and datasets


@pytest.mark.parametrize("ny", [None, 5])
def test_the_time_estimate_counts_the_series(ny):
    """With --xdmf the estimate grows by the series' measured cost a level and a value
    (app/checks/guards.py), over the run's levels and spatial nodes, whole domain and slabs."""
    from app.checks.guards import SERIES_SECONDS_PER_LEVEL, SERIES_SECONDS_PER_VALUE, wave_budget

    values = {"degree": 3, "nx": 40, "ny": ny, "height": ny and 1.0, "mesh": None,
              "elements": 1000, "method": "pwr", "slab_length": None, "t_end": 10.0}
    levels = 3 * 1000 + 1
    nodes = (3 * 40 + 1) * (3 * ny + 1 if ny else 1)
    series = levels * (SERIES_SECONDS_PER_LEVEL + SERIES_SECONDS_PER_VALUE * nodes)
    for slabs in (None, 10):
        plain = wave_budget({**values, "slabs": slabs, "xdmf": None})[1]
        with_series = wave_budget({**values, "slabs": slabs, "xdmf": "u.xdmf"})[1]
        assert with_series - plain == pytest.approx(series, rel=1e-9)


def field_of(path):
    """(points, cells, u) of a space-time field's XDMF file, read by meshio, the points
    (and u with them) sorted by their coordinates, the last first."""
    from tests.test_wave import read_xdmf_field

    points, cells, u = read_xdmf_field(path)
    order = np.lexsort(points.T)
    return points[order], cells, u[order]


@pytest.mark.parametrize("args, cell, corners", [(PULSE_1D, "quad", 4),
                                                 (STANDING_2D, "hexahedron", 8)])
@pytest.mark.parametrize("assembly", ["spacetime", "tensor"])
def test_slabs_write_the_named_field_too(args, cell, corners, assembly, tmp_path):
    """--xdmf FILE.xdmf in slabs writes FILE.xdmf (before: only the series), slab by slab:
    the whole domain's field (DOLFINx's file of the refined mesh) point for point, on
    the same number of cells, each cell's corners neighbours in x (and y) and t."""
    run = [*args, "--assembly", assembly]
    series_run(run, tmp_path / "whole")
    series_run([*run, "--slabs", 3], tmp_path / "slabs")
    whole = field_of(tmp_path / "whole" / "u.xdmf")
    points, cells, u = field_of(tmp_path / "slabs" / "u.xdmf")
    assert np.allclose(points, whole[0], rtol=0, atol=1e-13)
    assert_same_to_round_off(whole[2], u, relative=1e-12)
    (block,) = cells
    assert block.type == cell and block.data.shape == (len(whole[1][0].data), corners)
    # the cells tile the domain: axis-aligned boxes of positive size whose sizes add up
    # to L T (L H T), the quadrilaterals counter-clockwise in (x, t)
    from tests.test_wave import read_xdmf_field

    at = read_xdmf_field(tmp_path / "slabs" / "u.xdmf")[0]
    sizes = np.prod(np.ptp(at[block.data], axis=1), axis=1)
    domain = np.prod(np.ptp(points, axis=0))
    assert np.all(sizes > 0) and np.sum(sizes) == pytest.approx(domain, rel=1e-12)
    if corners == 4:
        assert np.allclose(quad_areas(at, block.data), sizes, rtol=1e-12, atol=0)
