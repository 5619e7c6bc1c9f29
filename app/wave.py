"""The wave equation ``u_tt + c u_t = a^2 u_xx + f`` solved on the whole (x, t) domain at once.

    python -m app.wave                      # the paper's example 5
    mpirun -n 2 python -m app.wave --degree 2 --nx 40 --elements 250 --xdmf out/u.xdmf

One quadrilateral Q_k mesh of [0, L] x [0, T], one PWR weak form (forms/wave.py) with the
initial velocity as a penalty at t = T, one monolithic PETSc solve. A time axis that would
blow up is refused before anything is assembled.
"""

import sys
from pathlib import Path

import numpy as np

from app.errors import InputError
from app.options import Option, check_outputs, resolve, run_cli

PROG = "python -m app.wave"
X, XT, T = ("x",), ("x", "t"), ("t",)

OPTIONS = [
    Option("length", "float", "length L of the x-interval [0, L]", 20.0, minimum=0.0),
    Option("alpha", "float", "wave speed a (for custom forms: its largest value)", 1.0,
           minimum=0.0),
    Option("nx", "int", "number of elements in x", 20, minimum=1, exclusive_minimum=False),
    Option("degree", "choice", "degree k of the Q_k elements (x and t)", 1, choices=(1, 2, 3)),
    Option("t_end", "float", "final time T", 50.01, minimum=0.0),
    Option("elements", "int", "number of time elements", 51, minimum=1,
           exclusive_minimum=False),
    Option("dt_first", "float", "size of the first time element (SFD)", 0.01, minimum=0.0),
    Option("dt_second", "float", "size of the second time element", minimum=0.0),
    Option("dt_last", "float", "size of the last time element", minimum=0.0),
    Option("u0", "expr", "initial displacement u0(x)", "exp(-(x - 7)**2/8)", variables=X,
           metavar="EXPR"),
    Option("v0", "expr", "initial velocity v0(x)", "0", variables=X, metavar="EXPR"),
    Option("force", "expr", "source f(x, t)", "0", variables=XT, metavar="EXPR"),
    Option("damping", "float", "damping c", 0.0, minimum=0.0, exclusive_minimum=False),
    Option("left", "bc", "end x = 0: free, or the displacement as an expression in t",
           "free", variables=T, metavar="free|EXPR"),
    Option("right", "bc", "end x = L: free, or the displacement as an expression in t",
           "free", variables=T, metavar="free|EXPR"),
    Option("eps", "float", "penalty parameter epsilon", 1e-8, minimum=0.0),
    Option("exact", "exact", "exact solution u(x, t) for the errors, 'reflections' "
                             "(d'Alembert with reflections at free or zero ends), or none",
           variables=XT, metavar="EXPR"),
    Option("xdmf", "output", "space-time field (refined Q1) as FILE.xdmf + .h5, and u(x) "
                             "over time as FILE-series.xdmf + .h5, for ParaView",
           metavar="FILE.xdmf"),
    Option("vtx", "output", "the Q_k field at its own degree as an ADIOS2 FILE.bp folder "
                            "(DOLFINx 0.7 and newer: Debian 13)", metavar="FILE.bp"),
    Option("final_csv", "output", "x,u,v at t = T, every DOF on the final facet",
           metavar="FILE"),
    Option("json", "output", "summary: dofs, ranks, errors, stability ratio, timings",
           metavar="FILE"),
    Option("plot", "output", "PNG: the (x, t) field and the final profile", metavar="FILE"),
    Option("solver", "choice", "direct solver (default: mumps; for --method newmark in "
                               "serial: petsc)", choices=("mumps", "superlu_dist", "petsc")),
    Option("petsc_option", "pairs", "extra PETSc option for the solver (repeatable)"),
    Option("slabs", "int", "solve in this many slabs along t, one after another",
           minimum=1, exclusive_minimum=False),
    Option("slab_length", "float", "solve in slabs of about this duration", minimum=0.0),
    Option("slab_dt_first", "float", "first element of every slab (regrades each slab)",
           minimum=0.0),
    Option("slab_dt_last", "float", "last element of every slab (regrades each slab)",
           minimum=0.0),
    Option("handoff", "choice", "how a slab takes over from the one before: weak (the "
                                "whole-domain equations), residual (consistent velocity) or "
                                "derivative (u_t, the paper's)", "weak",
           choices=("weak", "residual", "derivative")),
    Option("slab_rebuild", "flag", "build every slab's system anew instead of reusing it"),
    Option("method", "choice", "pwr, or newmark: the baseline, P_k in x and Newmark steps "
                               "through the vertices of the time axis", "pwr",
           choices=("pwr", "newmark")),
    Option("newmark_beta", "float", "Newmark beta", 0.25, minimum=0.0,
           exclusive_minimum=False),
    Option("newmark_gamma", "float", "Newmark gamma", 0.5, minimum=0.0,
           exclusive_minimum=False),
    Option("allow_unstable", "flag", "solve even where the time axis is unstable"),
    Option("overwrite", "flag", "replace existing output files"),
    Option("quiet", "flag", "print nothing but errors"),
]


