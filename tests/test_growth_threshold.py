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
