"""Spatial meshes from Gmsh ``.msh`` files: quadrilaterals of a general 2D domain, the names
of their boundary parts, and the space-time mesh they extrude into along t.

The file is read with the gmsh Python module on one rank (:func:`read_on_root`), as
DOLFINx's gmshio does; the names of the boundary parts come from the physical groups of
dimension 1 through the gmsh API (DOLFINx before 0.10 returns integer tags only). The
spatial mesh is small next to its space-time mesh, so it is broadcast whole: every rank
checks the same data and refuses the same input. The space-time mesh is made from rank
0's copy and distributed by DOLFINx (:func:`extrude_file_mesh`).

Cells stay in Gmsh's vertex order (counter-clockwise) here; gmshio's permutation puts them
in DOLFINx's order when a DOLFINx mesh is made.
"""

import os
from dataclasses import dataclass, field

import numpy as np

from app.errors import LARGEST, SMALLEST, InputError
from meshes.tags import FINAL

__all__ = ["SpatialMesh", "extrude_file_mesh", "point_keys", "read_msh", "read_on_root"]

QUADRILATERAL = 3  # Gmsh's element type of a 4-node quadrilateral
ROUND = 1e-9       # points closer than this fraction of the mesh's extent are one point


def point_keys(points, extent: float) -> np.ndarray:
    """Integer keys of points: equal for points that differ by round-off only."""
    return np.round(np.asarray(points, dtype=float) / max(ROUND * extent, 1e-300)) \
        .astype(np.int64)


@dataclass
class SpatialMesh:
    """A quadrilateral mesh of the plane with named boundary parts.

    ``points`` (vertices x 2), ``cells`` (quadrilaterals x 4, counter-clockwise vertex
    indices), ``boundaries`` (name -> edges x 2 vertex indices of its physical group).
    """

    path: str
    points: np.ndarray
    cells: np.ndarray
    boundaries: dict
    _refined: dict = field(default_factory=dict, repr=False)

    @property
    def extent(self) -> float:
        return float(np.ptp(self.points, axis=0).max())

    def boundary_edges(self) -> set:
        """The edges (sorted vertex pairs) that belong to one cell only."""
        edges = np.sort(self.cells[:, [[0, 1], [1, 2], [2, 3], [3, 0]]].reshape(-1, 2), axis=1)
        unique, count = np.unique(edges, axis=0, return_counts=True)
        return set(map(tuple, unique[count == 1].tolist()))

    def cell_nodes(self, degree: int, points_1d=None) -> np.ndarray:
        """Points of every cell (cells x (n + 1)^2 x 2) at the tensor grid of ``points_1d``
        in [0, 1] (default: the equispaced Q_k nodes), by the cell's bilinear map."""
        s = np.linspace(0.0, 1.0, degree + 1) if points_1d is None else np.asarray(points_1d)
        xi, eta = (a.ravel() for a in np.meshgrid(s, s, indexing="xy"))
        weights = np.stack([(1 - xi) * (1 - eta), xi * (1 - eta), xi * eta, (1 - xi) * eta])
        return np.einsum("vp,cvd->cpd", weights, self.points[self.cells])

    def refined(self, degree: int) -> tuple[np.ndarray, np.ndarray]:
        """(points, cells) of the Q1 mesh with a vertex at every Q_k node (each cell cut in
        k x k), counter-clockwise: its points are the spatial positions of Q_k."""
        if degree not in self._refined:
            nodes = self.cell_nodes(degree).reshape(-1, 2)
            _, first, index = np.unique(point_keys(nodes, self.extent), axis=0,
                                        return_index=True, return_inverse=True)
            index = index.reshape(len(self.cells), degree + 1, degree + 1)  # cell, eta, xi
            i, j = np.meshgrid(np.arange(degree), np.arange(degree), indexing="xy")
            corners = [(j, i), (j, i + 1), (j + 1, i + 1), (j + 1, i)]
            cells = np.stack([index[:, a, b].reshape(len(self.cells), -1)
                              for a, b in corners], axis=-1).reshape(-1, 4)
            self._refined[degree] = (nodes[first], cells)
        return self._refined[degree]

    def side_nodes(self, name: str, degree: int) -> np.ndarray:
        """The Q_k nodes on the edges of a named boundary part (points x 2)."""
        edges = self.boundaries[name]
        s = np.linspace(0.0, 1.0, degree + 1)
        ends = self.points[edges]
        return (ends[:, :1] * (1 - s)[None, :, None] + ends[:, 1:] * s[None, :, None]) \
            .reshape(-1, 2)


def read_msh(path: str) -> SpatialMesh:
    """Read a 2D mesh of first-order quadrilaterals from a Gmsh file (on this rank alone).

    A file that gmsh cannot read, a mesh that is not planar, and cells that are not
    first-order quadrilaterals are refused (InputError naming --mesh).
    """
    import gmsh

    if not os.path.isfile(path):
        raise InputError("mesh", f"no file {path!r}")
    if not os.access(path, os.R_OK):
        raise InputError("mesh", f"{path!r} is not readable")
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        try:
            gmsh.open(path)
        except Exception as err:
            raise InputError("mesh", f"gmsh cannot read {path!r}: {err}") from None
        return _from_model(gmsh.model, path)
    finally:
        gmsh.finalize()


