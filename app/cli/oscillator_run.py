"""PWR time finite elements for ``M u'' + C u' + K u = f(t)``: the paper's examples 1-4.

    /usr/bin/python3 -m app.oscillator --scene fig5-cubic --plot fig5c.png
    /usr/bin/python3 -m app.oscillator --m 1 --c 0.3 --k 1 --u0 0 --v0 1 --degree 2 \\
        --t-end 42.2 --elements 22 --dt-first 0.2 --newmark-dt 1 --gauss-dt 1 --json out.json

/usr/bin/python3 is Debian's interpreter, the one that sees DOLFINx. The whole time axis is
one finite element mesh and one linear solve; the initial velocity
enters as a penalty at the final time (paper eq. 7).
"""

import sys
import time

import numpy as np

from app.checks.growth import check_ode_growth
from app.checks.guards import check_ode_data, check_ode_dofs, check_size, ode_budget
from app.checks.stability import (
    check_force_resolution,
    check_newmark,
    check_stability,
    ode_max_frequency,
)
from app.common.errors import SMALLEST, InputError, SolveError
from app.common.launch import ranks_on_this_machine
from app.common.timing import Phases, warn_initial_velocity
from app.inputs.expression_tree import GeneratorTooLarge
from app.inputs.options import Option, convert, load_scene, resolve
from app.io.output import RunFiles, write_csv, write_report
from app.io.output_checks import check_run_files
from app.io.plots import plot_time_history
from app.problems.exact import free_vibration_period, linear_ode_solution
from meshes.grading import small_first_element, time_nodes

PROG = "/usr/bin/python3 -m app.oscillator"

OPTIONS = [
    Option("m", "matrix", "mass m (a scene or --system may give a matrix M)", 1.0,
           smallest=SMALLEST),
    Option("c", "matrix", "damping c (or matrix C)", 0.0, smallest=SMALLEST),
    Option("k", "matrix", "stiffness k (or matrix K)", 1.0, smallest=SMALLEST),
    Option("u0", "vector", "initial displacement", 1.0),
    Option("v0", "vector", "initial velocity", 0.0),
    Option("system", "input", "TOML file with the matrices m, c, k, the vectors u0, v0 and "
                              "optionally force (a list of expressions, one per DOF)",
           metavar="FILE"),
    Option("force", "exprs", "force f(t): + - * / **, sin cos tan exp log sqrt abs, pi, t",
           "0", variables=("t",), metavar="EXPR"),
    Option("degree", "choice", "Lagrange degree of the time elements", 2, choices=(1, 2, 3)),
    Option("t_end", "float", "final time (numbers or expressions such as 11*pi)", 10.0,
           minimum=0.0, smallest=SMALLEST),
    Option("elements", "int", "number of time elements", 20, minimum=1,
           exclusive_minimum=False),
    Option("dt_first", "float", "size of the first element (SFD: smaller than the rest; "
                                "default: equal elements, with --stabilization projection "
                                "h^2/T, h the other elements' size)", minimum=0.0,
           smallest=SMALLEST),
    Option("dt_second", "float", "size of the second element", minimum=0.0, smallest=SMALLEST),
    Option("dt_last", "float", "size of the last element", minimum=0.0, smallest=SMALLEST),
    Option("eps", "float", "penalty parameter epsilon (1/eps must stay far from overflow)",
           1e-8, minimum=1e-100, exclusive_minimum=False),
    Option("stabilization", "choice", "none (the paper's method), or projection: the K term "
                                      "projected in t, stable for any time element", "none",
           choices=("none", "projection")),
    Option("penalty", "choice", "penalty weight W: identity (paper) or the mass matrix",
           "identity", choices=("identity", "mass")),
    Option("newmark_dt", "float", "also run the Newmark baseline with this step", minimum=0.0,
           metavar="DT", smallest=SMALLEST),
    Option("newmark_beta", "float", "Newmark beta", 0.25, minimum=0.0,
           exclusive_minimum=False),
    Option("newmark_gamma", "float", "Newmark gamma", 0.5, minimum=0.0,
           exclusive_minimum=False),
    Option("gauss_dt", "float", "also run the Gauss-Legendre baseline with this step",
           minimum=0.0, metavar="DT", smallest=SMALLEST),
    Option("gauss_stages", "choice", "stages s of the Gauss-Legendre baseline (order 2s; "
                                     "default: the degree)", choices=(1, 2, 3)),
    Option("solver", "choice", "direct solver", "mumps",
           choices=("mumps", "superlu_dist", "petsc")),
    Option("petsc_option", "pairs", "extra PETSc option for the solver (repeatable)"),
    Option("csv", "output", "nodal solution: t,u,v[,exact] (systems: u0..,v0..,exact0..)",
           metavar="FILE"),
    Option("json", "output", "summary: dofs, errors, period ratio, timings", metavar="FILE"),
    Option("plot", "output", "PNG of the solution against the exact one and Newmark",
           metavar="FILE"),
    Option("allow_unstable", "flag", "solve even where the time axis is unstable or does not "
                                     "resolve the force"),
    Option("allow_large", "flag", "run even where the memory or time estimate exceeds this "
                                  "machine"),
    Option("overwrite", "flag", "replace existing output files"),
    Option("quiet", "flag", "print nothing but errors"),
]
OUTPUTS = ("csv", "json", "plot")
SYSTEM_KEYS = ("m", "c", "k", "u0", "v0", "force")


