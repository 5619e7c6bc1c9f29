"""--adapt: slabs with graded meshes in x of their own (app/adapt/adapt.py,
app/adapt/adapt_mesh.py).

Against independent figures: the blocks and vertices a hand count gives, the hand-off onto
a nested mesh against the coarse function's own polynomials (numpy's polyfit on each cell),
the uniform slab run when every block is fine, the exact solution's convergence rates when
the meshes are refined together, and the serial run under mpirun -n 2.
"""

import numpy as np
import pytest

from tests.conftest import ADAPT_EVERY_SLAB, serial_and_two_ranks

# a pulse in the middle of a domain twice as long as it travels: coarse blocks at the ends
LONG = ["--length", 40, "--u0", "exp(-(x - 20)**2/2)", "--exact", "reflections",
        "--t-end", 6, "--slabs", 6, "--quiet", "--eps", 1e-12]


def run(*args):
    from app.wave import execute

    return execute([str(a) for a in [*LONG, *args]])[1]


def test_blocks_and_vertices_by_hand():
    from app.adapt.adapt_mesh import graded_vertices, mark_blocks

    nx, coarse, length = 16, 4, 8.0  # h = 0.5; blocks of vertices 0-4, 4-8, 8-12, 12-16
    indicator = np.zeros(nx + 1)
    indicator[9] = 2.0
    indicator[1] = 0.9  # below half the maximum
    marked = mark_blocks(indicator, nx, coarse, 0.5, 0.0, length)
    assert marked.tolist() == [False, False, True, False]
    # vertices <= 8 from sums of h = 0.5 and its halves: a few roundings (ulp(16) = 3.6e-15)
    assert graded_vertices(marked, nx, coarse, length) * 2 == pytest.approx(
        [0, 4, 8, 9, 10, 11, 12, 16], rel=0, abs=1e-14)
    # a margin of 1.5 h reaches into both neighbours of the hot block, not further
    assert mark_blocks(indicator, nx, coarse, 0.5, 0.75, length).tolist() == \
        [False, True, True, True]
    assert mark_blocks(indicator, nx, coarse, 0.4, 0.0, length).tolist() == \
        [True, False, True, False]
    assert mark_blocks(indicator, nx, coarse, 0.0, 0.0, length).all()
    # 18 cells: a last block of two cells, its end a vertex of the coarsest mesh too
    assert graded_vertices(np.zeros(5, dtype=bool), 18, coarse, 9.0) * 2 == pytest.approx(
        [0, 4, 8, 12, 16, 18], rel=0, abs=1e-14)
    indicator[8] = 3.0  # a vertex two blocks share heats both
    assert mark_blocks(indicator, nx, coarse, 0.9, 0.0, length).tolist() == \
        [False, True, True, False]


def test_energy_norm_of_known_functions():
    """(u, v) = (x^3, x^3) in P3 on one graded mesh against (0, 0) on another: the energy
    norm sqrt(int v^2 + a^2 u'^2) = sqrt(L^7/7 + 9 a^2 L^5/5)."""
    from app.adapt.adapt_mesh import IntervalFunction, energy_difference

    def p3(vertices, field):
        nodes = np.concatenate([np.linspace(a, b, 4)[:-1] for a, b in
                                zip(vertices[:-1], vertices[1:])] + [vertices[-1:]])
        return IntervalFunction(nodes, np.column_stack([field(nodes)] * 2),
                                np.arange(len(nodes)), 3)

    length, alpha = 3.0, 0.7
    a = p3(np.array([0.0, 0.5, 2.0, 3.0]), lambda x: x**3)
    b = p3(np.array([0.0, 1.0, 1.25, 3.0]), np.zeros_like)
    # an exact rule (polynomials) summed over ~20 points, then sqrt: ~20 roundings of
    # positive terms, 20 EPS / 2 = 2e-15 relative; rel 1e-13 holds on any CPU
    assert energy_difference(a, b, alpha) == pytest.approx(
        np.sqrt(length**7 / 7 + 9 * alpha**2 * length**5 / 5), rel=1e-13)


