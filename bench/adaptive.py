"""Adaptive slabs (``--adapt``) against uniform slabs: DOF-levels, time and memory at an error.

Scenarios of bench/work_precision.py, tuned on nothing here: ``pulse`` (scenes/pulse.toml,
L = 20, T = 16) and ``narrow`` (u0 = exp(-((x - 23)/0.8)^2), L = 60, a = 2.5, T = 20: the
long-domain case, a pulse of width 0.8 in a domain 75 times as long); and ``strip``, the
2D long-domain case: a plane pulse u0 = exp(-(x - 10)^2) moving right (v0 = -u0') along
the rectangle [0, 60] x [0, 2], free sides, T = 20, exact u = u0(x - t) (it stays 30 away
from the right end; a height of 2 so that blocks of 4 divide --ny at every mesh). Both
methods run the tensor path, plain PWR at 80 % of its
stability limit (the fine cells' limit), the first element h^2/T, degrees 2 and 3 on the
work-precision meshes:
- ``uniform``: every element on the uniform mesh of --nx (x --ny) cells (no slabs: on the
  tensor path slabs change nothing but the report); in 2D Q_k on squares, the best uniform
  configuration (P_k triangles of the same grid have fewer DOFs' worth of accuracy and a
  stability limit 8-22 % shorter);
- ``adaptive``: --adapt, a mesh every slab, the slab (and so the margin a x its length)
  about two coarse cells of travel, for coarse cells of 4 and 16 fine ones (2D: 4 and 8
  where they divide --ny) and indicator thresholds 1e-3 and 1e-6; in 2D P_k triangles at
  80 % of their own limit.

Work time is bench.common.work_seconds (mesh, compile, assemble, solve; the adaptive
hand-offs too), the median of 3 runs after a warm one (``strip``: one, after a warm one; its
runs take up to a minute), timed with ``--exact none``; the
error at T is the max over the final nodes against the exact solution (d'Alembert with
reflections). DOF-levels are the report's ``dofs``: spatial DOFs times time levels,
summed over the slabs. Peak memory is the peak RSS of a fresh process running the
configuration once.

Writes bench/results/adaptive.csv (every configuration), adaptive_table.csv (per scenario
and target error 1e-4, 1e-5, 1e-6: each method's fastest run at or below it, its
DOF-levels, time and peak RSS, the fewest DOF-levels any of its runs needs there, and the
ratios uniform / adaptive) and adaptive.png (error against time and against DOF-levels).
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from bench.common import QUICK, figure, work_seconds, write_rows
from bench.work_precision import SCENARIOS, exact_solution

CASES = ("pulse", "narrow", "strip")
STRIP = {"data": ["--length", 60, "--height", 2, "--u0", "exp(-(x - 10)**2)",
                  "--v0", "2*(x - 10)*exp(-(x - 10)**2)"],
         "t_end": 20.0, "length": 60.0, "height": 2.0, "alpha": 1.0,
         "grids": {2: (240, 360, 480), 3: (240, 360, 480)}, "coarse": (4, 8), "timed": 1}
TARGETS = (1e-4, 1e-5, 1e-6)
DEGREES = (2, 3)
COARSE = (4, 16)
THRESHOLDS = (1e-3, 1e-6)
TIMED = 3  # timed runs after the warm one, their median (the CSV's ``runs``)


def scenario_spec(scenario) -> dict:
    return STRIP if scenario == "strip" else SCENARIOS[scenario]


def _elements(spec, k, h_x, triangles=False):
    """Time elements at 80 % of the stability limit (the fine cells', 2D: h_y = h_x)."""
    from app.checks.stability import largest_stable_step, wave_frequency_bound
    from app.cli.wave_checks import fine_triangles_frequency

    sizes = (h_x,) if "height" not in spec else (h_x, h_x)
    w_max = fine_triangles_frequency(k, spec["alpha"], *sizes) if triangles else \
        wave_frequency_bound(k, spec["alpha"], *sizes)
    return int(np.ceil(spec["t_end"] / (0.8 * largest_stable_step(w_max, k)) - 1e-9))


def configurations(scenario, k, nx):
    """(name, row fields, arguments) of the uniform run and the adaptive ones on a mesh."""
    spec = scenario_spec(scenario)
    t_end, alpha, length = spec["t_end"], spec["alpha"], spec["length"]
    h_x = length / nx
    ny = None if "height" not in spec else int(round(spec["height"] / h_x))

    def base(triangles=False):
        n = _elements(spec, k, h_x, triangles)
        return n, [*spec["data"], "--t-end", t_end, "--nx", nx,
                   *([] if ny is None else ["--ny", ny]), "--degree", k, "--assembly",
                   "tensor", "--elements", n + 1, "--dt-first", (t_end / n) ** 2 / t_end]

    n, args = base()
    row = {"scenario": scenario, "degree": k, "nx": nx, "elements": n + 1}
    out = [(f"uniform k={k} nx={nx}", {**row, "method": "uniform"}, args)]
    n, args = base(triangles=ny is not None)
    for coarse in spec.get("coarse", COARSE):
        if coarse * 4 > nx or (ny is not None and ny % coarse):
            continue
        slabs = min(n + 1, max(1, int(np.ceil(t_end * alpha / (2 * coarse * h_x)))))
        for threshold in THRESHOLDS:
            out.append((f"adaptive k={k} nx={nx} C={coarse} theta={threshold:g}",
                        {**row, "elements": n + 1, "method": "adaptive", "coarse": coarse,
                         "threshold": threshold, "slabs": slabs},
                        [*args, "--adapt", "--adapt-coarse", coarse, "--adapt-threshold",
                         threshold, "--slabs", slabs, "--adapt-every", 1,
                         "--adapt-margin", 0]))
    return out


def run(args, exact, t_end):
    """(work seconds, error at T, report) of one in-process run."""
    from app import wave
    from app.problems.results import exact_at

    _, result = wave.execute([*map(str, args), "--quiet", "--eps", "1e-12", "--exact",
                              "none"])
    report = result.report
    report["timings_s"] = result.timings.rounded()
    seconds = work_seconds(report, ("mesh", "compile", "assemble", "handoff", "solve"))
    error = float(np.abs(result.u_final[0] - exact_at(exact, result.x_levels, t_end)).max())
    return seconds, error, report


def peak_rss_mb(args) -> float:
    """The peak RSS of a fresh interpreter that runs the configuration once."""
    code = ("from app import wave; from app.common.timing import peak_rss_mb; "
            f"wave.execute({[str(a) for a in args]!r} + ['--quiet', '--eps', '1e-12', "
            "'--exact', 'none']); print(peak_rss_mb())")  # VmHWM: not the parent's peak
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, cwd=Path(__file__).resolve().parent.parent)
    return float(done.stdout.split()[-1])


