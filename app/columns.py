"""DOFs of a prismatic mesh addressed as (column, level): a spatial position and a time.

On a time axis (one column) or an (x, t) mesh built as a tensor product along t, every DOF
sits at one of a few spatial positions and one of a few time levels. Numbering them
``grid = (level * positions + position) * bs + component`` gives one global index per DOF
that every rank can compute from coordinates alone, and a distributed PETSc vector in that
order can answer "which DOF, or which value, is at (column, level)?" with one collective
scatter. The coupling, the time-shifted row order, the output grid and the slab hand-off
all stand on this one mechanism.
"""

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc


def _unique(values, tol):
    """Sorted distinct values, merging those closer than tol."""
    values = np.sort(values)
    if not len(values):
        return values
    keep = np.concatenate([[True], np.diff(values) > tol])
    return values[keep]


def _nearest(values, levels, tol, what):
    position = np.clip(np.searchsorted(levels, values), 1, max(len(levels) - 1, 1))
    if len(levels) == 1:
        index = np.zeros(len(values), dtype=np.int64)
    else:
        left, right = levels[position - 1], levels[position]
        index = np.where(np.abs(values - left) <= np.abs(values - right), position - 1,
                         position)
    if len(values) and np.abs(levels[index] - values).max() > tol:
        raise RuntimeError(f"DOFs off the {what} levels: the mesh is not prismatic in time")
    return index.astype(np.int64)


class TimeColumns:
    """The (column, level) grid of the DOFs of V, with time as coordinate ``time_axis``."""

    def __init__(self, V, time_axis):
        mesh = V.mesh
        self.comm = mesh.comm
        self.bs = V.dofmap.index_map_bs
        index_map = V.dofmap.index_map
        owned = index_map.size_local
        coords = V.tabulate_dof_coordinates()[:owned]
        gdim = mesh.geometry.dim
        space = [i for i in range(gdim) if i != time_axis]
        if len(space) > 1:
            raise NotImplementedError("only one space dimension is supported")
        extent = self.comm.allreduce(np.ptp(coords[:, :gdim], axis=0).max(initial=0.0)
                                     if owned else 0.0, op=MPI.MAX)
        tol = 1e-9 * max(extent, 1e-300)
        t = coords[:, time_axis]
        x = coords[:, space[0]] if space else np.zeros(owned)
        self.levels = _unique(np.concatenate(self.comm.allgather(_unique(t, tol))), tol)
        self.positions = _unique(np.concatenate(self.comm.allgather(_unique(x, tol))), tol)
        blocks = self.comm.allreduce(owned, op=MPI.SUM)
        if blocks != len(self.levels) * len(self.positions):
            raise RuntimeError("the DOFs do not form a (position x time level) grid: the mesh "
                               "is not prismatic in time")
        self.level = _nearest(t, self.levels, tol, "time")
        self.position = _nearest(x, self.positions, tol, "spatial")
        self.size = blocks * self.bs
        self.shape = (len(self.levels), len(self.positions), self.bs)
        first = index_map.local_range[0] * self.bs
        self.owned_dofs = first + np.arange(owned * self.bs, dtype=np.int64)
        self.owned_grid = self.grid_index(np.repeat(self.level, self.bs),
                                          np.repeat(self.position, self.bs),
                                          np.tile(np.arange(self.bs), owned))
        self._dofs = self.to_grid(self.owned_dofs.astype(float))
        self._profiles = {}

    def grid_index(self, level, position, component=0):
        """Global grid index of (level, position, component); arrays broadcast."""
        return (np.asarray(level) * self.shape[1] + position) * self.bs + component

    def to_grid(self, owned_values):
        """A distributed vector in grid order from values at this rank's owned DOFs."""
        vec = PETSc.Vec().createMPI(self.size, comm=self.comm)
        vec.setValues(self.owned_grid.astype(PETSc.IntType), owned_values)
        vec.assemble()
        return vec

    def fetch(self, vec, grid_indices):
        """Entries of a grid-ordered vector at any grid indices (collective)."""
        indices = np.asarray(grid_indices, dtype=PETSc.IntType).ravel()
        out = PETSc.Vec().createSeq(len(indices), comm=PETSc.COMM_SELF)
        source = PETSc.IS().createGeneral(indices, comm=PETSc.COMM_SELF)
        scatter = PETSc.Scatter().create(vec, source, out, None)
        scatter.scatter(vec, out, addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        values = out.getArray().copy()
        for obj in (scatter, source, out):
            obj.destroy()
        return values

    def dofs(self, grid_indices):
        """Global DOF numbers at the given grid indices (collective)."""
        return np.rint(self.fetch(self._dofs, grid_indices)).astype(np.int64)

    def owned_grid_parts(self):
        """(level, position, component) of each owned DOF."""
        g = self.owned_grid
        return g // (self.bs * self.shape[1]), (g // self.bs) % self.shape[1], g % self.bs

    def profile(self, vec, level):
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

    def at_level(self, level):
        """(local indices, positions, components) of this rank's owned DOFs at a level."""
        levels, positions, components = self.owned_grid_parts()
        local = np.nonzero(levels == level)[0]
        return local, positions[local], components[local]

    def selection(self, rows, cols):
        """The AIJ matrix with a one at each (rows[i], cols[i]); any rank may name any row."""
        S = PETSc.Mat().createAIJ(((len(self.owned_dofs), self.size),
                                   (len(self.owned_dofs), self.size)), nnz=(1, 1),
                                  comm=self.comm)
        S.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
        for r, c in zip(np.asarray(rows).tolist(), np.asarray(cols).tolist()):
            S.setValue(r, c, 1.0)
        S.assemble()
        return S
