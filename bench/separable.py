"""Fast diagonalization on product grids (app/algebra/separable.py) against the sparse solver
each method would take otherwise, for PWR, Gauss-Legendre and Newmark.

    /usr/bin/python3 -m bench.separable        # bench/results/separable.csv and .png
    /usr/bin/python3 -m bench.separable plot   # the figure again from the CSV

Cases: a strip and an off-centre pulse of bench/adaptive_cells.py's kind, a 3D bar and, not
what the lines favour, a square and a cube (both axes as long: the transforms cost N^1.5).
Each method runs with its default (the lines, serial) and with ``--solver`` the sparse
solver that app.algebra.solver.choose_solver gives the same run (PETSc's LU, MUMPS in 3D),
in one process, interleaved, 3 timed rounds after a warm one: the work (the phases after
``checks``), the ratio of each round, and how far the two u at T are apart.
"""

import statistics
import sys

import numpy as np

from bench.common import figure, write_rows

CASES = {
    "strip Q3": ["--length", 50, "--height", 2, "--nx", 200, "--ny", 8, "--degree", 3,
                 "--u0", "exp(-(x - 10)**2)", "--t-end", 10, "--elements", 80],
    "off-centre Q2": ["--length", 48, "--height", 8, "--nx", 192, "--ny", 32, "--degree", 2,
                      "--u0", "exp(-2*((x - 8)**2 + (y - 3)**2))", "--t-end", 8,
                      "--elements", 60],
    "square Q2": ["--length", 1, "--height", 1, "--nx", 96, "--ny", 96, "--degree", 2,
                  "--u0", "exp(-40*((x - 0.4)**2 + (y - 0.5)**2))", "--t-end", 1,
                  "--elements", 40],
    "bar Q2": ["--length", 20, "--height", 1, "--depth", 1, "--nx", 80, "--ny", 4, "--nz", 4,
               "--degree", 2, "--u0", "exp(-(x - 5)**2)", "--t-end", 6, "--elements", 40],
    "cube Q2": ["--length", 1, "--height", 1, "--depth", 1, "--nx", 12, "--ny", 12, "--nz", 12,
                "--degree", 2, "--u0", "exp(-20*((x - 0.5)**2 + (y - 0.5)**2 + z**2))",
                "--t-end", 0.5, "--elements", 20],
}
METHODS = {"pwr": ["--stabilization", "projection", "--eps", 1e-12],
           "gauss": ["--method", "gauss"],
           "newmark": ["--method", "newmark", "--newmark-beta", 0.25]}
COMMON = ["--quiet", "--exact", "none"]
ROUNDS = 3


def sparse_solver(args) -> str:
    """The solver the run takes without the lines (app.algebra.solver.choose_solver)."""
    from app.algebra.solver import choose_solver

    words = [str(a) for a in args]
    cells = [int(words[words.index(key) + 1]) for key in ("--nx", "--ny", "--nz")
             if key in words]
    k = int(words[words.index("--degree") + 1])
    size = int(np.prod([k * n + 1 for n in cells]))
    return choose_solver(None, 1, stepping=True, size=size, dimension=len(cells))


def work(args):
    """(work seconds, u at T, whether the lines solved) of one in-process run."""
    from app.wave import execute

    _, result = execute([str(a) for a in args])
    timings = result.timings.seconds
    seconds = sum(v for k, v in timings.items() if k not in ("start", "checks"))
    return seconds, np.asarray(result.u_final[0]), bool(result.report.get("separable"))


def measure() -> list:
    rows = []
    for case, spec in CASES.items():
        sparse = sparse_solver(spec)
        for method, extra in METHODS.items():
            base = [*spec, *extra, *COMMON]
            runs = {"lines": base, sparse: [*base, "--solver", sparse]}
            times = {name: [] for name in runs}
            for index in range(ROUNDS + 1):
                for name, args in runs.items():
                    seconds, u, used = work(args)
                    assert used == (name == "lines"), (case, method, name)
                    if index:
                        times[name].append(seconds)
                    if name == "lines":
                        lines_u = u
                    else:
                        apart = float(np.abs(lines_u - u).max() / np.abs(u).max())
            ratios = [a / b for a, b in zip(times["lines"], times[sparse])]
            rows.append({"case": case, "method": method, "sparse_solver": sparse,
                         "lines_work_s": round(statistics.median(times["lines"]), 4),
                         "sparse_work_s": round(statistics.median(times[sparse]), 4),
                         "lines_over_sparse": round(statistics.median(ratios), 3),
                         "ratios": " ".join(f"{r:.3f}" for r in ratios),
                         "u_apart": f"{apart:.1e}", "rounds": ROUNDS})
            print(rows[-1], file=sys.stderr, flush=True)
    return rows


def draw(rows):
    def paint(axes):
        axes = axes[0, 0]
        labels = [f"{r['case']}\n{r['method']}" for r in rows]
        axes.bar(range(len(rows)), [float(r["lines_over_sparse"]) for r in rows])
        axes.axhline(1.0, color="black", linewidth=0.8)
        axes.set_xticks(range(len(rows)), labels, rotation=90, fontsize=7)
        axes.set_yscale("log")
        axes.set_ylabel("work with the lines / with the sparse solver")

    figure("separable", "Fast diagonalization on product grids against the sparse solver "
           "(median of 3 rounds)", paint, size=(11, 6))


def main():
    if sys.argv[1:] == ["plot"]:  # the figure again from the CSV
        from bench.common import RESULTS
        import csv

        with open(RESULTS / "separable.csv") as stream:
            draw(list(csv.DictReader(stream)))
        return
    rows = measure()
    write_rows("separable", rows)
    draw(rows)


if __name__ == "__main__":
    main()
