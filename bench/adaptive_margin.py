"""The remesh rule of --adapt (docs/adaptive-slabs.md): --adapt-margin against the remesh count,
the DOF-levels, the error and the work, at one-element slabs, against the uniform tensor run.

Two long-domain 1D cases, tuned on nothing here: ``split``, a pulse at rest
u0 = exp(-((x - 20)/1.5)^2) in L = 80 (a = 1, T = 40: it splits, one half reflects at the
free end), and ``moving``, the same pulse moving right (v0 = -u0'). Q2, nx = 320, 241
elements, stabilized, --slabs 241 (one-element slabs), threshold 1e-4, coarse cells of 8.
Work is bench.common.work_seconds (mesh, compile, assemble, hand-off, solve), the median of
3 in-process runs after a warm one; the error at T is the max over the final nodes against
d'Alembert's solution. Writes bench/results/adaptive_margin.csv.
"""

import numpy as np

from bench.common import work_seconds, write_rows

PULSE = "exp(-((x - 20)/1.5)**2)"
CASES = {
    "split": (["--v0", "0"], lambda x, t: 0.5 * (_f(x - 20 - t) + _f(x - 20 + t) +
                                                 _f(x + 20 - t))),
    "moving": (["--v0", f"2*(x - 20)/1.5**2*{PULSE}"], lambda x, t: _f(x - 20 - t)),
}
BASE = ["--length", 80, "--alpha", 1, "--u0", PULSE, "--nx", 320, "--degree", 2,
        "--stabilization", "projection", "--elements", 241, "--t-end", 40, "--quiet",
        "--exact", "none"]
MARGINS = (0, 1, 2, 4, 8, 16)
TIMED = 3


def _f(s):
    return np.exp(-(s / 1.5) ** 2)


def one(args, exact):
    """(median work seconds, report, error at T) of a configuration."""
    from app import wave

    found = []
    for _ in range(TIMED + 1):
        _, result = wave.execute([str(a) for a in args])
        report = result.report
        report["timings_s"] = result.timings.rounded()
        found.append(work_seconds(report, ("mesh", "compile", "assemble", "handoff",
                                           "solve")))
    error = float(np.abs(result.u_final[0] - exact(result.x_levels, 40.0)).max())
    return float(np.median(found[1:])), report, error


def main():
    rows = []
    for name, (data, exact) in CASES.items():
        uniform_s, report, error = one([*BASE, *data], exact)
        rows.append({"case": name, "method": "uniform", "margin": "", "remeshes": 0,
                     "dof_levels": report["dofs"], "error_at_t": error,
                     "work_s": uniform_s, "time_ratio_uniform_over": 1.0})
        for margin in MARGINS:
            seconds, report, error = one([*BASE, *data, "--slabs", 241, "--adapt",
                                          "--adapt-margin", margin], exact)
            rows.append({"case": name, "method": "adaptive", "margin": margin,
                         "remeshes": report["remeshes"], "dof_levels": report["dofs"],
                         "error_at_t": error, "work_s": seconds,
                         "time_ratio_uniform_over": uniform_s / seconds})
            print(rows[-1])
    write_rows("adaptive_margin", rows)


if __name__ == "__main__":
    main()
