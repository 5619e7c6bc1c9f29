"""Shifted systems on a product grid solved by fast diagonalization: no sparse factor.

On a tensor-product grid (the rectangle's quadrilaterals, the box's hexahedra, uniform or
graded along each axis as the nested meshes of ``--adapt``) with equispaced Q_k nodes, the
free block of the mass matrix is a Kronecker product of 1D mass matrices, and the stiffness
matrix a sum of such products with one 1D stiffness matrix each (times a^2). The
generalized eigenvectors of every axis but the longest (K_a V = M_a V Lambda, V^T M_a V = I)
turn a system ``I (x) M + B (x) K`` (a shift's, or a complex pair's 2 x 2 block) into one
banded 1D system along the longest axis per combination of the other axes' eigenvalues.
Those are factored together, one block-diagonal matrix in natural order: no fill beyond the
band. A new graded mesh then costs small dense eigenproblems and a banded factorization in
place of a sparse LU with its fill (the method of Lynch, Rice and Thomas, 1964).

:func:`product_of` finds the structure from the DOF positions and checks it against the
assembled matrices themselves (two random vectors through M and K); anything else (a mesh
file, variable coefficients, a user's forms that are no such products, Dirichlet data on
part of a side, a short axis beyond :data:`MAX_TRANSFORMED`) is None, and the run keeps its
sparse solver. One rank only: a line needs all its DOFs.
"""

import numpy as np
from petsc4py import PETSc

__all__ = ["Product", "SeparableLines", "product_of", "separable_block"]

MATCH = 1e-11  # relative: the assembled M, K against the Kronecker products (round-off)
# the most free nodes of an axis that is diagonalized (every one but the longest): its dense
# eigenproblem costs n^3 once (8 MB, about 1 s at 1024) and each solve n flops a DOF; beyond,
# the sparse solver's. Chosen, not measured against the sparse factor beyond n = 257
MAX_TRANSFORMED = 1024


def _element_matrices(k: int) -> tuple[np.ndarray, np.ndarray]:
    """(mass, stiffness) of the equispaced P_k Lagrange basis on [0, 1], exact."""
    nodes = np.linspace(0.0, 1.0, k + 1)
    coefficients = np.linalg.inv(np.vander(nodes, k + 1, increasing=True))
    s, w = np.polynomial.legendre.leggauss(k + 1)
    s, w = (s + 1.0) / 2.0, w / 2.0
    powers = np.vander(s, k + 1, increasing=True)
    values = powers @ coefficients
    slopes = (powers[:, :-1] * np.arange(1, k + 1)) @ coefficients[1:]
    return values.T @ (w[:, None] * values), slopes.T @ (w[:, None] * slopes)


def _axis_bands(nodes: np.ndarray, k: int):
    """The 1D mass and stiffness matrices of one axis's node line as bands (n, 2k + 1):
    entry (i, i + o - k) at [i, o]; None where the nodes are not equispaced in each cell."""
    vertices = nodes[::k]
    h = np.diff(vertices)
    inside = vertices[:-1, None] + np.outer(h, np.arange(k + 1)) / k
    expected = np.append(inside[:, :-1].ravel(), vertices[-1])
    if np.any(h <= 0) or np.abs(expected - nodes).max() > 1e-12 * (nodes[-1] - nodes[0]):
        return None
    mass, stiffness = _element_matrices(k)
    bands = np.zeros((2, len(nodes), 2 * k + 1))
    rows = k * np.arange(len(h))[:, None] + np.arange(k + 1)
    for i in range(k + 1):
        for j in range(k + 1):
            bands[0, rows[:, i], j - i + k] += h * mass[i, j]
            bands[1, rows[:, i], j - i + k] += stiffness[i, j] / h
    return bands


def _band_apply(band: np.ndarray, U: np.ndarray, axis: int) -> np.ndarray:
    """The 1D operator of ``band`` applied along ``axis`` of the lattice array U."""
    U = np.moveaxis(U, axis, -1)
    k = band.shape[1] // 2
    padded = np.concatenate([np.zeros(U.shape[:-1] + (k,)), U,
                             np.zeros(U.shape[:-1] + (k,))], axis=-1)
    n = U.shape[-1]
    out = sum(band[:, o] * padded[..., o:o + n] for o in range(2 * k + 1))
    return np.moveaxis(out, -1, axis)


