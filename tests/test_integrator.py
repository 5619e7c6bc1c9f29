"""The time integrator for anyone's forms (app/tensor/integrator.py): the command line's tensor path
to round-off, standing modes (exact, semi-discrete and continuous) at their rates in time and
in space, 3D elastodynamics on hexahedra and tetrahedra, Rayleigh and general damping, and
one clear error for each bad argument."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from mpi4py import MPI

from app.common.compat import lagrange_element
from app.common.errors import InputError
from app.common.jit import function_space
from app.inputs.options import run_cli
from app.tensor.integrator import PWRIntegrator
from app.wave import execute

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))
import elastodynamics3d  # noqa: E402

COMM = MPI.COMM_WORLD


def mass(u, w):
    return ufl.inner(u, w) * ufl.dx


def stiffness(u, w):
    return ufl.inner(ufl.grad(u), ufl.grad(w)) * ufl.dx


def interval_space(nx, degree, length=1.0):
    mesh = dmesh.create_interval(COMM, nx, [0.0, length])
    return function_space(mesh, lagrange_element("interval", degree))


def fixed_ends(V, length=1.0):
    dofs = fem.locate_dofs_geometrical(V, lambda X: np.isclose(X[0], 0.0) |
                                       np.isclose(X[0], length))
    return fem.dirichletbc(0.0, dofs, V)


def sorted_state(V, integrator):
    """u and v at the owned DOFs in the command line's order (by y, then x)."""
    n = V.dofmap.index_map.size_local
    X = np.round(V.tabulate_dof_coordinates()[:n], 12)
    order = np.lexsort((X[:, 0], X[:, 1]))
    return integrator.u.x.array[:n][order], integrator.v.x.array[:n][order]


def command_line(args):
    argv = [str(a) for a in args] + ["--eps", "1e-12", "--quiet", "--assembly", "tensor"]
    return execute(argv)[1]


def test_api_on_the_interval_is_the_command_line_tensor_path():
    """1D P2, Dirichlet ends (one moving: a Constant updated at each time node), a source in
    x and t, the SFD first element."""
    T, elements, first = 1.3, 40, 0.01
    reference = command_line(["--length", 1, "--nx", 8, "--t-end", T, "--u0", "sin(pi*x)",
                              "--degree", 2, "--force", "x*(1 - x) + t*t", "--left",
                              "sin(2*t)", "--right", 0, "--elements", elements,
                              "--dt-first", first])
    V = interval_space(8, 2)
    x = ufl.SpatialCoordinate(V.mesh)
    g = fem.Constant(V.mesh, 0.0)
    left = fem.dirichletbc(g, fem.locate_dofs_geometrical(V, lambda X: np.isclose(X[0], 0)), V)

    def move(t):
        g.value = math.sin(2 * t)
    integrator = PWRIntegrator(V, mass, stiffness, bcs=[fixed_ends(V), (left, move)],
                               f=lambda t, w: (x[0] * (1 - x[0]) + t * t) * w * ufl.dx,
                               u0=lambda X: np.sin(np.pi * X[0]), degree=2,
                               h=(T - first) / (elements - 1), h_first=first)
    integrator.run(T)
    u, v = sorted_state(V, integrator)
    assert integrator.steps == elements and integrator.t == pytest.approx(T, abs=1e-12)
    assert np.abs(u - reference.u_final[0]).max() <= 1e-10 * np.abs(u).max()
    assert np.abs(v - reference.v_final).max() <= 1e-10 * np.abs(v).max()
    assert integrator.report()["later_elements"] == "diagonalized"


