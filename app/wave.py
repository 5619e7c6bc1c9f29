"""The wave equation ``u_tt + c u_t = a^2 u_xx + f`` on the (x, t) domain: the command line.

    python -m app.wave                      # the paper's example 5
    mpirun -n 2 python -m app.wave --degree 2 --nx 40 --elements 250 --xdmf out/u.xdmf

The options, their check (whole, before any mesh is made), and the run: the whole domain at
once (app/wave_problem.py), in slabs (app/slabs.py) or by a time-stepping baseline
(app/newmark.py, app/gauss.py), then the outputs (app/wave_output.py). A time axis that
would blow up is refused before anything is assembled.
"""

import sys

import numpy as np

from app.errors import InputError
from app.options import Option, resolve, run_cli

PROG = "python -m app.wave"
STEPPERS = ("newmark", "gauss")  # the time-stepping baselines
# the variables an expression may use: the widest set here (two space dimensions), the set
# of the run's dimension after the merge (:func:`expression_variables`)
SPACE, SPACE_TIME = ("x", "y"), ("x", "y", "t")
VARIABLES_1D = {"u0": ("x",), "v0": ("x",), "force": ("x", "t"), "exact": ("x", "t"),
                "left": ("t",), "right": ("t",)}
STABILIZATIONS = ("none", "projection")
DT_FIRST = 0.01  # the first time element of the paper's method (its example 5)

OPTIONS = [
    Option("length", "float", "length L of the x-interval [0, L]", 20.0, minimum=0.0),
    Option("height", "float", "height H: two space dimensions, the rectangle [0, L] x [0, H] "
                              "(needs --ny)", minimum=0.0),
    Option("alpha", "float", "wave speed a (for custom forms: its largest value)", 1.0,
           minimum=0.0),
    Option("nx", "int", "number of elements in x", 20, minimum=1, exclusive_minimum=False),
    Option("ny", "int", "number of elements in y (with --height; no default)", minimum=1,
           exclusive_minimum=False),
    Option("degree", "choice", "degree k of the Q_k elements (x and t)", 1, choices=(1, 2, 3)),
    Option("t_end", "float", "final time T", 50.01, minimum=0.0),
    Option("elements", "int", "number of time elements", 51, minimum=1,
           exclusive_minimum=False),
    Option("dt_first", "float", "size of the first time element (SFD; default: 0.01, with "
                                "--stabilization projection h^2/T, h the other elements' size)",
           minimum=0.0),
    Option("dt_second", "float", "size of the second time element", minimum=0.0),
    Option("dt_last", "float", "size of the last time element", minimum=0.0),
    Option("u0", "expr", "initial displacement u0(x) (2D: u0(x, y))", "exp(-(x - 7)**2/8)",
           variables=SPACE, metavar="EXPR"),
    Option("v0", "expr", "initial velocity v0(x) (2D: v0(x, y))", "0", variables=SPACE,
           metavar="EXPR"),
    Option("force", "expr", "source f(x, t) (2D: f(x, y, t))", "0", variables=SPACE_TIME,
           metavar="EXPR"),
    Option("damping", "float", "damping c", 0.0, minimum=0.0, exclusive_minimum=False),
    Option("left", "bc", "end x = 0: free, or the displacement as an expression in t (2D: "
                         "in x, y, t)", "free", variables=SPACE_TIME, metavar="free|EXPR"),
    Option("right", "bc", "end x = L: free, or the displacement as an expression in t (2D: "
                          "in x, y, t)", "free", variables=SPACE_TIME, metavar="free|EXPR"),
    Option("bottom", "bc", "side y = 0 (2D): free, or the displacement in x, y, t", "free",
           variables=SPACE_TIME, metavar="free|EXPR"),
    Option("top", "bc", "side y = H (2D): free, or the displacement in x, y, t", "free",
           variables=SPACE_TIME, metavar="free|EXPR"),
    Option("eps", "float", "penalty parameter epsilon (1/eps must stay far from overflow)",
           1e-8, minimum=1e-100, exclusive_minimum=False),
    Option("stabilization", "choice", "none (the paper's method), or projection: the stiffness "
                                      "term projected in t, stable for any time element",
           "none", choices=STABILIZATIONS),
    Option("exact", "exact", "exact solution u(x, t) (2D: u(x, y, t)) for the errors, "
                             "'reflections' (d'Alembert with reflections at free or zero ends, "
                             "1D), or none",
           variables=SPACE_TIME, metavar="EXPR"),
    Option("xdmf", "output", "space-time field (refined Q1) as FILE.xdmf + .h5, and u(x) (2D: "
                             "u(x, y)) "
                             "over time as FILE-series.xdmf + .h5, for ParaView",
           metavar="FILE.xdmf"),
    Option("vtx", "output", "the Q_k field at its own degree as an ADIOS2 FILE.bp folder "
                            "(DOLFINx 0.7 and newer: Debian 13)", metavar="FILE.bp"),
    Option("final_csv", "output", "x,u,v (2D: x,y,u,v, sorted by y, then x) at t = T, every "
                                  "DOF on the final facet",
           metavar="FILE"),
    Option("json", "output", "summary: dofs, ranks, errors, stability ratio, timings",
           metavar="FILE"),
    Option("plot", "output", "PNG: the (x, t) field and the final profile", metavar="FILE"),
    Option("solver", "choice", "direct solver (default: mumps; for --method newmark or "
                               "gauss in serial: petsc)",
           choices=("mumps", "superlu_dist", "petsc")),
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
    Option("method", "choice", "pwr, or a baseline, P_k in x and time steps through the "
                               "vertices of the time axis: newmark, or gauss (Gauss-Legendre)",
           "pwr", choices=("pwr", "newmark", "gauss")),
    Option("stages", "choice", "stages s of --method gauss (order 2s; default: the degree)",
           choices=(1, 2, 3)),
    Option("newmark_beta", "float", "Newmark beta", 0.25, minimum=0.0,
           exclusive_minimum=False),
    Option("newmark_gamma", "float", "Newmark gamma", 0.5, minimum=0.0,
           exclusive_minimum=False),
    Option("allow_unstable", "flag", "solve even where the time axis is unstable"),
    Option("allow_large", "flag", "run even where the memory or time estimate exceeds this "
                                  "machine"),
    Option("overwrite", "flag", "replace existing output files"),
    Option("quiet", "flag", "print nothing but errors"),
]



