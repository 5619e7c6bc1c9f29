"""``--adapt``: slabs with graded spatial meshes of their own, fine where the wave is.

The paper's answer to problems too large for one system (Figs. 9-10): cut the (x, t)
domain into slabs and, in each, use fine elements only where the wave is. Every
``--adapt-every`` slabs a new interval mesh is cut from the fine grid of ``--nx`` cells
(app/adapt/adapt_mesh.py): fine in the blocks of ``--adapt-coarse`` cells where the indicator
``|u| + |v| / a`` of the incoming state reaches ``--adapt-threshold`` of its maximum,
widened by the distance a wave travels while the mesh serves (a x its duration), one
coarse cell a block elsewhere. On the rectangle (2D) the blocks are squares of
``--adapt-coarse`` x ``--adapt-coarse`` fine cells and the graded mesh is of triangles, the
marked blocks' refined (app/adapt/adapt_triangles.py). A mesh equal to the one before is kept,
with its factors.

The slabs are stepped by the tensor engine (app/tensor/tensor.py) with the weak hand-off, or (1D)
with ``--assembly spacetime`` solved as space-time slabs (app/adapt/adapt_slabs.py). Its
state at a slab's end is the displacement u and the reaction r (a dual quantity,
``int phi_i u_t dx``). Onto a new mesh: v = M_old^-1 r (a mass solve), u and v
interpolated (or L2-projected, ``--adapt-transfer``) onto the new mesh, exact where the
new mesh is the finer, and the reaction rebuilt, r_new = M_new v_new. The energy norm of
what the transfer changed is reported per hand-off (``handoff_error``). In 2D the transfer
is interpolation (the meshes are not nested in their transition cells, where an L2
projection would need the two meshes' intersections).
"""

import numpy as np
from mpi4py import MPI

from app.adapt.adapt_mesh import GradedSpace, graded_vertices, mark_blocks
from app.adapt.adapt_slabs import SlabMesh
from app.adapt.adapt_triangles import block_grid, lattice_triangles, mark_blocks_2d, vertex_mask
from app.common.timing import Phases
from app.problems.exact import wave_exact_solution
from app.problems.results import WaveResult, add_final_errors, report_header
from app.problems.stepping import final_state
from app.tensor.level_grid import LevelOutputs
from app.tensor.tensor_wave import load_degrees, tensor_report, tensor_stepper
from meshes.grading import refined_levels

__all__ = ["run_adaptive_wave"]


class _Mesh(GradedSpace):
    """One graded mesh of the tensor run: its space and the stepper on it."""

    def __init__(self, values, comm, t, timings, degrees, layout, series=None):
        super().__init__(values, comm, t, timings, degrees.get("L"), layout)
        self.values = values
        with timings("assemble"):
            self.stepper = tensor_stepper(values, comm, self.system, degrees)
        self.outputs = None
        if series is not None:  # the u(x) series, from now on on this mesh's nodes
            self.outputs = LevelOutputs(self.system.coordinates, comm, series)
            if self.planar:
                series.new_mesh(self.outputs.points, lattice_triangles(
                    values, self.system.V, self.outputs.points))
            else:
                series.new_mesh(self.outputs.points[:, 0])

    def begin(self, t: float) -> None:
        self.stepper.start(t)

    def advance(self, axis, first: int, end: int, slab: int, record, timings) -> None:
        """Elements first .. end - 1 (slabs from ``slab`` on), their figures into
        ``record``."""
        t_nodes, last = axis.nodes, axis.elements - 1
        for n in range(first, end):
            with timings("solve"):
                self.stepper.step(t_nodes[n], t_nodes[n + 1] - t_nodes[n], first=n == 0,
                                  checked=n == last)
                if self.outputs is not None:
                    self.outputs.add(n, self.stepper.levels,
                                     refined_levels(t_nodes[n:n + 2], self.k))
            with timings("postprocess"):
                record.step(self.stepper, n == 0, axis)

    def state(self, t: float):
        """The stepper's (u, v) at t, v the reaction's velocity (:meth:`state_of`)."""
        return self.state_of(self.stepper.levels[:, -1], self.stepper.reaction, t)

    def take_over(self, state, t: float, transfer: str, alpha: float):
        """Start the stepper at t from another mesh's state; returns the energy norm of
        the difference of the transferred state from it."""
        u, v, reaction, error = self.transfer(state, t, transfer, alpha)
        self.system.v0 = v
        self.stepper.resume(t, u, reaction)
        return error

    def finish(self, record, comm, axis, stability) -> tuple:
        """(x, u, v at T on rank 0; the run's report)."""
        x_levels, u_final, v_final, _ = final_state(self.system, self.stepper, comm)
        report = record.report(comm, axis, {"eps": self.values["eps"], **stability,
                                            **record.first})
        report.update(later_elements=self.stepper.later_path,
                      later_element_median_s=record.median_seconds(comm))
        return x_levels, u_final, np.zeros(0) if v_final is None else v_final, report

    def destroy(self):
        self.stepper.destroy()
        super().destroy()


