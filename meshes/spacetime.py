"""The (x, t) space-time mesh: [0, L] x [t0, T] in quadrilaterals, prismatic along t.

x is coordinate 0 and t coordinate 1. The spacing is uniform in x; the time axis is graded
exactly like the ODE time axis (:func:`meshes.grading.time_nodes`), so every row of cells
is one time element and the mesh is a tensor product of a 1D space mesh and a time axis.
"""

import numpy as np

from meshes.tags import FINAL, INITIAL, LEFT, RIGHT, tag_boundary_facets
from meshes.time_mesh import grade_axis


def create_spacetime_mesh(comm, length, nx, t_nodes):
    """Quadrilateral mesh of [0, length] x [t_nodes[0], t_nodes[-1]], nx cells across.

    Returns (mesh, facet tags): INITIAL at t = t0, FINAL at t = T, LEFT at x = 0, RIGHT
    at x = length. DOLFINx partitions it over the ranks of ``comm``.
    """
    import dolfinx.mesh

    t_nodes = np.asarray(t_nodes, dtype=float)
    t0, t1 = t_nodes[0], t_nodes[-1]
    mesh = dolfinx.mesh.create_rectangle(comm, [[0.0, t0], [length, t1]],
                                         [nx, len(t_nodes) - 1],
                                         dolfinx.mesh.CellType.quadrilateral)
    grade_axis(mesh, axis=1, nodes=t_nodes)
    tol_t, tol_x = 1e-10 * (t1 - t0), 1e-10 * length
    tags = tag_boundary_facets(mesh, {
        INITIAL: lambda x: np.abs(x[1] - t0) < tol_t,
        FINAL: lambda x: np.abs(x[1] - t1) < tol_t,
        LEFT: lambda x: np.abs(x[0]) < tol_x,
        RIGHT: lambda x: np.abs(x[0] - length) < tol_x,
    })
    return mesh, tags


def refined_levels(nodes, degree):
    """The positions of the equispaced Lagrange nodes of ``degree`` on a 1D grid of ``nodes``."""
    nodes = np.asarray(nodes, dtype=float)
    steps = np.linspace(0.0, 1.0, degree + 1)[:-1]
    inner = (nodes[:-1, None] * (1.0 - steps) + nodes[1:, None] * steps).ravel()
    return np.append(inner, nodes[-1])
