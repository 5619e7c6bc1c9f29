"""A cost model of ParaDiag windows on ranks in time x space, from measured inputs only
(bench/time_parallel.py's CSVs and bench/results/tensor_step.csv). It is a model: its
predictions beyond 2 ranks are not measurements. Writes time_parallel_model.csv and .png.

Per window of W = w P_t elements, each of the P_t groups (P_s ranks in space each) does
I + 1 residuals of its w elements and I preconditioner applications: the shifted solves of
its modes (at most ``load`` complex-mode equivalents, app/tensor/time_groups.py's
assignment), and four all-to-alls of its share of the window. The factorizations are made
once a run. Sequentially each element costs one later element of the tensor path, or one
Gauss-Legendre step, whichever is less (the best sequential stepper):

    T_par = E / W * ((I + 1) w t_res + I (load t_mode + 4 a2a)) + load t_factor
    a2a = (P_t - 1) latency + (w N (k + 1) 8 bytes / P_s) (P_t - 1) / P_t / bandwidth
    T_seq = E min(t_later, t_gauss) + t_later_factor

(the factorizations also left out, for a run long enough to make them negligible).

t_later and t_later_factor (a sequential later element's solve and factorization) at the
model's size come from the 3D Q2 measurements fitted as c N^p (two sizes: an extrapolation,
labelled so); t_mode, t_res and t_factor are their measured ratios to those (:func:`inputs`).
Space parallelism has Amdahl's speed-up S(P) = 1 / (f + (1 - f) / P), f fitted to the
measured 1- and 2-rank sequential runs with MUMPS; each group's seconds are divided by
S(P_s), the sequential run's by S(P).
"""

import csv
import math

import numpy as np

from app.tensor.time_groups import mode_owners
from bench.common import RESULTS, figure, write_rows

SPATIAL_DOFS = 1e6  # the model's 3D problem
LEVELS = 1e4        # its time levels: E = LEVELS / k elements
DEGREE = 2
ITERATIONS = 2      # a window at the default alpha (time_parallel_iterations.csv)
PER_GROUP = 2       # w: elements a group holds of a window
RANKS = [2 ** i for i in range(0, 11)]


def _rows(name):
    with open(RESULTS / f"{name}.csv") as stream:
        return list(csv.DictReader(stream))


def _power_law(points):
    """(c, p) of c N^p through the (N, seconds) points (least squares in logs)."""
    N, t = np.log([p[0] for p in points]), np.log([p[1] for p in points])
    p, log_c = np.polyfit(N, t, 1)
    return math.exp(log_c), p


def inputs(case="3d", dofs=SPATIAL_DOFS):
    """The measured figures the model takes, by name. A sequential later element's solve
    and factorization at ``dofs`` spatial DOFs of Q2 in the dimension of ``case`` (the rows
    of time_parallel_shifted.csv whose case starts so, fitted as c N^p); the window's
    figures as their measured ratios to those at the largest such case (1.6-2.1 for a
    complex mode's solve over all sizes measured); the machine's: Gauss-Legendre's step
    over PWR's (tensor_step.csv), Amdahl's fraction (MUMPS on 1 and 2 ranks,
    time_parallel_wall.csv), the network."""
    shifted = [r for r in _rows("time_parallel_shifted") if r["case"].startswith(case)]
    largest = max(shifted, key=lambda r: float(r["dofs"]))
    wall = {r["configuration"]: r for r in _rows("time_parallel_wall")}
    network = _rows("time_parallel_network")[0]
    at = {key: _power_law([(float(r["dofs"]), float(r[key])) for r in shifted])
          for key in ("later_solve_s", "later_setup_s")}
    t_later, t_factor = (c * dofs ** p for c, p in at.values())
    ratio = {key: float(largest[key]) / float(largest["later_solve_s"])
             for key in ("complex_mode_solve_s", "real_mode_solve_s", "residual_per_element_s")}
    real_over_complex = ratio["real_mode_solve_s"] / ratio["complex_mode_solve_s"]
    modes_of_8 = 3 + 2 * real_over_complex  # a window of 8: modes 1-3 complex, 0 and 4 real
    steps = [r for r in _rows("tensor_step") if r["case"].startswith(case)]
    gauss_over_pwr = min(1.0, float(steps[0]["gauss_step_s"]) /
                         float(steps[0]["pwr_later_element_s"])) if steps else 1.0
    speedup = float(wall["sequential, MUMPS"]["solve_s"]) / float(
        wall["sequential, 2 in space"]["solve_s"])
    return {"t_later": t_later, "t_later_factor": t_factor,
            "t_mode": ratio["complex_mode_solve_s"] * t_later,
            "real_over_complex": real_over_complex,
            "t_factor": float(largest["window_setup_s"]) / modes_of_8 /
            float(largest["later_setup_s"]) * t_factor,
            "t_res": ratio["residual_per_element_s"] * t_later,
            "exponents": {key: p for key, (_, p) in at.items()},
            "gauss_over_pwr": gauss_over_pwr,
            "serial_fraction": min(1.0, max(0.0, 2.0 / speedup - 1.0)),
            "latency": float(network["latency_s"]),
            "bandwidth": float(network["bandwidth_bytes_per_s"])}


def amdahl(ranks, fraction):
    return 1.0 / (fraction + (1.0 - fraction) / ranks)


