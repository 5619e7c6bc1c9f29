"""The nodal values of a Q_k solution on a space-time mesh, addressed as a tensor grid.

With equispaced nodes every DOF of Q_k on a prismatic mesh sits on the grid of spatial
positions times time levels (each time element split in k), the (position, level) grid of
:class:`app.spacetime.columns.TimeColumns`. The values live in a distributed vector in grid order;
refined Q1 output, the u(x) time series, the final-time profile and the plots all fetch
what they need from it, without assuming a single node and without interpolating between
meshes.
"""

import numpy as np

from app.spacetime.columns import TimeColumns
from meshes.spacetime import nearest_level

__all__ = ["NodalGrid", "element_rate"]


class NodalGrid:
    """Grid view of a DOLFINx Function on a space-time mesh (scalar, or blocked: the values
    of whole time levels then have a trailing component axis; :meth:`indices_of` and the
    field outputs that use it are scalar).

    ``time_offset`` is added to the mesh's times: a slab mesh stands for later slabs of
    its shape (their times are the mesh's plus the slab's offset).
    """

    def __init__(self, uh, columns: TimeColumns, time_offset: float = 0.0):
        self.columns = columns
        self.comm = columns.comm
        self.points = columns.points
        self.t_levels = columns.levels + time_offset
        self.shape = columns.shape[:2]
        owned = len(columns.owned_dofs)
        self.vec = columns.to_grid(uh.x.array[:owned])

    def indices_of(self, coords: np.ndarray) -> np.ndarray:
        """Grid index of each point (rows of x, t or x, y, t coordinates) of a mesh whose
        vertices are grid points."""
        d = self.points.shape[1]
        j = nearest_level(coords[:, d], self.t_levels, "time")
        return j * self.shape[1] + self.positions_of(coords[:, :d])

    def positions_of(self, space: np.ndarray) -> np.ndarray:
        """Position of each spatial point (rows of x or x, y) that is a grid position."""
        if self.columns is not None and self.columns.node_lines is None and \
                self.points.shape[1] > 1:  # a mesh file's
            return self.columns.match(space)
        if self.points.shape[1] == 1:
            return nearest_level(space[:, 0], self.points[:, 0], "spatial")
        across = int(np.count_nonzero(self.points[:, 1] == self.points[0, 1]))
        ix = nearest_level(space[:, 0], self.points[:across, 0], "spatial")
        iy = nearest_level(space[:, 1], self.points[::across, 1], "spatial")
        return iy * across + ix

    def fetch(self, indices) -> np.ndarray:
        """Values at the given grid indices (collective; each rank asks for its own)."""
        return self.columns.fetch(self.vec, indices)

    def rows(self, rows, on_root: bool = True) -> np.ndarray:
        """The field at whole t-levels, as an array (len(rows), positions), or (len(rows),
        positions, components) for a blocked space.

        With ``on_root`` only rank 0 receives it (the others get an empty array).
        """
        rows, bs = np.asarray(rows), self.columns.bs
        want = self.columns.grid_index(rows[:, None, None], np.arange(self.shape[1])[:, None],
                                       np.arange(bs)).ravel()
        if on_root and self.comm.rank != 0:
            want = want[:0]
        values = self.fetch(want).reshape(-1, self.shape[1], bs)
        return values[..., 0] if bs == 1 else values

    def final_rate(self, degree: int) -> np.ndarray:
        """u_t at the final time over the positions (on rank 0; empty elsewhere)."""
        rate = element_rate(self.columns, self.vec, degree)
        return rate if self.comm.rank == 0 else rate[:0]


def element_rate(columns: TimeColumns, grid_vec, degree: int, first: bool = False):
    """u_t at the final (or, ``first``, the initial) time at every position, on all ranks
    (shape (positions,), or (positions, components) for a blocked space).

    Along a line of nodal positions the Q_k solution is the 1D Lagrange polynomial through
    its k + 1 values in the last (first) time element, so this is the exact discrete u_t
    there.
    """
    # deferred: loads DOLFINx, UFL
    from app.common.compat import reference_element

    element = reference_element("interval", degree)
    slope = element.tabulate(1, np.array([[0.0 if first else 1.0]]))[1, 0, :, 0]
    # basix orders interval nodes: vertex 0, vertex 1, then the interior ones
    order = [0] + list(range(2, degree + 1)) + [1]
    levels = np.arange(degree + 1) if first else \
        np.arange(columns.shape[0] - degree - 1, columns.shape[0])
    positions, bs = np.arange(columns.shape[1]), columns.bs
    values = columns.fetch(grid_vec, columns.grid_index(levels[:, None, None],
                                                        positions[None, :, None], np.arange(bs)))
    t = columns.levels
    h = t[degree] - t[0] if first else t[-1] - t[-degree - 1]
    rate = np.asarray(slope)[order] @ values.reshape(len(levels), -1) / h
    return rate if bs == 1 else rate.reshape(-1, bs)