def slab_mode(values):
    return values["slabs"] is not None or values["slab_length"] is not None


def output_files(values):
    """Every file the run would write, by option key (XDMF: HDF5 first, XDMF last)."""
    files = {key: [values[key]] for key in ("final_csv", "json", "plot", "vtx") if values[key]}
    if values["xdmf"]:
        stem = values["xdmf"][:-len(".xdmf")]
        series = [stem + "-series.h5", stem + "-series.xdmf"]
        # in slabs only the u(x) series: the whole field is never in memory at once
        files["xdmf"] = series if slab_mode(values) else [stem + ".h5", values["xdmf"], *series]
    return files


def check(values, comm_size=1, w_max=None):
    """Check a resolved scene whole before any mesh is made.

    Returns the time nodes, the stability figures (w_max, stability_ratio) and, in slab
    mode, the node array of every slab (else None).

    ``w_max`` (a function of the values) replaces the spatial frequency bound of the
    built-in form for custom forms that change it.
    """
    from app.stability import check_stability, spatial_frequency_factor
    from meshes.grading import slab_nodes, time_nodes

    t_nodes = time_nodes(values["t_end"], values["elements"], values["dt_first"],
                         values["dt_second"], values["dt_last"])
    slab_axes = None
    if values["slabs"] is not None and values["slab_length"] is not None:
        raise InputError("slab_length", "give --slabs or --slab-length, not both")
    if slab_mode(values):
        slab_axes = slab_nodes(t_nodes, values["slabs"], values["slab_length"],
                               values["slab_dt_first"], values["slab_dt_last"])
        t_nodes = np.concatenate([axis[:-1] for axis in slab_axes] + [slab_axes[-1][-1:]])
    elif values["slab_dt_first"] is not None or values["slab_dt_last"] is not None:
        key = "slab_dt_first" if values["slab_dt_first"] is not None else "slab_dt_last"
        raise InputError(key, "needs --slabs or --slab-length")
    length, degree = values["length"], values["degree"]
    u0 = values["u0"]
    for key, x in (("left", 0.0), ("right", length)):
        bc = values[key]
        if bc != "free":
            mismatch = abs(bc.evaluate(t=t_nodes[0]) - u0.evaluate(x=x))
            if not mismatch <= 1e-8 * (1.0 + abs(u0.evaluate(x=x))):
                raise InputError(key, f"{bc.text!r} at t = 0 is {float(bc.evaluate(t=0.0)):g} "
                                      f"but u0 at x = {x:g} is {float(u0.evaluate(x=x)):g}")
    if values["exact"] == "reflections":
        plain = values["v0"].is_zero() and values["force"].is_zero() and \
            values["damping"] == 0.0
        ends = {values["left"] if values["left"] == "free" else values["left"].text,
                values["right"] if values["right"] == "free" else values["right"].text}
        if not plain or len(ends) != 1 or ends - {"free", "0"}:
            raise InputError("exact", "'reflections' needs v0 = 0, no force, no damping and "
                                      "both ends free or both fixed at 0")
    if values["xdmf"] and not values["xdmf"].endswith(".xdmf"):
        raise InputError("xdmf", "the file name must end in .xdmf")
    if values["plot"] and not values["plot"].endswith(".png"):
        raise InputError("plot", "the file name must end in .png")
    if values["vtx"] and (not values["vtx"].endswith(".bp") or slab_mode(values)):
        raise InputError("vtx", "the folder name must end in .bp, and slabs write no VTX")
    if values["method"] == "newmark":
        for key in ("xdmf", "vtx", "plot", "slabs", "slab_length"):
            if values[key] is not None:
                raise InputError(key, "is for the PWR method; --method newmark writes "
                                      "--final-csv and --json")
    if comm_size > 1 and values["solver"] == "petsc":
        raise InputError("solver", "petsc runs on one process only; under mpirun use mumps "
                                   "or superlu_dist")
    cells = values["nx"] * (1 if values["method"] == "newmark" else values["elements"])
    if comm_size > cells:
        raise InputError("nx", f"{comm_size} ranks for {cells} cells: some ranks would have "
                               "no cell")
    for key, paths in output_files(values).items():
        for path in paths:
            check_outputs({key: path}, [key], values["overwrite"])
    if values["method"] == "newmark":  # unconditionally stable for beta >= 1/4
        return t_nodes, {}, None
    h_x = length / values["nx"]
    bound = spatial_frequency_factor(degree) * values["alpha"] / h_x if w_max is None \
        else w_max(values)
    sizes = ("slab_dt_first", "slab_dt_last") if slab_axes is not None and (
        values["slab_dt_first"] or values["slab_dt_last"]) else ("dt_first", "dt_second",
                                                                   "dt_last")
    ratio = check_stability(bound, t_nodes, degree, {key: values[key] for key in sizes},
                            values["allow_unstable"], source=f", P{degree} in x with "
                                                             f"h_x = {h_x:g}")
    return t_nodes, {"w_max": bound, "stability_ratio": ratio}, slab_axes


