"""--adapt on the rectangle: graded triangle meshes of their own a slab (app/adapt/adapt.py,
app/adapt/adapt_triangles.py).

Against independent figures: the blocks a hand count marks, DOLFINx's own uniform
triangle mesh for a wholly marked rectangle, the refined cells' areas, polynomials the
transfers must carry exactly and a hat function's energy by hand, the uniform run on a
Gmsh file of the same triangles when every block is fine, d'Alembert's solution's L2 rate
when the meshes are refined together, and the serial run under mpirun -n 2.
"""

import numpy as np
import pytest
from mpi4py import MPI

from tests.conftest import ADAPT_EVERY_SLAB, serial_and_two_ranks

TRIANGLES = ["--adapt-cells", "triangle"]  # the graded meshes this file is about

# a plane pulse across a strip four times as long as it travels by T
PULSE = ["--u0", "exp(-(x - 20)**2/2)",
         "--exact", "0.5*(exp(-(x - t - 20)**2/2) + exp(-(x + t - 20)**2/2))",
         "--t-end", 6, "--slabs", 6, "--quiet", "--eps", 1e-12]
UNIFORM = ["--length", 40, "--height", 2, *PULSE]
STRIP = [*UNIFORM, "--adapt-coarse", 4]


def run(*args, domain=STRIP):
    from app.wave import execute

    return execute([str(a) for a in [*domain, *args]])[1]


def strip_values(**changes):
    """The values the mesh functions read, of an 8 x 2 strip of 32 x 8 cells in blocks of 4."""
    values = {"length": 8.0, "height": 2.0, "nx": 32, "ny": 8, "adapt_coarse": 4,
              "degree": 2}
    values.update(changes)
    return values


def test_blocks_by_hand():
    """Blocks of 1 x 1 on [0, 4] x [0, 2]: a hot point inside one block, a point on the
    border of four, the threshold, the margin in x and in y."""
    from app.adapt.adapt_triangles import mark_blocks_2d

    edges = (np.linspace(0.0, 4.0, 5), np.linspace(0.0, 2.0, 3))
    points = np.array([[2.5, 0.5], [1.0, 1.0], [3.5, 1.5]])
    indicator = np.array([1.0, 0.6, 0.1])
    marked = mark_blocks_2d(points, indicator, edges, 0.5, 0.0)
    expected = np.zeros((2, 4), dtype=bool)
    expected[0, 2] = True                  # (2.5, 0.5)
    expected[0:2, 0:2] = True              # (1, 1) touches four blocks
    assert marked.tolist() == expected.tolist()
    assert mark_blocks_2d(points, indicator, edges, 0.7, 0.0).sum() == 1
    # a margin of 0.5 reaches the neighbours of the one hot block, diagonal ones too
    near = mark_blocks_2d(points, indicator, edges, 0.7, 0.5)
    assert near.tolist() == [[False, True, True, True], [False, True, True, True]]
    assert mark_blocks_2d(points, indicator, edges, 0.0, 0.0).all()
    # a hot block in the top row widens down and left as well
    corner = mark_blocks_2d(np.array([[0.5, 1.5]]), np.ones(1), edges, 0.5, 0.5)
    assert corner.tolist() == [[True, True, False, False], [True, True, False, False]]


def _triangles(mesh):
    """The mesh's owned triangles, each as its sorted corners, on every rank, sorted."""
    from app.common.compat import geometry_nodes

    owned = mesh.topology.index_map(2).size_local
    corners = mesh.geometry.x[:, :2][geometry_nodes(mesh)[:owned]]
    mine = [tuple(sorted(map(tuple, np.round(c, 10).tolist()))) for c in corners]
    return sorted(sum(mesh.comm.allgather(mine), []))


