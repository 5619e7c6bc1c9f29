"""Any spatial mesh on the tensor path and the baselines (issue 19, item 4): the box
(--depth, --nz, --front, --back), gmsh files of triangles, tetrahedra and hexahedra, the 3D
final CSV, the 3D stability guard, argparse without prefix matching, 2 ranks.

Standing modes sin(pi x) sin(pi y) (sin(pi z)) with Dirichlet sides on the unit square or
cube are the exact solutions; rates are of the space-time L2 error, the mesh and the time
axis refined together (by 2), against k + 1.
"""

import json

import numpy as np
import pytest

from app.common.errors import InputError
from app.inputs.options import run_cli
from app.wave import PROG, execute, main
from tests.conftest import largest_frequency, run_module

BOX_SIDES = ("left", "right", "bottom", "top", "front", "back")
LIMITS = {1: 3.4641, 2: 3.1623}  # the critical w h of PWR time elements (tests/test_guard_limits)


def mode(dimension):
    """The standing mode of the unit square or cube (zero on its sides) and its frequency."""
    return "*".join(f"sin(pi*{c})" for c in "xyz"[:dimension]), np.sqrt(dimension) * np.pi


def standing(dimension, elements, t_end=0.5):
    """The options of the standing mode until t_end in ``elements`` time elements."""
    shape, omega = mode(dimension)
    return ["--u0", shape, "--exact", f"{shape}*cos({float(omega)!r}*t)", "--t-end", t_end,
            "--elements", elements, "--quiet"]


def box(n, degree, sides=BOX_SIDES, extent=(1.0, 1.0, 1.0), cells=None):
    """The box's options: n^3 cells of the unit cube (or ``cells``), ``sides`` fixed at 0."""
    nx, ny, nz = cells or (n, n, n)
    return ["--length", extent[0], "--height", extent[1], "--depth", extent[2], "--nx", nx,
            "--ny", ny, "--nz", nz, "--degree", degree,
            *[word for side in sides for word in (f"--{side}", 0)]]


PENALTY = ["--eps", 1e-12]  # PWR's (a baseline refuses it)
PATHS = {"tensor": ["--assembly", "tensor", "--stabilization", "projection", *PENALTY],
         "newmark": ["--method", "newmark"]}


def report(argv):
    return execute([str(a) for a in argv])[1].report


def rate(reports, refinement=2.0):
    return np.log2(reports[0]["l2_error"] / reports[1]["l2_error"]) / np.log2(refinement)


@pytest.mark.parametrize("path, degree, cells, elements", [
    ("tensor", 1, (4, 8), (4, 8)), ("tensor", 2, (2, 4), (3, 6)), ("newmark", 1, (4, 8), (4, 8)),
    ("newmark", 2, (2, 4), (100, 100))])
def test_standing_mode_in_a_box_converges_at_order_k_plus_1(path, degree, cells, elements):
    """Q1 and Q2 on the box, Dirichlet on its six sides; Newmark's Q2 at a step small enough
    for the spatial error to lead (its own order in t is 2)."""
    reports = [report([*box(n, degree), *standing(3, m), *PATHS[path]])
               for n, m in zip(cells, elements)]
    assert abs(rate(reports) - (degree + 1)) < 0.2, [r["l2_error"] for r in reports]


@pytest.mark.parametrize("path", ["tensor", "newmark"])
@pytest.mark.parametrize("free", ["front", "back"])
def test_a_mode_free_at_the_front_or_back_converges(free, path):
    """sin(pi x) sin(pi y) sin(pi z / 2) (free at the back, z = 1) or cos(pi z / 2) (free at
    the front, z = 0), zero on the five other sides, Q2 (Newmark at small steps): the sides
    told apart."""
    shape = f"sin(pi*x)*sin(pi*y)*{'sin' if free == 'back' else 'cos'}(pi*z/2)"
    omega = np.pi * np.sqrt(2.25)
    elements = (3, 6) if path == "tensor" else (100, 100)
    reports = [report([*box(n, 2, sides=[s for s in BOX_SIDES if s != free]),
                       *standing(3, m), "--u0", shape,
                       "--exact", f"{shape}*cos({float(omega)!r}*t)", *PATHS[path]])
               for n, m in zip((2, 4), elements)]
    assert abs(rate(reports) - 3) < 0.2, [r["l2_error"] for r in reports]


