"""PWR on the semi-discrete system, one time element after another: time apart from space.

The space-time Q_k solution of forms/wave.py is, on each time element, ``u = sum_j U_j(x)
phi_j(t)`` with P_k (Q_k) values U_j in space: its equations are Kronecker sums of the
spatial M, K (and C) with the small time blocks of app/time_pencil.py. The first element
is solved coupled (k N unknowns), as a one-element first slab of app/slabs.py: its final
test level carries ``a_final`` and the penalty ``(1/eps) W u_t(t0)`` with ``W = M`` (the
end-facet mass of the space-time form; the identity for ``penalty="identity"``, as the
ODE's option). Every later element is a one-element slab of the weak hand-off: the
equations of its first k test levels, the first completed by the earlier element's
reaction ``L(phi_k) - a(u_h, phi_k)`` (one mat-vec), which equals the whole-domain
equations at that vertex. Diagonalizing the k x k pencil (:class:`app.time_pencil.LaterPencil`)
turns a later element into k independent spatial solves, factored once per element
length; an ill-conditioned eigenbasis (above ``max_condition``) or a damping matrix that
is no combination of M and K takes the coupled solve instead.

Loads enter at the element's Gauss points in t, as many as the space-time form's own
quadrature has (so the loads agree to round-off); Dirichlet data are the values at the
element's time nodes. Unknowns are DOF-major with the levels interleaved, as in
app/gauss.py, whose :func:`app.decoupled.kron_matrix` builds every block operator here.
"""

import time
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.decoupled import DecoupledSolve, eliminate_interleaved, kron_matrix
from app.semidiscrete import SemiDiscrete
from app.solver import LinearSolver
from app.time_pencil import ElementBlocks, LaterPencil, lagrange_table, time_quadrature

__all__ = ["MAX_CONDITION", "TensorPWR"]

MAX_CONDITION = 1e6  # above this eigenvector condition number a later element is coupled


@dataclass
class _Element:
    """The operators of one element kind (first or later) and length: its ``terms``
    (spatial matrix, time block), the test ``rows``, the load's Gauss points and weights,
    the right-hand side's matrix ``known`` of the known levels (the first, and every
    level's Dirichlet values where there are some), the reaction: ``react`` (the
    cell form's last test level, the first element) or ``balance`` (the column sums of
    the cell blocks, later elements), and the solve: ``coupled`` (one LinearSolver) or
    ``decoupled`` (the pencil's solves, app.time_pencil.DecoupledSolve)."""

    blocks: ElementBlocks
    terms: list
    rows: list
    load: tuple
    path: str
    known: PETSc.Mat = None
    react: PETSc.Mat | None = None
    balance: list = field(default_factory=list)
    coupled: LinearSolver | None = None
    decoupled: DecoupledSolve | None = None
    pencil: LaterPencil | None = None


