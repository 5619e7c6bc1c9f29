"""The loops that step a semi-discrete system: the ODE march and the wave run around it.

Each stepper (app/baselines/newmark.py, app/baselines/gauss.py) is a state (u, v) advanced
by one call a step; :func:`march_ode` and :func:`run_stepped_wave` are the loops around it
(timings, monitors, checkpoints, the error at T and over the run), so that both baselines
report alike; :func:`final_state` gathers the state at T in the nodes' order.
"""

from collections.abc import Callable

import numpy as np

from app.common.errors import SolveError
from app.common.timing import Phases
from app.io.state_files import initial_state
from app.problems.exact import wave_exact_solution
from app.problems.monitor import function_of, monitor_of, record_step
from app.problems.results import WaveResult, add_final_errors, report_header
from app.problems.semidiscrete import SemiDiscrete, semidiscrete_wave, spatial_space
from app.problems.spatial_mesh import vertex_mask
from app.problems.wave_problem import L2Error, spatial_arguments, spatial_cells
from meshes.mesh_file import point_keys

__all__ = ["final_state", "march_ode", "run_stepped_wave"]


def march_ode(stepper, advance: Callable, dt: float, t_end: float):
    """Step an ODE state from t = 0 in steps of dt, the last one shortened to end at t_end
    (a step of dt would step past it); ``advance(t, h)`` takes the state from t to t + h.

    Returns (t, u, v) with shapes (steps + 1,), (steps + 1, n), (steps + 1, n).
    """
    steps = max(1, int(np.ceil(t_end / dt - 1e-9)))
    times = np.append(dt * np.arange(steps), t_end)
    us, vs = [stepper.u.array.copy()], [stepper.v.array.copy()]
    for t, h in zip(times[:-1], np.diff(times)):
        advance(t, h)
        us.append(stepper.u.array.copy())
        vs.append(stepper.v.array.copy())
    return times, np.array(us), np.array(vs)


def run_stepped_wave(values, axis, comm, method: str, title: str, make_stepper: Callable,
                     extra: dict, system_options: dict | None = None,
                     ranks: str | None = None) -> WaveResult:
    """The wave equation by P_k in x (Q_k in x, y) and a time stepper through the vertices of
    the time axis, from the data or the files' states (app/io/state_files.py), each level
    handed to the run's monitor (app/problems/monitor.py: probes, energy).

    ``make_stepper(system)`` returns (stepper, advance), the stepper started at the first
    time node and ``advance(n)`` taking it from node n to node n + 1. The report is the
    common header, ``steps``, ``extra`` and, with an exact solution, the error block.
    ``system_options`` go to :func:`semidiscrete_wave`; ``ranks`` says how the run's ranks
    are laid out (None: ``comm``'s count). The space-time L2 error is the
    stepper's ``l2_squared()`` summed (its own rule in t), else the trapezoidal rule."""
    # deferred: loads DOLFINx, UFL
    from app.common.compat import DOLFINX_VERSION

    timings = Phases(comm, echo=not values["quiet"])
    t_nodes, k, steps = axis.nodes, values["degree"], axis.elements
    timings.say(f"{title}: {spatial_space(values)} on {spatial_cells(values)} elements, "
                f"{steps} steps, {ranks or f'{comm.size} rank(s)'}")
    system = semidiscrete_wave(values, comm, t_nodes[0], timings, **(system_options or {}))
    system.restart = initial_state(values, system, comm)
    with timings("assemble"):
        stepper, advance = make_stepper(system)
        monitor = monitor_of(values, system, comm)
    exact = wave_exact_solution(values)
    l2_error = _march(stepper, advance, steps, timings, None if exact is None else
                      lambda: _l2_error_at(system, exact, k), t_nodes, monitor)
    if not stepper.finite():
        raise SolveError(f"the {title.split()[0]} solution has NaN or infinite entries")
    with timings("postprocess"):
        x_levels, u_final, v_final, reaction = final_state(system, stepper, comm)
        report = report_header(values, comm, method, system.V.dofmap.index_map.size_global,
                               steps, axis.t_end)
        report.update(steps=steps, **extra)
        if exact is not None:
            add_final_errors(report, comm, exact, x_levels, u_final, axis.t_end, k, l2_error,
                             vertices=vertex_mask(values, x_levels), v_final=v_final)
        report["dolfinx"] = DOLFINX_VERSION
    found, (u, v) = monitor.finish(), (function_of(system.V, w.array_r) for w in
                                       (stepper.u, stepper.v))
    return WaveResult(report, timings, x_levels, u_final, v_final, exact, levels=found["times"],
                      monitored=found, reaction=reaction, u=u, v=v)


def _march(stepper, advance, steps: int, timings, measure, t_nodes, monitor) -> float | None:
    """Take every step, each new level recorded by the monitor; returns the space-time L2
    error (None without ``measure``, which makes the spatial error at (state, t)): the
    stepper's own ``l2_squared()`` summed over the steps, else the trapezoidal rule over
    the vertices."""
    monitor.record(t_nodes[:1], stepper.u.array_r[:, None], stepper.v.array_r[:, None])
    if measure is None:  # the steps timed as one phase: a timer per step costs a step's time
        with timings("solve"):
            for n in range(steps):
                advance(n)
                record_step(stepper, monitor, t_nodes, n)
        return None
    own = getattr(stepper, "l2_squared", None)
    l2 = measure() if own is None else None
    squares = [] if own is not None else [l2(stepper.u, t_nodes[0]) ** 2]
    for n in range(steps):
        with timings("solve"):
            advance(n)
            record_step(stepper, monitor, t_nodes, n)
        with timings("postprocess"):
            squares.append(own() if own is not None else l2(stepper.u, t_nodes[n + 1]) ** 2)
    if own is not None:
        return float(np.sqrt(np.sum(squares)))
    values_sq = np.array(squares)
    return float(np.sqrt(np.sum(np.diff(t_nodes) * (values_sq[:-1] + values_sq[1:]) / 2)))


def _l2_error_at(system: SemiDiscrete, exact, degree: int) -> Callable:
    """||u_h - u(t)|| over the spatial mesh, as a function of (state Vec, t)."""
    measure = L2Error(system.V, degree)
    dimension = system.V.mesh.topology.dim

    def l2(state, t):
        return measure(state.array_r, lambda X: exact(**spatial_arguments(X, dimension),
                                                      t=t + 0.0 * X[0]))
    return l2


def final_state(system: SemiDiscrete, stepper, comm) -> tuple:
    """(positions, u as one row, v, PWR's reaction or None) of the stepper's state on rank 0
    (None elsewhere): x increasing in 1D, points sorted by y, then x in 2D, by z, y, x in 3D."""
    reaction = getattr(stepper, "reaction", None)
    parts = comm.gather((system.coordinates, stepper.u.array.copy(), stepper.v.array.copy(),
                         np.zeros(0) if reaction is None else reaction))
    if comm.rank != 0:
        return None, None, None, None
    xs, us, vs, rs = (np.concatenate([p[i] for p in parts]) for i in range(4))
    if xs.ndim == 1:
        order = np.argsort(xs)
    else:  # by keys equal for points apart by round-off (a mesh file's are not snapped)
        order = np.lexsort(point_keys(xs, float(np.ptp(xs, axis=0).max())).T)
    return xs[order], us[order][None, :], vs[order], None if reaction is None else rs[order]
