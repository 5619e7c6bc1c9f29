"""The whitelist expression parser: what it accepts, what it refuses, and its three views."""

import math

import numpy as np
import pytest

from app.inputs.expressions import FUNCTIONS, ExpressionError, parse
from tests.conftest import EPS, LIBM_ULP, NUMPY_ULP


@pytest.mark.parametrize("text, expected", [
    ("-10*sin(0.2*t)", lambda t: -10 * np.sin(0.2 * t)),
    ("t**2*exp(-t) + 3", lambda t: t**2 * np.exp(-t) + 3),
    ("sqrt(abs(t - 1)) / (1 + tan(t/10))", lambda t: np.sqrt(np.abs(t - 1)) / (1 + np.tan(t / 10))),
    ("log(1 + t) - cosh(t) + sinh(t) * tanh(t)",
     lambda t: np.log(1 + t) - np.cosh(t) + np.sinh(t) * np.tanh(t)),
    ("2*pi*e", lambda t: 2 * math.pi * math.e + 0 * t),
])
def test_numpy_values_match_the_formula(text, expected):
    t = np.linspace(0.0, 3.0, 13)
    # Both sides call the same numpy functions (same bits on any CPU); only the order of the
    # at most 8 roundings between them may differ, on terms up to cosh(3) = 10 in size:
    # 8 * 10 * EPS / 2 = 9e-15 absolute.
    assert np.allclose(parse(text, ("t",)).evaluate(t=t), expected(t), rtol=1e-14, atol=1e-14)


def test_constant_broadcasts_to_the_shape_of_the_points():
    values = parse("2.5", ("x", "t")).evaluate(x=np.zeros(4), t=np.zeros(4))
    assert values.shape == (4,) and np.all(values == 2.5)


@pytest.mark.parametrize("text, words", [
    ("sinx(t)", "did you mean 'sin'"),
    ("t^2", "'**'"),
    ("__import__('os').system('true')", "unknown function"),
    ("__import__('os')", "unknown function '__import__'"),
    ("x + 1", "unknown name 'x'"),
    ("", "empty"),
    ("sin(t, 1)", "exactly one argument"),
    ("t.real", "not allowed"),
    ("[t]", "not allowed"),
    ("1 if t else 2", "not a comparison"),
    ("1 if t == 1 else 2", "not a comparison"),
    ("(t < 1)*2", "is a condition"),
    ("min(t)", "two or more arguments"),
    ("maxi(t, 1)", "did you mean 'max'"),
    ("lambda: 1", "not allowed"),
    ("True", "not allowed"),
    ("(t", "does not parse"),
    ("'text'", "not allowed"),
])
def test_refuses_everything_outside_the_whitelist(text, words):
    with pytest.raises(ExpressionError) as info:
        parse(text, ("t",))
    assert words in str(info.value)


def test_deep_nesting_is_an_error_not_a_crash():
    with pytest.raises(ExpressionError):
        parse("(" * 5000 + "t" + ")" * 5000, ("t",))


