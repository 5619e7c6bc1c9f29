"""Slabs: the (x, t) domain cut along t and solved one band after another (paper, Figs. 9-10).

Slab i + 1 starts from slab i: the displacement u(x, t_i) becomes its initial (Dirichlet)
data and the velocity its penalty data. A long run then needs the memory of one slab.

Slabs of the same shape (the same x mesh and the same time grading, shifted in time) share
one mesh, one set of compiled forms and one factored system: the mesh stands for every
slab of its shape through a time offset ``tau`` in the forms, so a further slab costs a
right-hand side (mat-vecs; the source is assembled only where there is one) and one
forward/back solve. A reused one-element slab of the weak hand-off without sources or
Dirichlet ends (serial) is cheaper still: one MatMult and one banded substitution of its
level map (app/spacetime/level_map.py).

Why each shape gets a mesh of its own instead of a ``create_submesh`` band of one global
mesh: DOLFINx partitions a long (x, t) strip across t, so a band lies on one or two ranks
(measured: on 2 ranks, each band of a 40 x 500 mesh was wholly on one rank) and a slab solve
would not run in parallel. A slab mesh of its own is partitioned over all ranks; its cells
are exactly the band's.

Hand-off of the velocity (``--handoff``):
  weak       (default) no velocity at all: a later slab puts, in the rows the penalty would
             take, the Galerkin equations of its initial-time test functions, completed by
             the earlier slab's reaction ``R(v) = L(v) - a(u_h, v)`` at its final-time test
             functions (= int v u_t dx there). These are exactly the equations the
             whole-domain system has at that time, so slabs reproduce the whole-domain
             solution, and its order, whatever their size;
  residual   the same reaction as a velocity: it is the next slab's penalty load
             ``(1/eps) int v v0 dx`` (a consistent velocity, imposed on the slope again);
  derivative the paper's way: u_t of the discrete solution at t_i, imposed by the penalty
             (helped by a small last element, ``--slab-dt-last``).
"""

import time

import dolfinx.fem.petsc
import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI
from ufl.algorithms.analysis import extract_constants

from app.algebra.solver import choose_solver
from app.common.compat import DOLFINX_VERSION, petsc_vec
from app.common.jit import compile_forms
from app.common.timing import Phases, peak_rss_mb
from app.problems.results import (
    PlotSamples,
    WaveResult,
    add_final_errors,
    report_header,
    stability_note,
)
from app.problems.spatial_mesh import vertex_mask
from app.problems.wave_problem import (
    Variant,
    spacetime_l2_error,
    spatial_cells,
    spatial_extent,
    spatial_positions,
)
from app.spacetime.grid import NodalGrid, element_rate
from app.spacetime.level_map import LevelMap
from app.spacetime.system import (
    PWRSystem,
    build_spacetime,
    compile_pwr_forms,
    release_petsc_garbage,
)
from meshes.tags import FINAL

__all__ = ["HANDOFFS", "SlabShape", "run_slabs"]

HANDOFFS = ("weak", "residual", "derivative")
LEVEL_MAP = True  # reused one-element slabs on a level map where they can (False: never)


