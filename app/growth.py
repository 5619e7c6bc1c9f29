"""The check of every wave run's answer for growth: a run that blew up ends with exit 1.

The stability guard (app/stability.py) refuses a time axis that would blow up, but only for
the frequency bound it knows; ``--allow-unstable``, a script's own ``w_max`` that is too low,
or a guard that missed turn into answers that are wrong by orders of magnitude. The
answer's size is measured against the data's scale::

    S = max |u0| + T max |v0| + T^2 max |f| + max |side data| + max |u(T)| (exact, if given)

(each taken at the run's spatial nodes and at sample times): a bounded solution of
``u_tt = a^2 lap(u) + f`` with these data stays within a few S (the T^2 term covers a
resonant force, the side data a forced motion). A final displacement or velocity that is
not finite, or a displacement beyond ``GROWTH`` S, ends the run with
:class:`app.errors.SolveError` (one line, exit code 1), on every path: space-time, slabs,
tensor and the baselines.
"""

import numpy as np

from app.errors import SolveError

__all__ = ["GROWTH", "check_growth", "data_scale"]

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
    from app.guards import side_points, spatial_samples
    from app.spatial_mesh import boundary_data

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


def check_growth(values: dict, t_nodes, result, comm) -> None:
    """Refuse the answer of a run that blew up (collective; the final state is on rank 0):
    SolveError with its size against the data's scale."""
    from app.results import exact_at

    verdict, scale = None, data_scale(values, t_nodes)  # collective on a mesh file
    if comm.rank == 0:
        u, v = np.asarray(result.u_final, dtype=float), np.asarray(result.v_final, dtype=float)
        if result.exact is not None and result.x_levels is not None:
            scale += float(np.abs(exact_at(result.exact, result.x_levels, t_nodes[-1])).max())
        size = float(np.abs(u).max(initial=0.0)) if np.isfinite(u).all() else np.inf
        if not np.isfinite(v).all() or (scale > 0 and size > GROWTH * scale):
            verdict = (size, scale)  # zero data: only what is not finite is judged
    verdict = comm.bcast(verdict, root=0)
    if verdict is not None:
        size, scale = verdict
        times = "" if scale == 0 else f", {size / scale:.3g} times the data's scale " \
            f"{scale:.3g} (more than {GROWTH:g})"
        raise SolveError(f"the answer blew up: max |u(T)| = {size:.3g}{times}; the time "
                         "elements are too long for the problem's frequencies: follow the "
                         "guard without --allow-unstable, give a w_max that bounds the "
                         "script's operator, or use --stabilization projection")
