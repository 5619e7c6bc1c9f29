"""Conditional stability of PWR time elements, checked before any assembly.

For ``u'' + w^2 u = 0`` the PWR equations of the elements away from the ends form a
symmetric recurrence of the vertex values (element interiors condensed). It stays bounded
while its Bloch wave number is real, i.e. while ``(w h)^2`` lies in the first band of the
element pencil (K_e, M_e); the band ends where the pencil of one element with opposite
end values (phase pi) has its lowest eigenvalue. Past it the solution grows without bound:
``w h`` = sqrt(12) (degree 1), sqrt(10) (2), 3.1425 (3). These values are computed here
from the element itself, not typed in.

A semi-discrete operator in x brings its largest frequency w_max. On a P_k mesh in x the
element bound ``w_max <= max_e sqrt(lambda_max(K_e, M_e))`` is exact for free ends (and
within a fraction of a percent below it for Dirichlet ends): w_max = c_k a / h_x with
c_k = sqrt(12), sqrt(60), 13.04.

The projection stabilization (forms/projection.py) removes the limit: its vertex recurrence
is that of Gauss-Legendre, bounded for any w h. The programs then skip the guard, except
for a custom form's own w_max (terms it adds unprojected); the force-resolution check stays.
"""

import functools

import basix
import numpy as np

from app.common.errors import InputError


