"""Graded interval meshes for adaptive slabs, and P_k functions moved between them (1D).

A graded mesh is cut from the common fine grid of ``nx`` equal cells on [0, L], in blocks of
``coarse`` fine cells: a block where the wave is keeps its fine cells, any other block is
one coarse cell. Every graded mesh is then a union of blocks of that one grid, so of two
graded meshes each refines the other wherever its block is fine: the P_k function of the
coarser block is a polynomial on every fine cell of the finer one, and its interpolation
there is exact. DOLFINx 0.5.2 cannot refine intervals; a graded mesh is made from its
points (:func:`interval_mesh`, distributed by ``create_mesh`` over the communicator).

A P_k function on an interval mesh is held, for the transfers, as :class:`IntervalFunction`:
every DOF's position and value gathered on every rank and sorted by x, so that cell c holds
the sorted nodes k c .. k c + k whatever the numbering and the partition. Evaluation is the
Lagrange form on the cell's own nodes (exact for the P_k function, and the same numbers on
every rank); in one dimension this takes the place of the bounding-box search between
meshes that DOLFINx 0.5.2 would need.

:class:`GradedSpace` is one graded mesh of a run, in 1D or (its mesh and transfers from
app/adapt/adapt_triangles.py) the rectangle's triangles in 2D: its system, mass solve and the
hand-off onto it.
"""

from dataclasses import dataclass

import numpy as np

from app.adapt.adapt_triangles import TriangleState, refined_rectangle
from app.problems.results import exact_rate

__all__ = ["GradedSpace", "IntervalFunction", "MassSolves", "energy_difference",
           "fine_slack", "graded_vertices", "hot_blocks", "interval_mesh", "kept_vertices",
           "mark_blocks"]


def _blocks(nx: int, coarse: int) -> tuple[np.ndarray, np.ndarray]:
    """The first and last fine vertex of each block of ``coarse`` fine cells."""
    starts = np.arange(0, nx, coarse)
    return starts, np.minimum(starts + coarse, nx)


def hot_blocks(indicator: np.ndarray, nx: int, coarse: int, threshold: float) -> np.ndarray:
    """The blocks where the indicator, given at the nx + 1 fine vertices, reaches
    ``threshold`` times its maximum (a zero threshold: every block)."""
    starts, ends = _blocks(nx, coarse)
    indicator = np.asarray(indicator)
    top = float(np.max(indicator, initial=0.0))
    peak = np.maximum(np.maximum.reduceat(indicator[:nx], starts), indicator[ends])
    return peak >= threshold * top


def mark_blocks(indicator: np.ndarray, nx: int, coarse: int, threshold: float,
                margin: float, length: float) -> np.ndarray:
    """Which blocks of ``coarse`` fine cells are fine: the :func:`hot_blocks`, widened by
    ``margin`` (a distance) on each side."""
    starts, ends = _blocks(nx, coarse)
    hot = np.flatnonzero(hot_blocks(indicator, nx, coarse, threshold))
    if not len(hot):
        return np.zeros(len(starts), dtype=bool)
    h = length / nx
    # a block is within the margin of a hot one where the last hot block that starts within
    # the margin of its end ends within the margin of its start (both ends increase)
    last = np.searchsorted(starts[hot] * h - margin, ends * h, side="left") - 1
    return (last >= 0) & (starts * h < ends[hot][np.maximum(last, 0)] * h + margin)


def fine_slack(indicator: np.ndarray, marked: np.ndarray, nx: int, coarse: int,
               threshold: float, length: float) -> float:
    """The distance from the hot blocks to the nearest block not marked (inf: none; 0: a
    hot block is not marked): how far the wave can travel before it leaves the fine zone."""
    starts, ends = _blocks(nx, coarse)
    hot, coarse_blocks = hot_blocks(indicator, nx, coarse, threshold), ~np.asarray(marked)
    if not hot.any() or not coarse_blocks.any():
        return np.inf
    h = length / nx
    a, b = starts[hot] * h, ends[hot] * h
    c, d = starts[coarse_blocks] * h, ends[coarse_blocks] * h
    gaps = np.maximum(np.maximum(c[None, :] - b[:, None], a[:, None] - d[None, :]), 0.0)
    return float(gaps.min())


