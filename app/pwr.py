"""Assemble and solve one penalized weighted residual system, whatever the forms are.

Used by the ODE solver (time axis), the wave solver ((x, t) mesh) and by user-written UFL
forms alike: given the compiled local bilinear form ``a``, the linear form ``L`` (or None),
the initial-facet penalty form ``a_initial`` and the Dirichlet conditions, it builds
``A U = F`` with the non-local coupling and solves it in one monolithic PETSc solve.
"""

from petsc4py import PETSc

import dolfinx.fem.petsc
import dolfinx.la
from app.columns import TimeColumns
from app.compat import petsc_vec
from app.coupling import FinalTimeCoupling, time_shift
from app.solver import SOLVERS, LinearSolver
from dolfinx import fem


def assemble_system(V, forms, bcs, time_axis, timings, shift=True):
    """Matrix, right-hand side and DOF columns of the PWR system, with the coupling.

    With ``shift`` the rows are put in time-shifted order (app.coupling.time_shift), which
    solvers that do not pivot during the factorization need.
    """
    with timings("assemble"):
        A = dolfinx.fem.petsc.assemble_matrix(forms["a"], bcs=bcs)
        A.assemble()
        if forms.get("L") is not None:
            b = dolfinx.fem.petsc.assemble_vector(forms["L"])
        else:
            b = dolfinx.la.create_petsc_vector(V.dofmap.index_map, V.dofmap.index_map_bs)
            b.set(0.0)
        dolfinx.fem.petsc.apply_lifting(b, [forms["a"]], bcs=[bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(b, bcs)
    with timings("coupling"):
        columns = TimeColumns(V, time_axis)
        coupling = FinalTimeCoupling(columns)
        C = coupling.matrix(forms["a_initial"])
        coupling.add(A, b, C, bcs)
        C.destroy()
        if shift:
            P = time_shift(columns, bcs)
            shifted = P.matMult(A)
            b_shifted = shifted.createVecLeft()
            P.mult(b, b_shifted)
            for obj in (P, A, b):
                obj.destroy()
            A, b = shifted, b_shifted
    return A, b, columns


def solve(V, forms, bcs, time_axis, timings, solver="mumps", petsc_options=None):
    """Solve the PWR system on V; returns the solution (a DOLFINx Function) and its columns.

    MUMPS factors the natural row order fastest (it pivots, measured 35 % faster than the
    shifted order at 4e5 DOFs); the other solvers get the time-shifted order.
    """
    A, b, columns = assemble_system(V, forms, bcs, time_axis, timings,
                                    shift=not SOLVERS[solver].pivots)
    uh = fem.Function(V)
    with timings("solve"):
        linear_solver = LinearSolver(A, solver, petsc_options)
        linear_solver.solve(b, petsc_vec(uh))
        uh.x.scatter_forward()
        linear_solver.destroy()
    A.destroy()
    b.destroy()
    return uh, columns