@pytest.mark.parametrize("degree, transfer", [(1, "interpolate"), (3, "interpolate"),
                                              (2, "project")])
def test_handoff_onto_a_nested_mesh_is_exact(degree, transfer):
    """u and the reaction's velocity of a coarse mesh, random P_k functions, onto a mesh
    that refines it: u at the new nodes is the coarse cell's polynomial there (numpy's
    polyfit through the cell's nodes), the new reaction M_new v_new, the reported energy
    error zero."""
    from mpi4py import MPI

    from app.adapt.adapt import _Mesh
    from app.adapt.adapt_mesh import graded_vertices
    from app.tensor.tensor_wave import load_degrees
    from app.common.timing import Phases
    from app.wave import execute

    values = execute([*map(str, LONG), "--degree", degree, "--nx", 16, "--elements", 12])[0]
    coarse_marks, fine_marks = [False, True, False, False], [True, True, False, True]
    meshes = [_Mesh(values, MPI.COMM_WORLD, 1.0, Phases(MPI.COMM_WORLD), load_degrees(values),
                    graded_vertices(np.array(marks), 16, 4, 40.0))
              for marks in (coarse_marks, fine_marks)]
    old, new = meshes
    rng = np.random.default_rng(3)
    u_old, v_old = rng.standard_normal((2, old.stepper.n))
    old.stepper.resume(1.0, u_old, _mass(old.system.M, v_old))
    error = new.take_over(old.state(1.0), 1.0, transfer, values["alpha"])
    x_old = old.system.V.tabulate_dof_coordinates()[:old.stepper.n, 0]
    x_new = new.system.V.tabulate_dof_coordinates()[:new.stepper.n, 0]
    expected_u, expected_v = (_cellwise(x_old, f, degree, x_new) for f in (u_old, v_old))
    scale = np.abs(u_old).max()
    assert np.abs(new.stepper.levels[:, -1] - expected_u).max() < 1e-12 * scale
    assert np.abs(new.stepper.reaction - _mass(new.system.M, expected_v)).max() < \
        1e-12 * np.abs(new.stepper.reaction).max()
    assert error < 1e-12 * scale
    for mesh in meshes:
        mesh.destroy()


def test_velocity_at_a_moving_dirichlet_end():
    """At a Dirichlet DOF the reaction holds the end's force (the boundary term of
    a(u_h, phi)), no moment of v: a velocity w with w(0) = g'(t) is recovered from M w on
    the free DOFs (to 1e-9; g' by differences), whatever that entry holds."""
    from mpi4py import MPI

    from app.adapt.adapt_mesh import GradedSpace, graded_vertices
    from app.common.timing import Phases
    from app.wave import execute

    values = execute([*map(str, MOVING[:MOVING.index("--degree")]), "--degree", 2, "--nx",
                      16, "--elements", 24, "--left", "0.1*sin(t)"])[0]
    space = GradedSpace(values, MPI.COMM_WORLD, 0.0, Phases(MPI.COMM_WORLD), None,
                        graded_vertices(np.array([True, False, True, False]), 16, 4, 40.0))
    owned = space.system.V.dofmap.index_map.size_local
    x, t = space.system.V.tabulate_dof_coordinates()[:owned, 0], 1.3
    w = 0.1 * np.cos(t) + 1e-3 * x * (40 - x) * np.sin(x / 3)
    reaction = space.mass_times(w)
    reaction[space.fixed] = 123.0
    state = space.state_of(np.zeros(owned), reaction, t)
    assert len(space.fixed) == 1 and np.abs(state(x)[:, 1] - w).max() < 1e-9
    space.destroy()


def _mass(M, values):
    x, y = M.createVecRight(), M.createVecLeft()
    x.array[:] = values
    M.mult(x, y)
    return y.array_r.copy()


