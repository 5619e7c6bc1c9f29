"""Space-time meshes: a spatial box times a graded time axis, prismatic along t.

Time is always the last coordinate: (x, t) for one space dimension, (x, y, t) for two, and
the time axis alone is an interval mesh whose only coordinate is t. The spacing is uniform
in each spatial direction; the time axis is graded exactly like the ODE time axis
(:func:`meshes.grading.time_nodes`), so every layer of cells is one time element and the
mesh is a tensor product of a spatial mesh and a time axis. For an interval or a
rectangle DOLFINx's own builders make it (quadrilaterals in (x, t), hexahedra in
(x, y, t)) and the time coordinate is then moved onto the graded nodes; any other spatial
mesh (one read from a file) is extruded along the time axis (:func:`extrude`).
"""

import numpy as np

from meshes.tags import BOTTOM, FINAL, INITIAL, LEFT, RIGHT, TOP, tag_boundary_facets
from meshes.time_mesh import grade_axis

__all__ = ["create_spacetime_mesh", "extrude", "nearest_level", "spatial_levels",
           "time_coordinate"]

_SIDES = ((LEFT, RIGHT), (BOTTOM, TOP))  # the two sides of each spatial direction


def time_coordinate(mesh) -> int:
    """Index of the time coordinate of a space-time mesh (or of a time axis): the last."""
    return mesh.geometry.dim - 1


def create_spacetime_mesh(comm, extent, cells, t_nodes, x_nodes=None):
    """Prismatic mesh of [0, extent[0]] (x [0, extent[1]]) x [t_nodes[0], t_nodes[-1]].

    ``extent`` and ``cells`` give the size and the number of cells of each spatial
    direction (one or two); ``x_nodes`` (increasing, from 0 to extent[0]) are graded
    vertices in x in place of the uniform ones (--adapt: ``cells[0]`` is then their cells,
    moved onto them as the time levels are). Returns (mesh, facet tags): INITIAL at
    t = t0, FINAL at t = T, LEFT/RIGHT at x = 0 and x = L, and in 2D BOTTOM/TOP at y = 0
    and y = H. DOLFINx partitions it over the ranks of ``comm``.
    """
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.mesh

    extent, cells = [float(e) for e in extent], [int(n) for n in cells]
    t_nodes = np.asarray(t_nodes, dtype=float)
    t0, t1 = t_nodes[0], t_nodes[-1]
    corners = [[0.0] * len(extent) + [t0], extent + [t1]]
    divisions = cells + [len(t_nodes) - 1]
    if len(extent) == 1:
        mesh = dolfinx.mesh.create_rectangle(comm, corners, divisions,
                                             dolfinx.mesh.CellType.quadrilateral)
    elif len(extent) == 2:
        mesh = dolfinx.mesh.create_box(comm, corners, divisions,
                                       dolfinx.mesh.CellType.hexahedron)
    else:
        raise ValueError(f"one or two space dimensions, not {len(extent)}")
    time = len(extent)
    grade_axis(mesh, axis=time, nodes=t_nodes)
    if x_nodes is not None:
        grade_axis(mesh, axis=0, nodes=np.asarray(x_nodes, dtype=float))
    tol_t = 1e-10 * (t1 - t0)
    markers = {INITIAL: lambda x: np.abs(x[time] - t0) < tol_t,
               FINAL: lambda x: np.abs(x[time] - t1) < tol_t}
    for axis, (low, high) in zip(range(len(extent)), _SIDES):
        tol = 1e-10 * extent[axis]
        markers[low] = lambda x, a=axis, tol=tol: np.abs(x[a]) < tol
        markers[high] = lambda x, a=axis, tol=tol: np.abs(x[a] - extent[a]) < tol
    return mesh, tag_boundary_facets(mesh, markers)


def extrude(comm, points, cells, t_nodes, side_markers=None):
    """The prismatic space-time mesh of a spatial mesh and a time axis.

    ``points`` (vertices x spatial dimension) and ``cells`` (intervals or quadrilaterals, in
    DOLFINx's vertex order: an array of 2 or 4 columns) describe the spatial mesh; one rank
    may hold all of it and the others none (empty arrays of that width), as a mesh reader
    gives it. Every time element makes one layer of
    quadrilaterals (from intervals) or hexahedra (from quadrilaterals): the cell's vertices
    at the element's start, then the same vertices at its end, which is DOLFINx's
    tensor-product order. Returns (mesh, facet tags): INITIAL, FINAL, and each tag of
    ``side_markers`` (tag -> function of the coordinates) on the boundary facets it marks.
    """
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import create_mesh

    points, cells = np.asarray(points, dtype=float), np.asarray(cells, dtype=np.int64)
    t_nodes = np.asarray(t_nodes, dtype=float)
    count, dimension = points.shape
    layers = np.arange(len(t_nodes) - 1)[:, None, None] * count
    prisms = np.concatenate([cells[None] + layers, cells[None] + layers + count], axis=2)
    coordinates = np.column_stack([np.tile(points, (len(t_nodes), 1)),
                                   np.repeat(t_nodes, count)])
    cell = {2: "quadrilateral", 4: "hexahedron"}[cells.shape[1]]
    mesh = create_mesh(comm, prisms.reshape(-1, 2 * cells.shape[1]), coordinates, cell)
    t0, t1 = t_nodes[0], t_nodes[-1]
    tol_t = 1e-10 * (t1 - t0)
    markers = {INITIAL: lambda x: np.abs(x[dimension] - t0) < tol_t,
               FINAL: lambda x: np.abs(x[dimension] - t1) < tol_t, **(side_markers or {})}
    return mesh, tag_boundary_facets(mesh, markers)


def spatial_levels(extent, cells, degree, x_nodes=None):
    """The node coordinates of equispaced Q_k along each spatial direction (exact, not
    read back from the mesh, whose coordinates carry round-off); along x on the cells of
    the graded vertices ``x_nodes`` where they are given."""
    lines = [np.linspace(0.0, float(length), int(n) * degree + 1)
             for length, n in zip(extent, cells)]
    if x_nodes is not None:
        x_nodes = np.asarray(x_nodes, dtype=float)
        steps = np.arange(degree) / degree
        inner = x_nodes[:-1, None] + np.diff(x_nodes)[:, None] * steps
        lines[0] = np.append(inner.ravel(), x_nodes[-1])
    return lines


def nearest_level(values, levels, what: str) -> np.ndarray:
    """Index of the nearest of the sorted ``levels`` for each value.

    A value further than a quarter of the smallest spacing from every level is not on the
    grid, and the mesh is not prismatic: an error names ``what``.
    """
    values, levels = np.asarray(values, dtype=float), np.asarray(levels, dtype=float)
    if len(levels) == 1:
        index = np.zeros(len(values), dtype=np.int64)
        tol = 1e-9 * max(abs(levels[0]), 1.0)
    else:
        position = np.clip(np.searchsorted(levels, values), 1, len(levels) - 1)
        left, right = levels[position - 1], levels[position]
        index = np.where(np.abs(values - left) <= np.abs(values - right), position - 1,
                         position)
        tol = 0.25 * np.diff(levels).min()
    if len(values) and np.abs(levels[index] - values).max() > tol:
        raise RuntimeError(f"DOFs off the {what} levels: the mesh is not prismatic in time")
    return index.astype(np.int64)
