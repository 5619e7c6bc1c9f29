"""A slab in two space dimensions: its factorization time, MUMPS's memory, 1 against 2 ranks.

The (x, y, t) system of one slab of a few time elements (the paper's form, at 80 % of its
stability limit, on the unit square with fixed sides) is what a 2D run in slabs factors
once and reuses: its cost decides the sizes a 2D scene can have. Each case runs in a fresh
process (its own peak memory) on 1 and 2 ranks. Measured: the assembly and the MUMPS
factorization, the median of a later slab's right-hand side and substitution, MUMPS's own
memory figures (INFOG(21): the largest rank's, INFOG(22): all ranks') and the factor's
entries (INFOG(29)), and the process peak. Writes bench/results/slabs2d.csv and .png.
"""

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench.common import QUICK, figure, write_rows

ROOT = Path(__file__).resolve().parent.parent
ELEMENTS = 4  # time elements of a slab
# (degree, n): Q_k on an n x n square, slabs of ELEMENTS elements; about 1e4 to 4e5 DOFs
CASES = ((1, 20), (2, 10), (3, 8)) if QUICK else (
    (1, 40), (1, 80), (1, 120), (2, 20), (2, 40), (2, 60), (3, 14), (3, 27), (3, 40))
SUBSTITUTIONS = 5


def probe(degree: int, n: int) -> None:
    """One case in this process (under mpirun: on its ranks); prints its row as JSON."""
    from mpi4py import MPI

    from app import wave
    from app.cli import wave_run
    from app.checks.stability import largest_stable_step, wave_frequency_bound
    from app.spacetime.system import PWRSystem, compile_pwr_forms
    from app.common.timing import Phases, peak_rss_mb
    from app.spacetime.system import build_spacetime
    from bench.common import quiet

    quiet()
    comm = MPI.COMM_WORLD
    mode = "sin(pi*x)*sin(pi*y)"
    h_t = 0.8 * largest_stable_step(wave_frequency_bound(degree, 1.0, 1 / n, 1 / n), degree)
    args = ["--length", 1, "--height", 1, "--nx", n, "--ny", n, "--degree", degree,
            "--u0", mode, "--left", 0, "--right", 0, "--bottom", 0, "--top", 0,
            "--t-end", ELEMENTS * h_t, "--elements", ELEMENTS, "--dt-first", h_t, "--quiet"]
    values = wave_run.resolve(wave.OPTIONS, [str(a) for a in args], wave.PROG,
                              wave_run.__doc__, "wave", variables=wave_run.expression_variables)
    nodes = wave_run.build_time_axis(values).nodes
    timings = Phases(comm)
    problem, bcs, columns, ufl_forms = build_spacetime(values, comm, nodes)
    forms = compile_pwr_forms(ufl_forms, extra=("a_final",))
    comm.barrier()
    start = time.perf_counter()
    system = PWRSystem(problem.V, forms, bcs, columns, timings, "mumps", continuation=True)
    comm.barrier()
    build_s = time.perf_counter() - start
    factor = system.solver.ksp.getPC().getFactorMatrix()
    infog = {i: factor.getMumpsInfog(i) for i in (21, 22, 29)}
    factor.destroy()
    from dolfinx import fem

    load, uh = system.load(forms["L_penalty"]), fem.Function(problem.V)
    seconds = []
    for _ in range(SUBSTITUTIONS):
        comm.barrier()
        start = time.perf_counter()
        b = system.rhs(load, bcs)
        system.solve_into(b, uh)
        comm.barrier()
        seconds.append(time.perf_counter() - start)
    dofs = problem.V.dofmap.index_map.size_global
    # INFOG(29) counts entries, or millions of entries when negative
    entries = infog[29] if infog[29] >= 0 else -infog[29] * 1e6
    peaks = comm.gather(peak_rss_mb(), root=0)
    if comm.rank == 0:
        print(json.dumps({
            "degree": degree, "n": n, "time_elements": ELEMENTS, "ranks": comm.size,
            "slab_dofs": dofs, "assemble_s": round(timings.rounded().get("assemble", 0), 4),
            "assemble_and_factor_s": round(build_s, 4),
            "factor_s": round(timings.rounded().get("solve", 0), 4),
            "later_slab_s": round(statistics.median(seconds), 5),
            "mumps_mb_largest_rank": infog[21], "mumps_mb_all_ranks": infog[22],
            "factor_entries": int(entries),
            "factor_entries_per_dof": round(entries / dofs, 1),
            "mumps_kb_per_dof": round(1e3 * infog[22] / dofs, 3),
            "peak_rss_mb_per_rank": peaks}))
    system.destroy()


def run_case(degree: int, n: int, ranks: int) -> dict:
    """:func:`probe` in a fresh interpreter on ``ranks`` ranks."""
    from app.common.launch import launch_environment, mpirun_prefix

    command = [sys.executable, "-c", f"from bench.slabs2d import probe; probe({degree}, {n})"]
    if ranks > 1:
        command = mpirun_prefix(ranks) + command
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True,
                            env=launch_environment())
    return json.loads(result.stdout.strip().splitlines()[-1])


def main():
    rows = []
    for degree, n in CASES:
        for ranks in (1, 2):
            rows.append(run_case(degree, n, ranks))
            print(rows[-1], flush=True)
    for row in rows:
        serial = next(r for r in rows if r["ranks"] == 1 and r["degree"] == row["degree"]
                      and r["n"] == row["n"])
        row["factor_speedup"] = round(serial["factor_s"] / row["factor_s"], 3)
        row["later_slab_speedup"] = round(serial["later_slab_s"] / row["later_slab_s"], 3)
    write_rows("slabs2d", rows)

    def paint(axes):
        for ax, key, label in ((axes[0, 0], "factor_s", "factorization (s)"),
                               (axes[0, 1], "mumps_mb_all_ranks", "MUMPS memory, all ranks "
                                                                  "(MB)"),
                               (axes[0, 2], "later_slab_s", "a later slab (s)")):
            for degree, colour in ((1, "tab:blue"), (2, "tab:orange"), (3, "tab:green")):
                for ranks, style in ((1, "o-"), (2, "s--")):
                    points = sorted((r["slab_dofs"], r[key]) for r in rows
                                    if r["degree"] == degree and r["ranks"] == ranks)
                    if points:
                        ax.loglog(*zip(*points), style, color=colour,
                                  label=f"Q{degree}, {ranks} rank(s)")
            ax.set_xlabel(f"DOFs of a slab ({ELEMENTS} time elements)")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3, which="both")
        axes[0, 0].legend(fontsize=7)

    figure("slabs2d", "One (x, y, t) slab: MUMPS factorization, memory, later slabs", paint,
           shape=(1, 3), size=(13, 4.5))
