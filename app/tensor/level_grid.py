"""The tensor path's time levels as a grid: what the field outputs read from a space-time
solution (:class:`app.spacetime.grid.NodalGrid`), made from the levels U_0..U_k of each time
element.

The tensor stepper holds the values of its owned spatial DOFs at the k + 1 time nodes of
the element just solved. :class:`LevelGrid` puts such levels into a distributed vector in
grid order (level, then position; positions x fastest, then y, as the space-time grid's),
so that the u(x) series (:class:`app.io.series.SeriesWriter`), the plot's samples and the
whole field's XDMF read them through the one interface they read a space-time solution by.
:class:`LevelOutputs` feeds them element by element: the series is written as the levels
are computed, the plot keeps only the levels it draws, and only the whole field (``keep``)
holds every level (8 bytes a value: spatial DOFs x (k elements + 1) values, spread over the
ranks, as the space-time path's solution).
"""

import numpy as np
from petsc4py import PETSc

from app.spacetime.columns import fetch_entries
from app.spacetime.grid import NodalGrid

__all__ = ["LevelGrid", "LevelOutputs", "grid_positions"]


def grid_positions(coordinates: np.ndarray, comm) -> tuple[np.ndarray, np.ndarray]:
    """(every position on every rank, sorted x fastest then y; the index of each owned DOF's
    position there) from the owned DOFs' positions (x, or (x, y) rows, on exact node lines)."""
    parts = comm.allgather(coordinates)
    points = np.concatenate(parts)
    order = np.argsort(points, kind="stable") if points.ndim == 1 else \
        np.lexsort((points[:, 0], points[:, 1]))
    rank_of = np.empty(len(order), dtype=np.int64)
    rank_of[order] = np.arange(len(order))
    start = sum(len(p) for p in parts[:comm.rank])
    points = points[order]
    return points.reshape(len(points), -1), rank_of[start:start + len(coordinates)]


class LevelGrid(NodalGrid):
    """Values at the time levels ``t_levels`` over all ``points``, the owned DOFs' values
    ``values`` (shape (owned DOFs, levels)) at their positions ``owned`` (collective)."""

    def __init__(self, points, owned, values, t_levels, comm):
        self.columns, self.comm, self.points = None, comm, points
        self.t_levels = np.asarray(t_levels, dtype=float)
        self.shape = (len(self.t_levels), len(points))
        self.vec = PETSc.Vec().createMPI((PETSc.DECIDE, self.shape[0] * self.shape[1]),
                                         comm=comm)
        indices = np.arange(self.shape[0])[None, :] * self.shape[1] + owned[:, None]
        self.vec.setValues(indices.ravel().astype(PETSc.IntType), np.ravel(values))
        self.vec.assemble()

    def fetch(self, indices) -> np.ndarray:
        """Values at the given grid indices (collective; each rank asks for its own)."""
        return fetch_entries(self.vec, indices)

    def rows(self, rows, on_root: bool = True) -> np.ndarray:
        """The field at whole levels, (len(rows), positions); on rank 0 only with ``on_root``."""
        rows = np.asarray(rows)
        want = (rows[:, None] * self.shape[1] + np.arange(self.shape[1])[None, :]).ravel()
        if on_root and self.comm.rank != 0:
            want = want[:0]
        return self.fetch(want).reshape(-1, self.shape[1])

    def destroy(self):
        self.vec.destroy()


class LevelOutputs:
    """The field outputs of a tensor run, fed one element's levels at a time (:meth:`add`):
    the series (a :class:`app.io.series.SeriesWriter` or None), the plot's samples (an
    ``app.spacetime.slabs`` plot sampler or None) and, with ``keep``, every level for the whole
    field (:meth:`whole`)."""

    def __init__(self, coordinates, comm, series=None, plot=None, keep=False):
        self.comm, self.series, self.plot = comm, series, plot
        self.points, self.owned = grid_positions(coordinates, comm)
        self.kept, self.times = ([], []) if keep else (None, None)

    def add(self, index, levels, times):
        """Element ``index``'s levels (owned DOFs x k + 1) at ``times`` (k + 1): a later
        element's first level is the earlier one's last, written and kept once."""
        first = 0 if index == 0 else 1
        if self.series is not None or self.plot is not None:
            grid = LevelGrid(self.points, self.owned, levels, times, self.comm)
            if self.series is not None:
                self.series.write(grid, first_level=first)
            if self.plot is not None:
                self.plot.add(grid, index == 0)
            grid.destroy()
        if self.kept is not None:
            self.kept.append(np.array(levels[:, first:]))
            self.times.append(np.asarray(times)[first:])

    def whole(self) -> LevelGrid | None:
        """Every kept level as one grid (None without ``keep``)."""
        if self.kept is None:
            return None
        grid = LevelGrid(self.points, self.owned, np.concatenate(self.kept, axis=1),
                         np.concatenate(self.times), self.comm)
        self.kept = self.times = None
        return grid
