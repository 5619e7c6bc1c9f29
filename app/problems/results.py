"""What a wave run hands to its outputs, whichever method made it: one result type.

The whole-domain solve, the slabs and the time-stepping baselines all return a
:class:`WaveResult`. Its report starts with the same header (:func:`report_header`) and, with
an exact solution, carries the same final-error block (:func:`add_final_errors`), so the
JSON of every method has the same keys where they mean the same thing.
"""

from dataclasses import dataclass

import numpy as np

from app.common.timing import Phases
from app.problems.spatial_mesh import cell_count

__all__ = ["PlotSamples", "WaveResult", "add_final_errors", "exact_at", "plot_levels",
           "report_header", "stability_note", "vertex_positions"]

PLOT_ROWS = 600  # at most about this many time levels in a plot of (x, t)
SNAPSHOTS = 6    # panels of u(x, y) in a plot of a rectangle


@dataclass
class WaveResult:
    """A finished wave run: the report and what the outputs draw and write.

    ``x_levels`` (the spatial positions: x, or (x, y) points in two space dimensions, see
    :func:`app.problems.wave_problem.spatial_positions`), ``u_final`` (one row) and ``v_final`` live
    on rank 0 (None or empty
    elsewhere); ``grid`` and ``solution`` exist for a whole-domain solve only (the field
    output; the tensor path's from its levels, its series written as it ran:
    ``series_written``), ``plot_field`` (t, field) when a plot was asked for: the field at the time
    levels of :func:`plot_levels`, on rank 0.
    """

    report: dict
    timings: Phases
    x_levels: np.ndarray | None
    u_final: np.ndarray | None
    v_final: np.ndarray | None
    exact: object = None
    plot_field: tuple | None = None
    grid: object = None
    solution: object = None
    files: object = None  # the run's staged outputs (app.io.output.RunFiles), set by the CLI
    series_written: bool = False  # the u(x) series already written during the run
    levels: np.ndarray | None = None  # the time levels the run passed (every rank)
    monitored: dict | None = None  # app.problems.monitor.LevelMonitor.finish(): probes, energy
    reaction: np.ndarray | None = None  # PWR's weak hand-off at T, as u_final (rank 0)
    u: object = None  # u and v at T as DOLFINx Functions on the spatial space
    v: object = None
    meshes: list | None = None  # --adapt: (start, end, vertices) of each graded mesh


def report_header(values: dict, comm, method: str, dofs: int, elements: int,
                  t_end: float) -> dict:
    """The keys every wave report starts with (with ny and height on a rectangle; mesh and
    cells in place of nx and length for a mesh file)."""
    report = {"problem": "wave", "method": method, "scene": values["scene"],
              "dofs": int(dofs), "ranks": comm.size, "degree": values["degree"],
              "nx": values["nx"], "length": values["length"], "elements": int(elements),
              "t_end": float(t_end), "alpha": values["alpha"]}
    if values.get("mesh") is not None:  # the mesh file in place of the rectangle's sizes

        del report["nx"], report["length"]
        report.update(mesh=values["mesh"], cells=cell_count(values))
    elif values.get("height") is not None:
        report.update(ny=values["ny"], height=values["height"])
    return report


def exact_at(exact, positions: np.ndarray, t):
    """The exact solution at spatial positions: x values (n,), or (x, y (, z)) points
    (n, 2 or 3)."""
    if positions.ndim == 1:
        return exact(positions, t)
    return exact(positions[:, 0], t, **dict(zip("yz", positions[:, 1:].T)))


def vertex_positions(positions: np.ndarray, degree: int) -> np.ndarray:
    """Which positions of a Q_k grid are element vertices: those whose node line in every
    direction is a multiple of the degree."""
    if positions.ndim == 1:
        return np.arange(len(positions)) % degree == 0
    vertex = np.ones(len(positions), dtype=bool)
    for column in positions.T:
        vertex &= np.unique(column, return_inverse=True)[1].ravel() % degree == 0
    return vertex


# what each error key of a report is (the JSON's ``error_notes``; docs/outputs.md)
ERROR_NOTES = {
    "max_error_final": "absolute: max |u_h - u| at t = T over every spatial node",
    "max_error_final_vertices": "absolute: max |u_h - u| at t = T over the element vertices",
    "max_error_final_v": "absolute: max |v_h - v| at t = T over every spatial node, v_h the "
                         "discrete u_t (a degree lower than u_h), v = u_t of the exact "
                         "solution (a fourth-order difference in t)",
    "relative_error_final": "max_error_final / max |u| at t = T over the same nodes",
    "relative_error_final_v": "max_error_final_v / max |v| at t = T over the same nodes "
                              "(null where max |v| is below 1e-10 max |u|)",
    "l2_error": "absolute: ||u_h - u|| in L2 of the space-time domain (space x [t0, T])",
}
V_STEP = 1e-4  # the exact v's difference step in t, relative to max(1, |T|)
V_FLOOR = 1e-10  # below this much of max |u| at T the exact v has no scale (null)


