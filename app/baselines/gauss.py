"""Gauss-Legendre collocation in time, the baseline of order 2s a user would pick.

s-stage Gauss-Legendre (s = 1, 2, 3; A-stable, symplectic, order 2s at the steps) on the
first-order form ``u' = v, M v' = f - C v - K u`` of ``M u'' + C u' + K u = f(t)``, on the
same PETSc matrices as the Newmark baseline (app/baselines/newmark.py), serial or MPI-parallel.

With the Butcher matrix A, nodes c and weights b, the stage velocities V and stage
accelerations follow from the stage displacements U = 1 (x) u_n + Z, ``V = (A^-1 (x) I) Z / h``;
eliminating them leaves one system of sN unknowns, the stage increments Z:

    (I (x) M + h A (x) C + h^2 A^2 (x) K) Z = h c (x) M v_n - h^2 A c (x) K u_n + h^2 (A^2 (x) I) F

with F the force at the stage times t_n + c_i h. Then, with d = A^-T b,
``u_{n+1} = u_n + sum_i d_i Z_i`` and ``v_{n+1} = (-1)^s v_n + sum_i (A^-T d)_i Z_i / h``
(1 - d.1 = R(inf) = (-1)^s): no mass solve, and no loss of digits at small steps (the
increments, not the displacements, are solved for). The unknowns are DOF-major with the
stages interleaved, row ``p s + i`` for DOF p and stage i: each rank owns the contiguous rows
of its own DOFs, and the matrix has the sparsity of M with s x s blocks. It is factored once
per distinct step size. A Dirichlet DOF gets its stage displacements g(t_n + c_i h) and
u_{n+1} = g(t_{n+1}).
"""

from dataclasses import dataclass

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.algebra.decoupled import DecoupledSolve, eliminate_fixed, kron_matrix
from app.algebra.pencil import Pencil
from app.algebra.solver import LinearSolver, choose_solver, solver_report
from app.problems.results import WaveResult
from app.problems.semidiscrete import SemiDiscrete, ode_system, with_product
from app.problems.stepping import march_ode, run_stepped_wave

__all__ = ["GaussLegendre", "butcher_tableau", "gauss_ode", "run_gauss_wave"]

STAGES = (1, 2, 3)


def _lagrange(nodes, j):
    """Coefficients (highest power first) of the j-th Lagrange polynomial on the nodes."""
    coefficients = np.ones(1, dtype=nodes.dtype)
    for m, node in enumerate(nodes):
        if m != j:
            coefficients = np.convolve(coefficients, np.array([1, -node], dtype=nodes.dtype)) \
                / (nodes[j] - node)
    return coefficients


def collocation(stages: int):
    """(A, b, c, D) of s-stage Gauss-Legendre collocation, D = A^-1, in 80-bit precision.

    c are the Gauss points on [0, 1] in closed form, b their weights, ``A_ij = int_0^c_i l_j``
    with l_j the Lagrange polynomials on c, and ``D_ij = L_j'(c_i)`` with L_j those on
    (0, c): the derivative at the stages of the polynomial through (0, 0) and (c_j, Z_j),
    the inverse of A. Extended precision keeps the identities the steps rely on
    (1 - b.D 1 = (-1)^s, b_i A_ij + b_j A_ji = b_i b_j) to the last bit of a double.
    """
    L = np.longdouble
    r3, r15 = np.sqrt(L(3)), np.sqrt(L(15))
    offsets, weights = {1: ([L(0)], [L(1)]),
                        2: ([-r3 / 6, r3 / 6], [L(1) / 2, L(1) / 2]),
                        3: ([-r15 / 10, L(0), r15 / 10], [L(5) / 18, L(4) / 9, L(5) / 18])}[stages]
    c, b = L(1) / 2 + np.array(offsets, dtype=L), np.array(weights, dtype=L)
    A = np.array([[np.polyval(np.polyint(_lagrange(c, j)), c[i]) for j in range(stages)]
                  for i in range(stages)])
    with_zero = np.concatenate([np.zeros(1, dtype=L), c])
    D = np.array([[np.polyval(np.polyder(_lagrange(with_zero, j + 1)), c[i])
                   for j in range(stages)] for i in range(stages)])
    return A, b, c, D


def butcher_tableau(stages: int):
    """(A, b, c) of s-stage Gauss-Legendre collocation, as doubles (:func:`collocation`)."""
    return tuple(x.astype(float) for x in collocation(stages)[:3])


@dataclass
class _StepOperators:
    """What a step of one size needs: the factored stage matrix, the lifting matrix of the
    fixed columns, the right-hand side's matrices of u, v and each stage's force, and the
    update matrices of u and v from the stage increments."""

    solver: LinearSolver
    lift: PETSc.Mat | None
    of_u: PETSc.Mat
    of_v: PETSc.Mat
    of_force: list
    to_u: PETSc.Mat
    to_v: PETSc.Mat


