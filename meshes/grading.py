"""Node positions of a graded time axis: a few given element sizes, the rest equal.

This covers the paper's "smaller first element discretization" (SFD): e.g. its figure 5
cubic grid is 12 elements over 11*pi, the first pi/10, the second 9*pi/10, the others pi.
A run's time axis is a :class:`TimeAxis`: made once from the options, before any mesh,
and handed to everything that needs the times (meshes, the DOF grid, outputs). Pure numpy,
so that a scene can be checked before DOLFINx is imported.
"""

import math
from dataclasses import dataclass

import numpy as np

from app.common.errors import SMALLEST, InputError

__all__ = ["TimeAxis", "refined_levels", "slab_nodes", "small_first_element", "time_nodes"]

MIN_ELEMENT = 1e-12  # the smallest time element, relative to the time domain


@dataclass(frozen=True)
class TimeAxis:
    """The vertex times of a run, and the slabs it is solved in (None: one solve).

    With slabs, ``nodes`` is their concatenation (each inner vertex once), so that the
    stability guard and the outputs see the axis that is really solved.
    """

    nodes: np.ndarray
    slabs: tuple | None = None

    @classmethod
    def in_slabs(cls, slabs):
        """The axis made of successive slabs (node arrays that share their end vertices)."""
        slabs = tuple(np.asarray(s, dtype=float) for s in slabs)
        return cls(np.concatenate([s[:-1] for s in slabs] + [slabs[-1][-1:]]), slabs)

    @property
    def elements(self) -> int:
        return len(self.nodes) - 1

    @property
    def t_end(self) -> float:
        return float(self.nodes[-1])

    def levels(self, degree: int) -> np.ndarray:
        """The times of the equispaced Lagrange nodes of ``degree``: the time levels."""
        return refined_levels(self.nodes, degree)


def refined_levels(nodes, degree):
    """The positions of the equispaced Lagrange nodes of ``degree`` on a 1D grid of ``nodes``."""
    nodes = np.asarray(nodes, dtype=float)
    steps = np.linspace(0.0, 1.0, degree + 1)[:-1]
    inner = (nodes[:-1, None] * (1.0 - steps) + nodes[1:, None] * steps).ravel()
    return np.append(inner, nodes[-1])


def time_nodes(t_end, elements, dt_first=None, dt_second=None, dt_last=None, t_start=0.0):
    """Vertex times t_0 < t_1 < ... < t_n of the time axis, as a float array of length n + 1.

    ``dt_first``, ``dt_second`` and ``dt_last`` fix the sizes of those elements; the other
    elements share what is left of ``t_end - t_start`` equally.
    """
    if not isinstance(elements, (int, np.integer)) or isinstance(elements, bool) or elements < 1:
        raise InputError("elements", f"must be a whole number >= 1, got {elements!r}")
    duration = float(t_end) - float(t_start)
    if not math.isfinite(duration) or duration <= 0.0:
        raise InputError("t_end", f"must be a finite time after the start {t_start}, got {t_end!r}")
    given = {}
    for key, size, position in (("dt_first", dt_first, 0), ("dt_second", dt_second, 1),
                                ("dt_last", dt_last, elements - 1)):
        if size is None:
            continue
        size = float(size)
        if not math.isfinite(size) or size <= 0.0:
            raise InputError(key, f"must be a positive element size, got {size!r}")
        if position in given or position >= elements:
            raise InputError(key, f"needs more elements: {elements} cannot hold dt_first, "
                                  "dt_second and dt_last as separate elements")
        given[position] = size
    sizes = np.empty(elements)
    free = [i for i in range(elements) if i not in given]
    taken = sum(given.values())
    if free:
        rest = (duration - taken) / len(free)
        if rest <= 1e-12 * duration:
            names = " + ".join(k for k, v in (("dt_first", dt_first), ("dt_second", dt_second),
                                             ("dt_last", dt_last)) if v is not None)
            raise InputError("t_end", f"{names} = {taken:g} leaves no room for the other "
                                      f"{len(free)} element(s) within {duration:g}")
        sizes[free] = rest
    elif abs(taken - duration) > 1e-12 * duration:  # the count leaves no free element
        names = ", ".join(k for k, v in (("dt_first", dt_first), ("dt_second", dt_second),
                                         ("dt_last", dt_last)) if v is not None)
        raise InputError("elements", f"{elements} element(s) leave none to fill the duration "
                                     f"{duration:g}: {names} (given or by default) add up to "
                                     f"{taken:g}; use more elements")
    for position, size in given.items():
        sizes[position] = size
    if sizes.min() < MIN_ELEMENT * duration:
        small = next((k for k, v in (("dt_first", dt_first), ("dt_second", dt_second),
                                     ("dt_last", dt_last)) if v is not None
                      and float(v) < MIN_ELEMENT * duration), "elements")
        raise InputError(small, f"a time element of {sizes.min():.3g} is below {MIN_ELEMENT:g} "
                                f"of the time domain ({duration:g}): double precision cannot "
                                "tell its nodes apart")
    if sizes.min() < SMALLEST:
        raise InputError("elements", f"{elements} elements make a time element of "
                                     f"{sizes.min():.3g}, below {SMALLEST:g}: h_t^(2k) of the "
                                     "projection and the guards' products leave the double "
                                     "range; use fewer")
    nodes = float(t_start) + np.concatenate([[0.0], np.cumsum(sizes)])
    nodes[-1] = float(t_end)
    return nodes


