"""ParaDiag windows (--window, --time-ranks; app/tensor/window.py): iterations, the price of a
shifted element solve, wall times on 1 and 2 ranks, the network, and a cost model.

- ``time_parallel_iterations.csv``: iterations a window to --time-rtol 1e-12 against alpha,
  W, k, the variant (plain within its limit, stabilized) and the time element (``courant``:
  over plain PWR's largest stable one), in 1D, 2D and 3D (the fewest and the most over a
  run's windows).
- ``time_parallel_shifted.csv``: one complex-shifted element solve (a window's mode) against
  one real later element of the sequential tensor path, and their factorizations, in 2D and
  3D Q2 on one rank (medians of repeated solves in one process).
- ``time_parallel_wall.csv``: one problem of >= 1e5 spatial DOFs on 1 rank (sequential and
  windows), 2 ranks in space (both) and 2 ranks in time (windows), medians of 3 runs; the
  efficiency of the iteration itself is the 1-time-rank windows' seconds over twice the
  2-time-rank ones. A smaller problem adds the paper's whole-domain MUMPS solve.
- ``time_parallel_sizes.csv``: a window's element against W, on 1 and 2 ranks in time.
- ``time_parallel_network.csv``: an mpi4py ping-pong between 2 ranks (latency, bandwidth).
- ``time_parallel_model.csv`` and ``.png``: the cost model (bench/time_parallel_model.py).
"""

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from app.common.launch import launch_environment, mpirun_prefix
from bench.common import QUICK, figure, quiet, write_rows

ROOT = Path(__file__).resolve().parent.parent
RUNS = 3
ALPHAS = (1e-2, 1e-4, 1e-6, 1e-8, 1e-10)
WINDOWS = (4, 16) if QUICK else (4, 16, 64)
SPACES = {  # dimension: (options, h_x)
    1: (["--length", 1, "--nx", 16, "--u0", "sin(pi*x)", "--left", "0"], 1 / 16),
    2: (["--length", 1, "--height", 1, "--nx", 6, "--ny", 6, "--u0",
         "sin(pi*x)*cos(pi*y)", "--left", "0"], 1 / 6),
    3: (["--length", 1, "--height", 1, "--depth", 1, "--nx", 3, "--ny", 3, "--nz", 3,
         "--u0", "sin(pi*x)*cos(pi*y)*cos(pi*z)", "--left", "0"], 1 / 3),
}
# (stabilization, the time element over plain PWR's largest stable one)
VARIANTS = (("none", 0.5), ("projection", 0.5), ("projection", 8.0))


def _execute(argv):
    """The report of an in-process run (the same process: the JIT cache warm)."""
    from app.wave import execute

    return execute([str(a) for a in argv] + ["--quiet", "--eps", "1e-12"])[1].report


