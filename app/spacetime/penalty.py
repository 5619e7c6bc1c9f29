"""The penalty of the PWR method (a non-local term), and the row order that makes it solvable.

The penalty ``(1/eps) du(t_f) . W u'(t_0)`` couples test DOFs at the final time with trial
DOFs next to the initial time. DOLFINx cannot integrate over two facets at once, so the
term is assembled from its trial part ``a_penalty``, the form ``(1/eps) du . W u'`` on the
initial facet, whose rows are then moved to the final-time DOF of the same position and
component: ``C = S B`` with the selection matrix ``S[final(i), i] = 1``. On a prismatic mesh
this is exactly the paper's term: the test function at t_f of a position is the one at t_0
moved along its column. The sum ``A + C`` needs a new sparsity pattern
(``DIFFERENT_NONZERO_PATTERN``; ``SUBSET_NONZERO_PATTERN`` fails on the new entries).

The assembled PWR system marches in time: the equation of a test function at level m
settles the unknowns of level m + 1, and the penalty rows at t_f settle level 1. In the
natural order the diagonal blocks are indefinite and direct solvers must pivot hard
(MUMPS runs out of workspace, SuperLU_dist and PETSc's LU fail). :func:`time_shift`
reorders the rows accordingly; the diagonal blocks become M_x/h + (h/6) a^2 K_x-like, positive
definite below the stability limit, and every direct solver factors the system as it is.
"""

import dolfinx.fem.petsc
import numpy as np
from petsc4py import PETSc

from app.spacetime.columns import TimeColumns

__all__ = ["FinalTimePenalty", "dirichlet_mask", "time_shift"]


class FinalTimePenalty:
    """The operator of the penalty: rows of an initial-facet form moved to the final time."""

    def __init__(self, columns: TimeColumns):
        level, position, component = columns.owned_grid_parts()
        final = level == columns.shape[0] - 1
        initial = columns.dofs(columns.grid_index(0, position[final], component[final]))
        self.final_rows = columns.owned_dofs[final].astype(PETSc.IntType)
        self.S = columns.selection(self.final_rows, initial)

    def operator(self, trial_form) -> PETSc.Mat:
        """``C = S B``: the compiled penalty trial form ``a_penalty`` with its rows moved."""
        B = dolfinx.fem.petsc.assemble_matrix(trial_form)
        B.assemble()
        C = self.S.matMult(B)
        B.destroy()
        return C


def dirichlet_mask(vec: PETSc.Vec, bcs: list) -> PETSc.Vec:
    """``vec`` set to 1, and to 0 at the owned Dirichlet DOFs."""
    vec.set(1.0)
    for bc in bcs:
        dofs, first_ghost = bc.dof_indices()
        vec.array[dofs[:first_ghost]] = 0.0
    return vec


def time_shift(columns: TimeColumns, bcs: list) -> PETSc.Mat:
    """Row permutation P: the row of level m goes to level m + 1, the final level to level 1.

    Level 0 (u0 given) and columns with Dirichlet data (x-ends) keep their rows.
    """
    level, position, component = columns.owned_grid_parts()
    free = dirichlet_mask(PETSc.Vec().createMPI((len(level), columns.size),
                                                comm=columns.comm), bcs)
    free_grid = columns.to_grid(free.array.copy())
    last = columns.shape[0] - 1
    target = np.where(level == last, min(1, last), level + 1)
    target[level == 0] = 0
    column_free = columns.fetch(free_grid, columns.grid_index(min(1, last), position,
                                                              component)) > 0.5
    target = np.where(column_free, target, level)
    destination = columns.dofs(columns.grid_index(target, position, component))
    free.destroy()
    free_grid.destroy()
    return columns.selection(destination, columns.owned_dofs)
