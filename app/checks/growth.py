"""The check of every run's answer for growth (app.wave, app.oscillator): a run that blew up
ends with exit 1.

The stability guard (app/checks/stability.py) refuses a time axis that would blow up, but only for
the frequency bound it knows; ``--allow-unstable``, a script's own ``w_max`` that is too low,
or a guard that missed turn into answers that are wrong by orders of magnitude. The
answer's size is measured against the data's scale::

    S = max |u0| + T max |v0| + T^2 max |f| + max |side data| + max |u(T)| (exact, if given)

(each taken at the run's spatial nodes and at sample times): a bounded solution of
``u_tt = a^2 lap(u) + f`` with these data stays within a few S (the T^2 term covers a
resonant force, the side data a forced motion). A final displacement or velocity that is
not finite, or a displacement beyond ``GROWTH`` S, ends the run with
:class:`app.common.errors.SolveError` (one line, exit code 1), on every path: space-time, slabs,
tensor and the baselines.

The Python integrator (app/tensor/integrator.py), whose data are Functions and forms, not
expressions, measures the same scale from what its run meets (:class:`GrowthWatch`).

The ODE program (``M u'' + C u' + K u = f``) is checked by the same function, against the
same scale of its data (:func:`ode_data_scale`: the acceleration M^-1 f for f, no side
data, and no exact solution's term: the program computes the exact solution itself, so a
system that grows by its own coefficients is refused too), with the likely cause read off
the system (:func:`ode_growth_cause`: a negative stiffness, a negative damping, time
elements past the stability limit).
"""

from types import SimpleNamespace

import numpy as np

from app.checks.guards import side_points, spatial_samples
from app.checks.stability import _pencil_eigenvalues, critical_omega
from app.common.errors import SolveError
from app.problems.results import exact_at
from app.problems.spatial_mesh import boundary_data

__all__ = ["GROWTH", "WAVE_CAUSE", "GrowthWatch", "check_growth", "data_scale",
           "ode_data_scale", "ode_growth_cause"]

GROWTH = 100.0   # a displacement beyond this many times the data's scale has blown up
SAMPLE_TIMES = 17  # times at which the force and the side data are sampled


def _largest(expression, points: dict, t=None) -> float:
    """max |expression| over the tensor grid (or the cloud) of ``points``, at times t."""
    cloud = points.get("cloud")
    if cloud is not None:
        grid = {name: np.asarray(p, dtype=float) for name, p in cloud.items()}
    else:
        lines = [np.asarray(p, dtype=float) for p in points.values()]
        grid = dict(zip(points, (g.ravel() for g in np.meshgrid(*lines, indexing="ij"))))
    largest = 0.0
    for time in ([None] if t is None else t):
        arguments = dict(grid) if time is None else dict(grid, t=time)
        with np.errstate(all="ignore"):
            values = np.abs(np.asarray(expression.evaluate(**arguments), dtype=float))
        largest = max(largest, float(np.nanmax(values, initial=0.0)))
    return largest


def data_scale(values: dict, t_nodes) -> float:
    """The data's scale S of a wave run (above) from its options, less the exact solution's
    term (the caller's: the exact solution of the run's problem)."""
    at_nodes = spatial_samples(values)[0]
    t0, t_end = float(t_nodes[0]), float(t_nodes[-1])
    duration = t_end - t0
    times = np.linspace(t0, t_end, SAMPLE_TIMES)
    scale = _largest(values["u0"], at_nodes) + duration * _largest(values["v0"], at_nodes)
    if not values["force"].is_zero():
        scale += duration**2 * _largest(values["force"], at_nodes, times)
    data = boundary_data(values)
    for side, points in side_points(values).items():
        if data.get(side, "free") != "free":
            points = {"cloud": points} if values.get("mesh") is not None else points
            scale += _largest(data[side], points, times)
    return scale


