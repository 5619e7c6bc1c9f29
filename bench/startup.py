"""Start-up: ``--help`` and scene validation must not wait for DOLFINx (goal: under 1 s).

Times fresh processes (median of 5): ``--help`` of both commands, a refused scene, the
import of DOLFINx itself, and the default scene of ``make run``. Writes
bench/results/startup.csv.
"""

import statistics
import subprocess
import sys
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


if __name__ == "__main__":
    main()
