"""What the time-stepping baselines share: the semi-discrete system and the loops that step it.

``M u'' + C u' + K u = f(t)`` with constant PETSc matrices: for an ODE system the problem's
own matrices (:func:`ode_system`), for the wave equation the semi-discretization in space
(:func:`semidiscrete_wave`, P_k on an interval or Q_k on a rectangle) with its Dirichlet
sides. Each stepper (app/baselines/newmark.py, app/baselines/gauss.py) is a state (u, v) advanced by one call a
step; :func:`march_ode` and :func:`run_stepped_wave` are the loops around it, so that both
baselines report alike.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.common.errors import SolveError
from app.problems.monitor import function_of, monitor_of, record_step
from app.problems.results import WaveResult, add_final_errors, report_header
from app.io.state_files import initial_state

__all__ = ["SemiDiscrete", "assemble_forms", "final_state", "march_ode",
           "ode_system", "run_stepped_wave", "semidiscrete_wave", "spatial_domain"]


@dataclass
class SemiDiscrete:
    """An assembled ``M u'' + C u' + K u = f(t)`` with its initial state and Dirichlet DOFs.

    ``fixed`` are the global indices of this rank's Dirichlet DOFs, ``fixed_values(t)``
    their displacements at t; ``force_at(t)`` is f(t) as a PETSc Vec (one Vec, overwritten
    by each call), or None when ``forced`` is false. ``V`` and ``coordinates`` (of the owned
    DOFs) exist for the wave; ``restart`` for a run continued from a checkpoint.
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
    restart: dict | None = None  # a --restart's reaction ``r``


def ode_system(problem) -> SemiDiscrete:
    """An :class:`app.spacetime.ode.Oscillator` as PETSc matrices on this rank alone (it is small)."""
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
                     extra: dict, system_options: dict | None = None) -> WaveResult:
    """The wave equation by P_k in x (Q_k in x, y) and a time stepper through the vertices of
    the time axis, from the data or the files' states (app/io/state_files.py), each level
    handed to the run's monitor (app/problems/monitor.py: probes, energy).

    ``make_stepper(system)`` returns (stepper, advance), the stepper started at the first
    time node and ``advance(n)`` taking it from node n to node n + 1. The report is the
    common header, ``steps``, ``extra`` and, with an exact solution, the error block.
    ``system_options`` go to :func:`semidiscrete_wave`. The space-time L2 error is the
    stepper's ``l2_squared()`` summed (its own rule in t), else the trapezoidal rule."""
    from app.common.compat import DOLFINX_VERSION
    from app.problems.exact import wave_exact_solution
    from app.problems.spatial_mesh import vertex_mask
    from app.common.timing import Phases
    from app.problems.wave_problem import spatial_cells

    timings = Phases(comm, echo=not values["quiet"])
    t_nodes, k, steps = axis.nodes, values["degree"], axis.elements
    timings.say(f"{title}: {spatial_space(values)} on {spatial_cells(values)} elements, "
                f"{steps} steps, {comm.size} rank(s)")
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


def spatial_space(values) -> str:
    """"P2" on the interval and on simplices, "Q2" on the rectangle, the box, quadrilaterals
    and hexahedra."""
    if values.get("mesh") is not None:
        from app.problems.spatial_mesh import file_mesh

        return file_mesh(values).space(values["degree"])
    return f"{'P' if values.get('height') is None else 'Q'}{values['degree']}"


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
    from app.problems.wave_problem import L2Error, spatial_arguments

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
        from meshes.mesh_file import point_keys

        order = np.lexsort(point_keys(xs, float(np.ptp(xs, axis=0).max())).T)
    return xs[order], us[order][None, :], vs[order], None if reaction is None else rs[order]