class GaussLegendre:
    """State (u, v) of ``M u'' + C u' + K u = f(t)``, advanced by s-stage Gauss-Legendre
    collocation (:meth:`step`). The system's ``force_at`` and ``fixed_values`` are read at
    the stage times; ``solver`` is a direct solver of app.algebra.solver."""

    def __init__(self, system: SemiDiscrete, stages: int = 2, solver: str = "petsc",
                 damping: float | None = None, rtol: float = 1e-10, decoupled=None):
        if stages not in STAGES:
            raise ValueError(f"{stages} stages: Gauss-Legendre here has 1, 2 or 3")
        self.system, self.s, self.solver = system, stages, solver
        self.damping, self.rtol = damping, rtol
        self.decoupled = (solver == "amg" or system.product is not None) if decoupled is None \
            else decoupled
        A, b, c, D = collocation(stages)
        d = D.T @ b                                    # u_{n+1} = u_n + sum d_i Z_i
        e = D.T @ d                                    # v_{n+1} = r v_n + sum e_i Z_i / h
        self.r = float(1 - d.sum())                    # R(inf) = (-1)^s
        self.A, self.c, self.d, self.e = (x.astype(float) for x in (A, c, d, e))
        self.A2, self.Ac = (A @ A).astype(float), (A @ c).astype(float)
        M = system.M
        self.fixed = np.asarray(system.fixed, dtype=PETSc.IntType)
        self._fixed_local = (self.fixed - M.getOwnershipRange()[0]).astype(np.int32)
        self._stage_fixed = (self.fixed[:, None] * stages + np.arange(stages)).ravel() \
            .astype(PETSc.IntType)
        self._stage_fixed_local = (self._fixed_local[:, None] * stages
                                   + np.arange(stages)).ravel()
        self._factors = {}  # step size -> _StepOperators
        self.u, self.v = M.createVecRight(), M.createVecRight()
        self._rhs = self._z = self._g = self._lifted = None
        self.t = 0.0

    def _factored(self, h):
        """The operators of a step size (built and factored the first time it is met)."""
        key = float(f"{h:.12e}")
        if key not in self._factors:
            system, s, M = self.system, self.s, self.system.M
            terms = [(M, np.eye(s)), (system.K, h * h * self.A2)]
            if system.C is not None:
                terms.append((system.C, h * self.A))
            B = kron_matrix(terms, M)
            lift = eliminate_fixed(B, self._stage_fixed)
            forces = [kron_matrix([(None, h * h * self.A2[:, j:j + 1])], M)
                      for j in range(s)] if system.forced else []
            self._factors[key] = _StepOperators(
                self._stage_solver(B, h), lift,
                kron_matrix([(system.K, -h * h * self.Ac[:, None])], M),
                kron_matrix([(M, h * self.c[:, None])], M),
                forces,
                kron_matrix([(None, self.d[None, :])], M),
                kron_matrix([(None, self.e[None, :] / h)], M))
            if self._rhs is None:
                self._rhs, self._z = B.createVecLeft(), B.createVecRight()
            if lift is not None and self._g is None:
                self._g, self._lifted = lift.createVecRight(), lift.createVecLeft()
        return self._factors[key]

    def _stage_solver(self, B, h):
        """The stage system's solver: decoupled by the eigenvalues of A (the tensor path's
        app.algebra.decoupled.DecoupledSolve on the pencil ``(I + c h A) (x) M + h^2 A^2 (x) K``)
        where asked (``decoupled``, by default under amg and on a product grid, whose lines
        solve it: app/algebra/separable.py) and the damping is none or
        ``C = c M``, else B factored coupled (a direct solver). The coupled factor keeps the
        energy of an undamped run to round-off (1e-15 a step); the decoupled solve to the
        eigenbasis's round-off (measured 1e-14 a step for s = 3)."""
        system = self.system
        if self.decoupled and (system.C is None or self.damping is not None):
            P = np.eye(self.s) + h * (self.damping or 0.0) * self.A
            return DecoupledSolve(Pencil(P, h * h * self.A2), system.M, system.K, self.fixed,
                                  self.solver, self.rtol, product=system.product)
        comm = system.M.getComm().tompi4py()
        direct = self.solver if self.solver != "amg" else ("mumps" if comm.size > 1 else "petsc")
        return LinearSolver(B, direct, checked=False)

    def solvers(self) -> list:
        """Every spatial solver made (for app.algebra.solver.solver_report)."""
        return [linear for step in self._factors.values() for linear in
                (step.solver.solvers if isinstance(step.solver, DecoupledSolve)
                 else [step.solver])]

    def start(self, t0, u0, v0):
        """Set the initial state (u0, v0) at t0."""
        self.t = t0
        self.u.array[:], self.v.array[:] = u0, v0

    def step(self, t, h, checked=False):
        """Advance from t to t + h; ``checked`` checks this step's solve (residual).

        A step is mat-vecs and one forward/back substitution: rhs = R_v v + R_u u + sum_j
        R_j f(t + c_j h), then the stage increments Z, then u += D Z and v = r v + E Z.
        """
        step = self._factored(h)
        system, rhs, z = self.system, self._rhs, self._z
        step.of_v.mult(self.v, rhs)
        step.of_u.multAdd(self.u, rhs, rhs)
        for j, of_force in enumerate(step.of_force):
            of_force.multAdd(system.force_at(t + self.c[j] * h), rhs, rhs)
        if step.lift is not None:
            u_fixed = self.u.array_r[self._fixed_local]
            stage = np.stack([system.fixed_values(t + c * h) - u_fixed for c in self.c],
                             axis=-1).ravel()
            self._g.array[:] = stage
            step.lift.mult(self._g, self._lifted)
            rhs.axpy(-1.0, self._lifted)
            rhs.array[self._stage_fixed_local] = stage
        self._solve(step.solver, rhs, z, checked)
        step.to_u.multAdd(z, self.u, self.u)
        self.v.scale(self.r)
        step.to_v.multAdd(z, self.v, self.v)
        if step.lift is not None:
            self.u.array[self._fixed_local] = system.fixed_values(t + h)  # exactly
        self.t = t + h

    def _solve(self, solver, rhs, z, checked):
        """The stage increments z: coupled, or decoupled on the free DOFs (the fixed ones'
        increments are the right-hand side's entries there)."""
        if not isinstance(solver, DecoupledSolve):
            solver.checked = checked
            solver.solve(rhs, z)
            return
        known = rhs.array_r[self._stage_fixed_local].copy()
        rhs.array[self._stage_fixed_local] = 0.0
        solver.solve(rhs, z, checked)
        z.array[self._stage_fixed_local] = known

    def destroy(self) -> None:
        """Free the factors and the step operators: a dropped solver's factor is not
        given back otherwise (44 MB a run of 4753 Q2 positions, measured)."""
        for step in self._factors.values():
            step.solver.destroy()
            if isinstance(step.solver, LinearSolver):
                step.solver.A.destroy()
            for matrix in (step.lift, step.of_u, step.of_v, *step.of_force, step.to_u,
                           step.to_v):
                if matrix is not None:
                    matrix.destroy()
        self._factors = {}

    def finite(self):
        """Whether the state is finite on every rank (collective)."""
        comm = self.system.M.getComm().tompi4py()
        return comm.allreduce(bool(np.all(np.isfinite(self.u.array_r))
                                   and np.all(np.isfinite(self.v.array_r))), op=MPI.LAND)