def test_every_block_refined_is_the_fine_grid():
    """All blocks marked: DOLFINx's own triangle mesh of the fine grid, left_right
    diagonals (made directly, no refinement)."""
    import dolfinx.mesh

    from app.adapt.adapt_triangles import refined_rectangle

    values = strip_values()
    mesh = refined_rectangle(MPI.COMM_WORLD, values, np.ones((2, 8), dtype=bool))
    fine = dolfinx.mesh.create_rectangle(MPI.COMM_SELF, [[0, 0], [8, 2]], [32, 8],
                                         dolfinx.mesh.CellType.triangle,
                                         diagonal=dolfinx.mesh.DiagonalType.left_right)
    assert _triangles(mesh) == _triangles(fine)


def test_one_block_refined():
    """One block of 4 x 4 fine squares (h = 0.25) marked: inside it the 32 triangles of
    area h^2 / 2, away from it (beyond one coarse cell) only coarse triangles of area
    (4 h)^2 / 2, and the areas sum to the rectangle's."""
    from app.adapt.adapt_triangles import refined_rectangle

    marked = np.zeros((2, 8), dtype=bool)
    marked[1, 3] = True  # [3, 4] x [1, 2]
    corners = np.array(_triangles(refined_rectangle(MPI.COMM_WORLD, strip_values(), marked)))
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    (bx, by), (cx, cy) = (b - a).T, (c - a).T
    area = 0.5 * np.abs(bx * cy - by * cx)
    middle = corners.mean(axis=1)
    inside = (middle[:, 0] > 3) & (middle[:, 0] < 4) & (middle[:, 1] > 1)
    away = (middle[:, 0] < 2) | (middle[:, 0] > 5)
    assert inside.sum() == 32 and area[inside] == pytest.approx(0.03125, rel=1e-12)
    assert area[away] == pytest.approx(0.5, rel=1e-12)
    assert area.sum() == pytest.approx(16.0, rel=1e-12)


def _meshes(marks, degree):
    """Two _Mesh objects of the strip (8 x 2, blocks of 4 x 4 cells of 0.25) for the
    marked blocks of each of ``marks``."""
    from app.adapt.adapt import _Mesh
    from app.tensor.tensor_wave import load_degrees
    from app.common.timing import Phases
    from app.wave import execute

    values = execute([*map(str, STRIP), "--length", 8, "--nx", 32, "--ny", 8,
                      "--degree", degree, "--elements", 12, "--adapt", *ADAPT_EVERY_SLAB,
                      *TRIANGLES, "--stabilization", "projection", "--exact", "none"])[0]
    return values, [_Mesh(values, MPI.COMM_WORLD, 1.0, Phases(MPI.COMM_WORLD),
                          load_degrees(values), np.array(m)) for m in marks]


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_handoff_carries_polynomials_of_the_degree(degree):
    """u = p(x, y), v = q(x, y) of degree k, in both spaces: the indicator |p| + |q|/a at
    the old DOFs; onto another graded mesh (neither refines the other) u at the new nodes
    is p there, the new reaction M_new q, the reported energy error zero."""
    coarse = [[False, True, False, False, True, False, False, False],
              [False, False, False, False, False, False, True, True]]
    fine = [[True, True, True, False, False, False, False, True],
            [False, False, True, True, False, False, False, False]]
    values, (old, new) = _meshes([coarse, fine], degree)
    p = lambda x: (x[0] - 2 * x[1]) ** degree + 0.5 * x[0] - 1.0  # noqa: E731
    q = lambda x: (0.5 * x[0] + x[1]) ** degree - x[1]  # noqa: E731
    owned = old.stepper.n
    at_old = old.system.V.tabulate_dof_coordinates()[:owned].T
    old.stepper.resume(1.0, p(at_old), _mass(old.system.M, q(at_old)))
    state = old.state(1.0)
    points, indicator = state.indicator(values["alpha"])  # (here: one rank's or all)
    assert indicator == pytest.approx(np.abs(p(points.T)) + np.abs(q(points.T)) /
                                      values["alpha"], rel=1e-10, abs=1e-10)
    error = new.take_over(state, 1.0, "interpolate", values["alpha"])
    at_new = new.system.V.tabulate_dof_coordinates()[:new.stepper.n].T
    scale = np.abs(p(at_new)).max()
    assert np.abs(new.stepper.levels[:, -1] - p(at_new)).max() < 1e-11 * scale
    assert np.abs(new.stepper.reaction - _mass(new.system.M, q(at_new))).max() < \
        1e-11 * np.abs(new.stepper.reaction).max()
    assert error < 1e-11 * scale
    for mesh in (old, new):
        mesh.destroy()


