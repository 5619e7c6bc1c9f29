"""Regenerate the paper's figures from the shipped scenes, with our baseline on the same axes.

    /usr/bin/python3 -m app.figures              # every figure into docs/figures/
    /usr/bin/python3 -m app.figures fig5 fig7    # some of them, elsewhere with --out DIR

Each figure is a PNG and a CSV of every plotted curve in long form
(``panel,curve,t,u``), so that others can redraw and check it.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from app.cli import oscillator_run, wave_run
from app.common.errors import InputError
from app.io.output import write_csv
from app.io.plots import plot_panels

ROOT = Path(__file__).resolve().parents[2]
PROG = "/usr/bin/python3 -m app.figures"

# name -> (title, panels); a panel is a list of (scene, curve label) drawn on one axis
FIGURES = {
    "fig3": ("Fig. 3: smaller first element (SFD) against equal elements, m = k = 1, "
             "u(0) = 0, u'(0) = 1", [
                 [("fig3-linear-sfd", "SFD"), ("fig3-linear", "equal elements")],
                 [("fig3-quadratic-sfd", "SFD"), ("fig3-quadratic", "equal elements")],
                 [("fig3-cubic-sfd", "SFD"), ("fig3-cubic", "equal elements")]]),
    "fig4": ("Fig. 4: the penalty parameter, 10 quadratic elements", [
        [("fig4-eps1", "eps = 1"), ("fig4-eps1e-1", "eps = 0.1"),
         ("fig4-eps1e-2", "eps = 0.01"), ("fig4-eps1e-4", "eps = 1e-4")]]),
    "fig5": ("Fig. 5: period elongation against the trapezoidal rule (dt = pi/3)", [
        [("fig5-linear", "PWR linear")], [("fig5-quadratic", "PWR quadratic")],
        [("fig5-cubic", "PWR cubic")]]),
    "fig6": ("Fig. 6: damped oscillation, quadratic elements, trapezoidal rule dt = 1",
             [[("fig6", "PWR quadratic")]]),
    "fig7": ("Fig. 7: forced vibration, cubic elements, trapezoidal rule dt = 0.5",
             [[("fig7", "PWR cubic")]]),
    "fig8": ("Fig. 8: the wave equation on the (x, t) mesh, Q1", "ex5"),
    "fig10": ("Fig. 10: the wave equation in 8 slabs, Q1", "fig10"),
}


def oscillator_panel(panel):
    """Curves of one panel: each scene's PWR solution, then exact and baseline once."""
    # deferred: loads PETSc, MPI
    from app.baselines.newmark import hermite

    curves = []
    for scene, label in panel:
        values, _, results = oscillator_run.execute(["--scene", scene, "--quiet"])
        t, u = results["fine"]
        curves.append((label, t, u[:, 0], {}))
        nodes = results["nodes"]
        curves.append((f"{label} nodes", nodes[0], nodes[1][:, 0], {"ls": "", "marker": "o",
                                                                     "ms": 2.5}))
    if results["exact"] is not None:
        curves.insert(0, ("exact", t, results["exact"](t)[0][:, 0], {"color": "0.2",
                                                                      "ls": "--"}))
    if results["baseline"] is not None:
        tb, ub, vb = results["baseline"]
        fine = np.linspace(0.0, t[-1], 20 * len(tb) + 1)
        curves.append((f"trapezoidal rule, dt = {values['newmark_dt']:.4g}", fine,
                       hermite(tb, ub, vb, fine)[:, 0], {"color": "tab:red", "lw": 0.9}))
    return curves


def make(name, out):
    """Write out/NAME.png and out/NAME.csv."""
    title, panels = FIGURES[name]
    if isinstance(panels, str):  # a wave scene: its own picture and final profile
        wave_run.main(["--scene", panels, "--quiet", "--overwrite", "--plot", out / f"{name}.png",
                   "--final-csv", out / f"{name}.csv"])
        return
    drawn = [oscillator_panel(panel) for panel in panels]
    plot_panels(out / f"{name}.png", title, drawn)
    rows = [(p, label, float(a), float(b)) for p, curves in enumerate(drawn, 1)
            for label, t, u, _ in curves for a, b in zip(t, u)]
    write_csv(out / f"{name}.csv", ["panel", "curve", "t", "u"], rows)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="/usr/bin/python3 -m app.figures", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", metavar="NAME", help=", ".join(FIGURES))
    parser.add_argument("--out", default=str(ROOT / "docs" / "figures"),
                        help="folder for the PNG and CSV files (default: docs/figures)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    unknown = [n for n in args.names if n not in FIGURES]
    if unknown:
        raise InputError(None, f"unknown figure {unknown[0]!r} (known: {', '.join(FIGURES)})")
    out = Path(args.out)
    if not out.is_dir():
        raise InputError("out", f"the folder {str(out)!r} does not exist")
    for name in args.names or FIGURES:
        make(name, out)
        print(f"{name}: {out / name}.png, .csv")
    return 0