def parallel_seconds(figures, time_ranks, space_ranks, dofs=SPATIAL_DOFS,
                     elements=LEVELS / DEGREE, per_group=PER_GROUP):
    """T_par of the module docstring (the iterations' part, and the factorizations')."""
    W = per_group * time_ranks
    owners = mode_owners(W, time_ranks)
    cost = np.ones(W // 2 + 1)
    cost[0] = figures["real_over_complex"]
    if W % 2 == 0:
        cost[-1] = figures["real_over_complex"]
    load = max(cost[owners == q].sum() for q in range(time_ranks))
    share = per_group * dofs * (DEGREE + 1) * 8 / space_ranks
    a2a = (time_ranks - 1) * figures["latency"] + \
        share * (time_ranks - 1) / time_ranks / figures["bandwidth"] if time_ranks > 1 else 0.0
    speed = amdahl(space_ranks, figures["serial_fraction"])
    window = ((ITERATIONS + 1) * per_group * figures["t_res"] +
              ITERATIONS * load * figures["t_mode"]) / speed + ITERATIONS * 4 * a2a
    return elements / W * window, load * figures["t_factor"] / speed


def check():
    """The model at the measured wall case (2D Q2, its own DOFs, window and elements) on 1
    and 2 time ranks, against the measured window seconds: time_parallel_model_check.csv."""
    rows = []
    for row in _rows("time_parallel_wall"):
        ranks = {"windows": 1, "windows, 2 in time": 2}.get(row["configuration"])
        if ranks is None:
            continue
        dofs, elements = float(row["dofs"]), float(row["elements"]) - 1
        window = int(row["window"]) if "window" in row else 16
        figures = inputs("2d", dofs)
        iterations, setup = parallel_seconds(figures, ranks, 1, dofs, elements,
                                             window // ranks)
        measured = float(row["window_solve_s"]) + float(row["window_setup_s"])
        rows.append({"configuration": row["configuration"], "dofs": dofs,
                     "predicted_s": iterations + setup, "measured_s": measured,
                     "predicted_over_measured": (iterations + setup) / measured})
    write_rows("time_parallel_model_check", rows)
    return rows


def sequential_seconds(figures, ranks, levels=LEVELS, factors=True):
    """The best sequential stepper on ``ranks`` ranks in space, its factorization included
    (``factors``)."""
    per_element = figures["t_later"] * figures["gauss_over_pwr"]
    setup = figures["t_later_factor"] if factors else 0.0
    return (levels / DEGREE * per_element + setup) / amdahl(ranks, figures["serial_fraction"])


def _total(figures, time_ranks, space_ranks, factors=True):
    iterations, setup = parallel_seconds(figures, time_ranks, space_ranks)
    return iterations + (setup if factors else 0.0)


def model():
    """Write time_parallel_model.csv and .png, and the check; returns the model's rows."""
    check()
    figures = inputs()
    rows = []
    for ranks in RANKS:
        best_sequential = sequential_seconds(figures, ranks)
        splits = [(_total(figures, ranks // s, s), ranks // s, s)
                  for s in RANKS if s <= ranks and ranks % s == 0]
        time_only = _total(figures, ranks, 1)
        without = _total(figures, ranks, 1, factors=False)
        best, time_ranks, space_ranks = min(splits)
        rows.append({"ranks": ranks, "best_sequential_s": best_sequential,
                     "time_parallel_s": time_only,
                     "speedup_time_parallel": sequential_seconds(figures, 1) / time_only,
                     "best_split_s": best, "best_time_ranks": time_ranks,
                     "best_space_ranks": space_ranks,
                     "speedup_best_split": sequential_seconds(figures, 1) / best,
                     "speedup_space_alone": sequential_seconds(figures, 1) / best_sequential,
                     "speedup_time_parallel_without_factors":
                         sequential_seconds(figures, 1, factors=False) / without,
                     "model": f"{SPATIAL_DOFS:.0e} DOFs 3D Q2, {LEVELS:.0e} levels",
                     **{f"input_{k}": v for k, v in figures.items() if k != "exponents"},
                     **{f"exponent_{k}": v for k, v in figures["exponents"].items()}})
    write_rows("time_parallel_model", rows)

    def draw(axes):
        ax = axes[0][0]
        ax.loglog(RANKS, [r["speedup_time_parallel"] for r in rows], "o-",
                  label="windows, all ranks in time")
        ax.loglog(RANKS, [r["speedup_best_split"] for r in rows], "s-",
                  label="windows, best time x space split")
        ax.loglog(RANKS, [r["speedup_space_alone"] for r in rows], "^-",
                  label="best sequential stepper, ranks in space (Amdahl fit)")
        ax.loglog(RANKS, [r["speedup_time_parallel_without_factors"] for r in rows], "v--",
                  label="windows, all in time, factorizations left out (a long run)")
        ax.axhline(1.0, color="0.5", lw=0.8)
        ax.set_xlabel("ranks")
        ax.set_ylabel("speed-up over the best sequential stepper on 1 rank")
        ax.legend(fontsize=8)
    figure("time_parallel_model", "Cost model (not measured beyond 2 ranks): 3D Q2, "
           f"{SPATIAL_DOFS:.0e} spatial DOFs, {LEVELS:.0e} levels", draw)
    return rows