def _cellwise(x, f, degree, at):
    """The P_k function of nodes x (one rank: all of them) and values f at the points at,
    each point by the polynomial fitted through its cell's k + 1 nodes."""
    order = np.argsort(x)
    x, f = x[order], f[order]
    vertices = x[::degree]
    out = np.empty(len(at))
    for i, p in enumerate(at):
        cell = min(np.searchsorted(vertices, p, side="right") - 1, len(vertices) - 2)
        nodes = slice(cell * degree, cell * degree + degree + 1)
        a, h = x[nodes][0], x[nodes][-1] - x[nodes][0]  # on [0, 1]: a well-posed fit
        out[i] = np.polyval(np.polyfit((x[nodes] - a) / h, f[nodes], degree), (p - a) / h)
    return out


def test_every_block_marked_is_the_uniform_slab_run():
    args = ["--degree", 2, "--nx", 80, "--elements", 60]
    adaptive = run(*args, "--adapt", *ADAPT_EVERY_SLAB, "--adapt-threshold", 0)
    uniform = run(*args, "--assembly", "tensor")
    scale = np.abs(uniform.u_final).max()
    # node positions <= 8 by two constructions of one mesh: a few roundings (ulp 1.8e-15)
    assert adaptive.x_levels == pytest.approx(uniform.x_levels, rel=0, abs=1e-13)
    assert np.abs(adaptive.u_final - uniform.u_final).max() < 1e-12 * scale
    assert np.abs(adaptive.v_final - uniform.v_final).max() < 1e-12 * np.abs(
        uniform.v_final).max()
    report = adaptive.report
    assert report["dofs_per_slab"] == [161] * 6
    assert report["dofs"] == 161 * (2 * 60 + 1) == uniform.report["dofs"]
    assert report["l2_error"] == pytest.approx(uniform.report["l2_error"], rel=1e-10)


def test_first_mesh_by_hand():
    """u0 = exp(-(x - 20)^2/2) reaches 1e-4 for |x - 20| <= 4.29: the fine vertices 15.75 ..
    24.25 (h = 0.25) lie in the blocks [14, 16] .. [24, 26] (8 cells of 0.25 each); a margin
    of one coarse cell (2) and what the wave travels in a slab of 1 (a x 1) widen that span
    by 3 to (11, 29), which the blocks [10, 12] .. [28, 30] cover: 10 fine blocks of 8 cells
    and 10 coarse cells, 90 cells. The mesh serves --adapt-every 3 slabs at most."""
    report = run("--degree", 2, "--nx", 160, "--elements", 120, "--adapt",
                 "--adapt-threshold", 1e-4, "--adapt-margin", 1, "--adapt-every", 3).report
    assert report["dofs_per_slab"][:3] == [2 * (10 * 8 + 10) + 1] * 3
    assert report["remesh_times"][0] == pytest.approx(3.0, abs=0.05)  # the 4th slab's start


def test_refined_together_the_rates_of_the_method():
    """Q2: the error at T (vertices) falls as h^4, the space-time L2 error as h^3, while
    the meshes stay graded (fewer DOFs a slab than the uniform 2 nx + 1)."""
    found = []
    for nx in (160, 320):
        report = run("--degree", 2, "--nx", nx, "--elements", 3 * nx // 4, "--adapt",
                     *ADAPT_EVERY_SLAB,
                     "--adapt-threshold", 1e-4).report
        assert max(report["dofs_per_slab"]) < 0.7 * (2 * nx + 1)
        found.append((report["max_error_final_vertices"], report["l2_error"]))
    # and the coarse blocks cost nothing visible: the uniform run's error to 1 %
    uniform = run("--degree", 2, "--nx", 160, "--elements", 120, "--assembly", "tensor")
    assert found[0][0] == pytest.approx(uniform.report["max_error_final_vertices"], rel=0.01)
    (vertex_coarse, l2_coarse), (vertex_fine, l2_fine) = found
    assert abs(np.log2(vertex_coarse / vertex_fine) - 4.0) < 0.2
    assert abs(np.log2(l2_coarse / l2_fine) - 3.0) < 0.2