@pytest.mark.parametrize("field", ["v", "u"])
def test_handoff_error_of_a_hat_by_hand(field):
    """P1, the hat of a fine vertex that no coarse mesh has as v (u = 0) or as u (v = 0),
    onto the mesh of no marked block: it is lost, and the energy error is its L2 norm
    sqrt(sum |T| / 6) over the triangles of area h^2 / 2 (h = 0.25) that have the vertex
    as a corner, or a times its gradient's, sqrt(4): 8 corners of 45 degrees add 1/2 each
    to the stiffness' diagonal, or 4 right corners 1 each."""
    marks = [np.ones((2, 8), dtype=bool), np.zeros((2, 8), dtype=bool)]
    values, (old, new) = _meshes(marks, 1)
    around = sum((2.25, 0.75) in corners for corners in _triangles(old.system.V.mesh))
    assert around in (4, 8)  # left_right: a vertex where diagonals meet, or none
    at_old = old.system.V.tabulate_dof_coordinates()[:old.stepper.n]
    hat = (np.abs(at_old[:, 0] - 2.25) < 1e-12) & (np.abs(at_old[:, 1] - 0.75) < 1e-12)
    hat = MPI.COMM_WORLD.allreduce(int(hat.sum())) and hat.astype(float)
    zero = np.zeros(old.stepper.n)
    u, v = (zero, hat) if field == "v" else (hat, zero)
    old.stepper.resume(1.0, u, _mass(old.system.M, v))
    error = new.take_over(old.state(1.0), 1.0, "interpolate", values["alpha"])
    expected = np.sqrt(around * 0.25 ** 2 / 2 / 6) if field == "v" else \
        values["alpha"] * np.sqrt(4.0)
    assert error == pytest.approx(expected, rel=1e-10)
    # zero up to the round-off of a mass solve of a hat of height 1 (condition of M ~ 10)
    assert np.abs(new.stepper.levels[:, -1]).max() == pytest.approx(0.0, abs=1e-13)
    assert np.abs(new.stepper.reaction).max() == pytest.approx(0.0, abs=1e-13)
    for mesh in (old, new):
        mesh.destroy()


def test_error_at_the_vertices_of_the_last_graded_mesh():
    """The report's error at the vertices is over the last mesh's own vertices (DOLFINx's
    refinement of its marked blocks, made again here): not the every-k-th node lines of a
    tensor grid, which a graded mesh is not."""
    from app.adapt.adapt_triangles import refined_rectangle
    from app.wave import execute

    values, result = execute([*map(str, STRIP), "--degree", 2, "--nx", 80, "--ny", 4,
                              "--elements", 60, "--adapt", *ADAPT_EVERY_SLAB, *TRIANGLES,
                              "--adapt-threshold", 1e-3])
    vertices = refined_rectangle(MPI.COMM_SELF, values, result.meshes[-1][2]).geometry.x
    keys = {tuple(p) for p in np.round(vertices[:, :2], 9).tolist()}
    mine = np.array([tuple(p) in keys for p in np.round(result.x_levels, 9).tolist()])
    exact = 0.5 * (np.exp(-(result.x_levels[:, 0] - 26) ** 2 / 2) +
                   np.exp(-(result.x_levels[:, 0] - 14) ** 2 / 2))
    error = np.abs(result.u_final[0] - exact)
    assert 0 < mine.sum() < len(mine) and len(set(result.report["dofs_per_slab"])) > 1
    assert result.report["max_error_final_vertices"] == pytest.approx(error[mine].max(),
                                                                      rel=1e-9)