def _groups(axis, every: int) -> list:
    """(first element, end element, slabs) of each run of ``every`` slabs one mesh serves."""
    sizes = [len(nodes) - 1 for nodes in axis.slabs]
    ends = np.cumsum([0] + sizes)
    return [(int(ends[i]), int(ends[min(i + every, len(sizes))]),
             sizes[i:i + every]) for i in range(0, len(sizes), every)]


def _layout(values, state, duration: float) -> np.ndarray:
    """The graded mesh for a state (None: the initial data) that serves ``duration``: its
    vertices (1D) or its marked blocks (2D)."""
    nx, length, alpha = values["nx"], values["length"], values["alpha"]
    margin = alpha * duration
    if values["height"] is not None:
        return _marked_blocks(values, state, margin)
    fine = np.linspace(0.0, length, nx + 1)
    if state is None:
        u, v = (values[key].evaluate(x=fine) for key in ("u0", "v0"))
    else:
        u, v = state(fine).T
    marked = mark_blocks(np.abs(u) + np.abs(v) / alpha, nx, values["adapt_coarse"],
                         values["adapt_threshold"], margin, length)
    return graded_vertices(marked, nx, values["adapt_coarse"], length)


def _marked_blocks(values, state, margin: float) -> np.ndarray:
    """The blocks of the rectangle fine for a state (None: the initial data, at the fine
    grid's vertices; else at the old mesh's DOFs)."""
    if state is None:
        x, y = (np.linspace(0.0, values[key], values[n] + 1)
                for key, n in (("length", "nx"), ("height", "ny")))
        points = np.column_stack([a.ravel() for a in np.meshgrid(x, y)])
        u, v = (values[key].evaluate(x=points[:, 0], y=points[:, 1]) for key in ("u0", "v0"))
        indicator = np.abs(u) + np.abs(v) / values["alpha"]
    else:
        points, indicator = state.indicator(values["alpha"])
    return mark_blocks_2d(points, indicator, block_grid(values), values["adapt_threshold"],
                          margin)


def run_adaptive_wave(values, axis, comm, stability, series=None) -> WaveResult:
    """The PWR wave on graded meshes, one every --adapt-every slabs, on the tensor engine
    or (``--assembly spacetime``) in space-time slabs; its WaveResult, with ``meshes``
    (each mesh's start and end time and layout) for the plot; ``series`` (an
    :class:`app.io.series.SeriesWriter`) takes every level on its mesh."""
    timings = Phases(comm, echo=not values["quiet"])
    engine = "space-time slabs" if values["assembly"] == "spacetime" else "tensor"
    timings.say(f"PWR wave ({engine}, adaptive, k = {values['degree']}): up to "
                f"{values['nx']} elements, {len(axis.slabs)} slabs, {comm.size} rank(s)")
    exact, t_nodes = wave_exact_solution(values), axis.nodes
    make = _engine(values, comm, timings, exact, series)
    current, state, record = None, None, _Record(values, comm, exact is not None)
    for group, (first, end, sizes) in enumerate(_groups(axis, values["adapt_every"])):
        t = t_nodes[first]
        layout = _layout(values, state, t_nodes[end] - t)
        if current is None or not np.array_equal(layout, current.layout):
            made = make(t, layout)
            with timings("handoff"):
                if current is None:
                    made.begin(t)
                else:
                    record.handoff(made.take_over(state, t, values["adapt_transfer"],
                                                  values["alpha"]))
                    current.destroy()
            current = made
        elif state is not None:
            record.handoff(0.0)
        record.mesh(current.positions, sizes, (t, t_nodes[end], current.layout))
        current.advance(axis, first, end, group * values["adapt_every"], record, timings)
        if end < axis.elements:
            with timings("handoff"):
                state = current.state(t_nodes[end])
    with timings("postprocess"):
        x_levels, u_final, v_final, report = current.finish(record, comm, axis, stability)
        if exact is not None:
            vertices = None
            if current.planar:  # the last mesh's: no tensor grid
                vertices = vertex_mask(values, current.system.V.mesh, x_levels)
            add_final_errors(report, comm, exact, x_levels, u_final, axis.t_end,
                             values["degree"], float(np.sqrt(np.sum(record.l2_squares))),
                             vertices=vertices)
    current.destroy()
    return WaveResult(report, timings, x_levels, u_final, v_final, exact,
                      meshes=record.meshes, series_written=series is not None)


