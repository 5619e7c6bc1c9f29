"""The checks and conversions behind the option kinds of app/inputs/options.py: numbers within
the double range, expressions, named boundary data, and texts without control characters.
"""

import math

from app.common.errors import LARGEST, InputError
from app.inputs.expressions import ExpressionError, parse


def glue_negative_values(argv, options):
    """``--force -3*sin(t)`` as ``--force=-3*sin(t)``: argparse would take -3*... for a flag."""
    takes_value = {o.flag for o in options if o.kind != "flag"} | {"--scene"}
    flags = takes_value | {o.flag for o in options} | {"-h", "--help"}
    glued, i = [], 0
    while i < len(argv):
        word = argv[i]
        following = argv[i + 1] if i + 1 < len(argv) else None
        if word in takes_value and following is not None and following.startswith("-") \
                and following.split("=")[0] not in flags:
            glued.append(f"{word}={following}")
            i += 2
        else:
            glued.append(word)
            i += 1
    return glued


def number_value(key, value):
    """A finite float from a number or a constant expression ("pi/40")."""
    if isinstance(value, bool):
        raise InputError(key, f"must be a number, got {value!r}")
    if isinstance(value, (int, float)):
        number = float(value)
    elif isinstance(value, str):
        if value.strip().lstrip("+-").lower() in ("inf", "infinity", "nan"):
            raise InputError(key, f"must be a finite number, got {value!r}")
        try:
            number = parse(value, ()).constant_value()
        except ExpressionError as err:
            raise InputError(key, f"must be a number: {err}") from None
    else:
        raise InputError(key, f"must be a number, got {value!r}")
    if not math.isfinite(number):
        raise InputError(key, f"must be a finite number, got {value!r}")
    if abs(number) > LARGEST:
        raise InputError(key, f"{number:g} is beyond {LARGEST:g}: its products with the other "
                              "terms of the system would overflow")
    return number


def expression_value(key, value, variables):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = repr(float(value))
    if not isinstance(value, str):
        raise InputError(key, f"must be an expression, got {value!r}")
    try:
        return parse(value, variables)
    except ExpressionError as err:
        raise InputError(key, str(err)) from None


def named_boundary_data(option, value):
    """name -> "free" or an expression, from NAME=VALUE strings (or a table)."""
    key = option.key
    if isinstance(value, dict):
        items = list(value.items())
    elif isinstance(value, list) and all(isinstance(v, str) for v in value):
        items = []
        for text in value:
            name, equals, data = text.partition("=")
            if not equals or not name.strip() or not data.strip():
                raise InputError(key, f"{text!r} is not NAME=free or NAME=EXPR")
            items.append((name.strip(), data.strip()))
    else:
        raise InputError(key, "must be a list of NAME=VALUE strings (or a table)")
    data = {}
    for name, text in items:
        if name in data:
            raise InputError(key, f"{name!r} is given twice")
        data[str(name)] = "free" if text == "free" else \
            expression_value(key, text, option.variables)
    return data


def check_characters(key, value, whitespace):
    """Refuse control characters in a value (a text, or the texts of a list or table): they
    have no place in a number, a name or a file name; ``whitespace`` lets tabs and line
    breaks through (an expression may span lines in a scene)."""
    texts = [value] if isinstance(value, str) else list(value) if isinstance(value, list) \
        else [*value, *value.values()] if isinstance(value, dict) else []
    for text in (t for t in texts if isinstance(t, str)):
        bad = [c for c in text if not c.isprintable() and not (whitespace and c in "\t\n\r")]
        if bad:
            raise InputError(key, f"{text!r} holds the control character {bad[0]!r}")


def check_smallest(option, number):
    """Refuse a length, time or coefficient (a matrix: its largest entry) below
    ``option.smallest`` in magnitude, other than 0; returns the value."""
    scale = max((abs(v) for row in number for v in row), default=0.0) \
        if isinstance(number, list) else abs(number)
    if option.smallest is not None and 0.0 < scale < option.smallest:
        raise InputError(option.key, f"{scale:g} is below {option.smallest:g}: so small a "
                                     "length, time or coefficient makes the discretization's "
                                     "numbers (1/h^2, h^6) leave the double range; use "
                                     "other units")
    return number


def check_range(option, number):
    """``number`` within the option's bounds (``minimum``, ``maximum``, each exclusive or
    not): a fraction above 1, a tolerance of 1 or more, is refused as a length below 0 is."""
    low, high = option.minimum, option.maximum
    if low is not None and (number < low or (option.exclusive_minimum and number == low)):
        relation = ">" if option.exclusive_minimum else ">="
        raise InputError(option.key, f"must be {relation} {low:g}, got {number!r}")
    if high is not None and (number > high or (option.exclusive_maximum and number == high)):
        relation = "<" if option.exclusive_maximum else "<="
        raise InputError(option.key, f"must be {relation} {high:g}, got {number!r}")
    return number
