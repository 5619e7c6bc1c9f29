"""The spatial domain of a wave run given by a mesh file (--mesh), and boundary data by name.

The file is read once per process and file version (on rank 0, broadcast:
:func:`meshes.mesh_file.read_on_root`); everything before the solve asks it from here:
the checks of the options (:func:`check_mesh_options`), the points where the guards check
the data, the positions the size guard counts, and w_max of the spatial operator
(:func:`frequency_bound`). ``--boundary NAME=...`` gives boundary data per name, on a
file's physical groups and on the rectangle's sides alike (:func:`boundary_data`).
"""

import os

import basix
import numpy as np

from app.common.errors import InputError
from meshes.mesh_file import point_keys, read_on_root

__all__ = ["RECTANGLE_SIDES", "asked_on", "boundary_data", "built_in_mesh", "cell_count",
           "check_mesh_options", "file_mesh", "frequency_bound", "gauss_cloud",
           "has_spacetime_mesh", "node_cloud", "side_clouds", "vertex_mask"]

RECTANGLE_SIDES = ("left", "right", "bottom", "top")
BOX_SIDES = (*RECTANGLE_SIDES, "front", "back")  # z = 0, z = D
REPLACED = ("length", "height", "depth", "nx", "ny", "nz", *RECTANGLE_SIDES, "front",
            "back")  # what --mesh stands for
CHUNK = 4096  # cells per batch of element matrices
_READ = {}    # (path, mtime, size) -> SpatialMesh
_ASKED_ON = []  # the communicator whose ranks ask together: a time group's (--time-ranks)


def asked_on(comm) -> None:
    """From now on the ranks of ``comm`` (None: COMM_WORLD's) ask :func:`file_mesh`
    together: time groups ask at their own moments (app/tensor/time_groups.py)."""
    _ASKED_ON[:] = [] if comm is None else [comm]


def file_mesh(values):
    """The SpatialMesh of --mesh, read on rank 0 of COMM_WORLD (of a time group's
    communicator, :func:`asked_on`) once per file version (collective: every rank asks in
    the same order)."""
    # deferred: loads MPI
    from mpi4py import MPI

    comm, path = (_ASKED_ON or [MPI.COMM_WORLD])[0], values["mesh"]
    key = None
    if comm.rank == 0:
        stat = os.stat(path) if os.path.exists(path) else None
        key = (os.path.abspath(path), stat and stat.st_mtime_ns, stat and stat.st_size)
    key = comm.bcast(key, root=0)
    if key not in _READ:
        _READ.clear()
        _READ[key] = read_on_root(path, comm)
    return _READ[key]


def file_dimension(values) -> int:
    """The space dimension of the mesh file's cells (reads the file)."""
    return int(file_mesh(values).points.shape[1])


def space_dimension(values) -> int:
    """The run's space dimension: 1, 2 (--height), 3 (--depth), or a mesh file's own."""
    if values.get("mesh") is not None:
        return file_dimension(values)
    return 3 if values.get("depth") is not None else 2 if values["height"] is not None else 1


def sides_of(values) -> tuple:
    """The side options of the run's domain: the 1D ends, the rectangle's four, or none
    (a mesh file names its own)."""
    if values.get("mesh") is not None:
        return ()
    if values.get("depth") is not None:
        return BOX_SIDES
    return RECTANGLE_SIDES if values["height"] is not None else RECTANGLE_SIDES[:2]


def boundary_data(values) -> dict:
    """name -> "free" or an Expression: the side options and --boundary, merged."""
    data = {side: values[side] for side in sides_of(values)}
    data.update(values.get("boundary") or {})
    return data


