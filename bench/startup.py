"""Start-up: ``--help`` and scene validation must not wait for DOLFINx (goal: under 1 s);
and a run's JSON phases against its process's wall time (issue 29, item 2: within 10 %).

Times fresh processes (median of 5): ``--help`` of both commands, a refused scene, the
import of DOLFINx itself, and the default scene of ``make run`` (startup.csv). Then runs
that write a JSON report (:data:`REPORTED`), each round all of them in turn: the wall time
around the process, the sum of its phases (``start``, the interpreter and imports before
the options, included), what follows the report (the summary line and the exit: PETSc's and
MPI's finalization), and for the pairs of PWR and Gauss-Legendre on one mesh and time axis
the ratio of their work (the phases after ``checks``) within each round
(startup_phases.csv).
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import write_rows

ROOT = Path(__file__).resolve().parent.parent


def seconds(command, runs=5):
    times = []
    for _ in range(runs + 1):
        start = time.perf_counter()
        subprocess.run(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times[1:]), runs


# (label, app.wave options): the default scene; the 1D pulse (Q3, nx = 160, 80
# elements at 2 h/a) and a 2D standing mode (Q2), each by stabilized PWR and by
# Gauss-Legendre with s = k on the same mesh and time axis
PULSE = ["--length", "40", "--u0", "exp(-(x - 20)**2)", "--nx", "160", "--degree", "3",
         "--t-end", "40", "--elements", "80"]
MODE = ["--length", "2", "--height", "1", "--u0", "cos(pi*x/2)*cos(pi*y)", "--nx", "32",
        "--ny", "16", "--degree", "2", "--t-end", "10", "--elements", "80"]
STABILIZED = ["--stabilization", "projection"]
REPORTED = [
    ("default scene (ex5)", ["--scene", "ex5"]),
    ("pulse 1D Q3, PWR", [*PULSE, *STABILIZED]),
    ("pulse 1D Q3, Gauss-Legendre s = 3", [*PULSE, "--method", "gauss", "--stages", "3"]),
    ("mode 2D Q2, PWR", [*MODE, *STABILIZED]),
    ("mode 2D Q2, Gauss-Legendre s = 2", [*MODE, "--method", "gauss", "--stages", "2"]),
]
PAIRS = {"pulse 1D Q3, PWR": "pulse 1D Q3, Gauss-Legendre s = 3",
         "mode 2D Q2, PWR": "mode 2D Q2, Gauss-Legendre s = 2"}


def reported_run(args, folder):
    """One fresh process writing its JSON: (wall, phases sum, start, work, after the report)
    in seconds, work the phases after ``checks``."""
    report = Path(folder) / "run.json"
    command = [sys.executable, "-m", "app.wave", *args, "--quiet", "--overwrite",
               "--json", str(report)]
    begun = time.time()
    subprocess.run(command, cwd=ROOT, stdout=subprocess.DEVNULL, check=True)
    ended = time.time()
    timings = json.loads(report.read_text())["timings_s"]
    work = sum(v for k, v in timings.items() if k not in ("start", "checks"))
    return (ended - begun, sum(timings.values()), timings.get("start", 0.0), work,
            ended - os.stat(report).st_mtime)


def phase_rows(rounds=5):
    """A row per run of :data:`REPORTED`: the medians of ``rounds`` interleaved rounds
    (after a warm one), and the pairs' work ratios of each round."""
    runs = {label: [] for label, _ in REPORTED}
    with tempfile.TemporaryDirectory() as folder:
        for index in range(rounds + 1):
            for label, args in REPORTED:
                figures = reported_run(args, folder)
                if index:
                    runs[label].append(figures)
    rows = []
    for label, _ in REPORTED:
        wall, phases, start, work, after = (statistics.median(f[i] for f in runs[label])
                                            for i in range(5))
        row = {"run": label, "wall_s": round(wall, 4), "phases_s": round(phases, 4),
               "phases_share": round(phases / wall, 3), "start_s": round(start, 4),
               "work_s": round(work, 4), "after_report_s": round(after, 4), "rounds": rounds}
        if label in PAIRS:
            ratios = [a[3] / b[3] for a, b in zip(runs[label], runs[PAIRS[label]])]
            row["work_ratio_to_gauss"] = round(statistics.median(ratios), 3)
            row["work_ratios"] = " ".join(f"{r:.3f}" for r in ratios)
        rows.append(row)
        print(rows[-1])
    return rows


def main():
    python = sys.executable
    cases = [
        ("python -m app.wave --help", [python, "-m", "app.wave", "--help"]),
        ("python -m app.oscillator --help", [python, "-m", "app.oscillator", "--help"]),
        ("python -m app.wave --nx 0 (refused)", [python, "-m", "app.wave", "--nx", "0"]),
        ("python -c 'import dolfinx.fem.petsc'", [python, "-c", "import dolfinx.fem.petsc"]),
        ("python -m app.wave --scene ex5 (solve, warm JIT cache)",
         [python, "-m", "app.wave", "--scene", "ex5", "--quiet"]),
    ]
    rows = []
    for label, command in cases:
        value, runs = seconds(command)
        rows.append({"command": label, "median_s": round(value, 4), "runs": runs})
        print(rows[-1])
    write_rows("startup", rows)
    write_rows("startup_phases", phase_rows())


if __name__ == "__main__":
    main()
