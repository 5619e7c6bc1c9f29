"""Safe math expressions given on the command line or in a scene, e.g. ``-10*sin(0.2*t)``.

The text is parsed with Python's ``ast`` module and the tree is checked against a whitelist:
numbers, the variables the caller allows, ``pi`` and ``e``, the functions in ``FUNCTIONS``,
``+ - * / **`` and parentheses. Nothing is ever evaluated by Python itself: the checked tree
is walked to give numpy values, a UFL expression, or (for exact solutions) the linear
generator of an exponential polynomial.

This module imports neither DOLFINx nor UFL at import time, so that scenes can be validated
before the heavy imports.
"""

import ast
import difflib
import math

import numpy as np

FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "abs", "sinh", "cosh", "tanh")
CONSTANTS = {"pi": math.pi, "e": math.e}
_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}


class ExpressionError(ValueError):
    """An expression that does not parse or uses something outside the whitelist."""


def parse(text, variables):
    """Parse ``text`` into an :class:`Expression` in the given variable names."""
    if not isinstance(text, str):
        text = repr(text) if isinstance(text, (int, float)) else text
    if not isinstance(text, str) or not text.strip():
        raise ExpressionError("empty expression")
    if "^" in text:
        raise ExpressionError(f"'^' in {text!r}: write powers as '**'")
    try:
        tree = ast.parse(text.strip(), mode="eval").body
        node = _check(tree, text, tuple(variables))
    except SyntaxError as err:
        raise ExpressionError(f"{text!r} does not parse ({err.msg})") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"{text[:40]!r}... is nested too deeply") from None
    return Expression(text.strip(), tuple(variables), node)


def _check(node, text, variables):
    """Turn an ast node into a small tuple tree, refusing anything not whitelisted."""
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        try:
            value = float(node.value)
        except OverflowError:
            value = math.inf
        if not math.isfinite(value):
            raise ExpressionError(f"a number in {text[:40]!r}... is too large for double "
                                  "precision")
        return ("num", value)
    if isinstance(node, ast.Name):
        if node.id in variables:
            return ("var", node.id)
        if node.id in CONSTANTS:
            return ("num", CONSTANTS[node.id])
        allowed = list(variables) + list(CONSTANTS)
        raise ExpressionError(_unknown("name", node.id, text, allowed))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        operand = _check(node.operand, text, variables)
        return ("neg", operand) if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left = _check(node.left, text, variables)
        right = _check(node.right, text, variables)
        return ("bin", _BINARY[type(node.op)], left, right)
    if isinstance(node, ast.Call):
        name = node.func.id if isinstance(node.func, ast.Name) else None
        if name not in FUNCTIONS:
            raise ExpressionError(_unknown("function", name or ast.unparse(node.func), text,
                                           FUNCTIONS))
        if len(node.args) != 1 or node.keywords:
            raise ExpressionError(f"{name}() takes exactly one argument in {text!r}")
        return ("call", name, _check(node.args[0], text, variables))
    raise ExpressionError(f"{ast.unparse(node)!r} is not allowed in {text!r} "
                          "(numbers, variables, + - * / **, and math functions only)")


def _unknown(kind, name, text, allowed):
    close = difflib.get_close_matches(name, allowed, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"unknown {kind} {name!r} in {text!r} (allowed: {', '.join(allowed)}){hint}"


class Expression:
    """A checked expression tree with numpy, UFL and exponential-polynomial views."""

    def __init__(self, text, variables, node):
        self.text = text
        self.variables = variables
        self._node = node

    def __repr__(self):
        return f"Expression({self.text!r})"

    def constant_value(self):
        """The value if the expression uses no variable, else None."""
        if _names(self._node):
            return None
        with np.errstate(all="ignore"):
            return float(_numpy(self._node, {}))

    def is_zero(self):
        """True for an expression that is identically the number zero."""
        return self.constant_value() == 0.0

    def evaluate(self, **values):
        """Evaluate with numpy; the result has the broadcast shape of the given arrays."""
        missing = set(_names(self._node)) - set(values)
        if missing:
            raise ExpressionError(f"{self.text!r} needs values for {sorted(missing)}")
        arrays = {k: np.asarray(v, dtype=float) for k, v in values.items()}
        shape = np.broadcast_shapes(*(a.shape for a in arrays.values())) if arrays else ()
        with np.errstate(all="ignore"):
            result = _numpy(self._node, arrays)
        return np.broadcast_to(np.asarray(result, dtype=float), shape).copy()

    def to_ufl(self, **symbols):
        """Build the UFL expression, with each variable replaced by a UFL symbol."""
        return _ufl(self._node, symbols)

    def exponential_polynomial(self, variable):
        """Write f(s) = c . exp(S s) w0 exactly, or return None if f is not of that kind.

        Exponential polynomials are sums and products of constants, powers of s, and
        sin, cos, exp, sinh, cosh of affine functions of s. They are exactly the forces for
        which a linear ODE with constant coefficients has a closed-form solution, found by
        appending the generator S to the first-order system.
        """
        if set(_names(self._node)) - {variable}:
            return None
        return _generator(self._node, variable)


def _names(node):
    kind = node[0]
    if kind == "var":
        return {node[1]}
    if kind == "num":
        return set()
    return set().union(*(_names(child) for child in node[1:] if isinstance(child, tuple)))


def _numpy(node, values):
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "var":
        return values[node[1]]
    if kind == "neg":
        return -_numpy(node[1], values)
    if kind == "bin":
        a, b = _numpy(node[2], values), _numpy(node[3], values)
        return {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide,
                "**": np.power}[node[1]](a, b)
    return getattr(np, {"abs": "absolute"}.get(node[1], node[1]))(_numpy(node[2], values))


def _ufl(node, symbols):
    import operator

    import ufl

    if not _names(node):
        with np.errstate(all="ignore"):
            return float(_numpy(node, {}))
    kind = node[0]
    if kind == "var":
        return symbols[node[1]]
    if kind == "neg":
        return -_ufl(node[1], symbols)
    if kind == "bin":
        op = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv,
              "**": operator.pow}[node[1]]
        return op(_ufl(node[2], symbols), _ufl(node[3], symbols))
    return _UFL_FUNCTIONS[node[1]](ufl)(_ufl(node[2], symbols))


