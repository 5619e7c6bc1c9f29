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

from app.algebra.decoupled import eliminate_fixed
from app.algebra.separable import SeparableLines
from app.algebra.solver import LinearSolver, choose_solver, solver_report
from app.problems.results import WaveResult
from app.problems.semidiscrete import ode_system, with_product
from app.problems.stepping import march_ode, run_stepped_wave

__all__ = ["Newmark", "hermite", "newmark_ode", "run_newmark_wave"]


class Newmark:
    """State (u, v, a) of ``M u'' + C u' + K u = f(t)``, advanced by :meth:`step`.

    ``fixed`` are the global indices of this rank's Dirichlet DOFs, whose displacement each
    step prescribes. ``solver`` is a solver of app.algebra.solver (PETSc's LU suits small serial
    systems: measured ~3-7 us a solve against ~100 us for MUMPS; ``amg``: CG + AMG to the
    relative residual ``rtol``, for large ones).
    """

    def __init__(self, M, K, C=None, beta=0.25, gamma=0.5, solver="petsc", fixed=None,
                 rtol=1e-10, product=None):
        self.M, self.K, self.C, self.rtol = M, K, C, rtol
        self.product = product if C is None else None  # app/algebra/separable.py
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
            lift = eliminate_fixed(E, self.fixed)
            self._effective[key] = (self._solver(E, self.beta * dt * dt), lift)
            if lift is not None and self._g is None:
                self._g, self._lifted = lift.createVecRight(), lift.createVecLeft()
        solver, lift = self._effective[key]
        self._by_dt[dt] = found = (solver.bare(), lift)
        return found

    def start(self, t0: float, u0, v0, f0=None) -> None:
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
        mass = LinearSolver(self.M, self.solver, rtol=self.rtol) if len(self.fixed) else \
            self._solver(self.M, 0.0, checked=True)
        mass.solve(self._rhs, self.a)
        mass.destroy()

    def _solver(self, E, mu: float, checked: bool = False) -> LinearSolver:
        """The solver of ``E = M + mu K`` (identity rows and columns at the fixed DOFs): on
        a product grid by fast diagonalization (app/algebra/separable.py), else the run's."""
        if self.product is None or self.solver in ("amg", "jacobi"):
            return LinearSolver(E, self.solver, checked=checked, rtol=self.rtol)
        return LinearSolver(E, self.solver, checked=checked, lines=SeparableLines(
            np.array([[mu]]), self.product, self._fixed_local))

    def solvers(self) -> list:
        """The effective matrices' solvers (for app.algebra.solver.solver_report)."""
        return [solver for solver, _ in self._effective.values()]

    def step(self, dt: float, f_next=None, fixed_values=None) -> None:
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

    def destroy(self) -> None:
        """Free the effective matrices' factors and lifts: a dropped solver's factor is
        not given back otherwise."""
        for solver, lift in self._effective.values():
            solver.destroy()
            solver.A.destroy()
            if lift is not None:
                lift.destroy()
        self._effective, self._by_dt = {}, {}
        self._minus_K.destroy()

    def finite(self) -> bool:
        """Whether the state is finite on every rank (collective)."""
        comm = self.M.getComm().tompi4py()
        return comm.allreduce(bool(np.all(np.isfinite(self.u.array_r))
                                   and np.all(np.isfinite(self.v.array_r))), op=MPI.LAND)


def newmark_ode(problem, dt: float, t_end: float, beta: float = 0.25, gamma: float = 0.5):
    """Integrate an :class:`app.spacetime.ode.Oscillator` on [0, t_end] in steps of dt, the last one
    shortened to end at t_end (:func:`app.problems.stepping.march_ode`).

    Returns (t, u, v) with shapes (steps + 1,), (steps + 1, n), (steps + 1, n). Runs on
    every rank alike (the system is small), so no gathering is needed.
    """
    system = ode_system(problem)
    stepper = Newmark(system.M, system.K, C=system.C, beta=beta, gamma=gamma)
    stepper.start(0.0, system.u0, system.v0, system.force_at(0.0))
    return march_ode(stepper, lambda t, h: stepper.step(h, system.force_at(t + h)), dt, t_end)


def hermite(t_steps, u_steps, v_steps, t) -> np.ndarray:
    """Cubic Hermite interpolation of a stepped trajectory (u and u' at the steps) at t."""
    i = np.clip(np.searchsorted(t_steps, t, side="right") - 1, 0, len(t_steps) - 2)
    h = (t_steps[i + 1] - t_steps[i])[:, None]
    s = ((t - t_steps[i]) / h[:, 0])[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * u_steps[i] + h10 * h * v_steps[i] + h01 * u_steps[i + 1] + h11 * h * v_steps[i + 1]


def run_newmark_wave(values, axis, comm) -> WaveResult:
    """The wave equation by P_k in x (Q_k in x, y) and Newmark in t: ``--method newmark``.

    The same data as the PWR run (u0, v0, force, damping, sides) on the same spatial nodes,
    stepping through the vertices of the same time axis. Returns the run's WaveResult.
    """
    t_nodes, made = axis.nodes, []

    def make_stepper(system):
        stepper = Newmark(system.M, system.K, system.C, values["newmark_beta"],
                          values["newmark_gamma"],
                          solver=choose_solver(values["solver"], comm.size, stepping=True,
                                               size=system.M.getSize()[0],
                                               dimension=system.V.mesh.topology.dim),
                          fixed=system.fixed, rtol=values["solver_rtol"],
                          product=with_product(system, values, comm).product)
        made.append(stepper)
        stepper.start(t_nodes[0], system.u0, system.v0, system.force_at(t_nodes[0]))
        # a step asks for a force and fixed values only where there are some
        force_at = system.force_at if system.forced else None
        fixed_values = system.fixed_values if comm.allreduce(len(system.fixed)) else None
        sizes, times = np.diff(t_nodes).tolist(), t_nodes[1:].tolist()

        def advance(n):
            t = times[n]
            stepper.step(sizes[n], force_at and force_at(t), fixed_values and fixed_values(t))
        return stepper, advance

    title = (f"Newmark wave (beta = {values['newmark_beta']:g}, gamma = "
             f"{values['newmark_gamma']:g})")
    result = run_stepped_wave(values, axis, comm, "newmark", title, make_stepper,
                              {"beta": values["newmark_beta"], "gamma": values["newmark_gamma"]})
    result.report.update(solver_report(made[0].solvers()))
    made[0].destroy()
    return result
