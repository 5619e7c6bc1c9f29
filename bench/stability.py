"""Numerical stability under stress, each case with a plot or a table row.

1. Growth factor per element against Omega = w h (single DOF, many elements), k = 1, 2, 3:
   the measured blow-up boundary against the guard's critical values.
2. eps from 1e-1 to 1e-14: error, condition number, and an iterative solver's fate.
3. Long runs (1000 periods): amplitude and phase drift against the trapezoidal rule.
4. Extreme inputs (tiny first element, uneven elements, high-frequency force, large eps,
   degree 3 at the edge): each ends in a refusal with its message or an answer with its
   measured error, never silently wrong.

Writes bench/results/stability_growth.csv/.png, stability_eps.csv/.png,
stability_long.csv and stability_cases.csv.
"""

import numpy as np

from bench.common import QUICK, figure, quiet, write_rows


def amplitude_growth(degree, omega_h, elements):
    """Mean growth factor per element of u'' + w^2 u = 0 with w h = omega_h (h = 1)."""
    from app.spacetime.ode import Oscillator, solve_oscillator
    from meshes.grading import time_nodes

    problem = Oscillator(1.0, 0.0, omega_h**2, 1.0, 0.0)
    nodes = time_nodes(elements + 1e-3, elements + 1, dt_first=1e-3)
    t, u, _ = solve_oscillator(problem, nodes, degree, 1e-12).nodes()
    window = max(4, elements // 5)
    early = np.abs(u[(t > 1) & (t <= 1 + window)]).max()
    late = np.abs(u[t > t[-1] - window]).max()
    return float((late / early) ** (1.0 / (t[-1] - window - 1)))


def growth():
    from app.checks.stability import critical_omega, first_stop_band

    elements = 200 if QUICK else 400
    rows, boundaries = [], []
    for degree in (1, 2, 3):
        low, high = first_stop_band(degree)
        grid = np.unique(np.concatenate([np.linspace(0.5, 1.0, 6) * low,
                                         np.linspace(0.97, 1.03, 13) * low,
                                         [min(1.2 * low, (low + high) / 2)]]))
        for omega in grid:
            rows.append({"degree": degree, "omega_h": float(omega),
                         "growth_per_element": amplitude_growth(degree, omega, elements)})
        # bisection for the first Omega whose growth exceeds 1e-4 per element
        a, b = 0.9 * low, min(1.05 * low, (low + high) / 2)
        for _ in range(30 if not QUICK else 18):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if amplitude_growth(degree, mid, elements) < 1 + 1e-4 else (a, mid)
        boundaries.append({"degree": degree, "measured_boundary": 0.5 * (a + b),
                           "guard_critical": critical_omega(degree),
                           "difference_percent": 100 * (0.5 * (a + b) / critical_omega(degree)
                                                        - 1)})
        print(boundaries[-1])
    write_rows("stability_growth", rows)
    write_rows("stability_boundary", boundaries)

    def paint(axes):
        ax = axes[0, 0]
        for degree, colour in zip((1, 2, 3), ("tab:blue", "tab:orange", "tab:green")):
            pts = [(r["omega_h"], r["growth_per_element"] - 1) for r in rows
                   if r["degree"] == degree]
            ax.semilogy(*zip(*[(o, max(g, 1e-12)) for o, g in pts]), "o-", color=colour,
                        ms=3, label=f"degree {degree}")
            ax.axvline(critical_omega(degree), color=colour, ls="--", lw=0.8)
        ax.set_xlabel("Omega = w h")
        ax.set_ylabel("growth per element - 1")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)

    figure("stability_growth", "Growth per element of u'' + w^2 u = 0 (dashed: the guard's "
           "critical values)", paint)


