"""Facet markers shared by the time axis and the (x, t) mesh, and the helper that sets them."""

import numpy as np

INITIAL, FINAL, LEFT, RIGHT = 1, 2, 3, 4


def tag_boundary_facets(mesh, markers):
    """MeshTags of boundary facets; ``markers`` maps a tag to a function of coordinates."""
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
