"""What every benchmark shares: the machine, medians of repeated runs, result files.

Every figure is the median of at least three runs, timed in the benchmark's own process
after a first, untimed run has warmed the JIT cache; ratios are taken between figures of
the same run. Each CSV row carries the machine and the DOLFINx release, so results from
elsewhere stay comparable.
"""

import csv
import os
import platform
import statistics
import sys
import sysconfig
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
# Debian's shared libraries (the BLAS alternatives live in subfolders)
LIBRARIES = Path("/usr/lib") / (sysconfig.get_config_var("MULTIARCH") or "x86_64-linux-gnu")
QUICK = os.environ.get("PWR_BENCH_QUICK") == "1"
RUNS = 3


def machine():
    """One short description of this machine: CPU model, cores, memory."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
        memory = int(Path("/proc/meminfo").read_text().split()[1]) / 2**20
    except OSError:
        memory = float("nan")
    return f"{model}, {os.cpu_count()} cores, {memory:.0f} GiB"


def blas(library_path=None):
    """The BLAS the runs load: the folder of libblas.so.3 (``blas`` is the reference one).

    ``library_path`` is an LD_LIBRARY_PATH that overrides Debian's alternative.
    """
    chosen = Path(f"/etc/alternatives/libblas.so.3-{LIBRARIES.name}").resolve()
    for folder in filter(None, (library_path or "").split(":")):
        if (Path(folder) / "libblas.so.3").exists():
            chosen = Path(folder) / "libblas.so.3"
            break
    return chosen.parent.name


def dolfinx_version():
    from app.common.compat import DOLFINX_VERSION

    return DOLFINX_VERSION


def median_run(function, runs=RUNS, warm=True):
    """Call ``function()`` (returning (seconds, result)) warm + runs times.

    Returns (median seconds, the last result, runs).
    """
    if warm:
        function()
    seconds, result = [], None
    for _ in range(runs):
        elapsed, result = function()
        seconds.append(elapsed)
    return statistics.median(seconds), result, runs


def tight_penalty(args) -> list:
    """``--eps 1e-12`` for a PWR run, nothing for a baseline (``--method``), which refuses
    the penalty it has not: the benchmarks' PWR runs hold their initial velocity to it."""
    return [] if "--method" in map(str, args) else ["--eps", "1e-12"]


def work_seconds(report, phases=("mesh", "compile", "assemble", "coupling", "solve")):
    """The wall time a run spent on the solution itself (not on errors and output)."""
    return sum(report["timings_s"].get(name, 0.0) for name in phases)


def write_rows(name, rows):
    """bench/results/NAME.csv from a list of dicts, with machine, DOLFINx and BLAS columns."""
    RESULTS.mkdir(exist_ok=True)
    extra = {"machine": machine(), "dolfinx": dolfinx_version()}
    if not any("blas" in row for row in rows):
        extra["blas"] = blas(os.environ.get("LD_LIBRARY_PATH"))
    rows = [{**row, **extra} for row in rows]
    header = list(dict.fromkeys(key for row in rows for key in row))
    path = RESULTS / f"{name}.csv"
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, header)
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {path.relative_to(RESULTS.parent.parent)}", file=sys.stderr)
    return path


def figure(name, title, draw, shape=(1, 1), size=(9, 5)):
    """bench/results/NAME.png: ``draw(axes)`` fills it; the footer names the machine."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(*shape, figsize=size, constrained_layout=True, squeeze=False)
    draw(axes)
    fig.suptitle(title, fontsize=10)
    fig.text(0.01, 0.003, f"{machine()}; DOLFINx {dolfinx_version()}", fontsize=6,
             color="0.4")
    RESULTS.mkdir(exist_ok=True)
    fig.savefig(RESULTS / f"{name}.png", dpi=110)
    plt.close(fig)
    print(f"wrote bench/results/{name}.png", file=sys.stderr)


def quiet():
    from app.common.compat import quiet_logging

    quiet_logging()
