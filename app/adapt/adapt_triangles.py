"""Graded triangle meshes of the rectangle for adaptive slabs, and P_k functions moved
between them (2D).

The rectangle [0, L] x [0, H] is cut into blocks of ``coarse`` x ``coarse`` cells of the
fine grid of ``nx`` x ``ny`` squares. The base mesh has one square, cut in two triangles, a
block; a graded mesh refines the triangles of the marked blocks log2(coarse) times
(DOLFINx's refinement of marked edges: a marked triangle is cut in four, its neighbours
just enough to stay conforming). Marked blocks then hold the triangles of the fine grid
itself, every square cut in two along alternating diagonals (DiagonalType.left_right,
checked in the tests), and every node of any graded mesh lies on the fine grid's Q_k node
lines. Quadrilaterals do not refine in DOLFINx 0.5 or 0.9: triangles do.

Two graded meshes are nested wherever both are regular (inside marked blocks, inside
unmarked ones), not in the transition cells between: u and v move onto a new mesh by
interpolation, P_k at the new nodes evaluated in the old mesh's cells (its bounding-box
tree, every rank searching its own cells), exact where the new mesh refines the old.
"""

import numpy as np

__all__ = ["TriangleState", "block_grid", "block_slack", "check_triangle_blocks", "evaluate_at",
           "lattice_triangles", "mark_blocks_2d", "node_keys", "refined_rectangle",
           "vertex_mask"]


