"""Safe math expressions given on the command line or in a scene, e.g. ``-10*sin(0.2*t)``.

The text is parsed with Python's ``ast`` module and the tree is checked against a whitelist:
numbers, the variables the caller allows, ``pi`` and ``e``, the functions in ``FUNCTIONS``,
``min(a, b, ...)`` and ``max(a, b, ...)``, ``+ - * / **``, parentheses, and the conditional
``A if COND else B``, COND made of comparisons ``< <= > >=`` (chains ``0 < x < 1`` too),
``and``, ``or`` (UFL's ``conditional``; numpy's ``where``). Nothing is ever evaluated by
Python itself: the checked tree is walked to give numpy values, a UFL expression, or (for
exact solutions) the linear generator of an exponential polynomial (app/inputs/expression_tree.py).

This module imports neither DOLFINx nor UFL at import time, so that scenes can be validated
before the heavy imports.
"""

import ast
import difflib
import math
import operator
import sys

import numpy as np

from app.inputs.expression_tree import frequency, generator, names_in, numpy_value

FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "abs", "sinh", "cosh", "tanh")
EXTREMA = ("min", "max")  # of two or more arguments
_COMPARE = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">="}
CONSTANTS = {"pi": math.pi, "e": math.e}
_SUM, _PRODUCT = (ast.Add, ast.Sub), (ast.Mult, ast.Div)
_OPERATOR = {ast.Add: 1.0, ast.Sub: -1.0, ast.Mult: "*", ast.Div: "/"}
# Sums and products of any length are chains, not nesting: they become one flat node each
# (a 2000-term Fourier series is one "sum" of 2000 products; UFL gets it as a balanced tree).
# What nests (parentheses, calls, powers, signs) is limited to MAX_DEPTH levels: measured,
# the numpy evaluator, UFL and FFCx take 600 levels and fail by 800 (Python's recursion
# limit of 1000 frames), and Python's parser takes at most 200 parentheses.
MAX_DEPTH = 100
MAX_LENGTH = 100_000  # characters: a 2000-term Fourier series is about 60 000


class ExpressionError(ValueError):
    """An expression that does not parse or uses something outside the whitelist."""