class TensorPWR:
    """State (u, v) of ``M u'' + C u' + K u = f`` advanced one PWR element of degree k at a
    time (:meth:`step`); the first step is the penalized first element.

    ``damping`` c says ``C = c M`` (folded into the time blocks of M), with
    ``stiffness_damping`` beta ``C = c M + beta K`` (Rayleigh's, folded into M's and K's
    blocks; either given: ``system.C`` is not used); ``v0_load`` is W v0
    (``int v v0 dx`` at the space-time form's facet quadrature; None: W times the nodal v0);
    ``load_points`` the Gauss points in t of the load; ``error(values, times)`` the spatial
    L2 errors of owned values (one column per time) at those times (None: no error).
    ``solver`` names an app.solver solver (``amg``: the later elements iterative to
    ``rtol``, the first one direct);
    ``max_condition`` (None: :data:`MAX_CONDITION`) bounds the eigenbasis's condition.
    """

    def __init__(self, system: SemiDiscrete, degree: int, eps: float, stabilized=False,
                 damping=None, solver="petsc", penalty="mass", v0_load=None, load_points=None,
                 error=None, max_condition=None, rtol=1e-10, stiffness_damping=None):
        self.system, self.k, self.eps, self.stabilized = system, degree, eps, stabilized
        self.rtol = rtol
        self.damping, self.solver, self.penalty = damping, solver, penalty
        self.stiffness_damping = stiffness_damping
        self.folded = damping is not None or stiffness_damping is not None
        self.max_condition = MAX_CONDITION if max_condition is None else max_condition
        self.error = error
        self._error_rule = None  # (times in [0, 1], weights, level table) of l2_squared
        self.load_points = load_points or degree + 1
        M = system.M
        self.comm = M.getComm().tompi4py()
        self.first_dof = M.getOwnershipRange()[0]
        self.fixed = np.asarray(system.fixed, dtype=PETSc.IntType)
        self.fixed_local = (self.fixed - self.first_dof).astype(np.int32)
        self.any_fixed = self.comm.allreduce(len(self.fixed)) > 0
        self.n = M.getLocalSize()[0]
        self.v0_load = v0_load
        self._cache, self._by_length, self._vecs, self._x, self._y = {}, {}, {}, None, None
        self._fractions = np.linspace(0.0, 1.0, degree + 1)
        self._u, self._v = M.createVecRight(), M.createVecRight()
        self._slopes = None  # u_t at the end of the last element from its levels
        self._level_slopes = None  # phi_j'(s) at the nodes s = 1/k..1 (element_levels)
        self.levels = np.zeros((self.n, degree + 1))
        self.reaction = np.zeros(self.n)
        self.t = self.h = 0.0
        self.later_path, self.condition, self.shifts = None, None, None
        self.initial_rate, self.pencil_h, self.seconds = None, None, []

    def _terms(self, blocks: ElementBlocks, first: bool) -> list:
        """(spatial matrix or None for the identity, (k + 1) x (k + 1) time block) pairs of
        the element's equations; ``first`` adds a_final and the penalty to the last row."""
        system, k = self.system, self.k
        of_m = blocks.of_m.copy()
        terms = [(system.K, blocks.of_k)]
        if system.C is not None and not self.folded:
            terms.append((system.C, blocks.of_c))
        if first:
            of_m[k] += blocks.slopes(end=True)  # a_final: int v u_t at the element's end
            penalty = np.zeros_like(of_m)
            penalty[k] = blocks.slopes(end=False) / self.eps  # (1/eps) W u_t(t0)
            if self.penalty == "mass":
                of_m += penalty
            else:
                terms.append((None, penalty))
        return [(system.M, of_m)] + terms

    def _element(self, h: float, first: bool) -> _Element:
        """The operators of an element (built and factored the first time it is met; an
        equispaced axis's lengths differ in a few ulps: 12 digits name a length)."""
        found = self._by_length.get((first, h))
        if found is not None:
            return found
        key = (first, float(f"{h:.12e}"))
        if key in self._cache:
            self._by_length[first, h] = self._cache[key]
            return self._cache[key]
        k, M = self.k, self.system.M
        blocks = ElementBlocks(k, h, self.stabilized, self.damping, self.stiffness_damping)
        terms = self._terms(blocks, first)
        # the row of test level m settles level m + 1, the penalty's row level 1: positive
        # diagonal blocks for the solvers that do not pivot (app/penalty.py: time_shift)
        rows = [k] + list(range(1, k)) if first else list(range(k))
        element = _Element(blocks, terms, rows, blocks.load_weights(self.load_points),
                           "penalized" if first else "coupled")
        known = slice(None) if self.any_fixed else slice(0, 1)
        element.known = kron_matrix([(A, block[rows, known]) for A, block in terms], M)
        cell = self._terms(blocks, False)
        if first:
            element.react = kron_matrix([(A, block[k:k + 1, :]) for A, block in cell], M)
        else:  # sum_i a(u, phi_i) = a(u, 1): one mat-vec a term whose columns do not cancel
            element.balance = [(A, block.sum(axis=0)) for A, block in cell
                               if np.abs(block.sum(axis=0)).max() > 1e-12 * np.abs(block).max()]
        pencil = None if first or (self.system.C is not None and not self.folded) \
            else LaterPencil(blocks)
        if pencil is not None and pencil.condition <= self.max_condition:
            element.path, element.pencil = "diagonalized", pencil
            element.decoupled = DecoupledSolve(pencil, M, self.system.K, self.fixed,
                                               self.solver, self.rtol)
        else:  # coupled (the penalized first element, or no pencil): a direct solve
            A = kron_matrix([(X, block[np.ix_(rows, range(1, k + 1))]) for X, block in terms],
                            M)
            self._eliminate(A, k)
            direct = self.solver if self.solver != "amg" else \
                ("mumps" if self.comm.size > 1 else "petsc")
            element.coupled = LinearSolver(A, direct, checked=first)
        if not first:
            self.later_path = element.path
            self.condition = None if pencil is None else pencil.condition
            self.shifts = None if pencil is None else pencil.shifts
            self.pencil_h = h
        self._cache[key] = element
        return element

    def _release(self, element: _Element) -> None:
        """Free a coupled element's factor, operators and work vectors, and forget it (a
        later request builds it anew)."""
        for cache in (self._cache, self._by_length):
            for key in [key for key, found in cache.items() if found is element]:
                del cache[key]
        matrices = (element.coupled.A, element.known, element.react)
        for key in [key for key in self._vecs if key[0] in map(id, (element.coupled,
                                                                    *matrices))]:
            self._vecs.pop(key).destroy()
        element.coupled.destroy()
        for matrix in matrices:
            if matrix is not None:
                matrix.destroy()
        element.coupled = None

    def _eliminate(self, A: PETSc.Mat, size: int) -> None:
        """Identity rows and columns of A at the fixed DOFs' ``size`` interleaved entries."""
        eliminate_interleaved(A, self.fixed, size)

    def _vec(self, key, matrix: PETSc.Mat, right: bool) -> PETSc.Vec:
        """A work vector of a matrix's layout, made once per (key, side)."""
        if (key, right) not in self._vecs:
            self._vecs[key, right] = matrix.createVecRight() if right \
                else matrix.createVecLeft()
        return self._vecs[key, right]

    def start(self, t0: float) -> None:
        """The initial state: u0 (the Dirichlet data at t0 on fixed DOFs, as the space-time
        path's boundary conditions give them there) and v0."""
        self.t = t0
        self.levels[:, -1] = self.system.u0
        if len(self.fixed_local):
            self.levels[self.fixed_local, -1] = self.system.fixed_values(t0)
        self._slopes = None

    def resume(self, t: float, u: np.ndarray, reaction: np.ndarray) -> None:
        """Continue at t from a state handed over (another mesh's): the displacement u and
        the reaction of the element before (the next step is a later element); v is then
        ``system.v0`` until that step."""
        self.t = t
        self.levels[:, -1] = u
        self.reaction = np.array(reaction, dtype=float)
        self._slopes = None

    def _loads(self, element: _Element, t: float) -> np.ndarray:
        """``L_i = int phi_i f dt`` over the element's test levels: shape (n, k + 1), or
        None without a load."""
        if not self.system.forced:
            return None
        s, weights = element.load
        h = element.blocks.h
        F = np.column_stack([self.system.force_at(t + q * h).array_r.copy() for q in s])
        return F @ weights.T

    def step(self, t: float, h: float, first: bool = False, checked: bool = False) -> None:
        """Advance from t to t + h by one element (the penalized first one with ``first``);
        ``checked`` checks this element's spatial solves (backward error). Its wall time,
        factorizations included, is appended to ``seconds``."""
        start = time.perf_counter()
        element, k = self._element(h, first), self.k
        U = np.zeros((self.n, k + 1))
        U[:, 0] = self.levels[:, -1]
        if len(self.fixed_local):
            nodes = t * (1.0 - self._fractions) + (t + h) * self._fractions
            for j in range(1, k + 1):
                U[self.fixed_local, j] = self.system.fixed_values(nodes[j])
        loads = self._loads(element, t)
        rhs = -self._known_terms(element, U)
        if loads is not None:
            rhs += loads[:, element.rows]
        if first:
            rhs[:, 0] += self._penalty_data()  # the penalty's row, test level k
        else:
            rhs[:, 0] += self.reaction
        rhs[self.fixed_local] = 0.0
        U[:, 1:] += self._solve(element, rhs, checked)
        if first:
            self.initial_rate = U @ element.blocks.slopes(end=False)  # u_h'(t0)
        self._finish(element, U, loads, t + h)
        if first:  # once a run: its k N factor goes before a later element's is made
            self._release(element)
        self.seconds.append(time.perf_counter() - start)

    def _apply(self, A: PETSc.Mat | None, x: np.ndarray) -> np.ndarray:
        """A x for owned values x (A None: the identity)."""
        if A is None:
            return x.copy()
        if self._x is None:
            self._x, self._y = A.createVecRight(), A.createVecLeft()
        self._x.array[:] = x
        A.mult(self._x, self._y)
        return self._y.array_r.copy()

    def _known_terms(self, element: _Element, U: np.ndarray) -> np.ndarray:
        """The element's rows applied to the known values (n x k): level 0, and the
        Dirichlet values of every level where there are some (one mat-vec)."""
        known = self._vec(id(element.known), element.known, True)
        known.array[:] = (U if self.any_fixed else U[:, 0]).ravel()
        lifted = self._vec(id(element.known), element.known, False)
        element.known.mult(known, lifted)
        return lifted.array_r.reshape(self.n, self.k)

    def _penalty_data(self) -> np.ndarray:
        """(1/eps) W v0 on the owned DOFs."""
        if self.v0_load is None and self.penalty == "mass":
            self.v0_load = self.system.M.createVecLeft()
            v0 = self.system.M.createVecRight()
            v0.array[:] = self.system.v0
            self.system.M.mult(v0, self.v0_load)
        data = self.system.v0 if self.v0_load is None else self.v0_load.array_r
        return np.asarray(data) / self.eps

    def _solve(self, element: _Element, rhs: np.ndarray, checked: bool) -> np.ndarray:
        """The free part of U_1..U_k (n x k; zero at fixed DOFs) for the element's rows."""
        if element.coupled is not None:
            b, x = self._vec(id(element.coupled), element.coupled.A, False), \
                self._vec(id(element.coupled), element.coupled.A, True)
            b.array[:] = rhs.ravel()
            element.coupled.checked = checked or element.path == "penalized"
            element.coupled.solve(b, x)
            return x.array_r.reshape(self.n, self.k).copy()
        return element.decoupled.solve(rhs, checked)

    def _finish(self, element: _Element, U: np.ndarray, loads: np.ndarray, t: float):
        """Keep the element's levels, its reaction for the next element, u and v at t.

        The reaction is ``L(phi_k) - a(u_h, phi_k)``. After a later element, whose rows
        0..k-1 hold (the first completed by the earlier reaction), it is the element's
        balance ``int f dt + reaction - a(u_h, 1)`` (sum_i phi_i = 1): one K mat-vec
        undamped, as the columns of the M block sum to zero."""
        if element.react is None:
            self.reaction = self.reaction - sum(self._apply(A, U @ weights)
                                                for A, weights in element.balance)
            if loads is not None:
                self.reaction += loads.sum(axis=1)
        else:
            react = element.react
            levels = self._vec(id(react), react, True)
            levels.array[:] = U.ravel()
            out = self._vec(id(react), react, False)
            react.mult(levels, out)
            self.reaction = -out.array_r if loads is None else loads[:, -1] - out.array_r
        self.levels, self.h, self.t = U, element.blocks.h, t
        self._slopes = element.blocks.slopes(end=True)

    @property
    def u(self) -> PETSc.Vec:
        """u at the current time (a Vec filled on request: a step does not need it)."""
        self._u.array[:] = self.levels[:, -1]
        return self._u

    @property
    def v(self) -> PETSc.Vec:
        """u_h' at the current time: v0 at the start, then the last element's end slope."""
        self._v.array[:] = self.system.v0 if self._slopes is None else \
            self.levels @ self._slopes
        return self._v

    def element_levels(self) -> tuple:
        """(u, v) at the last element's new levels 1..k (owned values, a column each): v
        the derivative of the element's polynomial there, at the end :attr:`v` itself."""
        if self._level_slopes is None:
            nodes = np.linspace(0.0, 1.0, self.k + 1)
            self._level_slopes = lagrange_table(self.k, nodes[1:], 1).T
        V = self.levels @ (self._level_slopes / self.h)
        V[:, -1] = self.v.array_r
        return self.levels[:, 1:], V

    def l2_squared(self) -> float:
        """int over the last element of ||u_h - u||^2 dt, at k + 3 Gauss points in t: the
        space-time L2 error measure's rule (quadrature degree 2k + 4)."""
        if self._error_rule is None:
            s, w = time_quadrature(self.k + 3)
            self._error_rule = s, w, lagrange_table(self.k, s).T
        s, w, table = self._error_rule
        errors = np.asarray(self.error(self.levels @ table, self.t - self.h + s * self.h))
        return float(self.h * np.dot(w, errors**2))

    def solvers(self) -> list:
        """Every spatial solver made (for app.solver.solver_report)."""
        return [solver for element in self._cache.values() for solver in
                [element.coupled] + (element.decoupled.solvers if element.decoupled else [])]

    def finite(self) -> bool:
        """Whether the state is finite on every rank (collective)."""
        return self.comm.allreduce(bool(np.all(np.isfinite(self.levels))), op=MPI.LAND)

    def destroy(self) -> None:
        """Free the factors and the block operators."""
        for element in self._cache.values():
            if element.coupled is not None:
                element.coupled.destroy()
            if element.decoupled is not None:
                element.decoupled.destroy()
            for matrix in (element.known, element.react):
                if matrix is not None:
                    matrix.destroy()
