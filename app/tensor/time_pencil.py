"""The time matrices of one PWR element, and the small pencil that decouples a later element.

On one time element of length h with the equispaced Lagrange basis phi_0..phi_k (the nodes
of the space-time Q_k cell in t), a PWR solution ``u = sum_j U_j(x) phi_j(t)`` of
``M u'' + C u' + K u = f`` tested with ``w(x) phi_i(t)`` gives the cell form (forms/wave.py
with its space integrated out)::

    a_ij = (-int phi_i' phi_j' dt) M + (int phi_i phi_j dt - beta_k h^(2k) int phi_i^(k)
           phi_j^(k) dt) K + (int phi_i phi_j' dt) C,

the beta term only for the projection-stabilized form (DESIGN.md section 3). Every integral
is taken exactly by Gauss-Legendre quadrature on [0, 1]. :class:`ElementBlocks` holds the
(k + 1) x (k + 1) factor of M, K and C (damping ``C = c M`` folded into M's).

A later element of the weak hand-off (app/spacetime/slabs.py) has the unknowns U_1..U_k and the
equations of its first k test levels: ``(P (x) M + Q (x) K) U = rhs`` with the k x k
blocks ``P, Q`` of those rows and columns. With ``P^-1 Q = T B T^-1`` (T real, B block
diagonal: the real eigenvalues, and ``[[a, b], [-b, a]]`` for a pair ``a +- ib``)::

    P (x) M + Q (x) K = (P T (x) I) (I (x) M + B (x) K) (T^-1 (x) I),

so U = (T (x) I) Y with ``(M + mu K) Y_i = z_i`` for each real shift mu and one real 2N x 2N
system ``[[M + a K, b K], [-b K, M + a K]]`` for each pair, ``z = ((P T)^-1 (x) I) rhs``
(:class:`LaterPencil`). The shifts scale with h^2; for h = 1 they are DESIGN.md section 7's.
"""

import functools
import math

import numpy as np

from app.algebra.pencil import Pencil

__all__ = ["ElementBlocks", "FirstPencil", "LaterPencil", "lagrange_table", "projection_beta",
           "reference_matrices", "shifted_pencil", "time_quadrature"]


def projection_beta(degree: int) -> float:
    """beta_k of the projection stabilization (forms/projection.py's, here without UFL)."""
    return (math.factorial(degree) / math.factorial(2 * degree)) ** 2 / (2 * degree + 1)


def lagrange_table(degree: int, s, derivative: int = 0) -> np.ndarray:
    """d^derivative phi_j / ds^derivative at the points s of [0, 1]: shape (len(s), k + 1),
    phi_j the Lagrange polynomial of the equispaced node j / k."""
    nodes = np.linspace(0.0, 1.0, degree + 1)
    table = np.empty((len(np.atleast_1d(s)), degree + 1))
    for j in range(degree + 1):
        others = np.delete(nodes, j)
        poly = np.poly1d(np.poly(others) / np.prod(nodes[j] - others))
        table[:, j] = np.polyder(poly, derivative)(np.atleast_1d(s)) if derivative \
            else poly(np.atleast_1d(s))
    return table


