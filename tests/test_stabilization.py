"""The projection (Zank) stabilization: its term, its recurrence, its orders, its bounds.

Expected values come from theory: the projected matrices computed here with numpy, the
diagonal Pade approximant of exp (the recurrence of s = k stage Gauss-Legendre), the
orders 2k at the vertices, and boundedness for any w h.
"""

import json
import math

import numpy as np
import pytest
from mpi4py import MPI

from app.inputs.options import run_cli
from app.spacetime.ode import Oscillator, solve_oscillator
from meshes.grading import time_nodes


def lagrange_1d(a, b, degree):
    """The equispaced Lagrange basis of ``degree`` on [a, b], as numpy polynomials."""
    nodes = np.linspace(a, b, degree + 1)
    basis = []
    for i in range(degree + 1):
        others = np.delete(nodes, i)
        basis.append(np.polynomial.Polynomial.fromroots(others) / np.prod(nodes[i] - others))
    return nodes, basis


def element_matrices(a, b, degree):
    """Mass, projected mass (P onto degree - 1) and stiffness of one element, by quadrature."""
    nodes, basis = lagrange_1d(a, b, degree)
    q, w = np.polynomial.legendre.leggauss(degree + 2)
    t, w = (a + b) / 2 + (b - a) / 2 * q, w * (b - a) / 2
    legendre = [np.polynomial.legendre.Legendre.basis(m, domain=[a, b]) for m in range(degree)]

    def project(p):
        return sum(np.sum(w * p(t) * L(t)) / np.sum(w * L(t) ** 2) * L for L in legendre)

    values = np.array([p(t) for p in basis])
    projected = np.array([project(p)(t) for p in basis])
    slopes = np.array([p.deriv()(t) for p in basis])
    return nodes, (values * w) @ values.T, (projected * w) @ projected.T, (slopes * w) @ slopes.T


def global_1d(nodes, degree, which):
    """The 1D matrix ``which`` (0: mass, 1: projected mass, 2: stiffness) on a graded axis."""
    levels = np.unique(np.concatenate([lagrange_1d(a, b, degree)[0]
                                       for a, b in zip(nodes[:-1], nodes[1:])]))
    A = np.zeros((len(levels), len(levels)))
    for a, b in zip(nodes[:-1], nodes[1:]):
        element_nodes, *matrices = element_matrices(a, b, degree)
        index = np.searchsorted(levels, element_nodes - 1e-12)
        A[np.ix_(index, index)] += matrices[which]
    return levels, A


def dense(form):
    import dolfinx.fem.petsc

    A = dolfinx.fem.petsc.assemble_matrix(form)
    A.assemble()
    indptr, indices, values = A.getValuesCSR()  # (PETSc 3.22's dense conversion is not safe)
    out = np.zeros(A.getSize())
    out[np.repeat(np.arange(len(indptr) - 1), np.diff(indptr)), indices] = values
    return out


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_the_ode_term_is_the_k_term_of_projected_functions(degree):
    """(K P u, P v) assembled from forms/ode.py, two elements of different sizes."""
    from dolfinx import fem

    from app.common.compat import lagrange_element
    from app.common.jit import compile_forms, function_space
    from forms.ode import pwr_ode_forms
    from meshes.time_mesh import create_time_mesh

    nodes = np.array([0.0, 0.3, 1.1])
    mesh, tags = create_time_mesh(MPI.COMM_SELF, nodes)
    V = function_space(mesh, lagrange_element("interval", degree))
    zero, one = fem.Constant(mesh, 0.0), fem.Constant(mesh, 1.0)
    forms = pwr_ode_forms(V, tags, zero, one, 1.0, one, projection=degree)
    A = dense(compile_forms({"a": forms["a"]})["a"])
    levels, expected = global_1d(nodes, degree, 1)
    order = np.searchsorted(levels, V.tabulate_dof_coordinates()[:, 0] - 1e-12)
    assert np.abs(A - expected[np.ix_(order, order)]).max() < 1e-13 * np.abs(expected).max()