def slab_mode(values):
    return values["slabs"] is not None or values["slab_length"] is not None


def first_element(values):
    """--dt-first, or its default: 0.01, or h^2/T for a stabilized run (README, *Stabilization*).

    Without a small first element the stabilized method imposes the initial velocity badly.
    """
    from meshes.grading import small_first_element

    if values["dt_first"] is not None:
        return values["dt_first"]
    if values["stabilization"] == "projection":
        return small_first_element(values["t_end"], values["elements"], values["dt_second"],
                                   values["dt_last"])
    return DT_FIRST


def build_time_axis(values):
    """The run's time axis (and its slabs) from the options: made once, handed down."""
    from meshes.grading import TimeAxis, slab_nodes, time_nodes

    nodes = time_nodes(values["t_end"], values["elements"], first_element(values),
                       values["dt_second"], values["dt_last"])
    if values["slabs"] is not None and values["slab_length"] is not None:
        raise InputError("slab_length", "give --slabs or --slab-length, not both")
    if slab_mode(values):
        return TimeAxis.in_slabs(slab_nodes(nodes, values["slabs"], values["slab_length"],
                                            values["slab_dt_first"], values["slab_dt_last"]))
    for key in ("slab_dt_first", "slab_dt_last"):
        if values[key] is not None:
            raise InputError(key, "needs --slabs or --slab-length")
    return TimeAxis(nodes)


def check(values, axis, comm_size=1, w_max=None):
    """Check a resolved scene whole before any mesh is made; returns the stability figures
    (stabilization, dt_first, w_max, stability_ratio; empty for the baseline).

    ``w_max`` (a function of the values) replaces the spatial frequency bound of the
    built-in form for custom forms that change it; it keeps its limit under
    ``--stabilization projection``, which lifts the built-in form's (stability_ratio None).
    """
    from app.output import check_output_paths
    from app.stability import check_newmark, wave_frequency_bound
    from app.wave_output import output_files

    check_sides(values, axis)
    if values["exact"] == "reflections":
        plain = values["v0"].is_zero() and values["force"].is_zero() and \
            values["damping"] == 0.0
        ends = {values["left"] if values["left"] == "free" else values["left"].text,
                values["right"] if values["right"] == "free" else values["right"].text}
        if not plain or len(ends) != 1 or ends - {"free", "0"}:
            raise InputError("exact", "'reflections' needs v0 = 0, no force, no damping and "
                                      "both ends free or both fixed at 0")
    check_output_names(values)
    if comm_size > 1 and values["solver"] == "petsc":
        raise InputError("solver", "petsc runs on one process only; under mpirun use mumps "
                                   "or superlu_dist")
    if values["stages"] is not None and values["method"] != "gauss":
        raise InputError("stages", "is for --method gauss")
    stepping = values["method"] in STEPPERS
    cells = values["nx"] * (values["ny"] or 1) * (1 if stepping else axis.elements)
    if comm_size > cells:
        raise InputError("nx", f"{comm_size} ranks for {cells} cells: some ranks would have "
                               "no cell")
    check_output_paths(output_files(values), run_inputs(values), values["overwrite"])
    if values["method"] != "pwr" and values["stabilization"] != "none":
        raise InputError("stabilization", f"is for the PWR method, not --method "
                                          f"{values['method']}")
    if values["method"] == "newmark":
        bound = wave_frequency_bound(values["degree"], values["alpha"], *element_sizes(values)) \
            if w_max is None else w_max(values)
        fixed = values["left"] != "free" or values["right"] != "free"
        check_newmark(values["newmark_beta"], values["newmark_gamma"], bound,
                      float(np.diff(axis.nodes).max()), fixed, values["allow_unstable"],
                      step_key="elements")
    if stepping:  # Gauss-Legendre is stable for any step, Newmark was checked above
        return {}
    return stability_figures(values, axis, w_max)


