"""--adapt on the rectangle in quadrilaterals or in triangles (--adapt-cells;
docs/adaptive-slabs.md, "Quadrilaterals or triangles"): error, DOF-levels, remeshes, work
and peak memory against the uniform tensor run on the same fine grid.

Three long-domain cases: ``strip``, issue 31's plane pulse exp(-(x - 10)^2) moving right in a
50 x 2 strip (nx = 200, ny = 8, T = 30; d'Alembert's solution), and ``off-centre``, a round
pulse exp(-2((x - 8)^2 + (y - 3)^2)) at rest in a 48 x 8 rectangle (nx = 192, ny = 32,
T = 8; no closed form: the reference is the uniform Q3 run on the same grid, whose error is
far below Q2's, at the Q2 nodes by its Lagrange form); and ``bar``, the plane pulse
exp(-(x - 5)^2) moving right along a 40 x 1 x 1 bar of hexahedra (nx = 160, ny = nz = 4,
T = 12), where the product mesh is the only one. Q2, free sides, coarse cells of 4,
threshold 1e-4, the default remesh rule; each run at 80 % of its own stability limit (P2
triangles have a larger w_max than Q2 squares), one-element slabs and 8 slabs.
``from_uniform`` is the largest difference from the uniform Q2 run at T over its largest
|u| (the adaptivity's own error, where the discretizations are the same). Work is
bench.common.work_seconds (mesh, compile, assemble, hand-off, solve), the median of 5
in-process runs after a warm one; the peak RSS that of a fresh interpreter running the
configuration once (bench.adaptive.peak_rss_mb). Writes bench/results/adaptive_cells.csv
and .png; ``python -m bench.adaptive_cells plot`` draws the figure from the CSV.
"""

import csv
import sys

import numpy as np

from app.tensor.time_pencil import lagrange_table
from bench.adaptive import peak_rss_mb
from bench.common import QUICK, RESULTS, figure, work_seconds, write_rows

CASES = {
    "strip": {"args": ["--length", 50, "--height", 2, "--nx", 200, "--ny", 8,
                       "--u0", "exp(-(x - 10)**2)", "--v0", "2*(x - 10)*exp(-(x - 10)**2)",
                       "--t-end", 30],
              "exact": lambda x, t: np.exp(-(x - 10 - t) ** 2), "sizes": (0.25, 0.25),
              "t_end": 30.0},
    "off-centre": {"args": ["--length", 48, "--height", 8, "--nx", 192, "--ny", 32,
                            "--u0", "exp(-2*((x - 8)**2 + (y - 3)**2))", "--t-end", 8],
                   "exact": None, "sizes": (0.25, 0.25), "t_end": 8.0},
    "bar": {"args": ["--length", 40, "--height", 1, "--depth", 1, "--nx", 160, "--ny", 4,
                     "--nz", 4, "--u0", "exp(-(x - 5)**2)", "--v0",
                     "2*(x - 5)*exp(-(x - 5)**2)", "--t-end", 12],
            "exact": lambda x, t: np.exp(-(x - 5 - t) ** 2), "sizes": (0.25, 0.25, 0.25),
            "t_end": 12.0, "cells": ("hexahedron",)},
}
DEGREE = 2
COMMON = ["--degree", DEGREE, "--quiet", "--eps", 1e-12, "--exact", "none"]
ADAPT = ["--adapt", "--adapt-coarse", 4, "--adapt-threshold", 1e-4]
SLABS = ("elements", 8)
TIMED = 5


def elements(case, triangles: bool, degree: int = DEGREE) -> int:
    """Time elements at 80 % of the stability limit of the fine cells (squares or the
    right triangles every graded triangle is or contains)."""
    from app.checks.stability import largest_stable_step, wave_frequency_bound
    from app.cli.wave_checks import fine_triangles_frequency

    sizes = CASES[case]["sizes"]
    w_max = fine_triangles_frequency(degree, 1.0, *sizes) if triangles else \
        wave_frequency_bound(degree, 1.0, *sizes)
    t_end = CASES[case]["t_end"]
    return int(np.ceil(t_end / (0.8 * largest_stable_step(w_max, degree)) - 1e-9))


def one(args):
    """(median work seconds, the last run's result) of a configuration."""
    from app import wave

    found, result = [], None
    for _ in range(1 + (1 if QUICK else TIMED)):
        _, result = wave.execute([str(a) for a in args])
        report = result.report
        report["timings_s"] = result.timings.rounded()
        found.append(work_seconds(report, ("mesh", "compile", "assemble", "handoff",
                                           "solve")))
    return float(np.median(found[1:])), result


def nodes_in(reference, result) -> np.ndarray:
    """The index of each of the result's nodes among the reference's (the same fine grid;
    positions x, or rows x, y (, z))."""
    def rows(levels):
        return np.round(levels.reshape(len(levels), -1), 9).tolist()

    keys = {tuple(p): i for i, p in enumerate(rows(reference.x_levels))}
    return np.array([keys[tuple(p)] for p in rows(result.x_levels)])