def _mass(M, values):
    x, y = M.createVecRight(), M.createVecLeft()
    x.array[:] = values
    M.mult(x, y)
    return y.array_r.copy()


def test_every_block_marked_is_the_uniform_run_on_those_triangles(tmp_path):
    """--adapt-threshold 0 refines every block to the fine grid and keeps that one mesh:
    the uniform tensor run on a Gmsh file of the same triangles, to round-off (measured
    2e-12: the file's coordinates carry Gmsh's round-off, and the DOFs are numbered
    otherwise)."""
    from tests.gmsh_meshes import gmsh_rectangle_triangles

    path = gmsh_rectangle_triangles(tmp_path / "strip.msh", 40.0, 2.0, 80, 4)
    args = ["--degree", 2, "--elements", 60]
    adaptive = run(*args, "--nx", 80, "--ny", 4, "--adapt", *ADAPT_EVERY_SLAB, *TRIANGLES,
                   "--adapt-threshold", 0)
    uniform = run(*args, "--mesh", path, "--assembly", "tensor", domain=PULSE)
    assert adaptive.x_levels == pytest.approx(uniform.x_levels, rel=0, abs=1e-12)
    for mine, theirs in ((adaptive.u_final, uniform.u_final),
                         (adaptive.v_final, uniform.v_final)):
        assert np.abs(mine - theirs).max() < 1e-10 * np.abs(theirs).max()
    report = adaptive.report
    assert report["dofs_per_slab"] == [161 * 9] * 6 and report["handoff_error"] == [0.0] * 5
    assert report["l2_error"] == pytest.approx(uniform.report["l2_error"], rel=1e-10)
    assert report["max_error_final_vertices"] == pytest.approx(
        uniform.report["max_error_final_vertices"], rel=1e-10)