def check_mesh_options(values) -> None:
    """--mesh against the options it replaces, and --boundary against the domain's names
    (a mesh file's physical groups, or the rectangle's sides); reads the mesh file. On the
    rectangle the --boundary entries are then written into the side options, the one place
    every method (PWR, Newmark, Gauss) reads its sides from.

    Long because each refusal names what to give instead, and they read best in a row.
    """
    boundary = values.get("boundary") or {}
    given = getattr(values, "given", frozenset())
    if values.get("mesh") is None:
        if not boundary:
            return
        if values["height"] is None:
            raise InputError("boundary", "names sides in two space dimensions (--height and "
                                         "--ny, or --mesh); in one use --left and --right")
        sides = sides_of(values)
        domain = "box" if len(sides) == 6 else "rectangle"
        unknown = sorted(set(boundary) - set(sides))
        if unknown:
            raise InputError("boundary", f"the {domain} has no side {unknown[0]!r}; its "
                                         f"sides are {', '.join(sides)}")
        twice = [side for side in sides if side in boundary and side in given]
        if twice:
            raise InputError("boundary", f"{twice[0]!r} is given twice: by --{twice[0]} and "
                                         "by --boundary; give one")
        values.update(boundary)  # the rectangle's sides: what every method reads
        return
    clash = [key for key in REPLACED if key in given]
    if clash:
        raise InputError(clash[0], "--mesh gives the spatial domain and its cells: drop "
                                   f"--{clash[0]} (boundary data: --boundary NAME=EXPR)")
    spatial = file_mesh(values)
    unknown = sorted(set(boundary) - set(spatial.boundaries))
    if unknown:
        names = ", ".join(sorted(spatial.boundaries)) or "none (no named physical curves)"
        raise InputError("boundary", f"the mesh {values['mesh']!r} has no boundary part "
                                     f"{unknown[0]!r}; its names: {names}")
    outside = spatial.boundary_edges()
    fixed = {}
    for name in (n for n, bc in boundary.items() if bc != "free"):
        edges = set(map(tuple, np.sort(spatial.boundaries[name], axis=1).tolist()))
        if not edges <= outside:
            raise InputError("boundary", f"{name!r} is not on the boundary of the mesh (an "
                                         "inner curve): data go on boundary parts only")
        for other, taken in fixed.items():
            if edges & taken:
                raise InputError("boundary", f"{name!r} and {other!r} share edges: give "
                                             "data on one of them")
        fixed[name] = edges


def cell_count(values) -> int:
    """The spatial cells of a run: nx (x ny), or the mesh file's."""
    if values.get("mesh") is not None:
        return len(file_mesh(values).cells)
    return values["nx"] * (values["ny"] or 1) * (values.get("nz") or 1)


def _cloud(points) -> dict:
    """Points (n x dimension) as keyword arrays {"x": ..., "y": ... (, "z": ...)}."""
    return dict(zip("xyz", np.asarray(points).T))


def node_cloud(values) -> dict:
    """The P_k (Q_k) nodes of a mesh file (its spatial positions) as {"x": ..., ...}."""
    return _cloud(file_mesh(values).lagrange_nodes(values["degree"]))


def cell_quadrature(cell: str, count: int):
    """(points, weights) of the reference cell, exact to degree 2 count - 1 (count x count
    Gauss points on quadrilaterals and hexahedra)."""
    return basix.make_quadrature(getattr(basix.CellType, cell), 2 * count - 1)


def gauss_cloud(values, count: int) -> dict:
    """The Gauss points of degree 2 count - 1 in every cell of a mesh file (mapped)."""
    spatial = file_mesh(values)
    points = spatial.mapped(spatial.dolfinx_cells, spatial.cell,
                            cell_quadrature(spatial.cell, count)[0])
    return _cloud(points.reshape(-1, spatial.points.shape[1]))


def side_clouds(values) -> dict:
    """The P_k (Q_k) nodes on each named boundary part with data, as {"x": ..., ...}."""
    spatial = file_mesh(values)
    return {name: _cloud(spatial.side_nodes(name, values["degree"]))
            for name in (values.get("boundary") or {})}


def vertex_mask(values, positions):
    """Which spatial positions (n x dimension) are vertices of the mesh file (None: no file)."""
    if values.get("mesh") is None:
        return None
    spatial = file_mesh(values)  # collective: every rank asks
    if positions is None:
        return None
    vertices = set(map(tuple, point_keys(spatial.points, spatial.extent).tolist()))
    return np.array([tuple(k) in vertices for k in
                     point_keys(positions, spatial.extent).tolist()], dtype=bool)


