"""Newmark-beta time stepping, the baseline the paper compares against.

Average acceleration (trapezoidal rule) by default: beta = 1/4, gamma = 1/2. Written on
PETSc matrices and vectors so the same stepper serves a small ODE system and the
semi-discrete wave equation (``python -m app.wave --method newmark``), as a FEniCSx user
would write it: the matrices assembled once, the effective matrix
``M + gamma dt C + beta dt^2 K`` factored once per step size, a step a few mat-vecs and one
forward/back solve for the new acceleration. (The displacement form, with
``K + M / (beta dt^2)``, loses digits at small steps: on the manufactured wave case with
Dirichlet ends, P3 on 80 elements, 2e4 steps, its error at T was 1.9e-3 against 1.1e-6 here.)
A Dirichlet DOF gets the acceleration that lands it on its prescribed displacement.
"""

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.errors import SolveError
from app.results import WaveResult, add_final_errors, report_header
from app.solver import LinearSolver, choose_solver

__all__ = ["Newmark", "hermite", "newmark_ode", "run_newmark_wave"]


class Newmark:
    """State (u, v, a) of ``M u'' + C u' + K u = f(t)``, advanced by :meth:`step`.

    ``fixed`` are the global indices of this rank's Dirichlet DOFs, whose displacement each
    step prescribes. ``solver`` is a direct solver of app.solver (PETSc's LU suits small
    serial systems: measured ~3-7 us a solve against ~100 us for MUMPS).
    """

    def __init__(self, M, K, C=None, beta=0.25, gamma=0.5, solver="petsc", fixed=None):
        self.M, self.K, self.C = M, K, C
        self.beta, self.gamma, self.solver = beta, gamma, solver
        self.fixed = np.zeros(0, dtype=PETSc.IntType) if fixed is None \
            else np.asarray(fixed, dtype=PETSc.IntType)
        first = M.getOwnershipRange()[0]
        self._fixed_local = (self.fixed - first).astype(np.int32)
        self._effective = {}  # step size -> (solver, lifting matrix of the fixed columns)
        self.u, self.v, self.a = M.createVecRight(), M.createVecRight(), M.createVecRight()
        self._rhs, self._work = M.createVecLeft(), M.createVecRight()
        self._a_next, self._minus_K = M.createVecRight(), K.copy()
        self._minus_K.scale(-1.0)
        self._g = self._lifted = None
        self._by_dt = {}  # step size -> (bare solve, lift) of its factor
        self.t = 0.0

    def _factored(self, dt):
        """(bare solve, lifting matrix of the fixed columns) of a step size (factored the
        first time a step of its 12 digits is met)."""
        found = self._by_dt.get(dt)  # a uniform axis's steps differ in a few ulps
        if found is not None:
            return found
        key = float(f"{dt:.12e}")
        if key not in self._effective:
            E = self.M.copy()
            E.axpy(self.beta * dt * dt, self.K,
                   structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            if self.C is not None:
                E.axpy(self.gamma * dt, self.C,
                       structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            lift = None
            if self._any_fixed():
                rows = PETSc.IS().createStride(E.getLocalSize()[0], E.getOwnershipRange()[0],
                                               1, comm=E.getComm())
                lift = E.createSubMatrix(rows, PETSc.IS().createGeneral(self.fixed,
                                                                       comm=E.getComm()))
                E.zeroRowsColumns(self.fixed, diag=1.0)
            self._effective[key] = (LinearSolver(E, self.solver, checked=False), lift)
            if lift is not None and self._g is None:
                self._g, self._lifted = lift.createVecRight(), lift.createVecLeft()
        solver, lift = self._effective[key]
        self._by_dt[dt] = found = (solver.bare(), lift)
        return found

    def _any_fixed(self):
        """Whether any rank has Dirichlet DOFs (collective)."""
        comm = self.M.getComm().tompi4py()
        return comm.allreduce(len(self.fixed)) > 0

    def start(self, t0, u0, v0, f0=None):
        """Set the initial state; the initial acceleration solves M a0 = f0 - C v0 - K u0."""
        self.t = t0
        self.u.array[:], self.v.array[:] = u0, v0
        self.K.mult(self.u, self._rhs)
        self._rhs.scale(-1.0)
        if self.C is not None:
            self.C.mult(self.v, self._work)
            self._rhs.axpy(-1.0, self._work)
        if f0 is not None:
            self._rhs.axpy(1.0, f0)
        mass = LinearSolver(self.M, self.solver)
        mass.solve(self._rhs, self.a)
        mass.destroy()

    def step(self, dt, f_next=None, fixed_values=None):
        """Advance to t + dt; ``f_next`` is f(t + dt) (a PETSc Vec or None) and
        ``fixed_values`` the displacements of the fixed DOFs at t + dt.

        Undamped and free, a step is one MatMult, one solve and three vector updates, in
        place: u becomes the predictor, then the corrected value.
        """
        beta, gamma = self.beta, self.gamma
        solve, lift = self._factored(dt)
        u, v, a, a_new, rhs = self.u, self.v, self.a, self._a_next, self._rhs
        u.maxpy((dt, (0.5 - beta) * dt * dt), (v, a))  # u + dt v + (1/2 - beta) dt^2 a
        # (M + gamma dt C + beta dt^2 K) a_new = f - K u_pred - C v_pred
        self._minus_K.mult(u, rhs)
        if self.C is not None:
            v.axpy((1.0 - gamma) * dt, a)  # v + (1 - gamma) dt a
            self.C.mult(v, self._work)
            rhs.axpy(-1.0, self._work)
        if f_next is not None:
            rhs.axpy(1.0, f_next)
        if lift is not None:
            fixed_a = (np.asarray(fixed_values) - u.array_r[self._fixed_local]) \
                / (beta * dt * dt)
            self._g.array[:] = fixed_a
            lift.mult(self._g, self._lifted)
            rhs.axpy(-1.0, self._lifted)
            rhs.array[self._fixed_local] = fixed_a
        solve(rhs, a_new)
        u.axpy(beta * dt * dt, a_new)
        if lift is not None:
            u.array[self._fixed_local] = fixed_values  # exactly, not up to round-off
        if self.C is None:
            v.maxpy(((1.0 - gamma) * dt, gamma * dt), (a, a_new))
        else:
            v.axpy(gamma * dt, a_new)
        self.a, self._a_next = a_new, a
        self.t += dt

    def finite(self):
        """Whether the state is finite on every rank (collective)."""
        comm = self.M.getComm().tompi4py()
        return comm.allreduce(bool(np.all(np.isfinite(self.u.array_r))
                                   and np.all(np.isfinite(self.v.array_r))), op=MPI.LAND)


def newmark_ode(problem, dt, t_end, beta=0.25, gamma=0.5):
    """Integrate an :class:`app.ode.Oscillator` on [0, t_end]; the last step may overshoot.

    Returns (t, u, v) with shapes (steps + 1,), (steps + 1, n), (steps + 1, n). Runs on
    every rank alike (the system is small), so no gathering is needed.
    """
    def matrix(dense):
        A = PETSc.Mat().createDense(dense.shape, array=np.array(dense, dtype=float),
                                    comm=MPI.COMM_SELF)
        A.assemble()
        return A

    M, K = matrix(problem.M), matrix(problem.K)
    C = matrix(problem.C) if problem.damped else None
    stepper = Newmark(M, K, C=C, beta=beta, gamma=gamma)
    steps = int(np.ceil(t_end / dt - 1e-9))
    force = M.createVecLeft() if problem.forced else None

    def force_at(t):
        if force is not None:
            force.array[:] = problem.force_values(t)[0]
        return force

    stepper.start(0.0, problem.u0, problem.v0, force_at(0.0))
    times, us, vs = [0.0], [stepper.u.array.copy()], [stepper.v.array.copy()]
    for i in range(1, steps + 1):
        stepper.step(dt, force_at(i * dt))
        times.append(i * dt)
        us.append(stepper.u.array.copy())
        vs.append(stepper.v.array.copy())
    return np.array(times), np.array(us), np.array(vs)


def hermite(t_steps, u_steps, v_steps, t):
    """Cubic Hermite interpolation of a stepped trajectory (u and u' at the steps) at t."""
    i = np.clip(np.searchsorted(t_steps, t, side="right") - 1, 0, len(t_steps) - 2)
    h = (t_steps[i + 1] - t_steps[i])[:, None]
    s = ((t - t_steps[i]) / h[:, 0])[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * u_steps[i] + h10 * h * v_steps[i] + h01 * u_steps[i + 1] + h11 * h * v_steps[i + 1]


def run_newmark_wave(values, axis, comm) -> WaveResult:
    """The wave equation by P_k in x and Newmark in t: ``python -m app.wave --method newmark``.

    The same data as the PWR run (u0, v0, force, damping, ends) on the same P_k nodes in x,
    stepping through the vertices of the same time axis. Returns the run's WaveResult.
    """
    from app.compat import DOLFINX_VERSION
    from app.exact import wave_exact_solution
    from app.timing import Phases

    timings = Phases(comm, echo=not values["quiet"])
    t_nodes = axis.nodes
    k, steps = values["degree"], axis.elements
    timings.say(f"Newmark wave (beta = {values['newmark_beta']:g}, gamma = "
                f"{values['newmark_gamma']:g}): P{k} on {values['nx']} elements, {steps} steps, "
                f"{comm.size} rank(s)")
    stepper, V, coordinates, force_at, fixed_values = _semidiscrete_wave(values, comm, t_nodes,
                                                                         timings)
    exact = wave_exact_solution(values)
    l2 = None
    if exact is not None:
        from app.wave_problem import L2Error

        measure = L2Error(V, k)

        def l2(state, t):
            return measure(state.array_r, lambda X: exact(X[0], t + 0.0 * X[0]))
    squares = [l2(stepper.u, t_nodes[0]) ** 2] if l2 is not None else []
    if l2 is None:
        with timings("solve"):
            _march(stepper, t_nodes, force_at, fixed_values)
    else:
        for n in range(steps):
            with timings("solve"):
                _march(stepper, t_nodes[n:n + 2], force_at, fixed_values)
            with timings("postprocess"):
                squares.append(l2(stepper.u, t_nodes[n + 1]) ** 2)
    if not stepper.finite():
        raise SolveError("the Newmark solution has NaN or infinite entries")
    with timings("postprocess"):
        parts = comm.gather((coordinates, stepper.u.array.copy(), stepper.v.array.copy()))
        x_levels = u_final = v_final = None
        report = report_header(values, comm, "newmark", V.dofmap.index_map.size_global, steps,
                               axis.t_end)
        report.update(steps=steps, beta=values["newmark_beta"], gamma=values["newmark_gamma"])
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


def _march(stepper, t_nodes, force_at, fixed_values):
    """Step through the times ``t_nodes`` (from the first); ``force_at`` and ``fixed_values``
    are None where there is no source or no Dirichlet end."""
    step = stepper.step
    steps = np.diff(t_nodes).tolist()
    if force_at is None and fixed_values is None:
        for dt in steps:
            step(dt)
        return
    for dt, t in zip(steps, t_nodes[1:].tolist()):
        step(dt, force_at and force_at(t), fixed_values and fixed_values(t))


def _semidiscrete_wave(values, comm, t_nodes, timings):
    """The P_k semi-discretization in x, assembled, and a Newmark stepper started on it.

    Returns (stepper, V, owned DOF coordinates, force_at(t), fixed_values(t)), the last two
    None without a source or Dirichlet ends.
    """
    import dolfinx.fem.petsc
    import dolfinx.mesh
    from dolfinx import fem

    from app.compat import compile_forms, create_petsc_vector, function_space, lagrange_element

    k = values["degree"]
    with timings("mesh"):
        mesh = dolfinx.mesh.create_interval(comm, values["nx"], [0.0, values["length"]])
        V = function_space(mesh, lagrange_element("interval", k))
        time = fem.Constant(mesh, float(t_nodes[0]))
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
            time.value = t
            with force.localForm() as local:
                local.set(0.0)
            dolfinx.fem.petsc.assemble_vector(force, forms["f"])
            force.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            return force

        fixed_local = np.concatenate([d for d in ends.values()] + [np.zeros(0, np.int32)])
        stepper = Newmark(matrices["m"], matrices["k"], matrices.get("c"),
                          values["newmark_beta"], values["newmark_gamma"],
                          solver=choose_solver(values["solver"], comm.size, stepping=True),
                          fixed=first + fixed_local)
        coordinates = V.tabulate_dof_coordinates()[:owned, 0]

        def fixed_values(t):
            return np.concatenate([values[key].evaluate(t=t) + 0.0 * coordinates[dofs]
                                   for key, dofs in ends.items()] + [np.zeros(0)])

        u0 = values["u0"].evaluate(x=coordinates)
        v0 = values["v0"].evaluate(x=coordinates)
        stepper.start(t_nodes[0], u0, v0, force_at(t_nodes[0]) if force else None)
    return (stepper, V, coordinates, force_at if force else None,
            fixed_values if ends else None)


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
