"""Slabs: the (x, t) domain cut along t and solved one band after another (paper, Figs. 9-10).

Slab i + 1 starts from slab i: the displacement u(x, t_i) becomes its initial (Dirichlet)
data and the velocity its penalty data. A long run then needs the memory of one slab.

Slabs of the same shape (the same x mesh and the same time grading, shifted in time) share
one mesh, one set of compiled forms and one factored system: the mesh stands for every
slab of its shape through a time offset ``tau`` in the forms, so a further slab costs a
right-hand side (mat-vecs; the source is assembled only where there is one) and one
forward/back solve.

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

import numpy as np

from app.results import WaveResult, add_final_errors, report_header, stability_note

__all__ = ["HANDOFFS", "SlabShape", "run_slabs"]

HANDOFFS = ("weak", "residual", "derivative")


class SlabShape:
    """The mesh, forms and factored system of every slab of one shape.

    With ``continuation`` (later slabs of the weak hand-off) the system continues an earlier
    slab (:class:`app.system.PWRSystem`); otherwise it is the penalized system of the paper.
    """

    def __init__(self, values, nodes, comm, timings, forms, continuation=False, exact=None):
        import dolfinx.fem.petsc
        import ufl
        from ufl.algorithms.analysis import extract_constants

        from app.compat import compile_forms
        from app.solver import choose_solver
        from app.system import PWRSystem, compile_pwr_forms
        from app.wave_problem import build_spacetime, spacetime_l2_error
        from meshes.tags import FINAL

        self.values, self.nodes = values, np.asarray(nodes)
        self.continuation = continuation
        handoff = values["handoff"]
        with timings("mesh"):
            self.problem, self.bcs, self.columns, ufl_forms = build_spacetime(
                values, comm, nodes, forms)
        problem, V = self.problem, self.problem.V
        with timings("compile"):
            # a matrix that depends on t cannot stand for later slabs: rebuild those
            self.time_dependent = any(
                problem.tau in extract_constants(ufl_forms[key])
                for key in ("a", "a_final", "a_penalty"))
            self.forms = compile_pwr_forms(
                ufl_forms, extra=("a",) if handoff != "derivative" else ())
            if handoff == "derivative":
                u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
                ds = ufl.Measure("ds", domain=problem.mesh, subdomain_data=problem.facet_tags)
                self.forms.update(compile_forms(
                    {"penalty_mass": (1 / problem.eps) * v * u * ds(FINAL)}))
        self.system = PWRSystem(V, self.forms, self.bcs, self.columns, timings,
                                choose_solver(values["solver"], comm.size),
                                values["petsc_option"], continuation=continuation)
        self._reaction = None
        self.l2_error = spacetime_l2_error(problem, exact) if exact is not None else None
        with timings("assemble"):
            key = "a" if handoff != "derivative" else "penalty_mass"
            self.handoff_matrix = dolfinx.fem.petsc.assemble_matrix(self.forms[key])
            self.handoff_matrix.assemble()

    def fits(self, nodes, continuation):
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
        from dolfinx import fem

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
            local, positions, _ = self.columns.at_level(self.columns.shape[0] - 1)
            load.array[local] += penalty_load[positions, 0]
        uh = system.solve_into(system.rhs(load, self.bcs), fem.Function(problem.V))
        return uh, force

    def handoff(self, uh, force):
        """The next slab's initial displacement and penalty load, over the positions."""
        from dolfinx import fem

        from app.compat import petsc_vec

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
            from app.grid import element_rate

            grid_vec = columns.to_grid(uh.x.array[:owned])
            rate = element_rate(columns, grid_vec, self.values["degree"])
            grid_vec.destroy()
            w = fem.Function(self.problem.V)
            local, positions, _ = columns.at_level(last)
            w.x.array[local] = rate[positions]
            w.x.scatter_forward()
            self.handoff_matrix.mult(petsc_vec(w), vec)
        return displacement, columns.profile(vec, last)

    def destroy(self):
        self.system.destroy()
        self.handoff_matrix.destroy()