def small_first_element(t_end, elements, dt_second=None, dt_last=None, t_start=0.0):
    """The SFD first element h^2 / T, h the size the other elements get; None for one element.

    What a stabilized run takes when it is given no first element: the first element's
    error in the initial velocity then falls faster than the rest (order 2k at the vertices).
    """
    given = [size for size in (dt_second, dt_last) if size is not None]
    others = elements - 1 - len(given)
    duration = float(t_end) - float(t_start)
    if others < 1:
        return None
    h = (duration - sum(given)) / others
    return h * h / duration if h > 0.0 else None


def slab_nodes(nodes, slabs=None, slab_length=None, dt_first=None, dt_last=None):
    """Cut a time axis into slabs of whole elements; returns one node array per slab.

    ``slabs`` makes that many slabs of (nearly) equal numbers of elements; ``slab_length``
    cuts at the vertices nearest to its multiples. ``dt_first`` and ``dt_last`` then regrade
    every slab inside: a small first element (SFD) and a small last element, as the paper
    recommends, the rest of the slab equal.
    """
    nodes = np.asarray(nodes, dtype=float)
    elements = len(nodes) - 1
    if slabs is not None:
        if slabs > elements:
            raise InputError("slabs", f"{slabs} slabs need at least as many time elements, "
                                      f"not {elements}")
        cuts = np.unique(np.rint(np.linspace(0, elements, slabs + 1)).astype(int))
    else:
        if (nodes[-1] - nodes[0]) / slab_length > elements:
            raise InputError("slab_length", f"{slab_length:g} asks for more slabs than the "
                                            f"{elements} time elements: use --slabs "
                                            f"{elements} for one element a slab")
        targets = np.arange(nodes[0] + slab_length, nodes[-1], slab_length)
        cuts = np.unique(np.concatenate([[0], np.abs(nodes[:, None] - targets).argmin(0),
                                         [elements]]))
    parts = [nodes[a:b + 1] for a, b in zip(cuts[:-1], cuts[1:])]
    if dt_first is None and dt_last is None:
        return parts
    key = "slab_dt_first" if dt_first is not None else "slab_dt_last"
    try:
        return [time_nodes(p[-1], len(p) - 1, dt_first=dt_first, dt_last=dt_last,
                           t_start=p[0]) for p in parts]
    except InputError as err:
        raise InputError(key, f"does not fit every slab: {err.message}") from None


def windows_of(nodes, first_later: int, size) -> list:
    """(first element, W, h) of each window of a time axis: its elements from
    ``first_later`` on, in runs of equal length (12 digits, as the stepper names a length),
    cut into windows of ``size`` ("all": each run whole); the rest is stepped."""
    lengths = np.diff(np.asarray(nodes, dtype=float))
    found, n = [], first_later
    while n < len(lengths):
        key, end = f"{lengths[n]:.12e}", n + 1
        while end < len(lengths) and f"{lengths[end]:.12e}" == key:
            end += 1
        width = end - n if size == "all" else size
        for start in range(n, end - width + 1, width) if width > 1 else ():
            found.append((start, width, float(lengths[start])))
        n = end
    return found