def test_api_on_the_rectangle_is_the_command_line_tensor_path():
    """2D Q1, stabilized, damping c M (found as such), v0 in the space, one Dirichlet side."""
    T, elements, first = 0.9, 7, 0.02
    reference = command_line(["--length", 2, "--height", 1, "--nx", 4, "--ny", 3, "--t-end", T,
                              "--u0", "sin(pi*x/2)*cos(pi*y)", "--degree", 1, "--stabilization",
                              "projection", "--damping", 0.4, "--v0", "x*y", "--left", 0,
                              "--elements", elements, "--dt-first", first])
    mesh = dmesh.create_rectangle(COMM, [[0.0, 0.0], [2.0, 1.0]], [4, 3],
                                  dmesh.CellType.quadrilateral)
    V = function_space(mesh, lagrange_element("quadrilateral", 1))
    left = fem.dirichletbc(0.0, fem.locate_dofs_geometrical(V, lambda X: np.isclose(X[0], 0)),
                           V)
    integrator = PWRIntegrator(V, mass, stiffness, c=lambda u, w: 0.4 * u * w * ufl.dx,
                               bcs=[left], u0=lambda X: np.sin(np.pi * X[0] / 2) *
                               np.cos(np.pi * X[1]), v0=lambda X: X[0] * X[1], degree=1,
                               h=(T - first) / (elements - 1), h_first=first,
                               stabilization="projection")
    integrator.run(T)
    u, v = sorted_state(V, integrator)
    assert np.abs(u - reference.u_final[0]).max() <= 1e-10 * np.abs(u).max()
    assert np.abs(v - reference.v_final).max() <= 1e-10 * np.abs(v).max()
    assert integrator.rayleigh == (pytest.approx(0.4, rel=1e-12), 0.0)


def p1_string_frequency(nx):
    """The discrete frequency of sin(pi x) on the uniform P1 interval [0, 1] with fixed ends
    (an eigenvector of the tridiagonal M and K): w^2 = 6 (1 - cos t) / (h^2 (2 + cos t))."""
    hx, theta = 1.0 / nx, math.pi / nx
    return math.sqrt(6 * (1 - math.cos(theta)) / (hx**2 * (2 + math.cos(theta))))


def string_error(degree, h, T=2.0, nx=10, damping=(0.0, 0.0), stabilization="projection"):
    """max over the vertices of |u - u_exact| of the P1 string's mode sin(pi x), against the
    semi-discrete exact solution (no spatial error), with Rayleigh damping alpha M + beta K
    given as one form c and the SFD first element h^2 / T; returns (error, integrator).
    (v, the last element's end slope, converges at a lower order.)"""
    V = interval_space(nx, 1)
    alpha, beta = damping
    c = None if damping == (0.0, 0.0) else \
        lambda u, w: alpha * mass(u, w) + beta * stiffness(u, w)
    # plain PWR beyond its limit for the mesh's highest mode (the guard's w_max): the rate
    # of the smooth mode is what is measured, as the paper's Fig. 5 does
    integrator = PWRIntegrator(V, mass, stiffness, c=c, bcs=[fixed_ends(V)],
                               u0=lambda X: np.sin(np.pi * X[0]), degree=degree, h=h,
                               h_first=h * h / T, stabilization=stabilization,
                               allow_unstable=True)
    w = p1_string_frequency(nx)
    s = (alpha + beta * w**2) / 2
    wd = math.sqrt(w**2 - s**2)
    shape = np.sin(np.pi * V.tabulate_dof_coordinates()[:, 0])
    error = 0.0
    while integrator.t < T - 1e-9:
        integrator.advance()
        t = integrator.t
        u = math.exp(-s * t) * (math.cos(wd * t) + s / wd * math.sin(wd * t)) * shape
        error = max(error, np.abs(integrator.u.x.array - u).max())
    return error, integrator


@pytest.mark.parametrize("degree, h", [(1, 0.02), (2, 0.1), (3, 0.2)])
@pytest.mark.parametrize("stabilization", ["none", "projection"])
def test_standing_mode_converges_at_order_2k_in_time(degree, h, stabilization):
    coarse = string_error(degree, h, stabilization=stabilization)[0]
    fine = string_error(degree, h / 2, stabilization=stabilization)[0]
    assert abs(math.log2(coarse / fine) - 2 * degree) < 0.2


@pytest.mark.parametrize("stabilization", ["none", "projection"])
def test_rayleigh_damping_gives_the_damped_mode(stabilization):
    """C = alpha M + beta K is found and folded into the pencil (diagonalized), at order 2k
    in time against the damped semi-discrete mode; with the fold turned off (coupled, C its
    own term) the same numbers to round-off."""
    damping = (0.3, 0.01)
    coarse, integrator = string_error(2, 0.1, damping=damping, stabilization=stabilization)
    fine = string_error(2, 0.05, damping=damping, stabilization=stabilization)[0]
    assert abs(math.log2(coarse / fine) - 4) < 0.2
    report = integrator.report()
    assert report["damping"] == "rayleigh" and report["later_elements"] == "diagonalized"
    assert integrator.rayleigh == pytest.approx(damping, rel=1e-10)
    import app.tensor.integrator

    original = app.tensor.integrator.rayleigh_coefficients
    app.tensor.integrator.rayleigh_coefficients = lambda M, K, C: None
    try:
        coupled = string_error(2, 0.1, damping=damping, stabilization=stabilization)[1]
    finally:
        app.tensor.integrator.rayleigh_coefficients = original
    assert coupled.report()["later_elements"] == "coupled"
    for key in ("u", "v"):
        a, b = getattr(integrator, key).x.array, getattr(coupled, key).x.array
        assert np.abs(a - b).max() <= 1e-11 * np.abs(a).max()


