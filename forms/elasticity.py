"""The penalized space-time weak form of elastodynamics ``rho (u_tt + c u_t) = div sigma(u) + f``.

Linear isotropic elasticity, the displacement u a vector with one component per space
dimension (two: plane strain), ``sigma(u) = 2 mu eps(u) + lambda tr(eps(u)) I`` with
``eps(u) = sym(grad_x u)``. On the space-time mesh (time the last coordinate), for all
vector v with v = 0 at t = 0::

    a(u, v) = int_Q ( -rho v_t . u_t + sigma(u) : eps(v) + rho c v . u_t ) dx dt
              + int_{t=T} rho v . u_t dx
              + (1/eps) int_{t=T} rho v(x, T) . u_t(x, 0) dx           <- the penalty
    L(v)    = int_Q v . f dx dt + (1/eps) int_{t=T} rho v . v0 dx

The structure and the keys are those of forms/wave.py (``a``, ``a_final``, ``a_penalty``,
``L``, ``L_penalty``), with the same time derivative and spatial gradient; the penalty
weight is the mass ``W = rho M_x``, so that it weighs every density alike. Traction-free
sides are natural; Dirichlet sides (whole or per component, rollers) and u(x, 0) = u0 are
boundary conditions. Stabilized (``projection=k``): the stiffness term taken with u and v
projected in t, the plain term minus ``beta_k h_t^(2k) sigma(d_t^k u) : eps(d_t^k v)``
(forms/projection.py).
"""

import ufl

from forms.projection import projection_beta, projection_measure, time_derivative, time_extent
from forms.wave import spatial_gradient
from meshes.tags import FINAL, INITIAL

__all__ = ["elasticity_forms", "hooke", "spatial_stiffness", "strain", "stress"]


def strain(w, mesh):
    """The small strain ``sym(grad_x w)`` of a displacement on a space-time mesh."""
    return ufl.sym(spatial_gradient(w, mesh))


def hooke(e, lame_lambda, lame_mu):
    """Hooke's law of an isotropic material: ``2 mu e + lambda tr(e) I`` of a strain e."""
    return 2 * lame_mu * e + lame_lambda * ufl.tr(e) * ufl.Identity(e.ufl_shape[0])


def stress(w, mesh, lame_lambda, lame_mu):
    """The stress of a displacement on a space-time mesh."""
    return hooke(strain(w, mesh), lame_lambda, lame_mu)


def spatial_stiffness(u, w, lame_lambda, lame_mu):
    """``sigma(u) : eps(w) dx`` on a spatial mesh (any dimension): the stiffness form of
    the semi-discrete ``rho M u'' + K u = f`` (the time integrator's k(u, w))."""
    return ufl.inner(hooke(ufl.sym(ufl.grad(u)), lame_lambda, lame_mu),
                     ufl.sym(ufl.grad(w))) * ufl.dx


def elasticity_forms(V, facet_tags, rho, lame_lambda, lame_mu, eps, v0=None, f=None,
                     damping=None, projection=None):
    """UFL forms ``a``, ``a_final``, ``a_penalty``, ``L`` and ``L_penalty`` (None when zero).

    ``V`` is a vector space (one component per space dimension); ``rho``, ``lame_lambda``
    and ``lame_mu`` are UFL scalars; ``v0`` and ``f`` UFL vectors and ``damping`` c, each
    None when zero. ``projection`` is the time degree k of the stabilized stiffness term,
    None for the paper's form.
    """
    mesh = V.mesh
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags)

    def d_t(w, order=1):
        return time_derivative(w, mesh, order)

    def stiffness(trial, test):
        return ufl.inner(stress(trial, mesh, lame_lambda, lame_mu), strain(test, mesh))

    a = (-rho * ufl.inner(d_t(v), d_t(u)) + stiffness(u, v)) * ufl.dx
    if projection is not None:
        k = projection
        a -= projection_beta(k) * time_extent(mesh) ** (2 * k) * stiffness(
            d_t(u, k), d_t(v, k)) * projection_measure(mesh, k, lame_lambda + lame_mu)
    if damping is not None:
        a += rho * damping * ufl.inner(v, d_t(u)) * ufl.dx
    return {
        "a": a,
        "a_final": rho * ufl.inner(v, d_t(u)) * ds(FINAL),
        "a_penalty": (1 / eps) * rho * ufl.inner(v, d_t(u)) * ds(INITIAL),
        "L": None if f is None else ufl.inner(v, f) * ufl.dx,
        "L_penalty": None if v0 is None else (1 / eps) * rho * ufl.inner(v, v0) * ds(FINAL),
    }
