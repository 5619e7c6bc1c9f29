"""Work against precision: error at T and space-time L2 error against wall time.

Scenarios: ``forced`` (the paper's example 4, an ODE), ``pulse`` (free-end Gaussian pulse,
exact by reflections), ``manufactured`` (Dirichlet ends and a source). Methods: PWR on the
whole domain (k = 1, 2, 3; and k = 1 at Courant number 1, the paper's "errors cancel"),
PWR in slabs (weak hand-off, one factorization reused), the Newmark baseline (trapezoidal
rule; P1-P3 in x, steps dt = c h^((k+1)/2) that balance its errors in t and x for several
c; its best points form its curve).

Writes bench/results/work_precision.csv (one row per run) and work_precision.png, and
work_precision_table.csv: the time each method needs to reach 1e-2, 1e-4, 1e-6 at T (log-
log interpolation along its lower envelope) and the ratio to the baseline of the same
spatial degree.
"""

import numpy as np

from bench.common import QUICK, figure, median_run, quiet, work_seconds, write_rows

PULSE = ["--scene", "pulse"]  # scenes/pulse.toml, as in the tests
MANUFACTURED = ["--scene", "manufactured"]  # scenes/manufactured.toml
T_END = {"pulse": 16.0, "manufactured": 4.0}


def wave_report(args):
    """(work seconds, report) of one in-process app.wave run."""
    from app import wave

    values, result = wave.execute([*map(str, args), "--quiet", "--eps", "1e-12"])
    report = result.report
    report["timings_s"] = result.timings.rounded()
    return work_seconds(report), report


def pwr_axis(degree, nx, t_end, courant=None, length=20.0):
    """Time elements at 80 % of the stability limit (or at a Courant number), SFD h^2/T."""
    from app.stability import largest_stable_step, wave_frequency_bound

    h_x = length / nx
    h_t = courant * h_x if courant else \
        0.8 * largest_stable_step(wave_frequency_bound(degree, 1.0, h_x), degree)
    n = int(np.ceil(t_end / h_t - 1e-9))
    return n, ["--nx", nx, "--degree", degree, "--t-end", t_end, "--elements", n + 1,
               "--dt-first", (t_end / n) ** 2 / t_end]


