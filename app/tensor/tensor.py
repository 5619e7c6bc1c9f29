"""PWR on the semi-discrete system, one time element after another: time apart from space.

The space-time Q_k solution of forms/wave.py is, on each time element, ``u = sum_j U_j(x)
phi_j(t)``: its equations are Kronecker sums of the spatial M, K (and C) with the small time
blocks of app/tensor/time_pencil.py (docs/tensor.md). The first element is a one-element first
slab of app/spacetime/slabs.py: its final test level carries ``a_final`` and the penalty
``(1/eps) W u_t(t0)``, ``W = M`` (the identity for ``penalty="identity"``, the ODE's option).
Every later element is a one-element slab of the weak hand-off, its first test level
completed by the earlier element's reaction ``L(phi_k) - a(u_h, phi_k)``. Each element's k x k
pencil (:class:`~app.tensor.time_pencil.FirstPencil`, the penalty row scaled by eps, and
:class:`~app.tensor.time_pencil.LaterPencil`) is diagonalized into k independent spatial solves,
set up once per element length; an ill-conditioned eigenbasis (above ``max_condition``), the
identity penalty or a damping matrix that is no combination of M and K is solved coupled.
Loads enter at the space-time form's Gauss points in t, Dirichlet data at the element's time
nodes; unknowns are DOF-major with the levels interleaved (:func:`app.algebra.decoupled.
kron_matrix` builds every block operator).
"""

import time
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.algebra.decoupled import DecoupledSolve, eliminate_interleaved, kron_matrix
from app.algebra.level_map import LevelMap
from app.algebra.solver import LinearSolver
from app.problems.semidiscrete import SemiDiscrete
from app.tensor.time_pencil import (
    ElementBlocks,
    FirstPencil,
    LaterPencil,
    lagrange_table,
    time_quadrature,
)

__all__ = ["MAX_CONDITION", "TensorPWR"]

MAX_CONDITION = 1e6  # above this eigenvector condition number an element is coupled
FIRST_RTOL = 1e-14  # an iterative first element's: its end slope's 1/h_first amplifies it


@dataclass
class _Element:
    """The operators of one element kind (``first`` or later) and length: the test ``rows``,
    the load's Gauss points and weights, ``known`` (minus the rows applied to level 0, and to
    every level's Dirichlet values where there are some), the new reaction's parts
    ``react0``, ``react_new`` (minus ``weights``: (matrix, the cell form's last test level,
    first, or its column sums, later)), the solve: ``coupled`` or ``decoupled``."""

    blocks: ElementBlocks
    rows: list
    load: tuple
    path: str
    known: PETSc.Mat | LevelMap = None
    react0: PETSc.Mat | LevelMap = None
    react_new: PETSc.Mat | LevelMap = None
    coupled: LinearSolver | None = None
    decoupled: DecoupledSolve | None = None
    pencil: LaterPencil | None = None
    end_slopes: np.ndarray = None
    weights: list = None
    first: bool = False