class SlabShape:
    """The mesh, forms and factored system of every slab of one shape.

    With ``continuation`` (later slabs of the weak hand-off) the system continues an earlier
    slab (:class:`app.spacetime.system.PWRSystem`); otherwise it is the penalized system of the
    paper. ``x_nodes`` are graded vertices in x (1D, --adapt: app/adapt/adapt_slabs.py) in place of
    the uniform ones of ``--nx``.
    """

    def __init__(self, values, nodes, comm, timings, variant, continuation=False, exact=None,
                 x_nodes=None):
        self.values, self.nodes = values, np.asarray(nodes)
        self.continuation = continuation
        handoff = values["handoff"]
        with timings("mesh"):
            self.problem, self.bcs, self.columns, ufl_forms = build_spacetime(
                values, comm, nodes, variant, x_nodes)
        problem, V = self.problem, self.problem.V
        with timings("compile"):
            # a matrix that depends on t cannot stand for later slabs: rebuild those
            self.time_dependent = any(
                problem.tau in extract_constants(ufl_forms[key])
                for key in ("a", "a_final", "a_penalty"))
            # a_final: for the system's a alone (the hand-off, a continuation's matrix)
            self.forms = compile_pwr_forms(
                ufl_forms, extra=("a_final",) if handoff != "derivative" else ())
            if handoff == "derivative":
                u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
                ds = ufl.Measure("ds", domain=problem.mesh, subdomain_data=problem.facet_tags)
                self.forms.update(compile_forms(
                    {"penalty_mass": (1 / problem.eps) * v * u * ds(FINAL)}))
        self.system = PWRSystem(V, self.forms, self.bcs, self.columns, timings,
                                choose_solver(values["solver"], comm.size),
                                values["petsc_option"], continuation=continuation,
                                keep_a=handoff != "derivative")
        self._reaction = None
        self.l2_error = spacetime_l2_error(problem, exact) if exact is not None else None
        if handoff != "derivative":  # a(u_h, v): the system's own assembly of a
            self.handoff_matrix = self.system.a_matrix
        else:
            with timings("assemble"):
                self.handoff_matrix = dolfinx.fem.petsc.assemble_matrix(
                    self.forms["penalty_mass"])
                self.handoff_matrix.assemble()
        # later slabs of one element, no source, free ends, one rank, no solver options of
        # the user's (a level map has its own banded LU), one space dimension (in two the
        # band of B is nx k wide and a natural-order LU fills it: not measured, not taken):
        # a level map
        self.levels, self.solved, self._uh = None, 0, None
        self._mappable = (LEVEL_MAP and continuation and handoff == "weak" and comm.size == 1
                          and problem.dimension == 1
                          and not values["petsc_option"]
                          and not self.time_dependent and self.forms["L"] is None
                          and len(self.nodes) == 2 and self.columns.bs == 1
                          and set(problem.bc_data) == {"initial"})

    def fits(self, nodes, continuation: bool) -> bool:
        """True for a slab of this shape (the same relative nodes, forms constant in t)."""
        if self.time_dependent or continuation != self.continuation:
            return False
        relative = np.asarray(nodes) - nodes[0]
        mine = self.nodes - self.nodes[0]
        # round-off of the node times grows with t: compare against the element sizes
        return len(relative) == len(mine) and np.allclose(relative, mine, rtol=0,
                                                          atol=1e-8 * np.diff(mine).min())

    def solve_slab(self, t_start, initial=None, penalty_load=None):
        """Solve the slab starting at t_start; without ``initial`` it is the first slab.

        ``initial`` is u(x, t_start) over the positions, ``penalty_load`` the earlier slab's
        :meth:`handoff` load over the positions (its reaction for a continuation). Returns
        (u_h, force vector).
        """
        problem, system = self.problem, self.system
        problem.tau.value = t_start - self.nodes[0]
        problem.update_ends()
        force = None
        if self.forms["L"] is not None:
            force = system.load(self.forms["L"]).copy()
        if initial is None:
            problem.set_initial_data()
            load = system.load(self.forms["L_penalty"])
        else:
            problem.set_initial(self.columns, initial)
            load = system.load()
        if force is not None:
            load.axpy(1.0, force)
        if self.continuation:
            system.continued(load, penalty_load)
        elif initial is not None:
            local, positions, components = self.columns.at_level(self.columns.shape[0] - 1)
            load.array[local] += penalty_load[positions, components]
        uh = system.solve_into(system.rhs(load, self.bcs), fem.Function(problem.V))
        return uh, force

    def advance(self, t_start, handoff, count=1, want=True):
        """Solve ``count`` slabs of this shape from the earlier slab's ``handoff``.

        Returns (u_h of the last one, None unless ``want``; the hand-off to the next). A
        hand-off is (initial, penalty_load) over the positions, None before the first slab,
        or the :class:`app.spacetime.level_map.LevelMap` whose state holds it. After its first slab,
        a mappable shape solves on its level map (``count`` slabs at once).
        """
        if isinstance(handoff, LevelMap) and handoff is not self.levels:
            handoff = handoff.state()
        if self.levels is not None:
            levels = self.levels
            if handoff is not levels:
                levels.start(*handoff)
            levels.advance(count - 1)
            initial = levels.displacement() if want else None
            levels.advance(1)
            if not want:
                return None, levels
            assert count == 1, "a solution is given of a single slab"
            self.problem.tau.value = t_start - self.nodes[0]  # for its error measures
            return levels.solution_into(self._uh, initial), levels
        assert count == 1, "the general path solves one slab at a time"
        uh, force = self.solve_slab(t_start, *(handoff or (None, None)))
        handoff = self.handoff(uh, force)
        if force is not None:
            force.destroy()
        self.solved += 1
        if self._mappable:
            self.levels, self._uh = LevelMap(self.handoff_matrix, self.columns), \
                fem.Function(self.problem.V)
        return uh, handoff

    def handoff(self, uh, force):
        """The next slab's initial displacement and penalty load, over the positions."""
        columns, last = self.columns, self.columns.shape[0] - 1
        owned = len(columns.owned_dofs)
        displacement = columns.profile(petsc_vec(uh), last)
        if self._reaction is None:
            self._reaction = self.handoff_matrix.createVecLeft()
        vec = self._reaction
        if self.values["handoff"] != "derivative":
            self.handoff_matrix.mult(petsc_vec(uh), vec)  # a(u_h, v)
            vec.scale(-1.0)
            if force is not None:
                vec.axpy(1.0, force)  # the reaction L(v) - a(u_h, v)
            if self.values["handoff"] == "residual":
                vec.scale(1.0 / self.values["eps"])
        else:
            grid_vec = columns.to_grid(uh.x.array[:owned])
            rate = element_rate(columns, grid_vec, self.values["degree"]).reshape(
                columns.shape[1], columns.bs)
            grid_vec.destroy()
            w = fem.Function(self.problem.V)
            local, positions, components = columns.at_level(last)
            w.x.array[local] = rate[positions, components]
            w.x.scatter_forward()
            self.handoff_matrix.mult(petsc_vec(w), vec)
        return displacement, columns.profile(vec, last)

    def destroy(self) -> None:
        if self.levels is not None:
            self.levels.check()  # the last slab of the map, checked
            self.levels.destroy()
        if self.handoff_matrix is not self.system.a_matrix:
            self.handoff_matrix.destroy()
        self.system.destroy()


