"""The decomposition of a k x k pencil ``P (x) M + Q (x) K`` into real shifts and pairs.

``P^-1 Q = T B T^-1`` with T real and B block diagonal (1 x 1 for a real eigenvalue,
``[[a, b], [-b, a]]`` for a pair ``a +- ib``) turns the coupled k N system into one N
system per real shift and one real 2N system per pair (app/algebra/decoupled.py). A later
PWR element's pencil (app/tensor/time_pencil.py) and a Gauss-Legendre stage system's
(app/baselines/gauss.py) are both of this kind.
"""

import numpy as np

__all__ = ["Pencil"]


class Pencil:
    """The decoupled k x k pencil ``P (x) M + Q (x) K``: a later PWR element's
    (:class:`LaterPencil`) or a Gauss-Legendre stage system's (app/baselines/gauss.py).

    ``shifts`` are the eigenvalues of P^-1 Q (h^2 times the unit element's), ``T`` the real
    basis, ``blocks`` the list of index groups (one index: a real shift, two: a complex
    pair) with ``B`` their real blocks, ``S = (P T)^-1`` the transform of the right-hand
    side, ``condition`` the 2-norm condition number of the (complex, unit-column)
    eigenvector matrix.
    """

    def __init__(self, P: np.ndarray, Q: np.ndarray):
        k = len(P)
        self.P, self.Q = P, Q
        mu, V = np.linalg.eig(np.linalg.solve(self.P, self.Q))
        order = np.lexsort((-mu.imag, mu.real))  # real values and each pair a +- ib together
        mu, V = mu[order], V[:, order]
        V = V / np.linalg.norm(V, axis=0)
        self.shifts, self.condition = mu, float(np.linalg.cond(V))
        columns, self.blocks, i = [], [], 0
        while i < k:
            if abs(mu[i].imag) <= 1e-12 * abs(mu[i]) or i == k - 1:
                columns.append(V[:, i].real)
                self.blocks.append((len(columns) - 1,))
                i += 1
            else:  # a +- ib with b > 0 first: P^-1 Q [vr, vi] = [vr, vi] [[a, b], [-b, a]]
                columns += [V[:, i].real, V[:, i].imag]
                self.blocks.append((len(columns) - 2, len(columns) - 1))
                i += 2
        self.T = np.column_stack(columns)
        self.B = np.linalg.solve(self.T, np.linalg.solve(self.P, self.Q) @ self.T)
        self.S = np.linalg.inv(self.P @ self.T)

    def block(self, group) -> np.ndarray:
        """The real block of an index group: 1 x 1 (a real shift) or 2 x 2 (a pair)."""
        return self.B[np.ix_(group, group)]
