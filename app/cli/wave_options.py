"""The options of ``python -m app.wave`` and what follows from them alone: the dimension's
expression variables, the element sizes, the time axis (and its slabs).

Kept apart from the command line (app/cli/wave_run.py) and the checks (app/cli/wave_checks.py) so
that each stays small; scripts with their own forms (examples/) read the element sizes here.
"""

from app.common.errors import SMALLEST, InputError
from app.inputs.options import Option
from app.problems.spatial_mesh import space_dimension
from meshes.grading import TimeAxis, slab_nodes, small_first_element, time_nodes

PROG = "/usr/bin/python3 -m app.wave"
STEPPERS = ("newmark", "gauss")  # the time-stepping baselines
# the variables an expression may use: the widest set here (three space dimensions), the
# set of the run's dimension after the merge (:func:`expression_variables`)
SPACE, SPACE_TIME = ("x", "y", "z"), ("x", "y", "z", "t")
VARIABLES_1D = {"u0": ("x",), "v0": ("x",), "force": ("x", "t"), "exact": ("x", "t"),
                "left": ("t",), "right": ("t",)}
STABILIZATIONS = ("none", "projection")
DT_FIRST = 0.01  # the first time element of the paper's method (its example 5)

OPTIONS = [
    Option("length", "float", "length L of the x-interval [0, L]", 20.0, minimum=0.0,
           smallest=SMALLEST),
    Option("height", "float", "height H: two space dimensions, the rectangle [0, L] x [0, H] "
                              "(needs --ny)", minimum=0.0, smallest=SMALLEST),
    Option("alpha", "float", "wave speed a (for custom forms: its largest value)", 1.0,
           minimum=0.0, smallest=SMALLEST),
    Option("nx", "int", "number of elements in x", 20, minimum=1, exclusive_minimum=False),
    Option("ny", "int", "number of elements in y (with --height; no default)", minimum=1,
           exclusive_minimum=False),
    Option("depth", "float", "depth D: three space dimensions, the box [0, L] x [0, H] x "
                             "[0, D] of hexahedra (needs --height, --ny and --nz; the tensor "
                             "path, auto's, or --method newmark or gauss)", minimum=0.0,
           smallest=SMALLEST),
    Option("nz", "int", "number of elements in z (with --depth; no default)", minimum=1,
           exclusive_minimum=False),
    Option("degree", "choice", "degree k of the Q_k elements (x and t)", 1, choices=(1, 2, 3)),
    Option("t_end", "float", "final time T", 50.01, minimum=0.0, smallest=SMALLEST),
    Option("elements", "int", "number of time elements", 51, minimum=1,
           exclusive_minimum=False),
    Option("dt_first", "float", "size of the first time element (SFD; default: 0.01, with "
                                "--stabilization projection h^2/T, h the other elements' size)",
           minimum=0.0, smallest=SMALLEST),
    Option("dt_second", "float", "size of the second time element", minimum=0.0,
           smallest=SMALLEST),
    Option("dt_last", "float", "size of the last time element", minimum=0.0,
           smallest=SMALLEST),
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
    Option("front", "bc", "side z = 0 (3D): free, or the displacement in x, y, z, t", "free",
           variables=SPACE_TIME, metavar="free|EXPR"),
    Option("back", "bc", "side z = D (3D): free, or the displacement in x, y, z, t", "free",
           variables=SPACE_TIME, metavar="free|EXPR"),
    Option("mesh", "input", "a Gmsh .msh file of first-order quadrilaterals (any method), "
                            "or triangles, tetrahedra or hexahedra (--assembly tensor, "
                            "--method newmark or gauss): the spatial domain, in place of "
                            "--length, --height, --depth, --nx, --ny, --nz and the sides",
           metavar="FILE.msh"),
    Option("boundary", "bcs", "NAME=free|EXPR(x,y,t): the displacement on a named boundary "
                              "part (a physical group of --mesh, or a side of the rectangle: "
                              "left, right, bottom, top), repeatable; parts not named are free",
           variables=SPACE_TIME, metavar="NAME=free|EXPR"),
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
                             "over time as FILE-series.xdmf + .h5, for ParaView (slabs "
                             "too: the field written slab by slab)",
           metavar="FILE.xdmf"),
    Option("vtx", "output", "the Q_k field at its own degree as an ADIOS2 FILE.bp folder "
                            "(DOLFINx 0.7 and newer: Debian 13)", metavar="FILE.bp"),
    Option("final_csv", "output", "x,u,v (2D: x,y,u,v, sorted by y, then x; 3D: x,y,z,u,v, "
                                  "sorted by z, then y, then x) at t = T, every DOF on the "
                                  "final facet",
           metavar="FILE"),
    Option("probe", "texts", "a point x0 of the domain where u(x0, t) is written at every "
                             "time level to --probe-csv (repeatable; --assembly tensor, "
                             "--method newmark or gauss, or the space-time path without slabs)",
           metavar="X[,Y[,Z]]"),
    Option("probe_csv", "output", "t and u at each --probe point (a column each, u(x=..)), one "
                                  "row per time level", metavar="FILE"),
    Option("energy", "output", "t, kinetic = 1/2 v'Mv, potential = 1/2 u'Ku and energy (their "
                               "sum), M and K the assembled spatial mass and stiffness (every "
                               "DOF), at every time level; v is u_h' at the level (PWR: the "
                               "derivative of the element's polynomial, the element ending "
                               "there), the stepper's v for newmark and gauss (--assembly "
                               "tensor, --method newmark or gauss)", metavar="FILE"),
    Option("checkpoint", "output", "the final state as JSON for --restart: t, and per DOF "
                                   "position u, v and (PWR) the weak hand-off's reaction r "
                                   "(--assembly tensor, --method newmark or gauss)",
           metavar="FILE"),
    Option("restart", "input", "continue a run from its --checkpoint FILE: from its t to "
                               "--t-end in --elements elements (equal unless --dt-first, "
                               "--dt-second, --dt-last say otherwise), the same discrete "
                               "solution as one run (same method, degree, stabilization)",
           metavar="FILE"),
    Option("u0_file", "input", "u0 from the u column of a CSV with the columns of "
                               "--final-csv, one row per DOF position of the mesh (in place "
                               "of --u0; --assembly tensor, --method newmark or gauss)",
           metavar="FILE"),
    Option("v0_file", "input", "v0 from the v column of such a CSV (in place of --v0)",
           metavar="FILE"),
    Option("json", "output", "summary: dofs, ranks, errors, stability ratio, timings",
           metavar="FILE"),
    Option("plot", "output", "PNG: the (x, t) field and the final profile (2D: snapshots of "
                             "u(x, y), u and the error at T; a mesh file: u and the error "
                             "at T on its cells)", metavar="FILE"),
    Option("solver", "choice", "spatial solver: direct (mumps, superlu_dist, petsc) or amg "
                               "(CG + AMG; PRESB for complex shifts; --method newmark or "
                               "gauss, --assembly tensor). Default: mumps for the "
                               "space-time path; for newmark, gauss and tensor petsc on one "
                               "rank (mumps on several, and in 3D from 2000 spatial DOFs), "
                               "amg from 250000 spatial DOFs (docs/solvers.md)",
           choices=("mumps", "superlu_dist", "petsc", "amg")),
    Option("solver_rtol", "float", "relative residual an amg answer must reach (below 1)",
           1e-10, minimum=0.0, maximum=1.0),
    Option("petsc_option", "pairs", "extra PETSc option for the solver (repeatable)"),
    Option("slabs", "int", "solve in this many slabs along t, one after another",
           minimum=1, exclusive_minimum=False),
    Option("slab_length", "float", "solve in slabs of about this duration", minimum=0.0,
           smallest=SMALLEST),
    Option("slab_dt_first", "float", "first element of every slab (regrades each slab)",
           minimum=0.0, smallest=SMALLEST),
    Option("slab_dt_last", "float", "last element of every slab (regrades each slab)",
           minimum=0.0, smallest=SMALLEST),
    Option("handoff", "choice", "how a slab takes over from the one before: weak (the "
                                "whole-domain equations), residual (consistent velocity) or "
                                "derivative (u_t, the paper's)", "weak",
           choices=("weak", "residual", "derivative")),
    Option("slab_rebuild", "flag", "build every slab's system anew instead of reusing it"),
    Option("adapt", "flag", "graded meshes, a new one where the wave needs it (the "
                            "interval, the rectangle or the box; the tensor path, or in 1D "
                            "also --assembly spacetime; with --slabs or --slab-length): "
                            "--nx (--ny, --nz) cells where the wave is, coarse cells "
                            "elsewhere (docs/adaptive-slabs.md)"),
    Option("adapt_coarse", "int", "with --adapt: a coarse cell spans this many --nx cells "
                                   "(in 2D a power of two dividing --nx and --ny)", 8,
           minimum=1, exclusive_minimum=False),
    Option("adapt_threshold", "float", "with --adapt: fine where |u| + |v|/a reaches this "
                                       "fraction of its maximum (0: everywhere), widened by "
                                       "--adapt-margin and a slab's travel", 1e-4,
           minimum=0.0, exclusive_minimum=False, maximum=1.0, exclusive_maximum=False),
    Option("adapt_margin", "float", "with --adapt: a new mesh is fine this many coarse "
                                    "cells beyond where the wave is, and serves until the "
                                    "wave would leave it within a slab", 8.0, minimum=0.0,
           exclusive_minimum=False),
    Option("adapt_every", "int", "with --adapt: the most slabs one mesh serves (default: as "
                                 "long as the wave stays in its fine zone)", minimum=1,
           exclusive_minimum=False),
    Option("adapt_cells", "choice", "with --adapt on the rectangle: graded meshes of "
                                    "quadrilaterals (products of graded point sets in x "
                                    "and y, nested in the fine grid) or of triangles (the "
                                    "marked blocks refined)", None,
           choices=("quadrilateral", "triangle")),
    Option("adapt_transfer", "choice", "with --adapt: u and v onto a new mesh by L2 "
                                       "projection (the default, measured the better in "
                                       "1D) or interpolation (triangles' only); exact "
                                       "either way where the new mesh is the finer",
           None, choices=("project", "interpolate")),
    Option("method", "choice", "pwr, or a baseline, P_k in x (2D: Q_k in x, y) and time steps "
                               "through the vertices of the time axis: newmark, or gauss "
                               "(Gauss-Legendre)",
           "pwr", choices=("pwr", "newmark", "gauss")),
    Option("assembly", "choice", "how PWR is assembled: spacetime (the (x, t) mesh), tensor "
                                 "(the semi-discrete system, one time element after another, "
                                 "decoupled in time), or auto: tensor wherever the problem "
                                 "separates (the built-in form, no --mesh of quadrilaterals, "
                                 "--slabs, --petsc-option, or --handoff other than weak) or "
                                 "only the tensor path runs the rest (the box, other mesh "
                                 "files, --energy, --checkpoint, --restart, --solver amg, ...)",
           "auto",
           choices=("auto", "spacetime", "tensor")),
    Option("stages", "choice", "stages s of --method gauss (order 2s; default: the degree)",
           choices=(1, 2, 3)),
    Option("newmark_beta", "float", "Newmark beta", 0.25, minimum=0.0,
           exclusive_minimum=False),
    Option("newmark_gamma", "float", "Newmark gamma", 0.5, minimum=0.0,
           exclusive_minimum=False),
    Option("window", "text", "solve the later elements in windows of this many, all at "
                             "once (ParaDiag: the alpha-circulant preconditioner, an FFT over "
                             "the window and independent shifted element solves), or 'all': "
                             "every equal later element in one window (docs/time-parallel.md)",
           metavar="W|all"),
    Option("alpha_circulant", "float", "with --window: alpha of the alpha-circulant "
                                       "preconditioner, in (0, 1)", 1e-8, minimum=0.0,
           maximum=1.0),
    Option("window_solver", "choice", "with --window: its own iteration, or ksp: PETSc's KSP "
                                    "on the same operator and preconditioner (options "
                                    "prefix window_, e.g. PETSC_OPTIONS='-window_ksp_type "
                                    "fgmres -window_ksp_monitor')", "own",
           choices=("own", "ksp")),
    Option("time_ranks", "int", "split the ranks into this many groups in time, each of "
                                "(ranks / this) ranks in space, which share every window's "
                                "elements and solves (without --window: windows of 4 "
                                "elements a group)", 1, minimum=1, exclusive_minimum=False),
    Option("time_rtol", "float", "with --window: the all-at-once residual, relative to the "
                                 "window's right-hand side, that ends its iteration", 1e-12,
           minimum=0.0, maximum=1.0),
    Option("allow_unstable", "flag", "solve even where the time axis is unstable"),
    Option("allow_large", "flag", "run even where the memory or time estimate exceeds this "
                                  "machine"),
    Option("overwrite", "flag", "replace existing output files"),
    Option("quiet", "flag", "print nothing but errors"),
]


