"""The penalized space-time weak form of ``u_tt + c u_t = a^2 u_xx + f`` on [0, L] x [0, T].

On the (x, t) mesh (x = coordinate 0, t = coordinate 1), for all v with v = 0 at t = 0::

    a(u, v) = int_Q ( -v_t u_t + a^2 v_x u_x + c v u_t ) dx dt + int_{t=T} v u_t dx
              + (1/eps) int_{t=T} v(x, T) u_t(x, 0) dx                 <- non-local
    L(v)    = int_Q v f dx dt + (1/eps) int_{t=T} v v0 dx

This is paper eq. 7 with the semi-discrete M, C, K of x and the penalty weight W = M_x, the
L2 product on the end facet. Free x-ends are natural (zero flux); Dirichlet ends and
u(x, 0) = u0 are boundary conditions. The terms come apart as in forms/ode.py: ``a`` (the
integral over Q), ``a_final`` (int v u_t at t = T), ``a_initial`` (the non-local term, as
the same integrand on t = 0, whose rows :class:`app.coupling.FinalTimeCoupling` moves to
t = T), ``L`` (the source) and ``L_final`` (the v0 part of the penalty).
"""

import ufl

from meshes.tags import FINAL, INITIAL


def wave_forms(V, facet_tags, alpha, eps, v0=None, f=None, damping=None):
    """UFL forms ``a``, ``a_final``, ``a_initial``, ``L`` and ``L_final`` (None when zero).

    ``alpha`` is the wave speed (a UFL scalar: a Constant, or any expression of x);
    ``v0`` the initial velocity and ``f`` the source as UFL expressions, ``damping`` c;
    each None when zero, so that its terms are neither built nor compiled.
    """
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    ds = ufl.Measure("ds", domain=V.mesh, subdomain_data=facet_tags)

    def d_t(w):
        return w.dx(1)

    def d_x(w):
        return w.dx(0)

    a = (-d_t(v) * d_t(u) + alpha**2 * d_x(v) * d_x(u)) * ufl.dx
    if damping is not None:
        a += damping * v * d_t(u) * ufl.dx
    return {
        "a": a,
        "a_final": v * d_t(u) * ds(FINAL),
        "a_initial": (1 / eps) * v * d_t(u) * ds(INITIAL),
        "L": None if f is None else v * f * ufl.dx,
        "L_final": None if v0 is None else (1 / eps) * v * v0 * ds(FINAL),
    }