def measure(scenario):
    """Every configuration's row: error, DOF-levels, median work time."""
    spec = scenario_spec(scenario)
    exact = (lambda x, t, y=None: np.exp(-(x - t - 10) ** 2)) if scenario == "strip" else \
        exact_solution(scenario)
    t_end = spec["t_end"]
    rows = []
    for k in DEGREES:
        meshes = spec["grids"][k][:2] if QUICK else spec["grids"][k]
        for nx in meshes:
            for name, fields, args in configurations(scenario, k, nx):
                run(args, exact, t_end)  # warm: the JIT cache, the imports
                times, (error, report) = [], (None, None)
                for _ in range(spec.get("timed", TIMED)):
                    seconds, error, report = run(args, exact, t_end)
                    times.append(seconds)
                rows.append({**fields, "error_final": error, "dof_levels": report["dofs"],
                             "max_slab_positions": max(report.get("dofs_per_slab") or
                                                       [report["dofs"] // (fields["elements"]
                                                                           * k + 1)]),
                             "wall_s": round(float(np.median(times)), 6),
                             "runs": len(times), "args": json.dumps(list(map(str, args)))})
                print(name, f"error {error:.3e}, {report['dofs']} DOF-levels, "
                            f"{rows[-1]['wall_s']} s", file=sys.stderr, flush=True)
    return rows