def eps_sweep():
    from app.common.errors import SolveError
    from app.problems.exact import linear_ode_solution
    from app.spacetime.ode import Oscillator, solve_oscillator
    from meshes.grading import time_nodes

    problem = Oscillator(1.0, 0.0, 1.0, 1.0, 0.0)
    nodes = time_nodes(11 * np.pi, 12, dt_first=np.pi / 10, dt_second=9 * np.pi / 10)
    exact = linear_ode_solution(1.0, 0.0, 1.0, 1.0, 0.0, [None])
    rows = []
    for eps in 10.0 ** -np.arange(1, 15):
        row = {"eps": eps}
        solution = solve_oscillator(problem, nodes, 3, eps)
        t, u, _ = solution.sample(np.linspace(0, 1, 21))
        row["error_direct"] = float(np.abs(u[:, 0] - exact(t)[0][:, 0]).max())
        row["condition"] = condition_number(problem, nodes, eps)
        try:
            iterative = solve_oscillator(problem, nodes, 3, eps, petsc_options={
                "ksp_type": "gmres", "pc_type": "ilu", "ksp_rtol": "1e-12",
                "ksp_max_it": "500"})
            t, u, _ = iterative.sample(np.linspace(0, 1, 21))
            row["error_gmres_ilu"] = float(np.abs(u[:, 0] - exact(t)[0][:, 0]).max())
            row["gmres_ilu"] = "solved"
        except SolveError as err:
            row["error_gmres_ilu"] = None
            row["gmres_ilu"] = f"refused: {err}"
        rows.append(row)
        print(row)
    write_rows("stability_eps", rows)

    def paint(axes):
        ax = axes[0, 0]
        eps = [r["eps"] for r in rows]
        ax.loglog(eps, [r["error_direct"] for r in rows], "o-", label="error, direct (MUMPS)")
        ok = [(r["eps"], r["error_gmres_ilu"]) for r in rows if r["error_gmres_ilu"]]
        if ok:
            ax.loglog(*zip(*ok), "s--", label="error, GMRES + ILU")
        ax.set_xlabel("eps")
        ax.set_ylabel("max error (fig. 5c setup)")
        ax.invert_xaxis()
        ax.grid(alpha=0.3, which="both")
        twin = ax.twinx()
        twin.loglog(eps, [r["condition"] for r in rows], "k:", label="condition number")
        twin.set_ylabel("condition number (2-norm)")
        ax.legend(loc="upper left", fontsize=8)
        twin.legend(loc="lower right", fontsize=8)

    figure("stability_eps", "The penalty parameter: accuracy and conditioning (cubic, "
           "Fig. 5c mesh)", paint)


def condition_number(problem, nodes, eps):
    """2-norm condition number of the assembled PWR matrix (small: dense)."""
    from mpi4py import MPI

    from app.spacetime.ode import pwr_setup
    from app.spacetime.system import PWRSystem
    from app.common.timing import Phases

    V, forms, bcs, columns = pwr_setup(problem, nodes, 3, eps, comm=MPI.COMM_SELF)
    system = PWRSystem(V, forms, bcs, columns, Phases())
    condition = float(np.linalg.cond(system.A.convert("dense").getDenseArray()))
    system.destroy()
    return condition


def long_runs():
    """1000 periods of u'' + u = 0: PWR against the trapezoidal rule, same time levels."""
    from app.baselines.newmark import hermite, newmark_ode
    from app.spacetime.ode import Oscillator, solve_oscillator
    from meshes.grading import time_nodes

    periods = 100 if QUICK else 1000
    t_end = 2 * np.pi * periods
    problem = Oscillator(1.0, 0.0, 1.0, 1.0, 0.0)
    rows = []
    for degree, per_period in ((2, 8), (3, 6), (3, 12)):
        n = periods * per_period
        h = t_end / n
        solution = solve_oscillator(problem, time_nodes(t_end, n + 1, dt_first=h * h / 2 / np.pi),
                             degree, 1e-12)
        t, u, _ = solution.sample(np.linspace(0, 1, 21))
        levels = degree * n + 1
        rows.append(drift_row(f"PWR degree {degree}", t, u[:, 0], levels, periods))
        tt, uu, vv = newmark_ode(problem, t_end / (levels - 1), t_end)
        fine = np.linspace(0.0, tt[-1], 20 * len(tt) + 1)
        rows.append(drift_row(f"trapezoidal rule, {levels - 1} steps", fine,
                              hermite(tt, uu, vv, fine)[:, 0], levels, periods))
    for row in rows:
        print(row)
    write_rows("stability_long", rows)


