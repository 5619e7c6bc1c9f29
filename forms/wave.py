"""The penalized space-time weak form of ``u_tt + c u_t = a^2 lap(u) + f`` on Q = Omega x [0, T].

On the space-time mesh (time the last coordinate; Omega an interval or a rectangle), for
all v with v = 0 at t = 0::

    a(u, v) = int_Q ( -v_t u_t + a^2 grad_x v . grad_x u + c v u_t ) dx dt
              + int_{t=T} v u_t dx
              + (1/eps) int_{t=T} v(x, T) u_t(x, 0) dx                 <- the penalty
    L(v)    = int_Q v f dx dt + (1/eps) int_{t=T} v v0 dx

This is paper eq. 7 with the semi-discrete M, C, K of space and the penalty weight W = M_x,
the L2 product on the end facet. Free sides are natural (zero flux); Dirichlet sides and
u(x, 0) = u0 are boundary conditions. The terms come apart as in forms/ode.py: ``a`` (the
integral over Q), ``a_final`` (int v u_t at t = T), ``a_penalty`` (the penalty's trial part,
as the same integrand on t = 0, whose rows :class:`app.spacetime.penalty.FinalTimePenalty` moves to
t = T), ``L`` (the source) and ``L_penalty`` (the penalty's data part, v0). The same
UFL serves one and two space dimensions.

Stabilized (``projection=k``, Zank's unconditionally stable variant): the stiffness term is
``a^2 (P grad_x u, P grad_x v)``, P the L2 projection onto degree k - 1 in t per time
element, written as the plain term minus ``beta_k h_t^(2k) a^2 (d_t^k grad_x u,
d_t^k grad_x v)`` (forms/projection.py); every other term stays as it is.
"""

import ufl

from forms.projection import projection_beta, projection_measure, time_derivative, time_extent
from meshes.spacetime import time_coordinate
from meshes.tags import FINAL, INITIAL

__all__ = ["spatial_gradient", "wave_forms"]


def spatial_gradient(w, mesh):
    """The gradient of w in space alone (the time coordinate left out): a vector for a
    scalar w, the matrix ``G[i, j] = d w_i / d x_j`` for a vector w."""
    time = time_coordinate(mesh)
    if w.ufl_shape == ():
        return ufl.as_vector([w.dx(i) for i in range(time)])
    return ufl.as_matrix([[w[i].dx(j) for j in range(time)] for i in range(w.ufl_shape[0])])


def wave_forms(V, facet_tags, alpha, eps, v0=None, f=None, damping=None, projection=None):
    """UFL forms ``a``, ``a_final``, ``a_penalty``, ``L`` and ``L_penalty`` (None when zero).

    ``alpha`` is the wave speed (a UFL scalar: a Constant, or any expression of x);
    ``v0`` the initial velocity and ``f`` the source as UFL expressions, ``damping`` c;
    each None when zero, so that its terms are neither built nor compiled. ``projection``
    is the time degree k of the stabilized stiffness term, None for the paper's form.
    """
    mesh = V.mesh
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags)

    def d_t(w, order=1):
        return time_derivative(w, mesh, order)

    def grad_x(w):
        return spatial_gradient(w, mesh)

    a = (-d_t(v) * d_t(u) + alpha**2 * ufl.inner(grad_x(u), grad_x(v))) * ufl.dx
    if projection is not None:
        k = projection
        a -= projection_beta(k) * time_extent(mesh) ** (2 * k) * alpha**2 * ufl.inner(
            d_t(grad_x(u), k), d_t(grad_x(v), k)) * projection_measure(mesh, k, alpha**2)
    if damping is not None:
        a += damping * v * d_t(u) * ufl.dx
    return {
        "a": a,
        "a_final": v * d_t(u) * ds(FINAL),
        "a_penalty": (1 / eps) * v * d_t(u) * ds(INITIAL),
        "L": None if f is None else v * f * ufl.dx,
        "L_penalty": None if v0 is None else (1 / eps) * v * v0 * ds(FINAL),
    }