def test_variable_damping_takes_the_coupled_solve_and_converges():
    """c(x) u_t with c = 1 + x (no combination of M and K) and the source that makes
    u = x (1 - x) cos(pi t) exact; u is in P2 at every t, so the semi-discrete solution is u
    itself and the vertex error is the time error: order 2k."""
    def error(h):
        V = interval_space(4, 2)
        x = ufl.SpatialCoordinate(V.mesh)
        damping, shape = 1 + x[0], x[0] * (1 - x[0])

        def load(t, w):
            source = -math.pi**2 * shape * ufl.cos(math.pi * t) - damping * shape * math.pi * \
                ufl.sin(math.pi * t) + 2 * ufl.cos(math.pi * t)
            return source * w * ufl.dx(metadata={"quadrature_degree": 8})
        integrator = PWRIntegrator(V, mass, stiffness, c=lambda u, w: damping * u * w * ufl.dx,
                                   f=load, bcs=[fixed_ends(V)], degree=2, h=h, h_first=h * h,
                                   u0=lambda X: X[0] * (1 - X[0]), load_points=4)
        worst = 0.0
        points = V.tabulate_dof_coordinates()[:, 0]
        while integrator.t < 1.0 - 1e-9:
            integrator.advance()
            exact = points * (1 - points) * math.cos(math.pi * integrator.t)
            worst = max(worst, np.abs(integrator.u.x.array - exact).max())
        assert integrator.report()["damping"].startswith("coupled")
        assert integrator.report()["later_elements"] == "coupled"
        return worst
    coarse, fine = error(0.1), error(0.05)
    assert abs(math.log2(coarse / fine) - 4) < 0.2


@pytest.mark.parametrize("degree", [1, 2])
def test_standing_mode_converges_in_space(degree):
    """P1/P2 string, the continuous mode sin(pi x) cos(pi t): L2 error at T at order p + 1
    (k = 3 and a small step: the time error is far below)."""
    def error(nx):
        V = interval_space(nx, degree)
        integrator = PWRIntegrator(V, mass, stiffness, bcs=[fixed_ends(V)], degree=3,
                                   h=0.02, u0=lambda X: np.sin(np.pi * X[0]))
        integrator.run(1.0)
        x = ufl.SpatialCoordinate(V.mesh)
        exact = ufl.sin(math.pi * x[0]) * math.cos(math.pi * integrator.t)
        d = integrator.u - exact
        return math.sqrt(COMM.allreduce(fem.assemble_scalar(fem.form(
            d * d * ufl.dx(metadata={"quadrature_degree": 8})))))
    assert abs(math.log2(error(8) / error(16)) - (degree + 1)) < 0.2


def elastic_error(cell, space_degree, n, **extra):
    """u's L2 error at T of the 3D example's shear mode (constant in z: one cell of depth
    1/n in z, cubic cells), per unit volume (the box's volume changes with n). (v, the end
    slope of the last element, carries a time error of lower order.)"""
    argv = ["--cell", cell, "--space-degree", space_degree, "--n", n, "--nz", 1,
            "--depth", 1 / n, "--mode", "shear", "--degree", 3, "--elements", 20,
            "--allow-unstable"]  # the spatial rate of a smooth mode, beyond the time guard
    for key, value in extra.items():
        argv += [f"--{key.replace('_', '-')}", value]
    values = elastodynamics3d.resolve(elastodynamics3d.OPTIONS, [str(a) for a in argv],
                                      "test", "", "elastodynamics3d")
    integrator, errors = elastodynamics3d.solve(values, COMM)
    integrator.destroy()
    return errors["u_l2_error"] * math.sqrt(n)


