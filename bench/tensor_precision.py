"""The tensor benchmark (issue 19, items 8 and 9), its driver: search, best runs, goals.

    /usr/bin/python3 -m bench.tensor_precision [SCENARIO ...]   # all by default

The scenarios, the configurations, the search and the reruns are bench/tensor_search.py's;
this module runs them and writes the files.

Per scenario it writes bench/results/tensor_precision-NAME_search.csv (every configuration
of the search), ..._runs.csv (the best runs rerun, each in its own process: one row per run
and round, with the load average), ..._best.csv (per target and method: the best
configuration, its median phases and peak memory, and the paired ratios of the best PWR to
the best Newmark and Gauss-Legendre) and ..._goals.csv (PWR against Gauss-Legendre on one
time axis, mesh and solver: per element and fixed cost). Then :func:`summary` gathers every
scenario's files present into tensor_precision_best.csv, tensor_goals.csv and their PNGs
(``python -m bench.tensor_precision summary`` derives them again from _search and _runs).
"""

import csv
import os
import subprocess
import sys

import numpy as np

from bench.common import RESULTS, figure, quiet, write_rows
from bench.tensor_search import (
    METHODS,
    SCENARIO_NAMES,
    TARGETS,
    args_of,
    best_configs,
    paired_ratio,
    rerun,
    search,
)

PHASES = ("mesh_s", "assembly_s", "setup_s", "first_slab_s", "later_slabs_s",
          "postprocess_s", "work_s", "peak_rss_mb", "vmhwm_mb")


def later_of(run):
    """A stepped run's later slabs: its work less every other phase (the whole stepping
    loop but the first step; rows written before one_run counted the loop so)."""
    if run.get("assembly") == "spacetime":
        return float(run["later_slabs_s"])
    return float(run["work_s"]) - sum(float(run[key]) for key in
                                      ("mesh_s", "assembly_s", "setup_s", "first_slab_s"))


def best_pwr_ratio(runs, pwr_labels, other_label):
    """Median over rounds of min(PWR labels' work_s) / other's work_s, with the ratios."""
    rounds = sorted({r["round"] for r in runs})
    ratios = []
    for n in rounds:
        pwr = [float(r["work_s"]) for r in runs if r["round"] == n and r["label"] in pwr_labels]
        other = [float(r["work_s"]) for r in runs if r["round"] == n and r["label"] == other_label]
        if pwr and other:
            ratios.append(min(pwr) / other[0])
    return (float(np.median(ratios)) if ratios else None), ratios


def best_rows(scenario, best, runs):
    """The best configuration of each target and method with its rerun medians."""
    out = []
    for target in TARGETS:
        chosen = {m: best.get((scenario, target, m)) for m in METHODS}
        for method, row in chosen.items():
            entry = {"scenario": scenario, "target": target, "method": method,
                     "configuration": None if row is None else row["name"]}
            mine = [] if row is None else [{**r, "later_slabs_s": later_of(r)} for r in runs
                                           if r["label"] == row["name"]]
            for key in ("error_final", "dofs", "positions", "time_levels"):
                entry[key] = mine[0][key] if mine else None
            for key in PHASES:
                entry[key] = round(float(np.median([float(r[key]) for r in mine])), 6) \
                    if mine else None
            entry["rounds"] = len(mine)
            if method == "pwr-tensor":
                pwr = [chosen[m]["name"] for m in ("pwr-tensor", "pwr-spacetime") if chosen[m]]
                for other in ("newmark", "gauss"):
                    ratio, each = (None, []) if not pwr or chosen[other] is None else \
                        best_pwr_ratio(runs, pwr, chosen[other]["name"])
                    entry[f"best_pwr_over_{other}"] = None if ratio is None else round(ratio, 3)
                    entry[f"best_pwr_over_{other}_rounds"] = " ".join(f"{r:.3f}" for r in each)
            out.append(entry)
    return out