def time_quadrature(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points and weights on [0, 1]."""
    s, w = np.polynomial.legendre.leggauss(points)
    return (s + 1.0) / 2.0, w / 2.0


@functools.cache
def reference_matrices(degree: int) -> dict:
    """The element integrals on [0, 1], exact (k + 1 Gauss points): ``stiff`` = int phi_i'
    phi_j', ``mass`` = int phi_i phi_j, ``convect`` = int phi_i phi_j', ``top`` = int
    phi_i^(k) phi_j^(k), and the slopes phi_j'(0), phi_j'(1) (``start``, ``end``). Made once
    a degree (a stepper per mesh of --adapt asks again), read-only."""
    s, w = time_quadrature(degree + 1)
    phi, dphi = lagrange_table(degree, s), lagrange_table(degree, s, 1)
    dk = lagrange_table(degree, s, degree)
    found = {"stiff": dphi.T @ (w[:, None] * dphi), "mass": phi.T @ (w[:, None] * phi),
             "convect": phi.T @ (w[:, None] * dphi), "top": dk.T @ (w[:, None] * dk),
             "start": lagrange_table(degree, [0.0], 1)[0],
             "end": lagrange_table(degree, [1.0], 1)[0]}
    for array in found.values():
        array.setflags(write=False)
    return found


class ElementBlocks:
    """The time factors of one element of length h: ``of_m``, ``of_k``, ``of_c`` ((k + 1) x
    (k + 1), row = test level, column = trial level; physical scale, no h factored out).

    ``damping`` c with ``C = c M`` is folded into ``of_m`` (``of_c`` then stays unused), and
    Rayleigh's ``stiffness_damping`` beta (``C = c M + beta K``) into ``of_k``: the C term
    ``of_c (x) C`` is exactly ``c of_c (x) M + beta of_c (x) K``, so the element keeps two
    terms and a later one still diagonalizes. ``stabilized`` subtracts beta_k h^(2k) int
    phi_i^(k) phi_j^(k) from ``of_k`` (the stiffness term's projection, not the damping's).
    """

    def __init__(self, degree: int, h: float, stabilized: bool = False,
                 damping: float | None = None, stiffness_damping: float | None = None):
        ref = reference_matrices(degree)
        self.degree, self.h, self.ref = degree, h, ref
        top = projection_beta(degree) * ref["top"] if stabilized else 0.0
        self.of_k = h * (ref["mass"] - top) + (stiffness_damping or 0.0) * ref["convect"]
        self.of_c = ref["convect"]
        self.of_m = -ref["stiff"] / h + (damping or 0.0) * ref["convect"]

    def slopes(self, end: bool) -> np.ndarray:
        """u_t at the element's end (or start) from its nodal values: phi_j'(s) / h."""
        return self.ref["end" if end else "start"] / self.h

    def load_weights(self, points: int) -> tuple[np.ndarray, np.ndarray]:
        """(s_q, B) for the load at ``points`` Gauss points: ``L_i = sum_q B[i, q] F(t_a + s_q
        h)``, ``B[i, q] = h w_q phi_i(s_q)`` (the space-time form's rule in t)."""
        s, table = _load_table(self.degree, points)
        return s, self.h * table


@functools.cache
def _load_table(degree: int, points: int) -> tuple[np.ndarray, np.ndarray]:
    """(s_q, w_q phi_i(s_q)) on [0, 1], once a degree and rule (a stepper per mesh of
    --adapt asks again), read-only."""
    s, w = time_quadrature(points)
    table = (lagrange_table(degree, s) * w[:, None]).T
    s.setflags(write=False)
    table.setflags(write=False)
    return s, table


class LaterPencil(Pencil):
    """The pencil of a later element: ``P = of_m[:k, 1:]``, ``Q = of_k[:k, 1:]``."""

    def __init__(self, blocks: ElementBlocks):
        k = blocks.degree
        super().__init__(blocks.of_m[:k, 1:], blocks.of_k[:k, 1:])


class FirstPencil(Pencil):
    """The pencil of the penalized first element from its M and K time blocks ``of_m``,
    ``of_k`` as app/tensor/tensor.py makes them (test level k carrying ``a_final`` and the
    penalty ``(1/eps) M u_t(t0)``): the rows of levels k, 1, .., k-1. The penalty's row is
    scaled by eps, which leaves the solution as it is and the pencil well conditioned:
    eigenvector condition 1, 5.4, 13.6 (plain, k = 1-3), 1, 4.0, 8.9 (stabilized), for any
    eps below 1e-8. Its shifts are one of O(eps h^2) (a mass solve) and k - 1 others: 0.15
    h^2 (plain k = 2), 1/6 h^2 (stabilized k = 2), a pair for k = 3. ``S`` takes the
    unscaled right-hand side."""

    def __init__(self, of_m: np.ndarray, of_k: np.ndarray, eps: float):
        k = len(of_m) - 1
        rows = [k] + list(range(1, k))
        P, Q = of_m[rows, 1:].copy(), of_k[rows, 1:].copy()
        P[0] *= eps
        Q[0] *= eps
        super().__init__(P, Q)
        self.S = self.S.copy()
        self.S[:, 0] *= eps  # (P T)^-1 of the unscaled rows: diag(eps, 1, ..) applied first


def shifted_pencil(of_m: np.ndarray, of_k: np.ndarray, lam: complex) -> tuple:
    """(real, pencil) of a later element's shifted system ``B - lambda G`` with the reaction
    eliminated (app/tensor/window.py): ``Pt = P + lambda p_0 e_k' + lambda / (1 - lambda)
    e_0 (s_new + lambda s_0 e_k')`` from M's cell block ``of_m`` (p_0 its column of level 0
    on the rows, s its column sums), Qt alike from ``of_k``. The real k x k pencil for a
    real lambda, else the real 2k x 2k form ``[[Re, -Im], [Im, Re]]`` of the complex one."""
    k = len(of_m) - 1
    tilde = []
    for block in (of_m, of_k):
        P = block[:k, 1:].astype(complex)
        sums = block.sum(axis=0)
        P[:, -1] += lam * block[:k, 0]
        P[0, :] += lam / (1.0 - lam) * sums[1:]
        P[0, -1] += lam / (1.0 - lam) * lam * sums[0]
        tilde.append(P)
    if abs(lam.imag) <= 1e-14:
        return True, Pencil(tilde[0].real, tilde[1].real)
    return False, Pencil(*(np.block([[P.real, -P.imag], [P.imag, P.real]]) for P in tilde))