def gauss_ode(problem, dt: float, t_end: float, stages: int = 2):
    """Integrate an :class:`app.spacetime.ode.Oscillator` on [0, t_end] in steps of dt (the last
    shortened to end at t_end); returns (t, u, v) as app.baselines.newmark.newmark_ode does, on
    every rank alike."""
    stepper = GaussLegendre(ode_system(problem), stages)
    stepper.start(0.0, problem.u0, problem.v0)
    return march_ode(stepper, lambda t, h: stepper.step(t, h), dt, t_end)


def run_gauss_wave(values, axis, comm) -> WaveResult:
    """The wave equation by P_k in x (Q_k in x, y) and Gauss-Legendre in t: ``--method
    gauss``, stepping through the vertices of the time axis; s = ``--stages``, by default
    the degree."""
    t_nodes = axis.nodes
    stages = values["stages"] or values["degree"]
    steps, made = len(t_nodes) - 1, []

    def make_stepper(system):
        with_product(system, values, comm)
        stepper = GaussLegendre(system, stages,
                                choose_solver(values["solver"], comm.size, stepping=True,
                                              size=system.M.getSize()[0],
                                              dimension=system.V.mesh.topology.dim),
                                damping=values["damping"] or None, rtol=values["solver_rtol"])
        made.append(stepper)
        stepper.start(t_nodes[0], system.u0, system.v0)

        def advance(n):  # the last step's solve is checked: a wrong factor cannot pass
            stepper.step(t_nodes[n], t_nodes[n + 1] - t_nodes[n], checked=n == steps - 1)
        return stepper, advance

    result = run_stepped_wave(values, axis, comm, "gauss", f"Gauss-Legendre wave ({stages} "
                              f"stages)", make_stepper, {"stages": stages})
    result.report.update(solver_report(made[0].solvers()))
    made[0].destroy()
    return result
