"""A Kronecker-structured system ``P (x) M + Q (x) K`` solved through its time pencil
(:class:`app.algebra.pencil.Pencil`): shared by the tensor path's later
elements (app/tensor/tensor.py) and Gauss-Legendre's stage systems (app/baselines/gauss.py), so both
use the same spatial solvers, direct or iterative (app/algebra/amg.py).

Unknowns are DOF-major with the levels (stages) interleaved, row ``p s + i`` for DOF p and
level i: each rank owns the contiguous rows of its own DOFs, and a block operator has the
sparsity of M with s x s blocks (:func:`kron_matrix`).
"""

import numpy as np
from petsc4py import PETSc

from app.algebra.amg import PRESB
from app.algebra.level_map import shell_matrix
from app.algebra.separable import SeparableLines, separable_block
from app.algebra.solver import LinearSolver, row_abs_bound
from app.common.errors import SolveError

__all__ = ["DecoupledSolve", "eliminate_interleaved", "kron_matrix"]


def _block_coo(A: PETSc.Mat | None, block: np.ndarray, layout: PETSc.Mat):
    """The owned rows of ``A (x) block`` (DOF-major, stages interleaved) as (row, column,
    value): local rows, global columns. ``A`` None is the identity of ``layout``'s rows."""
    p, q = block.shape
    if A is None:
        first, last = layout.getOwnershipRange()
        indptr, columns = np.arange(last - first + 1), np.arange(first, last)
        values = np.ones(last - first)
    else:
        indptr, columns, values = A.getValuesCSR()
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    shape = (len(rows), p, q)
    return (np.broadcast_to(rows[:, None, None] * p + np.arange(p)[None, :, None],
                            shape).ravel(),
            np.broadcast_to(columns[:, None, None] * q + np.arange(q)[None, None, :],
                            shape).ravel(),
            (values[:, None, None] * block[None, :, :]).ravel())


def kron_matrix(terms, layout: PETSc.Mat) -> PETSc.Mat:
    """The sum of ``A (x) block`` over the (A, block) pairs (blocks of one shape p x q, A of
    ``layout``'s layout or None for the identity) as one PETSc AIJ matrix. Where every A
    shares one sparsity pattern (the M, K and C of one space do; the identity sits on its
    diagonal) the blocks are laid out straight from it (:func:`_kron_on_pattern`), else
    the entries are merged by sorting."""
    if all(matrix is None for matrix, _ in terms):
        return _kron_identity(sum(block for _, block in terms), layout)
    if terms[0][1].shape == (1, 1) and all(matrix is not None for matrix, _ in terms):
        return _scaled_sum(terms)
    found = _kron_on_pattern(terms, layout)
    if found is not None:
        return found
    parts = [_block_coo(matrix, block, layout) for matrix, block in terms]
    rows, columns, values = (np.concatenate([part[i] for part in parts]) for i in range(3))
    order = np.lexsort((columns, rows))
    rows, columns, values = rows[order], columns[order], values[order]
    start = np.ones(len(rows), dtype=bool)
    start[1:] = (rows[1:] != rows[:-1]) | (columns[1:] != columns[:-1])
    first = np.flatnonzero(start)
    values = np.add.reduceat(values, first) if len(first) else values
    rows, columns = rows[first], columns[first]
    p, q = terms[0][1].shape
    local = layout.getSizes()[0][0]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=local * p))])
    return _block_aij(layout, p, q, indptr, columns, values)


def _block_aij(layout: PETSc.Mat, p: int, q: int, indptr, columns, values) -> PETSc.Mat:
    """The assembled AIJ matrix of the given local CSR (global columns), its rows and
    columns ``layout``'s times p and q."""
    (local, size), (local_columns, columns_size) = layout.getSizes()
    B = PETSc.Mat().createAIJ(((local * p, size * p), (local_columns * q, columns_size * q)),
                              comm=layout.getComm(),
                              csr=(np.asarray(indptr).astype(PETSc.IntType),
                                   np.asarray(columns).astype(PETSc.IntType), values))
    B.assemble()
    return B


def _scaled_sum(terms) -> PETSc.Mat:
    """``sum b A`` of 1 x 1 blocks (a real shift's ``M + mu K``) by PETSc's own AXPY, which
    finds equal patterns itself (UNKNOWN_NONZERO_PATTERN) and then adds entry by entry."""
    (first, block), *rest = terms
    B = first.copy()
    B.scale(float(block[0, 0]))
    for matrix, block in rest:
        B.axpy(float(block[0, 0]), matrix, structure=PETSc.Mat.Structure.UNKNOWN_NONZERO_PATTERN)
    return B


