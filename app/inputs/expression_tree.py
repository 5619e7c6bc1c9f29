"""The checked tree of an expression (app/inputs/expressions.py) and what is computed from it:
its names, its numpy value, and the exponential polynomial f(s) = c . exp(S s) w0 it is.

The tree is made of tuples: ("num", value), ("var", name), ("neg", a), ("sum", signs,
terms), ("prod", operators, factors), ("pow", base, exponent), ("call", name, argument),
("fn", "min" or "max", arguments), ("if", condition, then, otherwise), and in a condition
("cmp", operators, operands) (a chain ``a < b <= c``) and ("bool", "and" or "or",
operands). Sums and products are flat, so a long series is wide, not deep.

The generator S of a sum is block diagonal, that of a product the Kronecker sum of its
factors'; sin, cos, exp, sinh, cosh of affine functions of s and powers of s are the
leaves. Its size multiplies in products, so it is checked before each block is built.
"""

import math

import numpy as np

# the largest generator (its dimension) that is built: the exact solution of an ODE costs a
# matrix exponential of about that size at every sample time; the shipped scenes and tests
# need at most 18 ("(1 + t)**2*cos(t)")
MAX_GENERATOR = 32


class GeneratorTooLarge(ValueError):
    """An exponential polynomial whose generator is too large to build."""


def children(node):
    kind = node[0]
    if kind in ("num", "var"):
        return ()
    if kind in ("sum", "prod", "fn", "cmp", "bool"):
        return node[2]
    return (node[1],) if kind == "neg" else node[1:] if kind in ("pow", "if") else \
        (node[2],)


def names_in(node):
    if node[0] == "var":
        return {node[1]}
    return set().union(*(names_in(child) for child in children(node)))


_NUMPY = {"+": np.add, "*": np.multiply, "/": np.divide, "min": np.minimum,
          "max": np.maximum, "<": np.less, "<=": np.less_equal, ">": np.greater,
          ">=": np.greater_equal, "and": np.logical_and, "or": np.logical_or}


def numpy_value(node, values):
    """The value with numpy; sums and products from left to right, as Python would."""
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "var":
        return values[node[1]]
    if kind == "neg":
        return -numpy_value(node[1], values)
    if kind in ("sum", "prod"):
        result = None
        for op, child in zip(node[1], node[2]):
            value = numpy_value(child, values)
            if kind == "sum":
                value = value if op > 0 else -value
                result = value if result is None else result + value
            else:
                result = value if result is None else _NUMPY[op](result, value)
        return result
    if kind == "pow":
        return np.power(numpy_value(node[1], values), numpy_value(node[2], values))
    if kind in ("fn", "bool"):  # min, max of any number of arguments; and, or
        parts = [numpy_value(child, values) for child in node[2]]
        result = parts[0]
        for part in parts[1:]:
            result = _NUMPY[node[1]](result, part)
        return result
    if kind == "cmp":  # a chain a < b <= c: every neighbouring pair holds
        parts = [numpy_value(child, values) for child in node[2]]
        result = True
        for op, left, right in zip(node[1], parts[:-1], parts[1:]):
            result = np.logical_and(result, _NUMPY[op](left, right))
        return result
    if kind == "if":  # both branches are computed; the condition picks, point by point
        return np.where(*(numpy_value(child, values) for child in node[1:]))
    return getattr(np, {"abs": "absolute"}.get(node[1], node[1]))(numpy_value(node[2], values))


def _constant_generator(value):
    return np.zeros((1, 1)), np.array([value]), np.ones(1)


def _constant(node):
    """The value of a node without variables (None if it has some, or is not finite)."""
    if names_in(node):
        return None
    with np.errstate(all="ignore"):
        value = float(numpy_value(node, {}))
    return value if np.isfinite(value) else None


def _affine(node, variable):
    """(alpha, beta) with node = alpha*s + beta, or None."""
    kind, value = node[0], _constant(node)
    if value is not None:
        return 0.0, value
    if kind == "var":
        return (1.0, 0.0) if node[1] == variable else None
    if kind == "neg":
        ab = _affine(node[1], variable)
        return None if ab is None else (-ab[0], -ab[1])
    if kind not in ("sum", "prod"):
        return None
    result = (0.0, 0.0) if kind == "sum" else (0.0, 1.0)
    for op, child in zip(node[1], node[2]):
        b = _affine(child, variable)
        if b is None:
            return None
        a = result
        if kind == "sum":
            result = a[0] + op * b[0], a[1] + op * b[1]
        elif op == "*" and (a[0] == 0.0 or b[0] == 0.0):
            result = a[0] * b[1] + b[0] * a[1], a[1] * b[1]
        elif op == "/" and b[0] == 0.0 and b[1] != 0.0:
            result = a[0] / b[1], a[1] / b[1]
        else:
            return None
    return result