@pytest.mark.parametrize("text", [
    "-10*sin(0.2*t)", "3", "t", "t**3 - 2*t", "cos(2*t + 1)*t - sinh(t/2)",
    "exp(-0.1*t)*sin(t)/2", "(1 + t)**2 * cos(t)", "-(sin(3*(t - 1)))",
])
def test_exponential_polynomials_are_recognised_exactly(text):
    expression = parse(text, ("t",))
    S, c, w0 = expression.exponential_polynomial("t")
    # integrate w' = S w by the exact exponential of a diagonalisable-or-not matrix
    from app.problems.exact import expm

    t = np.linspace(0.0, 4.0, 9)
    values = np.array([c @ expm((S * s)[None])[0] @ w0 for s in t])
    assert np.allclose(values, expression.evaluate(t=t), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("text", ["sqrt(t)", "sin(t**2)", "1/(1 + t)", "abs(t)", "log(t + 1)",
                                  "max(t, 0)", "1 if t < 1 else t"])
def test_other_forces_are_not_exponential_polynomials(text):
    assert parse(text, ("t",)).exponential_polynomial("t") is None


def test_ufl_view_integrates_to_the_same_number():
    import dolfinx.fem
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    mesh = dolfinx.mesh.create_interval(MPI.COMM_WORLD, 50, [0.0, 2.0])
    t = ufl.SpatialCoordinate(mesh)[0]
    integrand = parse("t**2*exp(-t) + sin(pi*t/4)", ("t",)).to_ufl(t=t)
    form = dolfinx.fem.form(integrand * ufl.dx(metadata={"quadrature_degree": 12}))
    value = mesh.comm.allreduce(dolfinx.fem.assemble_scalar(form), op=MPI.SUM)
    exact = (2 - 10 * math.exp(-2)) + 4 / math.pi
    assert value == pytest.approx(exact, rel=1e-10)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_every_whitelisted_function_compiles_and_evaluates_in_ufl(name):
    """Each function as UFL, compiled by FFCx and integrated, against numpy's value."""
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.jit import compile_forms

    mesh = dolfinx.mesh.create_interval(MPI.COMM_WORLD, 40, [0.1, 0.9])
    t = ufl.SpatialCoordinate(mesh)[0]
    expression = parse(f"{name}(t - 0.3)" if name == "abs" else f"{name}(t)", ("t",))
    form = compile_forms({"f": expression.to_ufl(t=t) * ufl.dx(
        metadata={"quadrature_degree": 20})})["f"]
    value = mesh.comm.allreduce(dolfinx.fem.assemble_scalar(form), op=MPI.SUM)
    points, weights = np.polynomial.legendre.leggauss(400)
    s = 0.1 + 0.4 * (points + 1)
    reference = 0.4 * weights @ expression.evaluate(t=s)
    assert value == pytest.approx(reference, rel=1e-6 if name == "abs" else 1e-12)


def test_numbers_too_large_for_a_double_are_refused():
    with pytest.raises(ExpressionError, match="too large"):
        parse("1" + "0" * 400 + "*t", ("t",))
    with pytest.raises(ExpressionError, match="too large"):
        parse("1e400", ("t",))


FOURIER = 2000  # terms: a long series is a realistic force or initial value


def fourier(variable):
    return " + ".join(f"{(-1) ** k}*sin({k}*{variable})/{k}**2" for k in range(1, FOURIER + 1))


def fourier_numpy(t):
    k = np.arange(1, FOURIER + 1)[:, None]
    return ((-1.0) ** k * np.sin(k * np.atleast_1d(t)[None, :]) / k**2).sum(axis=0)


def test_a_long_fourier_series_in_every_view():
    """2000 terms (a sum of 2000 products) parse flat: numpy values, the folded constant, the
    UFL expression (evaluated by UFL), the frequency (2000), and a generator refused for its
    size (4000 rows) before it is built."""
    import ufl

    from app.common.compat import coordinate_domain
    from app.inputs.expression_tree import GeneratorTooLarge

    t = np.linspace(0.0, 3.0, 7)
    # Sums of the 2000 terms in another order (and UFL's with math.sin, not numpy's): at most
    # 2000 roundings of partial sums and 5 ulp per sin, each relative to sum 1/k^2 = pi^2/6.
    # Far under the effect: one term dropped or doubled moves the sum by 1/2000^2 = 2.5e-7.
    bound = (FOURIER + NUMPY_ULP + LIBM_ULP) * EPS * np.pi**2 / 6  # 7e-13
    series = parse(fourier("t"), ("t",))
    assert np.allclose(series.evaluate(t=t), fourier_numpy(t), rtol=0, atol=bound)
    folded = parse(fourier("0.7"), ()).constant_value()
    assert folded == pytest.approx(fourier_numpy(0.7)[0], rel=0, abs=bound)
    domain = coordinate_domain("interval", 1)
    value = series.to_ufl(t=ufl.SpatialCoordinate(domain)[0])((0.7,))
    assert value == pytest.approx(fourier_numpy(0.7)[0], rel=0, abs=bound)
    assert series.frequency("t") == FOURIER
    with pytest.raises(GeneratorTooLarge, match=f"{2 * FOURIER} dimensions"):
        series.exponential_polynomial("t")


def nested(depth):
    """sin(sin(...(t))): ``depth`` levels (t is the last)."""
    return "sin(" * (depth - 1) + "t" + ")" * (depth - 1)


def test_nesting_up_to_the_limit_works_everywhere_and_deeper_is_one_line():
    """At the depth limit numpy, UFL and FFCx (a compiled integral) all take the expression;
    one level more, and a thousand signs, are refused as one line, not a RecursionError."""
    import dolfinx.fem
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.jit import compile_forms
    from app.inputs.expressions import MAX_DEPTH

    points, weights = np.polynomial.legendre.leggauss(3)  # FFCx's rule of degree 4
    points, weights = (points + 1) / 2, weights / 2
    expected = points.copy()
    for _ in range(MAX_DEPTH - 1):
        expected = np.array([math.sin(value) for value in expected])
    deepest = parse(nested(MAX_DEPTH), ("t",))
    # numpy's sin against libm's: 5 ulp apart per call, and d(log sin x)/d(log x) = x cot x
    # <= 1, so relative errors add along the chain: rtol = 5 n EPS (1.1e-13 at n = 100). The
    # effect (one level more or less) is 1/(2n) = 5e-3 relative.
    chain = (NUMPY_ULP + LIBM_ULP) * MAX_DEPTH * EPS
    assert np.allclose(deepest.evaluate(t=points), expected, rtol=chain, atol=0)
    mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, 1, [0.0, 1.0])
    form = compile_forms({"f": deepest.to_ufl(t=ufl.SpatialCoordinate(mesh)[0])
                          * ufl.dx(metadata={"quadrature_degree": 4})})["f"]
    # FFCx's kernel calls libm's sin, as math.sin does, but another compiler or glibc may
    # round differently: the chain's bound, plus the 3-point quadrature sum (a few EPS).
    assert dolfinx.fem.assemble_scalar(form) == pytest.approx(weights @ expected,
                                                              rel=chain + 8 * EPS)
    for text in (nested(MAX_DEPTH + 1), "-" * 1000 + "t", "t" + "**t" * 3000):
        with pytest.raises(ExpressionError) as info:
            parse(text, ("t",))
        assert "deep" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("text, omega", [
    ("-10*sin(0.2*t)", 0.2), ("sin(3*t)*cos(2*t)", 5.0), ("cos(t)**3 + sin(4*t)", 4.0),
    ("exp(-0.1*t)*sin(t)/2", 1.0), ("t**2 + cosh(3*t)", 0.0), ("sin(t)**8*cos(2*t)**8", 24.0),
])
def test_the_frequency_of_a_force_is_read_from_its_tree(text, omega):
    """The force-resolution guard's figure: by hand (products add, sums take the largest),
    and where the generator is small enough, its eigenvalues' largest imaginary part."""
    from app.inputs.expression_tree import GeneratorTooLarge

    assert parse("sqrt(t)*sin(t)", ("t",)).frequency("t") is None
    expression = parse(text, ("t",))
    # the tree's figure: sums and maxima of the decimal coefficients, no transcendental
    # function; a handful of roundings, well under 1e-14 on any CPU
    assert expression.frequency("t") == pytest.approx(omega, rel=1e-14)
    try:
        S = expression.exponential_polynomial("t")[0]
    except GeneratorTooLarge:  # sin(t)**8*cos(2*t)**8: 65536 rows, only the tree's figure
        return
    # LAPACK's eigenvalues of a generator of at most ~100 rows, norm ~ omega <= 24: backward
    # error ~ n ||S|| EPS = 5e-13 whatever the BLAS; these S are normal (rotations), so the
    # eigenvalues are as well conditioned as that
    assert np.abs(np.linalg.eigvals(S).imag).max() == pytest.approx(omega, abs=1e-12)