def slab_mode(values):
    """Whether the run goes in slabs (--slabs or --slab-length)."""
    return values["slabs"] is not None or values["slab_length"] is not None


def first_element(values):
    """--dt-first, or its default: 0.01, or h^2/T for a stabilized run (docs/method.md);
    after --restart none (equal elements).

    Without a small first element the stabilized method imposes the initial velocity badly.
    """
    if values["dt_first"] is not None or values.get("restart"):
        return values["dt_first"]  # a restart has no penalized first element to shorten
    if values["stabilization"] == "projection":
        return small_first_element(values["t_end"], values["elements"], values["dt_second"],
                                   values["dt_last"])
    return DT_FIRST


def build_time_axis(values):
    """The run's time axis (and its slabs) from the options: made once, handed down."""
    nodes = time_nodes(values["t_end"], values["elements"], first_element(values),
                       values["dt_second"], values["dt_last"], values.get("t_start", 0.0))
    if values["slabs"] is not None and values["slab_length"] is not None:
        raise InputError("slab_length", "give --slabs or --slab-length, not both")
    if slab_mode(values):
        return TimeAxis.in_slabs(slab_nodes(nodes, values["slabs"], values["slab_length"],
                                            values["slab_dt_first"], values["slab_dt_last"]))
    for key in ("slab_dt_first", "slab_dt_last"):
        if values[key] is not None:
            raise InputError(key, "needs --slabs or --slab-length")
    return TimeAxis(nodes)