@pytest.mark.parametrize("cell, space_degree, meshes, extra", [
    ("hexahedron", 1, (4, 8), {}),
    ("hexahedron", 1, (4, 8), {"rayleigh_alpha": 0.5, "rayleigh_beta": 0.02}),
    ("hexahedron", 2, (2, 4), {}),
    ("tetrahedron", 1, (8, 16), {}),
    ("tetrahedron", 2, (2, 4), {}),
])
def test_elastic_standing_mode_converges_on_3d_cells(cell, space_degree, meshes, extra):
    coarse, fine = (elastic_error(cell, space_degree, n, **extra) for n in meshes)
    assert abs(math.log2(coarse / fine) - (space_degree + 1)) < 0.25


@pytest.mark.parametrize("damping, found", [({"rayleigh_alpha": 0.1}, (0.1, 0.0)),
                                            ({"rayleigh_beta": 0.01}, (0.0, 0.01))])
def test_the_example_folds_either_rayleigh_term_alone(damping, found):
    """The audit of issue 30: on 4^3 Q2 hexahedra (BCs on component subspaces) C = 0.1 rho M
    was taken for no combination of M and K (the Frobenius products lost K's digits), and
    beta alone ended in a UFL traceback (0 * form); both are the damped mode now."""
    argv = ["--cell", "hexahedron", "--space-degree", 2, "--n", 4, "--nz", 1, "--depth", 0.25,
            "--mode", "shear", "--degree", 2, "--elements", 8, "--t-end", 0.5,
            "--stabilization", "projection"]
    argv += [word for key, value in damping.items()
             for word in (f"--{key.replace('_', '-')}", value)]
    values = elastodynamics3d.resolve(elastodynamics3d.OPTIONS, [str(a) for a in argv],
                                      "test", "", "elastodynamics3d")
    integrator, errors = elastodynamics3d.solve(values, COMM)
    report = integrator.report()
    integrator.destroy()
    assert report["damping"] == "rayleigh" and report["later_elements"] == "diagonalized"
    assert report["rayleigh"] == pytest.approx(found, rel=1e-9, abs=1e-14)
    assert errors["u_l2_error"] < 0.01 * math.sqrt(0.25)  # against the damped exact mode


@pytest.mark.parametrize("argv, option", [(["--rayleigh-alpha", "100"], "--rayleigh-alpha"),
                                           (["--lame-lambda", "-1"], "--lame-lambda"),
                                           (["--space-degree", "3"], "--space-degree")])
