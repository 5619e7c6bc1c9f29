"""Work against precision: the error at T against the work time of every method.

Scenarios: ``forced`` (the paper's example 4, an ODE, through the oscillator's solvers),
``pulse`` (scenes/pulse.toml, T = 16), ``manufactured`` (scenes/manufactured.toml, T = 4)
and ``narrow`` (chosen for this benchmark and tuned on nothing: a narrow pulse off centre in
a long domain, u0 = exp(-((x - 23)/0.8)^2), L = 60, a = 2.5, free ends, T = 20, exact by
reflections); in two space dimensions ``membrane``: the standing mode sin(pi x / 2)
sin(pi y) cos(w t) of the rectangle [0, 2] x [0, 1] with fixed sides, T = 2, on Q_k meshes of
square elements (ny = nx / 2). A scenario's ``height`` is that parameter: with it the
meshes, the stability limits (the 2D frequency bound) and the errors are those of the
rectangle, and the same configurations run.

Methods, each over spatial degrees 1-3 and a few meshes:
- ``pwr``: the paper's PWR at 80 % of its stability limit with the SFD first element h^2/T,
  on the whole domain and in slabs of 10 and of 1 element;
- ``pwr-stab``: ``--stabilization projection``, time elements of 0.5 to 8 h_x / a (beyond
  the plain limit of 1.0 / 0.41 / 0.24 h_x / a), in slabs of 1 element and of 10;
- ``newmark``: the trapezoidal rule, steps dt = c (h_x / a)^((k + 1)/2) for several c (its
  O(dt^2) against the O(h^(k+1)) of x); its best points form its curve;
- ``gauss``: s-stage Gauss-Legendre, s = 1, 2, 3, steps dt = c (h_x / a)^((k + 1)/(2 s)).

Work time is bench.common.work_seconds (mesh, compile, assemble, coupling, solve), the
median of 3 runs after a warm run. The runs of one mesh and degree (every method) are
interleaved: each is warmed, then 3 rounds run them all in turn. The wave runs are timed
with ``--exact none`` (an exact solution makes every slab and step hand its field to the
space-time L2 error, which a user after u(x, T) does not pay) and the error at T is taken
afterwards from the final row, max over its nodes, against the exact solution.

``python -m bench.work_precision membrane`` (any scenario names, ``forced`` among them)
runs those alone, into files named after them (work_precision-membrane.csv, ...), so that
the full run's files stay as they are.

Writes bench/results/work_precision.csv (one row per configuration), work_precision.png and
work_precision_table.csv: for the errors 1e-4, 1e-5, 1e-6 at T and each method family, the
time along the lower envelope of all its points (any degree, mesh, slab size, step; log-
log between the two measured points around the target), those two points, the fastest
measured point at or below the target, and the ratios of the best PWR to the best Newmark
and the best Gauss-Legendre; and work_precision_phases.csv: each method's fastest run at
the smallest target it reaches, rerun interleaved, time by phase.
"""

import sys
import time

import numpy as np

from bench.common import QUICK, RUNS, quiet, tight_penalty, work_seconds, write_rows
from bench.precision_table import draw, label, table

STEP_CAP = 60000  # steps or time elements; beyond, a run takes seconds and is not needed
WHOLE_LIMIT = 3e5  # DOFs of a whole-domain solve; beyond, its factorization takes minutes
WHOLE_LIMIT_2D = 3e4  # the same on (x, y, t) hexahedra, whose factor fills far more
MEMBRANE_OMEGA = float(np.pi * np.sqrt(2.0**-2 + 1.0))  # a = 1

