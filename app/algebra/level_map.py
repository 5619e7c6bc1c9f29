"""Block operators ``sum A (x) B`` applied through the spatial matrices, never assembled.

A time element's right-hand side (its rows applied to the known levels) and its reaction
are sums of ``A (x) B`` over the spatial M, K (and C) with small p x q time blocks B, on
DOF-major vectors with the levels interleaved, as :func:`app.algebra.decoupled.kron_matrix`
lays them out. Applied once or twice an element, they need no matrix of their own:
``Y = sum_A A (X B^T)`` (or ``(A X) B^T`` when q < p) is min(p, q) mat-vecs of each A and
numpy on the (n, q) array of levels. Laying out the same operators as PETSc matrices took
0.45 s of a 3D Q2 first element whose solves took 0.02 s.
"""

import numpy as np
from petsc4py import PETSc

__all__ = ["LevelMap", "shell_matrix"]


class LevelMap:
    """``sum A (x) block`` over ``terms`` ((A, block) pairs, A a spatial matrix of
    ``layout``'s layout or None for the identity, blocks p x q) with PETSc Mat's ``mult``,
    ``multAdd``, ``createVecLeft``, ``createVecRight`` and ``destroy``."""

    def __init__(self, terms, layout: PETSc.Mat):
        self.terms = [(A, np.asarray(block, dtype=float)) for A, block in terms]
        self.p, self.q = self.terms[0][1].shape
        self.layout = layout
        self.n = layout.getLocalSize()[0]
        self._x, self._y = layout.createVecRight(), layout.createVecLeft()

    def _spatial(self, A, column) -> np.ndarray:
        """A times one column of owned values (a copy: the work vector is reused)."""
        self._x.array[:] = column
        A.mult(self._x, self._y)
        return self._y.array_r.copy()

    def apply(self, values: np.ndarray) -> np.ndarray:
        """The operator on the owned interleaved values (n q,): (n, p) owned values."""
        X = np.asarray(values).reshape(self.n, self.q)
        out = np.zeros((self.n, self.p))
        for A, block in self.terms:
            if A is None:
                out += X @ block.T
            elif self.q <= self.p:
                out += np.column_stack([self._spatial(A, X[:, j]) for j in range(self.q)]) \
                    @ block.T
            else:
                Z = X @ block.T
                for i in range(self.p):
                    out[:, i] += self._spatial(A, Z[:, i])
        return out

    def mult(self, x: PETSc.Vec, y: PETSc.Vec) -> None:
        y.array[:] = self.apply(x.array_r).ravel()

    def multAdd(self, x: PETSc.Vec, y: PETSc.Vec, z: PETSc.Vec) -> None:  # noqa: N802 (PETSc's)
        z.array[:] = y.array_r + self.apply(x.array_r).ravel()

    def _vector(self, levels: int) -> PETSc.Vec:
        local, size = self.layout.getSizes()[0]
        return PETSc.Vec().createMPI((local * levels, size * levels), comm=self.layout.getComm())

    def createVecLeft(self) -> PETSc.Vec:  # noqa: N802 (PETSc's)
        return self._vector(self.p)

    def createVecRight(self) -> PETSc.Vec:  # noqa: N802 (PETSc's)
        return self._vector(self.q)

    def destroy(self) -> None:
        self._x.destroy(), self._y.destroy()


class _Shell:
    """The PETSc Python context of :func:`shell_matrix`."""

    def __init__(self, level_map: LevelMap, fixed_rows: np.ndarray, diagonal: np.ndarray):
        self.map, self.fixed, self.diagonal = level_map, fixed_rows, diagonal

    def mult(self, mat, x, y):
        values = x.array_r.copy()
        values[self.fixed] = 0.0
        out = self.map.apply(values).ravel()
        out[self.fixed] = x.array_r[self.fixed]
        y.array[:] = out

    def getDiagonal(self, mat, d):  # noqa: N802 (PETSc's)
        d.array[:] = self.diagonal


def shell_matrix(terms, layout: PETSc.Mat, fixed) -> PETSc.Mat:
    """``sum A (x) block`` (square blocks) as a PETSc matrix that is only applied, with the
    identity rows and columns of ``eliminate_interleaved`` at the ``fixed`` (global) DOFs:
    what a Krylov solve with Jacobi's scaling needs (its product and its diagonal), without
    the layout of its entries."""
    level_map = LevelMap(terms, layout)
    size, first = level_map.p, layout.getOwnershipRange()[0]
    diagonal = np.zeros((level_map.n, size))
    for A, block in level_map.terms:
        found = A.getDiagonal() if A is not None else None
        diagonal += (np.ones(level_map.n) if A is None else found.array_r)[:, None] \
            * np.diag(block)[None, :]
        if found is not None:
            found.destroy()
    rows = ((np.asarray(fixed, dtype=np.int64) - first)[:, None] * size
            + np.arange(size)).ravel()
    diagonal = diagonal.ravel()
    diagonal[rows] = 1.0
    local, total = layout.getSizes()[0]
    shape = (local * size, total * size)
    matrix = PETSc.Mat().createPython((shape, shape), context=_Shell(level_map, rows, diagonal),
                                      comm=layout.getComm())
    matrix.setUp()
    return matrix
