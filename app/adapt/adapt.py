"""``--adapt``: slabs with graded spatial meshes of their own, fine where the wave is.

The paper's answer to problems too large for one system (Figs. 9-10): cut the (x, t)
domain into slabs and, in each, use fine elements only where the wave is. A graded mesh
is cut from the fine grid of ``--nx`` (``--ny``, ``--nz``) cells (app/adapt/adapt_mesh.py):
along each axis fine in the blocks of ``--adapt-coarse`` cells where the indicator
``|u| + |v| / a`` of the state reaches ``--adapt-threshold`` of its maximum anywhere across
the other axes (hot), widened by ``--adapt-margin`` coarse cells and what the wave travels
in the slab ahead, one coarse cell a block elsewhere; the mesh is the product of the axes'
graded point sets. It serves until the hot blocks, widened by a slab's travel, reach a
coarse block (or ``--adapt-every`` slabs): the meshes follow the distance the wave
travels, not the slabs. On the tensor path a graded mesh is algebra on the fine grid's
matrices (app/adapt/nested.py). With ``--adapt-cells triangle`` on the rectangle the
blocks are squares of ``--adapt-coarse`` x ``--adapt-coarse`` fine cells and the graded
mesh is of triangles, the marked blocks' refined (app/adapt/adapt_triangles.py). A marking
equal to the mesh's own keeps the mesh, with its factors.

The slabs are stepped by the tensor engine (app/tensor/tensor.py) with the weak hand-off, or (1D)
with ``--assembly spacetime`` solved as space-time slabs (app/adapt/adapt_slabs.py). Its
state at a slab's end is the displacement u and the reaction r (a dual quantity,
``int phi_i u_t dx``). Onto a new mesh: v = M_old^-1 r (a mass solve), u and v
interpolated (or L2-projected, ``--adapt-transfer``) onto the new mesh, exact where the
new mesh is the finer, and the reaction rebuilt, r_new = M_new v_new. The energy norm of
what the transfer changed is reported per hand-off (``handoff_error``). On triangles the
transfer is interpolation (the meshes are not nested in their transition cells, where an L2
projection would need the two meshes' intersections).
"""

import numpy as np
from mpi4py import MPI

from app.adapt.adapt_mesh import GradedSpace, fine_slack, graded_vertices, mark_blocks
from app.adapt.adapt_slabs import SlabMesh
from app.adapt.adapt_triangles import (
    block_grid,
    block_slack,
    lattice_triangles,
    mark_blocks_2d,
    vertex_mask,
)
from app.adapt.nested import FineGrid, NestedMesh, NestedState, SteppedMesh, fine_axes
from app.common.timing import Phases
from app.problems.exact import wave_exact_solution
from app.problems.results import WaveResult, add_final_errors, report_header
from app.problems.spatial_mesh import boundary_data
from app.tensor.level_grid import LevelOutputs
from app.tensor.tensor_wave import (
    fine_space_keys,
    load_degrees,
    tensor_report,
    tensor_stepper,
)

__all__ = ["run_adaptive_wave"]

# The slack (how far the wave can go before it reaches a coarse block) is measured from where
# the indicator reaches this share of the threshold, and trusted for this share of the time
# it takes at a: the threshold is relative to the maximum, which falls where a pulse splits,
# and a pulse at rest grows |v|/a beyond |u|, so the hot blocks' front can outrun a
# (docs/adaptive-slabs.md, "When a new mesh is made").
SLACK_SHARE = 1e-1
SLACK_TIME = 0.5


class _Mesh(SteppedMesh, GradedSpace):
    """One graded triangle mesh of the tensor run (2D): its space and the stepper on it."""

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

    def destroy(self):
        self.stepper.destroy()
        super().destroy()


def on_triangles(values) -> bool:
    """Whether the run's graded meshes are triangles (the rectangle, ``--adapt-cells
    triangle``) rather than products of graded point sets nested in the fine grid."""
    return values["height"] is not None and values.get("depth") is None and \
        values.get("adapt_cells") == "triangle"


