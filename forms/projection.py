"""The pieces of the projection (Zank) stabilization shared by the PWR forms.

The stiffness term is taken with trial and test functions projected in time: ``(K P u, P v)``,
P the L2 projection onto polynomials of degree k - 1 in t on each time element. P only
removes the degree-k Legendre component, so on a prismatic Q_k cell (a time element of
size h_t)::

    (K P u, P v) = (K u, v) - beta_k h_t^(2k) (K d_t^k u, d_t^k v),
    beta_k = (k! / (2k)!)^2 / (2k + 1)

(1/12, 1/720, 1/100800 for k = 1, 2, 3): one more UFL term in each form.
"""

import math

import ufl
from ufl.algorithms import estimate_total_polynomial_degree

from meshes.spacetime import time_coordinate

__all__ = ["projection_beta", "projection_measure", "time_derivative", "time_extent"]


def projection_beta(degree: int) -> float:
    """beta_k: what the degree-k Legendre mode in t weighs against its k-th derivative."""
    return (math.factorial(degree) / math.factorial(2 * degree)) ** 2 / (2 * degree + 1)


def time_extent(mesh):
    """Each cell's own extent h_t in t, from the Jacobian's t-row (prismatic cells).

    Not CellDiameter (the diagonal), and CellVolume / Circumradius do not compile on
    quadrilaterals in FFCx 0.5.
    """
    J = ufl.Jacobian(mesh)
    time = time_coordinate(mesh)
    return sum(abs(J[time, j]) for j in range(J.ufl_shape[1]))


def time_derivative(w, mesh, order: int = 1):
    """d_t^order w on a space-time mesh (or a time axis)."""
    time = time_coordinate(mesh)
    for _ in range(order):
        w = w.dx(time)
    return w


def projection_measure(mesh, degree: int, coefficient=None):
    """dx for the stabilized term, at quadrature degree 2k (k + 1 Gauss points a direction)
    plus the estimated degree of its ``coefficient`` (a^2, or the material's constants).

    The term's integrand, d_t^k grad_x u . d_t^k grad_x v of Q_k functions, is constant in t
    and of degree at most 2k in each space direction, so with a constant coefficient on
    prismatic cells with parallel sides (DOLFINx's rectangle and box) this is exact. UFL's
    own estimate would take 3k (125 points a Q3 hexahedron instead of 64): 1.4x the time.
    """
    extra = 0 if coefficient is None else estimate_total_polynomial_degree(coefficient)
    return ufl.dx(domain=mesh, metadata={"quadrature_degree": 2 * degree + extra})
