"""Spatial meshes from Gmsh ``.msh`` files: first-order triangles, quadrilaterals, tetrahedra
or hexahedra, the names of their boundary parts, and the space-time mesh that quadrilaterals
extrude into along t.

The file is read with the gmsh Python module on one rank (:func:`read_on_root`), as
DOLFINx's gmshio does; the names of the boundary parts come from the physical groups of
the facets' dimension through the gmsh API (DOLFINx before 0.10 returns integer tags only). The
spatial mesh is small next to its space-time mesh, so it is broadcast whole: every rank
checks the same data and refuses the same input. The space-time mesh is made from rank
0's copy and distributed by DOLFINx (:func:`extrude_file_mesh`).

Cells stay in Gmsh's vertex order (counter-clockwise quadrilaterals) here; gmshio's
permutation of each cell type (:func:`app.common.compat.gmsh_vertex_order`) puts them in DOLFINx's
order when a DOLFINx mesh is made (:attr:`SpatialMesh.dolfinx_cells`).
"""

import inspect
import os
from dataclasses import dataclass, field

import basix
import numpy as np

from app.common.errors import LARGEST, SMALLEST, InputError
from meshes.spacetime import extrude, time_coordinate
from meshes.tags import FINAL

__all__ = ["SpatialMesh", "extrude_file_mesh", "point_keys", "read_msh", "read_on_root"]

# Gmsh's element types of the first-order cells read: name, vertices, dimension
CELL_TYPES = {2: ("triangle", 3, 2), 3: ("quadrilateral", 4, 2), 4: ("tetrahedron", 4, 3),
              5: ("hexahedron", 8, 3)}
# each cell's facets as local vertices (Gmsh's order)
FACETS = {"triangle": [[0, 1], [1, 2], [2, 0]],
          "quadrilateral": [[0, 1], [1, 2], [2, 3], [3, 0]],
          "tetrahedron": [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]],
          "hexahedron": [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5],
                         [2, 3, 7, 6], [3, 0, 4, 7]]}
FACET_CELLS = {(2, 2): "interval", (3, 3): "triangle", (3, 4): "quadrilateral"}
ROUND = 1e-9       # points closer than this fraction of the mesh's extent are one point


def point_keys(points, extent: float) -> np.ndarray:
    """Integer keys of points: equal for points that differ by round-off only."""
    return np.round(np.asarray(points, dtype=float) / max(ROUND * extent, 1e-300)) \
        .astype(np.int64)


@dataclass
class SpatialMesh:
    """A mesh of first-order cells of one type with named boundary parts.

    ``points`` (vertices x dimension), ``cells`` (cells x vertices, Gmsh's vertex order:
    quadrilaterals counter-clockwise), ``boundaries`` (name -> facets x vertices of its
    physical group), ``cell`` the cell type's name.
    """

    path: str
    points: np.ndarray
    cells: np.ndarray
    boundaries: dict
    cell: str = "quadrilateral"
    _refined: dict = field(default_factory=dict, repr=False)

    @property
    def extent(self) -> float:
        return float(np.ptp(self.points, axis=0).max())

    @property
    def dolfinx_cells(self) -> np.ndarray:
        """The cells in DOLFINx's vertex order."""
        # deferred: loads DOLFINx, UFL, MPI
        from app.common.compat import gmsh_vertex_order

        return self.cells[:, gmsh_vertex_order(self.cell, self.cells.shape[1])]

    def space(self, degree: int) -> str:
        """"P2" on simplices, "Q2" on quadrilaterals and hexahedra."""
        return f"{'P' if self.cell in ('triangle', 'tetrahedron') else 'Q'}{degree}"

    def boundary_edges(self) -> set:
        """The facets (sorted vertex tuples; edges in 2D) that belong to one cell only."""
        local = np.array(FACETS[self.cell])
        facets = np.sort(self.cells[:, local].reshape(-1, local.shape[1]), axis=1)
        unique, count = np.unique(facets, axis=0, return_counts=True)
        return set(map(tuple, unique[count == 1].tolist()))

    def mapped(self, cells, cell: str, reference) -> np.ndarray:
        """Reference points of a cell type mapped by the first-order geometry of ``cells``
        (DOLFINx's vertex order): shape (cells, points, dimension)."""
        geometry = basix.create_element(basix.ElementFamily.P, getattr(basix.CellType, cell),
                                        1)
        phi = geometry.tabulate(0, np.asarray(reference, dtype=float))[0, :, :, 0]
        return np.einsum("pv,cvd->cpd", phi, self.points[cells])

    def lagrange_nodes(self, degree: int) -> np.ndarray:
        """The P_k (Q_k) nodes of the file's cells, each once (points x dimension)."""
        # deferred: loads DOLFINx, UFL, MPI
        from app.common.compat import reference_element

        nodes = self.mapped(self.dolfinx_cells, self.cell,
                            reference_element(self.cell, degree).points)
        nodes = nodes.reshape(-1, self.points.shape[1])
        return nodes[np.unique(point_keys(nodes, self.extent), axis=0, return_index=True)[1]]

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
        """The P_k (Q_k) nodes on the facets of a named boundary part (points x dimension)."""
        # deferred: loads DOLFINx, UFL, MPI
        from app.common.compat import gmsh_vertex_order, reference_element

        facets = self.boundaries[name]
        cell = FACET_CELLS[(self.points.shape[1], facets.shape[1])]
        order = gmsh_vertex_order(cell, facets.shape[1]) if cell == "quadrilateral" else \
            slice(None)
        return self.mapped(facets[:, order], cell, reference_element(cell, degree).points) \
            .reshape(-1, self.points.shape[1])


