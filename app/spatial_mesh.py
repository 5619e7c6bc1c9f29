"""The spatial domain of a wave run given by a mesh file (--mesh), and boundary data by name.

The file is read once per process and file version (on rank 0, broadcast:
:func:`meshes.mesh_file.read_on_root`); everything before the solve asks it from here:
the checks of the options (:func:`check_mesh_options`), the points where the guards check
the data, the positions the size guard counts, and w_max of the spatial operator
(:func:`frequency_bound`). ``--boundary NAME=...`` gives boundary data per name, on a
file's physical groups and on the rectangle's sides alike (:func:`boundary_data`).
"""

import os

import numpy as np

from app.errors import InputError

__all__ = ["RECTANGLE_SIDES", "boundary_data", "cell_count", "check_mesh_options",
           "file_mesh", "frequency_bound", "gauss_cloud", "node_cloud", "side_clouds",
           "vertex_mask"]

RECTANGLE_SIDES = ("left", "right", "bottom", "top")
REPLACED = ("length", "height", "nx", "ny", *RECTANGLE_SIDES)  # what --mesh stands for
CHUNK = 4096  # cells per batch of element matrices
_READ = {}    # (path, mtime, size) -> SpatialMesh


def file_mesh(values):
    """The SpatialMesh of --mesh, read on rank 0 of COMM_WORLD once per file version
    (collective: every rank asks in the same order)."""
    from mpi4py import MPI

    from meshes.mesh_file import read_on_root

    comm, path = MPI.COMM_WORLD, values["mesh"]
    key = None
    if comm.rank == 0:
        stat = os.stat(path) if os.path.exists(path) else None
        key = (os.path.abspath(path), stat and stat.st_mtime_ns, stat and stat.st_size)
    key = comm.bcast(key, root=0)
    if key not in _READ:
        _READ.clear()
        _READ[key] = read_on_root(path, comm)
    return _READ[key]


def sides_of(values) -> tuple:
    """The side options of the run's domain: the 1D ends, the rectangle's four, or none
    (a mesh file names its own)."""
    if values.get("mesh") is not None:
        return ()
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
        unknown = sorted(set(boundary) - set(RECTANGLE_SIDES))
        if unknown:
            raise InputError("boundary", f"the rectangle has no side {unknown[0]!r}; its "
                                         f"sides are {', '.join(RECTANGLE_SIDES)}")
        twice = [side for side in RECTANGLE_SIDES if side in boundary and side in given]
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
    return values["nx"] * (values["ny"] or 1)


def node_cloud(values) -> dict:
    """The Q_k nodes of a mesh file (its spatial positions) as {"x": ..., "y": ...}."""
    points = file_mesh(values).refined(values["degree"])[0]
    return {"x": points[:, 0], "y": points[:, 1]}


def gauss_cloud(values, count: int) -> dict:
    """``count`` x ``count`` Gauss points in every cell of a mesh file (mapped)."""
    s = (np.polynomial.legendre.leggauss(count)[0] + 1.0) / 2.0
    points = file_mesh(values).cell_nodes(count - 1, s).reshape(-1, 2)
    return {"x": points[:, 0], "y": points[:, 1]}


def side_clouds(values) -> dict:
    """The Q_k nodes on each named boundary part with data, as {"x": ..., "y": ...}."""
    spatial = file_mesh(values)
    clouds = {}
    for name in (values.get("boundary") or {}):
        points = spatial.side_nodes(name, values["degree"])
        clouds[name] = {"x": points[:, 0], "y": points[:, 1]}
    return clouds


def vertex_mask(values, positions):
    """Which spatial positions (n x 2) are vertices of the mesh file (None: no file)."""
    from meshes.mesh_file import point_keys

    if values.get("mesh") is None or positions is None:
        return None
    spatial = file_mesh(values)
    vertices = set(map(tuple, point_keys(spatial.points, spatial.extent).tolist()))
    return np.array([tuple(k) in vertices for k in
                     point_keys(positions, spatial.extent).tolist()], dtype=bool)


def _corner_gradients(points):
    """d/dxi, d/deta of the bilinear map's four shape functions (counter-clockwise corners
    (0, 0), (1, 0), (1, 1), (0, 1)) at reference points: shape (2, points, 4)."""
    xi, eta = points[:, 0], points[:, 1]
    return np.stack([np.stack([eta - 1, 1 - eta, eta, -eta], -1),
                     np.stack([xi - 1, -xi, xi, 1 - xi], -1)])


def frequency_bound(spatial, degree: int, alpha: float) -> float:
    """w_max of a^2 lap(u) on Q_k over the cells of a file: a sqrt(max_e lambda_max(K_e,
    M_e)), the largest element eigenvalue (bilinear cells, 2k + 4 Gauss points a
    direction).

    An upper bound of the global one (the Rayleigh quotient of the sum of element forms is
    at most the largest element's), exact for a free mesh of equal rectangles and a few
    per cent above it on distorted cells.
    """
    import basix

    from app.compat import reference_element

    points, weights = basix.make_quadrature(basix.CellType.quadrilateral, 2 * degree + 4)
    table = reference_element("quadrilateral", degree).tabulate(1, points)[..., 0]
    phi, dphi = table[0], table[1:3]               # (q, n), (2, q, n)
    corners = _corner_gradients(points)            # (2, q, 4)
    largest = 0.0
    for start in range(0, len(spatial.cells), CHUNK):
        X = spatial.points[spatial.cells[start:start + CHUNK]]        # (c, 4, 2)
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