def semidiscrete_wave(values, comm, t0: float, timings, load_degree=None,
                      mesh=None) -> SemiDiscrete:
    """The semi-discretization in space of a wave run, assembled, its data at t0: P_k on the
    interval [0, L], Q_k on the rectangle [0, L] x [0, H] (``--height``) or the box
    [0, L] x [0, H] x [0, D] (``--depth``), P_k or Q_k on the cells of a mesh file.

    ``coordinates`` are the owned DOFs' positions, x (shape (n,)) or points (shape (n, d)),
    on the interval, rectangle and box moved onto the exact node lines so that outputs sort
    and match them as the PWR run's (a mesh's coordinates carry round-off).
    ``load_degree`` is the load's quadrature degree (None: its integrand's estimate);
    ``mesh`` a graded interval or rectangle (app/adapt/adapt_mesh.py, app/adapt/adapt_triangles.py) in
    place of the uniform one: its nodes lie on the uniform one's Q_k node lines.
    """
    from dolfinx import fem

    from app.common.compat import compile_forms, function_space, lagrange_element
    from app.problems.spatial_mesh import boundary_data
    from app.problems.wave_problem import spatial_arguments

    k, data = values["degree"], boundary_data(values)
    with timings("mesh"):
        if mesh is None:
            mesh, grid = spatial_domain(comm, values)
        else:
            from app.problems.wave_problem import spatial_extent

            grid = spatial_extent(values)
        dimension = mesh.topology.dim
        V = function_space(mesh, lagrange_element(mesh.topology.cell_type.name, k))
        time = fem.Constant(mesh, float(t0))
        owned = V.dofmap.index_map.size_local
        first = V.dofmap.index_map.local_range[0]
        points = V.tabulate_dof_coordinates()[:owned, :dimension].T  # rows x (, y (, z))
        fixed_local, side_of, sides = _fixed_sides(V, _side_dofs(V, values, data, grid))
    with timings("compile"):
        forms = compile_forms(_semidiscrete_forms(values, V, time, dimension, load_degree))
    with timings("assemble"):
        matrices, force_at = assemble_forms(forms, V, time)
        on_side = [side_of == i for i in range(len(sides))]
        at_fixed = [spatial_arguments(points[:, fixed_local[mask]], dimension)
                    for mask in on_side]

        def fixed_values(t):
            g = np.empty(len(fixed_local))
            for key, mask, at in zip(sides, on_side, at_fixed):
                g[mask] = data[key].evaluate(**at, t=t)
            return g

        at_dofs = spatial_arguments(points, dimension)
        u0, v0 = (values[key].evaluate(**at_dofs) for key in ("u0", "v0"))
    return SemiDiscrete(matrices["m"], matrices["k"], matrices.get("c"), u0, v0, force_at,
                        (first + fixed_local).astype(PETSc.IntType), fixed_values,
                        "f" in forms, V, _coordinates(points, grid, k))


def _coordinates(points, grid, degree):
    """The owned DOFs' positions: on the node lines of a grid (extent, cells), as they are
    on a mesh file (grid None: (n, d))."""
    if grid is None:
        return points.T.copy()
    return _on_node_lines(points, *grid, degree)


def spatial_domain(comm, values):
    """(mesh, (extent, cells) of the interval, rectangle or box; None for a mesh file)."""
    from app.problems.spatial_mesh import built_in_mesh, dolfinx_mesh, file_mesh
    from app.problems.wave_problem import spatial_extent

    if values.get("mesh") is not None:
        return dolfinx_mesh(comm, file_mesh(values)), None
    extent, cells = spatial_extent(values)
    return built_in_mesh(comm, extent, cells), (extent, cells)


def assemble_forms(forms, V, time) -> tuple[dict, Callable]:
    """The PETSc matrices of the compiled bilinear forms ``m``, ``k`` and ``c`` (those
    present, no boundary conditions) and f(t) of the linear form ``f`` (None without it;
    ``time`` the Constant it is assembled at)."""
    import dolfinx.fem.petsc

    matrices = {}
    for key in ("m", "k", "c"):
        if forms.get(key) is not None:
            matrices[key] = dolfinx.fem.petsc.assemble_matrix(forms[key])
            matrices[key].assemble()
    return matrices, _load(V, forms.get("f"), time)


def _load(V, form, time) -> Callable:
    """f(t) as one PETSc Vec, overwritten by each call (None without a load form)."""
    import dolfinx.fem.petsc

    from app.common.compat import create_petsc_vector

    force = create_petsc_vector(V) if form is not None else None

    def force_at(t):
        if force is None:
            return None
        time.value = t
        with force.localForm() as local:
            local.set(0.0)
        dolfinx.fem.petsc.assemble_vector(force, form)
        force.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        return force
    return force_at


