"""Check the penalty's operator: each row of C = S B equals the initial-facet row it came from.

Run serially or under mpirun; prints one JSON line on rank 0 with the largest mismatch.
Usage: python tests/scripts/coupling_rows.py {time|spacetime|box} DEGREE

time: a 2-DOF system on a time axis; spacetime: an (x, t) quadrilateral mesh, its spatial
positions found from the DOFs; box: an (x, y, t) hexahedral mesh, its positions from the
node lines it was built with; extruded: a distorted quadrilateral mesh of the plane (as a
mesh file would give it) extruded along t into hexahedra, its positions found from the
DOFs.
"""

import json
import sys

import dolfinx.fem.petsc
import dolfinx.mesh
import numpy as np
import ufl
from mpi4py import MPI

from app.common.compat import lagrange_element, quiet_logging
from app.common.jit import compile_forms, function_space
from app.spacetime.columns import TimeColumns
from app.spacetime.penalty import FinalTimePenalty, time_shift
from meshes.grading import refined_levels
from meshes.spacetime import create_spacetime_mesh, extrude, spatial_levels
from meshes.tags import FINAL, INITIAL, tag_boundary_facets
from meshes.time_mesh import create_time_mesh, grade_axis


def dense(A):
    """The whole matrix on every rank, from each rank's CSR rows."""
    start, _ = A.getOwnershipRange()
    indptr, cols, vals = A.getValuesCSR()
    parts = A.getComm().tompi4py().allgather((start, indptr, cols, vals))
    out = np.zeros(A.getSize())
    for first, ip, cs, vs in parts:
        for i in range(len(ip) - 1):
            out[first + i, cs[ip[i]:ip[i + 1]]] = vs[ip[i]:ip[i + 1]]
    return out


def create_spacetime_mesh_from_quads(comm, nodes):
    """A 3 x 2 quadrilateral mesh of the plane with its inner vertices moved, extruded."""
    points, cells = np.zeros((0, 2)), np.zeros((0, 4), dtype=np.int64)
    if comm.rank == 0:
        x, y = np.meshgrid(np.linspace(0.0, 2.0, 4), np.linspace(0.0, 1.5, 3))
        x[1, 1:3] += [0.15, -0.1]
        y[1, 1:3] += [0.1, -0.2]
        points = np.column_stack([x.ravel(), y.ravel()])
        cells = np.array([[j * 4 + i, j * 4 + i + 1, (j + 1) * 4 + i, (j + 1) * 4 + i + 1]
                          for j in range(2) for i in range(3)])
    return extrude(comm, points, cells, nodes)


def main(kind, degree):
    quiet_logging()
    comm = MPI.COMM_WORLD
    if kind == "time":
        nodes = np.array([0.0, 0.1, 0.7, 1.5, 2.0, 3.0])
        mesh, tags = create_time_mesh(comm, nodes)
        V = function_space(mesh, lagrange_element("interval", degree, shape=(2,)))
        time_axis, T = 0, 3.0
        node_lines = None
    elif kind == "extruded":
        nodes = np.array([0.0, 0.05, 0.3, 0.6, 1.0])
        mesh, tags = create_spacetime_mesh_from_quads(comm, nodes)
        V = function_space(mesh, lagrange_element("hexahedron", degree))
        time_axis, T = 2, 1.0
        node_lines = None
    elif kind == "box":
        nodes = np.array([0.0, 0.05, 0.3, 0.6, 1.0])
        mesh, tags = create_spacetime_mesh(comm, [2.0, 1.5], [3, 2], nodes)
        V = function_space(mesh, lagrange_element("hexahedron", degree))
        time_axis, T = 2, 1.0
        node_lines = spatial_levels([2.0, 1.5], [3, 2], degree)
    else:
        mesh = dolfinx.mesh.create_rectangle(comm, [[0.0, 0.0], [2.0, 1.0]], [6, 5],
                                             dolfinx.mesh.CellType.quadrilateral)
        nodes = np.array([0.0, 0.05, 0.3, 0.6, 0.8, 1.0])
        grade_axis(mesh, 1, nodes)
        tags = tag_boundary_facets(mesh, {INITIAL: lambda x: np.isclose(x[1], 0.0),
                                          FINAL: lambda x: np.isclose(x[1], 1.0)})
        V = function_space(mesh, lagrange_element("quadrilateral", degree))
        time_axis, T = 1, 1.0
        node_lines = None
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=tags)
    form = compile_forms({"b": ufl.inner(u.dx(time_axis), v) * ds(INITIAL)})["b"]
    columns = TimeColumns(V, refined_levels(nodes, degree), node_lines)
    penalty = FinalTimePenalty(columns)
    P = dense(time_shift(columns, []))
    B = dolfinx.fem.petsc.assemble_matrix(form)
    B.assemble()
    C, B = dense(penalty.operator(form)), dense(B)

    # rows by coordinate, from the (gathered) DOF coordinates and global indices
    bs = V.dofmap.index_map_bs
    owned = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:owned]
    g = V.dofmap.index_map.local_to_global(np.arange(owned, dtype=np.int32))
    x, g = (np.concatenate(a) for a in zip(*comm.allgather((x, g))))
    on_initial = np.isclose(x[:, time_axis], 0.0)
    on_final = np.isclose(x[:, time_axis], T)
    mismatch, moved = 0.0, 0
    space = [i for i in range(3) if i != time_axis]
    for i in np.nonzero(on_initial)[0]:
        j = np.nonzero(on_final & np.all(np.isclose(x[:, space], x[i, space]), axis=1))[0]
        assert len(j) == 1
        for c in range(bs):
            row_b, row_c = bs * g[i] + c, bs * g[j[0]] + c
            mismatch = max(mismatch, np.abs(C[row_c] - B[row_b]).max())
            moved += int(np.abs(B[row_b]).max() > 0)
    levels = np.unique(np.round(x[:, time_axis], 12))
    level = np.searchsorted(levels, np.round(x[:, time_axis], 12))
    wrong_shift = 0
    for i in range(len(g)):
        target = {0: 0, len(levels) - 1: 1}.get(level[i], level[i] + 1)
        j = np.nonzero((level == target) & np.all(np.isclose(x[:, space], x[i, space]),
                                                   axis=1))[0]
        for c in range(bs):
            wrong_shift += int(P[bs * g[j[0]] + c, bs * g[i] + c] != 1.0)
    final_rows = {bs * gg + c for gg in g[on_final] for c in range(bs)}
    others = [r for r in range(C.shape[0]) if r not in final_rows]
    if comm.rank == 0:
        print(json.dumps({"mismatch": mismatch, "moved_nonzero_rows": moved,
                          "shift_is_permutation": bool(np.all(P.sum(0) == 1)
                                                       and np.all(P.sum(1) == 1)
                                                       and set(np.unique(P)) == {0.0, 1.0}),
                          "shift_wrong_rows": wrong_shift,
                          "other_rows_max": float(np.abs(C[others]).max(initial=0.0)),
                          "B_norm": float(np.abs(B).max()), "ranks": comm.size}))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