# the UFL function of each whitelisted name (ufl.log is UFL's logging module, not the
# logarithm; UFL 2022.2 has no ufl.abs, but abs() of an expression is UFL's Abs)
_UFL_FUNCTIONS = {"sin": lambda u: u.sin, "cos": lambda u: u.cos, "tan": lambda u: u.tan,
                  "exp": lambda u: u.exp, "log": lambda u: u.ln, "sqrt": lambda u: u.sqrt,
                  "abs": lambda u: abs, "sinh": lambda u: u.sinh, "cosh": lambda u: u.cosh,
                  "tanh": lambda u: u.tanh}
assert set(_UFL_FUNCTIONS) == set(FUNCTIONS)


# -- exponential polynomials: f(s) = c . exp(S s) w0 -------------------------------------------

def _constant_generator(value):
    return np.zeros((1, 1)), np.array([value]), np.ones(1)


def _affine(node, variable):
    """(alpha, beta) with node = alpha*s + beta, or None."""
    kind = node[0]
    if kind == "num":
        return 0.0, node[1]
    if kind == "var":
        return (1.0, 0.0) if node[1] == variable else None
    if kind == "neg":
        ab = _affine(node[1], variable)
        return None if ab is None else (-ab[0], -ab[1])
    if kind == "bin" and node[1] in "+-":
        a, b = _affine(node[2], variable), _affine(node[3], variable)
        if a is None or b is None:
            return None
        sign = 1.0 if node[1] == "+" else -1.0
        return a[0] + sign * b[0], a[1] + sign * b[1]
    if kind == "bin" and node[1] in ("*", "/"):
        a, b = _affine(node[2], variable), _affine(node[3], variable)
        if a is None or b is None:
            return None
        if node[1] == "*" and (a[0] == 0.0 or b[0] == 0.0):
            return a[0] * b[1] + b[0] * a[1], a[1] * b[1]
        if node[1] == "/" and b[0] == 0.0 and b[1] != 0.0:
            return a[0] / b[1], a[1] / b[1]
        return None
    if not _names(node):
        return 0.0, float(_numpy(node, {}))
    return None


def _generator(node, variable):
    if not _names(node):
        with np.errstate(all="ignore"):
            value = float(_numpy(node, {}))
        return _constant_generator(value) if np.isfinite(value) else None
    kind = node[0]
    if kind == "var":
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([1.0, 0.0]), np.array([0.0, 1.0])
    if kind == "neg":
        g = _generator(node[1], variable)
        return None if g is None else (g[0], -g[1], g[2])
    if kind == "bin":
        op, left, right = node[1], node[2], node[3]
        if op in "+-":
            a, b = _generator(left, variable), _generator(right, variable)
            if a is None or b is None:
                return None
            sign = 1.0 if op == "+" else -1.0
            n, m = len(a[2]), len(b[2])
            S = np.zeros((n + m, n + m))
            S[:n, :n], S[n:, n:] = a[0], b[0]
            return S, np.concatenate([a[1], sign * b[1]]), np.concatenate([a[2], b[2]])
        if op == "*":
            return _product(_generator(left, variable), _generator(right, variable))
        if op == "/" and not _names(right):
            a = _generator(left, variable)
            value = float(_numpy(right, {}))
            return None if a is None or value == 0.0 else (a[0], a[1] / value, a[2])
        if op == "**" and not _names(right):
            power = float(_numpy(right, {}))
            if power != int(power) or not 0 <= power <= 8:
                return None
            base, result = _generator(left, variable), _constant_generator(1.0)
            for _ in range(int(power)):
                result = _product(result, base)
            return result
        return None
    if kind == "call" and node[1] in ("sin", "cos", "exp", "sinh", "cosh"):
        ab = _affine(node[2], variable)
        if ab is None:
            return None
        alpha, beta = ab
        if node[1] in ("sin", "cos"):
            S = np.array([[0.0, -alpha], [alpha, 0.0]])
            w0 = np.array([math.cos(beta), math.sin(beta)])
            return S, np.array([1.0, 0.0] if node[1] == "cos" else [0.0, 1.0]), w0
        if node[1] == "exp":
            return np.array([[alpha]]), np.array([1.0]), np.array([math.exp(beta)])
        S = np.diag([alpha, -alpha])
        w0 = np.array([math.exp(beta), math.exp(-beta)])
        return S, np.array([0.5, -0.5 if node[1] == "sinh" else 0.5]), w0
    return None


def _product(a, b):
    """Generator of the product of two exponential polynomials (Kronecker sum)."""
    if a is None or b is None:
        return None
    ia, ib = np.eye(len(a[2])), np.eye(len(b[2]))
    return np.kron(a[0], ib) + np.kron(ia, b[0]), np.kron(a[1], b[1]), np.kron(a[2], b[2])
