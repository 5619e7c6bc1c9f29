"""The time axis as a DOLFINx interval mesh with tagged initial and final points."""

import numpy as np

from meshes.tags import FINAL, INITIAL, tag_boundary_facets


def create_time_mesh(comm, nodes):
    """Interval mesh with vertices at ``nodes`` (from :func:`meshes.grading.time_nodes`).

    A uniform interval mesh is built and its vertices moved onto the graded positions, so
    DOLFINx partitions it as usual. Returns (mesh, facet tags with INITIAL and FINAL).
    """
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.mesh

    nodes = np.asarray(nodes, dtype=float)
    mesh = dolfinx.mesh.create_interval(comm, len(nodes) - 1, [nodes[0], nodes[-1]])
    grade_axis(mesh, axis=0, nodes=nodes)
    t0, t1 = nodes[0], nodes[-1]
    tol = 1e-10 * (t1 - t0)
    tags = tag_boundary_facets(mesh, {INITIAL: lambda x: np.abs(x[0] - t0) < tol,
                                      FINAL: lambda x: np.abs(x[0] - t1) < tol})
    return mesh, tags


def grade_axis(mesh, axis, nodes):
    """Move the vertices of a mesh built uniform along ``axis`` onto the graded ``nodes``.

    The map is piecewise linear from the uniform positions to the nodes, so every uniform
    vertex lands exactly on its node and the cells stay straight (prismatic in (x, t)).
    """
    uniform = np.linspace(nodes[0], nodes[-1], len(nodes))
    x = mesh.geometry.x
    x[:, axis] = np.interp(x[:, axis], uniform, nodes)
