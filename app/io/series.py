"""u(x) (u(x, y)) at every time level as one XDMF time series, in time linear in the levels.

DOLFINx's ``XDMFFile.write_function`` rewrites the whole XML at each call, so a series of
n levels written through it costs n^2. Here the HDF5 file is written level by level (one
dataset a level, named by its zero-padded index so that the names sort in time order) and
the XDMF text once, at :meth:`SeriesWriter.close`, in the Xdmf3 form ParaView and meshio
read: the spatial mesh as a Uniform grid, then a Temporal collection of Uniform grids that
each refer to it (xpointer) and carry ``<Time>`` and the nodal attribute ``u``.

The series' mesh does not depend on the partition: its vertices are the spatial positions
of Q_k in a fixed order (x fastest, then y; a mesh file's refined order), rank 0 gathers
each level's values there and writes them with h5py, so one rank and two write the same
file. One writer serves the whole domain and every slab (:meth:`SeriesWriter.write` takes
the levels of one grid at a time).

In slabs, where the whole field is never in memory at once, the same writer also writes the
space-time field of ``--xdmf FILE.xdmf`` (:class:`FieldWriter`), level by level: the series'
mesh extruded through the time levels (quadrilaterals in (x, t), hexahedra in (x, y, t);
every Q_k node a vertex, as the whole domain's DOLFINx file), one step at t = 0 with ``u``.
"""

import errno
import os
from pathlib import Path

import numpy as np

__all__ = ["FieldWriter", "SeriesWriter", "lattice_cells"]

DIGITS = 8             # dataset names 00000000, 00000001, ...: sorted as the times
CHUNK_VALUES = 1 << 20  # values gathered to rank 0 at once
TOPOLOGY = {2: "Polyline", 3: "Triangle", 4: "Quadrilateral", 8: "Hexahedron"}  # by vertices
LEVEL_BYTES = 1024      # HDF5's own bytes a level (its dataset header and link), generously
SPARE_BYTES = 1 << 20   # room kept for HDF5's metadata flushes and the XDMF text


def lattice_cells(shape: tuple) -> np.ndarray:
    """The counter-clockwise quadrilaterals of a lattice of ``shape`` = (points in x, in y),
    numbered x fastest: the series' cells of a rectangle's tensor grid."""
    nx, ny = shape
    corner = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    return np.column_stack([corner, corner + 1, corner + nx + 1, corner + nx]).astype(np.int64)


