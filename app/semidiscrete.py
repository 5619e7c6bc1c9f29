"""What the time-stepping baselines share: the semi-discrete system and the loops that step it.

``M u'' + C u' + K u = f(t)`` with constant PETSc matrices: for an ODE system the problem's
own matrices (:func:`ode_system`), for the wave equation the P_k semi-discretization in x
(:func:`semidiscrete_wave`) with its Dirichlet ends. Each stepper (app/newmark.py,
app/gauss.py) is a state (u, v) advanced by one call a step; :func:`march_ode` and
:func:`run_stepped_wave` are the loops around it, so that both baselines report alike.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.errors import SolveError
from app.results import WaveResult, add_final_errors, report_header

__all__ = ["SemiDiscrete", "eliminate_fixed", "march_ode", "ode_system", "run_stepped_wave",
           "semidiscrete_wave"]


@dataclass
class SemiDiscrete:
    """An assembled ``M u'' + C u' + K u = f(t)`` with its initial state and Dirichlet DOFs.

    ``fixed`` are the global indices of this rank's Dirichlet DOFs, ``fixed_values(t)``
    their displacements at t; ``force_at(t)`` is f(t) as a PETSc Vec (one Vec, overwritten
    by each call), or None when ``forced`` is false. ``V`` and ``coordinates`` (of the owned
    DOFs) exist for the wave.
    """

    M: PETSc.Mat
    K: PETSc.Mat
    C: PETSc.Mat | None
    u0: np.ndarray
    v0: np.ndarray
    force_at: Callable
    fixed: np.ndarray
    fixed_values: Callable
    forced: bool = False
    V: object = None
    coordinates: np.ndarray | None = None


def eliminate_fixed(E: PETSc.Mat, fixed) -> PETSc.Mat | None:
    """Make the rows and columns of the fixed (global) indices identity rows of E, and return
    the columns they had (the lifting matrix of the Dirichlet values), or None when no rank
    has a fixed index (collective)."""
    comm = E.getComm()
    if comm.tompi4py().allreduce(len(fixed)) == 0:
        return None
    rows = PETSc.IS().createStride(E.getLocalSize()[0], E.getOwnershipRange()[0], 1, comm=comm)
    lift = E.createSubMatrix(rows, PETSc.IS().createGeneral(fixed, comm=comm))
    E.zeroRowsColumns(fixed, diag=1.0)
    return lift


def ode_system(problem) -> SemiDiscrete:
    """An :class:`app.ode.Oscillator` as PETSc matrices on this rank alone (it is small)."""
    def matrix(dense):
        A = PETSc.Mat().createDense(dense.shape, array=np.array(dense, dtype=float),
                                    comm=MPI.COMM_SELF)
        A.assemble()
        return A

    M, K = matrix(problem.M), matrix(problem.K)
    force = M.createVecLeft() if problem.forced else None

    def force_at(t):
        if force is not None:
            force.array[:] = problem.force_values(t)[0]
        return force

    return SemiDiscrete(M, K, matrix(problem.C) if problem.damped else None, problem.u0,
                        problem.v0, force_at, np.zeros(0, dtype=PETSc.IntType),
                        lambda t: np.zeros(0), problem.forced)


def march_ode(stepper, advance: Callable, dt: float, t_end: float):
    """Step an ODE state from t = 0 in steps of dt until t_end is reached (the last step may
    overshoot); ``advance(i)`` takes the state to t = i dt.

    Returns (t, u, v) with shapes (steps + 1,), (steps + 1, n), (steps + 1, n).
    """
    steps = int(np.ceil(t_end / dt - 1e-9))
    times, us, vs = [0.0], [stepper.u.array.copy()], [stepper.v.array.copy()]
    for i in range(1, steps + 1):
        advance(i)
        times.append(i * dt)
        us.append(stepper.u.array.copy())
        vs.append(stepper.v.array.copy())
    return np.array(times), np.array(us), np.array(vs)


def run_stepped_wave(values, axis, comm, method: str, title: str, make_stepper: Callable,
                     extra: dict) -> WaveResult:
    """The wave equation by P_k in x and a time stepper through the vertices of the time axis.

    ``make_stepper(system)`` returns (stepper, advance), the stepper started at the first
    time node and ``advance(n)`` taking it from node n to node n + 1. The report is the
    common header, ``steps``, ``extra`` and, with an exact solution, the error block.
    """
    from app.compat import DOLFINX_VERSION
    from app.exact import wave_exact_solution
    from app.timing import Phases

    timings = Phases(comm, echo=not values["quiet"])
    t_nodes, k, steps = axis.nodes, values["degree"], axis.elements
    timings.say(f"{title}: P{k} on {values['nx']} elements, {steps} steps, {comm.size} rank(s)")
    system = semidiscrete_wave(values, comm, t_nodes[0], timings)
    with timings("assemble"):
        stepper, advance = make_stepper(system)
    exact = wave_exact_solution(values)
    l2 = None
    if exact is not None:
        from app.wave_problem import L2Error

        measure = L2Error(system.V, k)

        def l2(state, t):
            return measure(state.array_r, lambda X: exact(X[0], t + 0.0 * X[0]))
    squares = [l2(stepper.u, t_nodes[0]) ** 2] if l2 is not None else []
    if l2 is None:  # the steps timed as one phase: a timer per step costs a step's time
        with timings("solve"):
            for n in range(steps):
                advance(n)
    for n in range(steps if l2 is not None else 0):
        with timings("solve"):
            advance(n)
        with timings("postprocess"):
            squares.append(l2(stepper.u, t_nodes[n + 1]) ** 2)
    if not stepper.finite():
        raise SolveError(f"the {title.split()[0]} solution has NaN or infinite entries")
    with timings("postprocess"):
        parts = comm.gather((system.coordinates, stepper.u.array.copy(),
                             stepper.v.array.copy()))
        x_levels = u_final = v_final = None
        report = report_header(values, comm, method, system.V.dofmap.index_map.size_global,
                               steps, axis.t_end)
        report.update(steps=steps, **extra)
        if comm.rank == 0:
            xs, us, vs = (np.concatenate([p[i] for p in parts]) for i in range(3))
            order = np.argsort(xs)
            x_levels, u_final, v_final = xs[order], us[order][None, :], vs[order]
        if exact is not None:
            dt = np.diff(t_nodes)
            values_sq = np.array(squares)
            add_final_errors(report, comm, exact, x_levels, u_final, axis.t_end, k,
                             np.sqrt(np.sum(dt * (values_sq[:-1] + values_sq[1:]) / 2)))
        report["dolfinx"] = DOLFINX_VERSION
    return WaveResult(report, timings, x_levels, u_final, v_final, exact)


def semidiscrete_wave(values, comm, t0: float, timings) -> SemiDiscrete:
    """The P_k semi-discretization in x of a wave run, assembled, its data at t0."""
    import dolfinx.fem.petsc
    import dolfinx.mesh
    from dolfinx import fem

    from app.compat import compile_forms, create_petsc_vector, function_space, lagrange_element

    k = values["degree"]
    with timings("mesh"):
        mesh = dolfinx.mesh.create_interval(comm, values["nx"], [0.0, values["length"]])
        V = function_space(mesh, lagrange_element("interval", k))
        time = fem.Constant(mesh, float(t0))
        ends = _fixed_ends(V, values)
        owned = V.dofmap.index_map.size_local
        first = V.dofmap.index_map.local_range[0]
    with timings("compile"):
        forms = compile_forms(_semidiscrete_forms(values, V, time))
    with timings("assemble"):
        matrices = {}
        for key in ("m", "k", "c"):
            if key in forms:
                matrices[key] = dolfinx.fem.petsc.assemble_matrix(forms[key])
                matrices[key].assemble()
        force = create_petsc_vector(V) if "f" in forms else None

        def force_at(t):
            if force is None:
                return None
            time.value = t
            with force.localForm() as local:
                local.set(0.0)
            dolfinx.fem.petsc.assemble_vector(force, forms["f"])
            force.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            return force

        fixed_local = np.concatenate([d for d in ends.values()] + [np.zeros(0, np.int32)])
        coordinates = V.tabulate_dof_coordinates()[:owned, 0]

        def fixed_values(t):
            return np.concatenate([values[key].evaluate(t=t) + 0.0 * coordinates[dofs]
                                   for key, dofs in ends.items()] + [np.zeros(0)])

        u0 = values["u0"].evaluate(x=coordinates) + 0.0 * coordinates
        v0 = values["v0"].evaluate(x=coordinates) + 0.0 * coordinates
    return SemiDiscrete(matrices["m"], matrices["k"], matrices.get("c"), u0, v0, force_at,
                        (first + fixed_local).astype(PETSc.IntType), fixed_values,
                        force is not None, V, coordinates)


def _fixed_ends(V, values):
    """This rank's owned DOFs of each Dirichlet x-end, by its option key."""
    import dolfinx.fem

    owned = V.dofmap.index_map.size_local
    ends = {key: dolfinx.fem.locate_dofs_geometrical(V, lambda X, p=p: np.isclose(X[0], p))
            for key, p in (("left", 0.0), ("right", values["length"])) if values[key] != "free"}
    return {key: dofs[dofs < owned] for key, dofs in ends.items()}


def _semidiscrete_forms(values, V, time):
    """Mass, stiffness, damping and load forms of the P_k space in x (the last two only when
    asked); ``time`` is the Constant the load is evaluated at."""
    import ufl

    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    forms = {"m": u * v * ufl.dx, "k": values["alpha"] ** 2 * u.dx(0) * v.dx(0) * ufl.dx}
    if values["damping"]:
        forms["c"] = values["damping"] * u * v * ufl.dx
    if not values["force"].is_zero():
        x = ufl.SpatialCoordinate(V.mesh)[0]
        forms["f"] = values["force"].to_ufl(x=x, t=time) * v * ufl.dx
    return forms
