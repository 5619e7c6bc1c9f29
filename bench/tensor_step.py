"""One later PWR element of the tensor path against one Gauss-Legendre step (docs/tensor.md).

The same semi-discrete system (app/problems/semidiscrete.py), the same step length, the same spatial
solver (PETSc's LU, one rank); degree k against s = k stages. Each figure is the median
over ``STEPS`` steps of a stepper already factored (the factorizations are timed apart:
``setup_s``, the first step), in one process; the two steppers step in turn, so that a
machine shared with other work slows both alike. The PWR later element
is k decoupled spatial solves (real 2N x 2N blocks for complex shifts) and a few
mat-vecs; the Gauss step is one sN x sN coupled solve (app/baselines/gauss.py).
"""

import statistics
import time

from bench.common import QUICK, quiet, write_rows

CASES = [  # (name, options, degree)
    ("1d-P3", ["--length", 1, "--nx", 40 if QUICK else 160], 3),
    ("2d-Q2", ["--length", 1, "--height", 1, "--nx", 20 if QUICK else 60,
               "--ny", 20 if QUICK else 60], 2),
    ("2d-Q3", ["--length", 1, "--height", 1, "--nx", 12 if QUICK else 40,
               "--ny", 12 if QUICK else 40], 3),
    ("3d-Q2", ["--length", 1, "--height", 1, "--depth", 1, "--nx", 4 if QUICK else 10,
               "--ny", 4 if QUICK else 10, "--nz", 4 if QUICK else 10], 2),
]
STEPS = 30 if QUICK else 200


def _values(options, degree):
    from app.inputs.options import resolve
    from app.wave import PROG
    from app.cli.wave_options import OPTIONS, expression_variables

    argv = [str(a) for a in options] + ["--degree", str(degree), "--quiet",
                                        "--u0", "sin(pi*x)", "--eps", "1e-12"]
    return resolve(OPTIONS, argv, PROG, "", "wave", variables=expression_variables)


def _median_steps(steps, h):
    """For each stepper: (set-up seconds: its first step, the median seconds of its next
    STEPS steps), the steppers taking their steps in turn."""
    setup, seconds = [], [[] for _ in steps]
    for step in steps:
        start = time.perf_counter()
        step(0.0, h)
        setup.append(time.perf_counter() - start)
    for n in range(STEPS):
        for step, times in zip(steps, seconds):
            start = time.perf_counter()
            step((n + 1) * h, h)
            times.append(time.perf_counter() - start)
    return [(first, statistics.median(times)) for first, times in zip(setup, seconds)]


def measure(name, options, degree):
    """The row of one case: N, median seconds of a PWR later element and a Gauss step."""
    from mpi4py import MPI

    from app.baselines.gauss import GaussLegendre
    from app.problems.semidiscrete import semidiscrete_wave
    from app.tensor.tensor import TensorPWR
    from app.common.timing import Phases

    values = _values(options, degree)
    system = semidiscrete_wave(values, MPI.COMM_WORLD, 0.0, Phases())
    h = 0.2 * values["length"] / values["nx"]
    pwr = TensorPWR(system, degree, 1e-12, stabilized=True)
    pwr.start(0.0)
    pwr.step(0.0, 0.01, first=True)
    gauss = GaussLegendre(system, degree, "petsc")
    gauss.start(0.0, system.u0, system.v0)
    (pwr_setup, pwr_step), (gauss_setup, gauss_step) = _median_steps([pwr.step, gauss.step], h)
    pwr.destroy()
    return {"case": name, "dofs": system.M.getSize()[0], "degree": degree, "steps": STEPS,
            "pwr_later_element_s": pwr_step, "gauss_step_s": gauss_step,
            "ratio": pwr_step / gauss_step, "pwr_setup_s": pwr_setup,
            "gauss_setup_s": gauss_setup, "later_elements": pwr.later_path}


def main():
    quiet()
    rows = [measure(*case) for case in CASES]
    for row in rows:
        print(f"{row['case']:6s} N = {row['dofs']:6d}: PWR later element "
              f"{1e6 * row['pwr_later_element_s']:9.1f} us, Gauss-Legendre step "
              f"{1e6 * row['gauss_step_s']:9.1f} us, ratio {row['ratio']:.2f}; set-up "
              f"{row['pwr_setup_s']:.3f} s against {row['gauss_setup_s']:.3f} s")
    write_rows("tensor_step", rows)


if __name__ == "__main__":
    main()