def _marked(values, state, band: float, widen: float) -> np.ndarray:
    """The blocks fine for a state (None: the initial data): those within ``band`` (a
    distance) plus ``widen`` coarse cells of a hot block. On a product mesh a flag per block
    of each axis, the axes' one after another (an axis's block is hot where the indicator
    is anywhere across the other axes); on triangles a flag per block of the rectangle."""
    coarse = values["adapt_coarse"]
    if on_triangles(values):
        return _marked_blocks(values, state,
                              band + widen * coarse * values["length"] / values["nx"])
    return np.concatenate([
        mark_blocks(profile, n, coarse, values["adapt_threshold"],
                    band + widen * coarse * extent / n, extent)
        for profile, (extent, n) in zip(_profiles(values, state), fine_axes(values))])


def _profiles(values, state) -> list:
    """The indicator of a state at each axis's fine vertices, its largest value across the
    other axes (a product mesh's, or the space-time slabs' interval)."""
    if isinstance(state, NestedState):
        return state.axis_indicators(values["alpha"])
    return [_indicator(values, state)]


def _axis_parts(values, marked: np.ndarray) -> list:
    """A product mesh's flags of marked blocks, split into each axis's."""
    counts = [-(-n // values["adapt_coarse"]) for _, n in fine_axes(values)]
    return np.split(marked, np.cumsum(counts)[:-1])


def _indicator(values, state) -> np.ndarray:
    """|u| + |v| / a of a space-time slab's state (None: the initial data) at the interval's
    fine vertices."""
    alpha = values["alpha"]
    fine = np.linspace(0.0, values["length"], values["nx"] + 1)
    if state is None:
        u, v = (values[key].evaluate(x=fine) for key in ("u0", "v0"))
    else:
        u, v = state(fine).T
    return np.abs(u) + np.abs(v) / alpha


def _layout(values, marked: np.ndarray):
    """The graded mesh of the marked blocks: its vertices (1D), a tuple of each axis's
    vertices (a product mesh), the blocks themselves (triangles)."""
    if on_triangles(values):
        return marked
    vertices = tuple(graded_vertices(part, n, values["adapt_coarse"], extent)
                     for part, (extent, n) in zip(_axis_parts(values, marked),
                                                  fine_axes(values)))
    return vertices[0] if len(vertices) == 1 else vertices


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
    """The PWR wave on graded meshes, on the tensor engine (nested in the fine grid, or
    triangles on the rectangle) or (``--assembly spacetime``) in space-time slabs; a new
    mesh where the wave would leave the fine zone within the next slab
    (:func:`_remesh_needed`). Its WaveResult has ``meshes``
    (each mesh's start and end time and layout) for the plot; ``series`` (an
    :class:`app.io.series.SeriesWriter`) takes every level on its mesh."""
    timings = Phases(comm, echo=not values["quiet"])
    engine = "space-time slabs" if values["assembly"] == "spacetime" else "tensor"
    timings.say(f"PWR wave ({engine}, adaptive, k = {values['degree']}): up to "
                f"{values['nx']} elements, {len(axis.slabs)} slabs, {comm.size} rank(s)")
    exact, t_nodes = wave_exact_solution(values), axis.nodes
    make, fine = _engine(values, comm, timings, exact, series, t_nodes[0])
    ends = np.cumsum([0] + [len(nodes) - 1 for nodes in axis.slabs])
    state = None if fine is None else fine.initial_state()
    current, record = None, _Record(values, comm, exact is not None)
    for slab in range(len(axis.slabs)):
        first, end = int(ends[slab]), int(ends[slab + 1])
        t = t_nodes[first]
        band = values["alpha"] * (t_nodes[end] - t)  # what the wave travels in this slab
        with timings("handoff"):
            remesh = current is None or _remesh_needed(values, current, t, t_nodes[end], band)
            if remesh and current is not None:
                state = current.state(t)
            marked = _marked(values, state, band, values["adapt_margin"]) if remesh else None
        if remesh and (current is None or not np.array_equal(marked, current.marked)):
            made = make(t, _layout(values, marked))
            made.marked, made.served, made.safe_until = marked, 0, -np.inf
            with timings("handoff"):
                if current is None:
                    made.begin(t)
                else:
                    record.handoff(made.take_over(state, t, values["adapt_transfer"],
                                                  values["alpha"]))
                    current.destroy()
            current = made
            record.remeshes.append(float(t))
        else:  # the mesh serves on (a max of --adapt-every slabs starts again where kept)
            record.handoff(0.0)
            current.served = 0 if remesh else current.served
        current.served += 1
        record.mesh(current.positions, [end - first], (t, t_nodes[end], current.layout))
        current.advance(axis, first, end, slab, record, timings)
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
    if fine is not None:
        fine.destroy()
    return WaveResult(report, timings, x_levels, u_final, v_final, exact,
                      meshes=record.meshes, series_written=series is not None)


def _remesh_needed(values, current, t: float, t_end: float, band: float) -> bool:
    """Whether the mesh no longer serves the slab [t, t_end]: it has served --adapt-every
    slabs, or the blocks within ``band`` (what the wave travels in the slab) of the hot
    blocks of its state at t are not all fine. Without a source or side data, where the
    wave travels at most at a, the distance from the hot blocks to the coarse ones (along
    each axis, :func:`fine_slack`; on triangles the blocks' gap, :func:`block_slack`)
    says until when no look is needed (``current.safe_until``)."""
    most = values["adapt_every"]
    if most is not None and current.served >= most:
        return True
    if t_end < current.safe_until:
        return False
    probe = current.probe(t)
    if np.any(_marked(values, probe, band, 0.0) & ~current.marked):
        return True
    if not _driven(values):
        threshold = SLACK_SHARE * values["adapt_threshold"]
        if on_triangles(values):
            slack = block_slack(*probe.indicator(values["alpha"]), block_grid(values),
                                threshold, current.marked)
        else:
            slack = min(fine_slack(profile, part, n, values["adapt_coarse"], threshold,
                                   extent)
                        for profile, part, (extent, n) in zip(
                            _profiles(values, probe), _axis_parts(values, current.marked),
                            fine_axes(values)))
        current.safe_until = t + SLACK_TIME * slack / values["alpha"]
    return False


def _driven(values) -> bool:
    """Whether a source or side data can raise the wave where it was not."""
    return not values["force"].is_zero() or any(
        data != "free" and not data.is_zero() for data in boundary_data(values).values())


def _engine(values, comm, timings, exact, series, t0: float) -> tuple:
    """(the maker of a graded mesh at time t, ``make(t, layout)``; the fine grid it nests in
    or None): on the tensor engine a mesh nested in the fine grid (app/adapt/nested.py) or
    a triangle mesh (--adapt-cells triangle), with ``--assembly spacetime`` the space-time
    slabs' (app/adapt/adapt_slabs.py, 1D: ``layout`` its vertices)."""
    if values["assembly"] == "spacetime":
        return (lambda t, layout: SlabMesh(values, comm, t, timings, layout, exact, series)), \
            None
    degrees = load_degrees(values)
    if on_triangles(values):
        return (lambda t, layout: _Mesh(values, comm, t, timings, degrees, layout, series)), \
            None
    fine = FineGrid(values, comm, t0, timings, degrees, fine_space_keys)

    def stepper_of(system, given):
        return tensor_stepper(values, comm, system, degrees, given=given)
    return (lambda t, layout: NestedMesh(fine, t, timings, stepper_of, layout, series)), fine


class _Record:
    """What the run reports: the spatial DOFs of every slab, the hand-off errors, the
    squared L2 errors of the elements (or slabs), their times, the tensor path's keys of
    the first mesh."""

    def __init__(self, values, comm, errors: bool):
        self.values, self.comm, self.errors = values, comm, errors
        self.dofs_per_slab, self.levels_per_slab = [], []
        self.handoff_error, self.l2_squares, self.seconds, self.first = [], [], [], None
        self.meshes = []  # (start, end, layout) of each mesh's run of slabs
        self.remeshes = []  # the start time of every mesh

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
            handoff_error=self.handoff_error, remeshes=len(self.remeshes) - 1,
            remesh_times=self.remeshes[1:],
            adapt={"coarse": values["adapt_coarse"], "threshold": values["adapt_threshold"],
                   "margin": values["adapt_margin"], "every": values["adapt_every"],
                   "transfer": values["adapt_transfer"],
                   "fine_h": values["length"] / values["nx"]})
        return report
