"""The search of the tensor benchmark (issue 19, items 8 and 9; its driver and program is
bench/tensor_precision.py): work against precision of PWR on the tensor path (``--assembly
tensor``), PWR on the space-time mesh (``--assembly spacetime``, 1D and 2D only), Newmark
and Gauss-Legendre, each at its best configuration for the errors at T of 1e-4, 1e-5 and
1e-6 (docs/benchmarks-tensor.md).

Scenarios: in 1D ``pulse``, ``manufactured`` and ``narrow`` of bench/work_precision.py; in
2D its ``membrane`` and ``pulse2d`` (new, tuned on nothing: an off-centre Gaussian pulse
in a 2.4 x 1.8 rectangle with fixed sides, exact by modes, bench/exact_modes.py); in 3D
``box``, the lowest standing mode of the unit cube with fixed faces (exact).

The search (:func:`search`): every method over degrees 1-3, a few meshes (``grids``) and a
few time elements or steps per mesh (:func:`configs`); each configuration is run once
warm, then timed once, in this process (work seconds: mesh, compile, assemble, coupling,
solve). For each target and method the best configuration is the fastest measured run
whose error at T is at or below the target (:func:`best_configs`). Those are then rerun
each in its own process (bench/one_run.py), all of a scenario's in turn, ``RUNS`` rounds
(:func:`rerun`): their phases and peak memory, and the ratios of the same round. The goals
(bench/tensor_precision.py's :func:`goal_jobs`): on the mesh and time axis of the best PWR
(tensor) run at 1e-5, that run against Gauss-Legendre with s = k stages on the same time
axis and spatial solver.
"""

import json
import os
import subprocess
import sys

import numpy as np

from bench.common import QUICK, RESULTS, RUNS

TARGETS = (1e-4, 1e-5, 1e-6)
METHODS = ("pwr-tensor", "pwr-spacetime", "newmark", "gauss")
STEP_CAP = 20000
WHOLE_LIMIT = {1: 3e5, 2: 3e4}  # space-time DOFs of a whole-domain solve (work_precision.py)
SPACETIME_AXES = ("plain 0.8 limit", "stab h_t=1h/a", "stab h_t=2h/a")
BASE = {  # the scenarios of bench/work_precision.py, fewer meshes each
    "pulse": {1: (160, 320), 2: (40, 80, 160), 3: (20, 40, 80)},
    "manufactured": {1: (160, 320), 2: (40, 80), 3: (20, 40, 80)},
    "narrow": {1: (480, 960), 2: (240, 480), 3: (120, 240, 480)},
    "membrane": {1: (32, 64), 2: (8, 16, 32), 3: (4, 8, 16)},
}
NEW = {
    "pulse2d": {"data": ["--length", 2.4, "--height", 1.8,
                         "--u0", "exp(-((x - 1.0)**2 + (y - 0.85)**2)/0.15**2)",
                         "--left", 0, "--right", 0, "--bottom", 0, "--top", 0],
                "t_end": 1.3, "length": 2.4, "height": 1.8, "alpha": 1.0,
                "grids": {1: (48,), 2: (24, 48), 3: (16, 24, 36)}},
    "box": {"data": ["--length", 1.0, "--height", 1.0, "--depth", 1.0,
                     "--u0", "sin(pi*x)*sin(pi*y)*sin(pi*z)", "--left", 0, "--right", 0,
                     "--bottom", 0, "--top", 0, "--front", 0, "--back", 0],
            "t_end": 1.0, "length": 1.0, "height": 1.0, "depth": 1.0, "alpha": 1.0,
            "grids": {1: (8,), 2: (4, 8, 12), 3: (4, 6, 8)}},
}
SCENARIO_NAMES = (*BASE, *NEW)


def scenario_spec(name):
    """A scenario's data, time, sizes and meshes."""
    if name in NEW:
        return NEW[name]
    from bench.work_precision import SCENARIOS

    return {**SCENARIOS[name], "grids": BASE[name]}