def goal_jobs(scenario, best):
    """PWR (tensor) on the axis and mesh of its best run at 1e-5 (else the smallest target
    it reaches) against Gauss-Legendre s = k on the same axis, both with PETSc's LU."""
    row = next((best[(scenario, t, "pwr-tensor")] for t in (1e-5, 1e-6, 1e-4)
                if (scenario, t, "pwr-tensor") in best), None)
    if row is None:
        return []
    args = args_of(row)
    i = args.index("--assembly")
    base = args[:i] + args[i + 2:]
    if "--stabilization" in base:
        j = base.index("--stabilization")
        base = base[:j] + base[j + 2:]
    gauss = [*base, "--method", "gauss", "--stages", str(row["degree"]), "--solver", "petsc"]
    return [("pwr " + row["name"], scenario, [*args, "--solver", "petsc"]),
            (f"gauss s={row['degree']} same axis", scenario, gauss)]


def goal_rows(scenario, jobs, runs):
    """Goals 1 and 2 of the pair (per later element or step; fixed = work - later)."""
    if not jobs:
        return []
    (pwr, *_), (gauss, *_) = jobs
    for r in runs:
        levels = max(1, int(r["time_levels"]) - 1)
        r["later_per_level_s"] = later_of(r) / levels
        r["fixed_s"] = float(r["work_s"]) - later_of(r)
    entry = {"scenario": scenario, "pwr": pwr, "gauss": gauss}
    for key in ("later_per_level_s", "fixed_s", "work_s", "peak_rss_mb", "error_final"):
        for name, label in (("pwr", pwr), ("gauss", gauss)):
            values = [float(r[key]) for r in runs if r["label"] == label]
            entry[f"{name}_{key}"] = float(np.median(values)) if values else None
    for key, goal in (("later_per_level_s", 1.0), ("fixed_s", 1.2)):
        ratio, each = paired_ratio(runs, pwr, gauss, key)
        entry[f"ratio_{key}"] = None if ratio is None else round(ratio, 3)
        entry[f"ratio_{key}_rounds"] = " ".join(f"{r:.3f}" for r in each)
        entry[f"goal_{key}_met"] = None if ratio is None else ratio <= goal
    entry["loadavg_1min"] = float(np.median([float(r["loadavg_1min"]) for r in runs]))
    return [entry]


def run_scenario(scenario, reuse=False):
    """Search (``reuse``: the search file there), best reruns and goal pair of one
    scenario, into its four files."""
    stem = f"tensor_precision-{scenario}"
    # the search in a process of its own: this one stays small, so that the ru_maxrss its
    # children inherit at their start (Linux keeps the larger of the parent's) is its ~40 MB
    if not (reuse and _read(stem + "_search")):
        subprocess.run([sys.executable, "-c", "from bench.tensor_precision import search_file; "
                        f"search_file({scenario!r})"], cwd=RESULTS.parent.parent,
                       check=True)
    rows = _read(stem + "_search")
    best = best_configs(rows)
    # PWR_BENCH_RERUN_MAX_S: leave out best runs whose search run took longer (said)
    longest = float(os.environ.get("PWR_BENCH_RERUN_MAX_S", "inf"))
    chosen = {row["name"]: row for row in best.values()}.values()
    for row in chosen:
        if float(row["work_s"]) > longest:
            print(f"not rerun ({row['work_s']} s in the search): {row['name']}", flush=True)
    jobs = [(row["name"], scenario, args_of(row)) for row in chosen
            if float(row["work_s"]) <= longest]
    runs = rerun(jobs)
    pairs = goal_jobs(scenario, best)
    write_rows(stem + "_runs", runs + rerun(pairs))
    derive(scenario)


def derive(scenario):
    """A scenario's _best and _goals files from its _search and _runs files."""
    stem = f"tensor_precision-{scenario}"
    best = best_configs(_read(stem + "_search"))
    runs = [{**r, "round": int(r["round"])} for r in _read(stem + "_runs")]
    pairs = goal_jobs(scenario, best)
    labels = {label for label, *_ in pairs}
    write_rows(stem + "_best", best_rows(scenario, best,
                                         [r for r in runs if r["label"] not in labels]))
    write_rows(stem + "_goals", goal_rows(scenario, pairs,
                                          [r for r in runs if r["label"] in labels]))


