"""Scaling runs of the tensor path (issue 19, item 8): the largest 2D and 3D problems
(spatial DOFs x time levels) solved within a memory cap and a time cap, with a direct
spatial solver (MUMPS) and with AMG, and 1 against 2 ranks at the largest 2D size.

    /usr/bin/python3 -m bench.scaling --memory-gb 6 --minutes 3
    make bench-scaling SCALING_GB=24 SCALING_MINUTES=10     # the same, other caps

The problems: the standing modes of bench/tensor_search.py (``membrane``: [0, 2] x
[0, 1]; ``box``: the unit cube, fixed faces), Q2, stabilized PWR with time elements of 2
h_x / a, so that the time levels grow with the mesh. Each series refines the mesh by
sqrt(2) in x (2D) or 2^(1/3) (3D) per run, each run in its own process
(bench/one_run.py) under a watchdog that ends it at the time cap or when the resident
memory of its processes passes the memory cap. A run predicted (from the previous run,
time and memory growing with the space-time DOFs) above 1.3 times a cap is not started.
Writes bench/results/scaling-GBgb-MINmin.csv (rows labelled with the caps) and its PNG.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from app.common.launch import launch_environment, mpirun_prefix
from bench.common import QUICK, RESULTS, figure, write_rows

SERIES = {2: [int(round(32 * 2 ** (i / 2))) for i in range(14)],
          3: [int(round(6 * 2 ** (i / 3))) for i in range(14)]}
DATA = {2: ["--length", 2.0, "--height", 1.0, "--u0", "sin(pi*x/2)*sin(pi*y)",
            "--left", 0, "--right", 0, "--bottom", 0, "--top", 0, "--t-end", 2.0],
        3: ["--length", 1.0, "--height", 1.0, "--depth", 1.0,
            "--u0", "sin(pi*x)*sin(pi*y)*sin(pi*z)", "--left", 0, "--right", 0, "--bottom", 0,
            "--top", 0, "--front", 0, "--back", 0, "--t-end", 1.0]}
SCENARIO = {2: "membrane", 3: "box"}


def case_args(dim, nx, solver, method="pwr"):
    """app.wave options of one scaling run: Q2, stabilized, h_t = 2 h_x / a (``newmark``:
    Newmark on the same time axis, one spatial factor or hierarchy: goal 4's yardstick)."""
    length, t_end = (2.0, 2.0) if dim == 2 else (1.0, 1.0)
    space = ["--nx", nx, "--ny", nx // 2] if dim == 2 else ["--nx", nx, "--ny", nx, "--nz", nx]
    n = max(4, int(np.ceil(t_end / (2 * length / nx))))
    method = ["--stabilization", "projection", "--assembly", "tensor"] if method == "pwr" \
        else ["--method", "newmark"]
    return [*DATA[dim], *space, "--degree", 2, *method, "--elements", n + 1,
            "--dt-first", (t_end / n) ** 2 / t_end, "--solver", solver, "--allow-large"]


def tree_rss_mb(pid):
    """Resident memory of a process and its descendants, MB (from /proc)."""
    children, rss = {}, {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            children.setdefault(int(fields[1]), []).append(int(entry.name))
            rss[int(entry.name)] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
        except (OSError, IndexError, ValueError):
            continue
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0.0)
        todo += children.get(p, [])
    return total


def watched(command, memory_mb, seconds):
    """Run ``command`` in a session of its own; (status, figures or None, wall s, largest
    tree RSS seen in MB). status: ok, time cap, memory cap or failed."""
    start, largest = time.perf_counter(), 0.0
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True, cwd=RESULTS.parent.parent,
                             env=launch_environment())
    status = None
    while child.poll() is None:
        largest = max(largest, tree_rss_mb(child.pid))
        if largest > memory_mb:
            status = "memory cap"
        elif time.perf_counter() - start > seconds:
            status = "time cap"
        if status:
            os.killpg(child.pid, signal.SIGKILL)
            break
        time.sleep(0.25)
    out, err = child.communicate()
    wall = time.perf_counter() - start
    figures = next((json.loads(line[8:]) for line in out.splitlines()
                    if line.startswith("ONE_RUN ")), None)
    if status is None:
        status = "ok" if figures is not None else "failed: " + err.strip()[-200:]
    return status, figures, wall, largest


def series(dim, solver, caps, ranks=1, sizes=None, method="pwr"):
    """Rows of one series, refining until a run passes a cap or is predicted to."""
    memory_mb, seconds = caps[0] * 1024, caps[1] * 60
    rows, last = [], None
    for nx in sizes or SERIES[dim]:
        args = case_args(dim, nx, solver, method)
        if last is not None:
            growth = _dofs(dim, nx) / _dofs(dim, last["nx"])
            if last["wall_s"] * growth > 1.3 * seconds or \
                    last["tree_peak_mb"] * growth > 1.3 * memory_mb:
                rows.append({**_labels(dim, solver, ranks, nx, caps),
                             "status": "predicted over a cap, not run"})
                break
        command = [sys.executable, "-m", "bench.one_run", SCENARIO[dim], *map(str, args)]
        if ranks > 1:
            command = [*mpirun_prefix(ranks), *command]
        load = os.getloadavg()[0]
        status, figures, wall, largest = watched(command, memory_mb, seconds)
        row = {**_labels(dim, solver, ranks, nx, caps), "method": method, "status": status,
               "wall_s": round(wall, 3), "tree_peak_mb": round(largest, 1),
               "loadavg_1min": round(load, 2), **(figures or {})}
        rows.append(row)
        print({k: row.get(k) for k in ("dim", "solver", "ranks", "nx", "status", "dofs",
                                       "wall_s", "tree_peak_mb")}, flush=True)
        if status != "ok":
            break
        last = row
    return rows


def _dofs(dim, nx):
    """Space-time DOFs of a scaling run (positions x time levels)."""
    positions = (2 * nx + 1) * (nx + 1) if dim == 2 else (2 * nx + 1) ** 3
    n = max(4, int(np.ceil(nx / 2)))  # h_t = 2 h_x: T / h_t = nx / 2 in both
    return positions * (2 * (n + 1) + 1)


def _labels(dim, solver, ranks, nx, caps):
    return {"caps": f"{caps[0]:g} GB / {caps[1]:g} min", "memory_cap_gb": caps[0],
            "time_cap_min": caps[1], "dim": dim, "solver": solver, "ranks": ranks, "nx": nx}


def largest(rows):
    """The last ok row of each (dim, solver, ranks)."""
    found = {}
    for row in rows:
        if row["status"] == "ok" and row.get("method") == "pwr":
            found[(row["dim"], row["solver"], row["ranks"])] = row
    return found


def draw(rows, name):
    def paint(axes):
        ax = axes[0, 0]
        for (dim, solver, ranks) in dict.fromkeys((r["dim"], r["solver"], r["ranks"])
                                                  for r in rows):
            ok = [r for r in rows if (r["dim"], r["solver"], r["ranks"]) == (dim, solver, ranks)
                  and r["status"] == "ok" and r["method"] == "pwr"]
            if ok:
                ax.loglog([r["dofs"] for r in ok], [r["work_s"] for r in ok], "-o", ms=3,
                          label=f"{dim}D {solver}, {ranks} rank(s)")
        ax.set_xlabel("spatial DOFs x time levels")
        ax.set_ylabel("work time [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    figure(name, f"Scaling of the tensor path (Q2, stabilized) within {rows[0]['caps']}",
           paint)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--memory-gb", type=float, default=1.0 if QUICK else 6.0)
    parser.add_argument("--minutes", type=float, default=0.5 if QUICK else 3.0)
    parser.add_argument("--dims", type=int, nargs="+", default=[2, 3])
    parser.add_argument("--solvers", nargs="+", default=["mumps", "amg"])
    parser.add_argument("--nx", type=int, nargs="+", default=None,
                        help="these sizes only (one a dimension), no 2-rank run")
    parser.add_argument("--label", default="", help="appended to the file name")
    options = parser.parse_args(argv)
    caps = (options.memory_gb, options.minutes)
    name = f"scaling-{caps[0]:g}gb-{caps[1]:g}min{options.label}"
    rows = []
    for i, dim in enumerate(options.dims):
        for solver in options.solvers:
            rows += series(dim, solver, caps, sizes=options.nx and [options.nx[i]])
            top = largest(rows).get((dim, solver, 1))
            if top is not None:  # goal 4: Newmark's one factor or hierarchy, same mesh
                rows += series(dim, solver, caps, sizes=[top["nx"]], method="newmark")
            write_rows(name, rows)
    top = largest(rows).get((2, "mumps", 1))
    if top is not None and options.nx is None:  # 1 against 2 ranks at the largest 2D size
        for ranks in (2, 1):
            rows += series(2, "mumps", caps, ranks=ranks, sizes=[top["nx"]])
    write_rows(name, rows)
    draw(rows, name)


if __name__ == "__main__":
    main()
