"""The wave problem solved on its whole space-time domain at once: one mesh, one solve.

One prismatic Q_k mesh of Omega x [0, T], one PWR weak form (forms/wave.py, or a user's
own) with the initial velocity as a penalty at t = T, one monolithic PETSc solve
(:func:`run_whole_domain`), then the measures of app/problems/results.py. The slabs
(app/spacetime/slabs.py) build each of their domains as it does (app/spacetime/system.py:
:func:`~app.spacetime.system.build_spacetime`).
"""

import numpy as np

from app.algebra.solver import choose_solver
from app.common.compat import DOLFINX_VERSION
from app.common.timing import Phases
from app.problems.results import (
    WaveResult,
    add_final_errors,
    plot_levels,
    report_header,
    stability_note,
)
from app.problems.spatial_mesh import vertex_mask
from app.problems.wave_problem import (
    SPACE_NAMES,
    WaveProblem,
    peak_rss_mb,
    spacetime_l2_error,
    spatial_cells,
    spatial_positions,
)
from app.spacetime.grid import NodalGrid, element_rate
from app.spacetime.system import build_spacetime, compile_pwr_forms, solve_pwr

__all__ = ["initial_velocity_error", "run_whole_domain",
           "solve_whole_domain"]


def solve_whole_domain(values: dict, t_nodes, comm, timings: Phases, variant=None) -> tuple:
    """Mesh, forms, bcs and the one monolithic solve; returns (problem, solution, columns)."""
    with timings("mesh"):
        problem, bcs, columns, ufl_forms = build_spacetime(values, comm, t_nodes, variant)
    with timings("compile"):
        compiled = compile_pwr_forms(ufl_forms)
    uh = solve_pwr(problem.V, compiled, bcs, columns, timings,
                   choose_solver(values["solver"], comm.size), values["petsc_option"])
    uh.name = "u"
    return problem, uh, columns


def run_whole_domain(values, axis, stability, comm, variant=None) -> WaveResult:
    """Solve on the whole domain at once and measure; returns the run's WaveResult."""
    timings = Phases(comm, echo=not values["quiet"])
    k, t_nodes = values["degree"], axis.nodes
    timings.say(f"PWR wave: Q{k} on {spatial_cells(values)} x {axis.elements} elements, "
                f"eps = {values['eps']:g}, {comm.size} rank(s), {stability_note(stability)}")
    problem, uh, columns = solve_whole_domain(values, t_nodes, comm, timings, variant)
    with timings("postprocess"):
        grid = NodalGrid(uh, columns)
        x_levels = spatial_positions(columns)
        u_final = grid.rows([grid.shape[0] - 1])
        report = report_header(values, comm, "pwr", columns.size, axis.elements, axis.t_end)
        report.update(eps=values["eps"], **stability)
        exact = type(problem).exact_solution(values)
        v_final = grid.final_rate(k)
        if exact is not None:
            add_final_errors(report, comm, exact, x_levels, u_final, axis.t_end, k,
                             spacetime_l2_error(problem, exact)(uh),
                             vertices=vertex_mask(values, x_levels), v_final=v_final)
        report["v0_error"] = initial_velocity_error(problem, grid)
        report["peak_rss_mb"] = peak_rss_mb(comm)
        report["dolfinx"] = DOLFINX_VERSION
        result = WaveResult(report, timings, x_levels, u_final, v_final, exact,
                            plot_field(grid) if values["plot"] else None, grid, uh)
    return result


def initial_velocity_error(problem: WaveProblem, grid) -> float:
    """max_x |u_h,t(x, t0) - v0(x)|: how well the penalty imposed the initial velocity."""
    rate = element_rate(grid.columns, grid.vec, problem.values["degree"], first=True)
    d = grid.points.shape[1]
    points = {name: grid.points[:, i] for i, name in enumerate(SPACE_NAMES[:d])}
    return float(np.abs(rate - problem.initial_velocity_at(points)).max())


def plot_field(grid) -> tuple | None:
    """The field at the time levels a plot draws (:func:`app.problems.results.plot_levels`), on
    rank 0: (t, values), the DOF values themselves."""
    rows = plot_levels(grid.t_levels, grid.points.shape[1])
    field = grid.rows(rows)
    return (grid.t_levels[rows], field) if grid.comm.rank == 0 else None
