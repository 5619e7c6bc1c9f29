"""Newmark-beta time stepping, the baseline the paper compares against.

Average acceleration (trapezoidal rule) by default: beta = 1/4, gamma = 1/2. Written on
PETSc matrices and vectors so the same stepper serves a small ODE system and a
semi-discrete wave equation. The effective matrix ``M + gamma dt C + beta dt^2 K`` is
factored once; a step is three mat-vecs and one forward/back solve.
"""

import numpy as np
from petsc4py import PETSc

from app.solver import LinearSolver


class Newmark:
    """State (u, v, a) of ``M u'' + C u' + K u = f(t)``, advanced by :meth:`step`."""

    def __init__(self, M, K, dt, C=None, beta=0.25, gamma=0.5, solver="petsc"):
        if not dt > 0:
            raise ValueError("the Newmark step must be positive")
        self.M, self.K, self.C = M, K, C
        self.dt, self.beta, self.gamma = dt, beta, gamma
        effective = M.copy()
        effective.axpy(beta * dt * dt, K, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        if C is not None:
            effective.axpy(gamma * dt, C, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        self._effective = LinearSolver(effective, solver)
        self._mass = LinearSolver(M, solver)
        self.u, self.v, self.a = M.createVecRight(), M.createVecRight(), M.createVecRight()
        self._rhs, self._work = M.createVecLeft(), M.createVecRight()
        self.t = 0.0

    def start(self, t0, u0, v0, f0=None):
        """Set the initial state; the initial acceleration solves M a0 = f0 - C v0 - K u0."""
        self.t = t0
        self.u.array[:], self.v.array[:] = u0, v0
        self._residual_force(f0, self.u, self.v)
        self._mass.solve(self._rhs, self.a)

    def step(self, f_next=None):
        """Advance one step to t + dt; ``f_next`` is f(t + dt) (a PETSc Vec) or None."""
        dt, beta, gamma = self.dt, self.beta, self.gamma
        u_pred = self.u.copy()
        u_pred.axpy(dt, self.v)
        u_pred.axpy((0.5 - beta) * dt * dt, self.a)
        v_pred = self.v.copy()
        v_pred.axpy((1.0 - gamma) * dt, self.a)
        self._residual_force(f_next, u_pred, v_pred)
        self._effective.solve(self._rhs, self.a)
        u_pred.axpy(beta * dt * dt, self.a)
        v_pred.axpy(gamma * dt, self.a)
        self.u, self.v = u_pred, v_pred
        self.t += dt

    def _residual_force(self, f, u, v):
        """rhs = f - C v - K u."""
        self.K.mult(u, self._rhs)
        self._rhs.scale(-1.0)
        if self.C is not None:
            self.C.mult(v, self._work)
            self._rhs.axpy(-1.0, self._work)
        if f is not None:
            self._rhs.axpy(1.0, f)


def newmark_ode(problem, dt, t_end, beta=0.25, gamma=0.5):
    """Integrate an :class:`app.ode.Oscillator` on [0, t_end]; the last step may overshoot.

    Returns (t, u, v) with shapes (steps + 1,), (steps + 1, n), (steps + 1, n). Runs on
    every rank alike (the system is small), so no gathering is needed.
    """
    from mpi4py import MPI

    def matrix(dense):
        A = PETSc.Mat().createDense(dense.shape, array=np.array(dense, dtype=float),
                                    comm=MPI.COMM_SELF)
        A.assemble()
        return A

    M, K = matrix(problem.M), matrix(problem.K)
    C = matrix(problem.C) if problem.damped else None
    stepper = Newmark(M, K, dt, C=C, beta=beta, gamma=gamma)
    steps = int(np.ceil(t_end / dt - 1e-9))
    force = M.createVecLeft() if problem.forced else None

    def force_at(t):
        if force is not None:
            force.array[:] = problem.force_values(t)[0]
        return force

    stepper.start(0.0, problem.u0, problem.v0, force_at(0.0))
    times, us, vs = [0.0], [stepper.u.array.copy()], [stepper.v.array.copy()]
    for i in range(1, steps + 1):
        stepper.step(force_at(i * dt))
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