def iterations():
    """The rows of time_parallel_iterations.csv (about 400 small runs); ``courant``: the
    time element over plain PWR's largest stable one (1: its limit)."""
    from app.checks.stability import largest_stable_step, wave_frequency_bound

    rows = []
    for dimension, (space, h_x) in SPACES.items():
        for degree in (1, 2, 3):
            for stabilization, courant in VARIANTS:
                # the step as a fraction of plain PWR's largest stable one (its limit: 1)
                h_t = courant * largest_stable_step(
                    wave_frequency_bound(degree, 1.0, *[h_x] * dimension), degree)
                for window in WINDOWS:
                    elements = 1 + 2 * window
                    argv = [*space, "--degree", degree, "--stabilization", stabilization,
                            "--assembly", "tensor", "--elements", elements,
                            "--dt-first", h_t / 10, "--t-end", h_t / 10 + 2 * window * h_t,
                            "--force", "t", "--window", window]
                    for alpha in ALPHAS:
                        report = _execute([*argv, "--alpha-circulant", alpha])
                        counts = [e["iterations"] for e in report["time_iterations"]]
                        rows.append({"dimension": dimension, "degree": degree,
                                     "stabilization": stabilization, "courant": courant,
                                     "window": window, "alpha": alpha,
                                     "fewest": min(counts), "most": max(counts),
                                     "residual": max(e["residual"]
                                                     for e in report["time_iterations"]),
                                     "dofs": report["dofs"] // (elements * degree + 1)})
    return rows


SHIFTED = [  # (name, options, degree)
    ("2d-Q2", ["--length", 1, "--height", 1, "--nx", 20 if QUICK else 40,
               "--ny", 20 if QUICK else 40], 2),
    ("2d-Q2-large", ["--length", 1, "--height", 1, "--nx", 40 if QUICK else 100,
                     "--ny", 40 if QUICK else 100], 2),
    ("3d-Q2", ["--length", 1, "--height", 1, "--depth", 1, "--nx", 5 if QUICK else 10,
               "--ny", 5 if QUICK else 10, "--nz", 5 if QUICK else 10], 2),
    ("3d-Q2-large", ["--length", 1, "--height", 1, "--depth", 1, "--nx", 7 if QUICK else 12,
                     "--ny", 7 if QUICK else 12, "--nz", 7 if QUICK else 12], 2),
]


def _median_seconds(call, repeats):
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds)


def shifted():
    """The rows of time_parallel_shifted.csv: per case N, the median seconds of a real later
    element's solve and of a complex mode's and a real mode's shifted solve of a window of 8,
    the factorizations of each, and the all-at-once residual's seconds per element."""
    from mpi4py import MPI

    from app.common.timing import Phases
    from app.problems.semidiscrete import semidiscrete_wave
    from app.tensor.tensor import TensorPWR
    from app.tensor.window import Window
    from bench.tensor_step import _values

    rows, repeats = [], 10 if QUICK else 30
    for name, options, degree in SHIFTED:
        values = _values(options, degree)
        system = semidiscrete_wave(values, MPI.COMM_WORLD, 0.0, Phases())
        h = 0.5 * values["length"] / values["nx"]
        stepper = TensorPWR(system, degree, 1e-12, stabilized=True)
        stepper.start(0.0)
        stepper.step(0.0, 0.01, first=True)
        start = time.perf_counter()
        element = stepper._element(h, first=False)
        later_setup = time.perf_counter() - start
        rhs, new = stepper._rhs, stepper._new
        rhs.setRandom()
        later = _median_seconds(lambda: element.decoupled.solve(rhs, new), repeats)
        window = Window(stepper, h, 8)
        data = window._data(np.arange(9) * h)
        U, R = np.zeros((8, stepper.n, degree)), np.zeros((8, stepper.n))
        before = (stepper.u.array_r.copy(), stepper.reaction)
        residual = _median_seconds(lambda: window._residual(before, U, R, data), repeats) / 8
        timings = {}
        for lam, real, solver, b, x in window._solves:
            b.setRandom()
            timings.setdefault(real, _median_seconds(lambda: solver.solve(b, x), repeats))
        rows.append({"case": name, "dofs": system.M.getSize()[0], "degree": degree,
                     "later_solve_s": later, "complex_mode_solve_s": timings[False],
                     "real_mode_solve_s": timings[True],
                     "complex_over_later": timings[False] / later,
                     "later_setup_s": later_setup,
                     "window_setup_s": window.setup_s, "window": 8,
                     "setup_over_later": window.setup_s / later_setup,
                     "residual_per_element_s": residual,
                     "condition": window.condition})
        window.destroy()
        stepper.destroy()
    return rows


def _run(args, ranks):
    """Median seconds (work, window setup and solve) and the last report of RUNS runs of
    ``python -m app.wave`` under mpirun (the JIT cache is warm: iterations() compiled every
    form of degree 2 before)."""
    reports = []
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "r.json"
        command = [sys.executable, "-m", "app.wave", *map(str, args), "--json", str(out),
                   "--quiet", "--overwrite", "--eps", "1e-12"]
        if ranks > 1:
            command = mpirun_prefix(ranks) + command
        for _ in range(RUNS):
            subprocess.run(command, cwd=ROOT, check=True, env=launch_environment())
            reports.append(json.loads(out.read_text()))
    phases = ("mesh", "compile", "assemble", "solve")

    def median(get):
        return statistics.median(get(r) for r in reports)

    return {"work_s": median(lambda r: sum(r["timings_s"].get(p, 0.0) for p in phases)),
            "solve_s": median(lambda r: r["timings_s"]["solve"]),
            "window_setup_s": median(lambda r: r.get("window_setup_s", 0.0)),
            "window_solve_s": median(lambda r: r.get("window_solve_s", 0.0)),
            **{f"window_{name}_s": median(lambda r: r.get("window_phases_s", {}).get(name, 0.0))
               for name in ("residual", "transform", "shifted_solves")},
            "peak_rss_mb": median(lambda r: max(r.get("peak_rss_mb", [float("nan")])))}, \
        reports[-1]


def wall_case(n, elements):
    """A 2D Q2 standing mode on n x n cells, stabilized, h_t = h_x / 2: the options."""
    h_t = 0.5 / n
    return ["--length", 1, "--height", 1, "--nx", n, "--ny", n, "--degree", 2,
            "--stabilization", "projection", "--u0", "cos(pi*x)*cos(pi*y)",
            "--assembly", "tensor", "--elements", elements, "--dt-first", h_t / 10,
            "--t-end", h_t / 10 + (elements - 1) * h_t]


def wall():
    """The rows of time_parallel_wall.csv."""
    n, window = (60, 8) if QUICK else (160, 8)
    elements = 1 + 2 * window
    base = wall_case(n, elements)
    configurations = [("sequential", 1, []), ("windows", 1, ["--window", window]),
                      ("sequential, MUMPS", 1, ["--solver", "mumps"]),
                      ("sequential, 2 in space", 2, []),
                      ("windows, 2 in space", 2, ["--window", window]),
                      ("windows, 2 in time", 2, ["--window", window, "--time-ranks", 2])]
    rows = []
    for label, ranks, extra in configurations:
        figures, report = _run([*base, *extra], ranks)
        rows.append({"case": f"2d-Q2 {n}x{n}", "configuration": label, "ranks": ranks,
                     "window": window, "dofs": report["dofs"] // (2 * elements + 1),
                     "elements": elements, **figures})
    seconds = {row["configuration"]: row["window_solve_s"] + row["window_setup_s"]
               for row in rows}
    for row in rows:
        row["efficiency_of_2_time_ranks"] = seconds["windows"] / (
            2 * seconds["windows, 2 in time"])
    small = 12 if QUICK else 24
    base = wall_case(small, elements)
    for label, ranks, extra in [("whole-domain MUMPS", 1, ["--assembly", "spacetime"]),
                                ("whole-domain MUMPS, 2 ranks", 2, ["--assembly",
                                                                    "spacetime"]),
                                ("windows, all", 1, ["--window", "all"]),
                                ("windows, all, 2 in time", 2, ["--window", "all",
                                                                "--time-ranks", 2])]:
        figures, report = _run([*base, *extra], ranks)
        rows.append({"case": f"2d-Q2 {small}x{small}", "configuration": label,
                     "ranks": ranks, "window": "all",
                     "dofs": report["dofs"] // (2 * elements + 1),
                     "elements": elements, **figures})
    return rows


SIZES = (2, 4, 8, 16) if QUICK else (2, 4, 8, 16, 24)


def window_sizes():
    """The rows of time_parallel_sizes.csv: the seconds a window's element costs (its
    iterations, and its share of the factors) against W, on 1 and 2 ranks in time, for a
    2D Q2 mode of 48 later elements: what the default W (app/tensor/window.py:
    PER_GROUP) is measured on."""
    n = 20 if QUICK else 40
    base = wall_case(n, 49)
    rows = []
    for time_ranks in (1, 2):
        for size in SIZES:
            extra = ["--window", size] + (["--time-ranks", 2] if time_ranks == 2 else [])
            figures, report = _run([*base, *extra], time_ranks)
            rows.append({"case": f"2d-Q2 {n}x{n}", "time_ranks": time_ranks, "window": size,
                         "per_group": size // time_ranks,
                         "iterations_per_element_s": figures["window_solve_s"] / 48,
                         "factors_s": figures["window_setup_s"],
                         "peak_rss_mb": figures["peak_rss_mb"],
                         "windows": len(report["window_elements"])})
    return rows


PINGPONG = """
import sys, time
import numpy as np
from mpi4py import MPI
comm = MPI.COMM_WORLD
rows = []
for size in [1, 1 << 10, 1 << 14, 1 << 17, 1 << 20, 1 << 22]:
    data = np.zeros(size)
    repeats = 200 if size < 1 << 17 else 20
    comm.Barrier()
    start = time.perf_counter()
    for _ in range(repeats):
        if comm.rank == 0:
            comm.Send(data, dest=1); comm.Recv(data, source=1)
        else:
            comm.Recv(data, source=0); comm.Send(data, dest=0)
    if comm.rank == 0:
        print(size * 8, (time.perf_counter() - start) / (2 * repeats))
"""


def network():
    """The rows of time_parallel_network.csv: one-way seconds of a message by its bytes,
    and the fitted latency and bandwidth (least squares of t = latency + bytes/bandwidth)."""
    output = subprocess.run(mpirun_prefix(2) + [sys.executable, "-c", PINGPONG], check=True,
                            capture_output=True, text=True, env=launch_environment()).stdout
    pairs = [tuple(map(float, line.split())) for line in output.split("\n") if line.strip()]
    sizes, seconds = np.array(pairs).T
    slope, latency = np.polyfit(sizes, seconds, 1)
    latency = float(seconds[0])  # the smallest message: the latency itself
    return [{"bytes": int(b), "one_way_s": s, "latency_s": latency,
             "bandwidth_bytes_per_s": 1.0 / slope} for b, s in zip(sizes, seconds)]


def _draw_iterations(rows):
    def draw(axes):
        for ax, dimension in zip(axes[0], (1, 2, 3)):
            for degree, marker in zip((1, 2, 3), "osd"):
                for stabilization, courant in VARIANTS:
                    chosen = [r for r in rows if r["dimension"] == dimension and
                              r["degree"] == degree and r["stabilization"] == stabilization
                              and r["courant"] == courant and r["window"] == WINDOWS[-1]]
                    ax.semilogx([r["alpha"] for r in chosen], [r["most"] for r in chosen],
                                marker=marker, alpha=0.6,
                                label=f"k={degree} {stabilization} C={courant:g}")
            ax.set_title(f"{dimension}D, W = {WINDOWS[-1]}", fontsize=9)
            ax.set_xlabel("alpha")
            ax.set_ylabel("iterations to 1e-12 (most of the windows)")
            ax.invert_xaxis()
        axes[0][0].legend(fontsize=6)
    figure("time_parallel_iterations", "ParaDiag iterations a window against alpha",
           draw, shape=(1, 3), size=(12, 4))


def main():
    quiet()
    from bench.time_parallel_model import model

    rows = iterations()
    write_rows("time_parallel_iterations", rows)
    _draw_iterations(rows)
    write_rows("time_parallel_shifted", shifted())
    write_rows("time_parallel_network", network())
    write_rows("time_parallel_wall", wall())
    write_rows("time_parallel_sizes", window_sizes())
    model()
