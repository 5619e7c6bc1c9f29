"""--adapt on the rectangle and the box in quadrilaterals and hexahedra: graded meshes that are
products of graded point sets, nested in the fine grid (app/adapt/nested.py, app/adapt/adapt.py).

Against independent figures: the matrices DOLFINx assembles on the graded quadrilateral mesh
itself; the uniform tensor run where every block is fine; the interval's run for a plane
pulse, which a product mesh must repeat along x (its remeshes, its meshes times the node
lines across, its u); the uniform run on an off-centre pulse; the serial run under
mpirun -n 2; the run that looks at every slab boundary.
"""

import numpy as np
import pytest
from mpi4py import MPI

from app.cli.wave_options import expression_variables
from app.common.timing import Phases
from app.inputs.options import resolve
from app.wave import OPTIONS, PROG, execute
from tests.conftest import serial_and_two_ranks

# a plane pulse moving right through one-element slabs (the interval's MOVING of
# tests/test_adapt_nested.py, shorter), and its rectangle and box of free sides
PLANE = ["--length", 30, "--u0", "exp(-(x - 8)**2)", "--v0", "2*(x - 8)*exp(-(x - 8)**2)",
         "--exact", "exp(-(x - 8 - t)**2)", "--t-end", 16, "--nx", 120, "--degree", 2,
         "--elements", 80, "--slabs", 80, "--stabilization", "projection", "--quiet",
         "--eps", 1e-12, "--adapt", "--adapt-coarse", 4, "--adapt-threshold", 1e-3,
         "--adapt-margin", 2]
ACROSS = {2: ["--height", 1, "--ny", 2], 3: ["--height", 1, "--ny", 2, "--depth", 0.5,
                                             "--nz", 1]}
# an off-centre pulse in a long rectangle: a cross of fine bands, x's and y's
OFF_CENTRE = ["--length", 24, "--height", 8, "--nx", 48, "--ny", 16, "--degree", 2,
              "--u0", "exp(-2*((x - 5)**2 + (y - 3)**2))", "--t-end", 2.5, "--elements", 25,
              "--quiet", "--eps", 1e-12]
ADAPT = ["--adapt", "--slabs", 25, "--adapt-coarse", 2, "--adapt-margin", 1]


def run(*args):
    return execute([str(a) for a in args])[1]


def _by_position(points):
    """The order of positions (rows x, y (, z)) sorted x fastest, rounded to 1e-9."""
    rounded = np.round(np.asarray(points).reshape(len(points), -1), 9)
    return np.lexsort(rounded.T)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_nested_operators_are_dolfinx_on_the_graded_quadrilaterals(k):
    """P^T M P and P^T K P on a product of graded point sets against the mass and stiffness
    matrices DOLFINx assembles on that quadrilateral mesh itself, DOFs matched by position:
    to round-off."""
    from app.adapt.nested import FineGrid, NestedMesh
    from app.common.compat import create_mesh
    from app.problems.semidiscrete import semidiscrete_wave
    from app.tensor.tensor_wave import fine_space_keys, load_degrees, tensor_stepper

    argv = ["--length", 12, "--nx", 12, "--height", 3, "--ny", 6, "--degree", k,
            "--u0", "exp(-(x - 6)**2)", "--alpha", 1.5, "--quiet"]
    values = resolve(OPTIONS, [str(a) for a in argv], PROG, "", "wave",
                     variables=expression_variables)
    degrees = load_degrees(values)
    grid = FineGrid(values, MPI.COMM_SELF, 0.0, Phases(), degrees, fine_space_keys)
    xs, ys = np.array([0.0, 2.0, 4.0, 5.0, 6.0, 7.0, 8.0, 12.0]), np.array([0.0, 1.0, 1.5,
                                                                              3.0])
    nested = NestedMesh(grid, 0.0, Phases(), lambda system, given: tensor_stepper(
        values, MPI.COMM_SELF, system, degrees, given=given), (xs, ys))
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    points = np.column_stack([X.ravel(), Y.ravel()])
    number = np.arange(len(points)).reshape(len(xs), len(ys))
    cells = np.column_stack([number[:-1, :-1].ravel(), number[1:, :-1].ravel(),
                             number[:-1, 1:].ravel(), number[1:, 1:].ravel()])
    mesh = create_mesh(MPI.COMM_SELF, cells, points, "quadrilateral")
    graded = semidiscrete_wave(values, MPI.COMM_SELF, 0.0, Phases(), mesh=mesh)
    ours, theirs = (_by_position(s.coordinates) for s in (nested.system, graded))
    assert nested.system.coordinates[ours] == pytest.approx(graded.coordinates[theirs],
                                                            abs=1e-12)
    assert nested.positions == len(theirs) == (7 * k + 1) * (3 * k + 1)
    for mine, dolfinx in ((nested.system.M, graded.M), (nested.system.K, graded.K)):
        rows = mine.getSize()[0]
        a = mine.getValues(range(rows), range(rows))[np.ix_(ours, ours)]
        b = dolfinx.getValues(range(rows), range(rows))[np.ix_(theirs, theirs)]
        assert np.abs(a - b).max() < 1e-13 * np.abs(b).max()
        assert np.abs(b).max() > 0.05  # not two empty matrices
    nested.destroy()
    grid.destroy()


