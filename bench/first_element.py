"""The penalized first element (issue 29): diagonalized with CG + Jacobi (the default)
against the coupled k N solve it replaced, on the tensor path, in 1D, 2D and 3D.

``first_element.csv``: per case and variant the medians over RUNS in-process runs of
``first_element_s`` (the first element with its operators and solves), of a later element
(``later_element_median_s``), their ratio, the run's solve phase, the first element's
systems' solvers, and u, v at T against the coupled variant's (max difference over max).
``first_element.png``: the first element's seconds, and in later elements.
The 1D and 2D cases are the tensor benchmarks' kind; the 3D box (Q2, 8 x 14 x 6 cells,
22 elements at 0.5 h/a, stabilized) is the one of issue 29 that no table was tuned on.
"""

import statistics
from types import SimpleNamespace

import numpy as np

from bench.common import QUICK, figure, quiet, write_rows

RUNS = 3 if QUICK else 5
CASES = {
    "1d-q3-pulse": ["--length", 40, "--nx", 160, "--degree", 3, "--elements", 80,
                    "--t-end", 20, "--stabilization", "projection"],
    "2d-q3-mode": ["--length", 2, "--height", 1, "--nx", 16, "--ny", 12, "--t-end", 0.9,
                   "--u0", "sin(pi*x/2)*cos(pi*y)", "--degree", 3, "--stabilization",
                   "projection", "--elements", 9],
    "3d-q2-box": ["--length", 1, "--height", 1.8, "--depth", 0.7, "--nx", 8, "--ny", 14,
                  "--nz", 6, "--degree", 2, "--elements", 22, "--t-end", 2, "--stabilization",
                  "projection", "--u0", "sin(pi*x)*sin(pi*y/1.8)*sin(pi*z/0.7)", "--left", "0",
                  "--right", "0"],
}


def one_run(args, coupled: bool):
    """A run's report and final state, its first element coupled as before if asked."""
    import app.tensor.tensor
    from app.tensor.time_pencil import FirstPencil
    from app.wave import execute

    app.tensor.tensor.FirstPencil = (lambda of_m, of_k, eps: SimpleNamespace(
        condition=np.inf)) if coupled else FirstPencil
    try:
        result = execute([str(a) for a in args] + ["--quiet", "--assembly", "tensor"])[1]
    finally:
        app.tensor.tensor.FirstPencil = FirstPencil
    return result


def main():
    quiet()
    rows = []
    for name, args in CASES.items():
        found = {}
        for coupled in (False, True):
            one_run(args, coupled)  # warm: the forms compiled, the caches made
            runs = [one_run(args, coupled) for _ in range(RUNS)]
            found[coupled] = runs
        reference = found[True][-1]
        for coupled, runs in found.items():
            first = statistics.median(r.report["first_element_s"] for r in runs)
            later = statistics.median(r.report["later_element_median_s"] for r in runs)
            last = runs[-1]
            rows.append({
                "case": name, "first_element": "coupled" if coupled else "diagonalized",
                "solvers": "+".join(last.report["first_element_solvers"] or ["coupled"]),
                "first_element_s": first, "later_element_s": later,
                "first_in_later_elements": first / later,
                "u_difference": float(np.abs(last.u_final - reference.u_final).max()
                                      / np.abs(reference.u_final).max()),
                "v_difference": float(np.abs(last.v_final - reference.v_final).max()
                                      / np.abs(reference.v_final).max()),
                "runs": RUNS})
    write_rows("first_element", rows)

    def draw(axes):
        names = list(CASES)
        for column, (key, label) in enumerate((("first_element_s", "first element (s)"),
                                               ("first_in_later_elements",
                                                "first element / later element"))):
            ax = axes[0, column]
            for offset, variant in ((-0.2, "coupled"), (0.2, "diagonalized")):
                values = [next(r[key] for r in rows if r["case"] == n and
                               r["first_element"] == variant) for n in names]
                ax.bar(np.arange(len(names)) + offset, values, 0.4, label=variant)
            ax.set_xticks(range(len(names)), names)
            ax.set_yscale("log")
            ax.set_ylabel(label)
            ax.legend()

    figure("first_element", f"The penalized first element, medians of {RUNS} runs", draw,
           shape=(1, 2), size=(10, 4))


if __name__ == "__main__":
    main()