@pytest.mark.parametrize("space", [1, 2])
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_the_wave_term_projects_grad_x_u_in_t_only(degree, space):
    """Stabilized minus plain form on cells of 0.5 (x 0.25 in y) x 0.3 and x 0.8 in t:
    -a^2 K_s (x) (M_t - P M_t P), K_s = K_x (x, y: K_x (x) M_y + M_x (x) K_y), the time
    extent of each cell its own. In 2D the term has degree 2k in y: its quadrature
    (forms/projection.py, 2k) must be exact there too."""
    from dolfinx import fem

    from app.common.compat import lagrange_element
    from app.common.jit import compile_forms, function_space
    from forms.wave import wave_forms
    from meshes.spacetime import create_spacetime_mesh

    t_nodes, alpha = np.array([0.0, 0.3, 1.1]), 1.5
    extent, cells = [1.0, 0.5][:space], [2, 2][:space]
    mesh, tags = create_spacetime_mesh(MPI.COMM_SELF, extent, cells, t_nodes)
    cell = "quadrilateral" if space == 1 else "hexahedron"
    V = function_space(mesh, lagrange_element(cell, degree))
    a, eps = fem.Constant(mesh, alpha), fem.Constant(mesh, 1.0)
    plain, stabilized = (compile_forms({"a": wave_forms(V, tags, a, eps, projection=p)["a"]})
                         ["a"] for p in (None, degree))
    difference = dense(stabilized) - dense(plain)
    X = V.tabulate_dof_coordinates()
    spatial = []  # per direction: (mass, stiffness) indexed by the DOFs
    for i, (length, n) in enumerate(zip(extent, cells)):
        levels, K = global_1d(np.linspace(0.0, length, n + 1), degree, 2)
        M = global_1d(np.linspace(0.0, length, n + 1), degree, 0)[1]
        index = np.searchsorted(levels, X[:, i] - 1e-12)
        spatial.append((M[np.ix_(index, index)], K[np.ix_(index, index)]))
    K_s = spatial[0][1] if space == 1 else \
        spatial[0][1] * spatial[1][0] + spatial[0][0] * spatial[1][1]
    t_levels, M_t = global_1d(t_nodes, degree, 0)
    M_p = global_1d(t_nodes, degree, 1)[1]
    it = np.searchsorted(t_levels, X[:, space] - 1e-12)
    expected = -alpha**2 * K_s * (M_t - M_p)[np.ix_(it, it)]
    assert np.abs(expected).max() > 1e-4
    assert np.abs(difference - expected).max() < 1e-12 * np.abs(expected).max()


def pade_cos(degree, wh):
    """Re R(i w h), R the (k, k) Pade approximant of exp: cos(theta) of Gauss-Legendre."""
    def P(z):
        return sum(math.factorial(2 * degree - j) * math.factorial(degree)
                   / (math.factorial(2 * degree) * math.factorial(j)
                      * math.factorial(degree - j)) * z**j for j in range(degree + 1))
    return (P(1j * wh) / P(-1j * wh)).real


def vertex_values(degree, wh, elements, first, stabilization="projection", v0=0.0):
    """Vertex times and values of u'' + (w h)^2 u = 0, u(0) = 1, elements of 1 after
    a first element ``first``."""
    problem = Oscillator(1.0, 0.0, wh**2, 1.0, v0)
    nodes = time_nodes(first + elements, elements + 1, dt_first=first)
    t, u = solve_oscillator(problem, nodes, degree, 1e-13, stabilization=stabilization
                            ).vertices()
    t, index = np.unique(t, return_index=True)
    return t, u[index, 0]


def recurrence_cosines(u):
    """cos(theta) of u_(n+1) + u_(n-1) = 2 cos(theta) u_n at the inner vertices after the
    first element, where u_n is not small."""
    inner = np.arange(2, len(u) - 1)
    inner = inner[np.abs(u[inner]) > 0.3]
    return (u[inner + 1] + u[inner - 1]) / (2 * u[inner])


@pytest.mark.parametrize("degree", [1, 2, 3])
@pytest.mark.parametrize("wh", [0.7, 2.0, 5.0])
def test_vertex_recurrence_is_that_of_gauss_legendre(degree, wh):
    cosines = recurrence_cosines(vertex_values(degree, wh, 40, 0.01)[1])
    assert len(cosines) > 10
    assert np.abs(cosines - pade_cos(degree, wh)).max() < 4e-14  # measured <= 4.2e-15


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_phase_error_is_twice_that_of_plain_pwr(degree):
    h = 0.2
    phase_error = {}
    for stabilization in ("none", "projection"):
        u = vertex_values(degree, h, 60, 1e-4, stabilization)[1]
        phase_error[stabilization] = np.arccos(np.median(recurrence_cosines(u))) - h
    assert phase_error["projection"] / phase_error["none"] == pytest.approx(2.0, abs=0.02)


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_bounded_for_any_w_h_over_3000_elements(degree):
    """max |u| = 1 (energy kept) from w h = 0.5 to 1000; plain PWR grows past ~3.1."""
    for wh in (0.5, 3.5, 10.0, 100.0, 1000.0):
        _, u = vertex_values(degree, wh, 3000, 1e-6)
        assert np.abs(u).max() < 1.0 + 1e-3, wh
        assert np.abs(u[-1000:]).max() > 0.5, wh  # not damped away either
    inside_stop_band = {1: 3.5, 2: 3.3, 3: 3.152}[degree]  # above sqrt(12), sqrt(10), 3.1425
    _, plain = vertex_values(degree, inside_stop_band, 3000, 1e-6, "none")
    assert np.abs(plain).max() > 1e3