@pytest.mark.parametrize("dimension", [2, 3])
def test_every_block_marked_is_the_uniform_run(dimension):
    """--adapt-threshold 0 keeps the fine grid for the whole run: the uniform tensor run's
    u and v at T and errors, to round-off (PtAP's sums in another order)."""
    box = [*PLANE[:PLANE.index("--slabs")], "--quiet", "--eps", 1e-12, "--stabilization",
           "projection", "--elements", 20, "--t-end", 4, *ACROSS[dimension]]
    uniform = run(*box)
    adaptive = run(*box, "--adapt", "--slabs", 20, "--adapt-threshold", 0)
    order = _by_position(uniform.x_levels)
    assert np.array_equal(order, _by_position(adaptive.x_levels))
    for mine, theirs in ((adaptive.u_final, uniform.u_final),
                         (adaptive.v_final, uniform.v_final)):
        assert np.abs(mine[..., order] - theirs[..., order]).max() < \
            1e-10 * np.abs(theirs).max()
    report = adaptive.report
    assert report["dofs_per_slab"] == [len(order)] * 20 and report["remeshes"] == 0
    assert report["l2_error"] == pytest.approx(uniform.report["l2_error"], rel=1e-9)


@pytest.mark.parametrize("dimension", [2, 3])
def test_a_plane_pulse_is_the_interval_run_across(dimension):
    """The plane pulse on a rectangle (a box) of free sides is the interval's solution at
    every y (z): the x blocks marked, hence the remeshes, are the interval run's, every
    mesh is the interval's times the k n + 1 fine node lines across (one block, hot), and
    u at T is the interval's to 1e-9 of its maximum."""
    line = run(*PLANE)
    product = run(*PLANE, *ACROSS[dimension])
    across = 5 if dimension == 2 else 5 * 3
    assert product.report["remeshes"] > 2  # the pulse moves 16 over margins of 2
    assert product.report["remesh_times"] == line.report["remesh_times"]
    assert product.report["dofs_per_slab"] == [n * across for n in
                                               line.report["dofs_per_slab"]]
    x = product.x_levels[:, 0]
    found = np.interp(x, line.x_levels, line.u_final[0])  # at the interval's own nodes
    assert np.isin(np.round(x, 9), np.round(line.x_levels, 9)).all()
    assert np.abs(product.u_final[0] - found).max() < 1e-9 * np.abs(line.u_final).max()
    assert product.report["max_error_final"] == pytest.approx(
        line.report["max_error_final"], rel=1e-6)


def test_an_off_centre_pulse_keeps_the_uniform_run_on_fewer_dofs():
    """An off-centre pulse, fine where it is in x and in y: u at T within 1e-5 of the
    maximum of the uniform run's at the graded nodes (measured 1.0e-6: the threshold's
    1e-4 neglected), on fewer DOFs a slab (measured 0.71-0.79 of uniform), with new meshes
    on the way."""
    uniform = run(*OFF_CENTRE)
    adaptive = run(*OFF_CENTRE, *ADAPT)
    keys = {tuple(p): i for i, p in enumerate(np.round(uniform.x_levels, 9).tolist())}
    at = np.array([keys[tuple(p)] for p in np.round(adaptive.x_levels, 9).tolist()])
    scale = np.abs(uniform.u_final).max()
    assert np.abs(adaptive.u_final[0] - uniform.u_final[0][at]).max() < 1e-5 * scale
    report = adaptive.report
    assert 0.5 * len(keys) < min(report["dofs_per_slab"])
    assert max(report["dofs_per_slab"]) < 0.85 * len(keys)
    assert report["remeshes"] >= 1 and max(report["handoff_error"]) < 1e-6