def _on_node_lines(points, extent, cells, degree):
    """DOF positions (rows x (, y (, z))) moved to the nearest exact node of each
    direction: x (shape (n,)) in one space dimension, points (shape (n, d)) in more."""
    from meshes.spacetime import nearest_level
    from meshes.spacetime import spatial_levels

    lines = spatial_levels(extent, cells, degree)
    exact = np.column_stack([line[nearest_level(row, line, "spatial")]
                             for row, line in zip(points, lines)])
    return exact[:, 0] if exact.shape[1] == 1 else exact


def _side_dofs(V, values, data, grid) -> dict:
    """name -> this rank's DOFs (local indices) of each side or named part with data: the
    sides of the interval, rectangle and box (left, right, bottom, top, front, back) by
    their coordinate, a mesh file's parts by their facets."""
    import dolfinx.fem

    from app.problems.spatial_mesh import BOX_SIDES

    names = [name for name, bc in data.items() if bc != "free"]
    if grid is None:
        from app.problems.spatial_mesh import file_mesh, named_facets

        facets = named_facets(V.mesh, file_mesh(values), names)
        fdim = V.mesh.topology.dim - 1
        return {name: dolfinx.fem.locate_dofs_topological(V, fdim, facets[name])
                for name in names}
    extent = grid[0]
    places = {side: (i // 2, extent[i // 2] if i % 2 else 0.0)
              for i, side in enumerate(BOX_SIDES[:2 * len(extent)])}
    return {key: dolfinx.fem.locate_dofs_geometrical(
        V, lambda X, axis=places[key][0], at=places[key][1]: np.isclose(X[axis], at))
        for key in places if key in names}


def _fixed_sides(V, found: dict):
    """This rank's owned DOFs on the Dirichlet sides ``found`` (name -> local DOFs):
    (sorted local indices, the index into ``sides`` of the side whose data each takes,
    ``sides``, the names). A corner of two fixed sides takes the later side's data (left,
    right, bottom, top, front, back; a file's parts in --boundary's order), as the PWR
    run's boundary conditions, applied in that order, do."""
    owned = V.dofmap.index_map.size_local
    sides = list(found)
    found = [dofs[dofs < owned] for dofs in found.values()]
    fixed = np.unique(np.concatenate(found + [np.zeros(0, np.int32)])).astype(np.int32)
    side_of = np.full(len(fixed), -1)
    for i, dofs in enumerate(found):
        side_of[np.searchsorted(fixed, dofs)] = i
    return fixed, side_of, sides


def _semidiscrete_forms(values, V, time, dimension, load_degree=None):
    """Mass, stiffness, damping and load forms of the P_k or Q_k space (the last two only
    when asked); ``time`` is the Constant the load is evaluated at.

    The load's quadrature degree is its integrand's own estimate. FFCx adds the degree of
    the Jacobian on quadrilaterals, which is constant on a rectangle: with it, the load of
    a source independent of y would not be the interval's (measured 1e-5 apart at T).
    """
    import ufl
    from dolfinx import fem
    from ufl.algorithms import estimate_total_polynomial_degree

    from app.problems.wave_problem import SPACE_NAMES

    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    alpha, damping = (fem.Constant(V.mesh, float(values[key])) for key in ("alpha", "damping"))
    forms = {"m": u * v * ufl.dx, "k": alpha**2 * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx}
    if values["damping"]:  # Constants, not literals: a literal is part of the signature
        forms["c"] = damping * u * v * ufl.dx
    if not values["force"].is_zero():
        coordinates = ufl.SpatialCoordinate(V.mesh)
        symbols = {name: coordinates[i] for i, name in enumerate(SPACE_NAMES[:dimension])}
        load = values["force"].to_ufl(**symbols, t=time) * v
        degree = estimate_total_polynomial_degree(load) if load_degree is None else load_degree
        forms["f"] = load * ufl.dx(metadata={"quadrature_degree": degree})
    return forms