def test_fig9_graded_slabs_against_the_uniform_ones():
    """scenes/fig10-graded.toml (the paper's Fig. 9) against Fig. 10's uniform slabs: the
    error at T within 0.2 % (measured 0.003 %) for under 80 % of the DOF-levels (74 %)."""
    from app.wave import execute

    graded = execute(["--scene", "fig10-graded", "--quiet"])[1].report
    uniform = execute(["--scene", "fig10", "--assembly", "tensor", "--quiet"])[1].report
    assert graded["max_error_final"] == pytest.approx(uniform["max_error_final"], rel=2e-3)
    assert graded["dofs"] < 0.8 * uniform["dofs"]
    assert max(graded["dofs_per_slab"]) < 134 == uniform["nx"] + 1


@pytest.mark.mpi
def test_two_ranks_give_the_serial_run(tmp_path):
    argv = [*LONG, "--degree", 2, "--nx", 120, "--elements", 90, "--adapt", *ADAPT_EVERY_SLAB,
            "--adapt-threshold", 1e-3, "--adapt-every", 2]
    serial, rows, report = serial_and_two_ranks(argv, tmp_path)
    scale = np.abs(serial.u_final).max()
    assert rows[:, 0] == pytest.approx(serial.x_levels, rel=0, abs=1e-12)
    assert np.abs(rows[:, 1] - serial.u_final[0]).max() < 1e-9 * scale
    assert report["dofs_per_slab"] == serial.report["dofs_per_slab"]
    assert report["remesh_times"] == serial.report["remesh_times"]
    assert len(set(report["dofs_per_slab"])) > 1  # the mesh changed on the way
    assert report["handoff_error"] == pytest.approx(serial.report["handoff_error"],
                                                    rel=1e-6, abs=1e-9 * scale)


def test_series_has_a_mesh_per_graded_slab(tmp_path):
    """The u(x) series on changing meshes: each level on the mesh its XDMF names (h5py),
    near the exact solution there at its time; meshio reads every level; the last level
    is the final CSV, on the last mesh's nodes; the plot is drawn."""
    import xml.etree.ElementTree as ET

    import h5py
    import meshio

    from app.wave import main
    from tests.conftest import png_pixels

    main([*map(str, LONG), "--degree", 2, "--nx", 80, "--elements", 60, "--adapt",
          *ADAPT_EVERY_SLAB,
          "--xdmf", tmp_path / "u.xdmf", "--final-csv", tmp_path / "u.csv",
          "--plot", tmp_path / "u.png"])
    def exact(x, t):  # d'Alembert: by t = 6 the pulse is far from the ends
        return 0.5 * (np.exp(-(x - t - 20) ** 2 / 2) + np.exp(-(x + t - 20) ** 2 / 2))

    # FILE.xdmf is the series (no space-time field on changing meshes), nothing else
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.csv", "u.h5", "u.png", "u.xdmf"]
    levels = ET.parse(tmp_path / "u.xdmf").getroot().findall(".//Grid/Grid")
    assert len(levels) == 2 * 60 + 1
    worst, sizes = 0.0, set()
    with h5py.File(tmp_path / "u.h5") as h5:
        assert len(h5["Mesh"]) >= 2
        for level in levels:
            items = [item.text.split(":")[1] for item in level.iter("DataItem")]
            x = h5[items[1]][:, 0]  # Topology, Geometry, Attribute
            u = h5[items[2]][:, 0]
            sizes.add(len(x))
            worst = max(worst, np.abs(u - exact(x, float(level.find("Time").get("Value")))).max())
    # the error at T is 6.8e-4 (a level on another mesh's nodes would be off by 0.1 and more)
    assert len(sizes) == len(h5py.File(tmp_path / "u.h5")["Mesh"]) and worst < 2e-3
    rows = np.loadtxt(tmp_path / "u.csv", delimiter=",", skiprows=1)
    with meshio.xdmf.TimeSeriesReader(tmp_path / "u.xdmf") as reader:
        reader.read_points_cells()
        assert reader.num_steps == len(levels)
        t, data, _ = reader.read_data(reader.num_steps - 1)
    assert t == 6.0 and len(data["u"]) == len(rows)
    assert np.abs(data["u"][:, 0] - rows[:, 1]).max() == 0.0  # one array, two files: exact
    png_pixels(tmp_path / "u.png", 1100, 572)