def test_skipped_looks_are_the_run_that_looks_every_slab_across(monkeypatch):
    """The slack along each axis skips looks on the rectangle as on the interval: the same
    remeshes, meshes and u at T as a run that looks at every slab boundary."""
    import app.adapt.adapt as adapt

    skipping = run(*OFF_CENTRE, *ADAPT)
    looks = []
    original = adapt._marked
    monkeypatch.setattr(adapt, "_marked", lambda *a: looks.append(1) or original(*a))
    monkeypatch.setattr(adapt, "fine_slack", lambda *args: 0.0)
    every = run(*OFF_CENTRE, *ADAPT)
    assert skipping.report["remesh_times"] == every.report["remesh_times"]
    assert skipping.report["dofs_per_slab"] == every.report["dofs_per_slab"]
    assert np.abs(skipping.u_final - every.u_final).max() == 0.0
    assert len(looks) >= 24


def test_series_and_plot_on_the_graded_quadrilaterals(tmp_path):
    """The u(x, y) series: every level on the quadrilaterals its XDMF names, their vertices
    the level's mesh's nodes (as many as its slab's DOFs), covering the rectangle (areas sum
    to 192); the last level the final CSV's u; the plot is drawn."""
    import json
    import xml.etree.ElementTree as ET

    import h5py

    from app.wave import main
    from tests.conftest import png_pixels

    main([*map(str, OFF_CENTRE + ADAPT), "--xdmf", tmp_path / "u.xdmf", "--final-csv",
          tmp_path / "u.csv", "--json", tmp_path / "u.json", "--plot", tmp_path / "u.png"])
    report = json.loads((tmp_path / "u.json").read_text())
    levels = ET.parse(tmp_path / "u.xdmf").getroot().findall(".//Grid/Grid")
    assert len(levels) == 2 * 25 + 1
    sizes = []
    with h5py.File(tmp_path / "u.h5") as h5:
        for level in levels:
            assert level.find("Topology").get("TopologyType") == "Quadrilateral"
            items = [item.text.split(":")[1] for item in level.iter("DataItem")]
            cells, points, u = (h5[name][:] for name in items)  # Topology, Geometry, u
            a, b, c, d = (points[cells[:, i], :2] for i in range(4))
            area = 0.5 * np.abs(np.cross(c - a, d - b))
            assert area.sum() == pytest.approx(192.0, rel=1e-12) and area.min() > 0
            sizes.append(len(points))
    assert sizes[1::2] == report["dofs_per_slab"]  # a level at each element's middle
    rows = np.loadtxt(tmp_path / "u.csv", delimiter=",", skiprows=1)
    mine, theirs = _by_position(points[:, :2]), _by_position(rows[:, :2])
    assert points[mine, :2] == pytest.approx(rows[theirs, :2], rel=0, abs=1e-12)
    assert np.abs(u.ravel()[mine] - rows[theirs, 2]).max() < 1e-12
    png_pixels(tmp_path / "u.png", 1100)


@pytest.mark.mpi
def test_two_ranks_give_the_serial_run(tmp_path):
    serial, rows, report = serial_and_two_ranks([*OFF_CENTRE, *ADAPT], tmp_path)
    scale = np.abs(serial.u_final).max()
    mine, theirs = _by_position(serial.x_levels), _by_position(rows[:, :2])
    assert rows[theirs, :2] == pytest.approx(serial.x_levels[mine], rel=0, abs=1e-12)
    assert np.abs(rows[theirs, 2] - serial.u_final[0][mine]).max() < 1e-9 * scale
    assert report["dofs_per_slab"] == serial.report["dofs_per_slab"]
    assert report["remesh_times"] == serial.report["remesh_times"]
    assert len(set(report["dofs_per_slab"])) > 1  # the mesh changed on the way


@pytest.mark.parametrize("cells, k", [([12], 1), ([12], 3), ([6, 4], 2), ([3, 2, 2], 2)])
def test_the_fine_grid_count_is_petsc_s(cells, k):
    """The guard's nonzeros of a fine-grid matrix against PETSc's own count of the
    assembled mass matrix (Mat.getInfo), in 1D, 2D and 3D."""
    from app.checks.guards import tensor_grid_entries
    from app.problems.semidiscrete import semidiscrete_wave

    argv = ["--degree", k, "--quiet"]
    for key, side, n in zip(("nx", "ny", "nz"), ("length", "height", "depth"), cells):
        argv += [f"--{key}", n, f"--{side}", n]
    values = resolve(OPTIONS, [str(a) for a in argv], PROG, "", "wave",
                     variables=expression_variables)
    system = semidiscrete_wave(values, MPI.COMM_SELF, 0.0, Phases())
    assert tensor_grid_entries(cells, k) == int(system.M.getInfo()["nz_used"]) == \
        int(system.K.getInfo()["nz_used"])


