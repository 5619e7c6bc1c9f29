"""A script's own forms (app.wave.main(forms=...)): the guard's bound from the form itself,
the forms dict checked, the mesh's time coordinate the run's time, and every run's answer
checked for growth (issue 22)."""

import json

import numpy as np
import pytest

from app.checks.stability import wave_frequency_bound
from app.inputs.options import run_cli
from app.wave import PROG, main
from tests.conftest import blown_up, largest_frequency, run_module
from tests.test_wave import MANUFACTURED, read_csv, stable_axis

# the issue's case: example 5 (20 P1 cells on [0, 20], T = 50) with the speed
# a(x) = 1 + 0.5 sin x and --alpha left at 1; 56 elements are 0.909 of the limit of a = 1
SPEED_RUN = ["--elements", 56, "--assembly", "spacetime"]


def variable_speed(problem):
    """The built-in form with the speed 1 + 0.5 sin x."""
    import ufl

    from forms.wave import wave_forms

    speed = 1 + 0.5 * ufl.sin(problem.x)
    return wave_forms(problem.V, problem.facet_tags, speed, problem.eps, v0=problem.v0,
                      f=problem.f)


def run(argv, **script):
    """run_cli of a script calling app.wave.main with its own forms, w_max, ..."""
    return run_cli(PROG, lambda args: main(args, **script), [*map(str, argv), "--quiet"])


def one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def element_speed_bound():
    """max_e sqrt(lambda_max(K_e, M_e)) of the variable speed on the 20 P1 cells of
    [0, 20]: K_e = int_e a^2 dx [[1, -1], [-1, 1]], M_e = [[1, 2], [2, 1]] / 6 (h = 1), so
    lambda_max = 12 int_e a^2 dx (Gauss-Legendre, 8 points a cell)."""
    points, weights = np.polynomial.legendre.leggauss(8)
    x = np.arange(20)[:, None] + (points + 1) / 2
    return float(np.sqrt(12 * ((1 + 0.5 * np.sin(x)) ** 2 @ weights / 2).max()))