def lagrange_at(points, values, h, points_at, k=3) -> np.ndarray:
    """The Q_k function of nodal ``values`` at ``points`` (rows x, y on a uniform grid of
    cells ``h``) at the rows ``points_at``: its Lagrange form on each one's cell."""
    h = np.asarray(h, dtype=float)
    index = np.rint(np.asarray(points) * k / h).astype(int)  # the Q_k node lattice
    lattice = np.zeros(index.max(axis=0) + 1)
    lattice[index[:, 0], index[:, 1]] = values
    x = np.asarray(points_at) / h  # in cells
    cell = np.minimum(np.floor(x).astype(int), np.array(lattice.shape) // k - 1)
    # the Lagrange basis on the cell's k + 1 equispaced nodes, each axis
    weights = [lagrange_table(k, x[:, a] - cell[:, a]) for a in range(2)]
    rows = k * cell[:, 0, None] + np.arange(k + 1)
    columns = k * cell[:, 1, None] + np.arange(k + 1)
    found = lattice[rows[:, :, None], columns[:, None, :]]
    return np.einsum("pi,pj,pij->p", weights[0], weights[1], found)


def _reference(case):
    """The exact solution at T at a result's nodes, or the uniform Q3 run's on the same
    grid there (its error far below Q2's), by its Lagrange form (:func:`lagrange_at`)."""
    spec = CASES[case]
    if spec["exact"] is not None:
        return lambda result: spec["exact"](result.x_levels[:, 0], spec["t_end"])
    from app import wave

    _, fine = wave.execute([str(a) for a in [*spec["args"], *COMMON[2:], "--degree", 3,
                                             "--elements", elements(case, False, 3)]])
    return lambda result: lagrange_at(fine.x_levels, fine.u_final[0], spec["sizes"],
                                      result.x_levels)


def measure(case) -> list:
    spec, rows = CASES[case], []
    reference = _reference(case)
    n = elements(case, False)
    uniform_args = [*spec["args"], *COMMON, "--elements", n]
    uniform_s, uniform = one(uniform_args)
    scale = float(np.abs(uniform.u_final).max())

    def row(cells, slabs, seconds, result, n, args):
        report = result.report
        at = nodes_in(uniform, result)
        error = float(np.abs(result.u_final[0] - reference(result)).max())
        return {"case": case, "cells": cells, "elements": n, "slabs": slabs,
                "remeshes": report.get("remeshes", 0), "dof_levels": report["dofs"],
                "max_slab_positions": max(report.get("dofs_per_slab") or [len(at)]),
                "error_at_t": error,
                "from_uniform": float(np.abs(result.u_final[0] - uniform.u_final[0][at]).max()
                                      / scale),
                "work_s": round(seconds, 6), "uniform_over": round(uniform_s / seconds, 4),
                "peak_rss_mb": round(peak_rss_mb(args), 1)}

    rows.append(row("uniform", "", uniform_s, uniform, n, uniform_args))
    print(rows[-1], file=sys.stderr, flush=True)
    for cells in spec.get("cells", ("quadrilateral", "triangle")):
        n = elements(case, cells == "triangle")
        chosen = [] if cells == "hexahedron" else ["--adapt-cells", cells]
        for slabs in SLABS:
            count = n if slabs == "elements" else slabs
            args = [*spec["args"], *COMMON, "--elements", n, *ADAPT, *chosen, "--slabs", count]
            seconds, result = one(args)
            rows.append(row(cells, count, seconds, result, n, args))
            print(rows[-1], file=sys.stderr, flush=True)
    return rows


def with_ratios(rows) -> list:
    """Each row with its DOF-levels, work and peak RSS over its case's uniform run's."""
    uniform = {r["case"]: r for r in rows if r["cells"] == "uniform"}
    return [{**r, **{f"{key}_over_uniform": round(float(r[key]) / float(uniform[r["case"]][key]),
                                                    4)
                     for key in ("dof_levels", "work_s", "peak_rss_mb")}} for r in rows]


def draw(rows):
    """Work and DOF-levels over the uniform run's, by case, cells and slabs."""
    def paint(axes):
        for ax, key, label in zip(axes[0], ("work_s", "dof_levels"),
                                  ("work / uniform", "DOF-levels / uniform")):
            names, heights, colours = [], [], []
            for case in CASES:
                uniform = next(r for r in rows if r["case"] == case and
                               r["cells"] == "uniform")
                for r in rows:
                    if r["case"] == case and r["cells"] != "uniform":
                        names.append(f"{case}, {r['cells'][:4]}., {r['slabs']} slabs")
                        heights.append(float(r[key]) / float(uniform[key]))
                        colours.append("tab:orange" if r["cells"] == "triangle"
                                       else "tab:blue")
            ax.bar(range(len(names)), heights, color=colours)
            ax.set_xticks(range(len(names)), names, fontsize=7, rotation=40, ha="right")
            ax.axhline(1.0, color="0.4", lw=0.8)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3, axis="y")

    figure("adaptive_cells", "--adapt: products of graded point sets (blue) or triangles, "
                             "Q2/P2, against uniform", paint, shape=(1, 2), size=(11, 5))


def main():
    if sys.argv[1:] == ["plot"]:
        with open(RESULTS / "adaptive_cells.csv") as stream:
            draw(list(csv.DictReader(stream)))
        return
    rows = with_ratios([r for case in CASES for r in measure(case)])
    write_rows("adaptive_cells", rows)
    draw(rows)


if __name__ == "__main__":
    main()
