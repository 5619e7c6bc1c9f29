"""Assemble and solve one penalized weighted residual system, whatever the forms are.

Used by the ODE solver (time axis), the wave solver ((x, t) mesh) and by user-written UFL
forms alike: given the compiled local bilinear form ``a``, the linear form ``L`` (or None),
the initial-facet penalty form ``a_initial`` and the Dirichlet conditions, it builds
``A U = F`` with the non-local coupling and solves it in one monolithic PETSc solve.
"""

import dolfinx.fem.petsc
import dolfinx.la
from app.compat import petsc_vec
from app.coupling import FinalTimeCoupling
from app.solver import LinearSolver
from dolfinx import fem
from petsc4py import PETSc


def assemble_system(V, forms, bcs, facet_tags, time_axis, timings):
    """Matrix and right-hand side of the PWR system, the non-local coupling included."""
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
        coupling = FinalTimeCoupling(V, facet_tags, time_axis)
        C = coupling.matrix(forms["a_initial"])
        coupling.add(A, b, C, bcs)
        C.destroy()
    return A, b


def solve(V, forms, bcs, facet_tags, time_axis, timings, solver="mumps", petsc_options=None):
    """Solve the PWR system on the space V; returns the solution as a DOLFINx Function."""
    A, b = assemble_system(V, forms, bcs, facet_tags, time_axis, timings)
    uh = fem.Function(V)
    with timings("solve"):
        linear_solver = LinearSolver(A, solver, petsc_options)
        linear_solver.solve(b, petsc_vec(uh))
        uh.x.scatter_forward()
        linear_solver.destroy()
    A.destroy()
    b.destroy()
    return uh