def _power(node):
    """The exponent of a power node when it is a whole number from 0 to 8, else None."""
    power = _constant(node[2])
    return int(power) if power is not None and power == int(power) and 0 <= power <= 8 \
        else None


def generator(node, variable):
    """(S, c, w0) with node = c . exp(S s) w0, or None if it is not an exponential polynomial.

    Its size is known from the tree (:func:`shape`) and checked before anything is built:
    GeneratorTooLarge past MAX_GENERATOR rows.
    """
    rows = (shape(node, variable) or (0,))[0]
    if rows > MAX_GENERATOR:
        raise GeneratorTooLarge(f"generator would have {rows} dimensions, more than "
                                f"{MAX_GENERATOR}")
    return None if rows == 0 else _build(node, variable)


def _build(node, variable):
    """The generator (S, c, w0) of a node, or None."""
    value = _constant(node)
    if value is not None or not names_in(node):
        return None if value is None else _constant_generator(value)
    kind = node[0]
    if kind == "var":
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([1.0, 0.0]), np.array([0.0, 1.0])
    if kind == "neg":
        g = _build(node[1], variable)
        return None if g is None else (g[0], -g[1], g[2])
    if kind == "sum":
        parts = [_build(child, variable) for child in node[2]]
        if any(g is None for g in parts):
            return None
        sizes = np.cumsum([0] + [len(g[2]) for g in parts])
        S = np.zeros((sizes[-1], sizes[-1]))
        for start, stop, g in zip(sizes[:-1], sizes[1:], parts):
            S[start:stop, start:stop] = g[0]
        return S, np.concatenate([sign * g[1] for sign, g in zip(node[1], parts)]), \
            np.concatenate([g[2] for g in parts])
    if kind == "prod":
        result = _constant_generator(1.0)
        for op, child in zip(node[1], node[2]):
            if op == "/":
                value = _constant(child)
                if value is None or value == 0.0:
                    return None
                result = (result[0], result[1] / value, result[2])
            else:
                result = _product(result, _build(child, variable))
        return result
    if kind == "pow":
        power, result = _power(node), _constant_generator(1.0)
        base = None if power is None else _build(node[1], variable)
        if base is None:
            return None
        for _ in range(power):
            result = _product(result, base)
        return result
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


def frequency(node, variable):
    """The largest angular frequency of an exponential polynomial (None if it is not one)."""
    return (shape(node, variable) or (None, None))[1]


def shape(node, variable):
    """(rows, frequency) of the generator of an exponential polynomial, from the tree alone
    (None if it is not one). A sum's generator is block diagonal: rows add up, the largest
    frequency is its blocks' largest; a product's is a Kronecker sum: rows multiply,
    frequencies add (the spectra are symmetric about the real axis)."""
    if _constant(node) is not None or node[0] == "var":
        return (1 if node[0] != "var" else 2), 0.0
    kind = node[0]
    if kind == "call" and node[1] in ("sin", "cos", "exp", "sinh", "cosh"):
        ab = _affine(node[2], variable)
        return None if ab is None else (1, 0.0) if node[1] == "exp" else \
            (2, abs(ab[0]) if node[1] in ("sin", "cos") else 0.0)
    if kind == "pow":
        power = _power(node)
        base = None if power is None else shape(node[1], variable)
        return None if base is None else (base[0] ** power, power * base[1])
    if kind == "prod" and any(op == "/" and _constant(child) in (None, 0.0)
                              for op, child in zip(node[1], node[2])):
        return None
    if kind in ("neg", "sum", "prod"):
        parts = [shape(child, variable) for child in children(node)]
        if any(part is None for part in parts):
            return None
        rows, frequencies = zip(*parts)
        if kind == "prod":
            return math.prod(rows), sum(frequencies)
        return sum(rows), max(frequencies)
    return None
