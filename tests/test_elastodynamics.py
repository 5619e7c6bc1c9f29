"""Elastodynamics through the wave program (examples/elastodynamics.py; issue 14, item 5).

A vector displacement on the (x, y, t) hexahedra, roller sides: rates against the exact
standing mode, the initial velocity by the vector penalty, the guard's bound, 2 ranks and
slabs against the serial whole-domain run, and the refusals of bad input.
"""

import csv
import importlib.util
import json
import os
import subprocess

import numpy as np
import pytest

from app.checks.stability import largest_stable_step, wave_frequency_bound
from app.inputs.options import run_cli
from tests.conftest import (
    PYTHON,
    REPO,
    assert_same_figures,
    assert_same_to_round_off,
    largest_frequency,
    mpirun_prefix,
    reports_by_rank,
)

SCRIPT = REPO / "examples" / "elastodynamics.py"
LENGTH, HEIGHT, LAMBDA, MU, RHO = 2.0, 1.0, 2.0, 1.0, 1.5
MATERIAL = ["--rho", RHO, "--lame-lambda", LAMBDA, "--lame-mu", MU, "--length", LENGTH,
            "--height", HEIGHT, "--eps", 1e-12]
C_P, C_S = np.sqrt((LAMBDA + 2 * MU) / RHO), np.sqrt(MU / RHO)
A, B = np.pi / LENGTH, np.pi / HEIGHT
K = np.hypot(A, B)