class WaveProblem:
    """Everything a weak form needs on the (x, t) mesh: space, tags, symbols, coefficients.

    A custom form is a function of a WaveProblem returning the dict of UFL forms ``a``,
    ``a_final``, ``a_initial``, ``L`` and ``L_final`` (see :meth:`default_forms` and
    examples/klein_gordon.py).
    """

    def __init__(self, values, mesh, facet_tags, V):
        import ufl
        from dolfinx import fem

        self.values, self.mesh, self.facet_tags, self.V = values, mesh, facet_tags, V
        # the mesh may stand for a later slab of the same shape: t = mesh time + tau
        self.tau = fem.Constant(mesh, 0.0)
        self.x = ufl.SpatialCoordinate(mesh)[0]
        self.t = ufl.SpatialCoordinate(mesh)[1] + self.tau
        self.alpha = fem.Constant(mesh, float(values["alpha"]))
        self.eps = fem.Constant(mesh, float(values["eps"]))
        self.damping = fem.Constant(mesh, float(values["damping"])) \
            if values["damping"] else None
        self.v0 = None if values["v0"].is_zero() else values["v0"].to_ufl(x=self.x)
        self.f = None if values["force"].is_zero() else \
            values["force"].to_ufl(x=self.x, t=self.t)
        self.bc_data = {}

    def default_forms(self):
        """The built-in penalized wave form of forms/wave.py."""
        from forms.wave import wave_forms

        return wave_forms(self.V, self.facet_tags, self.alpha, self.eps, v0=self.v0, f=self.f,
                          damping=self.damping)

    def boundary_conditions(self):
        """u0 on t = 0 and the Dirichlet x-ends, as DOLFINx DirichletBCs.

        Their value Functions stay in ``bc_data`` ("initial", "left", "right"), so that a
        slab can set new initial values (:meth:`set_initial`) and move the end data in time
        (:meth:`update_ends`) without new boundary conditions.
        """
        from dolfinx import fem

        from meshes.tags import INITIAL, LEFT, RIGHT

        fdim = self.mesh.topology.dim - 1
        bcs = []
        for key, tag in (("initial", INITIAL), ("left", LEFT), ("right", RIGHT)):
            if key != "initial" and self.values[key] == "free":
                continue
            g = fem.Function(self.V)
            self.bc_data[key] = g
            bcs.append(fem.dirichletbc(g, fem.locate_dofs_topological(
                self.V, fdim, self.facet_tags.find(tag))))
        self.bc_data["initial"].interpolate(lambda X: self.values["u0"].evaluate(x=X[0]))
        self.update_ends()
        return bcs

    def update_ends(self):
        """Interpolate the Dirichlet end data at the current time offset tau."""
        tau = float(self.tau.value)
        for key in ("left", "right"):
            if key in self.bc_data:
                data = self.values[key]
                self.bc_data[key].interpolate(
                    lambda X, data=data: data.evaluate(t=X[1] + tau) + 0.0 * X[0])

    def set_initial(self, columns, profile):
        """Initial displacement from a profile over the spatial positions (a slab hand-off)."""
        local, positions, _ = columns.at_level(0)
        g = self.bc_data["initial"]
        g.x.array[local] = profile[positions, 0]
        g.x.scatter_forward()