def _engine(values, comm, timings, exact, series):
    """The maker of a graded mesh at time t: ``make(t, layout)``, a tensor stepper's or
    the space-time slabs' (app/adapt/adapt_slabs.py, 1D: ``layout`` its vertices)."""
    if values["assembly"] == "spacetime":
        return lambda t, layout: SlabMesh(values, comm, t, timings, layout, exact, series)

    degrees = load_degrees(values)
    return lambda t, layout: _Mesh(values, comm, t, timings, degrees, layout, series)


class _Record:
    """What the run reports: the spatial DOFs of every slab, the hand-off errors, the
    squared L2 errors of the elements (or slabs), their times, the tensor path's keys of
    the first mesh."""

    def __init__(self, values, comm, errors: bool):
        self.values, self.comm, self.errors = values, comm, errors
        self.dofs_per_slab, self.levels_per_slab = [], []
        self.handoff_error, self.l2_squares, self.seconds, self.first = [], [], [], None
        self.meshes = []  # (start, end, layout) of each mesh's run of slabs

    def mesh(self, positions: int, sizes: list, span: tuple) -> None:
        if self.meshes and self.meshes[-1][2] is span[2]:  # the same mesh serves on
            span = (self.meshes.pop()[0], *span[1:])
        self.meshes.append(span)
        self.dofs_per_slab += [int(positions)] * len(sizes)
        self.levels_per_slab += [int(size) * self.values["degree"] for size in sizes]

    def handoff(self, error: float) -> None:
        self.handoff_error.append(float(error))

    def step(self, stepper, first: bool, axis) -> None:
        """A tensor element's figures."""
        if self.errors:
            self.l2_squares.append(stepper.l2_squared())
        self.seconds.append(stepper.seconds[-1])
        if first:  # the tensor path's report of the first element (v0_error, its time)
            self.first = tensor_report(self.values, self.comm, axis, stepper, stepper.system)

    def median_seconds(self, comm) -> float | None:
        """The median time of the elements (slabs) after the first, the slowest rank's."""
        if len(self.seconds) < 2:
            return None
        return comm.allreduce(float(np.median(self.seconds[1:])), op=MPI.MAX)

    def report(self, comm, axis, extra: dict) -> dict:
        """The JSON of the run: the header and the adaptive keys (either engine's)."""
        values = self.values
        report = report_header(values, comm, "pwr", self.dofs_per_slab[-1], axis.elements,
                               axis.t_end)
        report.update(steps=axis.elements, **extra)
        dofs = np.array(self.dofs_per_slab)
        report.update(
            dofs=int(dofs[0] + np.dot(dofs, self.levels_per_slab)),
            slabs=len(axis.slabs), dofs_per_slab=self.dofs_per_slab,
            slab_dofs=int(np.max(dofs * (np.array(self.levels_per_slab) + 1))),
            handoff_error=self.handoff_error,
            adapt={"coarse": values["adapt_coarse"], "threshold": values["adapt_threshold"],
                   "every": values["adapt_every"], "transfer": values["adapt_transfer"],
                   "fine_h": values["length"] / values["nx"]})
        return report