# --adapt --assembly spacetime (app/adapt/adapt_slabs.py): the graded meshes as space-time slabs.
# A pulse moving right (v0 = -u0'), so that the meshes coarsen behind it: the hand-offs
# onto a coarser mesh are not exact, and the two engines must lose the same.
MOVING = ["--length", 40, "--u0", "exp(-(x - 12)**2/2)", "--v0", "(x - 12)*exp(-(x - 12)**2/2)",
          "--t-end", 12, "--slabs", 6, "--quiet", "--eps", 1e-12, "--degree", 2, "--nx", 80,
          "--elements", 80, "--adapt", *ADAPT_EVERY_SLAB,
"--adapt-coarse", 4, "--adapt-threshold", 1e-2]


def moving(*args):
    from app.wave import execute

    return execute([str(a) for a in [*MOVING, *args]])[1]


def test_spacetime_every_block_marked_is_the_uniform_spacetime_slab_run():
    """Every block fine: one mesh, the uniform one, and the space-time slab run's numbers
    (u, v at T to 1e-12), its DOFs, its L2 error; every hand-off the slabs' own (0.0)."""
    args = ["--degree", 2, "--nx", 80, "--elements", 60, "--assembly", "spacetime"]
    adaptive = run(*args, "--adapt", *ADAPT_EVERY_SLAB, "--adapt-threshold", 0)
    uniform = run(*args)
    scale = np.abs(uniform.u_final).max()
    # node positions <= 8 by two constructions of one mesh: a few roundings (ulp 1.8e-15)
    assert adaptive.x_levels == pytest.approx(uniform.x_levels, rel=0, abs=1e-13)
    assert np.abs(adaptive.u_final - uniform.u_final).max() < 1e-12 * scale
    assert np.abs(adaptive.v_final - uniform.v_final).max() < 1e-12 * np.abs(
        uniform.v_final).max()
    report = adaptive.report
    assert report["assembly"] == "spacetime" == uniform.report["assembly"]
    assert report["dofs_per_slab"] == [161] * 6 and report["handoff_error"] == [0.0] * 5
    assert report["dofs"] == 161 * (2 * 60 + 1) == uniform.report["dofs"]
    assert report["slab_dofs"] == 161 * (2 * 10 + 1) == uniform.report["slab_dofs"]
    assert report["l2_error"] == pytest.approx(uniform.report["l2_error"], rel=1e-10)


@pytest.mark.parametrize("transfer, extra", [
    ("project", []), ("interpolate", []),
    # a moving Dirichlet end (its reaction is the end's force, no moment of v) and a source
    ("project", ["--right", "0.05*sin(2*t)", "--force", "0.1*exp(-(x - 30)**2)*sin(t)"])])