def block_grid(values) -> tuple[np.ndarray, np.ndarray]:
    """The block edges in x and in y (each increasing, from 0 to L or H)."""
    coarse = values["adapt_coarse"]
    return (np.linspace(0.0, values["length"], values["nx"] // coarse + 1),
            np.linspace(0.0, values["height"], values["ny"] // coarse + 1))


def check_triangle_blocks(values) -> str | None:
    """Why the blocks cannot be made (None: they can): ``coarse`` a power of two that
    divides --nx and --ny."""
    coarse, nx, ny = values["adapt_coarse"], values["nx"], values["ny"]
    if coarse & (coarse - 1):
        return f"on triangles a coarse cell is refined in halves: --adapt-coarse {coarse} is no " \
               "power of two"
    if nx % coarse or ny % coarse:
        return f"on triangles --adapt-coarse {coarse} must divide --nx {nx} and --ny {ny}"
    return None


def mark_blocks_2d(points: np.ndarray, indicator: np.ndarray, edges, threshold: float,
                   margin: float) -> np.ndarray:
    """Which blocks (rows y, columns x) are fine: those where the indicator, given at the
    ``points`` (rows x, y), reaches ``threshold`` times its maximum (a point on a block's
    border counts for every block it touches), widened by ``margin`` (a distance) in x and
    in y. A zero threshold marks every block."""
    peak = np.zeros((len(edges[1]) - 1, len(edges[0]) - 1))
    for iy, ix in _touched_blocks(points, edges):
        np.maximum.at(peak, (iy, ix), indicator)
    hot = np.argwhere(peak >= threshold * float(np.max(indicator, initial=0.0)))
    near = []
    for axis, edge in zip((0, 1), (edges[1], edges[0])):  # (rows, columns) near a hot one
        start, end = edge[:-1], edge[1:]
        near.append((end[None, :] > start[hot[:, axis], None] - margin) &
                    (start[None, :] < end[hot[:, axis], None] + margin))
    return np.einsum("hy,hx->yx", *near) > 0


def block_slack(points: np.ndarray, indicator: np.ndarray, edges, threshold: float,
                marked: np.ndarray) -> float:
    """The distance from the hot blocks (the indicator at ``threshold`` of its maximum) to
    the nearest block not ``marked``, the larger of its gaps in x and in y as the marking's
    margin is (inf: none; 0: a hot block is not marked): how far the wave can travel
    before it leaves the fine zone."""
    hot = np.argwhere(mark_blocks_2d(points, indicator, edges, threshold, 0.0))
    coarse = np.argwhere(~np.asarray(marked))
    if not len(hot) or not len(coarse):
        return np.inf
    gaps = []
    for axis, edge in zip((0, 1), (edges[1], edges[0])):  # rows (y), columns (x)
        start, end = edge[:-1], edge[1:]
        a, b = start[hot[:, axis]], end[hot[:, axis]]
        c, d = start[coarse[:, axis]], end[coarse[:, axis]]
        gaps.append(np.maximum(np.maximum(c[None, :] - b[:, None], a[:, None] - d[None, :]),
                               0.0))
    return float(np.maximum(*gaps).min())


def refined_rectangle(comm, values, marked: np.ndarray):
    """The graded mesh of the marked blocks: the base mesh of one square (two triangles)
    a block, the triangles of the marked blocks refined log2(coarse) times."""
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.mesh

    from app.common.compat import refine_marked

    edges = block_grid(values)
    mesh = dolfinx.mesh.create_rectangle(
        comm, [[0.0, 0.0], [values["length"], values["height"]]],
        [len(edges[0]) - 1, len(edges[1]) - 1], dolfinx.mesh.CellType.triangle,
        diagonal=dolfinx.mesh.DiagonalType.left_right)
    for _ in range(int(np.log2(values["adapt_coarse"]))):
        mesh.topology.create_entities(1)
        mesh.topology.create_connectivity(1, 2)  # the edges' midpoints ask for it (0.9)
        count = mesh.topology.index_map(1)
        local = np.arange(count.size_local + count.num_ghosts, dtype=np.int32)
        middle = dolfinx.mesh.compute_midpoints(mesh, 1, local)[:, :2]
        mesh = refine_marked(mesh, local[_in_marked(middle, edges, marked)])
    return mesh


def _in_marked(points: np.ndarray, edges, marked: np.ndarray) -> np.ndarray:
    """Whether each point lies in a marked block, its border included."""
    hits = np.zeros(len(points), dtype=bool)
    for iy, ix in _touched_blocks(points, edges):
        hits |= marked[iy, ix]
    return hits


def _touched_blocks(points: np.ndarray, edges) -> list:
    """(row, column) index arrays of the blocks each point touches: four pairs, the block
    on each side of a border the point lies on (the same block four times inside one)."""
    sides = []
    for axis, edge in enumerate(edges):
        tol = 1e-9 * (edge[-1] - edge[0])
        sides.append([np.clip(np.searchsorted(edge, points[:, axis] + shift, side="right") - 1,
                              0, len(edge) - 2) for shift in (-tol, tol)])
    return [(iy, ix) for iy in sides[1] for ix in sides[0]]


def evaluate_at(functions, points: np.ndarray) -> np.ndarray:
    """The functions (of one mesh) at the points (rows x, y; the same on every rank), a
    column per function: each rank evaluates in its own cells, the first rank that found a
    point gives its value (collective)."""
    # deferred: loads DOLFINx, UFL, MPI
    from mpi4py import MPI

    from app.common.compat import first_colliding_cells

    mesh = functions[0].function_space.mesh
    comm = mesh.comm
    # onto the rectangle: a DOF position of another mesh of it may lie outside by round-off
    # (-2e-17 measured at a corner), where no cell's bounding box holds it
    corners = mesh.geometry.x[:, :2]
    low, high = np.empty(2), np.empty(2)
    comm.Allreduce(corners.min(axis=0, initial=np.inf), low, op=MPI.MIN)
    comm.Allreduce(corners.max(axis=0, initial=-np.inf), high, op=MPI.MAX)
    X = np.column_stack([np.clip(points, low, high), np.zeros(len(points))])
    cells = first_colliding_cells(mesh, X)
    found = cells >= 0
    rank = np.where(found, comm.rank, comm.size).astype(np.int64)
    first = np.empty_like(rank)
    comm.Allreduce(rank, first, op=MPI.MIN)
    if np.any(first == comm.size):
        raise RuntimeError("a point of the new mesh lies in no cell of the old one")
    values = np.zeros((len(points), len(functions)))
    mine = first == comm.rank
    if np.any(mine):
        for j, function in enumerate(functions):
            values[mine, j] = function.eval(X[mine], cells[mine])[:, 0]
    out = np.empty_like(values)
    comm.Allreduce(values, out, op=MPI.SUM)
    return out


class TriangleState:
    """The (u, v) a slab hands on from a graded triangle mesh: v the reaction's velocity,
    both as DOLFINx Functions of the old mesh, with its mass and stiffness matrices for the
    energy norm of what a transfer changes."""

    def __init__(self, system, u: np.ndarray, v: np.ndarray):
        # deferred: loads DOLFINx, UFL, MPI
        from dolfinx import fem

        self.system, self.functions = system, []
        self._gathered = (None, None)  # (alpha, the indicator's points and values)
        for owned in (u, v):
            function = fem.Function(system.V)
            function.x.array[:len(owned)] = owned
            function.x.scatter_forward()
            self.functions.append(function)

    def owned(self) -> np.ndarray:
        """The owned DOFs' (u, v) of the old mesh, a column each."""
        owned = self.system.V.dofmap.index_map.size_local
        return np.column_stack([f.x.array[:owned] for f in self.functions])

    def at_dofs_of(self, V) -> np.ndarray:
        """(u, v) at the owned DOFs of V, a space of another mesh over the same ranks:
        its P_k interpolation (collective)."""
        return evaluate_at(self.functions, _gathered_dofs(V))[_own_rows(V)]

    def indicator(self, alpha: float) -> tuple[np.ndarray, np.ndarray]:
        """(points, |u| + |v| / a) at every owned DOF of the old mesh, on every rank; gathered
        once a state (a look marks the blocks and measures the slack from it)."""
        if self._gathered[0] != alpha:
            V, (u, v) = self.system.V, self.owned().T
            parts = V.mesh.comm.allgather((_owned_points(V), np.abs(u) + np.abs(v) / alpha))
            self._gathered = (alpha, tuple(np.concatenate([p[i] for p in parts])
                                           for i in range(2)))
        return self._gathered[1]

    def energy_difference(self, V, uv: np.ndarray) -> float:
        """The energy norm sqrt(dv' M dv + du' K du) (K carries a^2) of the old state
        less the new one (owned values ``uv`` of V) interpolated back onto the old mesh:
        exact where either mesh refines the other (collective)."""
        back = TriangleState(_Space(V), uv[:, 0], uv[:, 1]).at_dofs_of(self.system.V)
        difference = self.owned() - back
        total = 0.0
        for column, matrix in ((1, self.system.M), (0, self.system.K)):
            x, y = matrix.createVecRight(), matrix.createVecLeft()
            x.array[:] = difference[:, column]
            matrix.mult(x, y)
            total += x.dot(y)
        return float(np.sqrt(max(total, 0.0)))


class _Space:
    """A stand-in for a semi-discrete system that only carries its space V."""

    def __init__(self, V):
        self.V = V


def _owned_points(V) -> np.ndarray:
    return V.tabulate_dof_coordinates()[:V.dofmap.index_map.size_local, :2]


def _gathered_dofs(V) -> np.ndarray:
    """Every rank's owned DOF positions of V, in rank order, on every rank."""
    return np.concatenate(V.mesh.comm.allgather(_owned_points(V)))


def _own_rows(V) -> slice:
    """This rank's rows in :func:`_gathered_dofs`."""
    counts = V.mesh.comm.allgather(V.dofmap.index_map.size_local)
    start = sum(counts[:V.mesh.comm.rank])
    return slice(start, start + counts[V.mesh.comm.rank])


def node_keys(values, points) -> np.ndarray:
    """An integer for each point (rows x, y) on the fine grid's Q_k node lines: its line
    in x times the lines in y, plus its line in y."""
    k = values["degree"]
    steps = np.array([values["length"] / (values["nx"] * k),
                      values["height"] / (values["ny"] * k)])
    index = np.rint(np.asarray(points)[:, :2] / steps).astype(np.int64)
    return index[:, 0] * (values["ny"] * k + 1) + index[:, 1]


def vertex_mask(values, mesh, positions) -> np.ndarray | None:
    """Which positions (rows x, y on the fine Q_k node lines; rank 0) are vertices of the
    mesh (collective; None off rank 0)."""
    vertices = mesh.comm.gather(mesh.geometry.x[:, :2])
    if mesh.comm.rank != 0:
        return None
    return np.isin(node_keys(values, positions),
                   node_keys(values, np.concatenate(vertices)))


def lattice_triangles(values, V, points) -> np.ndarray | None:
    """The triangles of the series on V's mesh (rank 0; None elsewhere): every P_k cell
    cut into k^2 triangles through its nodes, each node given by its row in ``points``
    (every DOF's position on the fine node lines, in any order; rank 0's). Collective."""
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import cell_dofs, geometry_nodes

    k, mesh = values["degree"], V.mesh
    owned = mesh.topology.index_map(2).size_local
    corners = mesh.geometry.x[geometry_nodes(mesh)[:owned], :2]          # (c, 3, 2)
    dofs = cell_dofs(V)[:owned]                                          # (c, n)
    X = V.tabulate_dof_coordinates()[:, :2][dofs]                        # (c, n, 2)
    J = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=2)
    st = np.einsum("cij,cnj->cni", np.linalg.inv(J), X - corners[:, None, 0])
    i, j = (np.rint(k * st[..., m]).astype(np.int64) for m in range(2))
    slot = np.full((len(dofs), (k + 1) ** 2), -1, dtype=np.int64)
    np.put_along_axis(slot, i + (k + 1) * j, np.arange(dofs.shape[1])[None, :], axis=1)
    local = []
    for b in range(k):
        for a in range(k - b):
            local.append([(a, b), (a + 1, b), (a, b + 1)])
            if a + b < k - 1:
                local.append([(a + 1, b), (a + 1, b + 1), (a, b + 1)])
    codes = np.array([[a + (k + 1) * b for a, b in tri] for tri in local])  # (k^2, 3)
    node = np.take_along_axis(slot, codes.reshape(1, -1).repeat(len(dofs), 0), axis=1)
    keys = node_keys(values, np.take_along_axis(
        X, node[..., None].repeat(2, axis=2), axis=1).reshape(-1, 2))
    parts = mesh.comm.gather(keys)
    if mesh.comm.rank != 0:
        return None
    sorted_keys = node_keys(values, points)
    order = np.argsort(sorted_keys)
    found = order[np.searchsorted(sorted_keys[order], np.concatenate(parts))]
    return found.reshape(-1, 3)
