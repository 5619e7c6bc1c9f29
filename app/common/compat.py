"""The one place that knows DOLFINx releases apart: 0.5.2 (Debian 12) and 0.9.0 (Debian 13).

Everything else in the project calls these helpers instead of the release-specific API. Each
shim asks for the feature it needs (a module, a function, a keyword), not for a version
number, so a release between or after the two tested ones takes whichever path it has.
"""

import ctypes
import inspect
import logging

import basix
import dolfinx
import dolfinx.fem.petsc  # noqa: F401  (0.9 no longer imports it with dolfinx.fem)
import dolfinx.geometry
import dolfinx.io
import dolfinx.jit
import dolfinx.la
import dolfinx.mesh
import numpy as np
import ufl
from dolfinx import fem
from petsc4py import PETSc


__all__ = ["DOLFINX_VERSION", "HAS_VTX", "amg_package", "cell_dofs", "colliding_cells",
           "condition_on", "component_dirichletbc", "coordinate_domain", "create_mesh",
           "create_petsc_vector", "dirichlet_dofs", "first_colliding_cells", "geometry_nodes",
           "gmsh_vertex_order", "is_dirichletbc", "lagrange_element", "petsc_vec", "quiet_hdf5",
           "quiet_logging", "reference_element", "refine_marked", "write_vtx"]

DOLFINX_VERSION = dolfinx.__version__

try:  # basix 0.7 and newer
    import basix.ufl as _basix_ufl

    _ELEMENT_FUNCTION = hasattr(_basix_ufl, "element")
except ImportError:  # basix 0.5
    import basix.ufl_wrapper as _basix_ufl

    _ELEMENT_FUNCTION = False

_EQUISPACED = basix.LagrangeVariant.equispaced
HAS_VTX = hasattr(dolfinx.io, "VTXWriter")  # ADIOS2 output: DOLFINx 0.7+ (Debian 13)
# 0.5's create_mesh tries the C++ call with the cells array, which fails, and pybind11's
# message prints every argument (20-40 ms a mesh) before it retries with an AdjacencyList:
# where it does that, the AdjacencyList is handed over at once (0.9 takes the array)
_CELLS_AS_ADJACENCY = "AdjacencyList_int64" in inspect.getsource(dolfinx.mesh.create_mesh)


def quiet_logging():
    """Keep DOLFINx, FFCx and the C compiler's INFO lines off the user's terminal."""
    dolfinx.log.set_log_level(dolfinx.log.LogLevel.WARNING)
    for name in ("ffcx", "UFL", "ufl", "dolfinx"):
        logging.getLogger(name).setLevel(logging.WARNING)
    # cffi lowers the root logger's level while it compiles; filter at the handlers instead.
    for handler in logging.getLogger().handlers:
        handler.setLevel(logging.WARNING)
    quiet_hdf5()


def quiet_hdf5():
    """Keep HDF5's own error stack (dozens of lines for a full disk) off the terminal: the
    writer's RuntimeError is reported as one line. Every libhdf5 the process has loaded
    (DOLFINx's, h5py's) is told; a library that is not found is left as it is."""
    try:
        with open("/proc/self/maps") as maps:  # Linux; elsewhere nothing is silenced
            libraries = {line.split()[-1] for line in maps if "/libhdf5" in line
                         and ".so" in line and "_hl" not in line}
    except OSError:
        return
    for library in sorted(libraries):
        try:
            set_auto = ctypes.CDLL(library).H5Eset_auto2
        except (OSError, AttributeError):
            continue
        set_auto.argtypes = [ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p]
        set_auto(0, None, None)  # H5E_DEFAULT: no automatic printing


def lagrange_element(cell, degree, shape=(), discontinuous=False):
    """Continuous Lagrange element with equispaced nodes (the paper's nodes, Fig. 1).

    ``cell`` is "interval", "quadrilateral" or "hexahedron"; ``shape`` is () for a scalar,
    (n,) for an n-vector. Equispaced nodes make nodal values the values at the paper's time
    points; the default variant of basix is GLL-warped for degree 3. ``discontinuous``
    gives the broken space of the same element (its matrices are the element matrices).
    """
    if _ELEMENT_FUNCTION:
        return _basix_ufl.element("Lagrange", cell, degree, lagrange_variant=_EQUISPACED,
                                  shape=tuple(shape) or None, discontinuous=discontinuous)
    element = _basix_ufl.create_element("Lagrange", cell, degree, _EQUISPACED,
                                        discontinuous=discontinuous)
    return _basix_ufl.VectorElement(element, size=shape[0]) if shape else element