def parse(text, variables):
    """Parse ``text`` into an :class:`Expression` in the given variable names."""
    if not isinstance(text, str):
        text = repr(text) if isinstance(text, (int, float)) else text
    if not isinstance(text, str) or not text.strip():
        raise ExpressionError("empty expression")
    text = text.translate({ord(c): " " for c in "\t\n\r"})  # a scene's long one, over lines
    if "^" in text:
        raise ExpressionError(f"'^' in {_short(text)}: write powers as '**'")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"{_short(text)} has {len(text)} characters, more than "
                              f"{MAX_LENGTH}")
    limit = sys.getrecursionlimit()
    try:
        # Python builds the tree of a long chain a + b + ... recursively: room for one
        # frame per operator (the text is at most MAX_LENGTH characters)
        sys.setrecursionlimit(max(limit, len(text) // 2 + 1000))
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError as err:
        raise ExpressionError(f"{_short(text)} does not parse ({err.msg})") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"{_short(text)} is nested too deeply") from None
    finally:
        sys.setrecursionlimit(limit)
    depth = _depth(tree)
    if depth > MAX_DEPTH:
        raise ExpressionError(f"{_short(text)} nests more than {MAX_DEPTH} levels deep "
                              "(parentheses, calls, powers, signs): write it flatter")
    return Expression(text.strip(), tuple(variables), _check(tree, text, tuple(variables)))


def _short(text):
    """The text for a message: repr (one line, control characters escaped), cut at 60."""
    return repr(text) if len(text) <= 60 else repr(text[:57]) + "..."


def _chain(node, group):
    """[(operator, operand), ...] of a chain ``a op b op c`` of one precedence ``group``
    (Python nests it to the left), the first operator None; found without recursion."""
    items = []
    while isinstance(node, ast.BinOp) and isinstance(node.op, group):
        items.append((type(node.op), node.right))
        node = node.left
    items.append((None, node))
    return items[::-1]


def _operands(node):
    """The operands one level below an ast node (a whole chain of + - or * / is one level)."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, _SUM + _PRODUCT):
        return [operand for _, operand in _chain(node, _SUM if isinstance(node.op, _SUM)
                                                 else _PRODUCT)]
    return [child for child in ast.iter_child_nodes(node) if isinstance(child, ast.expr)]


def _depth(tree):
    """Levels of nesting of an ast expression (stops counting past MAX_DEPTH)."""
    deepest, stack = 0, [(tree, 1)]
    while stack and deepest <= MAX_DEPTH:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in _operands(node))
    return deepest


def _check(node, text, variables):
    """Turn an ast node into a small tuple tree, refusing anything not whitelisted."""
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        try:
            value = float(node.value)
        except OverflowError:
            value = math.inf
        if not math.isfinite(value):
            raise ExpressionError(f"a number in {_short(text)} is too large for double "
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
    if isinstance(node, ast.BinOp) and isinstance(node.op, _SUM + _PRODUCT):
        group = _SUM if isinstance(node.op, _SUM) else _PRODUCT
        items = _chain(node, group)
        first = 1.0 if group == _SUM else "*"
        return ("sum" if group == _SUM else "prod",
                tuple(first if op is None else _OPERATOR[op] for op, _ in items),
                tuple(_check(operand, text, variables) for _, operand in items))
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        return ("pow", _check(node.left, text, variables), _check(node.right, text, variables))
    if isinstance(node, ast.IfExp):
        return ("if", _condition(node.test, text, variables),
                _check(node.body, text, variables), _check(node.orelse, text, variables))
    if isinstance(node, (ast.Compare, ast.BoolOp)):
        raise ExpressionError(f"{ast.unparse(node)!r} in {_short(text)} is a condition: "
                              "it may only be the COND of 'A if COND else B'")
    if isinstance(node, ast.Call):
        name = node.func.id if isinstance(node.func, ast.Name) else None
        if name in EXTREMA and len(node.args) >= 2 and not node.keywords:
            return ("fn", name, tuple(_check(arg, text, variables) for arg in node.args))
        if name in EXTREMA:
            raise ExpressionError(f"{name}() takes two or more arguments in {_short(text)}")
        if name not in FUNCTIONS:
            raise ExpressionError(_unknown("function", name or ast.unparse(node.func), text,
                                           FUNCTIONS + EXTREMA))
        if len(node.args) != 1 or node.keywords:
            raise ExpressionError(f"{name}() takes exactly one argument in {_short(text)}")
        return ("call", name, _check(node.args[0], text, variables))
    raise ExpressionError(f"{ast.unparse(node)!r} is not allowed in {_short(text)} "
                          "(numbers, variables, + - * / **, math functions, min, max and "
                          "'A if COND else B' only)")


def _condition(node, text, variables):
    """The tree of a conditional's COND: comparisons (chains too) joined by and, or."""
    if isinstance(node, ast.BoolOp):
        return ("bool", "and" if isinstance(node.op, ast.And) else "or",
                tuple(_condition(value, text, variables) for value in node.values))
    if isinstance(node, ast.Compare) and all(type(op) in _COMPARE for op in node.ops):
        return ("cmp", tuple(_COMPARE[type(op)] for op in node.ops),
                tuple(_check(operand, text, variables)
                      for operand in [node.left, *node.comparators]))
    raise ExpressionError(f"the condition {ast.unparse(node)!r} in {_short(text)} is not a "
                          "comparison: write it with < <= > >= (and, or between them)")


def _unknown(kind, name, text, allowed):
    close = difflib.get_close_matches(name, allowed, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"unknown {kind} {name!r} in {_short(text)} (allowed: {', '.join(allowed)}){hint}"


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
        if names_in(self._node):
            return None
        with np.errstate(all="ignore"):
            return float(numpy_value(self._node, {}))

    def is_zero(self):
        """True for an expression that is identically the number zero."""
        return self.constant_value() == 0.0

    def evaluate(self, **values):
        """Evaluate with numpy; the result has the broadcast shape of the given arrays."""
        missing = set(names_in(self._node)) - set(values)
        if missing:
            raise ExpressionError(f"{self.text!r} needs values for {sorted(missing)}")
        arrays = {k: np.asarray(v, dtype=float) for k, v in values.items()}
        shape = np.broadcast_shapes(*(a.shape for a in arrays.values())) if arrays else ()
        with np.errstate(all="ignore"):
            result = numpy_value(self._node, arrays)
        return np.broadcast_to(np.asarray(result, dtype=float), shape).copy()

    def to_ufl(self, **symbols):
        """Build the UFL expression, with each variable replaced by a UFL symbol."""
        return _ufl(self._node, symbols)

    def exponential_polynomial(self, variable):
        """Write f(s) = c . exp(S s) w0 exactly, or return None if f is not of that kind.

        Exponential polynomials are sums and products of constants, powers of s, and
        sin, cos, exp, sinh, cosh of affine functions of s. They are exactly the forces for
        which a linear ODE with constant coefficients has a closed-form solution, found by
        appending the generator S to the first-order system. Raises
        :class:`GeneratorTooLarge` (before building it) when S would have more than
        app.inputs.expression_tree.MAX_GENERATOR rows (``sin(t)**8*cos(t)**8``: 65536).
        """
        if set(names_in(self._node)) - {variable}:
            return None
        return generator(self._node, variable)

    def frequency(self, variable):
        """The largest angular frequency of an exponential polynomial in ``variable`` (the
        largest imaginary part of its generator's eigenvalues, found without building it),
        or None if it is not one."""
        if set(names_in(self._node)) - {variable}:
            return None
        return frequency(self._node, variable)


def _balanced(combine, items):
    """combine(...) of many items as a balanced binary tree (depth log2 of the count)."""
    while len(items) > 1:
        items = [combine(items[i], items[i + 1]) if i + 1 < len(items) else items[i]
                 for i in range(0, len(items), 2)]
    return items[0]


def _ufl(node, symbols):
    # deferred: loads UFL
    import ufl

    if not names_in(node):
        with np.errstate(all="ignore"):
            return float(numpy_value(node, {}))
    kind = node[0]
    if kind == "var":
        return symbols[node[1]]
    if kind == "neg":
        return -_ufl(node[1], symbols)
    if kind == "sum":
        return _balanced(operator.add, [_ufl(child, symbols) if sign > 0 else
                                        -_ufl(child, symbols)
                                        for sign, child in zip(node[1], node[2])])
    if kind == "prod":
        factors = {op: [_ufl(child, symbols) for o, child in zip(node[1], node[2]) if o == op]
                   for op in "*/"}
        numerator = _balanced(operator.mul, factors["*"])
        return numerator / _balanced(operator.mul, factors["/"]) if factors["/"] else \
            numerator
    if kind == "pow":
        return _ufl(node[1], symbols) ** _ufl(node[2], symbols)
    if kind == "fn":
        return _balanced(getattr(ufl, f"{node[1]}_value"),
                         [_ufl(child, symbols) for child in node[2]])
    if kind == "if":
        condition = _ufl_condition(node[1], symbols)
        if isinstance(condition, bool):  # a condition without variables picks a branch
            return _ufl(node[2] if condition else node[3], symbols)
        return ufl.conditional(condition, _ufl(node[2], symbols), _ufl(node[3], symbols))
    return _UFL_FUNCTIONS[node[1]](ufl)(_ufl(node[2], symbols))


def _ufl_condition(node, symbols):
    """A condition as UFL (lt, le, gt, ge joined by And, Or), or a Python bool where it
    holds or fails without variables (UFL's conditions take no constants)."""
    # deferred: loads UFL
    import ufl

    if not names_in(node):
        with np.errstate(all="ignore"):
            return bool(numpy_value(node, {}))
    if node[0] == "cmp":
        operands = [_ufl(child, symbols) for child in node[2]]
        compare = {"<": ufl.lt, "<=": ufl.le, ">": ufl.gt, ">=": ufl.ge}
        parts = [compare[op](left, right) for op, left, right
                 in zip(node[1], operands[:-1], operands[1:])]
        conjunction = True
    else:
        parts = [_ufl_condition(child, symbols) for child in node[2]]
        conjunction = node[1] == "and"
    if any(part is (not conjunction) for part in parts):  # False in an and, True in an or
        return not conjunction
    parts = [part for part in parts if not isinstance(part, bool)]
    return _balanced(ufl.And if conjunction else ufl.Or, parts)


# the UFL function of each whitelisted name (ufl.log is UFL's logging module, not the
# logarithm; UFL 2022.2 has no ufl.abs, but abs() of an expression is UFL's Abs)
_UFL_FUNCTIONS = {"sin": lambda u: u.sin, "cos": lambda u: u.cos, "tan": lambda u: u.tan,
                  "exp": lambda u: u.exp, "log": lambda u: u.ln, "sqrt": lambda u: u.sqrt,
                  "abs": lambda u: abs, "sinh": lambda u: u.sinh, "cosh": lambda u: u.cosh,
                  "tanh": lambda u: u.tanh}
assert set(_UFL_FUNCTIONS) == set(FUNCTIONS)
