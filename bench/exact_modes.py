"""Exact solutions of the tensor benchmark's new scenarios (bench/tensor_search.py).

- ``pulse2d``: an off-centre Gaussian pulse u0 = exp(-((x - x0)^2 + (y - y0)^2) / s^2),
  v0 = 0, in the rectangle [0, L] x [0, H] with fixed sides. The pulse is separable and its
  value on the sides is below 1e-13, so its double sine series is the product of two 1D
  sine series, each computed once by Gauss-Legendre quadrature; every mode m, n then turns
  with its own frequency a pi sqrt((m/L)^2 + (n/H)^2). Exact to rounding.
- ``box``: the standing mode sin(pi x/L) sin(pi y/H) sin(pi z/D) cos(w t) of the box with
  fixed faces, w = a pi sqrt(1/L^2 + 1/H^2 + 1/D^2).
"""

import numpy as np

__all__ = ["box_mode", "pulse_series", "sine_coefficients"]


def sine_coefficients(f, length, modes, points=600):
    """b_m = 2/L int_0^L f(x) sin(m pi x / L) dx, m = 1..modes (Gauss-Legendre)."""
    nodes, weights = np.polynomial.legendre.leggauss(points)
    x, w = 0.5 * length * (nodes + 1.0), 0.5 * length * weights
    m = np.arange(1, modes + 1)
    return 2.0 / length * (np.sin(np.pi * np.outer(m, x) / length) @ (w * f(x)))


def pulse_series(length, height, centre, width, alpha=1.0, modes=(70, 55)):
    """u(x, t, y) of the Gaussian pulse in the rectangle with fixed sides, by modes."""
    bx = sine_coefficients(lambda x: np.exp(-((x - centre[0]) / width) ** 2), length,
                           modes[0])
    by = sine_coefficients(lambda y: np.exp(-((y - centre[1]) / width) ** 2), height,
                           modes[1])
    kx = np.pi * np.arange(1, modes[0] + 1) / length
    ky = np.pi * np.arange(1, modes[1] + 1) / height
    omega = alpha * np.sqrt(kx[:, None] ** 2 + ky[None, :] ** 2)

    def exact(x, t, y):
        amplitude = np.outer(bx, by) * np.cos(omega * float(t))
        x, y = np.atleast_1d(x), np.atleast_1d(y)
        return np.sum((np.sin(np.outer(x, kx)) @ amplitude) * np.sin(np.outer(y, ky)), axis=1)
    return exact


def box_mode(length, height, depth, alpha=1.0):
    """u(x, t, y, z) of the box's lowest standing mode, fixed faces."""
    omega = alpha * np.pi * np.sqrt(length ** -2 + height ** -2 + depth ** -2)

    def exact(x, t, y, z):
        return (np.sin(np.pi * x / length) * np.sin(np.pi * y / height)
                * np.sin(np.pi * z / depth) * np.cos(omega * t))
    return exact