def gmsh_file(tmp_path, cell, n):
    pytest.importorskip("gmsh")
    from tests.gmsh_meshes import gmsh_unit

    return gmsh_unit(tmp_path / f"{cell}-{n}.msh", cell, n)


@pytest.mark.parametrize("cell, degree, path, cells", [
    ("triangle", 1, "newmark", (8, 16)), ("triangle", 2, "tensor", (4, 8)),
    ("tetrahedron", 1, "newmark", (4, 8)), ("tetrahedron", 1, "tensor", (4, 8)),
    ("hexahedron", 1, "tensor", (4, 8))])
def test_gmsh_meshes_converge_on_a_standing_mode(cell, degree, path, cells, tmp_path):
    """P_k on gmsh triangles (structured) and tetrahedra (size 1/n, unstructured), Q1 on
    gmsh hexahedra, the wall fixed at 0; time elements as many as cells a side. Unstructured
    tetrahedra are not refined nestedly, so their two-mesh rate strays more: within 0.3
    (measured 2.21 with Debian 13's gmsh)."""
    dimension = 2 if cell == "triangle" else 3
    reports = [report(["--mesh", gmsh_file(tmp_path, cell, n), "--boundary", "wall=0",
                       "--degree", degree, *standing(dimension, n), *PATHS[path]])
               for n in cells]
    within = 0.3 if cell == "tetrahedron" else 0.2
    assert abs(rate(reports) - (degree + 1)) < within, [r["l2_error"] for r in reports]


@pytest.mark.parametrize("cell, n, upper", [("triangle", 3, 1.2), ("tetrahedron", 2, 1.9),
                                            ("hexahedron", 2, 1.0 + 1e-12)])