WAVE_CAUSE = "the time elements are too long for the problem's frequencies: follow the " \
    "guard without --allow-unstable, give a w_max that bounds the script's operator, or use " \
    "--stabilization projection"


def check_growth(values: dict, t_nodes, result, comm, scale=None, cause=WAVE_CAUSE) -> None:
    """Refuse the answer of a run that blew up (collective; the final state is on rank 0):
    SolveError with its size against the data's scale and ``cause``, what likely made it
    grow. ``scale`` is the data's scale S of a program that measures its own (the ODE
    program: :func:`ode_data_scale`); None: the wave run's, :func:`data_scale` and the
    exact solution's term. ``result`` has ``u_final`` and ``v_final`` (and for the wave
    ``exact`` and ``x_levels``)."""
    wave = scale is None
    verdict = None
    if wave:
        scale = data_scale(values, t_nodes)  # collective on a mesh file
    if comm.rank == 0:
        u, v = np.asarray(result.u_final, dtype=float), np.asarray(result.v_final, dtype=float)
        if wave and result.exact is not None and result.x_levels is not None:
            scale += float(np.abs(exact_at(result.exact, result.x_levels, t_nodes[-1])).max())
        size = float(np.abs(u).max(initial=0.0)) if np.isfinite(u).all() else np.inf
        if not np.isfinite(v).all() or (scale > 0 and size > GROWTH * scale):
            verdict = (size, scale)  # zero data: only what is not finite is judged
    verdict = comm.bcast(verdict, root=0)
    if verdict is not None:
        size, scale = verdict
        times = "" if scale == 0 else f", {size / scale:.3g} times the data's scale " \
            f"{scale:.3g} (more than {GROWTH:g})"
        raise SolveError(f"the answer blew up: max |u(T)| = {size:.3g}{times}; {cause}")


def ode_data_scale(problem, t_nodes) -> float:
    """The data's scale S of an ODE run ``M u'' + C u' + K u = f``, as the wave run's with
    the acceleration M^-1 f for the force: max |u0| + T max |v0| + T^2 max |M^-1 f| (f at
    SAMPLE_TIMES times)."""
    duration = float(t_nodes[-1] - t_nodes[0])
    scale = float(np.abs(problem.u0).max(initial=0.0)) + \
        duration * float(np.abs(problem.v0).max(initial=0.0))
    if problem.forced:
        times = np.linspace(float(t_nodes[0]), float(t_nodes[-1]), SAMPLE_TIMES)
        with np.errstate(all="ignore"):
            acceleration = np.linalg.solve(problem.M, problem.force_values(times).T)
        scale += duration**2 * float(np.nanmax(np.abs(acceleration), initial=0.0))
    return scale


def ode_growth_cause(problem, degree: int, stability_ratio) -> str:
    """What likely made an ODE run grow: a negative stiffness (an eigenvalue of K u =
    lambda M u below 0: exp(sqrt(-lambda) t)), a negative damping (C's symmetric part has
    an eigenvalue below 0: it adds energy), or time elements past PWR's stability limit
    (w_max h above critical_omega(degree), sqrt(12) for degree 1: --allow-unstable)."""
    M, K, C = (np.atleast_2d(X) for X in (problem.M, problem.K, problem.C))
    causes = []
    lowest = float(_pencil_eigenvalues((M + M.T) / 2, (K + K.T) / 2)[0])
    if lowest < 0:
        causes.append(f"a negative stiffness (K u = lambda M u has lambda = {lowest:.3g} < 0: "
                      f"u grows like exp({np.sqrt(-lowest):.3g} t)), check the sign of k")
    damping = float(np.linalg.eigvalsh((C + C.T) / 2)[0])
    if damping < 0:
        causes.append(f"a negative damping (C has the eigenvalue {damping:.3g} < 0: it adds "
                      "energy), check the sign of c")
    if stability_ratio is not None and stability_ratio > 1:
        limit = critical_omega(degree)
        causes.append(f"time elements past the stability limit (w_max h = "
                      f"{stability_ratio * limit:.4g} > {limit:.4g}, the limit of degree "
                      f"{degree}, run with --allow-unstable): use more --elements or "
                      "--stabilization projection")
    if not causes:
        causes.append("a force that resonates with the system or time elements too long for "
                      "its frequencies: use more --elements")
    return "likely " + "; and ".join(causes)