def test_an_expression_may_span_lines():
    """Line breaks and tabs are spaces (a scene's multi-line string), nothing else."""
    assert parse("1 +\n  2*t\t- 3\r\n", ("t",)).evaluate(t=2.0) == 2.0


# min, max and the conditional: (text, the same per point in plain Python)
PIECEWISE = [
    ("max(0, 1 - abs(t - 1.5))**3", lambda t: max(0.0, 1.0 - abs(t - 1.5)) ** 3),
    ("min(t, 0.9, 3 - t)", lambda t: min(t, 0.9, 3.0 - t)),
    ("(2 if t < 1 else -t) + 1", lambda t: (2.0 if t < 1 else -t) + 1.0),
    ("t if 0.5 <= t <= 2.5 else 0", lambda t: t if 0.5 <= t <= 2.5 else 0.0),
    ("1 if t < 0.5 or t > 2 and t >= 2.5 else 0",
     lambda t: 1.0 if t < 0.5 or t > 2 and t >= 2.5 else 0.0),
    ("1/t if t > 0 else 5", lambda t: 1.0 / t if t > 0 else 5.0),  # 1/0 not taken
]


@pytest.mark.parametrize("text, expected", PIECEWISE)
def test_min_max_and_conditional_in_numpy(text, expected):
    """numpy's view point by point against Python's own min, max and ternary."""
    t = np.linspace(0.0, 3.0, 25)  # every kink and threshold is one of the points
    values = parse(text, ("t",)).evaluate(t=t)
    # The same IEEE operations in the same order: exact, except the first case's **3, which is
    # numpy's power against libm's pow: 5 ulp. A wrong branch or kink is O(0.1).
    assert np.allclose(values, [expected(s) for s in t], rtol=(NUMPY_ULP + LIBM_ULP) * EPS,
                       atol=0)


@pytest.mark.parametrize("text, expected", [
    ("max(0, 1 - abs(t - 0.5)/0.25)", 0.25),                # a hat: area 1/2 * 0.5 * 1
    ("min(t, 0.3, 1 - t)", 0.21),                           # 0.045 + 0.12 + 0.045
    ("(1 if t < 0.5 else 3)*t", 1.25),                      # 0.125 + 3 * 0.375
    ("t if 0.25 <= t <= 0.75 else 0", 0.25),                # (0.75^2 - 0.25^2) / 2
    ("1 if t < 0.25 or t > 0.75 else 0", 0.5),
    ("1 if 2 < 1 else t", 0.5),                             # a constant condition
])
def test_min_max_and_conditional_compile_in_ufl(text, expected):
    """The UFL view (min_value, max_value, conditional) compiled by FFCx and integrated on
    cells whose boundaries hold every kink: exact by hand."""
    import dolfinx.fem
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.jit import compile_forms

    mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, 40, [0.0, 1.0])
    expression = parse(text, ("t",))
    form = compile_forms({"f": expression.to_ufl(t=ufl.SpatialCoordinate(mesh)[0])
                          * ufl.dx(metadata={"quadrature_degree": 2})})["f"]
    # exact quadrature; 40 cells' contributions summed: 40 roundings of at most 1 -> 9e-15
    assert dolfinx.fem.assemble_scalar(form) == pytest.approx(expected, rel=0, abs=1e-14)