def expression_variables(values):
    """The variables each expression option may use in the run's dimension: x (and t) in
    one space dimension, x, y (and t) in two (the options' own)."""
    return {} if values["height"] is not None else VARIABLES_1D


def element_sizes(values):
    """h_x (and h_y in two space dimensions) of the spatial elements."""
    sizes = [values["length"] / values["nx"]]
    if values["height"] is not None:
        sizes.append(values["height"] / values["ny"])
    return sizes


def check_dimension(values):
    """--height and --ny together; the sides, methods and outputs of each dimension."""
    if values["height"] is None:
        if values["ny"] is not None:
            raise InputError("ny", "is for two space dimensions: give --height too")
        for key in ("bottom", "top"):
            if values[key] != "free":
                raise InputError(key, "is a side of the rectangle: two space dimensions need "
                                      "--height and --ny")
        return
    if values["ny"] is None:
        raise InputError("height", "two space dimensions need --ny (it has no default)")
    if values["method"] in STEPPERS:
        raise InputError("method", f"{values['method']} runs in one space dimension only for "
                                   "now: drop --height, or use --method pwr")
    if values["exact"] == "reflections":
        raise InputError("exact", "'reflections' is d'Alembert's solution in one space "
                                  "dimension: give the exact solution as an expression")
    for key in ("vtx", "plot"):
        if values[key] is not None:
            raise InputError(key, "not yet in two space dimensions (--height): use --xdmf, "
                                  "--final-csv and --json")


def check_sides(values, axis):
    """Dirichlet sides whose data at t = t0 meet u0 at the nodes of the side."""
    from app.guards import side_points

    u0, t0 = values["u0"], axis.nodes[0]
    for key, points in side_points(values).items():
        bc = values[key]
        if bc == "free":
            continue
        start, initial = bc.evaluate(t=t0, **points), u0.evaluate(**points)
        worst = int(np.argmax(np.abs(start - initial) / (1.0 + np.abs(initial))))
        if np.abs(start - initial).ravel()[worst] <= 1e-8 * (1.0 + abs(initial.ravel()[worst])):
            continue
        if len(points) == 1:
            raise InputError(key, f"{bc.text!r} at t = 0 is {float(bc.evaluate(t=0.0)):g} "
                                  f"but u0 at x = {float(points['x']):g} is "
                                  f"{float(initial):g}")
        x, y = (float(np.broadcast_to(points[n], start.shape).ravel()[worst]) for n in "xy")
        raise InputError(key, f"{bc.text!r} at t = {t0:g} is {start.ravel()[worst]:g} but u0 "
                              f"at (x, y) = ({x:g}, {y:g}) is {initial.ravel()[worst]:g}")


def stability_figures(values, axis, w_max=None):
    """The guard of a PWR run (refuses an unstable time axis) and the figures it reports."""
    from app.stability import check_stability, wave_frequency_bound

    degree, sizes = values["degree"], element_sizes(values)
    bound = wave_frequency_bound(degree, values["alpha"], *sizes) if w_max is None \
        else w_max(values)
    where = f"P{degree} in x with h_x = {sizes[0]:g}" if len(sizes) == 1 else \
        f"Q{degree} in (x, y) with h_x = {sizes[0]:g}, h_y = {sizes[1]:g}"
    stabilization = values["stabilization"]
    figures = {"stabilization": stabilization, "dt_first": float(axis.nodes[1] - axis.nodes[0]),
               "w_max": bound, "stability_ratio": None}
    if stabilization == "projection" and w_max is None:
        return figures  # stable for any time element
    sizes = ("slab_dt_first", "slab_dt_last") if axis.slabs is not None and (
        values["slab_dt_first"] or values["slab_dt_last"]) else ("dt_first", "dt_second",
                                                                   "dt_last")
    given = {key: values[key] for key in sizes}
    if "dt_first" in given:
        given["dt_first"] = first_element(values)  # the default counts as a fixed size too
    figures["stability_ratio"] = check_stability(
        bound, axis.nodes, degree, given, values["allow_unstable"],
        source=f", {where}", stabilization=stabilization)
    return figures


