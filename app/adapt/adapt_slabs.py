"""``--adapt --assembly spacetime``: the graded meshes of app/adapt/adapt.py as space-time slabs
(1D).

The marking, the grading, the transfers and the run's loop are those of app/adapt/adapt.py and
app/adapt/adapt_mesh.py; this is the engine the loop drives in place of the tensor stepper. A
graded mesh's slabs are the (x, t) slab meshes of app/spacetime/slabs.py (a
:class:`app.spacetime.slabs.SlabShape` on the mesh's vertices in x, extruded along the slab's time
nodes): the run's first slab is the paper's penalized one, every later one a continuation
of the weak hand-off, and slabs of one shape on one mesh share its factorization (or level
map). Inside a mesh the hand-off is the slabs' own: u and the reaction over the positions.
Onto a new mesh the reaction becomes a velocity by a mass solve on the old mesh's P_k space
in x, u and v are transferred (interpolated or L2-projected) and the reaction is rebuilt
there, r_new = M_new v_new, as the tensor engine does.

The positions of a slab mesh are its nodes in x sorted (the node lines of
:func:`meshes.spacetime.spatial_levels`), and so are the DOFs of an
:class:`app.adapt.adapt_mesh.IntervalFunction` on the mesh's x space: the one order moves values
between the two.
"""

import time

import numpy as np

from app.adapt.adapt_mesh import GradedSpace, IntervalFunction
from app.common.compat import DOLFINX_VERSION
from app.problems.wave_problem import spatial_positions
from app.spacetime.grid import NodalGrid
from app.spacetime.level_map import LevelMap
from app.spacetime.slabs import _same_as_previous, _shape_for
from app.spacetime.system import release_petsc_garbage

__all__ = ["SlabMesh"]


class SlabMesh(GradedSpace):
    """One graded mesh of the space-time run: its x space (for the transfers) and the
    slab shapes on its vertices."""

    def __init__(self, values, comm, t, timings, vertices, exact, series=None):
        super().__init__(values, comm, t, timings, None, vertices)
        V = self.system.V
        self.values, self.comm, self.timings, self.exact = values, comm, timings, exact
        owned = V.dofmap.index_map.size_local
        self.sorted = IntervalFunction.gather(V, np.zeros((owned, 0)), self.k)
        self.shapes, self.shape, self.handoff, self.grid = [], None, None, None
        self.series = series
        if series is not None:  # the u(x) series, from now on on this mesh's nodes
            series.new_mesh(self.sorted.x)

    def begin(self, t: float) -> None:
        """The run's first slab starts from the initial data."""
        self.handoff = None

    def take_over(self, state: IntervalFunction, t: float, transfer: str, alpha: float):
        """The next slab's hand-off from another mesh's state; returns the energy norm of
        the difference of the transferred state from it."""
        u, _, reaction, error = self.transfer(state, t, transfer, alpha)
        moved = IntervalFunction.gather(self.system.V, np.column_stack([u, reaction]), self.k)
        self.handoff = (moved.values[:, :1], moved.values[:, 1:])
        return error

    def state(self, t: float) -> IntervalFunction:
        """The last slab's (u, v) at its end t: v the reaction's velocity, whole on every
        rank."""
        handoff = self.handoff.state() if isinstance(self.handoff, LevelMap) else self.handoff
        V = self.system.V
        u, reaction = (self.sorted.owned(V, column[:, 0]) for column in handoff)
        return self.state_of(u, reaction, t)

    def advance(self, axis, first: int, end: int, slab: int, record, timings) -> None:
        """The slabs from ``slab`` on that make up elements first .. end - 1, their times
        and L2 errors into ``record``, their levels into the series."""
        same, index = _same_as_previous(axis), slab
        while first < end:
            start, nodes = time.perf_counter(), axis.slabs[index]
            self.shape = _shape_for(self.shapes, self.shape, index, nodes, same[index],
                                    self.values, self.comm, self.timings, None, self.exact,
                                    self.layout)
            general = self.shape.levels is None
            with timings("solve"):
                uh, self.handoff = self.shape.advance(nodes[0], self.handoff)
            with timings("postprocess"):
                if record.errors:
                    record.l2_squares.append(self.shape.l2_error(uh) ** 2)
                self.grid = NodalGrid(uh, self.shape.columns,
                                      time_offset=nodes[0] - self.shape.nodes[0])
                if self.series is not None:  # a later slab's first level is the last's end
                    self.series.write(self.grid, first_level=0 if index == 0 else 1)
            if general:
                release_petsc_garbage(self.comm)  # the temporaries of a general slab
            record.seconds.append(time.perf_counter() - start)
            first, index = first + len(nodes) - 1, index + 1

    def finish(self, record, comm, axis, stability) -> tuple:
        """(x, u, v at T on rank 0; the run's report)."""
        grid = self.grid
        u_final, v_final = grid.rows([grid.shape[0] - 1]), grid.final_rate(self.k)
        report = record.report(comm, axis, {"eps": self.values["eps"], **stability,
                                            "dolfinx": DOLFINX_VERSION})
        report.update(handoff=self.values["handoff"], slab_first_s=round(record.seconds[0], 9),
                      slab_median_s=record.median_seconds(comm))
        return spatial_positions(self.shape.columns), u_final, v_final, report

    def destroy(self):
        for shape in self.shapes:
            shape.destroy()
        super().destroy()