def wave_rows(scenario):
    data, t_end = (PULSE if scenario == "pulse" else MANUFACTURED), T_END[scenario]
    rows = []

    def record(method, variant, degree_x, degree_t, args, nx):
        seconds, report, runs = median_run(lambda: wave_report([*data, *args]))
        rows.append({"scenario": scenario, "method": method, "variant": variant,
                     "degree_x": degree_x, "degree_t": degree_t, "nx": nx,
                     "dofs": report["dofs"], "error_final": report["max_error_final"],
                     "error_l2": report["l2_error"], "wall_s": round(seconds, 6),
                     "runs": runs})
        print(rows[-1])

    grids = {1: (40, 80, 160, 320), 2: (20, 40, 80, 160), 3: (10, 20, 40, 80, 160)}
    whole_limit = 3e5  # DOFs; beyond, the whole-domain factorization takes minutes
    if QUICK:
        grids = {k: g[:2] for k, g in grids.items()}
    for k, meshes in grids.items():
        for nx in meshes:
            n, axis = pwr_axis(k, nx, t_end)
            if (nx * k + 1) * (n * k + 1) < whole_limit:
                record("pwr", "whole", k, k, axis, nx)
            n, axis = pwr_axis(k, nx, t_end)
            for per_slab in (10, 1):
                record("pwr-slabs", f"weak, {per_slab} element(s) a slab", k, k,
                       [*axis, "--slabs", max(1, (n + 1) // per_slab)], nx)
            # Newmark balanced: its O(dt^2) against the O(h^(k+1)) of x, four or six multipliers
            for c in (1.0, 0.3, 0.1, 0.03) if QUICK else (1.0, 0.3, 0.1, 0.03, 0.01, 0.003):
                steps = min(200000, int(np.ceil(t_end / (c * (20.0 / nx) ** ((k + 1) / 2)))))
                record("newmark", f"dt = {c:g} h^{(k + 1) / 2:g}", k, 1,
                       ["--method", "newmark", "--nx", nx, "--degree", k, "--t-end", t_end,
                        "--elements", steps, "--dt-first", t_end / steps], nx)
        if k == 1:
            for nx in meshes:
                _, axis = pwr_axis(1, nx, t_end, courant=1.0)
                record("pwr", "courant 1", 1, 1, axis, nx)
    return rows


def forced_rows():
    """The paper's example 4 as an ODE: PWR k = 1, 2, 3 against the trapezoidal rule."""
    import time

    from app.exact import linear_ode_solution
    from app.expressions import parse
    from app.newmark import hermite, newmark_ode
    from app.ode import Oscillator, solve_oscillator
    from app.timing import Phases
    from meshes.grading import time_nodes

    t_end = 93.0
    problem = Oscillator(1.0, 0.0, 1.0, -2.0, 0.2, [parse("-10*sin(0.2*t)", ("t",))])
    exact = linear_ode_solution(problem.M, problem.C, problem.K, problem.u0, problem.v0,
                                problem.forces)
    rows = []

    def l2(t, error):
        squares = error**2
        return float(np.sqrt(np.sum(0.5 * (squares[1:] + squares[:-1]) * np.diff(t))))

    def pwr(degree, n):
        phases = Phases()
        h = t_end / n
        solution = solve_oscillator(problem, time_nodes(t_end, n + 1, dt_first=h * h / t_end),
                             degree, 1e-12, timings=phases)
        return sum(phases.seconds.values()), solution

    counts = {1: (64, 128, 256, 512), 2: (16, 32, 64, 128), 3: (16, 32, 64, 128)}
    for degree, ns in counts.items():
        for n in ns[:2] if QUICK else ns:
            seconds, solution, runs = median_run(lambda d=degree, m=n: pwr(d, m))
            t, u, _ = solution.sample(np.linspace(0, 1, 21))
            error = u[:, 0] - exact(t)[0][:, 0]
            rows.append({"scenario": "forced", "method": "pwr", "variant": "whole",
                         "degree_x": 0, "degree_t": degree, "nx": 0, "dofs": solution.dofs,
                         "error_final": float(abs(error[-1])), "error_l2": l2(t, error),
                         "wall_s": round(seconds, 6), "runs": runs})
            print(rows[-1])

    def newmark(steps):
        start = time.perf_counter()
        result = newmark_ode(problem, t_end / steps, t_end)
        return time.perf_counter() - start, result

    for steps in (200, 800, 3200) if QUICK else (200, 800, 3200, 12800, 51200):
        seconds, (t, u, v), runs = median_run(lambda s=steps: newmark(s))
        fine = np.linspace(0, t_end, 20 * steps + 1)
        error = hermite(t, u, v, fine)[:, 0] - exact(fine)[0][:, 0]
        rows.append({"scenario": "forced", "method": "newmark", "variant": "trapezoidal",
                     "degree_x": 0, "degree_t": 1, "nx": 0, "dofs": steps + 1,
                     "error_final": float(abs(u[-1, 0] - exact(t[-1:])[0][0, 0])),
                     "error_l2": l2(fine, error), "wall_s": round(seconds, 6), "runs": runs})
        print(rows[-1])
    return rows


def envelope(points):
    """The lower-left envelope (time increasing, error decreasing) of (time, error) points."""
    best, out = np.inf, []
    for seconds, error in sorted(points):
        if error < best:
            out.append((seconds, error))
            best = error
    return out


def time_to_reach(points, target):
    """Seconds at which the envelope reaches ``target`` (log-log interpolation), or None."""
    curve = envelope(points)
    for (t0, e0), (t1, e1) in zip(curve, curve[1:]):
        if e0 >= target >= e1:
            w = np.log(target / e0) / np.log(e1 / e0)
            return float(np.exp(np.log(t0) + w * np.log(t1 / t0)))
    if curve and curve[0][1] <= target:
        return float(curve[0][0])
    return None


def curves(rows):
    """{(scenario, label, degree_x, degree_t): [(seconds, error_final, error_l2)]}."""
    out = {}
    for row in rows:
        label = row["method"]
        if row["method"] == "pwr" and row["variant"] != "whole":
            label = f"pwr {row['variant']}"
        if row["method"] == "pwr-slabs":
            label = f"pwr-slabs ({row['variant'].split(', ')[1].split(' ')[0]} el.)"
        key = (row["scenario"], label, int(row["degree_x"]), int(row["degree_t"]))
        out.setdefault(key, []).append((float(row["wall_s"]), float(row["error_final"]),
                                        float(row["error_l2"])))
    return out


def table(rows):
    groups = curves(rows)
    out = []
    for (scenario, label, kx, kt), points in sorted(groups.items()):
        baseline = groups.get((scenario, "newmark", kx, 1))
        entry = {"scenario": scenario, "method": label, "degree_x": kx, "degree_t": kt}
        for target in (1e-2, 1e-4, 1e-6):
            mine = time_to_reach([(p[0], p[1]) for p in points], target)
            base = time_to_reach([(p[0], p[1]) for p in baseline], target) if baseline \
                else None
            entry[f"s_to_{target:.0e}"] = None if mine is None else round(mine, 4)
            entry[f"ratio_to_newmark_{target:.0e}"] = None if mine is None or base is None \
                else round(mine / base, 3)
        out.append(entry)
    return out


def draw(rows):
    groups = curves(rows)
    scenarios = ["forced", "pulse", "manufactured"]

    def paint(axes):
        colours = {"pwr": "tab:blue", "pwr-slabs (10 el.)": "tab:green",
                   "pwr-slabs (1 el.)": "tab:olive", "newmark": "tab:red",
                   "pwr courant 1": "tab:purple"}
        styles = {0: "-", 1: ":", 2: "--", 3: "-"}
        for col, scenario in enumerate(scenarios):
            for row, (index, name) in enumerate(((1, "error at T"), (2, "space-time L2"))):
                ax = axes[row, col]
                for (sc, label, kx, kt), points in sorted(groups.items()):
                    if sc != scenario:
                        continue
                    pts = sorted((p[0], p[index]) for p in points)
                    best = envelope(pts)
                    marker = {1: "o", 2: "s", 3: "^"}.get(kt if label != "newmark" else kx, "o")
                    ax.loglog(*zip(*best), styles.get(kx, "-"), color=colours.get(label),
                              marker=marker, ms=4,
                              label=f"{label} k_x={kx} k_t={kt}" if scenario != "forced"
                              else f"{label} k={kt}")
                ax.set_title(f"{scenario}: {name}", fontsize=9)
                ax.set_xlabel("wall time [s]")
                ax.set_ylabel(name)
                ax.grid(alpha=0.3, which="both")
                if row == 0:
                    ax.legend(fontsize=6)

    figure("work_precision", "Work against precision (median of 3 runs, lower envelope)",
           paint, shape=(2, 3), size=(15, 8.5))


def main():
    quiet()
    rows = forced_rows() + wave_rows("pulse") + wave_rows("manufactured")
    write_rows("work_precision", rows)
    write_rows("work_precision_table", table(rows))
    draw(rows)


if __name__ == "__main__":
    main()