def run_slabs(values, axis, stability, comm, variant=None, on_slab=None) -> WaveResult:
    """Solve every slab of ``axis.slabs`` in turn; returns the run's WaveResult.

    ``variant`` is a script's own forms and problem (:class:`app.problems.wave_problem.Variant`);
    ``on_slab(index, grid)`` is called after each slab with its nodal grid (for output
    written slab by slab). Where nothing is wanted of a slab but its hand-off, a run of
    slabs on one level map is solved at once, each timed as the run's mean.
    """
    timings = Phases(comm, echo=not values["quiet"])
    k, slabs, count = values["degree"], axis.slabs, len(axis.slabs)
    timings.say(f"PWR wave in {count} slabs: Q{k}, {spatial_cells(values)} x {axis.elements} "
                f"elements, eps = {values['eps']:g}, {comm.size} rank(s), "
                f"{stability_note(stability)}")
    variant = variant or Variant()
    exact = variant.problem.exact_solution(values)
    shapes, seconds, l2_squares, rss, handoff, shape = [], [], [], {}, None, None
    plot = PlotSamples(axis.levels(k), len(spatial_extent(values)[0])) \
        if values["plot"] else None
    every = exact is not None or plot is not None or on_slab is not None
    same, index = _same_as_previous(axis), 0
    while index < count:
        start, nodes = time.perf_counter(), slabs[index]
        shape = _shape_for(shapes, shape, index, nodes, same[index], values, comm, timings,
                           variant, exact)
        batch = 1 if every or shape.levels is None else _run_length(same, index, count - 1)
        general = shape.levels is None
        with timings("solve"):
            uh, handoff = shape.advance(nodes[0], handoff, batch,
                                        want=every or index + batch == count)
        with timings("postprocess"):
            if exact is not None:
                l2_squares.append(shape.l2_error(uh) ** 2)
            if every or index + batch == count:
                grid = NodalGrid(uh, shape.columns, time_offset=nodes[0] - shape.nodes[0])
                plot is not None and plot.add(grid, first=index == 0)
                on_slab is not None and on_slab(index, grid)
        if general:
            release_petsc_garbage(comm)  # the temporaries of a general slab
        seconds.extend([(time.perf_counter() - start) / batch] * batch)
        index += batch
        if index - 1 in (1, count - 1):
            rss[index - 1] = comm.allreduce(peak_rss_mb(), op=MPI.MAX)
        _progress(timings, seconds, index, count, slabs[index - 1][-1])
    report = _slab_report(values, comm, axis, stability, shapes, seconds, rss)
    return _slab_result(values, comm, axis, report, timings, grid, shapes, exact,
                        l2_squares, plot)