def _kron_identity(block: np.ndarray, layout: PETSc.Mat) -> PETSc.Mat:
    """``I (x) block`` (a map between the levels of each DOF, none between DOFs): row p r + i
    holds the q columns of DOF r's levels, laid out without a sort (the generic merge took
    2-3 ms for each of a first element's six such maps in 2D)."""
    p, q = block.shape
    first, last = layout.getOwnershipRange()
    dofs = np.arange(first, last)
    columns = np.broadcast_to(dofs[:, None, None] * q + np.arange(q)[None, None, :],
                              (len(dofs), p, q)).ravel()
    values = np.broadcast_to(block, (len(dofs), p, q)).ravel()
    return _block_aij(layout, p, q, np.arange(0, len(dofs) * p * q + 1, q), columns, values)


def _kron_on_pattern(terms, layout: PETSc.Mat) -> PETSc.Mat | None:
    """:func:`kron_matrix` where every A (None: the identity) has the sparsity pattern of
    the first given A, its columns sorted in each row; None where they do not. Row p r + i
    of the result holds, for each entry (r, c) of row r, the columns q c .. q c + q - 1:
    its values are placed by a formula, not found by a sort."""
    given = [matrix for matrix, _ in terms if matrix is not None]
    if not given:
        return None
    indptr, columns, _ = pattern = given[0].getValuesCSR()
    first = layout.getOwnershipRange()[0]
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    if np.any((np.diff(columns) <= 0) & (np.diff(rows) == 0)):
        return None  # columns not sorted within a row
    p, q = terms[0][1].shape
    values = np.zeros((len(columns), p, q))
    diagonal = None
    for matrix, block in terms:
        if matrix is None:
            if diagonal is None:
                diagonal = np.flatnonzero(columns == rows + first)
                if len(diagonal) != len(indptr) - 1:
                    return None  # a row without its diagonal entry
            values[diagonal] += block
            continue
        mine, its_columns, its_values = pattern if matrix is given[0] else \
            matrix.getValuesCSR()
        if not (np.array_equal(mine, indptr) and np.array_equal(its_columns, columns)):
            return None
        values += its_values[:, None, None] * block[None, :, :]
    counts = np.diff(indptr)[rows]                      # the length of each entry's row
    start = indptr[:-1][rows]                           # where each entry's row starts
    place = (start * p * q)[:, None, None] + \
        (np.arange(p) * q)[None, :, None] * counts[:, None, None] + \
        ((np.arange(len(columns)) - start) * q)[:, None, None] + np.arange(q)[None, None, :]
    out_values, out_columns = np.empty(values.size), np.empty(values.size, dtype=np.int64)
    out_values[place.ravel()] = values.ravel()
    out_columns[place.ravel()] = np.broadcast_to(
        columns[:, None, None] * q + np.arange(q)[None, None, :], values.shape).ravel()
    row_starts = (indptr[:-1, None] * p * q + np.arange(p)[None, :] * np.diff(indptr)[:, None]
                  * q).ravel()
    return _block_aij(layout, p, q, np.concatenate([row_starts, [values.size]]),
                      out_columns, out_values)


def eliminate_interleaved(A, fixed, size: int) -> None:
    """Identity rows and columns of A (``size`` levels interleaved per DOF) at the fixed
    (global) DOFs' entries."""
    rows = (np.asarray(fixed, dtype=PETSc.IntType)[:, None] * size + np.arange(size)).ravel()
    lift = eliminate_fixed(A, rows.astype(PETSc.IntType))
    if lift is not None:
        lift.destroy()


