"""Facet markers shared by the time axis and the space-time meshes, and the helper that sets them.

INITIAL and FINAL are the facets t = t0 and t = T. The spatial sides of a space-time mesh
are named as the command line names them: x = 0 (left), x = L (right), and in two space
dimensions y = 0 (bottom), y = H (top).
"""

import numpy as np

INITIAL, FINAL, LEFT, RIGHT, BOTTOM, TOP = 1, 2, 3, 4, 5, 6
SIDES = {"left": LEFT, "right": RIGHT, "bottom": BOTTOM, "top": TOP}


def tag_boundary_facets(mesh, markers):
    """MeshTags of boundary facets; ``markers`` maps a tag to a function of coordinates."""
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.mesh

    fdim = mesh.topology.dim - 1
    mesh.topology.create_connectivity(fdim, mesh.topology.dim)
    indices, values = [], []
    for tag, marker in markers.items():
        facets = dolfinx.mesh.locate_entities_boundary(mesh, fdim, marker)
        indices.append(facets)
        values.append(np.full(len(facets), tag, dtype=np.int32))
    indices, values = np.concatenate(indices).astype(np.int32), np.concatenate(values)
    order = np.argsort(indices, kind="stable")
    return dolfinx.mesh.meshtags(mesh, fdim, indices[order], values[order])