def dense_speed_frequency():
    """w_max of the variable speed's P1 operator on [0, 20] (20 cells), dense."""
    import ufl
    from dolfinx import mesh
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    domain = mesh.create_interval(MPI.COMM_SELF, 20, [0.0, 20.0])
    V = function_space(domain, lagrange_element("interval", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    speed = 1 + 0.5 * ufl.sin(ufl.SpatialCoordinate(domain)[0])
    return largest_frequency(u * v * ufl.dx, speed**2 * u.dx(0) * v.dx(0) * ufl.dx)


@pytest.mark.parametrize("sizes, degree", [(("--nx", 10, "--length", 3), 1),
                                           (("--nx", 10, "--length", 3), 2),
                                           (("--nx", 10, "--length", 3), 3),
                                           (("--length", 2, "--height", 1, "--nx", 4,
                                             "--ny", 3), 2)])
def test_a_form_without_w_max_gets_the_bound_of_its_operator(sizes, degree):
    """The built-in form given as a script's: its element bound is c_k a sqrt(sum h^-2)."""
    from mpi4py import MPI

    from app.inputs.options import resolve
    from app.wave import OPTIONS, element_sizes
    from app.cli.wave_checks import FormFrequency
    from app.cli.wave_options import expression_variables
    from app.problems.wave_problem import Variant

    values = resolve(OPTIONS, [*map(str, sizes), "--degree", str(degree), "--alpha", "1.7"],
                     PROG, "", "wave", variables=expression_variables)
    bound = FormFrequency(Variant(lambda problem: problem.default_forms()),
                          np.array([0.5, 0.8, 0.9]), MPI.COMM_WORLD)(values)
    expected = wave_frequency_bound(degree, 1.7, *element_sizes(values))
    assert bound == pytest.approx(expected, rel=1e-10, abs=0)


def test_the_issues_variable_speed_is_refused_by_its_own_bound(tmp_path, capsys):
    """It blew up to 2e5 with exit 0 after the guard (trusting --alpha 1) said 0.909."""
    out = tmp_path / "r.json"
    assert run([*SPEED_RUN, "--json", out], forms=variable_speed) == 2
    line = one_line(capsys)
    assert "--elements: unstable time axis" in line and "script's form a" in line, line
    w_max = float(line.split("(w_max = ")[1].split(",")[0])
    # the element bound, to the 4 digits printed; above the true w_max (4.40: the top mode
    # spreads over cells of lower speed)
    assert w_max == pytest.approx(element_speed_bound(), rel=2e-4)
    assert w_max > dense_speed_frequency()
    assert not out.exists()
    # within the limit of that bound, the run goes on and stays bounded (|u0| <= 1)
    h_t = 3.4641016 / w_max
    final = tmp_path / "f.csv"
    assert run(["--elements", int(np.ceil(50 / h_t)) + 1, "--final-csv", final],
               forms=variable_speed) == 0
    assert np.abs(read_csv(final)[1][:, 1]).max() < 1.5


def test_the_issues_variable_speed_let_through_ends_with_exit_1(tmp_path, capsys):
    size = blown_up(PROG, lambda args: main(args, forms=variable_speed),
                    [*SPEED_RUN, "--allow-unstable"], capsys, tmp_path / "r.json")
    assert size > 1e4  # |u0| <= 1: measured 2.9e5


@pytest.mark.parametrize("path", [["--assembly", "spacetime"], ["--assembly", "tensor"],
                                  ["--slabs", 4], ["--method", "newmark", "--newmark-beta", 0]])
def test_every_path_ends_a_blown_up_run_with_exit_1(path, tmp_path, capsys):
    """Example 5 at 30 elements of 50 (1.67 times the limit), u0 scaled by 1e-9: growth is
    judged against the data's scale, not against 1."""
    args = [*path, "--elements", 30, "--allow-unstable", "--u0", "1e-9*exp(-(x - 10)**2/8)"]
    assert blown_up(PROG, main, args, capsys, tmp_path / "r.json") > 1e-9 * 100


def test_a_large_bounded_answer_is_not_growth(tmp_path):
    """u0 of size 1e8 within the limit: the answer is 1e8, and it is right."""
    out = tmp_path / "r.json"
    assert main(["--u0", "1e8*exp(-(x - 10)**2/8)", "--exact", "reflections", "--json",
                 str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["max_error_final"] < 1e-3 * 1e8


@pytest.mark.mpi
def test_growth_is_judged_alike_on_two_ranks(tmp_path):
    result = run_module("app.wave", "--elements", 30, "--allow-unstable", "--quiet",
                        "--json", tmp_path / "r.json", ranks=2)
    ours = [line for line in result.stderr.splitlines() if line.startswith(PROG)]
    assert result.returncode == 1 and len(ours) == 1 and "the answer blew up" in ours[0], \
        result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "r.json").exists()



def renamed(key, new):
    def forms(problem):
        made = problem.default_forms()
        made[new] = made.pop(key)
        return made
    return forms


def dropped(key):
    def forms(problem):
        made = problem.default_forms()
        del made[key]
        return made
    return forms


def replaced(key, make):
    def forms(problem):
        import ufl

        made = problem.default_forms()
        made[key] = make(ufl, ufl.TrialFunction(problem.V), ufl.TestFunction(problem.V))
        return made
    return forms


BAD_FORMS = [
    (renamed("L", "l"), "unknown key 'l' (did you mean 'L'?)"),
    (renamed("a_penalty", "a_penalt"), "unknown key 'a_penalt' (did you mean 'a_penalty'?)"),
    (renamed("a", "stiffness"), "unknown key 'stiffness'; the keys are"),
    (dropped("L"), "no 'L': the dict needs all of"),
    (dropped("a_final"), "no 'a_final'"),
    (replaced("a", lambda ufl, u, v: v * ufl.dx), "'a' has 1 argument(s)"),
    (replaced("L", lambda ufl, u, v: u * v * ufl.dx), "'L' has 2 argument(s)"),
    (replaced("a", lambda ufl, u, v: u * u * v * ufl.dx), "'a' is not a bilinear form"),
    (replaced("a", lambda ufl, u, v: u * v), "'a' is a Product, not a UFL form"),
    (lambda problem: [problem.default_forms()], "returned a list, not a dict"),
]


@pytest.mark.parametrize("forms, message", BAD_FORMS)
def test_a_bad_forms_dict_is_one_line_naming_the_key(forms, message, tmp_path, capsys):
    """Before: a misspelt or missing L silently dropped the source (exit 0), a wrong arity
    failed deep in FFCx."""
    out = tmp_path / "r.json"
    assert run([*MANUFACTURED, "--json", out], forms=forms) == 2
    line = one_line(capsys)
    assert line.startswith(f"{PROG}: error: the script's forms: ") and message in line, line
    assert not out.exists()


def test_a_number_as_w_max_is_one_line(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert run(["--json", out], forms=variable_speed, w_max=5.2) == 2
    line = one_line(capsys)
    assert "w_max must be a function of the run's values" in line and "float" in line, line
    assert not out.exists()


@pytest.mark.parametrize("where", ["a", "L"])
def test_the_mesh_time_coordinate_is_the_run_time_under_slabs(where, tmp_path):
    """A speed (in a: every slab rebuilt) or a source (in L alone: one slab mesh stands for
    the later ones, t = mesh time + tau) written with SpatialCoordinate(mesh)[1], slab-local
    before: 4 slabs give the whole domain's answer, and that of problem.t."""
    def pulsing(use_mesh_time):
        def forms(problem):
            import ufl

            made = problem.default_forms()
            t = ufl.SpatialCoordinate(problem.mesh)[1] if use_mesh_time else problem.t
            u, v = ufl.TrialFunction(problem.V), ufl.TestFunction(problem.V)
            if where == "a":
                made["a"] += 0.3 * ufl.sin(t) * u.dx(0) * v.dx(0) * ufl.dx
            else:
                made["L"] += 0.1 * t * ufl.cos(problem.x) * v * ufl.dx
            return made
        return forms

    base = [*MANUFACTURED, "--degree", 1, "--eps", 1e-12, *stable_axis(1, 12, 2.0, safety=0.5)]
    finals, reports = {}, {}
    for name, extra, use in (("whole", [], True), ("slabs", ["--slabs", 4], True),
                             ("problem_t", ["--slabs", 4], False)):
        out = tmp_path / f"{name}.csv"
        assert main([*map(str, [*base, *extra]), "--final-csv", str(out), "--json",
                     str(out.with_suffix(".json")), "--quiet"], forms=pulsing(use)) == 0
        finals[name] = read_csv(out)[1]
        reports[name] = json.loads(out.with_suffix(".json").read_text())
    scale = np.abs(finals["whole"]).max()
    assert np.abs(finals["slabs"] - finals["whole"]).max() < 1e-11 * scale
    assert np.abs(finals["problem_t"] - finals["whole"]).max() < 1e-11 * scale
    # a time-dependent matrix is rebuilt for each slab; a source alone keeps the later shape
    assert reports["slabs"]["slab_shapes"] == (4 if where == "a" else 2)


def test_the_data_scale_sums_each_datum_over_the_run():
    """S = max|u0| + T max|v0| + T^2 max|f| + max|side data| (here each largest at x = 0
    or at t = T), by hand."""
    from app.checks.growth import data_scale
    from app.inputs.options import resolve
    from app.wave import OPTIONS
    from app.cli.wave_options import expression_variables

    T = 1.5
    values = resolve(OPTIONS, ["--u0", "2*cos(x)", "--v0", "-3", "--force", "t*cos(x)",
                               "--left", "2 + t**2", "--t-end", str(T)], PROG, "", "wave",
                     variables=expression_variables)
    expected = 2 + 3 * T + T**2 * T + (2 + T**2)
    assert data_scale(values, np.linspace(0.0, T, 7)) == pytest.approx(expected, rel=1e-12)