def read_msh(path: str) -> SpatialMesh:
    """Read a mesh of first-order cells of one type (triangles, quadrilaterals, tetrahedra or
    hexahedra) from a Gmsh file (on this rank alone).

    A file that gmsh cannot read, a 2D mesh that is not planar, and cells of other types or
    of several types are refused (InputError naming --mesh).
    """
    # deferred: loads Gmsh
    import gmsh

    if not os.path.isfile(path):
        raise InputError("mesh", f"no file {path!r}")
    if not os.access(path, os.R_OK):
        raise InputError("mesh", f"{path!r} is not readable")
    # gmsh 4.13 (Debian 13) sets SIGINT to its default action unless asked not to: the
    # caller's own Ctrl-C handling (a Python session's, a program's: app/common/interrupts.py) stays
    keep = {"interruptible": False} if "interruptible" in \
        inspect.signature(gmsh.initialize).parameters else {}
    gmsh.initialize(readConfigFiles=False, **keep)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        try:
            gmsh.open(path)
        except Exception as err:
            raise InputError("mesh", f"gmsh cannot read {path!r}: {err}") from None
        return _from_model(gmsh.model, path)
    finally:
        gmsh.finalize()


def _cells_of(model, path):
    """(cell type name, dimension, Gmsh node tags (cells x vertices)) of the model's cells
    of the highest dimension, refused unless they are first-order and of one type."""
    dimension = 3 if len(model.mesh.getElements(3)[0]) else 2
    types, _, nodes = model.mesh.getElements(dimension)
    if len(types) == 0:
        raise InputError("mesh", f"{path!r} has no 2D or 3D cells: {_missing_group(model, 2)}")
    names = [model.mesh.getElementProperties(t)[0] for t in types]
    if len(types) > 1 or types[0] not in CELL_TYPES:
        raise InputError("mesh", f"{path!r} has {', '.join(names)} cells: give first-order "
                                 "cells of one type (triangles, quadrilaterals, tetrahedra or "
                                 "hexahedra; in gmsh Mesh.ElementOrder = 1)")
    cell, vertices, _ = CELL_TYPES[types[0]]
    return cell, dimension, np.asarray(nodes[0], dtype=np.int64).reshape(-1, vertices)


def _missing_group(model, dimension) -> str:
    """How to give a file the cells of ``dimension`` it lacks, for its message: with
    physical groups gmsh writes only their elements, so a file whose groups are all of a
    lower dimension (the boundary's, for --boundary) holds no cells of the domain."""
    kind = {2: "surface", 3: "volume"}[dimension]
    if model.getPhysicalGroups() and not model.getPhysicalGroups(dimension):
        return (f"its physical groups are all of lower dimension, and gmsh writes only "
                f"their elements; add a physical {kind} holding the domain (.geo: "
                f'Physical {kind.title()}("domain") = {{...}}; Python: '
                f"gmsh.model.addPhysicalGroup({dimension}, tags)) or write every element "
                f"(Mesh.SaveAll = 1)")
    return f"mesh the domain's {kind}s (gmsh -{dimension}) and write them"