SCENARIOS = {
    "pulse": {"data": ["--scene", "pulse"], "t_end": 16.0, "length": 20.0, "alpha": 1.0,
              "grids": {1: (80, 160, 320), 2: (40, 80, 160), 3: (20, 40, 80, 160)}},
    "manufactured": {"data": ["--scene", "manufactured"], "t_end": 4.0, "length": 20.0,
                     "alpha": 1.0,
                     "grids": {1: (80, 160, 320), 2: (40, 80, 160), 3: (20, 40, 80, 160)}},
    "narrow": {"data": ["--length", 60, "--alpha", 2.5, "--u0", "exp(-((x - 23)/0.8)**2)",
                        "--v0", 0, "--left", "free", "--right", "free"],
               "t_end": 20.0, "length": 60.0, "alpha": 2.5,
               "grids": {1: (480, 960), 2: (240, 480, 960), 3: (120, 240, 480, 960)}},
    "membrane": {"data": ["--length", 2.0, "--u0", "sin(pi*x/2)*sin(pi*y)", "--left", 0,
                          "--right", 0, "--bottom", 0, "--top", 0],
                 "t_end": 2.0, "length": 2.0, "height": 1.0, "alpha": 1.0,
                 "grids": {1: (16, 32, 64), 2: (8, 16, 32), 3: (4, 8, 16)}},
}


def spatial_mesh(spec, nx):
    """(options, h_x, h_y or None, spatial positions of Q_k nodes per degree) of a scenario's
    mesh of nx elements in x: on a rectangle ny = nx H / L (square elements for H = L / 2)."""
    h_x = spec["length"] / nx
    if spec.get("height") is None:
        return ["--nx", nx], h_x, None, lambda k: nx * k + 1
    ny = max(1, round(nx * spec["height"] / spec["length"]))
    return (["--nx", nx, "--height", spec["height"], "--ny", ny], h_x, spec["height"] / ny,
            lambda k: (nx * k + 1) * (ny * k + 1))


def exact_solution(scenario):
    """u(x, t) of a wave scenario as a numpy function."""
    from app.problems.exact import reflected_dalembert
    from app.inputs.expressions import parse

    if scenario == "manufactured":
        expression = parse("sin(x)*cos(2*t) + 0.5*x*t", ("x", "t"))
        return lambda x, t: expression.evaluate(x=x, t=t)
    if scenario == "membrane":
        return lambda x, t, y: np.sin(np.pi * x / 2) * np.sin(np.pi * y) * np.cos(
            MEMBRANE_OMEGA * t)
    u0 = "exp(-(x - 10)**2/2)" if scenario == "pulse" else "exp(-((x - 23)/0.8)**2)"
    spec = SCENARIOS[scenario]
    return reflected_dalembert(parse(u0, ("x",)), spec["length"], spec["alpha"], False)


def wave_run(args, exact, t_end):
    """(work seconds, error at T, report) of one in-process app.wave run."""
    from app import wave
    from app.problems.results import exact_at

    values, result = wave.execute([*map(str, args), "--quiet", *tight_penalty(args), "--exact",
                                   "none"])
    report = result.report
    report["timings_s"] = result.timings.rounded()
    error = float(np.abs(result.u_final[0] - exact_at(exact, result.x_levels, t_end)).max())
    return work_seconds(report), error, report


def interleaved(configs, run, runs=RUNS, warm=True):
    """Warm every config, then ``runs`` rounds over all of them; {name: (median s, result)}.
    Without ``warm`` the first run is the one timed (a refused configuration is said)."""
    results, seconds = {}, {}
    for name, job in configs:
        try:
            if warm:
                run(job)
        except Exception as error:  # a refused or failed configuration is left out, said
            print(f"skipped {name}: {str(error).splitlines()[0][:160]}")
            continue
        seconds[name] = []
    if not warm:
        return _timed_once(configs, run)
    for _ in range(runs):
        for name, job in configs:
            if name in seconds:
                try:
                    elapsed, *rest = run(job)
                except Exception as error:  # e.g. the size guard, as free memory varies
                    print(f"skipped {name}: {str(error).splitlines()[0][:160]}")
                    seconds.pop(name)
                    continue
                seconds[name].append(elapsed)
                results[name] = rest
    return {name: (float(np.median(seconds[name])), results[name]) for name in seconds}


def _timed_once(configs, run):
    """Each config run and timed once (a failed one left out, said)."""
    out = {}
    for name, job in configs:
        try:
            elapsed, *rest = run(job)
        except Exception as error:
            print(f"skipped {name}: {str(error).splitlines()[0][:160]}")
            continue
        out[name] = (float(elapsed), rest)
    return out


