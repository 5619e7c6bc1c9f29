"""A script's own space-time forms (``app.wave.main(forms=...)``): checked and in global time.

- :func:`check_forms`: the dict a script's forms function returns has the five keys of
  forms/wave.py (an unknown key is named with the close one), each form of its arity;
- :func:`global_time`: the mesh's time coordinate ``SpatialCoordinate(mesh)[time]`` is the
  run's time t in every form, also on a slab mesh that stands for later slabs (t = mesh
  time + tau; ``problem.t`` is that already).

Their own stability guard is app/checks/form_frequency.py.

Each refusal is one line (:class:`app.common.errors.InputError`, exit code 2).
"""

import difflib
import functools
import traceback

from app.common.errors import InputError

__all__ = ["FORM_KEYS", "check_forms", "global_time", "not_linear", "refuse_forms"]

FORM_KEYS = {"a": 2, "a_final": 2, "a_penalty": 2, "L": 1, "L_penalty": 1}  # key: arity
MAY_BE_NONE = ("L", "L_penalty")  # no source; v0 = 0
KEYS_TEXT = "a, a_final, a_penalty, L, L_penalty"


def refuse_forms(message: str):
    """A refusal of the script's forms (no option to name: the message says what)."""
    raise InputError("", f"the script's forms: {message}")


def check_forms(forms) -> dict:
    """Refuse a forms dict with unknown or missing keys or a form of the wrong arity;
    returns it."""
    if not isinstance(forms, dict):
        refuse_forms(f"the forms function returned a {type(forms).__name__}, not a dict with "
                f"the keys {KEYS_TEXT}")
    for key in forms:
        if key not in FORM_KEYS:
            lower = {k.lower(): k for k in FORM_KEYS}
            close = [lower[str(key).lower()]] if str(key).lower() in lower else \
                difflib.get_close_matches(str(key), FORM_KEYS, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            refuse_forms(f"unknown key {key!r}{hint}; the keys are {KEYS_TEXT}")
    for key, arity in FORM_KEYS.items():
        if key not in forms:
            refuse_forms(f"no {key!r}: the dict needs all of {KEYS_TEXT} (L and L_penalty may be "
                    "None: no source, v0 = 0)")
        if forms[key] is None and key in MAY_BE_NONE:
            continue
        _check_arity(key, forms[key], arity)
    return forms


def _check_arity(key: str, form, arity: int) -> None:
    """Refuse what is not a UFL form linear in each of its ``arity`` arguments (v; v and
    u), with the reason UFL gives."""
    # deferred: loads UFL
    import ufl

    kind = "bilinear form a(u, v)" if arity == 2 else "linear form L(v)"
    if not isinstance(form, ufl.Form):
        refuse_forms(f"{key!r} is a {type(form).__name__}, not a UFL form: it must be a {kind} "
                "(an integrand times ufl.dx or ds)")
    numbers = sorted(argument.number() for argument in form.arguments())
    if numbers != list(range(arity)):
        names = "the test function v and the trial function u" if arity == 2 else \
            "the test function v alone"
        refuse_forms(f"{key!r} has {len(numbers)} argument(s): a {kind} has {names}")
    reason = not_linear(form)
    if reason is not None:
        refuse_forms(f"{key!r} is not a {kind}: {reason}")


def not_linear(form) -> str | None:
    """Why UFL's own checks, the first FFCx runs, refuse ``form`` (None: it is linear in
    each of its arguments). UFL 2022 fails while it words the error of a product of two
    arguments (u * u * v: "Cannot take length of non-vector expression"); that is said as
    what it is."""
    # deferred: loads UFL
    from ufl.algorithms import compute_form_data
    from ufl.algorithms.check_arities import ArityMismatch  # a BaseException in UFL 2024

    try:
        compute_form_data(form)
    except (Exception, ArityMismatch) as err:  # noqa: BLE001 (UFL's have no common type)
        frames = traceback.extract_tb(err.__traceback__)
        if not isinstance(err, ArityMismatch) and any(
                frame.filename.endswith("check_arities.py") for frame in frames):
            return "it multiplies its arguments together (a form is linear in each)"
        return str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return None


def global_time(problem, forms: dict) -> dict:
    """The forms with each use of the mesh's time coordinate read as the run's time
    (x[time] + tau; ``problem.t`` is kept as it is, it is that already)."""
    # deferred: loads UFL
    from ufl.algorithms.map_integrands import map_integrand_dags

    mapper = _global_time_class()(problem)
    return {key: None if form is None else map_integrand_dags(mapper, form)
            for key, form in forms.items()}


@functools.cache
def _global_time_class():
    """The UFL MultiFunction of :func:`global_time` (made when UFL is first needed)."""
    # deferred: loads UFL
    import ufl
    from ufl.classes import FixedIndex, SpatialCoordinate
    from ufl.corealg.multifunction import MultiFunction

    class GlobalTime(MultiFunction):
        def __init__(self, problem):
            super().__init__()
            self.time, self.tau, self.t = problem.dimension, problem.tau, problem.t
            x = ufl.SpatialCoordinate(problem.mesh)
            self.x = x + problem.tau * ufl.unit_vector(self.time, x.ufl_shape[0])

        expr = MultiFunction.reuse_if_untouched

        def spatial_coordinate(self, o):
            return self.x  # the whole vector (a component of it: indexed below)

        def indexed(self, o, operand, indices):
            if isinstance(o.ufl_operands[0], SpatialCoordinate) and \
                    all(isinstance(i, FixedIndex) for i in indices):
                return o + self.tau if int(indices[0]) == self.time else o
            return self.reuse_if_untouched(o, operand, indices)

        def sum(self, o, *operands):
            return o if o == self.t else self.reuse_if_untouched(o, *operands)

    return GlobalTime
