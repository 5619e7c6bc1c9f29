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

HANDOFFS = ("weak", "residual", "derivative")


class SlabShape:
    """The mesh, forms and factored system of every slab of one shape.

    With ``continuation`` (later slabs of the weak hand-off) the system continues an earlier
    slab (:class:`app.pwr.PWRSystem`); otherwise it is the penalized system of the paper.
    """

    def __init__(self, values, nodes, comm, timings, forms, continuation=False, exact=None):
        import dolfinx.fem.petsc
        import ufl
        from ufl.algorithms.analysis import extract_constants

        from app import pwr
        from app.compat import compile_forms, function_space, lagrange_element
        from app.wave import WaveProblem
        from meshes.spacetime import create_spacetime_mesh
        from meshes.tags import FINAL

        self.values, self.nodes = values, np.asarray(nodes)
        self.continuation = continuation
        handoff = values["handoff"]
        with timings("mesh"):
            mesh, facet_tags = create_spacetime_mesh(comm, values["length"], values["nx"],
                                                     nodes)
            V = function_space(mesh, lagrange_element("quadrilateral", values["degree"]))
            self.problem = WaveProblem(values, mesh, facet_tags, V)
            self.bcs = self.problem.boundary_conditions()
        with timings("compile"):
            ufl_forms = (forms or WaveProblem.default_forms)(self.problem)
            # a matrix that depends on t cannot stand for later slabs: rebuild those
            self.time_dependent = any(
                self.problem.tau in extract_constants(ufl_forms[key])
                for key in ("a", "a_final", "a_initial"))
            self.forms = pwr.compile_pwr_forms(
                ufl_forms, extra=("a",) if handoff != "derivative" else ())
            if handoff == "derivative":
                u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
                ds = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags)
                self.forms.update(compile_forms(
                    {"penalty_mass": (1 / self.problem.eps) * v * u * ds(FINAL)}))
        self.system = pwr.PWRSystem(V, self.forms, self.bcs, 1, timings, values["solver"],
                                    values["petsc_option"], continuation=continuation)
        self.columns = self.system.columns
        self._reaction = None
        self.l2_error = None
        if exact is not None:
            from app.wave import L2Error

            self.l2_error = L2Error(self.problem, exact)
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

    def solve(self, t_start, initial=None, penalty_load=None):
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
            problem.bc_data["initial"].interpolate(
                lambda X: self.values["u0"].evaluate(x=X[0]))
            load = system.load(self.forms["L_final"])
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
        uh = system.solve(system.rhs(load, self.bcs), fem.Function(problem.V))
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
            from meshes.spacetime import refined_levels

            grid_vec = columns.to_grid(uh.x.array[:owned])
            rate = element_rate(columns, grid_vec, self.values["degree"],
                                refined_levels(self.nodes, self.values["degree"]))
            grid_vec.destroy()
            w = fem.Function(self.problem.V)
            local, positions, _ = columns.at_level(last)
            w.x.array[local] = rate[positions]
            w.x.scatter_forward()
            self.handoff_matrix.mult(petsc_vec(w), vec)
        return displacement, columns.profile(vec, last)


