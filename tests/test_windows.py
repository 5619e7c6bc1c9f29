"""ParaDiag windows (--window, app/tensor/window.py) against the sequential tensor path, and
the time groups (--time-ranks) against one group: the same discrete solution at every level.

The window iterates to an all-at-once residual of 1e-12 (--time-rtol) relative to its
right-hand side; the sequential path solves each element to round-off. They differ by
that residual times the all-at-once system's amplification: measured up to 8e-12 of
max|v| (3D Q3, docs/time-parallel.md), so the issue's 1e-10 holds with 12x to spare, while
one iteration short (residual ~1e-8 at alpha 1e-8, checked below) is 100x above it.
"""

import json

import numpy as np
import pytest

from app.common.errors import InputError
from app.wave import execute, solve
from tests.conftest import run_module
from tests.gmsh_meshes import gmsh_unit

RTOL = 1e-10  # of max|u| (and max|v|) over the levels: the goal, see above
DATA = ["--force", "cos(2*x)*t", "--damping", 0.3, "--eps", 1e-12, "--assembly", "tensor"]
CASES = {  # name: the run's words (after DATA), the probe points
    "1d-q1-plain-dirichlet": (["--length", 1, "--nx", 8, "--t-end", 1.3, "--u0", "sin(pi*x)",
                               "--degree", 1, "--elements", 30, "--left", "sin(3*t)"],
                              ["0.3", "0.8"]),
    "1d-q3-stabilized": (["--length", 1, "--nx", 6, "--t-end", 1.3, "--u0", "sin(pi*x)",
                          "--v0", "x", "--degree", 3, "--elements", 21, "--stabilization",
                          "projection"], ["0.3"]),
    "2d-q2-plain-dirichlet": (["--length", 2, "--height", 1, "--nx", 4, "--ny", 3,
                               "--t-end", 0.9, "--u0", "sin(pi*x/2)*cos(pi*y)", "--degree", 2,
                               "--elements", 26, "--left", "t*t"], ["0.5,0.5"]),
    "2d-gmsh-q1-stabilized": (["--mesh", "{mesh}", "--boundary", "wall=t*x", "--t-end", 0.8,
                               "--u0", "sin(pi*x)*sin(pi*y)", "--degree", 1, "--elements",
                               19, "--stabilization", "projection"], ["0.4,0.6"]),
    "3d-q2-plain": (["--length", 1, "--height", 1, "--depth", 1, "--nx", 2, "--ny", 2,
                     "--nz", 2, "--t-end", 0.6, "--u0", "cos(pi*x)*sin(pi*z)", "--degree", 2,
                     "--elements", 18, "--front", "0"], ["0.5,0.5,0.5"]),
}


@pytest.fixture(scope="module")
def mesh(tmp_path_factory):
    return gmsh_unit(tmp_path_factory.mktemp("windows") / "square.msh", "triangle", 3)


def words(name, mesh, tmp_path, *extra):
    args, points = CASES[name]
    argv = [str(a).replace("{mesh}", str(mesh)) for a in args + DATA]
    for point in points:
        argv += ["--probe", point]
    return argv + ["--probe-csv", str(tmp_path / "p.csv"), "--overwrite", "--quiet",
                   *map(str, extra)]


def probes_and_final(result):
    """u at the probes on every level (levels x points), and u, v at T."""
    return result.monitored["probes"], result.u_final[0], result.v_final


def assert_same(reference, found, rtol=RTOL):
    for a, b in zip(reference, found):
        assert a.shape == b.shape
        assert np.abs(a - b).max() <= rtol * np.abs(a).max()


