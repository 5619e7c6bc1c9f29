"""Slabs: one factorization reused, cost against the baseline, flat memory, the hand-offs.

Writes bench/results/slabs_reuse.csv/.png (first slab, later slabs, rebuilding every slab,
and Newmark through the same number of time levels), slabs_levels.csv/.png (a one-element
slab's time level against a Newmark step and the minimal loops), slabs_memory.csv (peak
RSS after the second and the last slab), handoff.csv/.png (error at T of every hand-off against the
whole-domain solve, k = 1, 2, 3, several slab sizes, two meshes) and slabs_long.csv (the
long-pulse scene, too large for one system, in slabs).
"""

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.common import (
    QUICK,
    figure,
    median_run,
    quiet,
    tight_penalty,
    work_seconds,
    write_rows,
)

ROOT = Path(__file__).resolve().parent.parent
PULSE = ["--scene", "pulse"]  # scenes/pulse.toml, as in the tests
MANUFACTURED = ["--scene", "manufactured"]  # scenes/manufactured.toml


def execute(args):
    from app import wave

    values, result = wave.execute([*map(str, args), "--quiet", *tight_penalty(args)])
    report = result.report
    report["timings_s"] = result.timings.rounded()
    return report


def reuse():
    """About 1e5 DOFs a slab (Q2, 401 x 250 nodes): the first slab against the others."""
    nx, per_slab, slabs = (100, 60, 4) if QUICK else (200, 125, 8)
    t_end = 0.032 * per_slab * slabs * 200 / nx
    base = ["--u0", "exp(-(x - 10)**2/2)", "--length", "20", "--degree", 2, "--nx", nx,
            "--t-end", t_end, "--elements", per_slab * slabs, "--slabs", slabs]
    rows = []
    for mode, extra in (("reuse", []), ("rebuild", ["--slab-rebuild"])):
        firsts, others = [], []
        execute([*base, *extra])  # warm the JIT cache
        for _ in range(3):
            report = execute([*base, *extra])
            firsts.append(report["slab_first_s"])
            others.append(report["slab_median_s"])
        rows.append({"mode": mode, "slab_dofs": report["slab_dofs"], "slabs": slabs,
                     "time_levels_per_slab": 2 * per_slab,
                     "first_slab_s": statistics.median(firsts),
                     "later_slab_s": statistics.median(others), "runs": 3})
    levels = 2 * per_slab
    newmark = ["--method", "newmark", "--u0", "exp(-(x - 10)**2/2)", "--length", "20",
               "--degree", 2, "--nx", nx, "--t-end", t_end / slabs, "--elements", levels,
               "--dt-first", t_end / slabs / levels]
    seconds, report, runs = median_run(lambda: (work_seconds(execute(newmark)), None))
    rows.append({"mode": "newmark, same time levels", "slab_dofs": (2 * nx + 1),
                 "slabs": 1, "time_levels_per_slab": levels, "first_slab_s": seconds,
                 "later_slab_s": seconds, "runs": runs})
    reuse_row = rows[0]
    for row in rows:
        row["first_over_later"] = round(reuse_row["first_slab_s"] / reuse_row["later_slab_s"],
                                        2)
        row["later_over_newmark"] = round(reuse_row["later_slab_s"] / seconds, 2)
        print(row)
    write_rows("slabs_reuse", rows)

    def paint(axes):
        ax = axes[0, 0]
        labels = ["first slab", "later slab (reused)", "later slab (rebuilt)",
                  f"Newmark, {levels} steps"]
        heights = [rows[0]["first_slab_s"], rows[0]["later_slab_s"], rows[1]["later_slab_s"],
                   seconds]
        ax.bar(labels, heights, color=["tab:blue", "tab:green", "tab:orange", "tab:red"])
        for i, value in enumerate(heights):
            ax.text(i, value, f"{value * 1e3:.1f} ms", ha="center", va="bottom", fontsize=8)
        ax.set_ylabel("seconds (median of 3)")

    figure("slabs_reuse", f"One slab of {rows[0]['slab_dofs']} DOFs (Q2): reuse of its "
           "factorization", paint, size=(8, 4.5))