class SeriesWriter:
    """The u(x) series of one run into ``path`` (its XDMF; the HDF5 file beside it, same
    stem): rank 0 writes both, every rank takes part in gathering the values. ``mesh`` is
    (points (n, 2), cells) of the series' first mesh, the caller's: the writer knows no
    problem."""

    def __init__(self, path, mesh, comm, field=None):
        # deferred: loads h5py
        import h5py

        self.path, self.comm = Path(path), comm
        self.h5_path = self.path.with_suffix(".h5")
        self.points, self.cells = (np.asarray(part) for part in mesh)
        self.times, self.level_mesh = [], []  # each level's time and index in meshes
        # (name, geometry shape, topology shape) of each mesh in the HDF5 file
        self.meshes = [("mesh", self.points.shape, self.cells.shape)]
        self.order = None  # the grid position of each series vertex (rank 0)
        self.h5 = None
        if comm.rank == 0:
            self.h5 = h5py.File(self.h5_path, "w")
            self.h5.create_dataset("Mesh/mesh/geometry", data=self.points)
            self.h5.create_dataset("Mesh/mesh/topology", data=self.cells)
            self.group = self.h5.create_group("Function/u")
        # the space-time field of a slab run, fed the same rows (rank 0)
        self.field = FieldWriter(field, self.points, self.cells) \
            if field is not None and comm.rank == 0 else None

    def new_mesh(self, x, cells=None):
        """The levels written from now on lie on the interval mesh of the nodes x (sorted,
        a vertex at each), or on the triangles ``cells`` (rank 0) of the points x (rows
        x, y: the grid's own positions, in its order; app/adapt/adapt.py): its own HDF5 group,
        ``Mesh/meshN`` (before any level, it replaces the first mesh)."""
        if cells is None:
            first = np.arange(len(x) - 1)
            self.points = np.column_stack([x, np.zeros_like(x)])
            self.cells, self.order = np.column_stack([first, first + 1]).astype(np.int64), None
        else:
            self.points, self.cells = np.asarray(x, dtype=float), np.asarray(cells, np.int64)
            self.order = np.arange(len(x)) if self.comm.rank == 0 else \
                np.zeros(0, dtype=np.int64)
        if not self.times:
            self.meshes = []
        name = f"mesh{len(self.meshes) or ''}"
        self.meshes.append((name, self.points.shape, self.cells.shape))
        if self.h5 is not None:
            if name in self.h5["Mesh"]:
                del self.h5["Mesh"][name]
            self.h5.create_dataset(f"Mesh/{name}/geometry", data=self.points)
            self.h5.create_dataset(f"Mesh/{name}/topology", data=self.cells)

    def write(self, grid, first_level=0):
        """Append the grid's time levels from ``first_level`` on (collective): gathered to
        rank 0 in the series' vertex order, a chunk of levels at a time."""
        if self.order is None:  # rank 0 asks for every value, the others for none
            space = self.points[:, :grid.points.shape[1]]
            self.order = grid.positions_of(space) if self.comm.rank == 0 else \
                np.zeros(0, dtype=np.int64)
        levels = np.arange(first_level, grid.shape[0])
        step = max(1, CHUNK_VALUES // max(len(self.points), 1))
        for start in range(0, len(levels), step):
            chunk = levels[start:start + step]
            rows = grid.fetch((chunk[:, None] * grid.shape[1] + self.order[None, :]).ravel())
            error = None
            try:
                if self.h5 is not None:
                    self.check_room((3 if self.field else 1) * rows.nbytes +
                                    LEVEL_BYTES * len(chunk))
                for level, row in zip(chunk, rows.reshape(len(chunk), -1)):
                    if self.h5 is not None:
                        self.write_level(row)
                    self.times.append(float(grid.t_levels[level]))
                    self.level_mesh.append(len(self.meshes) - 1)
                if self.field is not None:
                    self.field.append(rows.reshape(len(chunk), -1), grid.t_levels[chunk])
            except OSError as err:  # rank 0's; every rank stops here, none waits on it
                error = err
            error = self.comm.bcast(error, root=0)
            if error is not None:
                raise error

    def check_room(self, nbytes):
        """Refuse to write what the disk cannot take, as the OS would (ENOSPC): HDF5 fails
        on a full disk in its metadata flushes, where the file's objects can no longer be
        closed cleanly (h5py then floods stderr and the process crashes at exit)."""
        disk = os.statvfs(self.h5_path.parent)
        if disk.f_bavail * disk.f_frsize < nbytes + SPARE_BYTES:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.h5_path))

    def write_level(self, row):
        """One level's dataset, named by its index (h5py's low-level calls: 2.5x faster
        than ``create_dataset``, whose checks dominate the cost of a small level)."""
        # deferred: loads h5py
        import h5py

        data = np.ascontiguousarray(row, dtype=np.float64)[:, None]
        name = f"{len(self.times):0{DIGITS}d}".encode()
        dataset = h5py.h5d.create(self.group.id, name, h5py.h5t.IEEE_F64LE,
                                  h5py.h5s.create_simple(data.shape))
        dataset.write(h5py.h5s.ALL, h5py.h5s.ALL, data)

    def __enter__(self):
        return self

    def __exit__(self, kind, *_):
        """Complete the series after a run that ended well; else only close the HDF5."""
        if kind is None:
            self.close()
        elif self.h5 is not None:
            self.h5.close()
            if self.field is not None:
                self.field.h5.close()

    def close(self):
        """The times beside the data, then the XDMF text, written once (rank 0)."""
        if self.h5 is not None:
            self.check_room(8 * len(self.times) + LEVEL_BYTES * len(self.times))
            self.h5.create_dataset("time", data=np.asarray(self.times, dtype=float))
            self.h5.close()
            self.path.write_text(self.xdmf_text())
            if self.field is not None:
                self.field.close()

    def xdmf_text(self) -> str:
        """The Xdmf3 document of the series: a Temporal collection over one mesh, or, where
        the mesh changed (--adapt), each level on its own."""
        return xdmf_document(self.h5_path.name, self.meshes,
                             [(t, f"Function/u/{i:0{DIGITS}d}", mesh) for i, (t, mesh) in
                              enumerate(zip(self.times, self.level_mesh))])