def run(values, slab_axes, stability, comm, forms=None, on_slab=None):
    """Solve every slab in turn; returns the results dict the wave outputs take.

    ``on_slab(index, shape, uh, grid)`` is called after each slab (for incremental output).
    """
    from mpi4py import MPI

    from app.compat import DOLFINX_VERSION
    from app.grid import NodalGrid
    from app.pwr import release_petsc_garbage
    from app.timing import Phases, peak_rss_mb
    from app.wave import exact_solution
    from meshes.spacetime import refined_levels

    timings = Phases(comm, echo=not values["quiet"])
    k, count = values["degree"], len(slab_axes)
    timings.say(f"PWR wave in {count} slabs: Q{k}, {values['nx']} x "
                f"{sum(len(a) - 1 for a in slab_axes)} elements, eps = {values['eps']:g}, "
                f"{comm.size} rank(s), stability ratio {stability['stability_ratio']:.3f}")
    exact = exact_solution(values)
    shapes, seconds, l2_squares, rss = [], [], [], {}
    initial = penalty_load = None
    plot_step = max(1, (sum(len(a) - 1 for a in slab_axes) * k) // 600)
    plot_t, plot_rows, level_offset = [], [], 0
    for index, nodes in enumerate(slab_axes):
        start = time.perf_counter()
        continuation = index > 0 and values["handoff"] == "weak"
        shape = next((s for s in shapes if s.fits(nodes, continuation)
                      and not values["slab_rebuild"]), None)
        if shape is None:
            shape = SlabShape(values, nodes, comm, timings, forms, continuation, exact)
            shapes.append(shape)
        with timings("solve"):
            uh, force = shape.solve(nodes[0], initial, penalty_load)
            initial, penalty_load = shape.handoff(uh, force)
        last = index == count - 1
        with timings("postprocess"):
            if exact is not None:
                l2_squares.append(shape.l2_error(uh) ** 2)
            if values["plot"] or on_slab is not None or last:
                grid = NodalGrid(uh, shape.columns)
                grid.t_levels = refined_levels(nodes, k)
            if values["plot"]:
                levels = np.arange(0 if index == 0 else 1, grid.shape[0])
                keep = levels[(levels + level_offset) % plot_step == 0]
                level_offset += grid.shape[0] - 1
                plot_rows.append(grid.rows(keep))
                plot_t.append(grid.t_levels[keep])
            if on_slab is not None:
                on_slab(index, shape, uh, grid)
            if last:
                u_final, v_final = grid.rows([grid.shape[0] - 1]), grid.final_rate(k)
        if force is not None:
            force.destroy()
        release_petsc_garbage(comm)  # the slab's temporaries
        seconds.append(time.perf_counter() - start)
        if index in (1, count - 1):
            rss[index] = comm.allreduce(peak_rss_mb(), op=MPI.MAX)
        left = np.median(seconds[1:] or seconds) * (count - index - 1)
        timings.say(f"slab {index + 1}/{count}: t = {nodes[-1]:.6g}, {seconds[-1]:.3f} s, "
                    f"about {left:.1f} s left")
    for shape in shapes:
        shape.system.destroy()
        shape.handoff_matrix.destroy()
    t_end = slab_axes[-1][-1]
    x_levels = np.linspace(0.0, values["length"], values["nx"] * k + 1)
    report = {
        "problem": "wave", "scene": values["scene"],
        "dofs": int((values["nx"] * k + 1) * (sum(len(a) - 1 for a in slab_axes) * k + 1)),
        "slab_dofs": int(max(s.columns.size for s in shapes)),
        "ranks": comm.size, "degree": k, "eps": values["eps"], "nx": values["nx"],
        "elements": int(sum(len(a) - 1 for a in slab_axes)), "length": values["length"],
        "t_end": float(t_end), "alpha": values["alpha"], **stability,
        "slabs": count, "handoff": values["handoff"], "slab_shapes": len(shapes),
        "slab_first_s": round(seconds[0], 6),
        "slab_median_s": round(float(np.median(seconds[1:])), 6) if count > 1 else None,
        "peak_rss_mb_slab2": round(rss.get(1, rss[count - 1]), 1),
        "peak_rss_mb_end": round(rss[count - 1], 1),
    }
    if exact is not None:
        errors = None
        if comm.rank == 0:
            error = np.abs(u_final[0] - exact(x_levels, t_end))
            errors = (float(error.max()), float(error[::k].max()))
        report["max_error_final"], report["max_error_final_vertices"] = comm.bcast(errors)
        report["l2_error"] = float(np.sqrt(sum(l2_squares)))
    report["dolfinx"] = DOLFINX_VERSION
    plot_field = (np.concatenate(plot_t), np.concatenate(plot_rows)) \
        if comm.rank == 0 and values["plot"] else None
    return {"report": report, "timings": timings, "x_levels": x_levels,
            "u_final": u_final, "v_final": v_final, "exact": exact, "plot_field": plot_field}
