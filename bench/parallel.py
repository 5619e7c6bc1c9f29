"""The whole-domain solve on 1 and 2 ranks: solvers, MUMPS orderings, BLAS, speed-up, memory.

Each configuration runs under mpirun (after one run that warms the JIT cache) three times;
the figures are medians of the phases the run reports (mesh, compile, assemble, coupling,
solve) and the peak resident memory of each rank. The default MUMPS run is repeated with
Debian's reference BLAS and LAPACK in place of the alternative `make setup` selects
(OpenBLAS). Writes bench/results/parallel.csv and parallel.png.
"""

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from app.common.launch import launch_environment, mpirun_prefix
from bench.common import LIBRARIES, QUICK, blas, figure, write_rows

ROOT = Path(__file__).resolve().parent.parent
REFERENCE_BLAS = f"{LIBRARIES / 'blas'}:{LIBRARIES / 'lapack'}"
PHASES = ("mesh", "compile", "assemble", "coupling", "solve")


def case(nx):
    """Q2 Gaussian pulse at 90 % of the stability limit: (args, label)."""
    from app.checks.stability import largest_stable_step, wave_frequency_bound

    h_t = 0.9 * largest_stable_step(wave_frequency_bound(2, 1.0, 20 / nx), 2)
    elements = int(20.0 / h_t) + 1
    return ["--degree", "2", "--nx", str(nx), "--t-end", "20", "--elements", str(elements),
            "--dt-first", "0.001", "--u0", "exp(-(x - 10)**2/2)"]


def run(args, ranks, runs=3, library_path=None):
    """Median phases and peak memory of ``runs`` runs under mpirun (one more to warm up).

    ``library_path``: an LD_LIBRARY_PATH for the runs (another BLAS).

    Returns (report, phases), or (None, the error line) when the run is refused or fails.
    """
    reports = []
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "r.json"
        command = [sys.executable, "-m", "app.wave", *args, "--json", str(out), "--quiet",
                   "--overwrite"]
        if ranks > 1:
            command = mpirun_prefix(ranks) + command
        env = launch_environment(**({"LD_LIBRARY_PATH": library_path} if library_path else {}))
        for i in range(runs + 1):
            result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env)
            if result.returncode:
                lines = [line for line in result.stderr.splitlines() if "app.wave" in line]
                return None, (lines or result.stderr.splitlines() or ["failed"])[0]
            if i:
                reports.append(json.loads(out.read_text()))
    phases = {name: statistics.median(r["timings_s"].get(name, 0.0) for r in reports)
              for name in PHASES}
    return reports[-1], phases


def main():
    sizes = (100,) if QUICK else (100, 180, 400)
    default_blas = blas()
    configurations = [("mumps", "auto", [], None), ("mumps", "auto", [], REFERENCE_BLAS)]
    if not QUICK:
        configurations += [("mumps", "metis", ["mat_mumps_icntl_7=5"], None),
                           ("mumps", "scotch", ["mat_mumps_icntl_7=3"], None),
                           ("mumps", "amd", ["mat_mumps_icntl_7=0"], None),
                           ("mumps", "pord", ["mat_mumps_icntl_7=4"], None),
                           ("mumps", "parallel ptscotch",
                            ["mat_mumps_icntl_28=2", "mat_mumps_icntl_29=1"], None),
                           ("superlu_dist", "default", [], None)]
    if default_blas == "blas":  # the reference BLAS is the default already
        configurations = [c for c in configurations if c[3] is None]
    rows = []
    for nx in sizes:
        for solver, ordering, options, library_path in configurations:
            if nx > 180 and (solver != "mumps" or ordering != "auto"):
                continue  # the big case with the default ordering only
            args = case(nx) + ["--solver", solver] + [f"--petsc-option={o}" for o in options]
            library = blas(library_path) if library_path else default_blas
            for ranks in (1, 2):
                report, phases = run(args, ranks, library_path=library_path)
                if report is None:
                    rows.append({"nx": nx, "solver": solver, "ordering": ordering,
                                 "blas": library, "ranks": ranks, "outcome": phases})
                    print(rows[-1])
                    continue
                rows.append({"nx": nx, "dofs": report["dofs"], "solver": solver,
                             "ordering": ordering, "blas": library, "ranks": ranks,
                             "outcome": "solved",
                             **{f"{name}_s": round(value, 4) for name, value in phases.items()},
                             "total_s": round(sum(phases.values()), 4),
                             "peak_rss_mb_per_rank": report["peak_rss_mb"], "runs": 3})
                print(rows[-1])
    solved = [row for row in rows if row["outcome"] == "solved"]
    for row in solved:
        serial = next((r for r in solved if r["ranks"] == 1 and all(
            r[key] == row[key] for key in ("nx", "solver", "ordering", "blas"))), None)
        if serial is not None:
            row["speedup"] = round(serial["total_s"] / row["total_s"], 3)
            row["solve_speedup"] = round(serial["solve_s"] / row["solve_s"], 3)
    write_rows("parallel", rows)
    rows = solved

    def paint(axes):
        ax = axes[0, 0]
        for library, style in ((default_blas, "-"), ("blas", ":")):
            for ranks, colour in ((1, "tab:blue"), (2, "tab:orange")):
                pts = sorted((r["dofs"], r["total_s"]) for r in rows if r["ranks"] == ranks
                             and r["ordering"] == "auto" and r["blas"] == library)
                if pts:
                    ax.loglog(*zip(*pts), "o" + style, color=colour,
                              label=f"MUMPS, {library}, {ranks} rank(s), total")
        ax.set_xlabel("DOFs (Q2)")
        ax.set_ylabel("seconds (median of 3)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        ax = axes[0, 1]
        labels = [f"{r['solver']} {r['ordering']} {r['blas']}\n{r['ranks']} rank(s)"
                  for r in rows
                  if r["nx"] == sizes[min(1, len(sizes) - 1)]]
        values = [r["total_s"] for r in rows if r["nx"] == sizes[min(1, len(sizes) - 1)]]
        ax.barh(labels, values, color="tab:blue")
        ax.set_xlabel("seconds, total")
        ax.tick_params(axis="y", labelsize=6)

    figure("parallel", "Whole-domain solve: 1 and 2 ranks, solvers and orderings", paint,
           shape=(1, 2), size=(13, 5.5))


if __name__ == "__main__":
    main()