def solve(values, t_nodes, comm, timings, forms=None):
    """Mesh, forms, bcs and the one monolithic solve; returns (problem, solution, columns)."""
    from app import pwr
    from app.compat import function_space, lagrange_element
    from meshes.spacetime import create_spacetime_mesh

    with timings("mesh"):
        mesh, facet_tags = create_spacetime_mesh(comm, values["length"], values["nx"], t_nodes)
        V = function_space(mesh, lagrange_element("quadrilateral", values["degree"]))
        problem = WaveProblem(values, mesh, facet_tags, V)
        bcs = problem.boundary_conditions()
    with timings("compile"):
        compiled = pwr.compile_pwr_forms((forms or WaveProblem.default_forms)(problem))
    uh, system = pwr.solve(V, compiled, bcs, 1, timings, values["solver"],
                           values["petsc_option"])
    uh.name = "u"
    system.destroy()
    return problem, uh, system.columns


def exact_solution(values):
    """The exact u(x, t) as a numpy function, or None."""
    from app.exact import reflected_dalembert

    exact = values["exact"]
    if exact is None:
        return None
    if exact == "reflections":
        return reflected_dalembert(values["u0"], values["length"], values["alpha"],
                                   fixed_ends=values["left"] != "free")
    return lambda x, t: exact.evaluate(x=x, t=t)


class L2Error:
    """Space-time L2 norm of u_h - u over Q, its form compiled once per mesh.

    The exact solution enters as UFL where it is an expression, else interpolated two
    degrees higher. A slab mesh standing for several slabs evaluates it at t + tau.
    """

    def __init__(self, problem, exact):
        import ufl
        from dolfinx import fem

        from app.compat import function_space, lagrange_element

        values = problem.values
        self.problem, self.exact = problem, exact
        self.u = fem.Function(problem.V)
        self.reference = None
        if values["exact"] != "reflections":
            reference = values["exact"].to_ufl(x=problem.x, t=problem.t)
        else:
            high = function_space(problem.mesh, lagrange_element("quadrilateral",
                                                                 values["degree"] + 2))
            reference = self.reference = fem.Function(high)
        degree = 2 * values["degree"] + 4
        self.form = fem.form((self.u - reference) ** 2
                             * ufl.dx(metadata={"quadrature_degree": degree}))

    def __call__(self, uh):
        from dolfinx import fem
        from mpi4py import MPI

        self.u.x.array[:] = uh.x.array
        if self.reference is not None:
            tau = float(self.problem.tau.value)
            self.reference.interpolate(lambda X: self.exact(X[0], X[1] + tau))
        local = fem.assemble_scalar(self.form)
        return float(np.sqrt(self.problem.mesh.comm.allreduce(local, op=MPI.SUM)))


def run(values, t_nodes, stability, comm, forms=None):
    """Solve and measure; returns a dict with the report and what the outputs need."""
    from app.compat import DOLFINX_VERSION
    from app.grid import NodalGrid
    from app.timing import Phases
    from meshes.spacetime import refined_levels

    timings = Phases(comm, echo=not values["quiet"])
    k = values["degree"]
    timings.say(f"PWR wave: Q{k} on {values['nx']} x {len(t_nodes) - 1} elements, "
                f"eps = {values['eps']:g}, {comm.size} rank(s), "
                f"stability ratio {stability['stability_ratio']:.3f}")
    problem, uh, columns = solve(values, t_nodes, comm, timings, forms)
    with timings("postprocess"):
        grid = NodalGrid(uh, columns)
        # the exact node positions (the DOF coordinates carry round-off)
        x_levels = np.linspace(0.0, values["length"], values["nx"] * k + 1)
        grid.t_levels = refined_levels(t_nodes, k)
        u_final = grid.rows([grid.shape[0] - 1])
        v_final = grid.final_rate(k)
        report = {
            "problem": "wave", "scene": values["scene"],
            "dofs": uh.function_space.dofmap.index_map.size_global, "ranks": comm.size,
            "degree": k, "eps": values["eps"], "nx": values["nx"],
            "elements": len(t_nodes) - 1, "length": values["length"],
            "t_end": float(t_nodes[-1]), "alpha": values["alpha"],
            **stability,
        }
        exact = exact_solution(values)
        if exact is not None:
            errors = None
            if comm.rank == 0:
                error = np.abs(u_final[0] - exact(x_levels, t_nodes[-1]))
                errors = (float(error.max()), float(error[::k].max()))
            errors = comm.bcast(errors)
            report["max_error_final"], report["max_error_final_vertices"] = errors
            report["l2_error"] = L2Error(problem, exact)(uh)
        report["v0_error"] = initial_velocity_error(values, grid)
        report["peak_rss_mb"] = peak_rss_mb(comm)
        report["dolfinx"] = DOLFINX_VERSION
    return {"report": report, "timings": timings, "problem": problem, "solution": uh,
            "grid": grid, "x_levels": x_levels, "u_final": u_final, "v_final": v_final,
            "exact": exact, "plot_field": plot_field(grid) if values["plot"] else None}