@pytest.mark.parametrize("degree", [1, 2])
def test_file_frequency_bound_against_the_dense_one(cell, n, upper, degree, tmp_path):
    """The stability guard's w_max of a file (largest element eigenvalue) is at least the free
    mesh's dense largest w, and above it by at most ``upper`` (measured: triangles 1.10 and
    1.07 for P1 and P2, tetrahedra 1.65 and 1.35 with Debian 12's gmsh, P1 1.74 with Debian
    13's, whose mesh differs); on hexahedra it is the box's c_k sqrt(3)/h
    to round-off."""
    import ufl
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import function_space
    from app.problems.spatial_mesh import dolfinx_mesh, frequency_bound
    from app.checks.stability import wave_frequency_bound
    from meshes.mesh_file import read_msh

    spatial = read_msh(str(gmsh_file(tmp_path, cell, n)))
    V = function_space(dolfinx_mesh(MPI.COMM_SELF, spatial), lagrange_element(cell, degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    dense = largest_frequency(u * v * ufl.dx, ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)
    bound = frequency_bound(spatial, degree, 1.0)
    assert dense * (1 - 1e-12) <= bound <= upper * dense
    if cell == "hexahedron":
        assert bound == pytest.approx(wave_frequency_bound(degree, 1.0, *[1 / n] * 3),
                                      rel=1e-12)


@pytest.mark.parametrize("path", ["tensor", "newmark"])
def test_gmsh_hexahedra_are_the_built_in_box(path, tmp_path):
    """3 x 3 x 3 structured gmsh hexahedra of the unit cube, the wall fixed, Q2: the final
    rows (both sorted by z, y, x) and the errors of the built-in box's run, to round-off."""
    argv = [*standing(3, 4), *PATHS[path]]
    mine = execute([str(a) for a in ["--mesh", gmsh_file(tmp_path, "hexahedron", 3),
                                     "--boundary", "wall=0", "--degree", 2, *argv]])[1]
    theirs = execute([str(a) for a in [*box(3, 2), *argv]])[1]
    assert np.abs(mine.x_levels - theirs.x_levels).max() < 1e-14
    for a, b in ((mine.u_final[0], theirs.u_final[0]), (mine.v_final, theirs.v_final)):
        assert np.abs(a - b).max() < 1e-11 * np.abs(b).max()
    for key in ("max_error_final", "max_error_final_vertices", "l2_error"):
        assert mine.report[key] == pytest.approx(theirs.report[key], rel=1e-9), key


def test_3d_final_csv_columns_and_order(tmp_path):
    """x,y,z,u,v with rows sorted by z, then y, then x (the Q2 nodes of 2 x 3 x 2 cells of
    1 x 1.5 x 0.5, listed here), u and v those of the standing mode at T within its error."""
    out = tmp_path / "final.csv"
    shape, omega = mode(3)
    t_end = 0.3
    argv = [*box(None, 2, cells=(2, 3, 2), extent=(1.0, 1.5, 0.5)), *standing(3, 6, t_end),
            "--u0", "sin(pi*x)*sin(2*pi*y/3)*sin(2*pi*z)", "--exact", "none",
            *PATHS["tensor"], "--final-csv", out]
    assert main([str(a) for a in argv]) == 0
    header = out.read_text().splitlines()[0]
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert header == "x,y,z,u,v"
    x, y, z = (np.linspace(0.0, e, 2 * n + 1) for e, n in ((1.0, 2), (1.5, 3), (0.5, 2)))
    expected = np.array([(a, b, c) for c in z for b in y for a in x])
    assert np.abs(rows[:, :3] - expected).max() < 1e-14
    w = np.pi * np.sqrt(1 + 4 / 9 + 4)
    space = np.sin(np.pi * x)[None, None, :] * np.sin(2 * np.pi * y / 3)[None, :, None] * \
        np.sin(2 * np.pi * z)[:, None, None]
    u, v = space.ravel() * np.cos(w * t_end), -w * space.ravel() * np.sin(w * t_end)
    assert np.abs(rows[:, 3] - u).max() < 0.05 * np.abs(u).max()
    assert np.abs(rows[:, 4] - v).max() < 0.05 * np.abs(v).max()


def dense_box_frequency(degree, cells, extent):
    """The largest w of the free box's Q_k pencil, from the dense matrices of DOLFINx."""
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    mesh = dolfinx.mesh.create_box(MPI.COMM_SELF, [[0.0, 0.0, 0.0], list(extent)],
                                   list(cells), dolfinx.mesh.CellType.hexahedron)
    V = function_space(mesh, lagrange_element("hexahedron", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    return largest_frequency(u * v * ufl.dx, ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)


@pytest.mark.parametrize("path", ["tensor", "auto", "spacetime-refused"])
@pytest.mark.parametrize("factor", [0.99, 1.01])
@pytest.mark.parametrize("degree", [1, 2])
def test_3d_stability_guard_at_the_dense_largest_frequency(degree, factor, path, monkeypatch):
    """2 x 3 x 2 free cells of 0.5 x 0.4 x 0.25: time elements of 0.99 and 1.01 of the limit
    over the dense largest frequency pass and are refused (--elements), on the tensor path
    (asked for, or auto's); the space-time path refuses the box itself (--depth)."""
    import types

    from app.cli import wave_run

    monkeypatch.setattr(wave_run, "_run", lambda *args: types.SimpleNamespace(report={}, levels=()))
    cells, extent = (2, 3, 2), (1.0, 1.2, 0.5)
    h = factor * LIMITS[degree] / dense_box_frequency(degree, cells, extent)
    argv = [*box(None, degree, sides=(), extent=extent, cells=cells), "--u0", "0",
            "--t-end", 9.5 * h, "--elements", 10, "--dt-first", h / 2, "--quiet"]
    argv += ["--assembly", path.partition("-")[0]]
    try:
        execute([str(a) for a in argv])
        refused = None
    except InputError as error:
        refused = error.key
    expected = "depth" if path == "spacetime-refused" else None if factor < 1 else "elements"
    assert refused == expected


def refusal(argv, capsys):
    assert run_cli(PROG, main, [*map(str, argv), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize("argv, expected", [
    (["--de", 1], "unrecognized arguments: --de"),
    (["--len", 4], "unrecognized arguments: --len"),
    (["--depth", 1, "--nz", 2], "--depth: three space dimensions need --height"),
    (["--height", 1, "--ny", 2, "--depth", 1], "--depth: three space dimensions need --nz"),
    (["--height", 1, "--ny", 2, "--depth", 1, "--nz", 2, "--assembly", "spacetime"],
     "--depth: the box has no space-time"),
    (["--nz", 2], "--nz: is for three space dimensions"),
    (["--front", 0], "--front: is a side of the box"),
    (["--height", 1, "--ny", 2, "--u0", "z"], "--u0"),
    (["--height", 1, "--ny", 2, "--depth", 1, "--nz", 2, "--method", "newmark",
      "--boundary", "side=0"], "the box has no side 'side'"),
])
def test_3d_refusals_are_one_line(argv, expected, capsys):
    line = refusal(argv, capsys)
    assert expected in line, line


def test_a_triangle_file_on_the_space_time_path_is_refused(tmp_path, capsys):
    mesh = gmsh_file(tmp_path, "triangle", 2)
    line = refusal(["--mesh", mesh, "--assembly", "spacetime"], capsys)
    assert "--mesh" in line and "triangle cells" in line and "--assembly tensor" in line
    line = refusal(["--mesh", mesh, "--handoff", "residual"], capsys)
    assert line.partition(": error: ")[2].startswith("--handoff: needs the space-time path")
    assert "--mesh" in line and "triangle cells" in line and "--handoff residual" in line


@pytest.mark.parametrize("cell, path", [("triangle", "tensor"), ("quadrilateral", "spacetime")])
def test_auto_runs_a_mesh_file_on_the_path_that_takes_it(cell, path, tmp_path):
    """auto: a file of quadrilaterals extrudes (the space-time path, the reference), one of
    triangles does not (the tensor path), and both solve the standing mode."""
    found = report(["--mesh", gmsh_file(tmp_path, cell, 4), "--boundary", "wall=0",
                    *standing(2, 8), *PENALTY])
    assert found["assembly"] == path
    assert found["l2_error"] < 0.05


@pytest.mark.mpi
def test_two_ranks_give_the_serial_3d_run(tmp_path):
    """Q2 on 2 x 2 x 3 cells, Dirichlet and free sides, a source in z: the 2-rank CSV and
    errors are the serial ones."""
    argv = [*box(None, 2, sides=("left", "back"), cells=(2, 2, 3)), *standing(3, 5),
            "--force", "z*cos(t)", "--exact", "none", "--u0", "sin(pi*x)*sin(pi*z)",
            *PATHS["tensor"]]
    serial = execute([str(a) for a in argv])[1]
    out = tmp_path / "final.csv"
    result = run_module("app.wave", *argv, "--final-csv", out, "--json", tmp_path / "r.json",
                        ranks=2)
    assert result.returncode == 0, result.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert json.loads((tmp_path / "r.json").read_text())["ranks"] == 2
    assert np.abs(rows[:, :3] - serial.x_levels).max() < 1e-14
    assert np.abs(rows[:, 3] - serial.u_final[0]).max() < 1e-11 * np.abs(rows[:, 3]).max()
    assert np.abs(rows[:, 4] - serial.v_final).max() < 1e-11 * np.abs(rows[:, 4]).max()