def build_problem(values):
    """The Oscillator of the resolved options (a --system file replaces m, c, k, u0, v0, force)."""
    # deferred: loads MPI
    from app.spacetime.ode import Oscillator

    data = {key: values[key] for key in SYSTEM_KEYS}
    if values["system"] is not None:
        table = {o.key: o for o in OPTIONS}
        system = load_scene(values["system"], key="system")
        for key, value in system.items():
            if key not in SYSTEM_KEYS:
                raise InputError("system", f"unknown key {key!r} in {values['system']} "
                                           f"(allowed: {', '.join(SYSTEM_KEYS)})")
            data[key] = convert(table[key], value, from_scene=True)
    for key in ("m", "c", "k"):
        if len({len(row) for row in data[key]}) > 1:
            raise InputError(key, "the rows of the matrix have different lengths")
    matrices = {key: np.array(data[key], dtype=float) for key in ("m", "c", "k")}
    vectors = {key: np.array(data[key], dtype=float) for key in ("u0", "v0")}
    n = max([len(x) for x in matrices.values()] + [len(x) for x in vectors.values()])
    for key, X in matrices.items():
        if X.shape == (1, 1) and n > 1:
            matrices[key] = X[0, 0] * np.eye(n)  # a number stands for number * identity
        elif X.shape != (n, n):
            raise InputError(key, f"must be a number or a square {n} x {n} matrix, got shape "
                                  f"{X.shape}")
    for key, x in vectors.items():
        if x.shape == (1,) and n > 1:
            vectors[key] = np.full(n, x[0])
        elif x.shape != (n,):
            raise InputError(key, f"must have {n} entries, one per DOF, got {len(x)}")
    M, C, K = matrices["m"], matrices["c"], matrices["k"]
    if not np.allclose(M, M.T) or np.any(np.linalg.eigvalsh((M + M.T) / 2) <= 0):
        raise InputError("m", "the mass must be positive (a symmetric positive definite matrix)")
    u0, v0 = vectors["u0"], vectors["v0"]
    forces = data["force"]
    if len(forces) == 1 and n > 1 and forces[0].is_zero():
        forces = forces * n
    if len(forces) != n:
        raise InputError("force", f"needs {n} expressions, one per DOF, got {len(forces)}")
    return Oscillator(M, C, K, u0, v0, forces)


