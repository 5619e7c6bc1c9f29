"""The Python integrator's arguments checked at its door (app/tensor/integrator.py): each
bad argument is an :class:`app.common.errors.InputError` naming it, before any assembly (the
audit of issue 30: a condition on another space, a callable of the wrong shape, a step below
the double range and wrong types had been taken, or failed deep in UFL or PETSc).
"""

import math
from numbers import Integral, Real

import numpy as np
from petsc4py import PETSc

from app.common.errors import LARGEST, InputError
from app.problems.user_forms import not_linear

__all__ = ["STABILIZATIONS", "check_settings", "dirichlet_conditions", "initial_function",
           "positive", "user_form"]

STABILIZATIONS = ("none", "projection")


def positive(name, value, optional=False, smallest=0.0):
    """A finite number > 0, and not below ``smallest`` (None too when ``optional``)."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value) \
            or value <= 0:
        raise InputError(name, f"{name} must be a finite number > 0, got {value!r}")
    if value < smallest:  # app/common/errors.py: below it the arithmetic leaves the doubles
        raise InputError(name, f"{name} = {value!r} is below {smallest:g}: the element "
                               "matrices would leave the double range")
    return float(value)


def user_form(name, given, V, arity, *arguments):
    """A UFL form of the given arity on V: ``given`` a form, or a callable of the arguments
    (trial and test function, or time and test function) returning one."""
    # deferred: loads UFL
    import ufl

    form = given(*arguments) if callable(given) and not isinstance(given, ufl.Form) \
        else given
    kind = "bilinear form m(u, w)" if arity == 2 else "linear form f(t; w)"
    if not isinstance(form, ufl.Form):
        raise InputError(name, f"{name} must be a {kind} (a UFL Form, or a callable "
                               f"returning one), got {type(form).__name__}")
    found = form.arguments()
    if len(found) != arity:
        raise InputError(name, f"{name} must be a {kind}: it has {len(found)} "
                               f"argument(s), not {arity}")
    if any(a.ufl_function_space() != V for a in found):
        raise InputError(name, f"{name}'s arguments are not on the integrator's space V")
    reason = not_linear(form)
    if reason is not None:
        raise InputError(name, f"{name} is not a {kind}: {reason}")
    return form


def initial_function(name, given, V):
    """A Function on V from None (zero), a Function on V (copied) or a callable (its
    interpolation)."""
    # deferred: loads DOLFINx, UFL, MPI
    from dolfinx import fem

    u = fem.Function(V)
    if given is None:
        return u
    if isinstance(given, fem.Function):
        if given.function_space != V:
            raise InputError(name, f"{name} is a Function on another space than V")
        _bounded(name, given.x.array, name)
        u.x.array[:] = given.x.array
    elif callable(given):
        u.interpolate(_shape_checked(name, given, V.dofmap.index_map_bs))
    else:
        raise InputError(name, f"{name} must be a Function on V, a callable for "
                               f"interpolate or None, got {type(given).__name__}")
    return u


def _shape_checked(name, given, components):
    """``given`` for ``interpolate``, its values refused unless finite and of the space's
    shape: (n,) or (1, n) for a scalar, (components, n) for a vector, at n points."""
    def values(x):
        found = np.asarray(given(x), dtype=float)
        n = x.shape[1]
        if found.shape not in ({(n,), (1, n)} if components == 1 else {(components, n)}):
            wanted = f"({n},)" if components == 1 else f"({components}, {n})"
            raise InputError(name, f"{name}(x) must return one value a point of its {n}, "
                                   f"shape {wanted} for this space, not {found.shape}")
        _bounded(name, found, f"{name}(x)")
        return found
    return values


def _bounded(name, values, what):
    """Refuse values that are not finite or beyond LARGEST, the bound of the command line's
    numbers: the products of the system's entries with them would overflow."""
    if not np.all(np.isfinite(values)):
        raise InputError(name, f"{what} has a value that is not finite")
    largest = float(np.abs(values).max(initial=0.0))
    if largest > LARGEST:
        raise InputError(name, f"{what} reaches {largest:.3g}, beyond {LARGEST:g}: the "
                               "products with the system's entries would overflow")


def dirichlet_conditions(V, bcs, first_dof):
    """(global indices of the owned fixed DOFs, their values as a function of t) of a list
    of DirichletBC objects and (DirichletBC, update) pairs; ``update(t)`` sets its
    condition's value to the one at t and is called before the values at t are read. A DOF
    of several conditions takes the last one's value (set_bc's order)."""
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.fem.petsc

    from app.common.compat import (
        condition_on,
        create_petsc_vector,
        dirichlet_dofs,
        is_dirichletbc,
    )

    bcs = () if bcs is None else bcs
    if isinstance(bcs, (str, bytes)) or not hasattr(bcs, "__iter__"):  # one DirichletBC
        raise InputError("bcs", f"bcs must be a list of DirichletBC objects and (DirichletBC, "
                                f"update(t)) pairs, got a {type(bcs).__name__}: bcs=[bc] for one")
    entries = []
    for i, item in enumerate(bcs):
        bc, update = item if isinstance(item, tuple) and len(item) == 2 else (item, None)
        if not is_dirichletbc(bc) or (update is not None and not callable(update)):
            raise InputError("bcs", f"bcs[{i}] must be a DirichletBC or a pair (DirichletBC, "
                                    f"update(t)), got {type(item).__name__}")
        if not condition_on(V, bc):
            raise InputError("bcs", f"bcs[{i}] is a condition on another space than V (or "
                                    "a subspace of V): its DOF numbers are not V's")
        entries.append((bc, update))
    dofs = np.unique(np.concatenate([dirichlet_dofs(bc) for bc, _ in entries] +
                                    [np.zeros(0, np.int32)])).astype(np.int32)
    work = create_petsc_vector(V)
    conditions = [bc for bc, _ in entries]

    def fixed_values(t):
        for _, update in entries:
            if update is not None:
                update(t)
        work.set(0.0)
        dolfinx.fem.petsc.set_bc(work, conditions)
        return work.array_r[dofs].copy()

    return (first_dof + dofs).astype(PETSc.IntType), fixed_values


def check_settings(V, degree, eps, stabilization, solver, load_points, t0, max_condition):
    """The integrator's settings other than the forms, the data and the steps."""
    # deferred: loads MPI
    from app.algebra.solver import SOLVERS

    if not hasattr(V, "dofmap") or not hasattr(V, "mesh"):
        raise InputError("V", f"V must be a DOLFINx function space, got {type(V).__name__}")
    if isinstance(degree, bool) or not isinstance(degree, Integral) or \
            degree not in (1, 2, 3):
        raise InputError("degree", f"degree must be 1, 2 or 3, got {degree!r}")
    positive("eps", eps)
    if stabilization not in STABILIZATIONS:
        raise InputError("stabilization", f"stabilization must be one of "
                                          f"{', '.join(STABILIZATIONS)}, got {stabilization!r}")
    if solver is not None and solver not in SOLVERS:
        raise InputError("solver", f"solver must be one of {', '.join(SOLVERS)}, got "
                                   f"{solver!r}")
    if load_points is not None and (isinstance(load_points, bool) or not isinstance(
            load_points, Integral) or load_points < 1):
        raise InputError("load_points", f"load_points must be a whole number >= 1, got "
                                        f"{load_points!r}")
    if isinstance(t0, bool) or not isinstance(t0, Real) or not math.isfinite(t0):
        raise InputError("t0", f"t0 must be a finite number, got {t0!r}")
    if max_condition is not None:
        positive("max_condition", max_condition)
