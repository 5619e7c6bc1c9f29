"""The remesh rule of --adapt (docs/adaptive-slabs.md): --adapt-margin against the remesh count,
the DOF-levels, the error and the work, at one-element slabs, against the uniform tensor run.

Two long-domain 1D cases, tuned on nothing here: ``split``, a pulse at rest
u0 = exp(-((x - 20)/1.5)^2) in L = 80 (a = 1, T = 40: it splits, one half reflects at the
free end), and ``moving``, the same pulse moving right (v0 = -u0'). Q2, nx = 320, 241
elements, stabilized, --slabs 241 (one-element slabs), threshold 1e-4, coarse cells of 8.
And one 2D case, ``off-centre`` (bench/adaptive_cells.py's: a round pulse at rest in a
48 x 8 rectangle, Q2, 192 x 32 cells, 139 elements, one-element slabs, coarse cells of 4).
Work is bench.common.work_seconds (mesh, compile, assemble, hand-off, solve), the median of
3 in-process runs after a warm one; the error at T is the max over the final nodes against
d'Alembert's solution (1D), ``from_uniform`` the largest difference from the uniform run at
T over its largest |u|. Writes bench/results/adaptive_margin.csv and adaptive_margin.png
(remeshes, DOF-levels and work against the margin, relative to the uniform run);
``python -m bench.adaptive_margin plot`` draws the figure from the CSV.
"""

import csv
import sys

import numpy as np

from bench.adaptive_cells import nodes_in
from bench.common import RESULTS, figure, work_seconds, write_rows

PULSE = "exp(-((x - 20)/1.5)**2)"
CASES = {
    "split": (["--v0", "0"], lambda x, t: 0.5 * (_f(x - 20 - t) + _f(x - 20 + t) +
                                                 _f(x + 20 - t))),
    "moving": (["--v0", f"2*(x - 20)/1.5**2*{PULSE}"], lambda x, t: _f(x - 20 - t)),
}
BASE = ["--length", 80, "--alpha", 1, "--u0", PULSE, "--nx", 320, "--degree", 2,
        "--stabilization", "projection", "--elements", 241, "--t-end", 40, "--quiet",
        "--exact", "none"]
SLABS = {"split": 241, "moving": 241, "off-centre": 139}
OFF_CENTRE = ["--length", 48, "--height", 8, "--nx", 192, "--ny", 32, "--degree", 2,
              "--u0", "exp(-2*((x - 8)**2 + (y - 3)**2))", "--t-end", 8, "--elements", 139,
              "--quiet", "--eps", 1e-12, "--exact", "none"]
OWN = {"off-centre": ["--adapt-coarse", 4]}  # a case's own adaptive options
MARGINS = (0, 1, 2, 4, 8, 16)
TIMED = 3


def _f(s):
    return np.exp(-(s / 1.5) ** 2)


def one(args, exact):
    """(median work seconds, report, error at T (None without ``exact``), result) of a
    configuration."""
    from app import wave

    found = []
    for _ in range(TIMED + 1):
        _, result = wave.execute([str(a) for a in args])
        report = result.report
        report["timings_s"] = result.timings.rounded()
        found.append(work_seconds(report, ("mesh", "compile", "assemble", "handoff",
                                           "solve")))
    error = None if exact is None else \
        float(np.abs(result.u_final[0] - exact(result.x_levels, 40.0)).max())
    return float(np.median(found[1:])), report, error, result


def from_uniform(uniform, result) -> float:
    """max |u - u_uniform| at T over the result's nodes (the fine grid's), over max |u|."""
    at = nodes_in(uniform, result)
    return float(np.abs(result.u_final[0] - uniform.u_final[0][at]).max() /
                 np.abs(uniform.u_final).max())


def draw(rows):
    """Remeshes, and DOF-levels and work over the uniform run's, against the margin."""
    def paint(axes):
        left, right = axes[0]
        for case, colour in zip(SLABS, ("tab:blue", "tab:red", "tab:green")):
            uniform = next(r for r in rows if r["case"] == case and r["method"] == "uniform")
            mine = [r for r in rows if r["case"] == case and r["method"] == "adaptive"]
            margin = [float(r["margin"]) for r in mine]
            left.plot(margin, [int(r["remeshes"]) for r in mine], "o-", color=colour,
                      label=case)
            for key, style in (("dof_levels", "s--"), ("work_s", "o-")):
                right.plot(margin, [float(r[key]) / float(uniform[key]) for r in mine], style,
                           color=colour, label=f"{case}: {key.replace('_', ' ')}")
        left.set_ylabel("meshes after the first")
        right.set_ylabel("adaptive / uniform")
        right.axhline(1.0, color="0.5", lw=0.8)
        for ax in (left, right):
            ax.set_xlabel("--adapt-margin (coarse cells)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)

    figure("adaptive_margin", "--adapt's margin, one-element slabs: 1D L = 80, Q2, nx = 320; "
                              "2D off-centre, 192 x 32",
           paint, shape=(1, 2), size=(10, 4))


def main():
    if sys.argv[1:] == ["plot"]:
        with open(RESULTS / "adaptive_margin.csv") as stream:
            draw(list(csv.DictReader(stream)))
        return
    rows = []
    cases = {**{name: ([*BASE, *data], exact) for name, (data, exact) in CASES.items()},
             "off-centre": (OFF_CENTRE, None)}
    for name, (base, exact) in cases.items():
        uniform_s, report, error, uniform = one(base, exact)
        uniform_dofs = report["dofs"]
        rows.append({"case": name, "method": "uniform", "margin": "", "remeshes": 0,
                     "dof_levels": uniform_dofs, "error_at_t": error, "from_uniform": 0.0,
                     "work_s": uniform_s, "time_ratio_uniform_over": 1.0,
                     "dof_levels_over_uniform": 1.0, "work_over_uniform": 1.0})
        for margin in MARGINS:
            seconds, report, error, result = one([*base, "--slabs", SLABS[name], "--adapt",
                                                  "--adapt-margin", margin,
                                                  *OWN.get(name, [])], exact)
            rows.append({"case": name, "method": "adaptive", "margin": margin,
                         "remeshes": report["remeshes"], "dof_levels": report["dofs"],
                         "error_at_t": error, "from_uniform": from_uniform(uniform, result),
                         "work_s": seconds, "time_ratio_uniform_over": uniform_s / seconds,
                         "dof_levels_over_uniform": round(report["dofs"] / uniform_dofs, 4),
                         "work_over_uniform": round(seconds / uniform_s, 4)})
            print(rows[-1], flush=True)
    write_rows("adaptive_margin", rows)
    draw(rows)


if __name__ == "__main__":
    main()