def test_spacetime_adaptive_is_the_tensor_adaptive_run(transfer, extra):
    """The same graded meshes, hand-off errors and u, v at T (to 1e-9 of their largest;
    1e-8 with a source) on the space-time slabs as on the tensor engine, with meshes that
    coarsen (hand-off
    errors of 5e-4, measured) and refine."""
    spacetime = moving("--adapt-transfer", transfer, *extra, "--assembly", "spacetime")
    tensor = moving("--adapt-transfer", transfer, *extra, "--assembly", "tensor")
    ours, theirs = spacetime.report, tensor.report
    assert (ours["assembly"], theirs["assembly"]) == ("spacetime", "tensor")
    assert ours["dofs_per_slab"] == theirs["dofs_per_slab"]
    assert len(set(ours["dofs_per_slab"])) > 1 and max(ours["handoff_error"]) > 1e-4
    assert ours["handoff_error"] == pytest.approx(theirs["handoff_error"], rel=1e-6,
                                                  abs=1e-12)
    assert (ours["dofs"], ours["slab_dofs"]) == (theirs["dofs"], theirs["slab_dofs"])
    assert spacetime.x_levels == pytest.approx(tensor.x_levels, rel=0, abs=1e-12)
    # with a source the loads differ: a space-time slab integrates it on the graded cells,
    # the tensor engine's nested mesh on the fine ones (measured 2.0e-9 of max|u| apart)
    relative = 1e-8 if "--force" in extra else 1e-9
    for ours_at_t, theirs_at_t in ((spacetime.u_final, tensor.u_final),
                                   (spacetime.v_final, tensor.v_final)):
        assert np.abs(ours_at_t - theirs_at_t).max() < relative * np.abs(theirs_at_t).max()


def test_spacetime_series_is_the_tensor_series(tmp_path):
    """The u(x) series of the space-time variant, a mesh per graded slab: every level on
    the tensor run's mesh, with its values (to 1e-9) and time."""
    import xml.etree.ElementTree as ET

    import h5py

    from app.wave import main

    def levels(assembly):
        path = tmp_path / f"{assembly}.xdmf"
        main([*map(str, MOVING), "--assembly", assembly, "--xdmf", path])
        found = []
        with h5py.File(path.with_suffix(".h5")) as h5:
            for level in ET.parse(path).getroot().findall(".//Grid/Grid"):
                items = [item.text.split(":")[1] for item in level.iter("DataItem")]
                found.append((float(level.find("Time").get("Value")), h5[items[1]][:, 0],
                              h5[items[2]][:, 0]))
        return found

    ours, theirs = levels("spacetime"), levels("tensor")
    assert len(ours) == len(theirs) == 2 * 80 + 1
    assert len({len(x) for _, x, _ in ours}) > 1  # the mesh changed on the way
    for (t, x, u), (t_ref, x_ref, u_ref) in zip(ours, theirs):
        assert t == pytest.approx(t_ref, rel=0, abs=1e-12)
        assert x == pytest.approx(x_ref, rel=0, abs=1e-12)
        assert np.abs(u - u_ref).max() < 1e-9


def test_spacetime_refuses_a_scripts_forms():
    """A script's own forms are not the graded slabs' (they would be dropped silently)."""
    from app.common.errors import InputError
    from app.wave import execute

    with pytest.raises(InputError) as refused:
        execute([*map(str, MOVING), "--assembly", "spacetime"],
                forms=lambda problem: problem.default_forms())
    assert refused.value.key == "adapt"


@pytest.mark.mpi
def test_spacetime_two_ranks_give_the_serial_run(tmp_path):
    serial, rows, report = serial_and_two_ranks([*MOVING, "--assembly", "spacetime"], tmp_path)
    scale = np.abs(serial.u_final).max()
    assert report["assembly"] == "spacetime" and report["ranks"] == 2
    assert rows[:, 0] == pytest.approx(serial.x_levels, rel=0, abs=1e-12)
    assert np.abs(rows[:, 1] - serial.u_final[0]).max() < 1e-9 * scale
    assert np.abs(rows[:, 2] - serial.v_final).max() < 1e-9 * np.abs(serial.v_final).max()
    assert report["dofs_per_slab"] == serial.report["dofs_per_slab"]
    assert len(set(report["dofs_per_slab"])) > 1
    assert report["handoff_error"] == pytest.approx(serial.report["handoff_error"],
                                                    rel=1e-6, abs=1e-9 * scale)
