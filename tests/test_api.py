"""app.wave.solve (issue 22): u and v at T as Functions, the time levels, probes u(x0, t),
the discrete energy at every level, a checkpoint that --restart continues, and initial data
from a CSV of nodal values.

The independent values: the P1 string's mode sin(pi x), an exact eigenvector of the
discrete system (frequency from the P1 stencil, written out here), interpolated linearly
at the probe; the energy 1/2 v'Mv + 1/2 u'Ku with M and K of P1 written out here in numpy,
from the final CSV; the energy conservation of Newmark's average acceleration and of
Gauss-Legendre (exact for a linear undamped system); one run to T against the same run
split in two.
"""

import csv

import numpy as np
import pytest

from app.common.errors import InputError
from app.wave import solve
from tests.conftest import EPS, run_module

L, NX, ALPHA = 1.0, 8, 1.5
MODE = dict(length=L, nx=NX, degree=1, alpha=ALPHA, u0="sin(pi*x)", left=0, right=0,
            quiet=True, overwrite=True)
X0 = 0.3  # between the nodes 0.25 and 0.375


def read_table(path):
    """(header, rows as an array) of a CSV."""
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def p1_matrices(n, h, alpha):
    """The P1 mass and stiffness of n elements of size h (consistent mass), in numpy."""
    M, K = np.zeros((n + 1, n + 1)), np.zeros((n + 1, n + 1))
    for e in range(n):
        cell = np.ix_([e, e + 1], [e, e + 1])
        M[cell] += h / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
        K[cell] += alpha**2 / h * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return M, K


def mode_at_probe(t):
    """u_h(X0, t) of the semi-discrete P1 mode: cos(w_h t) times the linear interpolant of
    sin(pi x) at X0, w_h^2 = a^2 (6 / h^2) (1 - cos(pi h)) / (2 + cos(pi h))."""
    h = L / NX
    w = ALPHA * np.sqrt(6 / h**2 * (1 - np.cos(np.pi * h)) / (2 + np.cos(np.pi * h)))
    left = np.floor(X0 / h)
    s = X0 / h - left
    shape = (1 - s) * np.sin(np.pi * left * h) + s * np.sin(np.pi * (left + 1) * h)
    return np.cos(w * np.asarray(t)) * shape


def axis_levels(t_end, elements, dt_first=0.01):
    """The vertices of the default axis: a first element of dt_first, then equal ones."""
    return np.concatenate([[0.0], dt_first + np.linspace(0.0, t_end - dt_first, elements)])


@pytest.mark.parametrize("path", [{"assembly": "tensor"}, {"assembly": "spacetime"},
                                  {"method": "newmark"}, {"method": "gauss"}])
def test_probe_follows_the_discrete_standing_mode(path, tmp_path):
    """The probe CSV at X0 against the semi-discrete mode (the time error of these steps
    is 4.4e-5 at most at T = 1; the first element h^2 / T small, so that PWR's linear first
    element, whose slope is v0, costs nothing); its t column is the time axis; solve
    returns the same."""
    out = tmp_path / "probe.csv"
    found = solve(t_end=1, elements=400, dt_first=1e-5, probe=[X0, (0.5,)], probe_csv=out,
                  **MODE, **path)
    header, table = read_table(out)
    assert header == ["t", "u(x=0.3)", "u(x=0.5)"]
    # the axis by the test's arithmetic and the app's: a few roundings of levels <= 1 apart
    # (one ulp 2.2e-16), no transcendental function; the effect (a shifted axis) is >= 1e-5
    assert np.allclose(table[:, 0], axis_levels(1.0, 400, 1e-5), rtol=0, atol=1e-14)
    error = np.abs(table[:, 1] - mode_at_probe(table[:, 0])).max()
    assert error < 1e-4
    # exact by construction: the CSV holds repr() of the same doubles (it round-trips)
    assert np.array_equal(found.probes, table[:, 1:]) and np.array_equal(found.levels,
                                                                           table[:, 0])


@pytest.mark.parametrize("assembly", ["tensor", "spacetime"])
def test_solve_returns_functions_and_levels_of_the_run(assembly):
    """u, v at T are Functions on the P2 space, at their nodes the final profile; the levels
    are k a time element; a keyword that is no option is one InputError naming it."""
    found = solve(t_end=0.5, elements=20, assembly=assembly, **{**MODE, "degree": 2})
    x = found.u.function_space.tabulate_dof_coordinates()[:, 0]
    order = np.argsort(x)
    # exact by construction: the Functions hold copies of the final arrays (no arithmetic)
    assert np.array_equal(found.u.x.array[order], found.result.u_final[0])
    assert np.array_equal(found.v.x.array[order], found.result.v_final)
    vertices = axis_levels(0.5, 20)
    # levels <= 0.5 by a different sequence of at most ~8 roundings (ulp 1.1e-16 there)
    assert np.allclose(found.levels[::2], vertices, rtol=0, atol=1e-15)
    assert np.allclose(found.levels[1::2], (vertices[:-1] + vertices[1:]) / 2, rtol=0,
                       atol=1e-15)
    assert found.report["t_end"] == 0.5 and found.report["assembly"] == assembly
    with pytest.raises(InputError, match="did you mean 't_end'") as err:
        solve(t_ned=1)
    assert err.value.key == "t_ned"


