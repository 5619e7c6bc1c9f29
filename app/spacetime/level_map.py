"""A reused one-element slab of the weak hand-off as one linear map of its hand-off state.

A one-element continuation slab of Q_k has the unknowns U_1..U_k (its levels after the
first) and hands on U_k and its reaction r = -a(u_h, v_k) at the final-level test
functions. Without sources and Dirichlet ends its equations (app/spacetime/system.py, continuation)
are, in blocks A[m, j] of the assembled ``a`` (test level m, trial level j)::

    sum_{j>=1} A[m, j] U_j           = -A[m, 0] U_0 + [m == 0] r_prev   (m = 0..k-1)
    sum_{j>=1} A[k, j] U_j + r        = -A[k, 0] U_0

With the state x = (U_1, .., U_k, r) this is B x_new = G x_old: the right-hand side is
one MatMult of the previous state, the slab one forward/back substitution with the kept
factor of B. The unknowns are position-major (the k + 1 slots of a position side by side),
so B is banded and PETSc's LU in natural order factors it without fill outside the band;
row slot m holds the equation of test level m (the time-shifted order of app/spacetime/penalty.py).

Serial only (the caller falls back to the general path under MPI). Every answer is still
checked, cheaply: the componentwise backward error of the first step, every
``check_every`` steps and of the last step.
"""

import numpy as np
from petsc4py import PETSc

from app.algebra.solver import LinearSolver
from app.common.errors import SolveError
from app.spacetime.columns import TimeColumns

__all__ = ["LevelMap"]

CHECK_EVERY = 64


def _aij(size, rows, cols, values):
    """A sequential AIJ matrix from (row, col, value) triplets without repeats."""
    order = np.lexsort((cols, rows))
    rows, cols, values = rows[order], cols[order], values[order]
    indptr = np.zeros(size + 1, dtype=PETSc.IntType)
    np.add.at(indptr, rows + 1, 1)
    indptr = np.cumsum(indptr).astype(PETSc.IntType)
    M = PETSc.Mat().createAIJ((size, size), csr=(indptr, cols.astype(PETSc.IntType), values),
                              comm=PETSc.COMM_SELF)
    M.assemble()
    return M


class LevelMap:
    """``x <- B^-1 G x`` for the reused one-element slabs of one shape (serial)."""

    def __init__(self, a_matrix: PETSc.Mat, columns: TimeColumns,
                 tolerance: float = 1e-8, check_every: int = CHECK_EVERY):
        levels, n, _ = columns.shape
        self.k, self.n, self.check_every = levels - 1, n, check_every
        k, slots = self.k, self.k + 1
        indptr, indices, data = a_matrix.getValuesCSR()
        rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        grid = columns.owned_grid
        row_level, row_pos = np.divmod(grid[rows], n)
        col_level, col_pos = np.divmod(grid[indices], n)
        inner, ident = col_level > 0, np.arange(n)
        # B: trial level j >= 1 in slot j - 1, the reaction in slot k; row slot = test level
        B_rows = np.concatenate([row_pos[inner] * slots + row_level[inner], ident * slots + k])
        B_cols = np.concatenate([col_pos[inner] * slots + col_level[inner] - 1,
                                 ident * slots + k])
        B = _aij(slots * n, B_rows, B_cols, np.concatenate([data[inner], np.ones(n)]))
        # G: U_0 (the earlier slab's U_k, slot k - 1) and r_prev (slot k) into the rows
        edge = ~inner
        G_rows = np.concatenate([row_pos[edge] * slots + row_level[edge], ident * slots])
        G_cols = np.concatenate([col_pos[edge] * slots + k - 1, ident * slots + k])
        self.G = _aij(slots * n, G_rows, G_cols, np.concatenate([-data[edge], np.ones(n)]))
        self.solver = LinearSolver(B, "petsc", {"pc_factor_mat_ordering_type": "natural"},
                                   tolerance=tolerance, checked=False)
        self.B, self._solve = B, self.solver.bare()
        self.x, self.b = B.createVecRight(), B.createVecLeft()
        self.steps = self._checked = 0
        # the owned DOFs' places in (state, U_0): level 0 from U_0, level l in slot l - 1
        level, position, _ = columns.owned_grid_parts()
        self._fill = np.where(level == 0, slots * n + position, position * slots + level - 1)
        self._values = np.zeros(slots * n + n)

    def start(self, displacement, reaction):
        """Take the hand-off (U_k and r over the positions, shape (n, 1)) of a general slab."""
        state = self.x.getArray().reshape(self.n, self.k + 1)
        state[:, self.k - 1], state[:, self.k] = displacement[:, 0], reaction[:, 0]

    def state(self):
        """The hand-off of the last slab: (U_k, r) over the positions, shape (n, 1) each."""
        self.check()
        state = self.x.getArray(readonly=True).reshape(self.n, self.k + 1)
        return state[:, self.k - 1:self.k].copy(), state[:, self.k:].copy()

    def advance(self, count: int = 1):
        """Solve ``count`` slabs one after another (checked every ``check_every`` steps)."""
        mult, solve, x, b = self.G.mult, self._solve, self.x, self.b
        while count > 0:
            todo = 1 if not self.steps else \
                min(count, self.check_every - self.steps % self.check_every)
            for _ in range(todo):
                mult(x, b)
                solve(b, x)
            self.steps += todo
            count -= todo
            if self.steps == 1 or self.steps % self.check_every == 0:
                self.check()

    def check(self):
        """Raise SolveError unless the last step's answer satisfies its system."""
        if self._checked == self.steps or not self.steps:
            return
        error = self.solver.backward_error(self.b, self.x)
        if not error <= self.solver.tolerance:
            raise SolveError(f"a slab does not satisfy its system: backward error {error:.2e}"
                             f" > {self.solver.tolerance:.0e} (slab step {self.steps})")
        self._checked = self.steps

    def solution_into(self, uh, initial):
        """The last slab as the Function uh, from the state and its U_0 (shape (n,))."""
        values = self._values
        values[:-self.n] = self.x.getArray(readonly=True)
        values[-self.n:] = initial
        uh.x.array[:len(self._fill)] = values[self._fill]
        uh.x.scatter_forward()
        return uh

    def displacement(self):
        """A copy of U_k over the positions (the next slab's U_0)."""
        return self.x.getArray(readonly=True).reshape(self.n, self.k + 1)[:, self.k - 1].copy()

    def destroy(self):
        self.solver.destroy()
        for obj in (self.B, self.G, self.x, self.b):
            obj.destroy()