def test_a_fine_grid_that_does_not_fit_is_refused_in_one_line(monkeypatch):
    """--adapt whose fine grid's matrices alone exceed the memory: one line naming --nx and
    the fine grid, before any work (the plain guard would name the factors)."""
    import app.checks.guards as guards
    from app.common.errors import InputError

    argv = [*OFF_CENTRE, *ADAPT]
    values = resolve(OPTIONS, [str(a) for a in argv], PROG, "", "wave",
                     variables=expression_variables)
    values["assembly"], values["adapt_cells"] = "tensor", "quadrilateral"
    need = guards.BASE_BYTES + guards.fine_grid_bytes(values)
    monkeypatch.setattr(guards, "available_bytes", lambda: need / 0.9 * 0.99)
    with pytest.raises(InputError) as refused:
        guards.check_wave_size(values, 1, 1, 1)
    assert refused.value.key == "nx" and "fine grid: its matrices alone" in str(refused.value)
    monkeypatch.setattr(guards, "available_bytes", lambda: need / 0.9 * 1.01)
    with pytest.raises(InputError) as refused:  # they fit; the factors' guard still holds
        guards.check_wave_size(values, 1, 1, 1)
    assert "fine grid" not in str(refused.value)


@pytest.mark.parametrize("argv", [["--nx", 40, "--length", 10, "--degree", 2],
                                  ["--nx", 24, "--ny", 12, "--length", 6, "--height", 3,
                                   "--degree", 2],
                                  ["--nx", 8, "--ny", 4, "--nz", 4, "--length", 4, "--height",
                                   2, "--depth", 2, "--degree", 1]])
def test_the_guard_s_bytes_bound_what_a_nested_run_holds(argv):
    """fine_grid_bytes against 12 bytes an entry of the matrices a nested run holds (the
    fine M and K, P, the graded P^T M P and P^T K P), counted by PETSc: above them for a
    mesh fine everywhere (the most a run holds; measured 1.09-1.13x) and below 1.25x."""
    from app.adapt.nested import FineGrid, NestedMesh
    from app.checks.guards import MATRIX_BYTES_PER_ENTRY, fine_grid_bytes
    from app.tensor.tensor_wave import fine_space_keys, load_degrees, tensor_stepper

    values = resolve(OPTIONS, [str(a) for a in [*argv, "--quiet", "--u0", "exp(-x**2)"]],
                     PROG, "", "wave", variables=expression_variables)
    degrees = load_degrees(values)
    grid = FineGrid(values, MPI.COMM_SELF, 0.0, Phases(), degrees, fine_space_keys)
    axes = tuple(np.linspace(0, e, n + 1) for e, n in zip(grid.extents, grid.cells))
    nested = NestedMesh(grid, 0.0, Phases(), lambda system, given: tensor_stepper(
        values, MPI.COMM_SELF, system, degrees, given=given),
        axes[0] if len(axes) == 1 else axes)
    held = MATRIX_BYTES_PER_ENTRY * sum(
        A.getInfo()["nz_used"] for A in (grid.system.M, grid.system.K, nested.P,
                                         nested.system.M, nested.system.K))
    assert held <= fine_grid_bytes(values) < 1.25 * held
    nested.destroy()
    grid.destroy()


@pytest.mark.mpi
def test_two_ranks_give_the_serial_run_in_the_box(tmp_path):
    """A plane pulse along a bar of 48 x 2 x 2 hexahedra: the serial meshes, remesh times
    and u at T under mpirun -n 2 (measured 6e-11 of max |u|)."""
    argv = ["--length", 12, "--height", 1, "--depth", 1, "--nx", 48, "--ny", 2, "--nz", 2,
            "--u0", "exp(-(x - 4)**2)", "--v0", "2*(x - 4)*exp(-(x - 4)**2)", "--t-end", 4,
            "--degree", 2, "--elements", 60, "--slabs", 60, "--adapt", "--adapt-coarse", 4,
            "--adapt-margin", 1, "--quiet", "--exact", "none"]
    serial, rows, report = serial_and_two_ranks(argv, tmp_path)
    mine, theirs = _by_position(serial.x_levels), _by_position(rows[:, :3])
    assert rows[theirs, :3] == pytest.approx(serial.x_levels[mine], rel=0, abs=1e-12)
    assert np.abs(rows[theirs, 3] - serial.u_final[0][mine]).max() < \
        1e-9 * np.abs(serial.u_final).max()
    assert report["remesh_times"] == serial.report["remesh_times"]
    assert report["dofs_per_slab"] == serial.report["dofs_per_slab"]
    assert report["remeshes"] >= 1