def peak_rss_mb(comm):
    """Peak resident memory of each rank, in MB."""
    from app.timing import peak_rss_mb as mine

    return [round(mb, 1) for mb in comm.allgather(mine())]


def initial_velocity_error(values, grid):
    """max_x |u_h,t(x, t0) - v0(x)|: how well the penalty imposed the initial velocity."""
    from app.grid import element_rate

    rate = element_rate(grid.columns, grid.vec, values["degree"], grid.t_levels, first=True)
    x = np.linspace(0.0, values["length"], len(rate))
    return float(np.abs(rate - values["v0"].evaluate(x=x)).max())


def write_outputs(values, results, comm):
    """XDMF (all ranks), then CSV, PNG and JSON (rank 0), each whole or not at all."""
    import time

    from app.output import write_csv, write_report

    timings, report = results["timings"], results["report"]
    start = time.perf_counter()
    with timings("output"):
        if values["xdmf"] and "grid" in results:
            write_xdmf(values, results["grid"], comm)
        if values["vtx"]:
            from app.compat import write_vtx
            from app.output import atomic_files

            with atomic_files([values["vtx"]], comm) as folder:
                write_vtx(folder / Path(values["vtx"]).name, results["solution"])
        if comm.rank == 0:
            x = results["x_levels"]
            if values["final_csv"]:
                rows = np.column_stack([x, results["u_final"][0], results["v_final"]])
                write_csv(values["final_csv"], ["x", "u", "v"], rows.tolist())
            if values["plot"]:
                plot(values, results)
            if values["json"]:
                write_report(values["json"], report, timings, start)
        comm.barrier()
    report.setdefault("timings_s", timings.rounded())


class SeriesWriter:
    """u(x) at every time level as one XDMF time series on a 1D mesh, grid by grid.

    The 1D mesh has a vertex at every spatial node of Q_k, so no value is interpolated.
    """

    def __init__(self, path, values, comm):
        import dolfinx.mesh
        from dolfinx import fem
        from dolfinx.io import XDMFFile

        from app.columns import _nearest
        from app.compat import function_space, lagrange_element

        cells = values["nx"] * values["degree"]
        line = dolfinx.mesh.create_interval(comm, cells, [0.0, values["length"]])
        V = function_space(line, lagrange_element("interval", 1))
        self.owned = V.dofmap.index_map.size_local
        levels = np.linspace(0.0, values["length"], cells + 1)
        self.positions = _nearest(V.tabulate_dof_coordinates()[:self.owned, 0], levels,
                                  1e-6 * levels[1], "spatial")
        self.u = fem.Function(V)
        self.u.name = "u"
        self.file = XDMFFile(comm, str(path), "w")
        self.file.write_mesh(line)

    def write(self, grid, first_level=0):
        """Write the grid's time levels from ``first_level`` on (collective)."""
        levels = np.arange(first_level, grid.shape[0])
        values = grid.fetch((levels[:, None] * grid.shape[1] + self.positions[None, :])
                            .ravel()).reshape(len(levels), self.owned)
        for row, level in zip(values, levels):
            self.u.x.array[:self.owned] = row
            self.u.x.scatter_forward()
            self.file.write_function(self.u, float(grid.t_levels[level]))

    def close(self):
        self.file.close()


def write_xdmf(values, grid, comm):
    """The field on a refined Q1 mesh (every Q_k node a vertex) and u(x) as a time series."""
    from pathlib import Path

    from dolfinx.io import XDMFFile

    from app.compat import function_space, lagrange_element
    from app.output import atomic_files
    from meshes.spacetime import create_spacetime_mesh

    files = output_files(values)["xdmf"]
    mesh, _ = create_spacetime_mesh(comm, values["length"], values["nx"] * values["degree"],
                                    grid.t_levels)
    u1 = nodal_function(function_space(mesh, lagrange_element("quadrilateral", 1)), grid)
    with atomic_files(files, comm) as folder:
        with XDMFFile(comm, str(folder / Path(files[1]).name), "w") as out:
            out.write_mesh(mesh)
            out.write_function(u1)
        series = SeriesWriter(folder / Path(files[3]).name, values, comm)
        series.write(grid)
        series.close()