def kept_vertices(marked: np.ndarray, nx: int, coarse: int) -> np.ndarray:
    """The graded mesh's vertices as indices of the fine vertices: every fine vertex of a
    marked block, the two ends of any other block."""
    keep = np.zeros(nx + 1, dtype=bool)
    keep[::coarse] = True
    keep[-1] = True
    for block in np.flatnonzero(marked):
        keep[block * coarse:min(block * coarse + coarse, nx) + 1] = True
    return np.flatnonzero(keep)


def graded_vertices(marked: np.ndarray, nx: int, coarse: int, length: float) -> np.ndarray:
    """The vertices of the graded mesh (:func:`kept_vertices`) as points of [0, L]."""
    return np.linspace(0.0, length, nx + 1)[kept_vertices(marked, nx, coarse)]


def interval_mesh(comm, vertices: np.ndarray):
    """The interval mesh of the given increasing vertices, made on rank 0 and distributed
    over ``comm``."""
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import create_mesh

    if comm.rank == 0:
        points = np.asarray(vertices, dtype=float)[:, None]
        cells = np.column_stack([np.arange(len(vertices) - 1), np.arange(1, len(vertices))])
    else:
        points, cells = np.zeros((0, 1)), np.zeros((0, 2), dtype=np.int64)
    return create_mesh(comm, cells, points, "interval")


