"""The wave equation ``u_tt + c u_t = a^2 u_xx + f`` solved on the whole (x, t) domain at once.

    python -m app.wave                      # the paper's example 5
    mpirun -n 2 python -m app.wave --degree 2 --nx 40 --elements 250 --xdmf out/u.xdmf

One quadrilateral Q_k mesh of [0, L] x [0, T], one PWR weak form (forms/wave.py) with the
initial velocity as a penalty at t = T, one monolithic PETSc solve. A time axis that would
blow up is refused before anything is assembled.
"""

import sys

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
    Option("exact", "exact", "exact solution u(x, t) for the errors, or 'reflections' "
                             "(d'Alembert with reflections at free or zero ends)",
           variables=XT, metavar="EXPR"),
    Option("xdmf", "output", "space-time field (refined Q1) as FILE.xdmf + .h5, and u(x) "
                             "over time as FILE-series.xdmf + .h5, for ParaView",
           metavar="FILE.xdmf"),
    Option("final_csv", "output", "x,u,v at t = T, every DOF on the final facet",
           metavar="FILE"),
    Option("json", "output", "summary: dofs, ranks, errors, stability ratio, timings",
           metavar="FILE"),
    Option("plot", "output", "PNG: the (x, t) field and the final profile", metavar="FILE"),
    Option("solver", "choice", "direct solver", "mumps",
           choices=("mumps", "superlu_dist", "petsc")),
    Option("petsc_option", "pairs", "extra PETSc option for the solver (repeatable)"),
    Option("allow_unstable", "flag", "solve even where the time axis is unstable"),
    Option("overwrite", "flag", "replace existing output files"),
    Option("quiet", "flag", "print nothing but errors"),
]


def output_files(values):
    """Every file the run would write, by option key."""
    files = {key: [values[key]] for key in ("final_csv", "json", "plot") if values[key]}
    if values["xdmf"]:
        stem = values["xdmf"][:-len(".xdmf")]
        files["xdmf"] = [stem + ".h5", values["xdmf"], stem + "-series.h5",
                         stem + "-series.xdmf"]
    return files


def check(values, comm_size=1, w_max=None):
    """Check a resolved scene whole before any mesh is made.

    Returns the time nodes and the stability figures (w_max, stability_ratio).

    ``w_max`` (a function of the values) replaces the spatial frequency bound of the
    built-in form for custom forms that change it.
    """
    from app.stability import check_stability, spatial_frequency_factor
    from meshes.grading import time_nodes

    t_nodes = time_nodes(values["t_end"], values["elements"], values["dt_first"],
                         values["dt_second"], values["dt_last"])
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
    if comm_size > 1 and values["solver"] == "petsc":
        raise InputError("solver", "petsc runs on one process only; under mpirun use mumps "
                                   "or superlu_dist")
    if comm_size > values["nx"] * values["elements"]:
        raise InputError("nx", f"{comm_size} ranks for {values['nx'] * values['elements']} "
                               "cells: some ranks would have no cell")
    for key, paths in output_files(values).items():
        for path in paths:
            check_outputs({key: path}, [key], values["overwrite"])
    h_x = length / values["nx"]
    bound = spatial_frequency_factor(degree) * values["alpha"] / h_x if w_max is None \
        else w_max(values)
    ratio = check_stability(bound, t_nodes, degree,
                            (values["dt_first"], values["dt_second"], values["dt_last"]),
                            values["allow_unstable"], source=f", P{degree} in x with "
                                                             f"h_x = {h_x:g}")
    return t_nodes, {"w_max": bound, "stability_ratio": ratio}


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
        self.x, self.t = ufl.SpatialCoordinate(mesh)[0], ufl.SpatialCoordinate(mesh)[1]
        self.alpha = fem.Constant(mesh, float(values["alpha"]))
        self.eps = fem.Constant(mesh, float(values["eps"]))
        self.damping = fem.Constant(mesh, float(values["damping"])) \
            if values["damping"] else None
        self.v0 = None if values["v0"].is_zero() else values["v0"].to_ufl(x=self.x)
        self.f = None if values["force"].is_zero() else \
            values["force"].to_ufl(x=self.x, t=self.t)

    def default_forms(self):
        """The built-in penalized wave form of forms/wave.py."""
        from forms.wave import wave_forms

        return wave_forms(self.V, self.facet_tags, self.alpha, self.eps, v0=self.v0, f=self.f,
                          damping=self.damping)

    def boundary_conditions(self):
        """u0 on t = 0 and the Dirichlet x-ends, as DOLFINx DirichletBCs."""
        from dolfinx import fem
        from meshes.tags import INITIAL, LEFT, RIGHT

        fdim = self.mesh.topology.dim - 1
        data = [(INITIAL, lambda X: self.values["u0"].evaluate(x=X[0]))]
        for key, tag in (("left", LEFT), ("right", RIGHT)):
            if self.values[key] != "free":
                data.append((tag, lambda X, e=self.values[key]: e.evaluate(t=X[1])))
        bcs = []
        for tag, function in data:
            g = fem.Function(self.V)
            g.interpolate(lambda X, function=function: function(X) + 0.0 * X[0])
            bcs.append(fem.dirichletbc(g, fem.locate_dofs_topological(
                self.V, fdim, self.facet_tags.find(tag))))
        return bcs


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


