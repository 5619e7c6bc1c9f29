"""The wave equation on the (x, t) mesh: convergence, MPI, the guard, outputs, custom forms."""

import csv
import json

import numpy as np
import pytest

from app.checks.stability import (
    critical_omega,
    first_stop_band,
    largest_stable_step,
    spatial_frequency_factor,
    wave_frequency_bound,
)
from app.inputs.options import load_scene, run_cli, shipped_scenes
from app.wave import PROG, main
from tests.conftest import (
    PYTHON,
    REPO,
    assert_same_figures,
    assert_same_to_round_off,
    blown_up,
    read_series,
    reports_by_rank,
    run_module,
)

# the shipped scenarios (scenes/pulse.toml, scenes/manufactured.toml), which the benchmarks
# use too; u = sin(x) cos(2t) + x t / 2 with a = 1 on [0, 20]: f = u_tt - u_xx = -3 sin(x) cos(2t)
PULSE = ["--scene", "pulse"]
MANUFACTURED = ["--scene", "manufactured"]


def stable_axis(degree, nx, t_end, length=20.0, safety=0.8):
    """Time-axis options at 80 % of the stability limit, first element h^2/T (SFD)."""
    h_t = safety * largest_stable_step(wave_frequency_bound(degree, 1.0, length / nx), degree)
    n = int(np.ceil(t_end / h_t))
    return ["--nx", nx, "--length", length, "--t-end", t_end, "--elements", n + 1,
            "--dt-first", (t_end / n) ** 2 / t_end]


