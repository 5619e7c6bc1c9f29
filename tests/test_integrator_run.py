"""PWRIntegrator.run(T) with an element length that does not divide T - t0: the last
element is cut to end at T (app/tensor/integrator.py), and u there is the exact solution's to
the discretization error (the moving-end travelling wave of tests/test_tensor_dirichlet.py)."""

import numpy as np
import pytest

from tests.test_tensor_dirichlet import _integrator


def test_run_cuts_the_last_element_to_end_at_t():
    t0, T, h = 0.7, 1.7, 0.3  # three elements of 0.3, then one of 0.1
    V, _, integrator = _integrator(8, t0, lambda X: np.cos(X[0] - t0), h)
    integrator.run(T)
    assert integrator.steps == 4
    assert integrator.t == pytest.approx(T, rel=0, abs=1e-12)
    x = V.tabulate_dof_coordinates()[:, 0]
    # P2 in x (h_x = 1/8) and k = 2 in t: 1e-3 at these element lengths (measured 2.1e-4);
    # an element past T would put u at t = 1.9, 0.2 of a unit slope away
    assert np.abs(integrator.u.x.array - np.cos(x - T)).max() < 1e-3
    integrator.destroy()