def _lagrange(nodes: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Lagrange basis of each row of ``nodes`` (m x (k + 1)) at the points x (m,): its
    values and derivatives, each m x (k + 1)."""
    m, size = nodes.shape
    values, slopes = np.ones((m, size)), np.zeros((m, size))
    for i in range(size):
        for j in range(size):
            if j == i:
                continue
            factor = (x - nodes[:, j]) / (nodes[:, i] - nodes[:, j])
            slopes[:, i] = slopes[:, i] * factor + values[:, i] / (nodes[:, i] - nodes[:, j])
            values[:, i] *= factor
    return values, slopes


@dataclass
class IntervalFunction:
    """A P_k function on an interval mesh, whole on every rank: sorted DOF positions
    ``x``, their values (a column per field), the global DOF index of each, the degree."""

    x: np.ndarray
    values: np.ndarray
    dofs: np.ndarray
    degree: int

    @classmethod
    def gather(cls, V, columns: np.ndarray, degree: int):
        """The owned values ``columns`` (n x fields) of the space V, from every rank."""
        owned = V.dofmap.index_map.size_local
        first = V.dofmap.index_map.local_range[0]
        mine = (V.tabulate_dof_coordinates()[:owned, 0], np.asarray(columns).reshape(owned, -1),
                first + np.arange(owned))
        parts = V.mesh.comm.allgather(mine)
        x, values, dofs = (np.concatenate([p[i] for p in parts]) for i in range(3))
        order = np.argsort(x, kind="stable")
        return cls(x[order], values[order], dofs[order], degree)

    @property
    def vertices(self) -> np.ndarray:
        return self.x[::self.degree]

    def cell_nodes(self, x: np.ndarray) -> np.ndarray:
        """The sorted node indices (m x (k + 1)) of the cell of each point."""
        cells = len(self.vertices) - 1
        cell = np.clip(np.searchsorted(self.vertices, x, side="right") - 1, 0, cells - 1)
        return cell[:, None] * self.degree + np.arange(self.degree + 1)

    def basis(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(cell node indices, basis values, basis slopes) at the points x."""
        nodes = self.cell_nodes(x)
        return (nodes, *_lagrange(self.x[nodes], x))

    def __call__(self, x: np.ndarray, slope: bool = False) -> np.ndarray:
        """The values (or x-derivatives) at the points x, a row per point."""
        nodes, values, slopes = self.basis(np.asarray(x, dtype=float))
        table = slopes if slope else values
        return np.einsum("mj,mjf->mf", table, self.values[nodes])

    def owned(self, V, sorted_values: np.ndarray) -> np.ndarray:
        """This rank's owned part of values given at the sorted DOFs, in V's order."""
        first = V.dofmap.index_map.local_range[0]
        owned = V.dofmap.index_map.size_local
        out = np.empty((owned,) + sorted_values.shape[1:])
        mine = (self.dofs >= first) & (self.dofs < first + owned)
        out[self.dofs[mine] - first] = sorted_values[mine]
        return out

    def moments(self, other: "IntervalFunction") -> np.ndarray:
        """``int other phi_i dx`` for this mesh's basis functions phi_i (sorted DOFs, a
        column per field of ``other``), exact: Gauss points on the cells of both meshes'
        vertices together."""
        x, w = union_rule(self, other)
        nodes, values, _ = self.basis(x)
        found = other(x)
        out = np.zeros((len(self.x), found.shape[1]))
        np.add.at(out, nodes, (w[:, None] * values)[:, :, None] * found[:, None, :])
        return out


def union_rule(a: IntervalFunction, b: IntervalFunction) -> tuple[np.ndarray, np.ndarray]:
    """Gauss points and weights (k + 1 a cell) on the cells of the two meshes' vertices
    together: exact for products of the two P_k functions."""
    vertices = np.union1d(a.vertices, b.vertices)
    s, w = np.polynomial.legendre.leggauss(max(a.degree, b.degree) + 1)
    h = np.diff(vertices)
    x = (vertices[:-1, None] + h[:, None] * (s + 1) / 2).ravel()
    return x, (h[:, None] * w / 2).ravel()


def energy_difference(a: IntervalFunction, b: IntervalFunction, alpha: float) -> float:
    """The energy norm of the difference of two states (u, v) (columns 0 and 1):
    ``sqrt(int (v_a - v_b)^2 + alpha^2 (u_a' - u_b')^2 dx)``, exact."""
    x, w = union_rule(a, b)
    dv = a(x)[:, 1] - b(x)[:, 1]
    du = a(x, slope=True)[:, 0] - b(x, slope=True)[:, 0]
    return float(np.sqrt(np.dot(w, dv**2 + alpha**2 * du**2)))


class MassSolves:
    """A graded mesh's mass solves: M^-1 of owned values, and the velocity of a weak
    hand-off's reaction, M v = r on the free DOFs and v the Dirichlet data's rate at the
    fixed ones (the reaction there is the end's force, not a moment of v)."""

    def __init__(self, system, comm, timings):
        # deferred: loads PETSc, MPI
        from app.algebra.solver import LinearSolver

        self.system = system
        solver = "petsc" if comm.size == 1 else "mumps"
        self.fixed = (system.fixed - system.M.getOwnershipRange()[0]).astype(np.int32)
        with timings("assemble"):
            fixed_any = comm.allreduce(len(self.fixed))
            self.mass = LinearSolver(system.M, solver) if fixed_any or system.product is None \
                else self._separable(system.M)
            self.constrained = None
            if fixed_any:  # M with identity rows and columns there
                M = system.M.copy()
                M.zeroRowsColumns(system.fixed, diag=1.0)
                self.constrained = LinearSolver(M, solver) if system.product is None else \
                    self._separable(M)
        self.positions = system.M.getSize()[0]

    def _separable(self, M):
        """M (identity rows and columns at the fixed DOFs) solved on the system's product
        grid (app/algebra/separable.py): no factor of M per graded mesh."""
        # deferred: loads PETSc, MPI
        from app.algebra.separable import SeparableLines
        from app.algebra.solver import LinearSolver

        return LinearSolver(M, "petsc", lines=SeparableLines(np.zeros((1, 1)),
                                                             self.system.product, self.fixed))

    def mass_solve(self, rhs: np.ndarray, solver=None) -> np.ndarray:
        """M^-1 rhs of owned values (or ``solver``'s matrix)."""
        b, x = self.system.M.createVecLeft(), self.system.M.createVecRight()
        b.array[:] = rhs
        (solver or self.mass).solve(b, x)
        return x.array_r.copy()

    def mass_times(self, values: np.ndarray) -> np.ndarray:
        """M values of owned values."""
        x, y = self.system.M.createVecRight(), self.system.M.createVecLeft()
        x.array[:] = values
        self.system.M.mult(x, y)
        return y.array_r.copy()

    def end_rate(self, t: float) -> np.ndarray:
        """d/dt of the Dirichlet data at t on the fixed DOFs (fourth-order central
        differences, as :func:`app.problems.results.exact_rate`)."""
        return exact_rate(lambda _, time: self.system.fixed_values(time),
                          np.zeros(len(self.fixed)), t)

    def velocity(self, reaction: np.ndarray, t: float) -> np.ndarray:
        """v at t of an owned reaction: M v = r on the free DOFs, the data's rate at the
        fixed ones."""
        if self.constrained is None:
            return self.mass_solve(reaction)
        known = np.zeros_like(reaction)
        known[self.fixed] = self.end_rate(t)
        rhs = reaction - self.mass_times(known)
        rhs[self.fixed] = known[self.fixed]
        return self.mass_solve(rhs, self.constrained)

    def destroy(self):
        self.mass.destroy()
        if self.constrained is not None:
            self.constrained.destroy()
            self.constrained.A.destroy()


class GradedSpace(MassSolves):
    """One graded mesh's P_k space in x, its semi-discrete system, its mass solve and the
    transfers onto it: what a DOLFINx graded mesh of either engine has (the rectangle's
    triangles of app/adapt/adapt.py, the space-time slabs' of app/adapt/adapt_slabs.py)."""

    def __init__(self, values, comm, t, timings, load_degree, layout):
        # deferred: loads PETSc, MPI
        from app.problems.semidiscrete import semidiscrete_wave

        self.layout, self.k = layout, values["degree"]
        self.planar = values["height"] is not None  # graded triangles of the rectangle
        with timings("mesh"):
            if self.planar:
                mesh = refined_rectangle(comm, values, layout)
            else:
                mesh = interval_mesh(comm, layout)
        system = semidiscrete_wave(values, comm, t, timings, load_degree, mesh=mesh)
        super().__init__(system, comm, timings)

    def state_of(self, u: np.ndarray, reaction: np.ndarray, t: float):
        """(u, v) at t of owned u and reaction (:meth:`velocity`): an IntervalFunction whole
        on every rank (1D), a :class:`app.adapt.adapt_triangles.TriangleState` (2D)."""
        v = self.velocity(reaction, t)
        if self.planar:
            return TriangleState(self.system, u, v)
        return IntervalFunction.gather(self.system.V, np.column_stack([u, v]), self.k)

    def probe(self, t: float):
        """The state that decides whether the mesh still serves at t: :meth:`state`."""
        return self.state(t)

    def transfer(self, state, t: float, transfer: str, alpha: float) -> tuple:
        """Another mesh's state onto this one at t, the Dirichlet DOFs given their data
        and its rate: (u, v, the reaction M v) owned, and the energy norm of the difference
        of the transferred state from the given one (2D: interpolation only)."""
        V, system = self.system.V, self.system
        owned = V.dofmap.index_map.size_local
        if self.planar:
            uv = state.at_dofs_of(V)
        elif transfer == "interpolate":
            uv = state(V.tabulate_dof_coordinates()[:owned, 0])
        else:  # L2 projection: M x = int state phi_i dx, exact on the union of the meshes
            here = IntervalFunction.gather(V, np.zeros((owned, 2)), self.k)
            moments = here.owned(V, here.moments(state))
            uv = np.column_stack([self.mass_solve(moments[:, i]) for i in range(2)])
        if len(self.fixed):
            uv[self.fixed, 0] = system.fixed_values(t)
            uv[self.fixed, 1] = self.end_rate(t)
        error = state.energy_difference(V, uv) if self.planar else \
            energy_difference(state, IntervalFunction.gather(V, uv, self.k), alpha)
        return uv[:, 0], uv[:, 1], self.mass_times(uv[:, 1]), error