def l2_error(problem, uh, exact):
    """Space-time L2 norm of u_h - u over Q (the exact solution as UFL, or interpolated)."""
    import ufl
    from mpi4py import MPI

    from app.compat import function_space, lagrange_element
    from dolfinx import fem

    values = problem.values
    if values["exact"] != "reflections":
        reference = values["exact"].to_ufl(x=problem.x, t=problem.t)
    else:  # not an expression: interpolate it two degrees higher
        high = function_space(problem.mesh, lagrange_element("quadrilateral",
                                                             values["degree"] + 2))
        reference = fem.Function(high)
        reference.interpolate(lambda X: exact(X[0], X[1]))
    degree = 2 * values["degree"] + 4
    form = fem.form((uh - reference) ** 2 * ufl.dx(metadata={"quadrature_degree": degree}))
    return float(np.sqrt(problem.mesh.comm.allreduce(fem.assemble_scalar(form), op=MPI.SUM)))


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
            report["l2_error"] = l2_error(problem, uh, exact)
        report["dolfinx"] = DOLFINX_VERSION
    return {"report": report, "timings": timings, "problem": problem, "solution": uh,
            "grid": grid, "x_levels": x_levels, "u_final": u_final, "v_final": v_final,
            "exact": exact}


def write_outputs(values, results, comm):
    """XDMF (all ranks), then CSV, PNG and JSON (rank 0), each whole or not at all."""
    import time

    from app.output import write_csv, write_json

    timings, report = results["timings"], results["report"]
    start = time.perf_counter()
    with timings("output"):
        if values["xdmf"]:
            write_xdmf(values, results, comm)
        if comm.rank == 0:
            x = results["x_levels"]
            if values["final_csv"]:
                rows = np.column_stack([x, results["u_final"][0], results["v_final"]])
                write_csv(values["final_csv"], ["x", "u", "v"], rows.tolist())
        if values["plot"]:
            plot(values, results, comm)
        if comm.rank == 0 and values["json"]:
            report["timings_s"] = timings.rounded()
            report["timings_s"]["output"] = round(time.perf_counter() - start, 6)
            write_json(values["json"], report)
        comm.barrier()
    report.setdefault("timings_s", timings.rounded())


def write_xdmf(values, results, comm):
    """The field on a refined Q1 mesh (every Q_k node a vertex) and u(x) as a time series."""
    from pathlib import Path

    import dolfinx.mesh
    from app.compat import function_space, lagrange_element
    from app.columns import _nearest
    from app.output import atomic_files
    from dolfinx import fem
    from dolfinx.io import XDMFFile
    from meshes.spacetime import create_spacetime_mesh

    grid, k = results["grid"], values["degree"]
    files = output_files(values)["xdmf"]
    mesh, _ = create_spacetime_mesh(comm, values["length"], values["nx"] * k, grid.t_levels)
    u1 = nodal_function(function_space(mesh, lagrange_element("quadrilateral", 1)), grid,
                        lambda coords: grid.indices_of(coords))
    line = dolfinx.mesh.create_interval(comm, values["nx"] * k, [0.0, values["length"]])
    V_line = function_space(line, lagrange_element("interval", 1))
    owned = V_line.dofmap.index_map.size_local
    columns = _nearest(V_line.tabulate_dof_coordinates()[:owned, 0], grid.x_levels,
                       1e-6 * np.diff(grid.x_levels).min(), "spatial")
    series = grid.fetch((np.arange(grid.shape[0])[:, None] * grid.shape[1]
                         + columns[None, :]).ravel()).reshape(grid.shape[0], owned)
    u_line = fem.Function(V_line)
    u_line.name = "u"
    with atomic_files(files, comm) as folder:
        with XDMFFile(comm, str(folder / Path(files[1]).name), "w") as out:
            out.write_mesh(mesh)
            out.write_function(u1)
        with XDMFFile(comm, str(folder / Path(files[3]).name), "w") as out:
            out.write_mesh(line)
            for j, t in enumerate(grid.t_levels):
                u_line.x.array[:owned] = series[j]
                u_line.x.scatter_forward()
                out.write_function(u_line, float(t))


def nodal_function(V, grid, indices_of):
    """A P1/Q1 function on another mesh whose vertices are grid points, filled from the grid."""
    from dolfinx import fem

    owned = V.dofmap.index_map.size_local
    u = fem.Function(V)
    u.name = "u"
    u.x.array[:owned] = grid.fetch(indices_of(V.tabulate_dof_coordinates()[:owned]))
    u.x.scatter_forward()
    return u


def plot(values, results, comm):
    """Colour map of u over (x, t) as the paper's figure 8, and the final profile (rank 0)."""
    grid = results["grid"]
    step = max(1, grid.shape[0] // 600)
    rows = np.arange(0, grid.shape[0], step)
    field = grid.rows(rows)
    if comm.rank != 0:
        return
    from app.plots import plot_spacetime

    exact = results["exact"]
    x = results["x_levels"]
    t_end = grid.t_levels[-1]
    profile_exact = exact(x, t_end) if exact is not None else None
    title = (f"{values['scene'] or 'wave'}: Q{values['degree']}, {values['nx']} x "
             f"{values['elements']} elements, stability ratio "
             f"{results['report']['stability_ratio']:.2f}")
    plot_spacetime(values["plot"], title, x, grid.t_levels[rows], field,
                   results["u_final"][0], profile_exact)


def main(argv=None, forms=None, w_max=None):
    """The command line; ``forms`` and ``w_max`` let a script solve its own UFL variant."""
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    values = resolve(OPTIONS, argv, PROG, __doc__, "wave")
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    t_nodes, stability = check(values, comm.size, w_max)
    from app.compat import quiet_logging

    quiet_logging()
    results = run(values, t_nodes, stability, comm, forms)
    write_outputs(values, results, comm)
    report, timings = results["report"], results["timings"]
    if "max_error_final" in report:
        timings.say(f"error at t = T {report['max_error_final']:.3e}, "
                    f"space-time L2 {report['l2_error']:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(PROG, main, None))
