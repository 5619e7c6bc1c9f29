"""The growth check's threshold (app/checks/growth.py) at its edge: a final displacement up to
100 times the data's scale S passes and anything beyond it is refused (docs: "beyond 100
S"); a velocity that is not finite is refused whatever u is; the exact solution's size
at T is part of S. The results are made by hand, S by hand from the data (u0 = 1: S = 1,
a number every comparison below holds exactly in binary)."""

from types import SimpleNamespace

import numpy as np
import pytest
from mpi4py import MPI

from app.checks.growth import check_growth
from app.cli.wave_options import expression_variables
from app.common.errors import SolveError
from app.inputs.options import resolve
from app.wave import OPTIONS, PROG

T_NODES = np.linspace(0.0, 1.0, 5)
DOCUMENTED = 100.0  # the factor docs/ and the check's message state


def unit_data():
    """u0 = 1, v0 = 0, no force, free ends: S = max|u0| = 1 exactly."""
    return resolve(OPTIONS, ["--u0", "1", "--v0", "0", "--t-end", "1", "--exact", "none"],
                   PROG, "", "wave", variables=expression_variables)


def final(u, v=None, exact=None, x=None):
    u = np.atleast_1d(np.asarray(u, dtype=float))
    return SimpleNamespace(u_final=u, v_final=np.zeros_like(u) if v is None else
                           np.atleast_1d(np.asarray(v, dtype=float)), exact=exact, x_levels=x)


def test_up_to_100_times_the_scale_passes_and_beyond_it_is_refused():
    values = unit_data()
    check_growth(values, T_NODES, final([0.5, -DOCUMENTED]), MPI.COMM_WORLD)  # at the edge
    beyond = np.nextafter(DOCUMENTED, np.inf)  # the next double above 100 S
    with pytest.raises(SolveError, match=r"more than 100\b"):
        check_growth(values, T_NODES, final([0.0, beyond]), MPI.COMM_WORLD)
    with pytest.raises(SolveError):
        check_growth(values, T_NODES, final(2 * DOCUMENTED), MPI.COMM_WORLD)


def test_a_velocity_that_is_not_finite_is_refused():
    for bad in (np.nan, np.inf):
        with pytest.raises(SolveError):
            check_growth(unit_data(), T_NODES, final([1.0, 0.0], v=[0.0, bad]),
                         MPI.COMM_WORLD)


def test_the_exact_solution_at_t_counts_in_the_scale():
    """With an exact solution of size 49 at T, S = 1 + 49 = 50: 100 S = 5000 passes, the
    next double refused; without the exact term 5000 would be 5000 S."""
    def exact(x, t):
        return 49.0 + 0.0 * x * t

    x = np.array([0.0, 0.5, 1.0])
    check_growth(unit_data(), T_NODES, final([5000.0, 0.0, 0.0], exact=exact, x=x),
                 MPI.COMM_WORLD)
    with pytest.raises(SolveError):
        check_growth(unit_data(), T_NODES, final([np.nextafter(5000.0, np.inf), 0, 0],
                                                 exact=exact, x=x), MPI.COMM_WORLD)


def test_the_integrators_watch_measures_the_scale_of_what_its_run_met():
    """GrowthWatch (the Python integrator's check): S = max|u0| + d max|v0| + d^2 max|D^-1 f|
    + max|side data| over every load and side value the elements asked for, by hand:
    1 + 2 * 0.5 + 4 * 8 + 0.25 = 34.25 at d = 2 (each term exact in binary). A row of M
    whose diagonal is not positive is left out (its load 1e6 would make S 4e12)."""
    from app.checks.growth import GrowthWatch

    watch = GrowthWatch(u0=[1.0, -0.25, 0.0], v0=[0.0, -0.5, 0.1], t0=1.0,
                        mass_diagonal=[2.0, 0.5, 0.0], comm=MPI.COMM_WORLD)
    loads = iter([[3.0, 1.0, 1e6], [-1.0, -4.0, 1e6]])  # D^-1 f: 1.5, 2; -0.5, -8
    force_at = watch.force_at(lambda t: SimpleNamespace(array_r=np.array(next(loads))))
    sides = iter([[0.25], [-0.125]])
    fixed_values = watch.fixed_values(lambda t: np.array(next(sides)))
    for t in (1.5, 2.5):
        force_at(t), fixed_values(t)
    scale, zero = 34.25, np.zeros(3)
    watch.check(np.array([0.0, DOCUMENTED * scale, 0.0]), zero, 3.0)  # at the edge
    with pytest.raises(SolveError, match=r"times the data's scale 34\.2"):
        watch.check(np.array([np.nextafter(DOCUMENTED * scale, np.inf), 0.0, 0.0]), zero, 3.0)
    with pytest.raises(SolveError, match="not finite"):
        watch.check(np.zeros(3), np.array([0.0, np.inf, 0.0]), 3.0)


def test_with_zero_data_the_watch_judges_only_what_is_not_finite():
    from app.checks.growth import GrowthWatch

    watch = GrowthWatch(np.zeros(2), np.zeros(2), 0.0, np.ones(2), MPI.COMM_WORLD)
    watch.check(np.array([1e300, 0.0]), np.zeros(2), 1.0)
    with pytest.raises(SolveError, match="not finite"):
        watch.check(np.array([np.nan, 0.0]), np.zeros(2), 1.0)