def check_ode_growth(values: dict, t_nodes, problem, degree: int, stability_ratio,
                     end_state, comm) -> None:
    """:func:`check_growth` of an ODE run from its u and v at T (``end_state``), with the
    ODE's data scale and likely cause."""
    u_final, v_final = end_state
    check_growth(values, t_nodes, SimpleNamespace(u_final=u_final, v_final=v_final), comm,
                 scale=ode_data_scale(problem, t_nodes),
                 cause=ode_growth_cause(problem, degree, stability_ratio))


class GrowthWatch:
    """The growth check of the Python integrator: S as above from what its run has met,
    ``max |u0| + d max |v0| + d^2 max |D^-1 f(t)| + max |side data(t)|``, d = t - t0, over
    the times its elements asked for (D the diagonal of M: D^-1 f is the load's
    acceleration M^-1 f within a small factor, without a solve; a row of M without a
    positive diagonal is left out). Wrap the system's load and side data with
    :meth:`force_at` and :meth:`fixed_values`; :meth:`check` after every call."""

    def __init__(self, u0, v0, t0, mass_diagonal, comm):
        self._comm, self._t0 = comm, float(t0)
        diagonal = np.asarray(mass_diagonal, dtype=float)
        self._inverse = np.divide(1.0, diagonal, out=np.zeros_like(diagonal),
                                  where=diagonal > 0.0)
        self._largest = {"u0": _abs_max(u0), "v0": _abs_max(v0), "force": 0.0, "sides": 0.0}

    def _met(self, key, values):
        self._largest[key] = max(self._largest[key], _abs_max(values))

    def force_at(self, force_at):
        """``force_at`` whose every load (a PETSc Vec, or None) counts towards S."""
        def watched(t):
            force = force_at(t)
            if force is not None:
                self._met("force", force.array_r * self._inverse)
            return force
        return watched

    def fixed_values(self, fixed_values):
        """``fixed_values`` whose every value counts towards S."""
        def watched(t):
            values = fixed_values(t)
            self._met("sides", values)
            return values
        return watched

    def check(self, u, v, t) -> None:
        """SolveError if the owned ``u`` or ``v`` is not finite, or max |u| is beyond
        GROWTH S (collective; with zero data only what is not finite is judged)."""
        # deferred: loads MPI
        from mpi4py import MPI

        finite = bool(np.all(np.isfinite(u)) and np.all(np.isfinite(v)))
        local = np.array([_abs_max(u) if finite else np.inf, *self._largest.values()])
        found = np.empty_like(local)
        self._comm.Allreduce(local, found, op=MPI.MAX)
        size, u0, v0, force, sides = found
        d = float(t) - self._t0
        scale = u0 + d * v0 + d * d * force + sides
        if size == np.inf:
            raise SolveError(f"the state at t = {t:.6g} is not finite: {INTEGRATOR_CAUSE}")
        if scale > 0.0 and size > GROWTH * scale:
            raise SolveError(f"the answer blew up: max |u(t = {t:.6g})| = {size:.3g}, "
                             f"{size / scale:.3g} times the data's scale {scale:.3g} (more "
                             f"than {GROWTH:g}); {INTEGRATOR_CAUSE}")


INTEGRATOR_CAUSE = "the elements are too long for the system's frequencies " \
    "(allow_unstable=False and stabilization='projection' guard against it)"


def _abs_max(values) -> float:
    """max |values| of a local array (0 for none)."""
    return float(np.abs(np.asarray(values, dtype=float)).max(initial=0.0))