@functools.cache
def element_pencil(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices of one Lagrange element on [0, 1] (equispaced nodes)."""
    element = basix.create_element(basix.ElementFamily.P, basix.CellType.interval, degree,
                                   basix.LagrangeVariant.equispaced)
    points, weights = basix.make_quadrature(basix.CellType.interval, 2 * degree)
    table = element.tabulate(1, points)
    phi, dphi = table[0, :, :, 0], table[1, :, :, 0]
    return (phi.T * weights) @ phi, (dphi.T * weights) @ dphi


def _pencil_eigenvalues(M, K):
    L = np.linalg.cholesky(M)
    Linv = np.linalg.inv(L)
    return np.sort(np.linalg.eigvalsh(Linv @ K @ Linv.conj().T).real)


@functools.cache
def first_stop_band(degree: int) -> tuple[float, float]:
    """(start, end) of the first band of w h where PWR time elements grow without bound.

    Both ends are eigenvalues of one element whose end value is tied to minus its start
    value (Bloch phase pi); for degree 1 the band never ends. Past the end, degrees 2
    and 3 are bounded again, but their solutions there are not accurate.
    """
    M, K = element_pencil(degree)
    P = np.zeros((degree + 1, degree))
    P[0, 0], P[1, 0] = 1.0, -1.0
    P[2:, 1:] = np.eye(degree - 1)
    edges = np.sqrt(_pencil_eigenvalues(P.T @ M @ P, P.T @ K @ P))
    return float(edges[0]), float(edges[1]) if degree > 1 else float("inf")


def critical_omega(degree: int) -> float:
    """Largest stable w * h of PWR time elements of ``degree``: the first stop band's start."""
    return first_stop_band(degree)[0]


@functools.cache
def spatial_frequency_factor(degree: int) -> float:
    """c_k with w_max = c_k a / h_x for P_k elements in x (the element bound, sharp)."""
    M, K = element_pencil(degree)
    return float(np.sqrt(_pencil_eigenvalues(M, K)[-1]))


def wave_frequency_bound(degree: int, alpha: float, *sizes: float) -> float:
    """w_max of a^2 lap(u) on P_k elements of size h_x (Q_k rectangles h_x x h_y, boxes
    h_x x h_y x h_z): c_k a sqrt(h_x^-2 + h_y^-2 + h_z^-2), one term per size given.

    That is the element bound (the tensor element's pencil has the eigenvalues of the 1D
    pencils summed), and the global operator is a tensor product too, so it is exact for
    free sides and slightly above the truth with Dirichlet sides, as in 1D.
    """
    return spatial_frequency_factor(degree) * alpha * float(
        np.sqrt(sum(h ** -2.0 for h in sizes)))


def largest_stable_step(w_max: float, degree: int) -> float:
    """The longest time element of ``degree`` that is stable for frequencies up to w_max.

    The one formula behind the guard, the tests and the benchmarks.
    """
    return critical_omega(degree) / w_max


def ode_max_frequency(M, K) -> float:
    """Largest undamped natural frequency sqrt(lambda_max(K, M)) of an ODE system."""
    M, K = np.atleast_2d(M), np.atleast_2d(K)
    values = _pencil_eigenvalues((M + M.T) / 2, (K + K.T) / 2)
    return float(np.sqrt(max(values[-1], 0.0)))


def stability_ratio(w_max: float, t_nodes, degree: int) -> float:
    """w_max * (largest time element) / critical w h of the degree; stable while <= 1."""
    return float(w_max * np.diff(t_nodes).max() / critical_omega(degree))


def check_stability(w_max, t_nodes, degree, given_sizes=None, allow_unstable=False,
                    source="", stabilization="none"):
    """Refuse an unstable time axis with what would make it stable; returns the ratio.

    ``given_sizes`` maps the keys of the element sizes the user fixed (dt_first, ...) to
    their values; they stay as they are when counting the smallest stable number of
    elements, and the refusal names one of them when it is too large itself. A plain run
    (``stabilization`` "none") is also told of --stabilization projection, which has no
    limit; a stabilized run that still has one (a custom form's w_max) is not.
    """
    ratio = stability_ratio(w_max, t_nodes, degree)
    if ratio <= 1.0 + 1e-9 or allow_unstable:
        return ratio
    h_stable = largest_stable_step(w_max, degree)
    duration = t_nodes[-1] - t_nodes[0]
    fixed = {key: size for key, size in (given_sizes or {}).items() if size is not None}
    too_large = [key for key, size in fixed.items() if size > h_stable]
    if too_large:
        key, advice = too_large[0], f"--{too_large[0].replace('_', '-')} must shrink"
    else:
        need = len(fixed) + int(np.ceil((duration - sum(fixed.values())) / h_stable
                                        * (1 - 1e-12)))
        key, advice = "elements", f"use --elements {need} or more"
    if stabilization == "none":
        advice += ", or --stabilization projection (stable for any time element)"
    raise InputError(key, (
        f"unstable time axis: w_max * h_t = {ratio * critical_omega(degree):.4g} exceeds "
        f"{critical_omega(degree):.4g}, the limit of degree {degree} (w_max = {w_max:.4g}"
        f"{source}); time elements must be at most {h_stable:.4g}: {advice}, "
        "or pass --allow-unstable"))


def force_frequency(forces: list) -> float | None:
    """The largest angular frequency in the forces (exponential polynomials in t), or None
    when no force is known to oscillate."""
    frequencies = [force.frequency("t") for force in forces if force is not None]
    return max((f for f in frequencies if f is not None), default=None)


def check_force_resolution(forces: list, t_nodes, degree: int, allow: bool = False) -> None:
    """Refuse a force that oscillates faster than the time elements can represent."""
    omega = force_frequency(forces)
    h = np.diff(t_nodes).max()
    if omega is None or allow or omega * h <= critical_omega(degree):
        return
    raise InputError("force", f"oscillates at {omega:.4g} rad per unit time, faster than "
                              f"time elements of {h:.4g} resolve ({critical_omega(degree) / h:.4g}"
                              f" at most): use elements of at most "
                              f"{critical_omega(degree) / omega:.4g}, or pass --allow-unstable")


def check_newmark(beta, gamma, w_max, dt, fixed_ends=False, allow_unstable=False,
                  step_key="newmark_dt"):
    """Refuse Newmark parameters and steps that blow up; returns w_max dt / limit (or 0).

    For u'' + w^2 u = 0 Newmark is unconditionally stable for 2 beta >= gamma >= 1/2, stable
    for gamma >= 1/2 > 2 beta / gamma only while w dt <= (gamma/2 - beta)^(-1/2), and
    unstable at every step for gamma < 1/2. With beta = 0 a prescribed displacement cannot
    be reached through the acceleration (it divides by beta dt^2).
    """
    if gamma < 0.5:
        raise InputError("newmark_gamma", f"{gamma:g} < 1/2 grows at every step size: use "
                                          "gamma >= 1/2 (0.5 with beta = 0.25 is the "
                                          "trapezoidal rule)")
    if beta == 0.0 and fixed_ends:
        raise InputError("newmark_beta", "0 cannot prescribe the displacement of a Dirichlet "
                                         "end (it divides by beta dt^2): use beta > 0")
    if 2.0 * beta >= gamma:
        return 0.0
    limit = (gamma / 2.0 - beta) ** -0.5
    ratio = w_max * dt / limit
    if ratio > 1.0 + 1e-9 and not allow_unstable:
        raise InputError(step_key, f"unstable Newmark steps: w_max dt = {w_max * dt:.4g} "
                                   f"exceeds {limit:.4g}, the limit of beta = {beta:g}, gamma "
                                   f"= {gamma:g} (w_max = {w_max:.4g}); steps must be at most "
                                   f"{limit / w_max:.4g}, or use 2 beta >= gamma (stable for "
                                   "any step), or pass --allow-unstable")
    return ratio
