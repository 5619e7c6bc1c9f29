"""The non-local penalty term of the PWR method, for time axes and (x, t) meshes alike.

The penalty ``(1/eps) du(t_f) . W u'(t_0)`` couples test DOFs at the final time with trial
DOFs next to the initial time. DOLFINx cannot integrate over two facets at once, so the
term is assembled as a form on the initial facet, ``(1/eps) du . W u'`` at ``t_0``, whose rows
are then moved to the final-time DOF with the same spatial position and component:
``C = S B`` with the selection matrix ``S[final(i), i] = 1``. On a prismatic mesh this is
exactly the paper's term (DESIGN.md section 1).
"""

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

import dolfinx.fem.petsc
from dolfinx import fem
from meshes.tags import FINAL, INITIAL


class FinalTimeCoupling:
    """Selection of initial-time DOFs onto the final-time DOFs at the same spatial point.

    ``time_axis`` is the coordinate index of time (0 on a time axis, 1 on an (x, t) mesh).
    Built once per mesh and space; :meth:`matrix` then moves the rows of any initial-facet
    bilinear form.
    """

    def __init__(self, V, facet_tags, time_axis):
        self.V = V
        comm = V.mesh.comm
        fdim = V.mesh.topology.dim - 1
        index_map, bs = V.dofmap.index_map, V.dofmap.index_map_bs
        owned = index_map.size_local
        coords = V.tabulate_dof_coordinates()
        space_axes = [i for i in range(V.mesh.geometry.dim) if i != time_axis]

        def owned_blocks(tag):
            blocks = fem.locate_dofs_topological(V, fdim, facet_tags.find(tag))
            return blocks[blocks < owned]

        initial, final = owned_blocks(INITIAL), owned_blocks(FINAL)
        initial_global = index_map.local_to_global(initial.astype(np.int32))
        gathered = comm.allgather((coords[initial][:, space_axes], initial_global))
        initial_x = np.concatenate([g[0] for g in gathered])
        initial_global = np.concatenate([g[1] for g in gathered]).astype(np.int64)
        final_x = coords[final][:, space_axes]
        extent = np.ptp(coords[:, space_axes], axis=0).max(initial=0.0) if space_axes else 0.0
        extent = comm.allreduce(extent, op=MPI.MAX)
        match = _match_points(final_x, initial_x, tol=1e-9 * max(extent, 1.0))
        if match is None:
            raise RuntimeError("initial and final DOFs do not line up: the mesh is not "
                               "prismatic along the time axis")
        final_global = index_map.local_to_global(final.astype(np.int32))
        rows = (bs * final_global[:, None] + np.arange(bs)).ravel()
        cols = (bs * initial_global[match][:, None] + np.arange(bs)).ravel()

        n_local, n_global = bs * owned, bs * index_map.size_global
        S = PETSc.Mat().createAIJ(((n_local, n_global), (n_local, n_global)), nnz=(1, 1),
                                  comm=comm)
        S.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
        for r, c in zip(rows.tolist(), cols.tolist()):
            S.setValue(r, c, 1.0)
        S.assemble()
        self.S = S
        self.final_rows = rows

    def matrix(self, initial_form):
        """``C = S B``: the compiled initial-facet bilinear form with its rows moved."""
        B = dolfinx.fem.petsc.assemble_matrix(initial_form)
        B.assemble()
        C = self.S.matMult(B)
        B.destroy()
        return C

    @staticmethod
    def add(A, b, C, bcs):
        """``A += C`` with Dirichlet conditions applied to C as DOLFINx applied them to A.

        A was assembled with ``bcs`` (their rows and columns zeroed, unit diagonal) and b
        lifted. C's columns at Dirichlet DOFs carry known values: they move to the right-hand
        side (``b -= C g``) and are zeroed, as are C's rows at Dirichlet DOFs. The sum has a
        new sparsity pattern (DESIGN.md section 1: SUBSET_NONZERO_PATTERN fails).
        """
        keep = C.createVecRight()
        keep.set(1.0)
        for bc in bcs:
            dofs, first_ghost = bc.dof_indices()
            keep.array[dofs[:first_ghost]] = 0.0
        values = C.createVecRight()
        values.set(0.0)
        dolfinx.fem.petsc.set_bc(values, bcs)
        lifted = C.createVecLeft()
        C.mult(values, lifted)
        lifted.pointwiseMult(lifted, keep)
        b.axpy(-1.0, lifted)
        C.diagonalScale(keep, keep)
        A.axpy(1.0, C, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)


def _match_points(points, targets, tol):
    """Index into ``targets`` of the point equal (within tol) to each of ``points``, or None."""
    if points.shape[1] == 0:
        return np.zeros(len(points), dtype=np.int64) if len(targets) == 1 or not len(points) \
            else None
    keys = np.round(targets / tol).astype(np.int64)
    order = np.lexsort(keys.T[::-1])
    sorted_keys = keys[order]
    found = np.empty(len(points), dtype=np.int64)
    for i, key in enumerate(np.round(points / tol).astype(np.int64)):
        lo = np.searchsorted(sorted_keys[:, 0], key[0] - 1, side="left")
        hi = np.searchsorted(sorted_keys[:, 0], key[0] + 1, side="right")
        candidates = order[lo:hi]
        distance = np.abs(targets[candidates] - points[i]).max(axis=1)
        if not len(candidates) or distance.min() > tol:
            return None
        found[i] = candidates[np.argmin(distance)]
    return found