def _from_model(model, path) -> SpatialMesh:
    """The SpatialMesh of the current gmsh model (checked: one first-order cell type, a 2D
    mesh planar)."""
    tags, coordinates, _ = model.mesh.getNodes()
    if len(tags) == 0:
        raise InputError("mesh", f"{path!r} holds no mesh (a .msh file from gmsh -2)")
    coordinates = coordinates.reshape(-1, 3)
    cell, dimension, nodes = _cells_of(model, path)
    z = coordinates[:, 2]
    if dimension == 2 and np.ptp(z) > ROUND * max(np.ptp(coordinates[:, :2], axis=0).max(),
                                                  1e-300):
        raise InputError("mesh", f"{path!r} is a surface whose z varies from {z.min():g} "
                                 f"to {z.max():g}, not a mesh of the (x, y) plane; for the 3D "
                                 f"domain it bounds, {_missing_group(model, 3)}")
    lookup = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    lookup[tags] = np.arange(len(tags))
    # keep the vertices of cells only, numbered in order
    used, cells = np.unique(lookup[nodes], return_inverse=True)
    renumber = np.full(len(tags), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    points = coordinates[used, :dimension].copy()
    cells = cells.reshape(nodes.shape)
    if cell == "quadrilateral":
        a, b = points[cells[:, 1]] - points[cells[:, 0]], \
            points[cells[:, 3]] - points[cells[:, 0]]
        area = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        cells[area < 0] = cells[area < 0][:, ::-1]  # counter-clockwise
    shortest = min(np.linalg.norm(points[cells[:, a]] - points[cells[:, b]], axis=-1).min()
                   for a in range(cells.shape[1]) for b in range(a))  # edges or diagonals
    if shortest < SMALLEST or np.abs(points).max() > LARGEST:  # app/common/errors.py says why
        raise InputError("mesh", f"{path!r} has cell edges from {shortest:.3g} and "
                                 f"coordinates up to {np.abs(points).max():.3g}: edges below "
                                 f"{SMALLEST:g} or coordinates beyond {LARGEST:g} leave the "
                                 "double range in 1/h^2; use other units")
    return SpatialMesh(str(path), points, cells, _named_facets(model, dimension - 1, lookup,
                                                              renumber), cell)


def _named_facets(model, dimension, lookup, renumber) -> dict:
    """name -> the facets (x vertices, renumbered) of each named physical group of the
    facets' dimension; unnamed groups are free."""
    boundaries = {}
    for dim, group in model.getPhysicalGroups(dimension):
        name = model.getPhysicalName(dim, group)
        if not name:
            continue
        boundaries.setdefault(name, [np.zeros((0, dimension + 1), dtype=np.int64)])
        for entity in model.getEntitiesForPhysicalGroup(dim, group):
            types, _, nodes = model.mesh.getElements(dim, entity)
            for kind, tags in zip(types, nodes):
                width = model.mesh.getElementProperties(kind)[3]
                facets = renumber[lookup[np.asarray(tags, dtype=np.int64)]]
                boundaries.setdefault(name, []).append(facets.reshape(-1, width))
    return {name: np.concatenate([p for p in parts if len(p)] or parts[:1])
            for name, parts in boundaries.items()}


def read_on_root(path: str, comm, root: int = 0) -> SpatialMesh:
    """:func:`read_msh` on rank ``root``, its mesh (or its refusal) on every rank."""
    outcome = None
    if comm.rank == root:
        try:
            spatial = read_msh(path)
            outcome = (spatial.points, spatial.cells, spatial.boundaries, spatial.cell)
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
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.mesh

    from app.common.compat import gmsh_vertex_order

    points, cells = spatial.refined(degree) if degree > 1 else (spatial.points,
                                                                 spatial.cells)
    if comm.rank != 0:
        points, cells = points[:0], cells[:0]
    mesh, tags = extrude(comm, points, cells[:, gmsh_vertex_order("quadrilateral", 4)], t_nodes)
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