def exact_solution(name):
    """u(x, t[, y[, z]]) of a scenario as a numpy function."""
    from bench.exact_modes import box_mode, pulse_series

    if name == "pulse2d":
        return pulse_series(2.4, 1.8, (1.0, 0.85), 0.15)
    if name == "box":
        return box_mode(1.0, 1.0, 1.0)
    from bench.work_precision import exact_solution as base

    return base(name)


def space_options(spec, nx):
    """(options, element sizes, dimension) of a scenario's mesh of nx elements in x."""
    options, sizes = ["--nx", nx], [spec["length"] / nx]
    for key, size in (("ny", "height"), ("nz", "depth")):
        if spec.get(size) is not None:
            n = max(1, round(nx * spec[size] / spec["length"]))
            options += [f"--{size}", spec[size], f"--{key}", n]
            sizes.append(spec[size] / n)
    return options, sizes, len(sizes)


def configs(scenario, k, nx):
    """(name, row fields, app.wave arguments) of every method on one mesh and degree."""
    from app.checks.stability import largest_stable_step, wave_frequency_bound

    spec = scenario_spec(scenario)
    t_end, alpha = spec["t_end"], spec["alpha"]
    space, sizes, dim = space_options(spec, nx)
    base = [*spec["data"], "--t-end", t_end, *space, "--degree", k]
    positions = int(np.prod([round(spec[s] / h) * k + 1 for s, h in
                             zip(("length", "height", "depth"), sizes)]))
    out = []

    def add(method, variant, args):
        name = f"{method} k={k} nx={nx} {variant}"
        out.append((name, {"scenario": scenario, "method": method, "variant": variant,
                           "degree": k, "nx": nx, "dim": dim}, [*base, *args]))

    def pwr_axis(h_t, stabilized):
        n = max(4, int(np.ceil(t_end / h_t - 1e-9)))
        return n, ["--elements", n + 1, "--dt-first", (t_end / n) ** 2 / t_end,
                   *(["--stabilization", "projection"] if stabilized else [])]

    limit = largest_stable_step(wave_frequency_bound(k, alpha, *sizes), k)
    axes = [(f"plain {f:g} limit", *pwr_axis(f * limit, False)) for f in (0.8, 0.4)]
    axes += [(f"stab h_t={c:g}h/a", *pwr_axis(c * sizes[0] / alpha, True))
             for c in ((1, 2) if QUICK else (0.5, 1, 2, 4))]
    for variant, n, axis in axes:
        if n > STEP_CAP:
            continue
        add("pwr-tensor", variant, ["--assembly", "tensor", *axis])
        if variant not in SPACETIME_AXES:  # the space-time runs are slow: fewer of them
            continue
        if dim < 3 and positions * (n * k + 1) < WHOLE_LIMIT[dim]:
            add("pwr-spacetime", variant + " whole", ["--assembly", "spacetime", *axis])
        elif dim < 3 and n >= 20:
            add("pwr-spacetime", variant + " 10-element slabs",
                ["--assembly", "spacetime", *axis, "--slabs", (n + 1) // 10])
    for c in (1.0, 0.3, 0.1) if QUICK else (1.0, 0.3, 0.1, 0.03):
        steps = int(np.ceil(t_end / (c * (sizes[0] / alpha) ** ((k + 1) / 2))))
        if steps <= STEP_CAP:
            add("newmark", f"dt={c:g}(h/a)^{(k + 1) / 2:g} steps={steps}",
                ["--method", "newmark", "--elements", steps, "--dt-first", t_end / steps])
    for s in (1, 2, 3):
        for c in (2.0, 1.0, 0.5):
            steps = max(2, int(np.ceil(t_end / (c * (sizes[0] / alpha) ** ((k + 1) / (2 * s))))))
            if steps <= STEP_CAP:
                add("gauss", f"s={s} steps={steps}",
                    ["--method", "gauss", "--stages", s, "--elements", steps,
                     "--dt-first", t_end / steps])
    unique = {tuple(map(str, args)): (name, row, args) for name, row, args in out}
    return list(unique.values())


def search(scenario):
    """Stage one: every configuration of a scenario warmed, then timed once (in process)."""
    from bench.work_precision import interleaved, wave_run

    spec, exact = scenario_spec(scenario), exact_solution(scenario)
    rows = []

    def timed(args):
        """In this process; in 3D in a process of its own (what a run of this one leaves
        behind would add up to gigabytes), timed once and not warmed again."""
        if spec.get("depth") is None:
            return wave_run(args, exact, spec["t_end"])
        figures = one_run(scenario, args)
        if figures is None:
            raise RuntimeError("the run failed")
        return figures["work_s"], figures["error_final"], {"dofs": figures["dofs"]}

    for k, meshes in spec["grids"].items():
        for nx in meshes[:2] if QUICK else meshes:
            found = configs(scenario, k, nx)
            fields = {name: (row, args) for name, row, args in found}
            measured = interleaved([(name, args) for name, _, args in found], timed, runs=1,
                                   warm=spec.get("depth") is None)
            for name, (seconds, (error, report)) in measured.items():
                rows.append({**fields[name][0], "name": name, "dofs": report["dofs"],
                             "error_final": error, "work_s": round(seconds, 6),
                             "args": " ".join(map(str, fields[name][1])),
                             "loadavg_1min": round(os.getloadavg()[0], 2)})
            print(f"{scenario} k={k} nx={nx}: {len(measured)} runs", flush=True)
    return rows


def best_configs(rows, targets=TARGETS, methods=METHODS):
    """{(scenario, target, method): the row of the fastest run with error_final <= target}
    (no entry where no run reaches the target)."""
    best = {}
    for row in rows:
        for target in targets:
            if row["method"] in methods and float(row["error_final"]) <= target:
                key = (row["scenario"], target, row["method"])
                if key not in best or float(row["work_s"]) < float(best[key]["work_s"]):
                    best[key] = row
    return best


def args_of(row):
    """The app.wave arguments of a search row, made again from its degree and mesh (the
    CSV's ``args`` column joins them with spaces, which an expression may hold)."""
    for name, _, args in configs(row["scenario"], int(row["degree"]), int(row["nx"])):
        if name == row["name"]:
            return [str(a) for a in args]
    raise KeyError(row["name"])


def one_run(scenario, args):
    """A run in its own process (bench/one_run.py): its figures, or None if it failed."""
    done = subprocess.run([sys.executable, "-m", "bench.one_run", scenario, *map(str, args)],
                          capture_output=True, text=True, cwd=RESULTS.parent.parent)
    for line in done.stdout.splitlines():
        if line.startswith("ONE_RUN "):
            return json.loads(line[len("ONE_RUN "):])
    print(f"failed: {' '.join(map(str, args))}: {done.stderr.strip()[-300:]}", flush=True)
    return None


def rerun(jobs, runs=RUNS):
    """Each (label, scenario, args) job in its own process, every job in turn, ``runs``
    rounds; rows with the round, the load average and the job's figures."""
    rows = []
    for round_ in range(runs):
        for label, scenario, args in jobs:
            load = os.getloadavg()[0]
            figures = one_run(scenario, args)
            if figures is not None:
                rows.append({"label": label, "scenario": scenario, "round": round_,
                             "loadavg_1min": round(load, 2), **figures})
    return rows


def paired_ratio(rows, label_a, label_b, key="work_s"):
    """(median of the per-round ratios a/b of ``key``, the ratios): rounds where both ran."""
    a = {r["round"]: float(r[key]) for r in rows if r["label"] == label_a}
    b = {r["round"]: float(r[key]) for r in rows if r["label"] == label_b}
    ratios = [a[n] / b[n] for n in sorted(a) if n in b and b[n] > 0]
    return (float(np.median(ratios)) if ratios else None), ratios