def _from_model(model, path) -> SpatialMesh:
    """The SpatialMesh of the current gmsh model (checked: planar, first-order quads)."""
    tags, coordinates, _ = model.mesh.getNodes()
    if len(tags) == 0:
        raise InputError("mesh", f"{path!r} holds no mesh (a .msh file from gmsh -2)")
    coordinates = coordinates.reshape(-1, 3)
    if len(model.mesh.getElements(3)[0]):
        raise InputError("mesh", f"{path!r} is a 3D mesh: give a 2D mesh of the spatial "
                                 "domain (it is extruded in t)")
    types, _, nodes = model.mesh.getElements(2)
    if len(types) == 0:
        raise InputError("mesh", f"{path!r} has no 2D cells: give a 2D mesh of the spatial "
                                 "domain")
    others = [model.mesh.getElementProperties(t)[0] for t in types if t != QUADRILATERAL]
    if others:
        raise InputError("mesh", f"{path!r} has {', '.join(others)} cells: the space-time "
                                 "mesh needs first-order quadrilaterals (in gmsh: "
                                 "Mesh.RecombineAll = 1, Mesh.ElementOrder = 1)")
    z = coordinates[:, 2]
    if np.ptp(z) > ROUND * max(np.ptp(coordinates[:, :2], axis=0).max(), 1e-300):
        raise InputError("mesh", f"{path!r} is not planar (its z varies): give a mesh of "
                                 "the (x, y) plane")
    lookup = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    lookup[tags] = np.arange(len(tags))
    cells = lookup[np.asarray(nodes[0], dtype=np.int64).reshape(-1, 4)]
    # keep the vertices of cells only, numbered in order
    used, cells = np.unique(cells, return_inverse=True)
    renumber = np.full(len(tags), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    points = coordinates[used, :2].copy()
    cells = cells.reshape(-1, 4)
    a, b = points[cells[:, 1]] - points[cells[:, 0]], points[cells[:, 3]] - points[cells[:, 0]]
    area = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    cells[area < 0] = cells[area < 0][:, ::-1]  # counter-clockwise
    edges = np.linalg.norm(points[cells] - points[np.roll(cells, -1, axis=1)], axis=-1)
    if edges.min() < SMALLEST or np.abs(points).max() > LARGEST:  # app/errors.py says why
        raise InputError("mesh", f"{path!r} has cell edges from {edges.min():.3g} and "
                                 f"coordinates up to {np.abs(points).max():.3g}: edges below "
                                 f"{SMALLEST:g} or coordinates beyond {LARGEST:g} leave the "
                                 "double range in 1/h^2; use other units")
    boundaries = {}
    for dim, group in model.getPhysicalGroups(1):
        name = model.getPhysicalName(dim, group)
        if not name:
            continue  # an unnamed part is free
        edges = [np.asarray(model.mesh.getElements(1, entity)[2][0], dtype=np.int64)
                 for entity in model.getEntitiesForPhysicalGroup(dim, group)]
        edges = renumber[lookup[np.concatenate(edges or [np.zeros(0, np.int64)])]]
        boundaries.setdefault(name, []).append(edges.reshape(-1, 2))
    boundaries = {name: np.concatenate(parts) for name, parts in boundaries.items()}
    return SpatialMesh(str(path), points, cells, boundaries)


def read_on_root(path: str, comm, root: int = 0) -> SpatialMesh:
    """:func:`read_msh` on rank ``root``, its mesh (or its refusal) on every rank."""
    outcome = None
    if comm.rank == root:
        try:
            spatial = read_msh(path)
            outcome = (spatial.points, spatial.cells, spatial.boundaries)
        except InputError as err:
            outcome = err.message
    outcome = comm.bcast(outcome, root=root)
    if isinstance(outcome, str):
        raise InputError("mesh", outcome)
    return SpatialMesh(str(path), *outcome)


def extrude_file_mesh(comm, spatial: SpatialMesh, t_nodes, names, degree: int = 1):
    """The prismatic space-time mesh of a file's mesh and a time axis.

    ``names`` lists the boundary parts to tag; returns (mesh, facet tags, name -> tag):
    INITIAL, FINAL, and each part's lateral facets. With ``degree`` > 1 the spatial mesh is
    first refined to Q1 through every Q_k node (the output meshes). Only rank 0's copy of
    the spatial mesh goes in; DOLFINx distributes the cells.
    """
    import dolfinx.mesh

    from app.compat import gmsh_quadrilateral_order
    from meshes.spacetime import extrude, time_coordinate

    points, cells = spatial.refined(degree) if degree > 1 else (spatial.points,
                                                                 spatial.cells)
    if comm.rank != 0:
        points, cells = points[:0], cells[:0]
    mesh, tags = extrude(comm, points, cells[:, gmsh_quadrilateral_order()], t_nodes)
    if not names:
        return mesh, tags, {}
    side_tags = {name: FINAL + 1 + i for i, name in enumerate(names)}
    # a lateral facet is named by its midpoint: that of its spatial edge
    keys = {}
    for name in names:
        middle = spatial.points[spatial.boundaries[name]].mean(axis=1)
        keys.update({tuple(k): side_tags[name]
                     for k in point_keys(middle, spatial.extent).tolist()})
    fdim, time = mesh.topology.dim - 1, time_coordinate(mesh)
    facets = dolfinx.mesh.locate_entities_boundary(
        mesh, fdim, lambda x: np.full(x.shape[1], True))
    middle = dolfinx.mesh.compute_midpoints(mesh, fdim, facets)[:, :time]
    found = np.array([keys.get(tuple(k), 0) for k in
                      point_keys(middle, spatial.extent).tolist()], dtype=np.int32)
    lateral = ~np.isin(facets, tags.indices)
    indices = np.concatenate([tags.indices, facets[lateral & (found > 0)]])
    values = np.concatenate([tags.values, found[lateral & (found > 0)]])
    order = np.argsort(indices)
    return mesh, dolfinx.mesh.meshtags(mesh, fdim, indices[order].astype(np.int32),
                                       values[order].astype(np.int32)), side_tags