class DecoupledSolve:
    """``(P (x) M + Q (x) K) U = rhs`` on the free DOFs through a :class:`Pencil`: one
    spatial solve of ``M + mu K`` per real shift and one real 2N x 2N block system per pair
    (PRESB-preconditioned FGMRES under ``solver="amg"``), each set up once. Unknowns are
    DOF-major with the levels interleaved (app/baselines/gauss.py: ``kron_matrix``); ``fixed`` are
    the global Dirichlet DOFs, whose rows and columns become identities.

    ``first_try="jacobi"`` (the penalized first element's systems, close to M when it is
    short) solves each system by CG + Jacobi first and sets ``solver`` up only for one
    that it does not solve within its iterations; ``kinds`` names what solved each.
    ``product`` (app/algebra/separable.py: a product grid's structure, serial) solves each
    system with a direct ``solver`` by fast diagonalization instead of a sparse factor."""

    def __init__(self, pencil, M, K, fixed, solver: str, rtol: float = 1e-10,
                 first_try: str | None = None, product=None):
        self.M, self.K, self.fixed, self.solver, self.rtol = M, K, fixed, solver, rtol
        self.product = product
        self.groups, self.kinds = [], []
        for group in pencil.blocks:
            size, block = len(group), pencil.block(group)
            # a pair's block system tried by GMRES + Jacobi is only applied: not laid out;
            # nor is a system solved on a product grid
            separable = self._separable(first_try or solver, block)
            A = shell_matrix([(M, np.eye(size)), (K, block)], M, fixed) if separable or \
                (first_try and size == 2) else self._assembled(block)
            linear = self._linear(first_try or solver, A, block)
            # z = ((P T)^-1 (x) I) rhs and U = (T (x) I) Y, for this group's columns
            to_group = kron_matrix([(None, pencil.S[list(group)])], M)
            from_group = kron_matrix([(None, pencil.T[:, list(group)])], M)
            self.groups.append([linear, linear.bare(), A.createVecLeft(), A.createVecRight(),
                                to_group, from_group, block])
            self.kinds.append(_kind(linear, first_try or solver))

    def _assembled(self, block) -> PETSc.Mat:
        """``I (x) M + block (x) K`` with identity rows and columns at the fixed DOFs."""
        A = kron_matrix([(self.M, np.eye(len(block))), (self.K, block)], self.M)
        eliminate_interleaved(A, self.fixed, len(block))
        return A

    def _separable(self, name, block) -> bool:
        return self.product is not None and name not in ("amg", "jacobi") and \
            separable_block(block)

    def _linear(self, name, A, block, lines: bool = True) -> LinearSolver:
        """The solver of one group's system A: the product grid's lines where they apply
        (and ``lines``), else ``name``'s."""
        if lines and self._separable(name, block):
            fixed = np.asarray(self.fixed) - self.M.getOwnershipRange()[0]
            return LinearSolver(A, name, checked=False, lines=SeparableLines(
                block, self.product, fixed), row_abs=row_abs_bound(self.M, self.K, block, fixed))
        presb = PRESB(self.M, self.K, block, self.fixed) if name == "amg" and len(block) == 2 \
            else None
        return LinearSolver(A, name, checked=False, rtol=self.rtol, presb=presb)

    @property
    def solvers(self) -> list:
        return [group[0] for group in self.groups]

    def solve(self, rhs: PETSc.Vec, out: PETSc.Vec, checked: bool = False) -> None:
        """out = U for rhs (both k N, interleaved; rhs zero at the fixed DOFs, as U is
        there); ``checked`` checks each spatial answer (app.algebra.solver.LinearSolver.solve)."""
        for i, group in enumerate(self.groups):
            b, x, to_group, from_group = group[2:6]
            to_group.mult(rhs, b)
            try:
                _solve(*group[:2], b, x, checked)
            except SolveError:
                if self.kinds[i] == self.solver:
                    raise
                group[0].destroy()  # not close enough to M: the run's own solver
                A = group[0].A
                if A.getType() == "python":  # only applied so far: laid out now
                    A.destroy()
                    A = self._assembled(group[6])
                # a checked answer of the lines that fails: the sparse factor instead
                group[0] = self._linear(self.solver, A, group[6],
                                        lines=self.kinds[i] != "separable")
                group[1], self.kinds[i] = group[0].bare(), _kind(group[0], self.solver)
                _solve(*group[:2], b, x, checked)
            if i == 0:
                from_group.mult(x, out)
            else:
                from_group.multAdd(x, out, out)

    def destroy(self) -> None:
        for solver, _, b, x, to_group, from_group, _ in self.groups:
            solver.destroy(), solver.A.destroy()
            for item in (b, x, to_group, from_group):
                item.destroy()


def _kind(linear, name: str) -> str:
    """What solves a group's system: ``separable`` (fast diagonalization) or its name."""
    return "separable" if linear.lines is not None else name


def _solve(solver, bare, b, x, checked) -> None:
    """One spatial solve: checked (each answer's residual or backward error) or bare."""
    if checked:
        solver.checked = True
        solver.solve(b, x)
    else:
        bare(b, x)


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