def run_slabs(values, axis, stability, comm, forms=None, on_slab=None) -> WaveResult:
    """Solve every slab of ``axis.slabs`` in turn; returns the run's WaveResult.

    ``on_slab(index, grid)`` is called after each slab with its nodal grid (for output
    written slab by slab).
    """
    from mpi4py import MPI

    from app.exact import wave_exact_solution
    from app.grid import NodalGrid
    from app.system import release_petsc_garbage
    from app.timing import Phases, peak_rss_mb

    timings = Phases(comm, echo=not values["quiet"])
    k, slabs, count = values["degree"], axis.slabs, len(axis.slabs)
    timings.say(f"PWR wave in {count} slabs: Q{k}, {values['nx']} x {axis.elements} elements, "
                f"eps = {values['eps']:g}, {comm.size} rank(s), {stability_note(stability)}")
    exact = wave_exact_solution(values)
    shapes, seconds, l2_squares, rss, initial, penalty_load = [], [], [], {}, None, None
    plot = _PlotSamples(axis.elements * k + 1) if values["plot"] else None
    for index, nodes in enumerate(slabs):
        start = time.perf_counter()
        continuation = index > 0 and values["handoff"] == "weak"
        shape = None if values["slab_rebuild"] else next(
            (s for s in shapes if s.fits(nodes, continuation)), None)
        if shape is None:
            shapes.append(SlabShape(values, nodes, comm, timings, forms, continuation, exact))
            shape = shapes[-1]
        with timings("solve"):
            uh, force = shape.solve_slab(nodes[0], initial, penalty_load)
            initial, penalty_load = shape.handoff(uh, force)
        with timings("postprocess"):
            if exact is not None:
                l2_squares.append(shape.l2_error(uh) ** 2)
            if values["plot"] or on_slab is not None or index == count - 1:
                grid = NodalGrid(uh, shape.columns, time_offset=nodes[0] - shape.nodes[0])
            if plot is not None:
                plot.add(grid, first=index == 0)
            if on_slab is not None:
                on_slab(index, grid)
        if force is not None:
            force.destroy()
        release_petsc_garbage(comm)  # the slab's temporaries
        seconds.append(time.perf_counter() - start)
        if index in (1, count - 1):
            rss[index] = comm.allreduce(peak_rss_mb(), op=MPI.MAX)
        left = np.median(seconds[1:] or seconds) * (count - index - 1)
        timings.say(f"slab {index + 1}/{count}: t = {nodes[-1]:.6g}, {seconds[-1]:.3f} s, "
                    f"about {left:.1f} s left")
    u_final, v_final = grid.rows([grid.shape[0] - 1]), grid.final_rate(k)  # the last slab's
    for shape in shapes:
        shape.destroy()
    x_levels = shapes[0].columns.points[:, 0]
    report = _slab_report(values, comm, axis, stability, shapes, seconds, rss)
    if exact is not None:
        add_final_errors(report, comm, exact, x_levels, u_final, axis.t_end, k,
                         np.sqrt(sum(l2_squares)))
    plot_field = plot.field() if plot is not None and comm.rank == 0 else None
    return WaveResult(report, timings, x_levels, u_final, v_final, exact, plot_field)


def _slab_report(values, comm, axis, stability, shapes, seconds, rss):
    """The report of a slab run: the common header, sizes, and the time and memory of the
    first and the later slabs."""
    k, count = values["degree"], len(axis.slabs)
    dofs = (values["nx"] * k + 1) * (axis.elements * k + 1)
    from app.compat import DOLFINX_VERSION

    report = report_header(values, comm, "pwr", dofs, axis.elements, axis.t_end)
    report.update(eps=values["eps"], **stability, dolfinx=DOLFINX_VERSION,
                  slab_dofs=int(max(s.columns.size for s in shapes)), slabs=count,
                  handoff=values["handoff"], slab_shapes=len(shapes),
                  slab_first_s=round(seconds[0], 6),
                  slab_median_s=round(float(np.median(seconds[1:])), 6) if count > 1 else None,
                  peak_rss_mb_slab2=round(rss.get(1, rss[count - 1]), 1),
                  peak_rss_mb_end=round(rss[count - 1], 1))
    return report


class _PlotSamples:
    """At most about 600 of the run's time levels, gathered slab by slab on rank 0."""

    def __init__(self, levels):
        self.step = max(1, (levels - 1) // 600)
        self.times, self.rows, self.offset = [], [], 0

    def add(self, grid, first):
        """The kept levels of one slab (a later slab's first level is the last one's end)."""
        levels = np.arange(0 if first else 1, grid.shape[0])
        keep = levels[(levels + self.offset) % self.step == 0]
        self.offset += grid.shape[0] - 1
        self.rows.append(grid.rows(keep))
        self.times.append(grid.t_levels[keep])

    def field(self):
        """(t, field) of every kept level."""
        return np.concatenate(self.times), np.concatenate(self.rows)