@pytest.mark.parametrize("path, conserved", [({"assembly": "tensor"}, None),
                                             ({"method": "newmark"}, 1e-12),
                                             ({"method": "gauss"}, 1e-12)])
def test_energy_is_the_numpy_energy_of_the_state(path, conserved, tmp_path):
    """The energy file's first row is 1/2 v0'Mv0 + 1/2 u0'Ku0 of the data and its last
    that of the final CSV, M and K of P1 in numpy; Newmark (beta 1/4) and Gauss-Legendre
    conserve it (measured 1e-15)."""
    energy, final = tmp_path / "energy.csv", tmp_path / "final.csv"
    solve(t_end=1, elements=100, v0="3*x*(1-x)", energy=energy, final_csv=final, **MODE,
          **path)
    header, table = read_table(energy)
    assert header == ["t", "kinetic", "potential", "energy"]
    M, K = p1_matrices(NX, L / NX, ALPHA)
    x = np.linspace(0.0, L, NX + 1)
    u0, v0 = np.sin(np.pi * x), 3 * x * (1 - x)
    _, state = read_table(final)
    for row, (u, v) in ((0, (u0, v0)), (-1, (state[:, 1], state[:, 2]))):
        expected = [v @ M @ v / 2, u @ K @ u / 2]
        # dolfinx's M, K (FFCx quadrature, a few ulp per entry) and its sums against numpy's:
        # ~30 roundings each, relative to sum |u_i K_ij u_j| <= 26 u'Ku for sin(pi x) on 8
        # cells (4 / (pi h)^2): 30 * 26 * EPS = 2e-13 worst case; any BLAS
        assert np.allclose(table[row, 1:3], expected, rtol=1e-12, atol=0)
    # energy = kinetic + potential is one addition, correctly rounded in any order (<= EPS/2);
    # a missing 1/2 or a term dropped is O(1)
    assert np.allclose(table[:, 3], table[:, 1] + table[:, 2], rtol=EPS, atol=0)
    if conserved is not None:
        assert np.ptp(table[:, 3]) < conserved * table[0, 3]


@pytest.mark.parametrize("stabilization", ["none", "projection"])
def test_pwr_energy_stays_within_its_stated_bound(stabilization, tmp_path):
    """Plain and stabilized PWR, k = 2, undamped and unforced: the discrete energy varies
    by less than 1e-3 of itself over 200 elements (measured 3.2e-4; v is a degree less
    accurate than u, docs/api.md), while it moves by a factor with a wrong M, K or 1/2."""
    energy = tmp_path / "energy.csv"
    found = solve(t_end=2, elements=200, v0="sin(2*pi*x)", energy=energy,
                  stabilization=stabilization, **{**MODE, "degree": 2})
    total = read_table(energy)[1][:, 3]
    assert len(total) == 401 and np.ptp(total) < 1e-3 * total[0]
    # the same two columns summed again (one rounded addition, in whatever order numpy takes)
    assert np.allclose(found.energy.sum(axis=1), total, rtol=EPS, atol=0)


RESTARTED = dict(length=1.0, nx=6, degree=2, u0="sin(pi*x)", v0="x", left=0, right="sin(t)",
                 force="sin(3*t)*x", quiet=True, overwrite=True)


@pytest.mark.parametrize("path", [{"assembly": "tensor"}, {"method": "gauss"},
                                  {"method": "newmark"}])
def test_a_run_split_in_two_by_restart_is_the_run(path, tmp_path):
    """A source, a moving end, v0: the run to T = 1 in 30 elements against the run to the
    vertex of element 15 with --checkpoint and its --restart to T in 15 equal elements:
    u and v at T, and the probe series joined at the restart, agree to round-off."""
    whole = solve(t_end=1.0, elements=30, probe=[0.4], probe_csv=tmp_path / "p.csv",
                  **RESTARTED, **path)
    k = 2 if path.get("assembly") else 1
    middle = whole.levels[15 * k]
    first = solve(t_end=repr(float(middle)), elements=15, checkpoint=tmp_path / "c.json",
                  probe=[0.4], probe_csv=tmp_path / "p1.csv", **RESTARTED, **path)
    second = solve(t_end=1.0, elements=15, restart=tmp_path / "c.json", probe=[0.4],
                   probe_csv=tmp_path / "p2.csv", **RESTARTED, **path)
    size = np.abs(whole.u.x.array).max()
    assert np.abs(second.u.x.array - whole.u.x.array).max() < 1e-12 * size
    assert np.abs(second.v.x.array - whole.v.x.array).max() < 1e-11 * np.abs(
        whole.v.x.array).max()
    joined = np.concatenate([first.probes, second.probes[1:]])
    assert np.abs(joined - whole.probes).max() < 1e-12 * size
    # the restarted axis from the checkpoint's time: a few roundings of levels <= 1
    assert np.allclose(second.levels, whole.levels[15 * k:], rtol=0, atol=1e-14)
    assert second.report["restarted_at"] == middle