@pytest.mark.parametrize("name", CASES)
def test_windows_give_the_sequential_solution_at_every_level(name, mesh, tmp_path):
    sequential = probes_and_final(execute(words(name, mesh, tmp_path))[1])
    for window in (4, "all"):
        result = execute(words(name, mesh, tmp_path, "--window", window))[1]
        assert_same(sequential, probes_and_final(result))
        elements = CASES[name][0][CASES[name][0].index("--elements") + 1] - 1
        sizes = result.report["window_elements"]
        assert sizes == ([elements] if window == "all" else [4] * (elements // 4))
        assert result.report["time_ranks"] == 1


def test_one_iteration_short_is_caught(mesh, tmp_path):
    """The tolerance above can fail: a window stopped one iteration early (--time-rtol
    1e-6 ends after one at alpha 1e-8) is off by more than RTOL."""
    name = "1d-q1-plain-dirichlet"
    sequential = probes_and_final(execute(words(name, mesh, tmp_path))[1])
    result = execute(words(name, mesh, tmp_path, "--window", 4, "--time-rtol", 1e-6))[1]
    assert {entry["iterations"] for entry in result.report["time_iterations"]} == {1}
    with pytest.raises(AssertionError):
        assert_same(sequential, probes_and_final(result))


@pytest.mark.parametrize("ksp_type", ["richardson", "fgmres"])
def test_petscs_ksp_on_the_same_operator_gives_the_same_windows(ksp_type, mesh, tmp_path):
    """--window-solver ksp: PETSc's KSP (prefix window_) with the window as a shell matrix
    and the alpha-circulant as a shell PC. Richardson is the own iteration (the same
    counts); FGMRES, set through PETSc's options, needs no more; both give the answer."""
    from petsc4py import PETSc

    name = "2d-q2-plain-dirichlet"
    sequential = probes_and_final(execute(words(name, mesh, tmp_path))[1])
    own = execute(words(name, mesh, tmp_path, "--window", 6))[1].report
    options = PETSc.Options()
    options["window_ksp_type"] = ksp_type
    try:
        result = execute(words(name, mesh, tmp_path, "--window", 6, "--window-solver", "ksp"))[1]
    finally:
        options.delValue("window_ksp_type")
    assert_same(sequential, probes_and_final(result))
    counts = [e["iterations"] for e in result.report["time_iterations"]]
    expected = [e["iterations"] for e in own["time_iterations"]]
    assert counts == expected if ksp_type == "richardson" else \
        all(1 <= c <= e for c, e in zip(counts, expected))
    assert result.report["window_solver"] == "ksp"
    assert all(e["residual"] <= 1e-12 for e in result.report["time_iterations"])


@pytest.mark.parametrize("alpha", [1e-2, 1e-4, 1e-8])
def test_iterations_follow_the_contraction_alpha_over_one_minus_alpha(alpha, mesh, tmp_path):
    """ParaDiag-II contracts the error by about alpha an iteration, at most by alpha / (1 -
    alpha) (DESIGN.md section 8). From a first residual of 1 (relative to C), reaching
    1e-12 takes at least ceil(12 / -log10(alpha)) iterations; a window after the first
    starts further off (the state handed over carries the earlier windows' 1e-12), which
    costs at most one more."""
    least = int(np.ceil(12 / -np.log10(alpha) - 1e-9))
    for name in ("1d-q3-stabilized", "2d-q2-plain-dirichlet"):
        report = execute(words(name, mesh, tmp_path, "--window", 8, "--alpha-circulant",
                               alpha))[1].report
        counts = [entry["iterations"] for entry in report["time_iterations"]]
        assert all(least <= c <= least + 1 for c in counts), (name, counts, least)
        assert report["alpha_circulant"] == alpha and report["time_rtol"] == 1e-12
        assert all(entry["residual"] <= 1e-12 for entry in report["time_iterations"])


@pytest.mark.parametrize("extra, key", [
    (["--window", 1], "window"),
    (["--window", "eight"], "window"),
    (["--window", 40], "window"),  # 29 later elements
    (["--window", 4, "--alpha-circulant", 1], "alpha_circulant"),
    (["--window", 4, "--time-rtol", 1e-17], "time_rtol"),
    (["--window", 4, "--solver", "amg"], "solver"),
    (["--window-solver", "ksp"], "window_solver"),  # without --window
    (["--alpha-circulant", 1e-6], "alpha_circulant"),  # without --window
    (["--window", 4, "--time-ranks", 3], "time_ranks"),  # does not divide 1 rank
    (["--window", 4, "--assembly", "spacetime"], "window"),
    (["--window", 4, "--adapt", "--slabs", 2], "window"),
    (["--window", 2, "--elements", 6, "--allow-unstable"], "window"),  # plain, past its limit
])
def test_bad_window_input_is_refused_before_any_work(extra, key):
    with pytest.raises(InputError) as caught:
        execute([*map(str, CASES["1d-q1-plain-dirichlet"][0] + DATA + extra), "--quiet"])
    assert caught.value.key == key, caught.value


def test_more_time_groups_than_a_window_has_elements_is_refused(tmp_path):
    args = [*map(str, CASES["1d-q1-plain-dirichlet"][0] + DATA), "--window", 2,
            "--time-ranks", 3, "--quiet"]
    result = run_module("app.wave", *args, ranks=3, timeout=180)
    assert result.returncode == 2, result.stderr
    assert "--time-ranks: 3 groups for a window of 2 elements" in result.stderr


@pytest.mark.mpi
@pytest.mark.parametrize("time_ranks", [1, 2])
def test_two_ranks_in_time_or_in_space_give_the_sequential_files(time_ranks, mesh, tmp_path):
    """Under mpirun -n 2, in space (--window 6 --time-ranks 1) or in time (--time-ranks 2,
    its default windows: 4 elements a group): the probe CSV, at every level, the energy and
    the final CSV are the serial sequential run's, and the JSON says so."""
    name = "2d-q2-plain-dirichlet"
    sequential = execute(words(name, mesh, tmp_path, "--energy", tmp_path / "e.csv"))[1]
    files = {key: tmp_path / f"{key}.{suffix}" for key, suffix in
             (("final", "csv"), ("json", "json"), ("probe", "csv"), ("energy", "csv"))}
    window = ["--window", 6] if time_ranks == 1 else []
    argv = words(name, mesh, tmp_path, *window, "--time-ranks", time_ranks)
    argv[argv.index("--probe-csv") + 1] = str(files["probe"])
    result = run_module("app.wave", *argv, "--final-csv", files["final"], "--json",
                        files["json"], "--energy", files["energy"], ranks=2, timeout=180)
    assert result.returncode == 0, result.stderr
    report = json.loads(files["json"].read_text())
    assert report["ranks"] == 2 and report["time_ranks"] == time_ranks
    assert report["window_elements"] == ([6] * 4 if time_ranks == 1 else [8] * 3)  # 25 later
    assert all(entry["iterations"] == 2 for entry in report["time_iterations"])
    probes = np.loadtxt(files["probe"], delimiter=",", skiprows=1)
    final = np.loadtxt(files["final"], delimiter=",", skiprows=1)
    assert np.allclose(probes[:, 0], sequential.levels, rtol=0, atol=1e-14)
    assert_same((sequential.monitored["probes"][:, 0], sequential.u_final[0],
                 sequential.v_final), (probes[:, 1], final[:, 2], final[:, 3]))
    energy = np.loadtxt(files["energy"], delimiter=",", skiprows=1)
    assert_same([sequential.monitored["energy"]], [energy[:, 1:3]])
    for key in ("max_error_final", "l2_error"):
        if key in sequential.report:
            assert report[key] == pytest.approx(sequential.report[key], rel=1e-9, abs=1e-13)
    # |u_h'(t0) - v0| is round-off (3e-13 .. 6e-13 measured): the first element's CG to 1e-14
    # sums in another order on 2 ranks, its end slope divided by h_first; to v's tolerance
    assert report["v0_error"] == pytest.approx(sequential.report["v0_error"],
                                               abs=RTOL * np.abs(sequential.v_final).max())


def test_the_integrator_runs_windows_as_it_steps():
    """PWRIntegrator.run(T, window=W): the same u and v as stepped, across two calls (the
    second reuses the first one's factors), with fixed edges; a bad window is refused."""
    import ufl
    from dolfinx import fem
    from dolfinx import mesh as meshes
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import function_space
    from app.integrator import PWRIntegrator

    domain = meshes.create_unit_square(MPI.COMM_WORLD, 6, 6, meshes.CellType.quadrilateral)
    V = function_space(domain, lagrange_element("quadrilateral", 2))
    edge = meshes.locate_entities_boundary(domain, 1, lambda X: np.full(X.shape[1], True))
    fixed = fem.dirichletbc(0.0, fem.locate_dofs_topological(V, 1, edge), V)

    def run(**window):
        pwr = PWRIntegrator(V, m=lambda u, w: u * w * ufl.dx,
                            k=lambda u, w: ufl.inner(ufl.grad(u), ufl.grad(w)) * ufl.dx,
                            bcs=[fixed], u0=lambda X: np.sin(np.pi * X[0]) * X[1] * (1 - X[1]),
                            degree=2, h=0.03, h_first=1e-4, stabilization="projection")
        pwr.run(0.4, **window)
        pwr.run(0.9, **window)
        found = pwr.u.x.array.copy(), pwr.v.x.array.copy(), pwr.report()
        pwr.destroy()
        return found

    u, v, _ = run()
    for window in (np.int64(5), "all"):  # numpy's integers are whole numbers too
        u_w, v_w, report = run(window=window)
        assert np.abs(u_w - u).max() <= RTOL * np.abs(u).max()
        assert np.abs(v_w - v).max() <= RTOL * np.abs(v).max()
        # 13 elements of h in the first call, 16 in the second (the rest stepped)
        assert report["window_elements"] == ([5] * 5 if window == 5 else [13, 16])
        assert all(entry["iterations"] == 2 for entry in report["time_iterations"])
    with pytest.raises(InputError) as caught:
        run(window=1)
    assert caught.value.key == "window"


def test_a_restart_in_windows_continues_the_sequential_run(mesh, tmp_path):
    """--checkpoint then --restart, both in windows: a restart has no first element, so
    its windows start at its first element; u and v at T are the sequential restart's."""
    name = "1d-q1-plain-dirichlet"
    checkpoint = tmp_path / "ck.json"
    first = words(name, mesh, tmp_path, "--t-end", 0.6, "--elements", 14, "--checkpoint",
                  checkpoint)
    solve(first + ["--window", 4])  # written, as the command line writes it
    later = words(name, mesh, tmp_path, "--restart", checkpoint, "--elements", 17)
    sequential = execute(later)[1]
    windows = execute(later + ["--window", 4])[1]
    assert windows.report["window_elements"] == [4] * 4  # all 17 later: 4 windows, 1 stepped
    assert_same(probes_and_final(sequential), probes_and_final(windows))


@pytest.mark.mpi
def test_a_mesh_file_in_time_groups_gives_the_sequential_run(mesh, tmp_path):
    """A Gmsh file under --time-ranks 2: each group reads and partitions it on its own (the
    file is asked for group by group once they are split), and the answer at T is the
    serial sequential run's."""
    name = "2d-gmsh-q1-stabilized"
    sequential = execute(words(name, mesh, tmp_path))[1]
    final, report = tmp_path / "final.csv", tmp_path / "r.json"
    result = run_module("app.wave", *words(name, mesh, tmp_path, "--time-ranks", 2),
                        "--final-csv", final, "--json", report, ranks=2, timeout=180)
    assert result.returncode == 0, result.stderr
    assert json.loads(report.read_text())["window_elements"] == [8, 8]  # 18 later
    rows = np.loadtxt(final, delimiter=",", skiprows=1)
    assert_same((sequential.u_final[0], sequential.v_final), (rows[:, 2], rows[:, 3]))