def search_file(scenario):
    """The search of one scenario into tensor_precision-NAME_search.csv."""
    quiet()
    write_rows(f"tensor_precision-{scenario}_search", search(scenario))


def _read(name):
    path = RESULTS / f"{name}.csv"
    if not path.exists():
        return []
    with open(path) as stream:
        return list(csv.DictReader(stream))


def summary():
    """Every scenario's _best and _goals files present, gathered, with their figures."""
    best, goals, search_rows = [], [], {}
    for name in SCENARIO_NAMES:
        if _read(f"tensor_precision-{name}_runs"):
            derive(name)
        best += _read(f"tensor_precision-{name}_best")
        goals += _read(f"tensor_precision-{name}_goals")
        search_rows[name] = _read(f"tensor_precision-{name}_search")
    search_rows = {k: v for k, v in search_rows.items() if v}
    if best:
        write_rows("tensor_precision_best", best)
    if goals:
        write_rows("tensor_goals", goals)
    if search_rows:
        draw(search_rows, best)
    if goals:
        draw_goals(goals)


def draw(search_rows, best):
    colours = dict(zip(METHODS, ("tab:blue", "tab:purple", "tab:red", "tab:orange")))

    def paint(axes):
        for ax, (scenario, rows) in zip(axes.flat, search_rows.items()):
            for method, colour in colours.items():
                pts = [(float(r["work_s"]), float(r["error_final"])) for r in rows
                       if r["method"] == method]
                if pts:
                    ax.loglog(*zip(*pts), ".", color=colour, alpha=0.3, ms=3)
                chosen = [(float(b["work_s"]), float(b["error_final"])) for b in best
                          if b["scenario"] == scenario and b["method"] == method
                          and b["work_s"] not in ("", None)]
                if chosen:
                    ax.loglog(*zip(*chosen), "o", color=colour, ms=5, label=method)
            for target in TARGETS:
                ax.axhline(target, color="0.6", lw=0.5, ls=":")
            ax.set_title(scenario, fontsize=9)
            ax.set_xlabel("work time [s]")
            ax.set_ylabel("max error at T")
            ax.legend(fontsize=6)
    n = len(search_rows)
    figure("tensor_precision", "Search runs (dots, one timing) and the best runs per target "
           "(circles: median of the reruns, each in its own process)", paint,
           shape=(1, n), size=(max(9.0, 3.6 * n), 4.0))


def draw_goals(goals):
    def paint(axes):
        ax = axes[0, 0]
        x = np.arange(len(goals))
        for offset, key, label in ((-0.2, "ratio_later_per_level_s", "later element / GL step"),
                                   (0.2, "ratio_fixed_s", "fixed cost PWR / GL")):
            ax.bar(x + offset, [float(g[key] or "nan") for g in goals], 0.4, label=label)
        ax.axhline(1.0, color="k", lw=0.6)
        ax.axhline(1.2, color="k", lw=0.6, ls="--")
        ax.set_xticks(x)
        ax.set_xticklabels([g["scenario"] for g in goals], fontsize=7)
        ax.set_ylabel("paired ratio (median of rounds)")
        ax.legend(fontsize=7)
    figure("tensor_goals", "Goals 1 and 2: PWR (tensor) against Gauss-Legendre s = k, same "
           "time axis, mesh and solver (goal: <= 1 and <= 1.2)", paint)


def main(argv=None):
    """Every scenario, or the named ones (``summary``: only gather the files present)."""
    argv = list(argv or [])
    quiet()
    if argv == ["summary"]:
        summary()
        return
    reuse = "--reuse-search" in argv  # rerun the best runs of a search already made
    argv = [a for a in argv if a != "--reuse-search"]
    unknown = set(argv) - set(SCENARIO_NAMES)
    if unknown:
        raise SystemExit(f"unknown scenario {sorted(unknown)[0]!r} "
                         f"(known: {', '.join(SCENARIO_NAMES)})")
    for scenario in argv or SCENARIO_NAMES:
        run_scenario(scenario, reuse)
    summary()  # matplotlib only now: the runs' processes start from a small one


if __name__ == "__main__":
    main(sys.argv[1:])