def expression_variables(values):
    """The variables each expression option may use in the run's dimension: x (and t) in
    one space dimension, x, y (and t) in two, x, y, z (and t) in three (the options' own)."""
    dimension = space_dimension(values)
    if dimension == 1:
        return VARIABLES_1D
    space = SPACE[:dimension]
    return {option.key: space + (("t",) if "t" in option.variables else ())
            for option in OPTIONS if option.variables}


def element_sizes(values):
    """h_x (and h_y, h_z in two and three space dimensions) of the spatial elements."""
    sizes = [values["length"] / values["nx"]]
    if values["height"] is not None:
        sizes.append(values["height"] / values["ny"])
    if values.get("depth") is not None:
        sizes.append(values["depth"] / values["nz"])
    for key, side, size in zip(("nx", "ny", "nz"), ("length", "height", "depth"), sizes):
        if size < SMALLEST:  # the options bound the lengths, not their ratio to --nx/--ny
            raise InputError(key, f"{values[key]} elements make h = {size:g}, below "
                                  f"{SMALLEST:g}: 1/h^2 leaves the double range; use fewer "
                                  f"or a larger --{side}")
    return sizes


def output_files(values):
    """Every file the run would write, by option key (XDMF: HDF5 first, XDMF last)."""
    files = {key: [values[key]] for key in ("final_csv", "json", "plot", "vtx", "probe_csv",
                                            "energy", "checkpoint") if values.get(key)}
    if values["xdmf"]:  # in slabs too: the field written slab by slab (app/io/series.py)
        stem = values["xdmf"][:-len(".xdmf")]
        files["xdmf"] = [stem + ".h5", values["xdmf"]] if values.get("adapt") else \
            [stem + ".h5", values["xdmf"], stem + "-series.h5", stem + "-series.xdmf"]
    return files
