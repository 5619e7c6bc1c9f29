"""Exact solutions of ``M u'' + C u' + K u = f(t)`` with constant matrices.

When every component of the force is an exponential polynomial (constants, powers of t, and
sin, cos, exp, sinh, cosh of affine functions of t, in sums and products) the force obeys
``w' = S w``, ``f = F w``. Appending w to the first-order system gives one linear system
``z' = A z`` with ``z = (u, u', w)``, solved exactly by ``z(t) = exp(A t) z(0)``. This covers
the paper's eqs. 14, 19, 21 and 23, resonance, free fall and overdamping alike, without a
case split.
"""

import numpy as np

# Pade [13/13] coefficients and the largest 1-norm for which it reaches double precision
# (Higham, "The scaling and squaring method for the matrix exponential revisited", 2005).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def expm(stack: np.ndarray) -> np.ndarray:
    """Matrix exponential of each matrix in a stack of shape (N, d, d), by scaling and squaring."""
    stack = np.asarray(stack, dtype=float)
    norms = np.abs(stack).sum(axis=1).max(axis=1)
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / _THETA13))).astype(int)
    a = stack / (2.0 ** squarings)[:, None, None]
    b = _PADE13
    eye = np.broadcast_to(np.eye(stack.shape[1]), stack.shape)
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2
             + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    result = np.linalg.solve(v - u, v + u)
    for level in range(1, squarings.max(initial=0) + 1):
        more = squarings >= level
        result[more] = result[more] @ result[more]
    return result


class LinearODESolution:
    """u(t) and u'(t) of a linear constant-coefficient system with exponential-polynomial force."""

    def __init__(self, M, C, K, u0, v0, force_generators):
        M, C, K = (np.atleast_2d(np.asarray(X, dtype=float)) for X in (M, C, K))
        n = M.shape[0]
        sizes = [0 if g is None else len(g[2]) for g in force_generators]
        m = sum(sizes)
        A = np.zeros((2 * n + m, 2 * n + m))
        A[:n, n:2 * n] = np.eye(n)
        Minv = np.linalg.inv(M)
        A[n:2 * n, :n] = -Minv @ K
        A[n:2 * n, n:2 * n] = -Minv @ C
        z0 = np.concatenate([np.ravel(u0), np.ravel(v0), np.zeros(m)])
        offset = 2 * n
        for i, g in enumerate(force_generators):
            if g is None:
                continue
            S, c, w0 = g
            block = slice(offset, offset + len(w0))
            A[block, block] = S
            A[n:2 * n, block] = np.outer(Minv[:, i], c)
            z0[block] = w0
            offset += len(w0)
        self.n, self._A, self._z0 = n, A, z0

    def __call__(self, t):
        """Return (u, v), each of shape (len(t), n)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        chunk = max(1, (1 << 20) // self._A.size)  # a few stacks of 8 MB at a time
        z = np.concatenate([expm(t[i:i + chunk, None, None] * self._A) @ self._z0
                            for i in range(0, len(t), chunk)]) if len(t) else \
            np.zeros((0, len(self._z0)))
        return z[:, :self.n], z[:, self.n:2 * self.n]


def linear_ode_solution(M, C, K, u0, v0, forces: list) -> "LinearODESolution | None":
    """The exact solution, or None if some force component is not an exponential polynomial.

    ``forces`` is a list with one :class:`app.inputs.expressions.Expression` in ``t`` (or None for
    zero) per degree of freedom.
    """
    generators = []
    for f in forces:
        g = None if f is None or f.is_zero() else f.exponential_polynomial("t")
        if f is not None and not f.is_zero() and g is None:
            return None
        generators.append(g)
    return LinearODESolution(M, C, K, u0, v0, generators)


def free_vibration_period(M, C, K, forces: list) -> float | None:
    """Exact period of an undamped, unforced single-DOF oscillator, else None."""
    M, C, K = (np.atleast_2d(np.asarray(X, dtype=float)) for X in (M, C, K))
    forced = any(f is not None and not f.is_zero() for f in forces)
    if M.shape != (1, 1) or forced or C[0, 0] != 0.0 or K[0, 0] <= 0.0:
        return None
    return 2.0 * np.pi * np.sqrt(M[0, 0] / K[0, 0])


def reflected_dalembert(u0, length: float, alpha: float, fixed_ends: bool):
    """u(x, t) of u_tt = a^2 u_xx on [0, L], u(x, 0) = u0(x), u_t(x, 0) = 0, by reflections.

    d'Alembert's ``(U(x - a t) + U(x + a t)) / 2`` with U the 2L-periodic extension of u0,
    even for free ends (u_x = 0) and odd for fixed ends (u = 0). ``u0`` is an
    :class:`app.inputs.expressions.Expression` in x.
    """

    def extension(s):
        s = np.mod(s, 2.0 * length)
        mirrored = s > length
        values = u0.evaluate(x=np.where(mirrored, 2.0 * length - s, s))
        return np.where(mirrored, -values, values) if fixed_ends else values

    def solution(x, t):
        x, t = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(t, dtype=float))
        return 0.5 * (extension(x - alpha * t) + extension(x + alpha * t))

    return solution


def wave_exact_solution(values: dict):
    """The exact u(x, t) of a wave run as a numpy function of (x, t), or None (in two space
    dimensions of (x, t, y), in three of (x, t, y, z): :func:`app.problems.results.exact_at` calls
    it at (x, y (, z)) points).

    ``values["exact"]`` is None, "reflections" (:func:`reflected_dalembert`) or an
    :class:`app.inputs.expressions.Expression` in x and t.
    """
    exact = values["exact"]
    if exact is None:
        return None
    if exact == "reflections":
        return reflected_dalembert(values["u0"], values["length"], values["alpha"],
                                   fixed_ends=values["left"] != "free")
    def solution(x, t, y=None, z=None):
        space = {name: value for name, value in (("y", y), ("z", z)) if value is not None}
        return exact.evaluate(x=x, t=t, **space)
    return solution
