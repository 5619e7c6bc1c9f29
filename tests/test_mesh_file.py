"""A spatial mesh from a Gmsh file (issue 14, item 2): --mesh FILE.msh and --boundary NAME=...

The meshes are made here with the gmsh API: a rectangle of structured quadrilaterals named
left/right/bottom/top (the built-in rectangle, numbered differently), an unstructured quad
mesh of the same rectangle and its refinement by splitting (rates), a quarter disc of
unstructured quadrilaterals with a named arc (w_max bound, 2 ranks, slabs, XDMF), and a
triangle mesh and a 3D mesh for the refusals.
"""

import json

import numpy as np
import pytest

from app.checks.stability import largest_stable_step, wave_frequency_bound
from app.inputs.options import run_cli
from app.wave import PROG, main
from tests.conftest import (
    assert_same_figures,
    assert_same_to_round_off,
    largest_frequency,
    reports_by_rank,
    run_module,
)
from tests.test_series import quad_areas
from tests.test_wave2d import HEIGHT, LENGTH, MODE, OMEGA, read_csv, read_h5, run

gmsh = pytest.importorskip("gmsh")

SIDES = ["--boundary", "left=0", "--boundary", "right=0", "--boundary", "bottom=0",
         "--boundary", "top=0"]
STANDING = ["--u0", MODE, "--exact", f"{MODE}*cos({OMEGA!r}*t)", *SIDES, "--eps", 1e-12]


def _start(name):
    gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add(name)


def _mesh_size(size):
    for option in ("Mesh.MeshSizeMin", "Mesh.MeshSizeMax"):
        gmsh.option.setNumber(option, size)


def _name_curves(namer):
    """A physical group for each boundary curve, named by namer(x, y) of its centre."""
    groups = {}
    for _, curve in gmsh.model.getEntities(1):
        x, y, _ = gmsh.model.occ.getCenterOfMass(1, curve)
        groups.setdefault(namer(x, y), []).append(curve)
    for name, curves in groups.items():
        gmsh.model.setPhysicalName(1, gmsh.model.addPhysicalGroup(1, curves), name)
    surfaces = [s for _, s in gmsh.model.getEntities(2)]
    gmsh.model.setPhysicalName(2, gmsh.model.addPhysicalGroup(2, surfaces), "domain")


def _rectangle_side(x, y):
    return ("bottom" if abs(y) < 1e-9 else "top" if abs(y - HEIGHT) < 1e-9 else
            "left" if abs(x) < 1e-9 else "right")


def gmsh_rectangle(path, nx=None, ny=None, size=None, splits=0, triangles=False):
    """[0, L] x [0, H]: nx x ny structured quads, or unstructured ones of ``size`` split
    ``splits`` times (each split halves every cell), or triangles."""
    _start("rectangle")
    surface = gmsh.model.occ.addRectangle(0.0, 0.0, 0.0, LENGTH, HEIGHT)
    gmsh.model.occ.synchronize()
    if nx is not None:
        for _, curve in gmsh.model.getEntities(1):
            x, _, _ = gmsh.model.occ.getCenterOfMass(1, curve)
            along_x = 1e-9 < x < LENGTH - 1e-9
            gmsh.model.mesh.setTransfiniteCurve(curve, (nx if along_x else ny) + 1)
        gmsh.model.mesh.setTransfiniteSurface(surface)
    else:
        _mesh_size(size)
    if not triangles:
        gmsh.model.mesh.setRecombine(2, surface)
    _name_curves(_rectangle_side)
    gmsh.model.mesh.generate(2)
    for _ in range(splits):
        gmsh.model.mesh.refine()
    gmsh.write(str(path))
    gmsh.finalize()
    return path