def drift_row(label, t, u, levels, periods):
    """Amplitude error over the last period, and the phase drift accumulated by the mean
    period error (unwrapped, unlike the phase of the last crossing)."""
    from app.spacetime.ode import period_ratio

    ratio = period_ratio(t, u, 2 * np.pi)
    last = t > t[-1] - 2 * np.pi
    return {"method": label, "time_levels": levels, "periods": periods,
            "amplitude_error": float(np.abs(u[last]).max() - 1.0),
            "period_ratio": ratio,
            "phase_drift_rad": float(2 * np.pi * periods * (ratio - 1.0))}


def cases():
    """Extreme inputs through the command line: a refusal or a measured answer each."""
    import json
    import tempfile
    from pathlib import Path

    from app import oscillator, wave
    from app.inputs.options import run_cli

    table = [
        ("tiny first element (1e-6 of the rest)", oscillator,
         ["--scene", "fig5-cubic", "--dt-first", "pi*1e-6", "--dt-second", "pi"]),
        ("very uneven elements (one of 3 pi among pi)", oscillator,
         ["--scene", "fig5-cubic", "--dt-second", "3*pi"]),
        ("uneven elements within the limit (pi/100, 1, then 3.05)", oscillator,
         ["--scene", "fig5-cubic", "--elements", "13", "--dt-first", "pi/100",
          "--dt-second", "1"]),
        ("high-frequency force sin(50 t), h = 0.3", oscillator,
         ["--force", "sin(50*t)", "--t-end", "3", "--elements", "10", "--degree", "3"]),
        ("high-frequency force, resolved (h = 0.02)", oscillator,
         ["--force", "sin(50*t)", "--t-end", "3", "--elements", "150", "--degree", "3"]),
        ("eps too large (eps = 1)", oscillator, ["--scene", "fig5-cubic", "--eps", "1"]),
        ("degree 3 just inside the limit (w h = 0.999 x 3.1425)", oscillator,
         ["--k", "(0.999*3.1424667864528715)**2", "--t-end", "100", "--elements", "100",
          "--degree", "3", "--dt-first", "1"]),
        ("degree 3 just past the limit (w h = 1.001 x 3.1425)", oscillator,
         ["--k", "(1.001*3.1424667864528715)**2", "--t-end", "100", "--elements", "100",
          "--degree", "3", "--dt-first", "1"]),
        ("wave Q3 just past the limit", wave,
         ["--degree", "3", "--nx", "20", "--t-end", "10", "--elements", "40"]),
        ("wave at the Q1 limit (example 5)", wave, ["--scene", "ex5"]),
    ]
    rows = []
    for label, command, argv in table:
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "r.json"
            import contextlib
            import io

            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = run_cli(command.PROG, command.main, [*argv, "--json", str(out)])
            report = json.loads(out.read_text()) if out.exists() else {}
        error = report.get("max_error", report.get("max_error_final"))
        rows.append({"case": label, "exit_code": code,
                     "outcome": "refused: " + err.getvalue().strip().split(": error: ")[-1]
                     if code else "solved",
                     "max_error": error, "v0_error": report.get("v0_error"),
                     "warnings": err.getvalue().strip() if code == 0 else ""})
        print(rows[-1])
    write_rows("stability_cases", rows)


def main():
    quiet()
    growth()
    eps_sweep()
    long_runs()
    cases()


if __name__ == "__main__":
    main()