def memory():
    """Peak RSS after the second and after the last of many slabs (a fresh process)."""
    slabs = 10 if QUICK else 40
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "m.json"
        command = [sys.executable, "-m", "app.wave", "--degree", "2", "--nx", "200",
                   "--u0", "exp(-(x - 10)**2/2)", "--t-end", str(0.032 * 125 * slabs),
                   "--elements", str(125 * slabs), "--slabs", str(slabs), "--json", str(out),
                   "--quiet"]
        subprocess.run(command, cwd=ROOT, check=True)
        report = json.loads(out.read_text())
    row = {"slabs": slabs, "slab_dofs": report["slab_dofs"],
           "peak_rss_mb_slab2": report["peak_rss_mb_slab2"],
           "peak_rss_mb_end": report["peak_rss_mb_end"],
           "growth_percent": round(100 * (report["peak_rss_mb_end"]
                                          / report["peak_rss_mb_slab2"] - 1), 2)}
    print(row)
    write_rows("slabs_memory", [row])


def handoffs():
    """Error at T of every hand-off against the whole domain, for slab sizes and meshes."""
    from app.checks.stability import largest_stable_step, wave_frequency_bound

    rows = []
    meshes = {1: (40, 80), 2: (20, 40), 3: (20, 40)}
    t_end = 8.0
    for scenario, data in (("pulse", PULSE), ("manufactured", MANUFACTURED)):
        for k, grids in meshes.items():
            for nx in grids:
                h_t = 0.8 * largest_stable_step(wave_frequency_bound(k, 1.0, 20 / nx), k)
                n = int(np.ceil(t_end / h_t))
                axis = ["--degree", k, "--nx", nx, "--t-end", t_end, "--elements", n]
                whole = execute([*data, *axis])["max_error_final"]
                for per_slab in (1, 4, 16):
                    slabs = max(1, n // per_slab)
                    for handoff, extra in (("weak", []), ("residual", []), ("derivative", []),
                                           ("derivative, small last element",
                                            ["--slab-dt-last", h_t / 100])):
                        if per_slab == 1 and extra:
                            continue
                        # a small last element is one element more a slab, the others as before
                        grid = axis if not extra else [*axis[:-1], n + slabs]
                        report = execute([*data, *grid, "--slabs", slabs,
                                          "--handoff", handoff.split(",")[0], *extra])
                        rows.append({"scenario": scenario, "degree": k, "nx": nx,
                                     "elements": n, "elements_per_slab": per_slab,
                                     "handoff": handoff, "whole_error": whole,
                                     "error_final": report["max_error_final"],
                                     "over_whole": report["max_error_final"] / whole})
                        print(rows[-1])
    write_rows("handoff", rows)

    def paint(axes):
        for col, scenario in enumerate(("pulse", "manufactured")):
            ax = axes[0, col]
            for handoff, marker in (("weak", "o"), ("residual", "s"), ("derivative", "^"),
                                    ("derivative, small last element", "v")):
                for k, colour in zip((1, 2, 3), ("tab:blue", "tab:orange", "tab:green")):
                    pts = [(r["elements_per_slab"], r["over_whole"]) for r in rows
                           if r["scenario"] == scenario and r["handoff"] == handoff
                           and r["degree"] == k and r["nx"] == meshes[k][-1]]
                    if pts:
                        ax.loglog(*zip(*sorted(pts)), marker=marker, color=colour,
                                  label=f"{handoff}, k={k}", ms=4)
            ax.set_xlabel("time elements a slab")
            ax.set_ylabel("error at T / whole-domain error")
            ax.set_title(scenario, fontsize=9)
            ax.grid(alpha=0.3, which="both")
        axes[0, 1].legend(fontsize=6, ncol=2)

    figure("handoff", "Slab hand-offs against the whole-domain solve (finer mesh of each k)",
           paint, shape=(1, 2), size=(13, 5))


def long_scene():
    """The long-pulse scene in slabs, as a user runs it (a fresh process)."""
    scene = "long-pulse"
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "l.json"
        extra = ["--t-end", "100", "--elements", "1112", "--slabs", "10"] if QUICK else []
        subprocess.run([sys.executable, "-m", "app.wave", "--scene", scene, *extra, "--json",
                        str(out), "--quiet"], cwd=ROOT, check=True)
        report = json.loads(out.read_text())
    row = {"scene": scene, "dofs": report["dofs"], "slabs": report["slabs"],
           "slab_dofs": report["slab_dofs"], "slab_first_s": report["slab_first_s"],
           "slab_median_s": report["slab_median_s"],
           "total_s": round(sum(report["timings_s"].values()), 2),
           "peak_rss_mb": report["peak_rss_mb_end"],
           # 2.0 kB a DOF: the peak memory of the whole-domain solve at 1.7e6 DOFs (parallel.csv)
           "whole_domain_estimate_gb": round(report["dofs"] * 2.0e3 / 1e9, 1),
           "max_error_final": report["max_error_final"]}
    print(row)
    write_rows("slabs_long", [row])


LEVEL_MESHES = ((3, 40), (3, 160), (2, 160))  # (degree, nx): the meshes of issue 13


def levels(meshes=LEVEL_MESHES, steps=400 if QUICK else 2000, rounds=3 if QUICK else 11):
    """Per time level: a later one-element slab (level map) against a Newmark step on the same
    P_k mesh, and both against minimal petsc4py loops of their algebra (the floor).

    Slab: its slab_median_s / k; Newmark: its solve phase / steps (its factorization
    included); floors: one MatMult + one KSPSolve a slab (the product's own matrices B, G of
    app/spacetime/level_map.py), one MatMult + one KSPSolve + three vector updates a step. The four
    are interleaved, ``rounds`` times; the medians and the best of the rounds are written (on a
    busy machine the best is the uncontended figure), ratios of the same run.
    """
    from app.checks.stability import largest_stable_step, wave_frequency_bound

    rows = []
    for k, nx in meshes:
        h = 0.8 * largest_stable_step(wave_frequency_bound(k, 1.0, 20 / nx), k)
        axis = ["--u0", "exp(-(x - 10)**2)", "--length", 20, "--degree", k, "--nx", nx,
                "--t-end", h * steps, "--elements", steps, "--dt-first", h]
        pwr, newmark = [*axis, "--slabs", steps], [*axis, "--method", "newmark"]
        floors = _minimal_loops(k, nx, h, steps)
        runs = {"slab": lambda pwr=pwr, k=k: execute(pwr)["slab_median_s"] / k,
                "newmark": lambda newmark=newmark: execute(newmark)["timings_s"]["solve"]
                / steps,
                "minimal_slab": lambda slab=floors[0], k=k: slab() / k,
                "minimal_newmark": floors[1]}
        samples = {name: [] for name in runs}
        for run in runs.values():
            run()  # warm
        for _ in range(rounds):
            for name, run in runs.items():
                samples[name].append(run())
        row = {"degree": k, "nx": nx, "positions": k * nx + 1, "steps": steps,
               "rounds": rounds}
        for statistic, suffix in ((statistics.median, ""), (min, "_best")):
            us = {name: 1e6 * statistic(values) for name, values in samples.items()}
            row.update({f"{name}{suffix}_us": round(value, 3) for name, value in us.items()})
            row.update({f"slab_over_newmark{suffix}": round(us["slab"] / us["newmark"], 3),
                        f"slab_over_minimal{suffix}": round(us["slab"] / us["minimal_slab"], 3),
                        f"newmark_over_minimal{suffix}":
                        round(us["newmark"] / us["minimal_newmark"], 3)})
        print(row)
        rows.append(row)
    write_rows("slabs_levels", rows)
    _paint_levels(rows)


def _minimal_loops(k, nx, h, steps):
    """Timed minimal loops: (one-element slabs, Newmark steps), each a function giving the
    seconds per slab / step of ``steps`` of them."""
    import time

    from mpi4py import MPI
    from petsc4py import PETSc

    from app import wave
    from app.cli import wave_run
    from app.spacetime.level_map import LevelMap
    from app.spacetime.slabs import SlabShape
    from app.common.timing import Phases

    values = wave_run.resolve(wave.OPTIONS, [str(a) for a in ["--degree", k, "--nx", nx,
                                                                "--quiet"]], wave.PROG,
                              wave_run.__doc__, "wave")
    shape = SlabShape(values, [0.0, h], MPI.COMM_SELF, Phases(), None, continuation=True)
    level_map = LevelMap(shape.handoff_matrix, shape.columns)
    B, G = level_map.B.copy(), level_map.G.copy()
    level_map.destroy(), shape.destroy()
    M, K = _mass_and_stiffness(k, nx)
    E = M.copy()
    E.axpy(0.25 * h * h, K)
    K.scale(-1.0)

    def solver(A, options):
        ksp = PETSc.KSP().create(PETSc.COMM_SELF)
        ksp.setOperators(A)
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("petsc")
        if options:
            ksp.getPC().setFactorOrdering("natural")
        ksp.setUp()
        return ksp

    slab_ksp, step_ksp = solver(B, True), solver(E, False)
    x, b = B.createVecRight(), B.createVecLeft()
    x.setRandom()

    def slab():
        start = time.perf_counter()
        for _ in range(steps):
            G.mult(x, b)
            slab_ksp.solve(b, x)
        return (time.perf_counter() - start) / steps

    u, v, a, a_new, rhs = (M.createVecRight() for _ in range(5))
    u.setRandom()

    def step():
        nonlocal a, a_new
        c, q = 0.25 * h * h, 0.5 * h
        start = time.perf_counter()
        for _ in range(steps):
            u.maxpy((h, c), (v, a))
            K.mult(u, rhs)
            step_ksp.solve(rhs, a_new)
            u.axpy(c, a_new)
            v.maxpy((q, q), (a, a_new))
            a, a_new = a_new, a
        return (time.perf_counter() - start) / steps

    return slab, step


def _mass_and_stiffness(k, nx):
    """The P_k mass and stiffness matrices of [0, 20] in nx elements."""
    import dolfinx.fem.petsc
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    from app.common.compat import lagrange_element
    from app.common.jit import compile_forms, function_space

    mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, nx, [0.0, 20.0])
    V = function_space(mesh, lagrange_element("interval", k))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    forms = compile_forms({"m": u * v * ufl.dx, "k": u.dx(0) * v.dx(0) * ufl.dx})
    matrices = [dolfinx.fem.petsc.assemble_matrix(forms[key]) for key in ("m", "k")]
    for matrix in matrices:
        matrix.assemble()
    return matrices