def exact_rate(exact, positions: np.ndarray, t: float) -> np.ndarray:
    """u_t of the exact solution at the positions: the fourth-order central difference
    (error h^4 |u^(5)| / 30 and round-off 1e-16 |u| / h, about 1e-12 relative at h = 1e-4)."""
    h = V_STEP * max(1.0, abs(t))
    return (8.0 * (exact_at(exact, positions, t + h) - exact_at(exact, positions, t - h))
            - (exact_at(exact, positions, t + 2 * h) - exact_at(exact, positions, t - 2 * h))
            ) / (12.0 * h)


def add_final_errors(report: dict, comm, exact, x_levels, u_final, t_end: float,
                     degree: int, l2_error: float, vertices=None, v_final=None) -> None:
    """The error block (:data:`ERROR_NOTES`): max |u_h - u| at T over every node and over
    the vertices, with ``v_final`` max |v_h - v| at T, each also relative to the exact
    solution's largest value there, and the space-time L2 error. ``u_final`` and
    ``v_final`` are on rank 0 (collective); ``vertices`` marks the positions that are
    vertices where they are no tensor grid (a mesh file)."""
    errors = None
    if comm.rank == 0:
        u_exact = exact_at(exact, x_levels, t_end)
        error = np.abs(u_final[0] - u_exact)
        if vertices is None:
            vertices = vertex_positions(x_levels, degree)
        errors = {"max_error_final": float(error.max()),
                  "max_error_final_vertices": float(error[vertices].max()),
                  "relative_error_final": _relative(error, u_exact)}
        if v_final is not None and np.shape(v_final) == np.shape(u_exact):
            v_exact = exact_rate(exact, x_levels, t_end)
            v_error = np.abs(v_final - v_exact)
            # v has no scale of its own where it vanishes at T (a turning point)
            floor = V_FLOOR * float(np.abs(u_exact).max(initial=0.0))
            errors.update(max_error_final_v=float(v_error.max()),
                          relative_error_final_v=_relative(v_error, v_exact, floor))
    report.update(comm.bcast(errors))
    report["l2_error"] = float(l2_error)
    report["error_notes"] = {key: note for key, note in ERROR_NOTES.items() if key in report}


def _relative(error: np.ndarray, exact: np.ndarray, floor: float = 0.0) -> float | None:
    """max error / max |exact| (None where max |exact| is not above ``floor``)."""
    scale = float(np.abs(exact).max(initial=0.0))
    return float(error.max()) / scale if scale > floor else None


def stability_note(figures: dict) -> str:
    """"stability ratio 0.800", or "projection-stabilized" for a run with no time limit."""
    ratio = figures.get("stability_ratio")
    note = "projection-stabilized" if figures.get("stabilization") == "projection" else ""
    if ratio is not None:
        note += (", " if note else "") + f"stability ratio {ratio:.3f}"
    return note


def plot_levels(t_levels: np.ndarray, dimension: int) -> np.ndarray:
    """The time levels a plot draws, by index: every level up to about PLOT_ROWS of them
    for the (x, t) colour map; in two space dimensions SNAPSHOTS levels, the first, the
    last, and those nearest to equal steps in t between them (a graded axis has a short
    first element: steps in t, not in levels)."""
    count = len(t_levels)
    if dimension == 1:
        return np.arange(0, count, max(1, (count - 1) // PLOT_ROWS))
    targets = np.linspace(t_levels[0], t_levels[-1], SNAPSHOTS)
    return np.unique(np.abs(t_levels[None, :] - targets[:, None]).argmin(axis=1))


class PlotSamples:
    """The time levels a plot draws (:func:`app.problems.results.plot_levels` of the whole axis),
    gathered slab by slab (the tensor path: element by element) on rank 0."""

    def __init__(self, t_levels, dimension):
        self.wanted = plot_levels(t_levels, dimension)
        self.times, self.rows, self.offset = [], [], 0

    def add(self, grid, first):
        """The kept levels of one slab (a later slab's first level is the last one's end)."""
        levels = np.arange(0 if first else 1, grid.shape[0])
        keep = levels[np.isin(levels + self.offset, self.wanted)]
        self.offset += grid.shape[0] - 1
        self.rows.append(grid.rows(keep))
        self.times.append(grid.t_levels[keep])

    def field(self):
        """(t, field) of every kept level."""
        return np.concatenate(self.times), np.concatenate(self.rows)