def _slab_result(values, comm, axis, report, timings, grid, shapes, exact, l2_squares, plot):
    """The run's WaveResult from the last slab's grid (its shapes freed), with the errors."""
    k = values["degree"]
    u_final, v_final = grid.rows([grid.shape[0] - 1]), grid.final_rate(k)
    for shape in shapes:
        shape.destroy()
    x_levels = spatial_positions(shapes[0].columns)
    if exact is not None:
        add_final_errors(report, comm, exact, x_levels, u_final, axis.t_end, k,
                         np.sqrt(sum(l2_squares)), vertices=vertex_mask(values, x_levels),
                         v_final=v_final)
    plot_field = plot.field() if plot is not None and comm.rank == 0 else None
    return WaveResult(report, timings, x_levels, u_final, v_final, exact, plot_field)


def _progress(timings, seconds, done, count, t):
    """The progress line after ``done`` slabs (only when it is printed)."""
    if timings.echo:
        left = np.median(seconds[1:] or seconds) * (count - done)
        timings.say(f"slab {done}/{count}: t = {t:.6g}, {seconds[-1]:.3f} s, "
                    f"about {left:.1f} s left")


def _shape_for(shapes, last, index, nodes, same, values, comm, timings, variant, exact,
               x_nodes=None):
    """The shape of slab ``index``: the last one's when the slab is the same as the one
    before, else a fitting one of ``shapes``, else a new one (appended; on the graded
    vertices ``x_nodes`` where they are given)."""
    continuation = index > 0 and values["handoff"] == "weak"
    if values["slab_rebuild"]:
        shape = None
    elif same and last is not None and last.continuation == continuation \
            and not last.time_dependent:
        return last
    else:
        shape = next((s for s in shapes if s.fits(nodes, continuation)), None)
    if shape is None:
        shapes.append(SlabShape(values, nodes, comm, timings, variant, continuation, exact,
                                x_nodes))
        shape = shapes[-1]
    return shape


def _same_as_previous(axis):
    """For each slab of the axis, whether its relative node times are those of the slab
    before (vectorized: slabs share their end vertices, so each is a slice of axis.nodes)."""
    lengths = np.array([len(s) for s in axis.slabs])
    starts = np.concatenate([[0], np.cumsum(lengths[:-1] - 1)])
    same = np.zeros(len(lengths), dtype=bool)
    for length in np.unique(lengths):
        members = np.nonzero(lengths == length)[0]
        relative = axis.nodes[starts[members, None] + np.arange(length)]
        relative -= relative[:, :1]
        tol = 1e-8 * np.diff(relative, axis=1).min(axis=1)
        close = np.abs(relative[1:] - relative[:-1]).max(axis=1) <= np.minimum(tol[1:],
                                                                              tol[:-1])
        same[members[1:]] = close & (np.diff(members) == 1)
    return same


def _run_length(same, index, stop):
    """How many slabs from ``index`` (before ``stop``) one level map may solve at once: the
    slab itself and those that follow it, each the same as the one before."""
    end = index + 1
    while end < stop and same[end]:
        end += 1
    return end - index


def _slab_report(values, comm, axis, stability, shapes, seconds, rss):
    """The report of a slab run: the common header, sizes, and the time and memory of the
    first and the later slabs."""
    k, count = values["degree"], len(axis.slabs)
    columns = shapes[0].columns
    dofs = columns.shape[1] * columns.bs * (axis.elements * k + 1)  # positions x levels

    report = report_header(values, comm, "pwr", dofs, axis.elements, axis.t_end)
    report.update(eps=values["eps"], **stability, dolfinx=DOLFINX_VERSION,
                  slab_dofs=int(max(s.columns.size for s in shapes)), slabs=count,
                  handoff=values["handoff"], slab_shapes=len(shapes),
                  slabs_on_level_map=sum(s.levels.steps for s in shapes if s.levels),
                  slab_first_s=round(seconds[0], 9),
                  slab_median_s=round(float(np.median(seconds[1:])), 9) if count > 1 else None,
                  peak_rss_mb_slab2=round(rss.get(1, rss[count - 1]), 1),
                  peak_rss_mb_end=round(rss[count - 1], 1))
    return report