def check(values, comm_size=1, ranks_here=1):
    """Everything that can be checked before a mesh is made.

    Returns (problem, time nodes, stability ratio: None with --stabilization projection).
    A stabilized run given no first element gets h^2/T (docs/method.md).
    """
    problem = build_problem(values)
    check_ode_dofs(problem.n, values["allow_large"], "system" if values["system"] else "m")
    check_size(ode_budget(values, problem.n), ranks_here, comm_size, values["allow_large"])
    stabilized = values["stabilization"] == "projection"
    dt_first = values["dt_first"]
    if stabilized and dt_first is None:
        dt_first = small_first_element(values["t_end"], values["elements"],
                                       values["dt_second"], values["dt_last"])
    nodes = time_nodes(values["t_end"], values["elements"], dt_first, values["dt_second"],
                       values["dt_last"])
    w_max = ode_max_frequency(problem.M, problem.K)
    ratio = None  # the projection is stable for any time element
    if not stabilized:
        ratio = check_stability(
            w_max, nodes, values["degree"],
            {key: values[key] for key in ("dt_first", "dt_second", "dt_last")},
            values["allow_unstable"])
    check_force_resolution(problem.forces, nodes, values["degree"], values["allow_unstable"])
    for key in ("newmark_dt", "gauss_dt"):
        if values[key] is not None and values[key] > values["t_end"]:
            raise InputError(key, "is longer than the whole time domain")
    if values["gauss_stages"] is not None and values["gauss_dt"] is None:
        raise InputError("gauss_stages", "needs --gauss-dt")
    if values["newmark_dt"] is not None:
        check_newmark(values["newmark_beta"], values["newmark_gamma"], w_max,
                      values["newmark_dt"], allow_unstable=values["allow_unstable"])
    if comm_size > 1 and values["solver"] == "petsc":
        raise InputError("solver", "petsc runs on one process only; under mpirun use mumps "
                                   "or superlu_dist")
    if comm_size > values["elements"]:
        raise InputError("elements", f"{comm_size} ranks for {values['elements']} time "
                                     "elements: some ranks would have no element")
    check_run_files(values, OPTIONS, {key: [values[key]] for key in OUTPUTS if values[key]})
    check_ode_data(problem, nodes, values["degree"])
    return problem, nodes, ratio


FINE = np.linspace(0.0, 1.0, 41)  # reference points per element for errors, periods, plots


def solve_and_measure(values, problem, nodes, stability_ratio, comm):
    """Solve, measure against the exact solution, run the baseline; returns the results."""
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import DOLFINX_VERSION
    from app.spacetime.ode import period_ratio, solve_oscillator

    timings = Phases(comm, echo=not values["quiet"])
    degree, eps = values["degree"], values["eps"]
    stabilized = ", projection-stabilized" if values["stabilization"] == "projection" else ""
    timings.say(f"PWR: {problem.n} DOF system, {len(nodes) - 1} elements of degree {degree}"
                f"{stabilized}, eps = {eps:g}, {comm.size} rank(s)")
    solution = solve_oscillator(problem, nodes, degree, eps, values["penalty"], comm,
                                values["solver"], values["petsc_option"], timings,
                                values["stabilization"])

    check_ode_growth(values, nodes, problem, degree, stability_ratio, solution.end_state(),
                     comm)
    results = {"solution": solution, "timings": timings, "baseline": None}
    with timings("postprocess"):
        try:
            exact = linear_ode_solution(problem.M, problem.C, problem.K, problem.u0,
                                        problem.v0, problem.forces)
        except GeneratorTooLarge as err:  # the run goes on, without errors
            exact = None
            timings.say(f"no exact solution, no errors: the force's {err}")
        period = free_vibration_period(problem.M, problem.C, problem.K, problem.forces)
        t_fine, u_fine, _ = solution.sample(FINE)
        t_node, u_node, v_node = solution.nodes()
        u_end, v_end = solution.end_state()
        report = {
            "problem": "oscillator", "scene": values["scene"], "dofs": solution.dofs,
            "ranks": comm.size, "degree": degree, "eps": eps, "penalty": values["penalty"],
            "elements": len(nodes) - 1, "t_end": float(nodes[-1]),
            "stabilization": values["stabilization"], "dt_first": float(nodes[1] - nodes[0]),
            "stability_ratio": stability_ratio,
            "u_end": _plain(u_end), "v_end": _plain(v_end),
            "v0_error": float(np.abs(solution.sample(np.array([0.0]))[2][0]
                                     - problem.v0).max()),
        }
        if exact is not None:
            report.update(_errors(solution, exact, (t_fine, u_fine), (t_node, u_node),
                                  nodes[-1]))
        if period is not None:
            report["period_ratio"] = period_ratio(t_fine, u_fine[:, 0], period)
        if values["newmark_dt"] is not None:
            results["baseline"] = run_baseline(values, "newmark", problem, nodes[-1], exact,
                                               period, report)
        if values["gauss_dt"] is not None:
            results["gauss"] = run_baseline(values, "gauss", problem, nodes[-1], exact, period,
                                            report)
    report["dolfinx"] = DOLFINX_VERSION
    results.update(report=report, exact=exact, fine=(t_fine, u_fine),
                   nodes=(t_node, u_node, v_node))
    return results