def test_example_refuses_bad_options_in_one_line(argv, option, capsys):
    """An overdamped mode, no material, a degree it does not offer: exit code 2, one line."""
    code = run_cli(elastodynamics3d.PROG, elastodynamics3d.main, argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and option in err


def bad_arguments():
    """(keyword arguments that break one thing, the argument the error must name)."""
    V, other = interval_space(4, 1), interval_space(3, 1)
    linear = ufl.TestFunction(V) * ufl.dx
    return [
        ({"m": lambda u, w: w * ufl.dx}, "m"),
        ({"k": linear}, "k"),
        ({"c": lambda u, w: 3.0}, "c"),
        ({"f": lambda t, w: stiffness(ufl.TrialFunction(V), w)}, "f"),
        ({"degree": 4}, "degree"),
        ({"degree": 2.0}, "degree"),
        ({"h": 0.0}, "h"),
        ({"h": -0.1}, "h"),
        ({"h_first": float("nan")}, "h_first"),
        ({"eps": 0.0}, "eps"),
        ({"stabilization": "zank"}, "stabilization"),
        ({"solver": "cholesky"}, "solver"),
        ({"bcs": [3]}, "bcs"),
        ({"u0": np.zeros(5)}, "u0"),
        ({"V": "V"}, "V"),
        ({"m": mass(ufl.TrialFunction(other), ufl.TestFunction(other))}, "m"),
        ({"bcs": [fixed_ends(other, 1.0)]}, "bcs"),  # its DOF numbers were applied to V
        ({"u0": lambda x: np.vstack([x[0], x[0]])}, "u0"),  # two values a point
        ({"v0": lambda x: np.full(x.shape[1], np.nan)}, "v0"),
        ({"u0": not_finite(V)}, "u0"),  # was a SolveError after the first element
        ({"h": 1e-300}, "h"),
        # new variants of the audit's class 3, tried when it was fixed
        ({"k": lambda u, w: u * u * w * ufl.dx}, "k"),  # UFL 2022's own error crashed
        ({"c": lambda u, w: ufl.sin(u) * w * ufl.dx}, "c"),
        ({"bcs": fixed_ends(V)}, "bcs"),  # one condition, not a list: a raw TypeError
        ({"max_condition": "big"}, "max_condition"),  # a raw TypeError at the first element
        ({"u0": lambda x: np.full(x.shape[1], 1e200)}, "u0"),  # as --u0 1e200 is refused
    ], V


def not_finite(V):
    u = fem.Function(V)
    u.x.array[0] = np.nan
    return u


def test_bad_arguments_give_one_error_each():
    cases, V = bad_arguments()
    for change, key in cases:
        arguments = {"V": V, "m": mass, "k": stiffness, "h": 0.1, **change}
        with pytest.raises(InputError) as caught:
            PWRIntegrator(**arguments)
        assert caught.value.key == key, (change, caught.value)
        assert key in str(caught.value)
    integrator = PWRIntegrator(V, mass, stiffness, h=0.1, bcs=None)
    for T in (-1.0, float("inf")):
        with pytest.raises(InputError) as caught:
            integrator.run(T)
        assert caught.value.key == "T"


def test_a_run_beyond_the_time_guard_is_refused_before_its_first_element(monkeypatch):
    """run(1e300) never returned (the audit of issue 30): a T whose elements the command
    line's estimate puts beyond the limit is refused, unless allow_large. Seen here with
    the limit lowered to 1 ms, so that a run the guard let through ends in a moment."""
    import app.tensor.integrator

    monkeypatch.setattr(app.tensor.integrator, "TIME_LIMIT", 1e-3)
    integrator = PWRIntegrator(interval_space(4, 1), mass, stiffness, h=0.01,
                               stabilization="projection")
    with pytest.raises(InputError) as caught:
        integrator.run(10.0)  # 1000 elements: 5e-3 s by the estimate
    assert caught.value.key == "T" and "allow_large=True" in str(caught.value)
    assert integrator.steps == 0
    integrator.run(0.05)  # 5 elements: within it
    integrator.run(0.3, allow_large=True)
    assert integrator.t == pytest.approx(0.3) and integrator.steps == 30


def test_a_condition_on_a_subspace_is_taken():
    mesh = dmesh.create_unit_square(COMM, 2, 2)
    V = function_space(mesh, lagrange_element("triangle", 1, shape=(2,)))
    X, _ = V.sub(0).collapse()
    dofs = fem.locate_dofs_geometrical((V.sub(0), X), lambda x: np.isclose(x[0], 0.0))
    zero = fem.Function(X)
    integrator = PWRIntegrator(V, mass, stiffness, bcs=[fem.dirichletbc(zero, dofs, V.sub(0))],
                               h=0.1)
    integrator.advance()
    assert integrator.steps == 1


def test_use_after_destroy_raises_and_destroy_twice_is_harmless():
    """advance() after destroy() crashed the interpreter (the audit of issue 30)."""
    integrator = PWRIntegrator(interval_space(4, 1), mass, stiffness, h=0.1)
    integrator.destroy()
    integrator.destroy()
    for call in (integrator.advance, lambda: integrator.run(1.0), integrator.report,
                 lambda: integrator.t):
        with pytest.raises(InputError) as caught:
            call()
        assert "destroy" in str(caught.value)


def test_compiling_a_form_prints_no_compiler_lines(capfd):
    """The C compiler's command lines (cffi's INFO on the root logger) stay off stderr
    through the API as on the command line; a literal no cache holds forces a compile."""
    import logging
    import secrets

    logging.basicConfig(level=logging.INFO, force=True)  # as a user's own script may
    try:
        literal = 1.0 + secrets.randbelow(10**9) / 1e10
        PWRIntegrator(interval_space(4, 1), lambda u, w: literal * mass(u, w), stiffness,
                      h=0.1).destroy()
        logging.getLogger().info("the caller's own line")
    finally:
        logging.basicConfig(level=logging.WARNING, force=True)
    err = capfd.readouterr().err
    assert "gcc" not in err and "INFO:root:the caller's own line" in err


@pytest.mark.mpi
def test_two_ranks_give_the_serial_3d_run():
    """The 3D example (Q2 hexahedra, rollers, Rayleigh damping) on 2 ranks: the errors at T
    of the serial run to round-off (another elimination order, MUMPS on both)."""
    import json

    from tests.conftest import run_module

    argv = ["--cell", "hexahedron", "--space-degree", "2", "--n", "2", "--nz", "2",
            "--degree", "2", "--elements", "8", "--rayleigh-alpha", "0.5", "--rayleigh-beta",
            "0.01", "--solver", "mumps"]
    values = elastodynamics3d.resolve(elastodynamics3d.OPTIONS, argv, "test", "",
                                      "elastodynamics3d")
    integrator, serial = elastodynamics3d.solve(values, COMM)
    integrator.destroy()
    result = run_module("examples.elastodynamics3d", *argv, ranks=2)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["damping"] == "rayleigh" and report["later_elements"] == "diagonalized"
    for key in ("u_l2_error", "v_l2_error"):
        assert report[key] == pytest.approx(serial[key], rel=1e-9, abs=0), key


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_the_stability_guard_takes_w_max_of_the_forms(degree):
    """The P1 chain of nx cells (free ends) has w_max^2 = 12 / h_x^2 exactly (its mode of
    alternating signs); the guard (Lanczos on M and K) finds it from above within 1e-5 and
    refuses h 1 % beyond critical_omega(k) / w_max, takes h 1 % within it (the audit of issue
    30: h = 1 ran to |u| ~ 1e145), and allow_unstable or the projection lift it."""
    from app.checks.stability import critical_omega

    nx = 16
    V = interval_space(nx, 1)
    exact = math.sqrt(12.0) * nx
    limit = critical_omega(degree) / exact
    taken = PWRIntegrator(V, mass, stiffness, degree=degree, h=0.99 * limit)
    assert exact <= taken.w_max <= exact * (1 + 1e-5)
    assert taken.report()["stability_ratio"] == pytest.approx(0.99, rel=1e-5)
    taken.destroy()
    for key in ("h", "h_first"):
        with pytest.raises(InputError) as refused:
            PWRIntegrator(V, mass, stiffness, degree=degree,
                          **{"h": 0.5 * limit, key: 1.01 * limit})
        assert refused.value.key == key and "allow_unstable=True" in str(refused.value)
    for lifted in ({"allow_unstable": True}, {"stabilization": "projection"}):
        PWRIntegrator(V, mass, stiffness, degree=degree, h=1.0, **lifted).destroy()


def test_the_example_names_its_elements_when_the_guard_refuses(capsys):
    code = run_cli(elastodynamics3d.PROG, elastodynamics3d.main,
                   ["--n", "2", "--elements", "2", "--t-end", "2"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and err.count("--elements:") == 1
    assert "--stabilization projection" in err and "--allow-unstable" in err


@pytest.mark.parametrize("data", ["u0", "f"])
def test_an_unstable_run_ends_in_the_growth_check_not_in_1e145(data):
    """h = 1 with allow_unstable ran to |u| ~ 1e145 and returned (the audit of issue 30):
    the command line's growth check now ends it, with the load's acceleration counted in
    the scale when the load is the only data. The state stays readable after it. A
    stable run of the same data, 100 times as long, passes the same check (at h = 1 the
    projection is stable, not accurate: max |u| 1.78 from sin(pi x))."""
    from app.common.errors import SolveError

    V = interval_space(16, 1)
    given = {"u0": lambda X: np.sin(np.pi * X[0])} if data == "u0" else \
        {"f": lambda t, w: ufl.inner(1.0 + 0.0 * t, w) * ufl.dx}
    integrator = PWRIntegrator(V, mass, stiffness, bcs=[fixed_ends(V)], h=1.0,
                               allow_unstable=True, **given)
    with pytest.raises(SolveError, match="blew up.*times the data's scale"):
        integrator.run(40.0)
    assert 1e2 < np.abs(integrator.u.x.array).max() < 1e145 and integrator.t == 40.0
    stable = PWRIntegrator(V, mass, stiffness, bcs=[fixed_ends(V)], h=1.0,
                           stabilization="projection", **given)
    stable.run(4000.0, allow_large=True)  # no SolveError: not refused
    assert stable.steps == 4000 and np.abs(stable.u.x.array).max() < 2.0  # measured 1.78


def test_a_form_that_multiplies_its_arguments_is_said_to_on_either_ufl():
    """k = u u w: UFL 2022 fails while it words its error ("Cannot take length of non-vector
    expression"), UFL 2024 says "Multiplying expressions with overlapping form argument":
    both end as one InputError that says the form multiplies its arguments."""
    with pytest.raises(InputError) as caught:
        PWRIntegrator(interval_space(4, 1), mass, lambda u, w: u * u * w * ufl.dx, h=0.1)
    said = str(caught.value)
    assert caught.value.key == "k" and "multipl" in said.lower() and "length" not in said