def nodal_function(V, grid):
    """A Q1 function on a mesh whose vertices are grid points, filled from the grid."""
    from dolfinx import fem

    owned = V.dofmap.index_map.size_local
    u = fem.Function(V)
    u.name = "u"
    u.x.array[:owned] = grid.fetch(grid.indices_of(V.tabulate_dof_coordinates()[:owned]))
    u.x.scatter_forward()
    return u


def plot_field(grid):
    """At most 600 time levels of the field, on rank 0: (t, values)."""
    rows = np.arange(0, grid.shape[0], max(1, grid.shape[0] // 600))
    field = grid.rows(rows)
    return (grid.t_levels[rows], field) if grid.comm.rank == 0 else None


def plot(values, results):
    """Colour map of u over (x, t) as the paper's figure 8, and the final profile (rank 0)."""
    from app.plots import plot_spacetime

    exact, x = results["exact"], results["x_levels"]
    t, field = results["plot_field"]
    report = results["report"]
    profile_exact = exact(x, t[-1]) if exact is not None else None
    slabs = f", {report['slabs']} slabs" if report.get("slabs") else ""
    title = (f"{values['scene'] or 'wave'}: Q{values['degree']}, {values['nx']} x "
             f"{report['elements']} elements{slabs}, stability ratio "
             f"{report['stability_ratio']:.2f}")
    plot_spacetime(values["plot"], title, x, t, field, results["u_final"][0], profile_exact)


def run_slabs(values, slab_axes, stability, comm, forms=None):
    """The slab solve, its u(x) series written slab by slab (app/slabs.py)."""
    from pathlib import Path

    from app import slabs
    from app.output import atomic_files

    if not values["xdmf"]:
        return slabs.run(values, slab_axes, stability, comm, forms)
    files = output_files(values)["xdmf"]
    with atomic_files(files, comm) as folder:
        series = SeriesWriter(folder / Path(files[1]).name, values, comm)
        results = slabs.run(values, slab_axes, stability, comm, forms,
                            on_slab=lambda index, shape, uh, grid:
                            series.write(grid, first_level=0 if index == 0 else 1))
        series.close()
    return results


def execute(argv, forms=None, w_max=None):
    """Resolve, check and solve, writing nothing but the slab series; (values, results)."""
    values = resolve(OPTIONS, [str(a) for a in argv], PROG, __doc__, "wave")
    from mpi4py import MPI  # after --help: starting MPI takes a third of a second

    comm = MPI.COMM_WORLD
    t_nodes, stability, slab_axes = check(values, comm.size, w_max)
    from app.compat import DOLFINX_VERSION, HAS_VTX, quiet_logging  # imports DOLFINx

    quiet_logging()
    from app.pwr import release_petsc_garbage

    release_petsc_garbage(comm)  # what earlier runs in this process left
    if values["vtx"] and not HAS_VTX:
        raise InputError("vtx", f"DOLFINx {DOLFINX_VERSION} has no VTXWriter (ADIOS2 output "
                                "needs 0.7 or newer, as on Debian 13): use --xdmf")
    if values["method"] == "newmark":
        from app.newmark import newmark_wave

        return values, newmark_wave(values, t_nodes, comm)
    values["solver"] = values["solver"] or "mumps"
    if slab_axes is None:
        return values, run(values, t_nodes, stability, comm, forms)
    return values, run_slabs(values, slab_axes, stability, comm, forms)


def main(argv=None, forms=None, w_max=None):
    """The command line; ``forms`` and ``w_max`` let a script solve its own UFL variant."""
    values, results = execute(sys.argv[1:] if argv is None else argv, forms, w_max)
    from mpi4py import MPI

    write_outputs(values, results, MPI.COMM_WORLD)
    report, timings = results["report"], results["timings"]
    timings.summary()
    if "v0_error" in report:
        from app.oscillator import warn_initial_velocity

        warn_initial_velocity(report["v0_error"], report["eps"],
                              np.abs(results["v_final"]).max(initial=1.0), timings)
    if "max_error_final" in report:
        timings.say(f"error at t = T {report['max_error_final']:.3e}, "
                    f"space-time L2 {report['l2_error']:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(PROG, main, None))