def summary(rows):
    """Per scenario, target and method: the fastest run at or below the target (its
    DOF-levels, time, peak RSS), the fewest DOF-levels at or below it, and the ratios."""
    out = []
    for scenario in dict.fromkeys(row["scenario"] for row in rows):
        for target in TARGETS:
            best = {}
            for method in ("uniform", "adaptive"):
                fits = [r for r in rows if r["scenario"] == scenario and
                        r["method"] == method and r["error_final"] <= target]
                if not fits:
                    continue
                fastest = min(fits, key=lambda r: r["wall_s"])
                best[method] = {"target": target, "scenario": scenario, "method": method,
                                "fastest_s": fastest["wall_s"],
                                "fastest_dof_levels": fastest["dof_levels"],
                                "fastest_error": fastest["error_final"],
                                "fastest_peak_rss_mb": peak_rss_mb(json.loads(fastest["args"])),
                                "fastest_config": _label(fastest),
                                "fewest_dof_levels": min(r["dof_levels"] for r in fits)}
            if len(best) == 2:
                u, a = best["uniform"], best["adaptive"]
                a["time_ratio_uniform_over_adaptive"] = u["fastest_s"] / a["fastest_s"]
                a["dof_level_ratio_uniform_over_adaptive"] = \
                    u["fewest_dof_levels"] / a["fewest_dof_levels"]
                a["goal_met"] = bool(a["time_ratio_uniform_over_adaptive"] >= 2 and
                                     a["dof_level_ratio_uniform_over_adaptive"] >= 3)
            out += list(best.values())
    return out


def _label(row):
    extra = "" if row["method"] == "uniform" else \
        f" C={row['coarse']} theta={row['threshold']:g} slabs={row['slabs']}"
    space = "Q" if row["scenario"] == "strip" and row["method"] == "uniform" else "P"
    return f"{space}{row['degree']} nx={row['nx']} {row['elements']} elements{extra}"


def draw(rows):
    """Error at T against work time and against DOF-levels, a row of panels a scenario."""
    scenarios = list(dict.fromkeys(row["scenario"] for row in rows))

    def paint(axes):
        for line, scenario in zip(axes, scenarios):
            for method, colour in (("uniform", "tab:blue"), ("adaptive", "tab:red")):
                mine = [r for r in rows if r["scenario"] == scenario and r["method"] == method]
                for ax, key in zip(line, ("wall_s", "dof_levels")):
                    ax.loglog([r[key] for r in mine], [r["error_final"] for r in mine], "o",
                              color=colour, ms=3.5, alpha=0.8, label=method)
            for ax, name in zip(line, ("work time (s)", "DOF-levels")):
                ax.set_xlabel(name)
                ax.set_ylabel(f"{scenario}: max error at T")
                ax.grid(alpha=0.3, which="both")
                for target in TARGETS:
                    ax.axhline(target, color="0.6", lw=0.6, ls=":")
                ax.legend(fontsize=7)

    figure("adaptive", "adaptive slabs (--adapt) against uniform, tensor path", paint,
           shape=(len(scenarios), 2), size=(10, 4 * len(scenarios)))


def read_rows():
    """The rows of bench/results/adaptive.csv, numbers as numbers."""
    import csv

    from bench.common import RESULTS

    numbers = {"error_final": float, "wall_s": float, "dof_levels": int, "degree": int,
               "nx": int, "elements": int, "coarse": int, "threshold": float, "slabs": int}
    with open(RESULTS / "adaptive.csv") as stream:
        return [{key: numbers[key](value) if key in numbers and value != "" else value
                 for key, value in row.items()} for row in csv.DictReader(stream)]


def main():
    """Measure, then the table and the figure. ``python -m bench.adaptive table`` makes
    only the table and the figure, from the CSV (peak RSS measured again);
    ``python -m bench.adaptive pulse`` measures that scenario again, the CSV's other rows
    kept."""
    names = sys.argv[1:]
    if names == ["table"]:
        rows = read_rows()
    else:
        kept = [row for row in read_rows() if row["scenario"] not in names] if names else []
        rows = kept + [row for scenario in names or CASES for row in measure(scenario)]
        write_rows("adaptive", rows)
    write_rows("adaptive_table", summary(rows))
    draw(rows)


if __name__ == "__main__":
    main()
