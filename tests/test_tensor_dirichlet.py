"""A moving Dirichlet end with data that do not vanish at the start, u(0, t) = g(t) with
g(t0) != 0, on the tensor engine (app/tensor/tensor.py: the start state takes g(t0) on the fixed
DOFs; every element the data at its time nodes): against the exact solution.

The travelling wave u = cos(x - t) on [0, 1] (g = cos(t) at x = 0, cos(1 - t) at x = 1,
u0 = cos x, v0 = sin x) from the command line, also split by --checkpoint / --restart at
t = 1/2 (g(1/2) != g(0)); and the integrator API (app/tensor/integrator.py) started at t0 = 0.7
with u0 = 0, whose start state is the data g(t0) on the fixed DOFs and u0 elsewhere, and
with the wave's own u0 converging to it. Errors converge at the method's rates when x and
t are refined together (the L2 error in space-time at order k + 1, the error at T at
order above k + 1/2; measured for k = 1, 2: L2 2.0 and 3.0, at T 1.9 and 3.3, after a
restart 2.6 and 4.0); a start state with the wrong boundary
values puts an O(1) spike at the end, which no refinement removes.
"""

import json
import math

import numpy as np
import pytest
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from mpi4py import MPI

from app.common.compat import lagrange_element
from app.common.jit import function_space
from app.tensor.integrator import PWRIntegrator
from app.wave import execute, main

WAVE = ["--length", 1, "--u0", "cos(x)", "--v0", "sin(x)", "--left", "cos(t)",
        "--right", "cos(1 - t)", "--exact", "cos(x - t)", "--eps", 1e-10, "--quiet",
        "--assembly", "tensor", "--stabilization", "projection"]  # no limit on h_t


def rate(coarse, fine):
    return math.log2(coarse / fine)


def wave_run(nx, degree, t_end=1.0, elements=None, extra=()):
    argv = [*WAVE, "--nx", nx, "--degree", degree, "--t-end", t_end,
            "--elements", elements or 2 * nx, *extra]
    return execute([str(a) for a in argv])[1].report


@pytest.mark.parametrize("degree", [1, 2])
def test_moving_end_from_a_nonzero_value_converges(degree):
    coarse, fine = wave_run(4, degree), wave_run(8, degree)
    assert rate(coarse["l2_error"], fine["l2_error"]) > degree + 0.7
    assert rate(coarse["max_error_final"], fine["max_error_final"]) > degree + 0.5
    assert fine["max_error_final"] < 2e-4  # measured 1.5e-4 (k = 1), 2.4e-7 (k = 2)


@pytest.mark.parametrize("degree", [1, 2])
def test_a_restart_on_a_moving_end_takes_the_data_at_its_time(degree, tmp_path):
    """The second half, from the checkpoint at t = 1/2 (where g = cos(1/2), not g(0) = 1),
    converges at T as the whole run does."""
    errors = []
    for nx in (4, 8):
        checkpoint, report = tmp_path / f"{nx}.json", tmp_path / f"{nx}-report.json"
        assert main([str(a) for a in [*WAVE, "--nx", nx, "--degree", degree, "--t-end", 0.5,
                                      "--elements", nx, "--checkpoint", checkpoint]]) == 0
        assert main([str(a) for a in [*WAVE, "--nx", nx, "--degree", degree, "--t-end", 1.0,
                                      "--elements", nx, "--restart", checkpoint,
                                      "--json", report]]) == 0
        errors.append(json.loads(report.read_text())["max_error_final"])
    assert rate(*errors) > degree + 0.5
    assert errors[1] < 3e-4  # measured 1.6e-4 (k = 1), 2.4e-7 (k = 2)


def _integrator(nx, t0, u0, h, degree=2):
    """P2 on [0, 1], the wave's moving ends as (DirichletBC, update) pairs."""
    V = function_space(dmesh.create_interval(MPI.COMM_WORLD, nx, [0.0, 1.0]),
                       lagrange_element("interval", 2))
    g = fem.Function(V)
    ends = fem.locate_dofs_geometrical(V, lambda X: np.isclose(X[0], 0.0) |
                                       np.isclose(X[0], 1.0))

    def update(t):
        g.interpolate(lambda X: np.cos(X[0] - t))

    update(t0)
    integrator = PWRIntegrator(
        V, lambda u, w: u * w * ufl.dx,
        lambda u, w: ufl.inner(ufl.grad(u), ufl.grad(w)) * ufl.dx,
        bcs=[(fem.dirichletbc(g, ends), update)], u0=u0,
        v0=None if u0 is None else (lambda X: np.sin(X[0] - t0)), degree=degree, h=h,
        t0=t0, stabilization="projection", eps=1e-10)
    return V, ends, integrator


def test_integrator_start_state_holds_the_data_at_t0():
    t0 = 0.7
    V, ends, integrator = _integrator(4, t0, None, 0.1)
    x = V.tabulate_dof_coordinates()[:, 0]
    u = integrator.u.x.array
    assert integrator.t == t0
    assert np.abs(u[ends] - np.cos(x[ends] - t0)).max() < 1e-15  # the data, as given
    others = np.setdiff1d(np.arange(len(u)), ends)
    assert np.all(u[others] == 0.0)
    integrator.destroy()


def test_integrator_from_t0_with_a_moving_end_converges():
    t0, T, errors = 0.7, 1.7, []
    for nx in (4, 8):
        V, _, integrator = _integrator(nx, t0, lambda X: np.cos(X[0] - t0), 0.5 / nx)
        integrator.run(T)
        x = V.tabulate_dof_coordinates()[:, 0]
        errors.append(np.abs(integrator.u.x.array - np.cos(x - T)).max())
        integrator.destroy()
    assert rate(*errors) > 2.5  # degree 2: above k + 1/2, as the command line's (3.0)
    assert errors[1] < 1e-5  # measured 1.0e-6
