"""The tensor path keeps one factor per distinct later shift: the penalized first
element's coupled k N factor, used once a run, is freed before the later elements are
factored (docs/benchmarks-tensor.md, goal 4)."""

import numpy as np
from mpi4py import MPI

from app.cli.wave_options import OPTIONS, expression_variables
from app.common.timing import Phases
from app.inputs.options import resolve
from app.problems.semidiscrete import semidiscrete_wave
from app.tensor.tensor import TensorPWR
from app.wave import PROG


def _stepper(k):
    argv = ["--length", "1", "--nx", "6", "--degree", str(k), "--u0", "sin(pi*x)",
            "--v0", "x*(1 - x)", "--quiet"]
    values = resolve(OPTIONS, argv, PROG, "", "wave", variables=expression_variables)
    system = semidiscrete_wave(values, MPI.COMM_WORLD, 0.0, Phases())
    return TensorPWR(system, k, 1e-12, stabilized=True), system.M.getSize()[0]


def test_first_element_factor_is_freed_and_rebuilt_alike():
    stepper, n = _stepper(3)
    runs = []
    for _ in range(2):  # the second run's first element is built anew, to the same numbers
        stepper.start(0.0)
        stepper.step(0.0, 0.01, first=True)
        sizes = [s.A.getSize()[0] for s in stepper.solvers() if s is not None]
        assert 3 * n not in sizes  # nothing kept of the first element's 3 N system
        stepper.step(0.01, 0.1)
        sizes = sorted(s.A.getSize()[0] for s in stepper.solvers() if s is not None)
        assert sizes == [n, 2 * n]  # the later element: one real shift, one pair
        runs.append(stepper.levels.copy())
    # the same steps twice in one process: the same bits unless a threaded BLAS splits its
    # sums differently, which moves them by a few EPS of their size; 1e-14 allows that
    assert np.allclose(runs[0], runs[1], rtol=0, atol=1e-14 * np.abs(runs[0]).max())
    stepper.destroy()