def example():
    """The example script as a module (its main and its classes)."""
    spec = importlib.util.spec_from_file_location("elastodynamics", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def axis(degree, nx, ny, t_end, safety=0.8, refine=1):
    """Mesh and time axis at ``safety`` of the limit of c_p times the wave's bound, first
    element h^2/T; ``refine`` divides every element in x, y and t."""
    w_max = wave_frequency_bound(degree, C_P, LENGTH / nx, HEIGHT / ny)
    n = int(np.ceil(t_end / (safety * largest_stable_step(w_max, degree)))) * refine
    return ["--degree", degree, "--nx", nx * refine, "--ny", ny * refine, "--t-end", t_end,
            "--elements", n + 1, "--dt-first", (t_end / n) ** 2 / t_end]


def read_csv(path):
    with open(path) as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def run(args, tmp_path, name="r"):
    """Run the example in this process; returns (report, final CSV header, rows)."""
    report, final = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
    assert example().main([*map(str, args), "--json", str(report), "--final-csv", str(final),
                           "--quiet", "--overwrite"]) == 0
    return (json.loads(report.read_text()), *read_csv(final))


@pytest.mark.parametrize("degree, mesh", [(1, (8, 4)), (2, (4, 2))])
def test_pressure_mode_converges_at_order_k_plus_1(degree, mesh, tmp_path):
    """The mesh and its refinement by 2 in x, y and t (T = 0.5, half a period)."""
    reports = [run([*MATERIAL, *axis(degree, *mesh, 0.5, refine=refine)], tmp_path)[0]
               for refine in (1, 2)]
    l2 = np.log2(reports[0]["l2_error"] / reports[1]["l2_error"])
    final = np.log2(reports[0]["max_error_final"] / reports[1]["max_error_final"])
    assert l2 == pytest.approx(degree + 1, abs=0.3), (l2, reports)
    # at T between the space order k + 1 and the time vertices' 2k (measured 1.98, 4.20)
    assert degree + 1 - 0.3 <= final <= 2 * degree + 0.5, (final, reports)
    # against a mode of size 1 over (0, 0.5); measured 7.3e-3 (Q1), 9.7e-4 (Q2)
    assert reports[1]["l2_error"] < {1: 0.02, 2: 3e-3}[degree]


def test_vector_penalty_gives_the_initial_velocity(tmp_path):
    """The shear mode started from rest with v0 = w S, damped: the penalty imposes both
    components of v0, and u and v at T are the exact ones (x,y,ux,uy,vx,vy, by y then x)."""
    c, t_end = 0.4, 0.6
    report, header, rows = run([*MATERIAL, "--mode", "shear", "--start", "velocity",
                                "--damping", c, *axis(2, 8, 4, t_end)], tmp_path)
    assert header == ["x", "y", "ux", "uy", "vx", "vy"]
    x, y = rows[:, 0], rows[:, 1]
    assert len(rows) == 17 * 9 and np.all(np.lexsort((x, y)) == np.arange(len(rows)))
    assert report["dofs"] == 2 * len(rows) * (2 * report["elements"] + 1)
    w = C_S * K
    # the penalty is an integral: u_t(x, 0) is v0's L2 projection, off its nodal values by
    # O(h^(k+1)) (measured 2.4e-3 w); a component without it would be off by about w
    assert report["v0_error"] < 5e-3 * w
    wd = np.sqrt(w**2 - c**2 / 4)
    shape = np.column_stack([-B / K * np.sin(A * x) * np.cos(B * y),
                             A / K * np.cos(A * x) * np.sin(B * y)])
    T = np.exp(-c * t_end / 2) * w * np.sin(wd * t_end) / wd
    dT = np.exp(-c * t_end / 2) * w * (np.cos(wd * t_end) - c / (2 * wd) * np.sin(wd * t_end))
    assert np.abs(shape * T).max() > 0.3 and np.abs(shape * dT).max() > 0.3
    assert np.abs(rows[:, 2:4] - shape * T).max() < 2e-3
    assert np.abs(rows[:, 4:6] - shape * dT).max() < 2e-2
    assert report["max_error_final"] < 2e-3


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_guard_bound_holds_on_a_free_elastic_rectangle(degree):
    """Dense generalized eigenvalues of elastic Q_k stiffness and mass on a free 3 x 2
    rectangle of 0.5 x 0.25 elements (written here with ufl.grad, not forms/elasticity.py):
    the example's bound, c_p times the wave's, lies above the largest frequency, by less
    than 10 % (measured 0.93 for lambda = 2 mu)."""
    import dolfinx.fem.petsc
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    mesh = dolfinx.mesh.create_rectangle(MPI.COMM_SELF, [[0.0, 0.0], [1.5, 0.5]], [3, 2],
                                         dolfinx.mesh.CellType.quadrilateral)
    V = function_space(mesh, lagrange_element("quadrilateral", degree, (2,)))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    strain = ufl.sym(ufl.grad(u))
    stress = 2 * MU * strain + LAMBDA * ufl.tr(strain) * ufl.Identity(2)
    w_max = largest_frequency(RHO * ufl.inner(u, v) * ufl.dx,
                              ufl.inner(stress, ufl.sym(ufl.grad(v))) * ufl.dx)
    module = example()
    bound = module.w_max(module.Material(RHO, LAMBDA, MU))(
        {"degree": degree, "stabilization": "none", "length": 1.5, "nx": 3, "height": 0.5,
         "ny": 2})
    assert bound == pytest.approx(wave_frequency_bound(degree, C_P, 0.5, 0.25), rel=1e-12)
    assert 0.9 * bound < w_max < bound


def test_slabs_equal_the_whole_domain(tmp_path):
    """Q1 in 3 slabs (the weak hand-off of both components) against one solve."""
    args = [*MATERIAL, "--start", "velocity", *axis(1, 4, 2, 0.5)]
    whole_report, _, whole = run(args, tmp_path, "whole")
    report, _, sliced = run([*args, "--slabs", 3], tmp_path, "slabs")
    assert report["slabs"] == 3
    assert np.abs(whole - sliced).max() < 2e-12 * np.abs(whole).max()  # measured 1.6e-13
    assert_same_figures(whole_report, report, "Q1", absolute=1e-10 * np.abs(whole).max(),
                        common=True)


@pytest.mark.mpi
def test_two_ranks_give_the_serial_final_state(tmp_path):
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        command = [*mpirun_prefix(ranks), PYTHON, str(SCRIPT),
                   *map(str, [*MATERIAL, "--mode", "shear", *axis(2, 4, 4, 0.4)]),
                   "--final-csv", str(out), "--json", str(tmp_path / f"{ranks}.json"), "--quiet"]
        # os.environ, not the inherited environment: this process's MPI set variables
        # that would make mpirun take itself for a child of ours (as run_module does)
        result = subprocess.run(command, cwd=REPO, capture_output=True, text=True,
                                timeout=600, env=dict(os.environ))
        assert result.returncode == 0, (command, result.stdout, result.stderr)
        finals.append(read_csv(out)[1])
    serial, parallel = finals
    # the coordinates are the mesh's geometry, copied to the ranks: the same bits
    assert np.array_equal(serial[:, :2], parallel[:, :2])
    # eps = 1e-12 (condition number ~1e12): measured 7.0e-11 (u) and 2.1e-10 (v, a
    # difference quotient over the last element) of their sizes
    assert_same_to_round_off(serial[:, 2:4], parallel[:, 2:4], relative=1e-10)
    assert_same_to_round_off(serial[:, 4:], parallel[:, 4:], relative=1e-9)
    assert_same_figures(*reports_by_rank(tmp_path), "shear", absolute=1e-10)


BAD = [
    (["--rho", "-1"], "--rho"),
    (["--lame-mu", "0"], "--lame-mu"),
    (["--lame-lambda", "-1"], "--lame-lambda"),  # 3 lambda + 2 mu < 0: no material
    (["--u0", "sin(x)"], "--u0"),
    (["--left", "free", "--right", "0"], "--right"),
    (["--xdmf", "u.xdmf"], "--xdmf"),
    (["--damping", "100"], "--damping"),
]


@pytest.mark.parametrize("argv, key", BAD)
def test_bad_input_is_one_line_and_exit_2(argv, key, tmp_path, capsys):
    module = example()
    args = [*map(str, [*MATERIAL, *axis(1, 2, 2, 0.1)]), *argv, "--json",
            str(tmp_path / "r.json"), "--quiet"]
    assert run_cli(module.PROG, module.main, args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not list(tmp_path.iterdir())


def test_one_space_dimension_is_refused(capsys):
    module = example()
    assert run_cli(module.PROG, module.main, ["--nx", "4", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--height" in err, err