def stabilized_errors(degree, elements, damped, t_end=10.0):
    """Vertex errors of the stabilized method, first element h^2/T (the programs' default)."""
    from app.problems.exact import linear_ode_solution
    from app.inputs.expressions import parse
    from meshes.grading import small_first_element

    problem = Oscillator(1.0, 0.1, 1.0, 1.0, 0.5, [parse("cos(2*t)", ("t",))]) if damped \
        else Oscillator(1.0, 0.0, 1.0, 1.0, 0.5)
    exact = linear_ode_solution(problem.M, problem.C, problem.K, problem.u0, problem.v0,
                                problem.forces)
    errors = []
    for n in elements:
        nodes = time_nodes(t_end, n, dt_first=small_first_element(t_end, n))
        t, u = solve_oscillator(problem, nodes, degree, 1e-13,
                                stabilization="projection").vertices()
        errors.append(np.abs(u[:, 0] - exact(t)[0][:, 0]).max())
    return np.array(errors)


@pytest.mark.parametrize("damped", [False, True])
@pytest.mark.parametrize("degree, elements", [(1, (41, 81)), (2, (21, 41)), (3, (21, 41))])
def test_stabilized_ode_vertex_rate_is_2k(degree, elements, damped):
    errors = stabilized_errors(degree, elements, damped)
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2 * degree, abs=0.3), errors


def amplitude_of_the_program(tmp_path, *extra):
    """The oscillator at w h = 10, degree 1, stabilized: (JSON, max |u| at the nodes)."""
    from app.oscillator import main

    out_json, out_csv = tmp_path / "r.json", tmp_path / "r.csv"
    assert main(["--k", "100", "--t-end", "301", "--elements", "301", "--degree", "1",
                 "--stabilization", "projection", "--eps", "1e-12", *map(str, extra),
                 "--json", str(out_json), "--csv", str(out_csv), "--quiet",
                 "--overwrite"]) == 0
    data = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    return json.loads(out_json.read_text()), np.abs(data[:, 1]).max()


def test_small_first_element_keeps_the_amplitude_and_is_the_default(tmp_path):
    """Equal elements: the first element's slope is not u'(0), and the amplitude comes out
    about w h / 2 = 5; the default first element h^2/T keeps it at 1."""
    equal, amplitude = amplitude_of_the_program(tmp_path, "--dt-first", 1.0)
    assert equal["stabilization"] == "projection" and equal["stability_ratio"] is None
    assert amplitude == pytest.approx(5.0, rel=0.1)
    default, amplitude = amplitude_of_the_program(tmp_path)
    h = 301 / 300  # the size of the other 300 elements
    assert default["dt_first"] == pytest.approx(h * h / 301, rel=1e-12)
    assert amplitude == pytest.approx(1.0, abs=1e-3)


def test_plain_oscillator_keeps_equal_elements_and_its_limit(tmp_path, capsys):
    from app.oscillator import PROG, main

    out = tmp_path / "r.json"
    assert main(["--elements", "20", "--json", str(out), "--quiet"]) == 0
    report = json.loads(out.read_text())
    assert report["stabilization"] == "none" and report["dt_first"] == pytest.approx(0.5)
    assert run_cli(PROG, main, ["--k", "100", "--elements", "20", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unstable" in err[0] and "--stabilization projection" in err[0]


def test_stabilized_oscillator_still_checks_the_force(capsys):
    from app.oscillator import PROG, main

    code = run_cli(PROG, main, ["--force", "sin(50*t)", "--elements", "20",
                                "--stabilization", "projection", "--quiet"])
    assert code == 2 and "--force: oscillates" in capsys.readouterr().err


@pytest.mark.parametrize("program", ["app.wave", "app.oscillator"])
def test_unknown_stabilization_is_one_line_and_exit_2(program, capsys):
    import importlib

    module = importlib.import_module(program)
    assert run_cli(module.PROG, module.main, ["--stabilization", "foo"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--stabilization" in err[0] and "foo" in err[0]