def create_mesh(comm, cells, points, cell):
    """A DOLFINx mesh of straight cells ("quadrilateral", "hexahedron", ...) from vertex
    coordinates and cells in DOLFINx's vertex order; one rank may hold them all."""
    cells = np.asarray(cells, dtype=np.int64)
    if _CELLS_AS_ADJACENCY:
        cells = dolfinx.cpp.graph.AdjacencyList_int64(cells)
    return dolfinx.mesh.create_mesh(comm, cells, np.asarray(points, dtype=float),
                                    coordinate_domain(cell, points.shape[1]))


def coordinate_domain(cell, gdim):
    """The UFL domain of straight ``cell``s ("interval", "quadrilateral", ...) in ``gdim``
    dimensions: a mesh for UFL alone (symbolic forms), or for :func:`create_mesh`."""
    if _ELEMENT_FUNCTION:
        return ufl.Mesh(_basix_ufl.element("Lagrange", cell, 1, shape=(gdim,)))
    return ufl.Mesh(ufl.VectorElement("Lagrange", ufl.Cell(cell), 1))


def gmsh_vertex_order(cell: str, vertices: int):
    """gmshio's permutation of a first-order Gmsh cell's vertices ("triangle",
    "quadrilateral", "tetrahedron", "hexahedron") into DOLFINx's order
    (``dolfinx.io.gmshio`` up to 0.9, ``dolfinx.io.gmsh`` from 0.10)."""
    try:  # release: dolfinx.io.gmshio up to 0.9, dolfinx.io.gmsh from 0.10
        from dolfinx.io import gmshio
    except ImportError:  # release: 0.10 and newer
        from dolfinx.io import gmsh as gmshio
    return np.asarray(gmshio.cell_perm_array(getattr(dolfinx.mesh.CellType, cell), vertices))


def reference_element(cell, degree):
    """The scalar basix element behind :func:`lagrange_element`, for tabulating samples."""
    celltype = getattr(basix.CellType, cell)
    return basix.create_element(basix.ElementFamily.P, celltype, degree, _EQUISPACED)


def component_dirichletbc(V, component, fdim, facets):
    """A DirichletBC on one component of a blocked space V at the given facets, and the
    Function that holds its values (on the component's collapsed space: a roller's data).

    The DOFs are located on the sub-space and its collapsed copy together, as both
    releases want them for a Function-valued condition on a sub-space.
    """
    sub = V.sub(component)
    collapsed = sub.collapse()
    if isinstance(collapsed, tuple):  # (space, map to the parent): 0.5 and newer
        collapsed = collapsed[0]
    dofs = fem.locate_dofs_topological((sub, collapsed), fdim, facets)
    values = fem.Function(collapsed)
    return fem.dirichletbc(values, dofs, sub), values


def is_dirichletbc(item):
    """Whether ``item`` is a DOLFINx DirichletBC (``fem.DirichletBC`` from 0.6, the classes
    made by ``fem.dirichletbc`` on ``fem.bcs.DirichletBCMetaClass`` in 0.5)."""
    kind = getattr(fem, "DirichletBC", None) or fem.bcs.DirichletBCMetaClass
    return isinstance(item, kind)


def condition_on(V, bc) -> bool:
    """Whether the DirichletBC ``bc`` is a condition on V or on a subspace of V (its space
    is a C++ object in 0.5 and 0.9 alike, V a Python wrapper of one)."""
    def cpp(space):
        return getattr(space, "_cpp_object", space)
    return bool(cpp(V).contains(cpp(bc.function_space)))


def dirichlet_dofs(bc):
    """The local indices of a DirichletBC's DOFs owned by this rank, unrolled (a blocked
    space's DOF i of component c is i bs + c), as the PETSc vectors and matrices count."""
    found = bc.dof_indices() if hasattr(bc, "dof_indices") else \
        bc._cpp_object.dof_indices()
    indices, owned = found
    return indices[:owned]