class FieldWriter:
    """The space-time field of a slab run into ``path`` (its XDMF; the HDF5 file beside it)
    on rank 0: the series' mesh ``points``, ``cells`` extruded through the levels as they
    come (:meth:`append`), the values of each level at its points."""

    def __init__(self, path, points, cells):
        # deferred: loads h5py
        import h5py

        self.path = Path(path)
        space = points[:, :1] if not np.any(points[:, 1]) and cells.shape[1] == 2 else points
        self.space, self.cells, self.levels = space, cells, 0
        self.h5 = h5py.File(self.path.with_suffix(".h5"), "w")
        width, corners = space.shape[1] + 1, 2 * cells.shape[1]
        self.sets = [self.h5.create_dataset(name, (0, columns), dtype=kind,
                                            maxshape=(None, columns), chunks=True)
                     for name, columns, kind in (("Mesh/mesh/geometry", width, "f8"),
                                                 ("Mesh/mesh/topology", corners, "i8"),
                                                 ("Function/u/0", 1, "f8"))]

    def append(self, rows, times):
        """Levels (rows of values at the points) at ``times``: their points, the cells
        between each and the level before, their values."""
        n, first = len(self.space), self.levels
        geometry = np.column_stack([np.tile(self.space, (len(times), 1)),
                                    np.repeat(np.asarray(times, dtype=float), n)])
        below = np.arange(max(first, 1), first + len(times))[:, None, None] - 1
        # a quadrilateral (a, b) -> (a, b, b', a'); a hexahedron's bottom, then its top
        lower = self.cells[None] + n * below
        upper = (lower + n)[..., ::-1] if self.cells.shape[1] == 2 else lower + n
        topology = np.concatenate([lower, upper], axis=2).reshape(-1, 2 * self.cells.shape[1])
        for data, block in zip(self.sets, (geometry, topology, np.ravel(rows)[:, None])):
            data.resize(len(data) + len(block), axis=0)
            data[len(data) - len(block):] = block
        self.levels += len(times)

    def close(self):
        """The XDMF text, written once."""
        shapes = [data.shape for data in self.sets[:2]]
        self.h5.close()
        self.path.write_text(xdmf_document(self.path.with_suffix(".h5").name,
                                           [("mesh", shapes[0], shapes[1])],
                                           [(0.0, "Function/u/0", 0)]))


def xdmf_document(h5, meshes, steps) -> str:
    """The Xdmf3 text of a Temporal collection of grids in the HDF5 file ``h5``: ``meshes``
    (their group under /Mesh, the shapes of their geometry and topology datasets) and
    ``steps`` (time, dataset of its nodal u, index of its mesh). Over one mesh each step
    refers to it; over several each step holds its own."""
    def mesh_items(index, indent):
        name, (n, width), (count, corners) = meshes[index]
        geometry = {1: "X", 2: "XY", 3: "XYZ"}[width]
        return [f'{indent}<Topology TopologyType="{TOPOLOGY[corners]}" '
                f'NumberOfElements="{count}" NodesPerElement="{corners}">',
                f'{indent}  <DataItem Dimensions="{count} {corners}" NumberType="Int" '
                f'Precision="8" Format="HDF">{h5}:/Mesh/{name}/topology</DataItem>',
                f"{indent}</Topology>",
                f'{indent}<Geometry GeometryType="{geometry}">',
                f'{indent}  <DataItem Dimensions="{n} {width}" NumberType="Float" '
                f'Precision="8" Format="HDF">{h5}:/Mesh/{name}/geometry</DataItem>',
                f"{indent}</Geometry>"]

    pointer = "xpointer(/Xdmf/Domain/Grid[@GridType='Uniform'][1]/*[self::Topology or " \
              "self::Geometry])"
    head = ['<?xml version="1.0"?>',
            '<Xdmf Version="3.0" xmlns:xi="http://www.w3.org/2001/XInclude">',
            "  <Domain>",
            '    <Grid Name="mesh" GridType="Uniform">',
            *mesh_items(0, "      "),
            "    </Grid>",
            '    <Grid Name="u" GridType="Collection" CollectionType="Temporal">']
    body = []
    for t, name, mesh in steps:
        where = [f'        <xi:include xpointer="{pointer}" />'] if len(meshes) == 1 \
            else mesh_items(mesh, "        ")
        body += ['      <Grid Name="u" GridType="Uniform">', *where,
                 f'        <Time Value="{float(t)!r}" />',
                 '        <Attribute Name="u" AttributeType="Scalar" Center="Node">',
                 f'          <DataItem Dimensions="{meshes[mesh][1][0]} 1" '
                 f'NumberType="Float" Precision="8" Format="HDF">{h5}:/{name}</DataItem>',
                 "        </Attribute>",
                 "      </Grid>"]
    return "\n".join(head + body + ["    </Grid>", "  </Domain>", "</Xdmf>", ""])