def _dense(band: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """A band as a dense matrix on the kept nodes (a diagonalized axis's: small)."""
    n, width = band.shape
    k = width // 2
    full = np.zeros((n, n))
    for o in range(width):
        i = np.arange(max(0, k - o), min(n, n + k - o))
        full[i, i + o - k] = band[i, o]
    return full[np.ix_(keep, keep)]


class Product:
    """A verified product structure: the lattice (``shape``, x fastest, an array
    axis per mesh axis in reverse: z, y, x), the free nodes of each axis (``keep``), the
    DOFs in free-lattice order (``order``), the stiffness's ``scale`` (a^2), the line axis
    (the longest) and, for every other axis, its M-orthonormal eigenvectors and eigenvalues
    (a^2 in them)."""

    def __init__(self, shape, keep, order, bands, scale):
        self.shape, self.keep, self.order, self.scale = shape, keep, order, scale
        self.free_shape = tuple(len(kept) for kept in keep)
        self.line_axis = int(np.argmax(self.free_shape))
        self.transforms = {}
        for axis in range(len(shape)):
            if axis == self.line_axis:
                continue
            mass = _dense(bands[axis][0], keep[axis])
            stiffness = scale * _dense(bands[axis][1], keep[axis])
            lower = np.linalg.cholesky(mass)
            inverse = np.linalg.inv(lower)
            eigenvalues, vectors = np.linalg.eigh(inverse @ stiffness @ inverse.T)
            self.transforms[axis] = (inverse.T @ vectors, eigenvalues)
        kept = keep[self.line_axis]  # a contiguous run: only the ends can be fixed
        self.line_bands = bands[self.line_axis][:, kept] * np.array([1.0, scale])[:, None, None]
        grids = np.meshgrid(*[self.transforms[a][1] if a in self.transforms else [0.0]
                              for a in range(len(shape))], indexing="ij")
        self.line_values = sum(grids).ravel()  # each line's eigenvalue sum (a^2 in it)

    def to_lines(self, G: np.ndarray, transpose: bool) -> np.ndarray:
        """G (free lattice x levels) with each other axis's eigenvectors applied (V^T to a
        right-hand side, V to an answer): a matrix product batched over the axes before,
        on the axes after as columns (no transposed copies)."""
        for axis, (vectors, _) in self.transforms.items():
            shape = G.shape
            G = np.matmul(vectors.T if transpose else vectors,
                          G.reshape(int(np.prod(shape[:axis])), shape[axis], -1)).reshape(shape)
        return G


def product_of(M: PETSc.Mat, K: PETSc.Mat, coordinates: np.ndarray, fixed_local,
               k: int, seed: int = 1) -> Product | None:
    """The product structure of a serial system on a rectangle's or a box's grid, checked
    against M and K (the free rows and columns), or None (not a product grid, not equispaced
    Q_k nodes, not M and a^2 times the Laplacian's stiffness, fixed DOFs not whole sides)."""
    points = np.asarray(coordinates, dtype=float)
    n = M.getSize()[0]
    if points.ndim != 2 or points.shape[1] < 2 or points.shape[0] != n or \
            M.getComm().getSize() > 1:
        return None
    axes = range(points.shape[1])[::-1]  # array axes z, y, x: x fastest
    nodes = [np.unique(points[:, a]) for a in axes]
    if any((len(line) - 1) % k or len(line) < 2 for line in nodes):
        return None
    index = [np.searchsorted(line, points[:, a]) for line, a in zip(nodes, axes)]
    shape = tuple(len(line) for line in nodes)
    if n != int(np.prod(shape)):
        return None
    flat = np.ravel_multi_index(tuple(index), shape)
    bands = [_axis_bands(line, k) for line in nodes]
    if len(np.unique(flat)) != n or any(band is None for band in bands) or \
            sorted(shape)[-2] > MAX_TRANSFORMED + 2:
        return None
    fixed = np.zeros(n, dtype=bool)
    fixed[np.asarray(fixed_local, dtype=np.int64)] = True
    keep, expected = [], np.zeros(n, dtype=bool)
    for axis, line in enumerate(index):
        ends = [e for e in (0, shape[axis] - 1) if np.all(fixed[line == e])]
        expected |= np.isin(line, ends)
        keep.append(np.setdiff1d(np.arange(shape[axis]), ends))
    if not np.array_equal(fixed, expected) or any(len(kept) == 0 for kept in keep):
        return None
    free = np.zeros(shape, dtype=bool)
    free[np.ix_(*keep)] = True
    free_dof = free.ravel()[flat]
    scale = _verified_scale(M, K, bands, flat, shape, free_dof, seed)
    if scale is None:
        return None
    position = np.full(int(np.prod(shape)), -1)
    position[flat] = np.arange(n)
    order = position.reshape(shape)[np.ix_(*keep)].ravel()
    return Product(shape, keep, order, bands, scale)


def _verified_scale(M, K, bands, flat, shape, free_dof, seed) -> float | None:
    """The a^2 with K = a^2 (sum of the Kronecker products with one 1D stiffness each) and
    M = the product of the 1D masses on the free rows and columns, checked on two random
    vectors; None where either does not hold to :data:`MATCH`."""
    rng = np.random.default_rng(seed)
    x, y = M.createVecRight(), M.createVecLeft()
    scale = None
    for _ in range(2):
        v = np.where(free_dof, rng.standard_normal(len(flat)), 0.0)
        U = np.zeros(int(np.prod(shape)))
        U[flat] = v
        U = U.reshape(shape)
        mass = U
        for axis in range(len(shape)):
            mass = _band_apply(bands[axis][0], mass, axis)
        stiff = 0.0
        for a in range(len(shape)):
            W = U
            for axis in range(len(shape)):
                W = _band_apply(bands[axis][1 if axis == a else 0], W, axis)
            stiff = stiff + W
        x.array[:] = v
        results = []
        for A, kron in ((M, mass), (K, stiff)):
            A.mult(x, y)
            results.append((y.array_r[free_dof].copy(), kron.ravel()[flat][free_dof]))
        (m, m_kron), (s, s_kron) = results
        fit = float(s @ s_kron / (s_kron @ s_kron)) if s_kron @ s_kron > 0 else 0.0
        if fit <= 0 or np.abs(m - m_kron).max() > MATCH * np.abs(m).max() or \
                np.abs(s - fit * s_kron).max() > MATCH * np.abs(s).max() or \
                (scale is not None and abs(fit - scale) > MATCH * scale):
            scale = None
            break
        scale = fit
    x.destroy(), y.destroy()
    return scale


def separable_block(block: np.ndarray) -> bool:
    """Whether the lines of ``I (x) M + block (x) K`` are factored without pivoting safely:
    the block's symmetric part positive semi-definite, so that every line matrix's symmetric
    part is positive definite (M is, K is semi-definite)."""
    return bool(np.linalg.eigvalsh((block + block.T) / 2.0).min() >= 0.0)


class SeparableLines:
    """``I (x) M + block (x) K`` (levels interleaved, identity rows and columns at the fixed
    DOFs) solved on a :class:`Product`: the lines' block-diagonal banded matrix factored
    once by PETSc's LU in natural order, the other axes' eigenvectors applied before and
    after. :class:`app.algebra.solver.LinearSolver` takes it (``lines``) in place of a
    factor of the system and checks its answers as it checks a factor's."""

    def __init__(self, block: np.ndarray, product: Product, fixed_local):
        self.product, self.s = product, len(block)
        self.fixed = np.asarray(fixed_local, dtype=np.int64)
        self.lines = self._line_matrix(block)
        self.ksp = PETSc.KSP().create(PETSc.COMM_SELF)
        self.ksp.setOperators(self.lines)
        self.ksp.setType("preonly")
        pc = self.ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType("petsc")
        pc.setFactorOrdering("natural")
        self.ksp.setUp()
        self._factor = pc.getFactorMatrix()
        self._b, self._x = self.lines.createVecLeft(), self.lines.createVecRight()

    def _line_matrix(self, block: np.ndarray) -> PETSc.Mat:
        """Every line's ``I (x) M_x + block (x) (K_x + lambda M_x)``, x nodes and levels
        interleaved, one line after the other, as one sequential AIJ matrix."""
        product, s = self.product, self.s
        bands = product.line_bands  # (mass, stiffness) x (n, 2k + 1), entry (i, i + o - k)
        n, width = bands.shape[1:]
        rows, offsets = np.nonzero(np.ones((n, width), dtype=bool))
        columns = rows + offsets - width // 2
        inside = (columns >= 0) & (columns < n)
        rows, columns, offsets = rows[inside], columns[inside], offsets[inside]
        m, kx = bands[0, rows, offsets], bands[1, rows, offsets]
        lam = product.line_values
        # entries (line, x entry, level r, level c)
        values = (np.eye(s)[None, None] * m[None, :, None, None]
                  + block[None, None] * (kx[None, :, None, None]
                                         + lam[:, None, None, None] * m[None, :, None, None]))
        line = np.arange(len(lam))[:, None, None, None] * n
        levels = np.arange(s)
        row = (line + rows[None, :, None, None]) * s + levels[None, None, :, None]
        column = (line + columns[None, :, None, None]) * s + levels[None, None, None, :]
        row, column, values = (np.broadcast_to(a, values.shape).ravel()
                               for a in (row, column, values))
        sort = np.lexsort((column, row))
        row, column, values = row[sort], column[sort], values[sort]
        size = len(lam) * n * s
        pointer = np.concatenate([[0], np.cumsum(np.bincount(row, minlength=size))])
        L = PETSc.Mat().createAIJ((size, size), comm=PETSc.COMM_SELF,
                                  csr=(pointer.astype(PETSc.IntType),
                                       column.astype(PETSc.IntType), values))
        L.assemble()
        return L

    def solve(self, b: PETSc.Vec, x: PETSc.Vec) -> None:
        """x = A^-1 b."""
        product, s = self.product, self.s
        given = b.array_r.reshape(-1, s)
        G = given[product.order].reshape(product.free_shape + (s,))
        G = product.to_lines(G, transpose=True)
        last = product.line_axis == len(product.free_shape) - 1  # x: lines without a copy
        self._b.array[:] = (G if last else np.moveaxis(G, product.line_axis, -2)).ravel()
        self._factor.solve(self._b, self._x)
        lines_shape = tuple(np.delete(product.free_shape, product.line_axis)) + \
            (product.free_shape[product.line_axis], s)
        X = self._x.array_r.reshape(lines_shape)
        X = product.to_lines(X if last else np.moveaxis(X, -2, product.line_axis),
                             transpose=False)
        out = x.array.reshape(-1, s)
        out[product.order] = X.reshape(-1, s)
        out[self.fixed] = given[self.fixed]

    def destroy(self) -> None:
        for item in (self._factor, self.ksp, self.lines, self._b, self._x):
            item.destroy()