def test_refined_together_the_rate_of_the_method():
    """P2: the space-time L2 error falls as h^3 (measured 3.11) while the meshes stay
    graded (at most 80 % of the uniform (2 nx + 1)(2 ny + 1) DOFs a slab)."""
    found = []
    for nx in (80, 160):
        report = run("--degree", 2, "--nx", nx, "--ny", nx // 20, "--elements", 3 * nx // 4,
                     "--adapt", *ADAPT_EVERY_SLAB, *TRIANGLES, "--adapt-threshold",
                     1e-4).report
        assert max(report["dofs_per_slab"]) < 0.8 * (2 * nx + 1) * (nx // 10 + 1)
        assert max(report["handoff_error"]) < 1e-3 * report["l2_error"]
        found.append(report["l2_error"])
    assert abs(np.log2(found[0] / found[1]) - 3.0) < 0.2


@pytest.mark.mpi
def test_two_ranks_give_the_serial_run(tmp_path):
    argv = [*STRIP, "--degree", 2, "--nx", 80, "--ny", 4, "--elements", 60, "--adapt",
            *ADAPT_EVERY_SLAB, *TRIANGLES, "--adapt-threshold", 1e-3]
    serial, rows, report = serial_and_two_ranks(argv, tmp_path)
    scale = np.abs(serial.u_final).max()
    assert rows[:, :2] == pytest.approx(serial.x_levels, rel=0, abs=1e-12)
    assert np.abs(rows[:, 2] - serial.u_final[0]).max() < 1e-9 * scale
    assert report["dofs_per_slab"] == serial.report["dofs_per_slab"]
    assert len(set(report["dofs_per_slab"])) > 1  # the mesh changed on the way
    assert report["handoff_error"] == pytest.approx(serial.report["handoff_error"],
                                                    rel=1e-6, abs=1e-9 * scale)


def test_the_stability_guard_takes_the_triangles_rate():
    """P1 triangles of legs h = 0.25 reach w_max = 24 (the uniform triangle mesh's
    generalized eigenproblem, numpy), above Q1's 19.6: a time element of 0.158 that Q1
    squares allow is refused with --adapt, and the guard's largest element is 2 sqrt(3) /
    24 = 0.1443 (plain PWR of degree 1 is stable for w h up to 2 sqrt(3))."""
    import re

    import dolfinx.mesh

    from app.common.errors import InputError
    from tests.conftest import mass_and_stiffness

    mesh = dolfinx.mesh.create_rectangle(MPI.COMM_SELF, [[0, 0], [2, 1]], [8, 4],
                                         dolfinx.mesh.CellType.triangle,
                                         diagonal=dolfinx.mesh.DiagonalType.left_right)
    M, K = mass_and_stiffness(mesh, "triangle", 1)
    n = M.getSize()[0]  # getValues: PETSc 3.22's convert("dense") can lose entries
    L = np.linalg.inv(np.linalg.cholesky(M.getValues(range(n), range(n))))
    w_max = np.sqrt(np.linalg.eigvalsh(L @ K.getValues(range(n), range(n)) @ L.T)[-1])
    assert w_max == pytest.approx(24.0, rel=1e-9)
    args = ["--degree", 1, "--nx", 160, "--ny", 8, "--elements", 38]
    run(*args, domain=UNIFORM)  # uniform Q1: 0.158 < 2 sqrt(3) / 19.6 = 0.177
    with pytest.raises(InputError) as refused:
        run(*args, "--adapt", *ADAPT_EVERY_SLAB, *TRIANGLES)
    assert refused.value.key == "elements"
    limit = float(re.search(r"must be at most ([0-9.e-]+)", str(refused.value)).group(1))
    assert limit == pytest.approx(2 * np.sqrt(3) / w_max, rel=1e-3)


def test_series_and_plot_on_the_graded_triangles(tmp_path):
    """The u(x, y) series of a P2 run: every level on the triangles its XDMF names (h5py),
    through every P2 node, covering the strip (their areas sum to 80); each level near
    d'Alembert's solution at its time; meshio reads every level, the last the final CSV;
    the plot is drawn."""
    import xml.etree.ElementTree as ET

    import h5py
    import meshio

    from app.wave import main
    from tests.conftest import png_pixels

    main([*map(str, STRIP), "--degree", 2, "--nx", 80, "--ny", 4, "--elements", 60,
          "--adapt", *ADAPT_EVERY_SLAB, *TRIANGLES,
          "--xdmf", tmp_path / "u.xdmf", "--final-csv", tmp_path / "u.csv",
          "--plot", tmp_path / "u.png"])

    def exact(x, t):
        return 0.5 * (np.exp(-(x - t - 20) ** 2 / 2) + np.exp(-(x + t - 20) ** 2 / 2))

    levels = ET.parse(tmp_path / "u.xdmf").getroot().findall(".//Grid/Grid")
    assert len(levels) == 2 * 60 + 1
    worst, meshes = 0.0, set()
    with h5py.File(tmp_path / "u.h5") as h5:
        for level in levels:
            assert level.find("Topology").get("TopologyType") == "Triangle"
            items = [item.text.split(":")[1] for item in level.iter("DataItem")]
            cells, points, u = (h5[name][:] for name in items)  # Topology, Geometry, u
            assert np.array_equal(np.unique(cells), np.arange(len(points)))
            a, b, c = (points[cells[:, i], :2] for i in range(3))
            (bx, by), (cx, cy) = (b - a).T, (c - a).T
            assert np.sum(0.5 * np.abs(bx * cy - by * cx)) == pytest.approx(80.0, rel=1e-12)
            meshes.add(items[0])
            t = float(level.find("Time").get("Value"))
            worst = max(worst, np.abs(u[:, 0] - exact(points[:, 0], t)).max())
    assert len(meshes) > 1 and worst < 3e-3  # the error at T is 1.0e-3
    rows = np.loadtxt(tmp_path / "u.csv", delimiter=",", skiprows=1)
    with meshio.xdmf.TimeSeriesReader(tmp_path / "u.xdmf") as reader:
        reader.read_points_cells()
        assert reader.num_steps == len(levels)
        t, data, _ = reader.read_data(reader.num_steps - 1)
    assert t == 6.0 and np.abs(np.sort(data["u"][:, 0]) - np.sort(rows[:, 2])).max() == 0.0
    png_pixels(tmp_path / "u.png", 1100, 572)



CORNER = ["--length", 50, "--height", 2, "--nx", 200, "--ny", 8, "--u0", "exp(-(x - 10)**2)",
          "--v0", "2*(x - 10)*exp(-(x - 10)**2)", "--t-end", 30, "--degree", 2, "--quiet",
          "--eps", 1e-12, "--exact", "exp(-(x - 10 - t)**2)", "--elements", 60,
          "--stabilization", "projection"]
ADAPT_CORNER = ["--adapt", "--adapt-coarse", 4, *TRIANGLES, "--slabs", 60]


def test_skipped_looks_on_triangles_are_the_run_that_looks_every_slab(monkeypatch):
    """The blocks' slack (the larger gap in x and y from a hot block to a coarse one, half
    of it at a) skips looks on triangles too: the same remeshes, meshes and u at T as a
    run that looks at every slab boundary, with half the looks."""
    import app.adapt.adapt as adapt

    looks = []
    original = adapt._marked
    monkeypatch.setattr(adapt, "_marked", lambda *a: looks.append(1) or original(*a))
    skipping = run(*CORNER, *ADAPT_CORNER, domain=[])
    skipped = len(looks)
    monkeypatch.setattr(adapt, "block_slack", lambda *args: 0.0)
    every = run(*CORNER, *ADAPT_CORNER, domain=[])
    assert skipping.report["remesh_times"] == every.report["remesh_times"]
    assert skipping.report["dofs_per_slab"] == every.report["dofs_per_slab"]
    assert np.abs(skipping.u_final - every.u_final).max() == 0.0
    every_looks = len(looks) - skipped
    assert every_looks >= 59 and skipped < 0.6 * every_looks  # measured 30 against 63


def test_block_slack_by_hand():
    """Blocks of 1 x 1 in a 6 x 2 strip, the hot one at column 1 of row 0, marked columns
    0-3 of both rows: the nearest coarse block, column 4, is 2 away in x (0 in y)."""
    from app.adapt.adapt_triangles import block_slack

    edges = (np.arange(7.0), np.arange(3.0))
    marked = np.zeros((2, 6), dtype=bool)
    marked[:, :4] = True
    points = np.array([[1.5, 0.5], [4.5, 1.5]])
    assert block_slack(points, np.array([1.0, 0.0]), edges, 0.5, marked) == 2.0
    marked[1, 1] = False  # a coarse block right above: a gap of 0 in y, 0 in x
    assert block_slack(points, np.array([1.0, 0.0]), edges, 0.5, marked) == 0.0
    assert block_slack(points, np.array([1.0, 0.0]), edges, 0.5,
                       np.ones((2, 6), dtype=bool)) == np.inf


def test_a_mesh_that_reaches_the_corner_takes_over():
    """A plane pulse that reaches the strip's right end: the old mesh's DOF at the corner
    lay at (50, -2e-17), outside every new cell's bounding box, and the hand-off failed
    ("a point of the new mesh lies in no cell of the old one"); now each point is taken on
    the rectangle. The run ends, its last mesh made after t = 25, with the error at T of
    the uniform Q2 run to 5 % (measured 1 %: P2 triangles against Q2 squares)."""
    adaptive = run(*CORNER, *ADAPT_CORNER, domain=[]).report
    uniform = run(*CORNER, domain=[]).report
    assert adaptive["remesh_times"][-1] > 25 and max(adaptive["handoff_error"]) < 1e-9
    assert adaptive["max_error_final"] == pytest.approx(uniform["max_error_final"], rel=0.05)