def _errors(solution, exact, fine, at_nodes, t_end) -> dict:
    """The errors against the exact solution, absolute, the largest over the components:
    of u at the fine samples (also relative to the largest |u| there), the vertices and the
    nodes; u and v = u_h' at T (v a degree lower: the derivative of the degree-k u_h)."""
    (t_fine, u_fine), (t_node, u_node) = fine, at_nodes
    t_vertex, u_vertex = solution.vertices()
    u_end, v_end = solution.end_state()
    (u_exact,), (v_exact,) = exact(np.array([t_end]))
    error = float(np.abs(u_fine - exact(t_fine)[0]).max())
    scale = float(np.abs(exact(t_fine)[0]).max())
    return {"max_error": error,
            "max_vertex_error": float(np.abs(u_vertex - exact(t_vertex)[0]).max()),
            "max_node_error": float(np.abs(u_node - exact(t_node)[0]).max()),
            "u_end_exact": _plain(u_exact), "v_end_exact": _plain(v_exact),
            "error_u_end": float(np.abs(u_end - u_exact).max()),
            "error_v_end": float(np.abs(v_end - v_exact).max()),
            "relative_max_error": error / scale if scale > 0 else None}


def run_baseline(values, method, problem, t_end, exact, period, report):
    """A time-stepping baseline (newmark or gauss) on the same problem; adds its block of
    figures to the report under its name and returns its (t, u, v) at the steps."""
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    from app.baselines.newmark import hermite
    from app.spacetime.ode import period_ratio

    if method == "newmark":
        # deferred: loads DOLFINx, UFL, PETSc, MPI
        from app.baselines.newmark import newmark_ode

        dt = values["newmark_dt"]
        t, u, v = newmark_ode(problem, dt, t_end, values["newmark_beta"],
                              values["newmark_gamma"])
        summary = {"dt": dt, "beta": values["newmark_beta"], "gamma": values["newmark_gamma"]}
    else:
        # deferred: loads DOLFINx, UFL, PETSc, MPI
        from app.baselines.gauss import gauss_ode

        dt, stages = values["gauss_dt"], values["gauss_stages"] or values["degree"]
        t, u, v = gauss_ode(problem, dt, t_end, stages)
        summary = {"dt": dt, "stages": stages}
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v))):
        raise SolveError(f"the {method} solution has NaN or infinite entries")
    # steps of dt, the last one shortened to end at t_end (app.problems.stepping.march_ode)
    summary.update({"steps": len(t) - 1, "last_step": float(t[-1] - t[-2]),
                    "t_last": float(t[-1]), "u_last": _plain(u[-1]), "v_last": _plain(v[-1])})
    if exact is not None:
        u_exact, v_exact = exact(t)
        summary["max_step_error"] = float(np.abs(u - u_exact).max())
        summary["error_u_last"] = float(np.abs(u[-1] - u_exact[-1]).max())
        summary["error_v_last"] = float(np.abs(v[-1] - v_exact[-1]).max())
    if period is not None:
        t_fine = np.linspace(0.0, t[-1], 40 * len(t) + 1)
        summary["period_ratio"] = period_ratio(t_fine, hermite(t, u, v, t_fine)[:, 0], period)
    report[method] = summary
    return t, u, v