def frequency_bound(spatial, degree: int, alpha: float) -> float:
    """w_max of a^2 lap(u) on P_k (Q_k) over the cells of a file: a sqrt(max_e
    lambda_max(K_e, M_e)), the largest element eigenvalue (first-order geometry, quadrature
    of degree 2k + 4).

    An upper bound of the global one (the Rayleigh quotient of the sum of element forms is
    at most the largest element's), exact for a free mesh of equal rectangles and a few
    per cent above it on distorted cells.
    """
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import reference_element

    cell, dimension = spatial.cell, spatial.points.shape[1]
    points, weights = cell_quadrature(cell, degree + 3)
    table = reference_element(cell, degree).tabulate(1, points)[..., 0]
    phi, dphi = table[0], table[1:dimension + 1]          # (q, n), (d, q, n)
    geometry = basix.create_element(basix.ElementFamily.P, getattr(basix.CellType, cell), 1)
    corners = geometry.tabulate(1, points)[1:dimension + 1, :, :, 0]   # (d, q, vertices)
    cells = spatial.dolfinx_cells
    largest = 0.0
    for start in range(0, len(cells), CHUNK):
        X = spatial.points[cells[start:start + CHUNK]]                 # (c, vertices, d)
        J = np.einsum("jqv,cvi->cqij", corners, X)                     # dx_i / dref_j
        det = np.abs(np.linalg.det(J))
        gradient = np.einsum("jqn,cqji->cqni", dphi, np.linalg.inv(J))
        M = np.einsum("q,cq,qn,qm->cnm", weights, det, phi, phi)
        K = np.einsum("q,cq,cqni,cqmi->cnm", weights, det, gradient, gradient)
        L = np.linalg.inv(np.linalg.cholesky(M))
        A = L @ K @ np.swapaxes(L, 1, 2)
        largest = max(largest, float(np.linalg.eigvalsh((A + np.swapaxes(A, 1, 2)) / 2)
                                     .max()))
    return float(alpha * np.sqrt(largest))


def dolfinx_mesh(comm, spatial):
    """The DOLFINx mesh of a file's cells: rank 0's copy goes in, DOLFINx distributes it."""
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import create_mesh

    cells = spatial.dolfinx_cells if comm.rank == 0 else spatial.cells[:0]
    return create_mesh(comm, cells, spatial.points, spatial.cell)


def named_facets(mesh, spatial, names) -> dict:
    """name -> this rank's boundary facets of the DOLFINx mesh in that named part (a facet
    is known by its midpoint, that of the file's facet)."""
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.mesh

    fdim = mesh.topology.dim - 1
    mesh.topology.create_connectivity(fdim, mesh.topology.dim)
    facets = dolfinx.mesh.locate_entities_boundary(
        mesh, fdim, lambda x: np.full(x.shape[1], True))
    middle = dolfinx.mesh.compute_midpoints(mesh, fdim, facets)[:, :spatial.points.shape[1]]
    keys = [tuple(k) for k in point_keys(middle, spatial.extent).tolist()]
    found = {}
    for name in names:
        named = set(map(tuple, point_keys(spatial.points[spatial.boundaries[name]].mean(axis=1),
                                          spatial.extent).tolist()))
        found[name] = facets[np.array([k in named for k in keys], dtype=bool)]
    return found


def built_in_mesh(comm, extent, cells):
    """The interval [0, L], the rectangle [0, L] x [0, H] of quadrilaterals or the box
    [0, L] x [0, H] x [0, D] of hexahedra."""
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.mesh

    if len(extent) == 1:
        return dolfinx.mesh.create_interval(comm, cells[0], [0.0, extent[0]])
    if len(extent) == 2:
        return dolfinx.mesh.create_rectangle(comm, [[0.0, 0.0], list(extent)], list(cells),
                                             dolfinx.mesh.CellType.quadrilateral)
    return dolfinx.mesh.create_box(comm, [[0.0, 0.0, 0.0], list(extent)], list(cells),
                                   dolfinx.mesh.CellType.hexahedron)


def has_spacetime_mesh(values) -> bool:
    """Whether the run's spatial domain extrudes into a space-time mesh: the interval, the
    rectangle and a mesh file of quadrilaterals (not the box, triangles or 3D files)."""
    if values.get("mesh") is not None:
        return file_mesh(values).cell == "quadrilateral"
    return values.get("depth") is None
