"""The u(x) XDMF series: its write time linear in the time levels, its share of a long run.

Writes bench/results/xdmf.csv (the series' write time, app/io/series.py, at 1k, 4k and 16k
time levels on long-pulse's spatial grid, Q2 with 801 positions, written slab by slab as a
slab run writes it: grids of 251 levels, the first level of each later one skipped; and the
exponent of a log-log fit, at most 1.1 for a linear cost), xdmf_long.csv (``--scene
long-pulse`` with ``--xdmf`` against the same run without) and xdmf.png.
"""

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import QUICK, RUNS, figure, median_run, quiet, write_rows

ROOT = Path(__file__).resolve().parent.parent
LEVELS = (1000, 2000, 4000) if QUICK else (1000, 4000, 16000)
SLAB = 250            # new time levels a write (long-pulse's slabs have 222)
LENGTH, NX, DEGREE = 100.0, 400, 2  # scenes/long-pulse.toml's spatial grid
VALUES = {"length": LENGTH, "nx": NX, "degree": DEGREE, "height": None, "mesh": None}
LONG_RUNS = 1 if QUICK else 3
MAX_EXPONENT = 1.1
MAX_RATIO = 1.5


def slab_grid():
    """One slab's grid of SLAB + 1 levels on long-pulse's positions, u = sin(x) cos(t)."""
    from dolfinx import fem
    from mpi4py import MPI

    from app.spacetime.columns import TimeColumns
    from app.common.compat import lagrange_element
    from app.common.jit import function_space
    from app.spacetime.grid import NodalGrid
    from meshes.spacetime import create_spacetime_mesh, spatial_levels

    t = np.linspace(0.0, 1.0, SLAB + 1)
    mesh, _ = create_spacetime_mesh(MPI.COMM_WORLD, (LENGTH,), (NX * DEGREE,), t)
    V = function_space(mesh, lagrange_element(mesh.topology.cell_type.name, 1))
    u = fem.Function(V)
    u.interpolate(lambda X: np.sin(X[0]) * np.cos(X[1]))
    return NodalGrid(u, TimeColumns(V, t, spatial_levels((LENGTH,), (NX,), DEGREE)))


def series_seconds(grid, levels, folder):
    """Wall time of a series of ``levels`` levels: open, every slab's write, close."""
    from mpi4py import MPI

    from app.cli.wave_output import series_mesh
    from app.io.series import SeriesWriter

    t = grid.t_levels.copy()
    start = time.perf_counter()
    with SeriesWriter(Path(folder) / "s-series.xdmf", series_mesh(VALUES),
                      MPI.COMM_WORLD) as series:
        for index in range((levels - 1) // SLAB):
            grid.t_levels = t + index * t[-1]
            series.write(grid, first_level=0 if index == 0 else 1)
    seconds = time.perf_counter() - start
    grid.t_levels = t
    return seconds, len(series.times)


def series_rows():
    grid, rows = slab_grid(), []
    with tempfile.TemporaryDirectory() as folder:
        for levels in LEVELS:
            seconds, written, runs = median_run(
                lambda levels=levels: series_seconds(grid, levels + 1, folder))
            rows.append({"levels": written, "positions": grid.shape[1],
                         "series_s": round(seconds, 4),
                         "us_per_level_and_node": round(1e6 * seconds / written
                                                        / grid.shape[1], 4),
                         "runs": runs})
    exponent = np.polyfit(np.log([r["levels"] for r in rows]),
                          np.log([r["series_s"] for r in rows]), 1)[0]
    for row in rows:
        row["fitted_exponent"] = round(float(exponent), 3)
        row["within_goal"] = bool(exponent <= MAX_EXPONENT)
        print(row)
    return rows


def long_seconds(folder, xdmf):
    """Wall time of ``--scene long-pulse`` (with ``--xdmf`` or not) in a fresh process."""
    out = Path(folder)
    command = [sys.executable, "-m", "app.wave", "--scene", "long-pulse", "--json",
               str(out / "r.json"), "--quiet", "--overwrite",
               *(["--xdmf", str(out / "lp.xdmf")] if xdmf else [])]
    start = time.perf_counter()
    subprocess.run(command, cwd=ROOT, check=True)
    seconds = time.perf_counter() - start
    return seconds, json.loads((out / "r.json").read_text())["timings_s"]


def long_rows():
    """Runs with and without --xdmf taken in turn, so that both see the same machine."""
    times = {False: [], True: []}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(LONG_RUNS):
            for xdmf in (False, True):
                times[xdmf].append(long_seconds(folder, xdmf))
    # a slab run writes its series slab by slab: in the phase "postprocess" of the JSON
    rows = [{"run": "long-pulse" + (" --xdmf" if xdmf else ""),
             "wall_s": round(statistics.median(s for s, _ in times[xdmf]), 2),
             **{f"{phase}_s": round(statistics.median(t.get(phase, 0.0)
                                                      for _, t in times[xdmf]), 2)
                for phase in ("solve", "postprocess")},
             "runs": LONG_RUNS} for xdmf in (False, True)]
    ratio = rows[1]["wall_s"] / rows[0]["wall_s"]
    for row in rows:
        row["with_over_without"] = round(ratio, 3)
        row["within_goal"] = bool(ratio <= MAX_RATIO)
        print(row)
    return rows


def main():
    quiet()
    series, long = series_rows(), long_rows()
    write_rows("xdmf", series)
    write_rows("xdmf_long", long)

    def paint(axes):
        ax = axes[0, 0]
        n = np.array([r["levels"] for r in series], dtype=float)
        s = np.array([r["series_s"] for r in series])
        ax.loglog(n, s, "o-", label=f"series (fit: levels^{series[0]['fitted_exponent']})")
        ax.loglog(n, s[0] * n / n[0], "k--", lw=0.8, label="linear")
        ax.set_xlabel("time levels")
        ax.set_ylabel(f"seconds (median of {RUNS})")
        ax.set_title(f"u(x) series, {series[0]['positions']} positions", fontsize=9)
        ax.legend(fontsize=8)
        ax = axes[0, 1]
        ax.bar([r["run"] for r in long], [r["wall_s"] for r in long],
               color=["tab:blue", "tab:orange"])
        for i, row in enumerate(long):
            ax.text(i, row["wall_s"], f"{row['wall_s']:.1f} s", ha="center", va="bottom",
                    fontsize=8)
        ax.set_ylabel(f"wall seconds (median of {LONG_RUNS})")
        ax.set_title(f"with --xdmf: {long[0]['with_over_without']}x", fontsize=9)

    figure("xdmf", "XDMF time series: write time against time levels, and a long run",
           paint, shape=(1, 2), size=(10, 4.5))
