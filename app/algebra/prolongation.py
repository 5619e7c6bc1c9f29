"""The prolongation of a graded space nested in a fine tensor grid onto the fine grid's nodes.

The fine grid has ``cells[a]`` equal cells along each axis a and Q_k (P_k on an interval)
with equispaced nodes: its nodes are the integer lattice points j = 0 .. k cells[a] of every
axis. A graded grid keeps some of the fine vertices of each axis (its cells are products of
the kept intervals, unions of fine cells). A kept interval [v, w] has its k + 1 nodes at the
lattice points k v + m (w - v), m = 0 .. k: fine nodes. So the graded Q_k space is a
subspace of the fine one, its nodes a subset of the fine nodes, and the values of a graded
function at the fine nodes are its nodal values times P, exact: along each axis the Lagrange
basis of the kept interval at the fine lattice points (:func:`axis_prolongation`), and the
product of the axes' weights (:func:`prolongation`). The graded grid's operators are then
P^T A P, its hand-offs P u and projections, with no mesh, form or assembly of its own.
"""

import numpy as np

__all__ = ["axis_prolongation", "kept_nodes", "prolongation"]


def kept_nodes(kept: np.ndarray, k: int) -> np.ndarray:
    """The lattice points (fine node indices, increasing) of the graded nodes of one axis:
    ``kept`` the graded vertices' indices among the fine vertices."""
    kept = np.asarray(kept, dtype=np.int64)
    starts, widths = kept[:-1], np.diff(kept)
    inner = (k * starts[:, None] + np.arange(k)[None, :] * widths[:, None]).ravel()
    return np.append(inner, k * kept[-1])


def axis_prolongation(kept: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(columns, weights), each (k n + 1) x (k + 1) for n fine cells: the graded nodes
    (indices into :func:`kept_nodes`) of the kept interval that holds each fine lattice point,
    and their Lagrange basis functions' values there. A graded node's own row is 1 at itself
    and exactly 0 elsewhere (the products are of integer differences)."""
    kept = np.asarray(kept, dtype=np.int64)
    points = np.arange(k * kept[-1] + 1)
    cell = np.clip(np.searchsorted(k * kept, points, side="right") - 1, 0, len(kept) - 2)
    start, width = kept[cell], kept[cell + 1] - kept[cell]
    columns = cell[:, None] * k + np.arange(k + 1)[None, :]
    nodes = k * start[:, None] + np.arange(k + 1)[None, :] * width[:, None]  # lattice units
    weights = np.ones(columns.shape)
    for m in range(k + 1):
        for other in range(k + 1):
            if other != m:
                weights[:, m] *= (points - nodes[:, other]) / (nodes[:, m] - nodes[:, other])
    return columns, weights


def prolongation(comm, lattice: np.ndarray, axes: list, k: int):
    """The graded space's P over this rank's fine DOFs (``comm`` the fine grid's):
    ``lattice`` the fine lattice point of each owned fine DOF (n x d), ``axes`` the kept
    vertices of each axis.

    Returns (mask of the owned fine DOFs that are graded nodes, the graded index of every
    graded lattice point (a d-dimensional array, -1 nowhere: every graded point is some
    rank's), rows of P as CSR (index pointer, graded global columns, weights)). The graded
    DOFs are numbered in rank order, each rank's in its fine DOFs' order, so a graded vector's
    owned values are the fine owned values at the mask."""
    lattice = np.asarray(lattice, dtype=np.int64).reshape(len(lattice), -1)
    d = lattice.shape[1]
    nodes = [kept_nodes(kept, k) for kept in axes]
    tables = [axis_prolongation(kept, k) for kept in axes]
    places = []  # each owned DOF's graded node index along each axis, -1: none
    for a in range(d):
        where = np.searchsorted(nodes[a], lattice[:, a])
        where = np.minimum(where, len(nodes[a]) - 1)
        places.append(np.where(nodes[a][where] == lattice[:, a], where, -1))
    mask = np.all(np.column_stack(places) >= 0, axis=1)
    shape = tuple(len(n) for n in nodes)
    first = comm.exscan(int(mask.sum())) or 0
    flat = np.ravel_multi_index(tuple(np.column_stack(places)[mask].T), shape)
    numbers = np.full(int(np.prod(shape)), -1, dtype=np.int64)
    for keys, start in comm.allgather((flat, first)):
        numbers[keys] = start + np.arange(len(keys))
    numbers = numbers.reshape(shape)
    # the rows: products of the axes' (columns, weights), zero weights dropped
    columns = np.zeros((len(lattice), 1), dtype=np.int64)
    weights = np.ones((len(lattice), 1))
    strides = np.cumprod((1,) + shape[::-1])[::-1][1:]
    for a in range(d):
        c, w = (table[lattice[:, a]] for table in tables[a])
        columns = (columns[:, :, None] + strides[a] * c[:, None, :]).reshape(len(lattice), -1)
        weights = (weights[:, :, None] * w[:, None, :]).reshape(len(lattice), -1)
    keep = weights != 0.0
    pointer = np.concatenate([[0], np.cumsum(keep.sum(axis=1))]).astype(np.int32)
    graded = numbers.ravel()[columns[keep]]
    return mask, numbers, (pointer, graded, weights[keep])