def _collisions(mesh, points):
    """The AdjacencyList of this rank's cells (local indices, ghosts included) that contain
    each point (rows of 3 coordinates): BoundingBoxTree and compute_collisions (0.5) or
    bb_tree and compute_collisions_points (0.7 and newer)."""
    geometry = dolfinx.geometry
    points = np.ascontiguousarray(points, dtype=np.float64)
    dim = mesh.topology.dim
    if hasattr(geometry, "bb_tree"):
        tree = geometry.bb_tree(mesh, dim)
        candidates = geometry.compute_collisions_points(tree, points)
    else:
        tree = geometry.BoundingBoxTree(mesh, dim)
        candidates = geometry.compute_collisions(tree, points)
    return geometry.compute_colliding_cells(mesh, candidates, points)


def colliding_cells(mesh, points):
    """For each point (rows of 3 coordinates), this rank's cells (local indices, ghosts
    included) that contain it."""
    found = _collisions(mesh, points)
    return [np.asarray(found.links(i), dtype=np.int32) for i in range(len(points))]


def first_colliding_cells(mesh, points) -> np.ndarray:
    """For each point (rows of 3 coordinates), the first of this rank's owned cells that
    contains it (-1: none)."""
    found = _collisions(mesh, points)
    offsets, cells = np.asarray(found.offsets), np.asarray(found.array, dtype=np.int32)
    owned = mesh.topology.index_map(mesh.topology.dim).size_local
    first = np.full(len(offsets) - 1, -1, dtype=np.int32)
    keep = cells < owned  # a ghost cell is another rank's to evaluate in
    rows = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))[keep]
    hit, at = np.unique(rows, return_index=True)
    first[hit] = cells[keep][at]
    return first


def refine_marked(mesh, edges):
    """The mesh refined at the given edges (local indices), redistributed over its
    communicator: refine(mesh, edges, redistribute) (0.5) or refine(mesh, edges) and its
    (mesh, parent cells, parent facets) (0.9)."""
    edges = np.asarray(edges, dtype=np.int32)
    if "redistribute" in inspect.signature(dolfinx.mesh.refine).parameters:
        return dolfinx.mesh.refine(mesh, edges, redistribute=True)
    return dolfinx.mesh.refine(mesh, edges)[0]


def petsc_vec(function):
    """The PETSc vector that shares memory with a DOLFINx Function."""
    if hasattr(function.x, "petsc_vec"):  # 0.8 and newer
        return function.x.petsc_vec
    return function.vector


def create_petsc_vector(V):
    """A ghosted PETSc vector laid out like the DOFs of V."""
    index_map, block_size = V.dofmap.index_map, V.dofmap.index_map_bs
    if hasattr(dolfinx.la, "create_petsc_vector"):  # up to 0.9
        return dolfinx.la.create_petsc_vector(index_map, block_size)
    from dolfinx.la import petsc as la_petsc  # release: 0.10 and newer

    return la_petsc.create_vector(index_map, block_size)


def cell_dofs(V):
    """Dofmap as an array of shape (cells on this rank, dofs per cell), block indices."""
    return _as_table(V.dofmap.list)


def geometry_nodes(mesh):
    """Geometry dofmap as an array of shape (cells on this rank, nodes per cell)."""
    return _as_table(mesh.geometry.dofmap)


def _as_table(adjacency):
    """A 2D array from a dofmap: an array already (0.7+), or an AdjacencyList with equal
    row lengths (0.5; also when empty)."""
    if not hasattr(adjacency, "offsets"):
        return adjacency
    offsets = adjacency.offsets
    width = int(offsets[1] - offsets[0]) if len(offsets) > 1 else 1
    return adjacency.array.reshape(len(offsets) - 1, width)


def write_vtx(path, function):
    """The function at its own degree (Q_k nodes and all) as an ADIOS2 .bp folder."""
    with dolfinx.io.VTXWriter(function.function_space.mesh.comm, str(path), [function],
                              engine="BP4") as writer:
        writer.write(0.0)


def amg_package() -> str:
    """hypre's BoomerAMG where this PETSc build has it (Debian 12's and 13's do), else
    PETSc's own GAMG: asked of the build, as every shim here asks for its feature."""
    return "hypre" if hasattr(PETSc.PC.Type, "HYPRE") else "gamg"