def wave_configs(scenario, k, nx):
    """(name, row fields, arguments) of every method on one P_k / Q_k mesh (nx elements in
    x; on a rectangle ny of :func:`spatial_mesh`)."""
    spec = SCENARIOS[scenario]
    t_end, alpha = spec["t_end"], spec["alpha"]
    space, h_x, h_y, positions = spatial_mesh(spec, nx)
    base = [*spec["data"], "--t-end", t_end, *space, "--degree", k]
    out = []

    def add(method, variant, degree_t, args, **fields):
        name = f"{method} {variant} k={k} nx={nx}"
        out.append((name, {"scenario": scenario, "method": method, "variant": variant,
                           "degree_x": k, "degree_t": degree_t, "nx": nx,
                           **({} if h_y is None else {"ny": space[-1]}), **fields},
                    [*base, *args]))

    from app.checks.stability import largest_stable_step, wave_frequency_bound

    # plain PWR: 80 % of the stability limit (the 2D bound on a rectangle), first element h^2/T
    h_t = 0.8 * largest_stable_step(wave_frequency_bound(k, alpha, h_x, h_y), k)
    n = int(np.ceil(t_end / h_t - 1e-9))
    if n <= STEP_CAP:
        axis = ["--elements", n + 1, "--dt-first", (t_end / n) ** 2 / t_end]
        if positions(k) * (n * k + 1) < (WHOLE_LIMIT if h_y is None else WHOLE_LIMIT_2D):
            add("pwr", "whole", k, axis, ht_over_hx=round(t_end / n / h_x * alpha, 4),
                slab_elements=n + 1)
        for per_slab in (10, 1):
            add("pwr", f"{per_slab}-element slabs", k,
                [*axis, "--slabs", max(1, (n + 1) // per_slab)],
                ht_over_hx=round(t_end / n / h_x * alpha, 4), slab_elements=per_slab)
    # stabilized PWR: any time element; the first element h^2/T by default
    ratios = {1: (0.5, 1, 2), 10: (1, 4)} if QUICK else {1: (0.5, 1, 2, 4, 8), 10: (1, 2, 4)}
    for per_slab, cs in ratios.items():
        for c in cs:
            n = max(4, int(np.ceil(t_end * alpha / (c * h_x) - 1e-9)))
            if n > STEP_CAP:
                continue
            add("pwr-stab", f"{per_slab}-element slabs, h_t = {c:g} h_x/a", k,
                ["--stabilization", "projection", "--elements", n + 1,
                 "--dt-first", (t_end / n) ** 2 / t_end,
                 "--slabs", max(1, (n + 1) // per_slab)],
                ht_over_hx=round(t_end / n / h_x * alpha, 4), slab_elements=per_slab)
    # the baselines: uniform steps through T
    cs = (1.0, 0.3, 0.1) if QUICK else (1.0, 0.3, 0.1, 0.03, 0.01)
    for c in cs:
        steps = int(np.ceil(t_end / (c * (h_x / alpha) ** ((k + 1) / 2))))
        if steps <= STEP_CAP:
            add("newmark", f"dt = {c:g} (h/a)^{(k + 1) / 2:g}", 1,
                ["--method", "newmark", "--elements", steps, "--dt-first", t_end / steps],
                ht_over_hx=round(t_end / steps / h_x * alpha, 4))
    for s in (1, 2, 3):
        for c in (2.0, 1.0, 0.5) if QUICK else (2.0, 1.0, 0.5, 0.25, 0.125):
            steps = max(2, int(np.ceil(t_end / (c * (h_x / alpha) ** ((k + 1) / (2 * s))))))
            if steps <= STEP_CAP:
                add("gauss", f"s = {s}, dt = {c:g} (h/a)^{(k + 1) / (2 * s):.3g}", 2 * s,
                    ["--method", "gauss", "--stages", s, "--elements", steps,
                     "--dt-first", t_end / steps],
                    ht_over_hx=round(t_end / steps / h_x * alpha, 4))
    return out


def wave_rows(scenario):
    spec = SCENARIOS[scenario]
    exact, t_end = exact_solution(scenario), spec["t_end"]
    grids = {k: g[:2] for k, g in spec["grids"].items()} if QUICK else spec["grids"]
    rows = []
    for k, meshes in grids.items():
        for nx in meshes:
            configs = wave_configs(scenario, k, nx)
            fields = {name: (row, args) for name, row, args in configs}
            measured = interleaved([(name, args) for name, _, args in configs],
                                   lambda args: wave_run(args, exact, t_end))
            for name, (seconds, (error, report)) in measured.items():
                row = {**fields[name][0], "dofs": report["dofs"], "error_final": error,
                       "wall_s": round(seconds, 6), "runs": RUNS,
                       "slabs_on_level_map": report.get("slabs_on_level_map")}
                rows.append(row)
                print({key: row[key] for key in ("scenario", "method", "variant", "degree_x",
                                                  "nx", "error_final", "wall_s")})
    return rows


def forced_rows():
    """The paper's example 4 as an ODE: plain and stabilized PWR k = 1, 2, 3, the
    trapezoidal rule and Gauss-Legendre s = 1, 2, 3; the error of u at T."""
    from app.problems.exact import linear_ode_solution
    from app.inputs.expressions import parse
    from app.baselines.gauss import gauss_ode
    from app.baselines.newmark import newmark_ode
    from app.spacetime.ode import Oscillator, solve_oscillator
    from app.checks.stability import largest_stable_step
    from app.common.timing import Phases
    from meshes.grading import time_nodes

    t_end = 93.0
    problem = Oscillator(1.0, 0.0, 1.0, -2.0, 0.2, [parse("-10*sin(0.2*t)", ("t",))])
    exact = linear_ode_solution(problem.M, problem.C, problem.K, problem.u0, problem.v0,
                                problem.forces)
    u_exact = float(exact(np.array([t_end]))[0][0, 0])

    def pwr(job):
        degree, n, stabilization = job
        phases = Phases()
        h = t_end / n
        solution = solve_oscillator(problem, time_nodes(t_end, n + 1, dt_first=h * h / t_end),
                                    degree, 1e-12, timings=phases,
                                    stabilization=stabilization)
        return sum(phases.seconds.values()), float(abs(solution.end_state()[0][0] - u_exact)), \
            solution.dofs

    def baseline(job):
        method, stages, steps = job
        start = time.perf_counter()
        t, u, _ = newmark_ode(problem, t_end / steps, t_end) if method == "newmark" else \
            gauss_ode(problem, t_end / steps, t_end, stages)
        seconds = time.perf_counter() - start
        return seconds, float(abs(u[-1, 0] - float(exact(t[-1:])[0][0, 0]))), steps + 1

    plain = {1: (128, 512, 2048, 8192), 2: (64, 128, 256, 512, 1024),
             3: (32, 64, 128, 256, 512)}
    stab = {1: (128, 512, 2048, 8192), 2: (32, 64, 128, 256, 512, 1024),
            3: (16, 32, 64, 128, 256, 512)}
    configs, fields = [], {}

    def add(name, job, run, **row):
        configs.append((name, (run, job)))
        fields[name] = {"scenario": "forced", "degree_x": 0, "nx": 0, **row}

    for degree in (1, 2, 3):
        limit = largest_stable_step(1.0, degree)
        for n in plain[degree][:2] if QUICK else plain[degree]:
            if t_end / n < limit:
                add(f"pwr {degree} {n}", (degree, n, "none"), pwr, method="pwr",
                    variant="whole", degree_t=degree, ht_over_hx=round(t_end / n, 4))
        for n in stab[degree][:2] if QUICK else stab[degree]:
            add(f"pwr-stab {degree} {n}", (degree, n, "projection"), pwr, method="pwr-stab",
                variant="whole", degree_t=degree, ht_over_hx=round(t_end / n, 4))
    for steps in (800, 3200) if QUICK else (800, 3200, 12800, 51200, 204800):
        add(f"newmark {steps}", ("newmark", 0, steps), baseline, method="newmark",
            variant=f"dt = {t_end / steps:.4g}", degree_t=1, ht_over_hx=t_end / steps)
    gauss_steps = {1: (800, 3200, 12800, 51200), 2: (50, 100, 200, 400, 800, 1600),
                   3: (25, 50, 100, 200, 400, 800)}
    for s, counts in gauss_steps.items():
        for steps in counts[:2] if QUICK else counts:
            add(f"gauss {s} {steps}", ("gauss", s, steps), baseline, method="gauss",
                variant=f"s = {s}, dt = {t_end / steps:.4g}", degree_t=2 * s,
                ht_over_hx=t_end / steps)
    measured = interleaved(configs, lambda pair: pair[0](pair[1]))
    rows = []
    for name, (seconds, (error, dofs)) in measured.items():
        rows.append({**fields[name], "dofs": dofs, "error_final": error,
                     "wall_s": round(seconds, 6), "runs": RUNS})
        print(rows[-1])
    return rows


def phase_rows(rows, entries):
    """Where the time of the fastest runs goes: for each wave scenario and each of PWR,
    Newmark and Gauss, the fastest measured run at the smallest target it reaches, rerun
    interleaved; the median of each phase, and for slabs the first and a later slab."""
    out = []
    for scenario in dict.fromkeys(row["scenario"] for row in rows if row["scenario"] in
                                  SCENARIOS):
        spec, exact = SCENARIOS[scenario], exact_solution(scenario)
        configs = []
        for method in ("pwr", "newmark", "gauss"):
            reached = [e for e in entries if e["scenario"] == scenario
                       and e["method"] == method and e["fastest_measured"]]
            if not reached:
                continue
            entry = min(reached, key=lambda e: float(e["target"]))
            row = next(r for r in rows if r["scenario"] == scenario
                       and entry["fastest_measured"].startswith(label(r) + ":"))
            name = f"{row['method']} {row['variant']} k={row['degree_x']} nx={row['nx']}"
            args = next(a for n, _, a in wave_configs(scenario, int(row["degree_x"]),
                                                      int(row["nx"])) if n == name)
            configs.append((label(row), args, float(entry["target"])))
        reports = {name: [] for name, *_ in configs}
        for _, args, _ in configs:
            wave_run(args, exact, spec["t_end"])
        for _ in range(RUNS):
            for name, args, _ in configs:
                reports[name].append(wave_run(args, exact, spec["t_end"])[2])
        for name, _, target in configs:
            entry = {"scenario": scenario, "target": target, "configuration": name,
                     "work_s": round(float(np.median([work_seconds(r)
                                                      for r in reports[name]])), 6)}
            for phase in ("mesh", "compile", "assemble", "coupling", "solve"):
                entry[f"{phase}_s"] = round(float(np.median(
                    [r["timings_s"].get(phase, 0.0) for r in reports[name]])), 6)
            last = reports[name][-1]
            entry["time_levels"] = last.get("steps") or last.get("elements")
            for key in ("slabs", "slabs_on_level_map", "slab_first_s", "slab_median_s"):
                values = [r.get(key) for r in reports[name]]
                entry[key] = None if values[0] is None else \
                    round(float(np.median(values)), 9)
            out.append(entry)
            print(entry)
    return out


def main(scenarios=None):
    """Every scenario (the files work_precision*.csv, .png), or the named ones alone (the
    files work_precision-NAME...csv, .png)."""
    known = ("forced", *SCENARIOS)
    unknown = set(scenarios or ()) - set(known)
    if unknown:
        sys.exit(f"unknown scenario {sorted(unknown)[0]!r} (known: {', '.join(known)})")
    chosen = [name for name in known if not scenarios or name in scenarios]
    stem = "work_precision" + ("" if not scenarios else "-" + "-".join(chosen))
    quiet()
    start = time.perf_counter()
    rows = forced_rows() if "forced" in chosen else []
    for scenario in chosen[1:] if chosen[0] == "forced" else chosen:
        rows += wave_rows(scenario)
        write_rows(stem, rows)  # what is measured so far survives a stop
        print(f"{scenario} done after {time.perf_counter() - start:.0f} s", flush=True)
    write_rows(stem, rows)
    entries = table(rows)
    write_rows(stem + "_table", entries)
    draw(rows, stem)
    write_rows(stem + "_phases", phase_rows(rows, entries))


if __name__ == "__main__":
    main(sys.argv[1:])