def _paint_levels(rows):
    def paint(axes):
        ax = axes[0, 0]
        names = ("slab", "newmark", "minimal_slab", "minimal_newmark")
        labels = ("PWR slab, a level", "Newmark, a step", "minimal slab loop, a level",
                  "minimal Newmark loop, a step")
        width = 0.2
        for i, (name, label) in enumerate(zip(names, labels)):
            heights = [row[f"{name}_us"] for row in rows]
            where = np.arange(len(rows)) + (i - 1.5) * width
            ax.bar(where, heights, width, label=label)
            ax.plot(where, [row[f"{name}_best_us"] for row in rows], "k_", ms=14,
                    label="best of the rounds" if i == 0 else None)
        ax.set_xticks(np.arange(len(rows)))
        ax.set_xticklabels([f"P{r['degree']}, nx = {r['nx']}" for r in rows])
        ax.set_ylabel("microseconds (bars: median; dashes: best)")
        ax.legend(fontsize=8)

    figure("slabs_levels", "A time level: one-element PWR slab (level map) against Newmark "
           "and the minimal loops, one rank", paint, size=(8, 4.5))


def main(parts=("reuse", "levels", "memory", "handoffs", "long_scene")):
    quiet()
    for part in parts:
        globals()[part]()


if __name__ == "__main__":
    main()
