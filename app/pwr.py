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
from app.solver import LinearSolver
from dolfinx import fem


def assemble_system(V, forms, bcs, time_axis, timings):
    """Matrix, right-hand side and DOF columns of the PWR system, coupled and time-shifted."""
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
        P = time_shift(columns, bcs)
        shifted = P.matMult(A)
        b_shifted = shifted.createVecLeft()
        P.mult(b, b_shifted)
        for obj in (P, A, b):
            obj.destroy()
    return shifted, b_shifted, columns


def solve(V, forms, bcs, time_axis, timings, solver="mumps", petsc_options=None):
    """Solve the PWR system on V; returns the solution (a DOLFINx Function) and its columns."""
    A, b, columns = assemble_system(V, forms, bcs, time_axis, timings)
    uh = fem.Function(V)
    with timings("solve"):
        linear_solver = LinearSolver(A, solver, petsc_options)
        linear_solver.solve(b, petsc_vec(uh))
        uh.x.scatter_forward()
        linear_solver.destroy()
    A.destroy()
    b.destroy()
    return uh, columns