def report_of(args, tmp_path, name="r.json"):
    out = tmp_path / name
    assert main([*map(str, args), "--json", str(out), "--quiet", "--overwrite"]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("case", ["pulse", "manufactured"])
@pytest.mark.parametrize("degree, meshes", [(1, (40, 80)), (2, (20, 40)), (3, (20, 40))])
def test_converges_at_order_k_plus_1(case, degree, meshes, tmp_path):
    data = PULSE if case == "pulse" else MANUFACTURED
    reports = [report_of([*data, "--degree", degree, "--eps", 1e-12,
                          *stable_axis(degree, nx, 8.0)], tmp_path) for nx in meshes]
    final = np.log2(reports[0]["max_error_final"] / reports[1]["max_error_final"])
    l2 = np.log2(reports[0]["l2_error"] / reports[1]["l2_error"])
    # measured L2 1.94-1.96, 3.01-3.52, 4.03-4.18; at T 1.80-1.96, 3.74-4.09, 4.00-4.91
    assert -0.3 <= l2 - (degree + 1) <= 0.7, (l2, reports)
    assert degree + 1 - 0.3 <= final <= 2 * degree + 0.5, (final, reports)


def read_csv(path):
    with open(path) as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def test_final_csv_has_every_final_dof_and_the_exact_rate(tmp_path):
    out = tmp_path / "final.csv"
    args = [*MANUFACTURED, "--degree", 3, "--eps", 1e-12, *stable_axis(3, 20, 4.0)]
    assert main([*map(str, args), "--final-csv", str(out), "--quiet"]) == 0
    header, data = read_csv(out)
    assert header == ["x", "u", "v"] and len(data) == 3 * 20 + 1
    x = data[:, 0]
    assert np.all(np.diff(x) > 0) and x[0] == 0.0 and x[-1] == pytest.approx(20.0)
    assert np.abs(data[:, 1] - (np.sin(x) * np.cos(8) + 2 * x)).max() < 5e-4
    assert np.abs(data[:, 2] - (-2 * np.sin(x) * np.sin(8) + 0.5 * x)).max() < 5e-3


@pytest.mark.mpi
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_two_ranks_give_the_serial_final_state(degree, tmp_path):
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", *MANUFACTURED, "--degree", degree,
                            *stable_axis(degree, 16, 3.0), "--final-csv", out, "--quiet",
                            "--json", tmp_path / f"{ranks}.json", ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals.append(read_csv(out)[1])
    assert_same_to_round_off(finals[0], finals[1])
    # the error figures to the round-off of the solution (sizes up to 40)
    assert_same_figures(*reports_by_rank(tmp_path), f"Q{degree}", absolute=1e-9)


@pytest.mark.mpi
def test_superlu_dist_gives_the_mumps_solution_on_1_and_2_ranks(tmp_path):
    """SuperLU_dist (static pivoting, time-shifted rows) solves what MUMPS solves."""
    finals = {}
    for solver, ranks in (("mumps", 1), ("superlu_dist", 1), ("superlu_dist", 2)):
        out = tmp_path / f"{solver}-{ranks}.csv"
        result = run_module("app.wave", *MANUFACTURED, "--degree", 2,
                            *stable_axis(2, 40, 3.0), "--solver", solver, "--final-csv", out,
                            "--assembly", "spacetime", "--quiet", ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals[solver, ranks] = read_csv(out)[1]
    reference = finals["mumps", 1]
    x = reference[:, 0]
    exact = np.sin(x) * np.cos(6.0) + 1.5 * x  # u(x, 3)
    assert np.abs(reference[:, 1] - exact).max() < 1e-3  # Q2, h_x = 0.5: 1.8e-4
    for key in (("superlu_dist", 1), ("superlu_dist", 2)):
        assert_same_to_round_off(reference, finals[key], relative=1e-9)


def test_unstable_axis_is_refused_before_assembly(tmp_path, capsys, monkeypatch):
    import app.spacetime.system

    def no_assembly(*args, **kwargs):
        raise AssertionError("assembled an unstable system")

    monkeypatch.setattr(app.spacetime.system, "PWRSystem", no_assembly)
    out = tmp_path / "r.json"
    code = run_cli(PROG, main, ["--degree", "2", "--nx", "20", "--elements", "20",
                                "--assembly", "spacetime", "--json", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    h_stable = largest_stable_step(wave_frequency_bound(2, 1.0, 1.0), 2)
    assert "unstable" in err and f"at most {h_stable:.4g}" in err and "--allow-unstable" in err
    assert not out.exists()


def test_allow_unstable_runs_and_its_blow_up_ends_with_exit_1(tmp_path, capsys):
    """Past the limit the run goes on, and its growth is the answer's end: exit 1."""
    size = blown_up(PROG, main, ["--degree", 2, "--nx", 20, "--elements", 20, *PULSE,
                                 "--allow-unstable"], capsys, tmp_path / "r.json")
    assert size > 1e3  # |u0| <= 1, and the exact solution too


def test_paper_example_5_sits_on_the_edge_and_stays_bounded(tmp_path, capsys):
    edge = report_of(["--u0", "exp(-(x - 10)**2/8)", "--exact", "reflections"], tmp_path)
    assert edge["stability_ratio"] == pytest.approx(1.0, abs=1e-12)
    assert edge["max_error_final"] < 1e-3
    beyond = ["--t-end", 52.5, "--elements", 50, "--dt-first", 1.05,
              "--u0", "exp(-(x - 10)**2/8)", "--exact", "reflections"]
    assert run_cli(PROG, main, [*map(str, beyond), "--quiet"]) == 2
    assert "unstable" in capsys.readouterr().err
    blown = report_of([*beyond, "--allow-unstable"], tmp_path)
    assert blown["stability_ratio"] == pytest.approx(1.05, rel=1e-9)
    assert blown["max_error_final"] > 1.0


def test_guard_constants_are_the_measured_limits():
    assert [critical_omega(k) for k in (1, 2, 3)] == pytest.approx([3.4641, 3.1623, 3.1425],
                                                                   abs=1e-4)
    assert [spatial_frequency_factor(k) for k in (1, 2, 3)] == pytest.approx(
        [3.46, 7.75, 13.0], abs=0.05)


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_element_bound_is_the_true_largest_frequency_of_free_ends(degree):
    """Dense generalized eigenvalues of an assembled 1D P_k free-free mesh."""
    from app.checks.stability import element_pencil

    M_e, K_e = element_pencil(degree)
    n, h = 7, 0.5
    size = n * degree + 1
    M, K = np.zeros((size, size)), np.zeros((size, size))
    for c in range(n):
        dofs = [c * degree, c * degree + degree] + [c * degree + i for i in range(1, degree)]
        M[np.ix_(dofs, dofs)] += h * M_e
        K[np.ix_(dofs, dofs)] += K_e / h
    w_max = np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real.max())
    assert w_max == pytest.approx(spatial_frequency_factor(degree) / h, rel=1e-10)


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_ode_blow_up_boundary_is_the_guards_critical_value(degree):
    """Single DOF, many elements: bounded just below w h = critical, growing just above."""
    from app.spacetime.ode import Oscillator, solve_oscillator
    from meshes.grading import time_nodes

    def amplitude(omega_h, elements):
        problem = Oscillator(1.0, 0.0, omega_h**2, 1.0, 0.0)
        nodes = time_nodes(elements + 1e-3, elements + 1, dt_first=1e-3)
        return np.abs(solve_oscillator(problem, nodes, degree, 1e-12).nodes()[1]).max()

    low, high = first_stop_band(degree)
    assert low == pytest.approx(critical_omega(degree))
    below = 0.99 * low
    assert amplitude(below, 400) < min(10.0, 1.05 * amplitude(below, 100))
    inside = min(1.01 * low, (low + high) / 2)
    assert amplitude(inside, 400) > 10 and amplitude(inside, 400) > 5 * amplitude(inside, 100)


def read_xdmf_field(path):
    """Points, quads and the last u of a DOLFINx XDMF file, read by meshio."""
    import meshio

    with meshio.xdmf.TimeSeriesReader(path) as reader:
        points, cells = reader.read_points_cells()
        _, data, _ = reader.read_data(reader.num_steps - 1)
    return points, cells, data["u"].ravel()


def test_default_scene_files_open_in_meshio_and_h5py(tmp_path):
    xdmf, final = tmp_path / "ex5.xdmf", tmp_path / "final.csv"
    assert main(["--xdmf", str(xdmf), "--final-csv", str(final), "--quiet"]) == 0
    final_u = read_csv(final)[1][:, 1]
    points, cells, u = read_xdmf_field(xdmf)
    assert len(points) == 21 * 52 and [(c.type, len(c.data)) for c in cells] == [("quad", 1020)]
    assert u.shape == (21 * 52,) and np.all(np.isfinite(u))
    top = np.isclose(points[:, 1], 50.01)
    # the final level through XDMF and through the CSV: the same doubles (measured equal);
    # 1e-14 only for the refined mesh's node order, values ~1
    assert np.allclose(u[top][np.argsort(points[top, 0])], final_u, atol=1e-14, rtol=0)
    points, times, rows = read_series(tmp_path / "ex5-series.h5")
    x, last = points[:, 0], rows[-1]
    assert len(x) == 21 and len(times) == 52 and times[-1] == pytest.approx(50.01)
    assert np.allclose(last[np.argsort(x)], final_u, atol=1e-14, rtol=0)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def scene_dofs(scene):
    table = load_scene(scene)
    k = table.get("degree", 1)
    return (table.get("nx", 20) * k + 1) * (table.get("elements", 51) * k + 1)


# the error at T of each wave scene (measured: 1.24e-3, 2.90e-2, 2.90e-2, 1.85e-3, 2.23e-3,
# 2.58e-3)
SCENE_ERROR = {"ex5": 1.3e-3, "fig10": 3.0e-2, "fig10-graded": 3.0e-2, "pulse": 2.0e-3,
               "manufactured": 2.4e-3, "long-pulse": 2.7e-3}


@pytest.mark.parametrize("scene", [
    s if scene_dofs(s) < 2e5 else pytest.param(s, marks=pytest.mark.slow)
    for s in shipped_scenes() if load_scene(s).get("problem") == "wave"
    and "height" not in load_scene(s)])
def test_every_shipped_wave_scene_runs(scene, tmp_path):
    """Each scene's error at T against its exact solution, just under its own bound (the
    rectangle's scenes: tests/test_plots2d.py)."""
    report = report_of(["--scene", scene], tmp_path)
    assert report["scene"] == scene
    assert report["max_error_final"] < SCENE_ERROR[scene]


def test_q3_output_keeps_every_node(tmp_path):
    xdmf = tmp_path / "q3.xdmf"
    axis = stable_axis(3, 12, 0.5)
    assert main([*map(str, [*MANUFACTURED, "--degree", 3, *axis, "--xdmf", xdmf]),
                 "--quiet"]) == 0
    points, cells, u = read_xdmf_field(xdmf)
    assert len(points) == (3 * 12 + 1) * (3 * axis[7] + 1)
    assert len(cells[0].data) == 9 * 12 * axis[7]
    x, t = points[:, 0], points[:, 1]
    assert np.abs(u - (np.sin(x) * np.cos(2 * t) + 0.5 * x * t)).max() < 1e-2


def test_klein_gordon_example_solves_the_modified_equation(tmp_path):
    modes = ["--u0", "cos(pi*x/20)", "--degree", 2, "--nx", 20, "--elements", 110,
             "--t-end", 11, "--dt-first", 0.001, "--eps", 1e-12]
    kg_exact = "cos(pi*x/20)*cos(sqrt((pi/20)**2 + 2)*t)"
    wave_exact = "cos(pi*x/20)*cos(pi*t/20)"
    outputs = {}
    for name, command, exact in (("kg", [PYTHON, REPO / "examples" / "klein_gordon.py",
                                         "--b", 2], kg_exact),
                                 ("wave", [PYTHON, "-m", "app.wave"], wave_exact)):
        import subprocess

        out, final = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
        result = subprocess.run([*map(str, command), *map(str, modes), "--exact", exact,
                                 "--json", str(out), "--final-csv", str(final), "--quiet"],
                                cwd=REPO, capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        outputs[name] = (json.loads(out.read_text()), read_csv(final)[1])
    assert outputs["kg"][0]["max_error_final"] < 2e-6  # measured 3.4e-7
    assert outputs["wave"][0]["max_error_final"] < 4e-6  # measured 8.1e-7
    x = outputs["kg"][1][:, 0]
    predicted = np.cos(np.pi * x / 20) * (np.cos(np.sqrt((np.pi / 20) ** 2 + 2) * 11)
                                         - np.cos(np.pi * 11 / 20))
    difference = outputs["kg"][1][:, 1] - outputs["wave"][1][:, 1]
    assert np.abs(predicted).max() > 0.5
    assert np.abs(difference - predicted).max() < 5e-6  # measured 1.15e-6


BAD = [
    (["--left", "1"], "left"),
    (["--u0", "sin(t)"], "u0"),
    (["--force", "x*y"], "force"),
    (["--exact", "reflections", "--force", "1"], "exact"),
    (["--xdmf", "out.vtk"], "xdmf"),
    (["--plot", "picture.jpg"], "plot"),
    (["--nx", "0"], "nx"),
    (["--alpha", "-1"], "alpha"),
    (["--damping", "-0.1"], "damping"),
    (["--right", "free2"], "right"),
    (["--method", "gauss", "--stages", "4"], "--stages"),
    (["--stages", "2"], "--stages: is not used by the tensor path"),
    (["--method", "newmark", "--stages", "2"], "--stages: is not used by --method newmark: it "
                                               "is for --method gauss"),
    (["--method", "gauss", "--plot", "u.png"], "--plot: is for the PWR method"),
]


@pytest.mark.parametrize("argv, key", BAD)
def test_bad_wave_input_is_one_line_and_exit_2(argv, key, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert run_cli(PROG, main, argv + ["--json", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not list(tmp_path.iterdir())


def test_vtx_output_where_dolfinx_has_it(tmp_path, capsys):
    """DOLFINx 0.9 writes the Q_k field as ADIOS2; 0.5.2 says plainly that it cannot."""
    from app.common.compat import DOLFINX_VERSION, HAS_VTX

    bp = tmp_path / "u.bp"
    args = [*MANUFACTURED, "--degree", 3, *stable_axis(3, 12, 0.5), "--vtx", bp, "--quiet"]
    code = run_cli(PROG, main, list(map(str, args)))
    if HAS_VTX:
        assert code == 0 and (bp / "md.idx").stat().st_size > 0
        assert sum(p.stat().st_size for p in bp.iterdir()) > 8 * 19 * 10
    else:
        err = capsys.readouterr().err
        assert code == 2 and f"DOLFINx {DOLFINX_VERSION} has no VTXWriter" in err
        assert not bp.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_only_the_compatibility_module_knows_the_dolfinx_release():
    import re

    pattern = re.compile(r"__version__|_LEGACY|version_info|hasattr\((dolfinx|basix|ufl|PETSc)")
    offenders = [str(path.relative_to(REPO)) for folder in ("app", "forms", "meshes", "examples",
                                                            "tests", "bench")
                 for path in (REPO / folder).rglob("*.py")
                 if path.name != "compat.py" and pattern.search(path.read_text())
                 and path != REPO / "tests" / "test_wave.py"]
    assert offenders == []


def test_newmark_baseline_is_second_order_in_time(tmp_path):
    """P3 in x (fine), the trapezoidal rule through uniform steps: rate 2 at T."""
    errors = []
    for steps in (40, 80, 160):
        report = report_of([*MANUFACTURED, "--method", "newmark", "--degree", 3, "--nx", 40,
                            "--t-end", 4, "--elements", steps, "--dt-first", 4 / steps],
                           tmp_path)
        assert report["method"] == "newmark" and report["steps"] == steps
        errors.append(report["max_error_final"])
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2.0, abs=0.15)
    assert np.log2(errors[1] / errors[2]) == pytest.approx(2.0, abs=0.15)


@pytest.mark.mpi
def test_newmark_on_two_ranks_equals_serial(tmp_path):
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", *MANUFACTURED, "--method", "newmark", "--degree", 2,
                            "--nx", 30, "--t-end", 2, "--elements", 50, "--final-csv", out,
                            "--json", tmp_path / f"{ranks}.json", "--quiet", ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals.append(read_csv(out)[1])
    assert_same_to_round_off(finals[0], finals[1])
    assert_same_figures(*reports_by_rank(tmp_path), "newmark", absolute=1e-9)


def test_newmark_refuses_pwr_only_outputs(tmp_path, capsys):
    code = run_cli(PROG, main, ["--method", "newmark", "--xdmf", str(tmp_path / "u.xdmf")])
    assert code == 2 and "--xdmf" in capsys.readouterr().err


# a compactly supported pulse (C^3, support [7, 13]) and its d'Alembert solution while it
# stays away from the ends: the expression language's max and conditional in a run
BUMP = "max(0, 1 - (({s})/3)**2)**4"
COMPACT = ["--u0", BUMP.format(s="x - 10"), "--v0", "0", "--degree", 2,
           "--exact", f"0.5*({BUMP.format(s='x - t - 10')} + "
                      f"({BUMP.format(s='x + t - 10')} if abs(x + t - 10) < 3 else 0))",
           "--eps", 1e-12, *stable_axis(2, 80, 2.0)]


@pytest.mark.parametrize("assembly", ["tensor", "spacetime"])
def test_a_compact_pulse_written_with_max_and_a_conditional(assembly, tmp_path):
    """The numpy view (u0, the error at T) and the UFL one (the space-time L2 error: the
    exact solution as UFL on the space-time path, numpy at the tensor path's points)."""
    report = report_of([*COMPACT, "--assembly", assembly], tmp_path)
    # measured 3.8e-5 and 1.7e-4 on both paths; a pulse of height 1 whose max were a min,
    # or whose conditional took the wrong branch, would be off by O(0.1)
    assert report["max_error_final"] < 1e-4 and report["l2_error"] < 5e-4, report


def test_v_at_t_has_its_own_error_a_degree_lower(tmp_path):
    """max |v_h - v| at T and the relative errors against the CSV's columns and the
    manufactured solution's u and u_t by hand; v_h = (u_h)_t is a polynomial of degree k - 1
    in t: its error at T falls as h^k (Q1: 1), u's as h^2k at the nodes (Q1: 2). The slab
    path (its own v_final) gives the figure of the whole domain."""
    found = []
    for nx, extra in ((40, []), (80, []), (40, ["--slabs", 2])):
        out = tmp_path / f"{nx}{len(extra)}.csv"
        report = report_of([*MANUFACTURED, "--degree", 1, "--eps", 1e-12,
                            *stable_axis(1, nx, 8.0), "--final-csv", out, *extra], tmp_path)
        _, (x, u, v) = read_csv(out)[0], read_csv(out)[1].T
        u_exact, v_exact = np.sin(x) * np.cos(16) + 4 * x, -2 * np.sin(x) * np.sin(16) + x / 2
        v_error = np.abs(v - v_exact).max()
        assert report["max_error_final_v"] == pytest.approx(v_error, rel=1e-8)
        assert report["relative_error_final_v"] == pytest.approx(
            v_error / np.abs(v_exact).max(), rel=1e-8)
        assert report["relative_error_final"] == pytest.approx(
            np.abs(u - u_exact).max() / np.abs(u_exact).max(), rel=1e-8)
        assert "absolute" in report["error_notes"]["l2_error"]
        found.append((report["max_error_final"], report["max_error_final_v"]))
    (u40, v40), (u80, v80), slabs = found
    # measured: u 1.96, v 0.99 (Q2 and Q3: v 1.6 and 2.3 on these meshes, pre-asymptotic)
    assert abs(np.log2(u40 / u80) - 2) < 0.2 and abs(np.log2(v40 / v80) - 1) < 0.2
    assert slabs == pytest.approx((u40, v40), rel=1e-6)


PULSE_AT_10 = "exp(-(x - 10)**2/2)"  # 2e-22 at the ends of [0, 20]
BUMP_2D = "exp(-((x - 10)**2 + (y - 5)**2)/2)"  # on [0, 20] x [0, 10]: 1e-11 on the sides
RECTANGLE = ["--height", 10, "--ny", 2, "--bottom", 0, "--top", 0]


@pytest.mark.parametrize("u0, sides, refused", [
    (f"{PULSE_AT_10} + 4.5e-5", ["--left", 0], None),     # 4.5e-5 of a scale of 1
    (f"{PULSE_AT_10} + 2e-4", ["--left", 0], "left"),     # 2e-4 of 1
    (f"1000*{PULSE_AT_10} + 0.05", ["--left", 0], None),  # 5e-5 of 1000
    (f"1e-3*{PULSE_AT_10} + 4.5e-5", ["--right", 0], "right"),  # 4.5e-2 of 1e-3
    (f"{BUMP_2D} + 9e-5*y/10", RECTANGLE, None),          # the top: 9e-5 of 1
    (f"{BUMP_2D} + 2e-4*y/10", RECTANGLE, "top"),         # the top: 2e-4 of 1
])
def test_data_compatibility_is_relative_to_the_data_scale(u0, sides, refused, capsys):
    """u0 against the Dirichlet data at t = 0 on the side nodes: a mismatch up to 1e-4 of
    the data's scale (the largest |u0| at the nodes and |data| at t = 0) is taken, a larger
    one refused naming the side. Before: 1e-8 (1 + |u0|) at each node (4.5e-5 refused)."""
    argv = [*map(str, ["--u0", u0, *sides, "--nx", 4, "--elements", 2, "--t-end", 1]),
            "--quiet"]
    code = run_cli(PROG, main, argv)
    err = capsys.readouterr().err.strip()
    assert code == (0 if refused is None else 2), err
    if refused is not None:
        assert len(err.splitlines()) == 1 and f"--{refused}:" in err and "differ by" in err


@pytest.mark.parametrize("t_end", [0.7, 30.0, np.pi])
def test_the_exact_v_at_t_and_its_scale(t_end):
    """The error block's exact v (a difference quotient in t of the exact u) against u_t by
    hand, to 1e-9 of its size; at a turning point (T = pi: v = 0) no relative figure."""
    from mpi4py import MPI

    from app.problems.results import add_final_errors

    x = np.linspace(0.0, 1.0, 11)

    def exact(x, t):
        return np.sin(np.pi * x) * np.cos(t) + 0.2 * x * np.sin(3 * t)

    v_exact = -np.sin(np.pi * x) * np.sin(t_end) + 0.6 * x * np.cos(3 * t_end)
    if t_end == np.pi:
        exact = lambda x, t: np.sin(np.pi * x) * np.cos(t)  # noqa: E731
        v_exact = -np.sin(np.pi * x) * np.sin(t_end)
    report = {}
    add_final_errors(report, MPI.COMM_SELF, exact, x, exact(x, t_end)[None, :], t_end, 1,
                     0.5, v_final=np.zeros_like(x))
    # u is exact(x, t_end) itself: the same numpy call twice gives the same bits, so 0.0
    assert report["max_error_final"] == 0.0 and report["l2_error"] == 0.5
    assert report["max_error_final_v"] == pytest.approx(np.abs(v_exact).max(), rel=1e-9,
                                                        abs=1e-12)
    if t_end == np.pi:
        assert report["relative_error_final_v"] is None
    else:
        assert report["relative_error_final_v"] == pytest.approx(1.0, rel=1e-9)