def write_outputs(values, problem, results, comm):
    """CSV, PNG and JSON, written by rank 0 into the staging folder, then put in place
    together (:class:`app.io.output.RunFiles`)."""
    timings, report, exact = results["timings"], results["report"], results["exact"]
    start = time.perf_counter()
    with timings("output"):
        files = results["files"]
        if comm.rank == 0:
            t, u, du = results["nodes"]
            if values["csv"]:
                n = problem.n
                names = ["u", "v"] if n == 1 else [f"u{i}" for i in range(n)] + \
                    [f"v{i}" for i in range(n)]
                columns = [t[:, None], u, du]
                if exact is not None:
                    names += ["exact"] if n == 1 else [f"exact{i}" for i in range(n)]
                    columns.append(exact(t)[0])
                write_csv(files.stage(values["csv"]), ["t"] + names, np.hstack(columns).tolist())
            if values["plot"]:
                plot(values, results, files.stage(values["plot"]))
            if values["json"]:
                write_report(files.stage(values["json"]), report, timings, start)
        files.commit()


def plot(values, results, path):
    """The paper-style time history: PWR, its nodes, exact and the Newmark baseline."""
    t_fine, u_fine = results["fine"]
    exact = results["exact"]
    exact_curve = (t_fine, exact(t_fine)[0]) if exact is not None else None
    newmark = None
    if results["baseline"] is not None:
        # deferred: loads DOLFINx, UFL, PETSc, MPI
        from app.baselines.newmark import hermite

        trapezoidal = values["newmark_beta"] == 0.25 and values["newmark_gamma"] == 0.5
        name = "trapezoidal rule" if trapezoidal else "Newmark"
        t_steps, u_steps, v_steps = results["baseline"]
        curve = np.linspace(0.0, t_fine[-1], 20 * len(t_steps) + 1)
        newmark = ((curve, hermite(t_steps, u_steps, v_steps, curve)), (t_steps, u_steps),
                   f"{name}, dt = {values['newmark_dt']:g}")
    t, u, _ = results["nodes"]
    title = (f"{values['scene'] or 'oscillator'}: {results['report']['elements']} elements of "
             f"degree {values['degree']}, eps = {values['eps']:g}")
    plot_time_history(path, title, (t_fine, u_fine), (t, u), exact_curve, newmark)


def _plain(x):
    """A 1-vector as a float, a longer one as a list (JSON-friendly)."""
    x = np.ravel(x)
    return float(x[0]) if x.size == 1 else [float(v) for v in x]


def execute(argv):
    """Resolve, check and solve, writing nothing; returns (values, problem, results)."""
    values = resolve(OPTIONS, [str(a) for a in argv], PROG, __doc__, "oscillator")
    # deferred: loads MPI
    from mpi4py import MPI  # after --help: starting MPI takes a third of a second

    comm = MPI.COMM_WORLD

    problem, nodes, ratio = check(values, comm.size, ranks_on_this_machine(comm))
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    from app.common.compat import quiet_logging  # DOLFINx is imported from here on
    from app.spacetime.system import release_petsc_garbage

    quiet_logging()
    release_petsc_garbage(comm)  # what earlier runs in this process left
    files = RunFiles({key: [values[key]] for key in OUTPUTS if values[key]}, comm,
                     values["overwrite"])
    with files.removed_on_failure():
        results = solve_and_measure(values, problem, nodes, ratio, comm)
    results["files"] = files
    return values, problem, results


def main(argv=None):
    values, problem, results = execute(sys.argv[1:] if argv is None else argv)
    # deferred: loads MPI
    from mpi4py import MPI

    with results["files"].removed_on_failure(), results["files"].writing():
        write_outputs(values, problem, results, MPI.COMM_WORLD)

    report, timings = results["report"], results["timings"]
    timings.summary()
    warn_initial_velocity(timings, report["v0_error"], report["eps"],
                          np.abs(report["v_end"]).max(initial=1.0))
    if "max_error" in report:
        timings.say(f"max error {report['max_error']:.3e}, at vertices "
                    f"{report['max_vertex_error']:.3e}")
    if report.get("period_ratio") is not None:
        timings.say(f"period ratio {report['period_ratio']:.5f}")
    return 0