def test_initial_data_from_nodal_csv_files(tmp_path):
    """--u0-file and --v0-file with the nodes in another order give the run of the same
    data as expressions; a file whose nodes are not the mesh's is refused in one line."""
    x = np.linspace(0.0, 1.0, NX + 1)
    rows = np.column_stack([x, np.sin(np.pi * x), 3 * x * (1 - x)])[::-1]
    data = tmp_path / "data.csv"
    np.savetxt(data, rows, delimiter=",", header="x,u,v", comments="")
    base = {**MODE, "method": "gauss", "t_end": 0.5, "elements": 50}
    base.pop("u0")
    by_files = solve(u0_file=data, v0_file=data, **base)
    by_expressions = solve(u0="sin(pi*x)", v0="3*x*(1-x)", **base)
    # The data differ by numpy's sin against the app's evaluation (5 ulp of |u0| <= 1, 1e-15);
    # 50 steps of the stable, energy-conserving Gauss solve carry that to u as it is, and to
    # v times the largest frequency a sqrt(12)/h = 42: 5e-14. The CSV (%.18e) round-trips.
    assert np.allclose(by_files.u.x.array, by_expressions.u.x.array, rtol=0, atol=1e-14)
    assert np.allclose(by_files.v.x.array, by_expressions.v.x.array, rtol=0, atol=1e-13)
    rows[3, 0] += 1e-4  # a node a ten-thousandth of the length away is another node
    np.savetxt(data, rows, delimiter=",", header="x,u,v", comments="")
    with pytest.raises(InputError, match="match no single row") as err:
        solve(u0_file=data, **base)
    assert err.value.key == "u0_file"


@pytest.mark.mpi
def test_two_ranks_probe_and_restart_as_one(tmp_path):
    """Under mpirun -n 2: the probe CSV and a restart from a 2-rank checkpoint give the
    serial run's numbers to round-off, and so does the space-time path's probe CSV."""
    args = ["--length", 1, "--nx", 6, "--degree", 2, "--u0", "sin(pi*x)", "--v0", "x",
            "--left", 0, "--right", "sin(t)", "--force", "sin(3*t)*x", "--quiet",
            "--probe", 0.4, "--assembly", "tensor"]
    whole = solve([*map(str, args)], t_end=1.0, elements=30, probe_csv=tmp_path / "p.csv")
    middle = repr(float(whole.levels[30]))
    first = run_module("app.wave", *args, "--t-end", middle, "--elements", 15,
                       "--checkpoint", tmp_path / "c.json", "--probe-csv",
                       tmp_path / "p1.csv", ranks=2)
    assert first.returncode == 0, first.stderr
    second = run_module("app.wave", *args, "--t-end", 1.0, "--elements", 15, "--restart",
                        tmp_path / "c.json", "--probe-csv", tmp_path / "p2.csv",
                        "--final-csv", tmp_path / "f.csv", ranks=2)
    assert second.returncode == 0, second.stderr
    final = read_table(tmp_path / "f.csv")[1]
    size = np.abs(whole.result.u_final[0]).max()
    assert np.abs(final[:, 1] - whole.result.u_final[0]).max() < 1e-12 * size
    joined = np.concatenate([read_table(tmp_path / "p1.csv")[1],
                             read_table(tmp_path / "p2.csv")[1][1:]])
    assert np.abs(joined[:, 1] - whole.probes[:, 0]).max() < 1e-12 * size
    assert np.allclose(joined[:, 0], whole.levels, rtol=0, atol=1e-14)
    spacetime = [*args[:-1], "spacetime", "--t-end", 1.0, "--elements", 30]
    serial = solve([*map(str, spacetime)], probe_csv=tmp_path / "s.csv", overwrite=True)
    parallel = run_module("app.wave", *spacetime, "--probe-csv", tmp_path / "s2.csv", ranks=2)
    assert parallel.returncode == 0, parallel.stderr
    found = read_table(tmp_path / "s2.csv")[1]
    assert np.abs(found[:, 1] - serial.probes[:, 0]).max() < 1e-12 * size
