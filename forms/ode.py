"""The PWR weak form (paper eq. 7) of ``M u'' + C u' + K u = f`` on a time mesh.

For all du with du(t0) = 0::

    int_t0^tf ( -du'.M u' + du.C u' + du.K u - du.f ) dt + du(tf).M u'(tf)
        + (1/eps) du(tf).W (u'(t0) - v0) = 0

The last term is non-local: its trial part lives at t0, its test part at tf. It is written
here as the initial-point form ``a_initial`` = (1/eps) du.W u' at t0, whose rows
:class:`app.coupling.FinalTimeCoupling` moves to tf. The v0 part is an ordinary
final-point term of L.
"""

import ufl

from meshes.tags import FINAL, INITIAL


def pwr_ode_forms(V, facet_tags, M, K, W, eps, v0=None, C=None, f=None):
    """UFL forms ``a``, ``L`` and ``a_initial`` of the PWR method.

    M, C, K, W are n x n UFL matrices (C None without damping), v0 and f n-vectors (None
    when zero); eps the penalty parameter. Zero terms are left out, so an undamped,
    unforced run never builds or compiles them. L is None when it would be zero.
    """
    u, du = ufl.TrialFunction(V), ufl.TestFunction(V)
    ds = ufl.Measure("ds", domain=V.mesh, subdomain_data=facet_tags)

    def rate(w):
        return w.dx(0)

    a = (-ufl.inner(M * rate(u), rate(du)) + ufl.inner(K * u, du)) * ufl.dx \
        + ufl.inner(M * rate(u), du) * ds(FINAL)
    if C is not None:
        a += ufl.inner(C * rate(u), du) * ufl.dx

    L = None
    if f is not None:
        L = ufl.inner(f, du) * ufl.dx
    if v0 is not None:
        penalty_load = (1 / eps) * ufl.inner(W * v0, du) * ds(FINAL)
        L = penalty_load if L is None else L + penalty_load

    a_initial = (1 / eps) * ufl.inner(W * rate(u), du) * ds(INITIAL)
    return {"a": a, "L": L, "a_initial": a_initial}