def run_inputs(values):
    """The files a run reads, by option key (no output may replace them)."""
    from app.options import scene_file

    return {"scene": str(scene_file(values["scene"])) if values["scene"] else None}


def check_output_names(values):
    """Output names that the writers need, and outputs the chosen method cannot make."""
    if values["xdmf"] and not values["xdmf"].endswith(".xdmf"):
        raise InputError("xdmf", "the file name must end in .xdmf")
    if values["plot"] and not values["plot"].endswith(".png"):
        raise InputError("plot", "the file name must end in .png")
    if values["vtx"] and (not values["vtx"].endswith(".bp") or slab_mode(values)):
        raise InputError("vtx", "the folder name must end in .bp, and slabs write no VTX")
    if values["method"] in STEPPERS:
        for key in ("xdmf", "vtx", "plot", "slabs", "slab_length"):
            if values[key] is not None:
                raise InputError(key, f"is for the PWR method; --method {values['method']} "
                                      "writes --final-csv and --json")


def execute(argv, forms=None, w_max=None):
    """Resolve, check and solve; (values, WaveResult). Nothing is written under a final name:
    the slab series goes to the run's staging folder, which main commits with the rest."""
    values = resolve(OPTIONS, [str(a) for a in argv], PROG, __doc__, "wave",
                     variables=expression_variables)
    check_dimension(values)
    from mpi4py import MPI  # after --help: starting MPI takes a third of a second

    from app.guards import check_size, check_wave_data, wave_budget
    from app.launch import ranks_on_this_machine

    comm = MPI.COMM_WORLD
    check_size(wave_budget(values), ranks_on_this_machine(comm), comm.size,
               values["allow_large"])
    axis = build_time_axis(values)
    stability = check(values, axis, comm.size, w_max)
    check_wave_data(values, axis)
    from app.compat import DOLFINX_VERSION, HAS_VTX, quiet_logging  # imports DOLFINx

    quiet_logging()
    from app.system import release_petsc_garbage

    release_petsc_garbage(comm)  # what earlier runs in this process left
    if values["vtx"] and not HAS_VTX:
        raise InputError("vtx", f"DOLFINx {DOLFINX_VERSION} has no VTXWriter (ADIOS2 output "
                                "needs 0.7 or newer, as on Debian 13): use --xdmf")
    from app.output import RunFiles
    from app.wave_output import output_files

    files = RunFiles(output_files(values), comm, values["overwrite"])
    try:
        result = solve(values, axis, stability, comm, forms, files)
    except BaseException:
        files.discard()
        raise
    result.files = files
    return values, result


def solve(values, axis, stability, comm, forms, files):
    """The run of the chosen method: whole domain, slabs (staging their series), or a
    time-stepping baseline (Newmark, Gauss-Legendre)."""
    if values["method"] == "newmark":
        from app.newmark import run_newmark_wave

        return run_newmark_wave(values, axis, comm)
    if values["method"] == "gauss":
        from app.gauss import run_gauss_wave

        return run_gauss_wave(values, axis, comm)
    if axis.slabs is None:
        from app.wave_problem import run_whole_domain

        return run_whole_domain(values, axis, stability, comm, forms)
    from app.wave_output import run_slabs_writing_series

    return run_slabs_writing_series(values, axis, stability, comm, forms, files)


def main(argv=None, forms=None, w_max=None):
    """The command line; ``forms`` and ``w_max`` let a script solve its own UFL variant."""
    values, result = execute(sys.argv[1:] if argv is None else argv, forms, w_max)
    from mpi4py import MPI

    from app.timing import warn_initial_velocity
    from app.wave_output import write_outputs

    try:
        write_outputs(values, result, MPI.COMM_WORLD)
    except BaseException:
        result.files.discard()
        raise
    report, timings = result.report, result.timings
    timings.summary()
    if "v0_error" in report:
        warn_initial_velocity(timings, report["v0_error"], report["eps"],
                              np.abs(result.v_final).max(initial=1.0))
    if "max_error_final" in report:
        timings.say(f"error at t = T {report['max_error_final']:.3e}, "
                    f"space-time L2 {report['l2_error']:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(PROG, main, None))