class TensorPWR:
    """State (u, v) of ``M u'' + C u' + K u = f`` advanced one PWR element of degree k at a
    time (:meth:`step`); the first step is the penalized first element.

    ``damping`` c says ``C = c M`` (folded into the time blocks of M), with
    ``stiffness_damping`` beta ``C = c M + beta K`` (Rayleigh's, folded into M's and K's
    blocks; either given: ``system.C`` is not used); ``v0_load`` is W v0
    (``int v v0 dx`` at the space-time form's facet quadrature; None: W times the nodal v0);
    ``load_points`` the Gauss points in t of the load; ``error(values, times)`` the spatial
    L2 errors of owned values (one column per time) at those times (None: no error).
    ``solver`` names an app.algebra.solver solver (``amg``: the later elements iterative to
    ``rtol``, the first one direct);
    ``max_condition`` (None: :data:`MAX_CONDITION`) bounds the eigenbasis's condition.

    A step works on PETSc vectors only (level 0, the new levels, the reaction: a few
    mat-vecs and the solves, as a Gauss-Legendre step); :attr:`levels` is made on request.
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
        self._cache, self._by_length = {}, {}
        self._fractions = np.linspace(0.0, 1.0, degree + 1)
        # level 0 of the last element, its end (the current u), the reaction; the new levels
        # 1..k and the right-hand side (interleaved, made with the first element), the
        # known levels under Dirichlet data
        self._start, self._end, self._r = (M.createVecRight() for _ in range(3))
        self._new = self._rhs = self._known = None
        self._u, self._v = M.createVecRight(), M.createVecRight()
        self._stepped = False
        self._slopes = None  # u_t at the end of the last element from its levels
        self._level_slopes = None  # phi_j'(s) at the nodes s = 1/k..1 (element_levels)
        self.t = self.h = 0.0
        self.later_path = self.first_path = self.first_solvers = self.condition = self.shifts = None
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
        # diagonal blocks for the solvers that do not pivot (app/spacetime/penalty.py: time_shift)
        rows = [k] + list(range(1, k)) if first else list(range(k))
        element = _Element(blocks, rows, blocks.load_weights(self.load_points),
                           "coupled", end_slopes=blocks.slopes(end=True), first=first)
        known = slice(None) if self.any_fixed else slice(0, 1)
        operator = LevelMap if first else kron_matrix  # used once: never assembled
        element.known = operator([(A, -block[rows, known]) for A, block in terms], M)
        self._reaction_operators(element, first, operator)
        pencil = None if self.system.C is not None and not self.folded else \
            LaterPencil(blocks) if not first else \
            FirstPencil(terms[0][1], terms[1][1], self.eps) if self.penalty == "mass" else None
        if pencil is not None and pencil.condition <= self.max_condition:
            element.path, element.pencil = "diagonalized", pencil
            element.decoupled = DecoupledSolve(  # the first: CG + Jacobi if it converges
                pencil, M, self.system.K, self.fixed, self.solver, min(self.rtol, FIRST_RTOL)
                if first else self.rtol, "jacobi" if first else None, self.system.product)
        else:  # coupled (no pencil, or a bad one): a direct solve
            A = kron_matrix([(X, block[np.ix_(rows, range(1, k + 1))]) for X, block in terms],
                            M)
            eliminate_interleaved(A, self.fixed, k)  # identity rows at the fixed DOFs
            direct = self.solver if self.solver != "amg" else \
                ("mumps" if self.comm.size > 1 else "petsc")
            element.coupled = LinearSolver(A, direct, checked=first)
        if self._new is None:
            self._vectors(element)
        if not first:
            self.later_path = element.path
            self.condition = None if pencil is None else pencil.condition
            self.shifts = None if pencil is None else pencil.shifts
            self.pencil_h = h
        self._cache[key] = element
        return element

    def _vectors(self, element: _Element) -> None:
        """The work vectors, and the maps between N and k N vectors (into row 0, out of level k)."""
        k, M = self.k, self.system.M
        self._rhs, self._new = element.known.createVecLeft(), element.known.createVecLeft()
        if self.any_fixed:  # levels 1..k are zero but at the fixed DOFs
            self._known = element.known.createVecRight()
            self._known.zeroEntries()
        self._into_row0 = kron_matrix([(None, np.eye(k, 1))], M)
        self._last_level = kron_matrix([(None, np.eye(1, k, k - 1))], M)

    def _reaction_operators(self, element: _Element, first: bool, operator) -> None:
        """``react0``, ``react_new`` (by ``operator``) of the reaction ``L(phi_k) - a(u_h,
        phi_k)``; after a later element (rows 0..k-1 hold) the balance ``int f dt + reaction
        - a(u_h, 1)``: the terms whose columns do not cancel (undamped, M's sum to zero)."""
        k, M = self.k, self.system.M
        cell = self._terms(element.blocks, False)
        weights = [(A, block[k] if first else block.sum(axis=0), np.abs(block).max())
                   for A, block in cell]
        weights = [(A, w) for A, w, scale in weights if np.abs(w).max() > 1e-12 * scale]
        element.react0 = operator([(A, -w[None, :1]) for A, w in weights], M)
        element.react_new = operator([(A, -w[None, 1:]) for A, w in weights], M)
        element.weights = weights

    def _release(self, element: _Element) -> None:
        """Free a coupled element's factor and operators, and forget it (built anew if asked)."""
        for cache in (self._cache, self._by_length):
            for key in [key for key, found in cache.items() if found is element]:
                del cache[key]
        (element.coupled or element.decoupled).destroy()
        for matrix in ([element.coupled.A] if element.coupled else []) + [
                element.known, element.react0, element.react_new]:
            matrix.destroy()
        element.coupled = element.decoupled = None

    def start(self, t0: float) -> None:
        """The initial state: u0 (the Dirichlet data at t0 on fixed DOFs, as the space-time
        path's conditions give them) and v0."""
        self.t = t0
        self._end.array[:] = self.system.u0
        if len(self.fixed_local):
            self._end.array[self.fixed_local] = self.system.fixed_values(t0)
        self._slopes, self._stepped = None, False

    def resume(self, t: float, u: np.ndarray, reaction: np.ndarray) -> None:
        """Continue at t from a state handed over (another mesh's): u and the reaction of the
        element before (the next step is a later one); v is ``system.v0`` until that step."""
        self.t = t
        self._end.array[:] = u
        self.reaction = reaction
        self._slopes, self._stepped = None, False

    @property
    def reaction(self) -> np.ndarray:
        """The weak hand-off's reaction of the last element (owned values, a copy)."""
        return self._r.array_r.copy()

    @reaction.setter
    def reaction(self, values) -> None:
        self._r.array[:] = values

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
        clock = time.perf_counter()
        element, k, n = self._element(h, first), self.k, self.n
        self._start, self._end = self._end, self._start  # level 0: the last element's end
        rhs, new = self._rhs, self._new
        if self.any_fixed:
            known = self._known.array.reshape(n, k + 1)
            known[:, 0] = self._start.array_r
            nodes = t * (1.0 - self._fractions) + (t + h) * self._fractions
            for j in range(1, k + 1):
                known[self.fixed_local, j] = self.system.fixed_values(nodes[j])
            element.known.mult(self._known, rhs)
        else:
            element.known.mult(self._start, rhs)
        loads = self._loads(element, t)
        if loads is not None:
            rhs.array[:] += loads[:, element.rows].ravel()
        self._into_row0.multAdd(self._penalty_data() if first else self._r, rhs, rhs)
        if len(self.fixed_local):
            rhs.array.reshape(n, k)[self.fixed_local] = 0.0
        self._solve(element, checked)
        if self.any_fixed:
            new.array.reshape(n, k)[self.fixed_local] = known[self.fixed_local, 1:]
        self._finish(element, loads, first, t + h)
        if first:  # once a run: its k N factor goes before a later element's is made
            self.initial_rate = self.levels @ element.blocks.slopes(end=False)  # u_h'(t0)
            self.first_path = element.path  # and what solved its systems (diagonalized)
            self.first_solvers = element.decoupled and list(element.decoupled.kinds)
            self._release(element)
        self.seconds.append(time.perf_counter() - clock)

    def take(self, t: float, h: float, levels: np.ndarray, reaction: np.ndarray) -> None:
        """The state after a later element from t to t + h whose levels 1..k ((n, k)) and
        reaction were solved elsewhere (app/tensor/window.py), as :meth:`step` leaves it."""
        element = self._element(h, first=False)
        self._start, self._end = self._end, self._start  # level 0: the last element's end
        self._new.array[:] = levels.ravel()
        self._r.array[:] = reaction
        self._last_level.mult(self._new, self._end)
        self.h, self.t, self._stepped = h, t + h, True
        self._slopes = element.end_slopes

    def _penalty_data(self) -> PETSc.Vec:
        """(1/eps) W v0 on the owned DOFs."""
        M = self.system.M
        if self.v0_load is None and self.penalty == "mass":
            self.v0_load, v0 = M.createVecLeft(), M.createVecRight()
            v0.array[:] = self.system.v0
            M.mult(v0, self.v0_load)
        data, given = M.createVecRight(), self.v0_load
        data.array[:] = np.asarray(self.system.v0 if given is None else given.array_r) / self.eps
        return data

    def _solve(self, element: _Element, checked: bool) -> None:
        """The new levels (zero at fixed DOFs) for the element's rows."""
        if element.coupled is not None:
            element.coupled.checked = checked or element.first
            element.coupled.solve(self._rhs, self._new)
        else:
            element.decoupled.solve(self._rhs, self._new, checked or element.first)

    def _finish(self, element: _Element, loads: np.ndarray, first: bool, t: float):
        """The element's reaction for the next element (the first one's replaces the
        state's, a later one's adds to it), u at t."""
        r = self._r
        if first:
            r.zeroEntries()
        element.react0.multAdd(self._start, r, r)
        element.react_new.multAdd(self._new, r, r)
        if loads is not None:
            r.array[:] += loads[:, -1] if first else loads.sum(axis=1)
        self._last_level.mult(self._new, self._end)
        self.h, self.t, self._stepped = element.blocks.h, t, True
        self._slopes = element.end_slopes

    @property
    def levels(self) -> np.ndarray:
        """The last element's levels 0..k (owned values, a column each; before a step
        only the last column, u, is set)."""
        U = np.zeros((self.n, self.k + 1))
        if self._stepped:
            U[:, 0] = self._start.array_r
            U[:, 1:] = self._new.array_r.reshape(self.n, self.k)
        else:
            U[:, -1] = self._end.array_r
        return U

    @property
    def u(self) -> PETSc.Vec:
        """u at the current time (a Vec of its own: the caller may keep or change it)."""
        self._end.copy(self._u)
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
        levels = self.levels
        V = levels @ (self._level_slopes / self.h)
        V[:, -1] = levels @ self._slopes  # the end slope, as :attr:`v` (after a step)
        return levels[:, 1:], V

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
        """Every spatial solver made (for app.algebra.solver.solver_report)."""
        return [solver for element in self._cache.values() for solver in
                [element.coupled] + (element.decoupled.solvers if element.decoupled else [])]

    def finite(self) -> bool:
        """Whether the state is finite on every rank (collective)."""
        vectors = [self._end, self._r] + ([self._start, self._new] if self._stepped else [])
        return self.comm.allreduce(all(bool(np.all(np.isfinite(w.array_r))) for w in vectors),
                                   op=MPI.LAND)

    def destroy(self) -> None:
        """Free the factors and the block operators."""
        for element in self._cache.values():
            if element.coupled is not None:
                element.coupled.destroy()
            if element.decoupled is not None:
                element.decoupled.destroy()
            for matrix in (element.known, element.react0, element.react_new):
                matrix.destroy()
        if self._new is not None:
            self._into_row0.destroy(), self._last_level.destroy()
