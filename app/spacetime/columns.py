"""DOFs of a prismatic mesh addressed as (position, level): a spatial node and a time.

On a time axis (one position) or a space-time mesh built as a tensor product along t,
every DOF sits at one of a few spatial positions and one of a few time levels. Numbering
them ``grid = (level * positions + position) * bs + component`` gives one global index per
DOF that every rank can compute, and a distributed PETSc vector in that order can answer
"which DOF, or which value, is at (position, level)?" with one collective scatter. The
penalty, the time-shifted row order, the output grid and the slab hand-off all stand on
this one mechanism.

The time levels come from the time axis the mesh was built on, and in a box the spatial
positions from its node lines in each direction (x fastest, then y): a DOF is placed by
the nearest level of each, never by comparing DOF coordinates with one another. Without
known node lines (a spatial mesh read from a file) the positions are the distinct
spatial points of the DOFs.
"""

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from meshes.spacetime import nearest_level, time_coordinate

__all__ = ["TimeColumns", "fetch_entries"]


def _distinct_points(points, comm):
    """The distinct rows of every rank's points, sorted by their last coordinate first."""
    every = np.concatenate(comm.allgather(points))
    extent = np.ptp(every, axis=0).max(initial=0.0) if len(every) else 0.0
    keys = np.round(every / max(1e-9 * extent, 1e-300)).astype(np.int64)
    _, first = np.unique(keys[:, ::-1], axis=0, return_index=True)
    return every[first]


