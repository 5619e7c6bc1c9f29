"""The PWR weak form (paper eq. 7) of ``M u'' + C u' + K u = f`` on a time mesh.

For all du with du(t0) = 0::

    int_t0^tf ( -du'.M u' + du.C u' + du.K u - du.f ) dt + du(tf).M u'(tf)
        + (1/eps) du(tf).W (u'(t0) - v0) = 0

The forms come apart as the paper's eq. 10 sorts the terms: ``a`` (the integral),
``a_final`` (du(tf).M u'(tf)), ``a_penalty`` (the penalty's trial part), ``L`` (the force)
and ``L_penalty`` (the penalty's data part, v0). The penalty is non-local: its trial part
lives at t0, its test part at tf. ``a_penalty`` writes it as (1/eps) du.W u' at t0, whose
rows :class:`app.spacetime.penalty.FinalTimePenalty` moves to tf.

Stabilized (``projection=k``): the K term is ``(K P u, P du)``, P the L2 projection onto
degree k - 1 on each element, i.e. ``du.K u - beta_k h^(2k) d^k du.K d^k u``
(forms/projection.py).
"""

import ufl

from forms.projection import projection_beta, time_derivative, time_extent
from meshes.tags import FINAL, INITIAL


def pwr_ode_forms(V, facet_tags, M, K, W, eps, v0=None, C=None, f=None, projection=None):
    """UFL forms ``a``, ``a_final``, ``a_penalty``, ``L`` and ``L_penalty`` of the PWR method.

    M, C, K, W are n x n UFL matrices (C None without damping), v0 and f n-vectors (None
    when zero); eps the penalty parameter. Zero terms are left out (L and L_penalty are
    then None), so an undamped, unforced run never builds or compiles them. ``projection``
    is the degree k of the stabilized K term, None for the paper's form.
    """
    mesh = V.mesh
    u, du = ufl.TrialFunction(V), ufl.TestFunction(V)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags)

    def rate(w, order=1):
        return time_derivative(w, mesh, order)

    a = (-ufl.inner(M * rate(u), rate(du)) + ufl.inner(K * u, du)) * ufl.dx
    if projection is not None:
        k = projection
        a -= projection_beta(k) * time_extent(mesh) ** (2 * k) * ufl.inner(
            K * rate(u, k), rate(du, k)) * ufl.dx
    if C is not None:
        a += ufl.inner(C * rate(u), du) * ufl.dx
    return {
        "a": a,
        "a_final": ufl.inner(M * rate(u), du) * ds(FINAL),
        "a_penalty": (1 / eps) * ufl.inner(W * rate(u), du) * ds(INITIAL),
        "L": None if f is None else ufl.inner(f, du) * ufl.dx,
        "L_penalty": None if v0 is None else (1 / eps) * ufl.inner(W * v0, du) * ds(FINAL),
    }