def gmsh_quarter_disc(path, size=0.5):
    """The quarter of the unit disc in x, y >= 0, unstructured quads; curves "arc", "axes"."""
    _start("disc")
    disc = gmsh.model.occ.addDisk(0.0, 0.0, 0.0, 1.0, 1.0)
    box = gmsh.model.occ.addRectangle(0.0, 0.0, 0.0, 1.0, 1.0)
    gmsh.model.occ.intersect([(2, disc)], [(2, box)])
    gmsh.model.occ.synchronize()
    _mesh_size(size)
    gmsh.option.setNumber("Mesh.RecombineAll", 1)
    gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 1)  # quadrilaterals only
    _name_curves(lambda x, y: "axes" if min(abs(x), abs(y)) < 1e-9 else "arc")
    gmsh.model.mesh.generate(2)
    gmsh.write(str(path))
    gmsh.finalize()
    return path


def gmsh_cube(path):
    _start("cube")
    gmsh.model.occ.addBox(0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    gmsh.model.occ.synchronize()
    _mesh_size(0.5)
    gmsh.model.mesh.generate(3)
    gmsh.write(str(path))
    gmsh.finalize()
    return path


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshes")
    (folder / "garbage.msh").write_text("not a mesh\n")
    return {"rectangle": gmsh_rectangle(folder / "rectangle.msh", nx=4, ny=2),
            "coarse": gmsh_rectangle(folder / "coarse.msh", size=0.5),
            "fine": gmsh_rectangle(folder / "fine.msh", size=0.5, splits=1),
            "finer": gmsh_rectangle(folder / "finer.msh", size=0.5, splits=2),
            "triangles": gmsh_rectangle(folder / "triangles.msh", size=0.5, triangles=True),
            "disc": gmsh_quarter_disc(folder / "disc.msh"),
            "cube": gmsh_cube(folder / "cube.msh"),
            "garbage": folder / "garbage.msh", "folder": folder}


def spatial(path):
    from meshes.mesh_file import read_msh

    return read_msh(str(path))


def file_axis(path, degree, t_end, safety=0.8, refine=1):
    """Time-axis options at ``safety`` of the stability limit of the file's mesh (its own
    w_max), first element h^2/T; ``refine`` multiplies the elements."""
    from app.problems.spatial_mesh import frequency_bound

    w_max = frequency_bound(spatial(path), degree, 1.0)
    n = int(np.ceil(t_end / (safety * largest_stable_step(w_max, degree)))) * refine
    return ["--degree", degree, "--t-end", t_end, "--elements", n + 1,
            "--dt-first", (t_end / n) ** 2 / t_end]


def by_position(rows):
    """CSV rows in (y, x) order of their rounded coordinates."""
    return rows[np.lexsort((np.round(rows[:, 0], 9), np.round(rows[:, 1], 9)))]


def test_reader_gives_cells_names_and_the_q_k_positions(meshes):
    mesh = spatial(meshes["rectangle"])
    assert mesh.cells.shape == (8, 4) and mesh.points.shape == (15, 2)
    assert sorted(mesh.boundaries) == ["bottom", "left", "right", "top"]
    assert {name: len(edges) for name, edges in mesh.boundaries.items()} == \
        {"bottom": 4, "top": 4, "left": 2, "right": 2}
    for degree in (1, 2, 3):
        points, cells = mesh.refined(degree)
        assert len(points) == (4 * degree + 1) * (2 * degree + 1)
        assert len(cells) == 8 * degree ** 2


def test_gmsh_rectangle_equals_the_builtin_rectangle(meshes, tmp_path):
    """The same 4 x 2 mesh, numbered by gmsh: the same final u and v at every (x, y)."""
    axis = ["--degree", 2, "--t-end", 0.5, "--elements", 12, "--dt-first", 0.005]
    report, header, from_file = run(["--mesh", meshes["rectangle"], *STANDING, *axis],
                                    tmp_path, "file")
    builtin = run(["--length", LENGTH, "--height", HEIGHT, "--nx", 4, "--ny", 2,
                   *STANDING, *axis], tmp_path, "box")[0:3:2]
    assert header == ["x", "y", "u", "v"] and report["cells"] == 8
    assert report["mesh"] == str(meshes["rectangle"]) and "nx" not in report
    assert report["w_max"] == pytest.approx(builtin[0]["w_max"], rel=1e-12)
    a, b = by_position(from_file), by_position(builtin[1])
    assert np.abs(a[:, :2] - b[:, :2]).max() < 1e-12
    assert_same_to_round_off(a[:, 2:], b[:, 2:], relative=1e-9)
    for key in ("l2_error", "max_error_final", "max_error_final_vertices"):
        assert report[key] == pytest.approx(builtin[0][key], rel=1e-8), key


def test_size_estimate_of_a_mesh_file_is_that_of_the_same_rectangle(meshes):
    """The size guard counts a file's Q_k positions at the hexahedral (2D) rates: the gmsh
    4 x 2 rectangle costs what the built-in one does, in memory and in time, whole and in
    slabs (the 1D rates are 2-5x lower: a file must not fall back to them)."""
    from app.checks.guards import wave_budget
    from app.inputs.options import resolve
    from app.cli.wave_options import OPTIONS, PROG, expression_variables

    def budget(*args):
        values = resolve(OPTIONS, [str(a) for a in args], PROG, "", "wave",
                         variables=expression_variables)
        return wave_budget(values)[:2]

    axis = ["--degree", 3, "--elements", 4000]
    for slabs in ([], ["--slabs", 40]):
        from_file = budget("--mesh", meshes["rectangle"], *axis, *slabs)
        builtin = budget("--length", LENGTH, "--height", HEIGHT, "--nx", 4, "--ny", 2, *axis,
                         *slabs)
        assert from_file == pytest.approx(builtin, rel=1e-12)


# measured L2 rates over the splits 0 -> 1 -> 2: 1.95, 1.97 (Q1), 2.59, 3.01 (Q2), and
# 4.08 (Q3, 0 -> 1): Q2 is pre-asymptotic on the 11 coarsest cells
@pytest.mark.parametrize("degree, meshes_pair", [(1, ("coarse", "fine")),
                                                 (2, ("fine", "finer")),
                                                 (3, ("coarse", "fine"))])
def test_standing_mode_on_an_unstructured_mesh_converges_at_order_k_plus_1(
        degree, meshes_pair, meshes, tmp_path):
    """Fixed named sides on unstructured quadrilaterals of the rectangle and their split
    (every cell cut in four), the time elements halved with them; T = 0.5."""
    first = meshes_pair[0]
    reports = [run(["--mesh", meshes[name], *STANDING,
                    *file_axis(meshes[first], degree, 0.5, safety=0.7, refine=refine)],
                   tmp_path, name)[0] for name, refine in zip(meshes_pair, (1, 2))]
    rate = np.log2(reports[0]["l2_error"] / reports[1]["l2_error"])
    assert rate == pytest.approx(degree + 1, abs=0.3), (rate, reports)


def distorted(mesh_file):
    """The mesh with its inner vertices moved by up to a fifth of a cell."""
    from meshes.mesh_file import SpatialMesh

    points = mesh_file.points.copy()
    inner = np.all((points > 1e-9) & (points < [LENGTH - 1e-9, HEIGHT - 1e-9]), axis=1)
    points[inner] += np.random.default_rng(1).uniform(-0.1, 0.1, (inner.sum(), 2))
    return SpatialMesh("distorted", points, mesh_file.cells, {})


def dense_frequency(mesh_file, degree):
    """sqrt of the largest eigenvalue of DOLFINx's assembled Q_k pencil (free boundary)."""
    import ufl
    from mpi4py import MPI

    from app.common.compat import create_mesh, gmsh_vertex_order, lagrange_element
    from app.common.jit import function_space

    mesh = create_mesh(MPI.COMM_SELF, mesh_file.cells[:, gmsh_vertex_order("quadrilateral", 4)],
                       mesh_file.points, "quadrilateral")
    V = function_space(mesh, lagrange_element("quadrilateral", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    return largest_frequency(u * v * ufl.dx, ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)


# measured bound / dense: 1.147, 1.131, 1.123 (distorted, k = 1, 2, 3); 1.264, 1.097, 1.051
# (quarter disc): the largest element's eigenvalue is conservative by 5-26 % on such meshes
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_w_max_bound_against_the_dense_eigenvalue(degree, meshes):
    """The largest element eigenvalue bounds the largest eigenvalue of DOLFINx's assembled
    Q_k matrices: equal on equal rectangles (c_k sqrt(h_x^-2 + h_y^-2)), above it on
    distorted and unstructured quadrilaterals."""
    from app.problems.spatial_mesh import frequency_bound

    rectangle = spatial(meshes["rectangle"])
    for name, mesh_file, low, high in (("rectangle", rectangle, 1 - 1e-9, 1 + 1e-9),
                                       ("distorted", distorted(rectangle), 1.05, 1.2),
                                       ("disc", spatial(meshes["disc"]), 1.02, 1.3)):
        ratio = frequency_bound(mesh_file, degree, 1.0) / dense_frequency(mesh_file, degree)
        assert low <= ratio <= high, (name, ratio)
    assert frequency_bound(rectangle, degree, 1.0) == pytest.approx(
        wave_frequency_bound(degree, 1.0, 0.5, 0.5), rel=1e-12)


DISC = ["--u0", "0", "--boundary", "arc=sin(3*t)*x*y", "--force", "exp(-8*(x**2 + y**2))",
        "--eps", 1e-12]


@pytest.mark.mpi
def test_two_ranks_give_the_serial_final_state(meshes, tmp_path):
    """The quarter disc, a moving arc and a source, Q2."""
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", "--mesh", meshes["disc"], *DISC,
                            *file_axis(meshes["disc"], 2, 0.6), "--final-csv", out, "--quiet",
                            "--json", tmp_path / f"{ranks}.json", ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals.append(read_csv(out)[1])
    serial, parallel = finals
    # the same positions in the same order (DOF coordinates: equal to round-off)
    assert np.abs(serial[:, :2] - parallel[:, :2]).max() < 1e-12
    assert np.abs(serial[:, 2]).max() > 1e-3  # the arc moved
    # the round-off of this mesh's system, as with slabs below (measured 3e-9 of v's size)
    assert_same_to_round_off(serial[:, 2], parallel[:, 2], relative=1e-8)
    assert_same_to_round_off(serial[:, 3], parallel[:, 3], relative=1e-7)
    assert_same_figures(*reports_by_rank(tmp_path), "disc", relative=1e-7, absolute=1e-9)


def test_slabs_and_xdmf_on_a_mesh_file(meshes, tmp_path):
    """Slabs give the whole domain's final state; the XDMF series at T is the final CSV,
    on the file's mesh refined through every Q2 node."""
    args = ["--mesh", meshes["disc"], *DISC, *file_axis(meshes["disc"], 2, 0.6)]
    whole = run([*args, "--xdmf", tmp_path / "u.xdmf"], tmp_path, "whole")[2]
    sliced = run([*args, "--slabs", 3], tmp_path, "slabs")[2]
    assert np.array_equal(whole[:, :2], sliced[:, :2])
    # measured 2-4e-10 (u) and 2-3e-9 (v, a difference quotient) of their sizes on this
    # disc of poorly shaped cells, 1e-13 on the rectangle: round-off of a worse system
    assert_same_to_round_off(whole[:, 2], sliced[:, 2], relative=1e-8)
    assert_same_to_round_off(whole[:, 3], sliced[:, 3], relative=1e-7)
    geometry, series = read_h5(tmp_path / "u-series.h5")
    last = series[max(series)]
    assert len(geometry) == len(whole) == len(spatial(meshes["disc"]).refined(2)[0])
    keys = {tuple(np.round(p[:2], 9)): value for p, value in zip(geometry, last)}
    assert np.abs(np.array([keys[tuple(np.round(r[:2], 9))] for r in whole]) - whole[:, 2]) \
        .max() < 1e-12
    _, field = read_h5(tmp_path / "u.h5")
    assert len(field) == 1
    # meshio reads the series: the refined quadrilaterals (counter-clockwise), the values
    import meshio

    with meshio.xdmf.TimeSeriesReader(tmp_path / "u-series.xdmf") as reader:
        points, cells = reader.read_points_cells()
        t, data, _ = reader.read_data(reader.num_steps - 1)
    quads = spatial(meshes["disc"]).refined(2)[1]
    assert [(c.type, len(c.data)) for c in cells] == [("quad", len(quads))]
    assert np.all(quad_areas(points, cells[0].data) > 0)
    assert abs(t - 0.6) < 1e-14 and reader.num_steps == len(series)
    # the file's datasets are the run's arrays written as they are: the same bits
    assert np.array_equal(points, geometry) and np.array_equal(data["u"].ravel(), last)


def refusal(argv, capsys):
    """The one line of a refused run (exit code 2)."""
    assert run_cli(PROG, main, [*map(str, argv), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


BAD = [
    (["--mesh", "{folder}/none.msh"], "--mesh: no file"),
    (["--mesh", "{garbage}"], "--mesh: gmsh cannot read"),
    (["--mesh", "{triangles}", "--assembly", "spacetime"],
     "--mesh: {triangles!r} has triangle cells: the space-time"),
    (["--mesh", "{cube}", "--assembly", "spacetime"],
     "cells: the space-time path extrudes quadrilaterals only"),
    (["--mesh", "{rectangle}", "--boundary", "outer=0"], "has no boundary part 'outer'; its "
                                                          "names: bottom, left, right, top"),
    (["--mesh", "{rectangle}", "--boundary", "left"], "'left' is not NAME=free or NAME=EXPR"),
    (["--mesh", "{rectangle}", "--boundary", "=0"], "--boundary: '=0' is not NAME"),
    (["--mesh", "{rectangle}", "--boundary", "left=sin("], "--boundary"),
    (["--mesh", "{rectangle}", "--boundary", "left=z"], "--boundary"),
    (["--mesh", "{rectangle}", "--boundary", "left=0", "--boundary", "left=1"], "given twice"),
    (["--mesh", "{rectangle}", "--nx", 20], "--nx: --mesh gives the spatial domain"),
    (["--mesh", "{rectangle}", "--length", 20], "--length: --mesh gives"),
    (["--mesh", "{rectangle}", "--left", 0], "--left: --mesh gives"),
    (["--mesh", "{rectangle}", "--u0", "1", "--boundary", "top=0"], "--boundary: top: '0'"),
    (["--boundary", "left=0"], "--boundary: names sides in two space dimensions"),
    (["--height", 1, "--ny", 2, "--boundary", "outer=0"], "the rectangle has no side"),
    (["--height", 1, "--ny", 2, "--left", 0, "--boundary", "left=0"], "given twice"),
]


@pytest.mark.parametrize("argv, expected", BAD)
def test_bad_input_is_one_line_and_exit_2(argv, expected, meshes, capsys):
    names = {key: str(value) for key, value in meshes.items()}
    line = refusal([str(a).format(**names) for a in argv], capsys)
    assert expected.format(**names) in line, line


def test_refusal_comes_from_the_command_line_without_a_traceback(meshes, tmp_path):
    out = tmp_path / "r.json"
    result = run_module("app.wave", "--mesh", meshes["triangles"], "--assembly", "spacetime",
                        "--json", out)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "extrudes quadrilaterals only" in result.stderr and not out.exists()


def test_boundary_on_the_rectangle_equals_the_side_options(tmp_path):
    axis = ["--length", LENGTH, "--height", HEIGHT, "--nx", 4, "--ny", 2, "--degree", 1,
            "--t-end", 0.3, "--elements", 6, "--u0", MODE, "--eps", 1e-12]
    sides = run([*axis, "--left", 0, "--top", "0*t"], tmp_path, "sides")
    named = run([*axis, "--boundary", "left=0", "--boundary", "top=0*t"], tmp_path, "named")
    assert np.array_equal(sides[2], named[2])  # one condition by two spellings: one code path
    free = run(axis, tmp_path, "free")[2]
    assert np.abs(free - sides[2]).max() > 1e-3  # the data took effect
    assert json.loads((tmp_path / "named.json").read_text())["ny"] == 2


def boundary_only(path, dimension):
    """The unit square (cube) meshed, with a physical group of its boundary only: gmsh
    writes only the elements of physical groups, so the file holds no domain cells."""
    _start("boundary-only")
    try:
        entity = gmsh.model.occ.addRectangle(0, 0, 0, 1, 1) if dimension == 2 else \
            gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
        gmsh.model.occ.synchronize()
        facets = [t for _, t in gmsh.model.getBoundary([(dimension, entity)], oriented=False)]
        gmsh.model.setPhysicalName(dimension - 1, gmsh.model.addPhysicalGroup(
            dimension - 1, facets), "wall")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
        gmsh.model.mesh.generate(dimension)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


@pytest.mark.parametrize("dimension, kind", [(2, "surface"), (3, "volume")])
def test_a_file_without_a_physical_domain_says_what_to_add(dimension, kind, tmp_path,
                                                           capsys):
    """The refusal names what is missing and how to add it (before: "has no 2D or 3D
    cells: give a mesh of the spatial domain", and for the cube "is not planar")."""
    line = refusal(["--mesh", boundary_only(tmp_path / "m.msh", dimension)], capsys)
    assert "--mesh:" in line and f"add a physical {kind}" in line, line
    assert f"addPhysicalGroup({dimension}, " in line and "Mesh.SaveAll = 1" in line, line


@pytest.mark.parametrize("cell, assembly", [("triangle", "tensor"),
                                            ("quadrilateral", "spacetime")])
def test_plot_on_a_mesh_file_draws_u_at_t_on_its_cells(cell, assembly, tmp_path,
                                                       monkeypatch):
    """--plot on a plane mesh file (before: refused): u_h at T, the exact u and the error,
    on triangles that tile the file's domain (area 1), the values the final CSV's at the
    same points, the exact one by hand; every colour bar labelled."""
    from app.cli import wave_output
    from app.io import plots
    from tests.gmsh_meshes import gmsh_unit

    drawn, real = [], plots.plot_triangles

    def keep(path, title, points, triangles, panels):
        drawn.append((points, triangles, panels))
        real(path, title, points, triangles, panels)

    figures, plt = [], plots._pyplot()
    monkeypatch.setattr(wave_output, "plot_triangles", keep)  # where the run looks it up
    monkeypatch.setattr(plt, "close", figures.append)
    mode = "sin(pi*x)*sin(pi*y)"
    argv = ["--mesh", gmsh_unit(tmp_path / "m.msh", cell, 4), "--u0", mode,
            "--boundary", "wall=0", "--exact", f"{mode}*cos(pi*sqrt(2)*t)", "--degree", 2,
            "--t-end", 0.25, "--elements", 10, "--assembly", assembly,
            "--plot", tmp_path / "u.png", "--final-csv", tmp_path / "u.csv", "--quiet"]
    assert main([str(a) for a in argv]) == 0
    (points, triangles, panels), = drawn
    corners = points[triangles]
    (ax, ay), (bx, by) = (corners[:, 1] - corners[:, 0]).T, (corners[:, 2] - corners[:, 0]).T
    area = 0.5 * (ax * by - ay * bx)
    assert np.all(area > 0) and area.sum() == pytest.approx(1.0, rel=1e-12)
    _, final = read_csv(tmp_path / "u.csv")
    at = {tuple(np.round(row[:2], 9)): row[2] for row in final}
    u = np.array([at[tuple(np.round(p, 9))] for p in points])
    exact = np.sin(np.pi * points[:, 0]) * np.sin(np.pi * points[:, 1]) * \
        np.cos(np.pi * np.sqrt(2) * 0.25)
    (_, u_drawn), (_, exact_drawn), (_, error_drawn) = panels
    assert np.array_equal(u_drawn, u)  # the CSV's doubles, drawn as they are
    # the exact solution by the app's numpy and the test's, sin of the same points; values
    # <= 1, a few roundings in another order: 1e-14 (the effect, u - exact, is ~1e-3)
    assert np.allclose(exact_drawn, exact, rtol=0, atol=1e-14)
    assert np.allclose(error_drawn, u - exact, rtol=0, atol=1e-14)
    (figure,) = [f for f in figures if not isinstance(f, str)]
    labels = [ax.get_xlabel() for ax in figure.axes if ax.get_label() == "<colorbar>"]
    assert labels == ["u_h", "exact u", "error u_h - u"]