def fetch_entries(vec: PETSc.Vec, indices) -> np.ndarray:
    """Entries of a distributed vector at any global indices, on the rank asking
    (collective; each rank asks for its own)."""
    indices = np.asarray(indices, dtype=PETSc.IntType).ravel()
    out = PETSc.Vec().createSeq(len(indices), comm=PETSc.COMM_SELF)
    source = PETSc.IS().createGeneral(indices, comm=PETSc.COMM_SELF)
    scatter = PETSc.Scatter().create(vec, source, out, None)
    scatter.scatter(vec, out, addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    values = out.getArray().copy()
    for obj in (scatter, source, out):
        obj.destroy()
    return values


class TimeColumns:
    """The (position, level) grid of the DOFs of V.

    Args:
        V: a function space on a prismatic space-time mesh (or a time axis).
        levels: the times of the time levels, sorted (:meth:`TimeAxis.levels`).
        node_lines: for a box, the node coordinates along each spatial direction
            (:func:`meshes.spacetime.spatial_levels`); None to take the distinct spatial
            points of the DOFs.
    """

    def __init__(self, V, levels, node_lines=None):
        mesh = V.mesh
        self.comm = mesh.comm
        self.bs = V.dofmap.index_map_bs
        index_map = V.dofmap.index_map
        owned = index_map.size_local
        coords = V.tabulate_dof_coordinates()[:owned]
        time = time_coordinate(mesh)
        self.node_lines = node_lines
        self.levels = np.asarray(levels, dtype=float)
        self.level = nearest_level(coords[:, time], self.levels, "time")
        space = coords[:, :time]
        if time == 0:  # a time axis: one position
            self.points, self.position = np.zeros((1, 0)), np.zeros(owned, dtype=np.int64)
        elif node_lines is not None:
            index = [nearest_level(space[:, i], line, "spatial")
                     for i, line in enumerate(node_lines)]
            counts = [len(line) for line in node_lines]
            self.position = np.ravel_multi_index(index[::-1], counts[::-1]).astype(np.int64)
            grids = np.meshgrid(*node_lines[::-1], indexing="ij")
            self.points = np.stack([g.ravel() for g in grids[::-1]], axis=-1)
        else:
            self.points = _distinct_points(space, self.comm)
            self.position = self.match(space)
        blocks = self.comm.allreduce(owned, op=MPI.SUM)
        if blocks != len(self.levels) * len(self.points):
            raise RuntimeError("the DOFs do not form a (position x time level) grid: the mesh "
                               "is not prismatic in time")
        self.size = blocks * self.bs
        self.shape = (len(self.levels), len(self.points), self.bs)
        first = index_map.local_range[0] * self.bs
        self.owned_dofs = first + np.arange(owned * self.bs, dtype=np.int64)
        self.owned_grid = self.grid_index(np.repeat(self.level, self.bs),
                                          np.repeat(self.position, self.bs),
                                          np.tile(np.arange(self.bs), owned))
        self._dofs = self.to_grid(self.owned_dofs.astype(float))
        self._profiles = {}

    def match(self, space):
        """Position of each spatial point among ``self.points`` (which hold them all)."""
        extent = np.ptp(self.points, axis=0).max(initial=0.0) if len(self.points) else 0.0
        scale = max(1e-9 * extent, 1e-300)
        keys = {tuple(k): i for i, k in
                enumerate(np.round(self.points / scale).astype(np.int64).tolist())}
        return np.array([keys[tuple(k)] for k in
                         np.round(space / scale).astype(np.int64).tolist()], dtype=np.int64)

    def grid_index(self, level, position, component=0) -> np.ndarray:
        """Global grid index of (level, position, component); arrays broadcast."""
        return (np.asarray(level) * self.shape[1] + position) * self.bs + component

    def to_grid(self, owned_values: np.ndarray) -> PETSc.Vec:
        """A distributed vector in grid order from values at this rank's owned DOFs."""
        vec = PETSc.Vec().createMPI(self.size, comm=self.comm)
        vec.setValues(self.owned_grid.astype(PETSc.IntType), owned_values)
        vec.assemble()
        return vec

    def fetch(self, vec: PETSc.Vec, grid_indices) -> np.ndarray:
        """Entries of a grid-ordered vector at any grid indices (collective)."""
        return fetch_entries(vec, grid_indices)

    def dofs(self, grid_indices) -> np.ndarray:
        """Global DOF numbers at the given grid indices (collective)."""
        return np.rint(self.fetch(self._dofs, grid_indices)).astype(np.int64)

    def owned_grid_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(level, position, component) of each owned DOF."""
        g = self.owned_grid
        return g // (self.bs * self.shape[1]), (g // self.bs) % self.shape[1], g % self.bs

    def profile(self, vec: PETSc.Vec, level: int) -> np.ndarray:
        """Entries of a DOF-ordered vector at one time level over all positions, shape
        (positions, bs), on every rank (collective; one cached scatter per level)."""
        if level not in self._profiles:
            positions = np.arange(self.shape[1])[:, None]
            dofs = self.dofs(self.grid_index(level, positions, np.arange(self.bs)))
            out = PETSc.Vec().createSeq(len(dofs), comm=PETSc.COMM_SELF)
            source = PETSc.IS().createGeneral(dofs.astype(PETSc.IntType), comm=PETSc.COMM_SELF)
            self._profiles[level] = (PETSc.Scatter().create(vec, source, out, None), out)
        scatter, out = self._profiles[level]
        scatter.scatter(vec, out, addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        return out.getArray().reshape(self.shape[1], self.bs).copy()

    def at_level(self, level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(local indices, positions, components) of this rank's owned DOFs at a level."""
        levels, positions, components = self.owned_grid_parts()
        local = np.nonzero(levels == level)[0]
        return local, positions[local], components[local]

    def selection(self, rows, cols) -> PETSc.Mat:
        """The AIJ matrix with a one at each (rows[i], cols[i]); any rank may name any row."""
        S = PETSc.Mat().createAIJ(((len(self.owned_dofs), self.size),
                                   (len(self.owned_dofs), self.size)), nnz=(1, 1),
                                  comm=self.comm)
        S.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
        for r, c in zip(np.asarray(rows).tolist(), np.asarray(cols).tolist()):
            S.setValue(r, c, 1.0)
        S.assemble()
        return S
