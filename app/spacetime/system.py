"""One penalized weighted residual system, assembled once and solved for any data.

Used by the ODE problem (time axis), the wave problem (space-time mesh), the slabs and
user-written UFL forms alike. From the compiled forms (forms/ode.py, forms/wave.py: ``a``,
``a_final``, ``a_penalty``, ``L``, ``L_penalty``) it builds the paper's
``[A_n + A_p] U = F``: the matrix with the penalty's operator, Dirichlet rows and columns
eliminated, factored once. A right-hand side is then a load vector (anything assembled
from ``L`` and ``L_penalty``, or a mat-vec) plus the Dirichlet values, lifted by a stored
matrix of the Dirichlet columns: a new slab costs mat-vecs and one forward/back solve, no
assembly. :func:`solve_pwr` is the one entry point for a single solve; :func:`build_spacetime` makes
the mesh, space, problem, boundary conditions and DOF columns of one space-time domain.
"""

import dolfinx.fem.petsc
import numpy as np
from dolfinx import fem
from petsc4py import PETSc

from app.algebra.solver import SOLVERS, LinearSolver
from app.common.compat import create_petsc_vector, petsc_vec
from app.common.jit import compile_forms
from app.common.timing import Phases
from app.problems.wave_problem import Variant, problem_forms, spacetime_problem
from app.spacetime.columns import TimeColumns
from app.spacetime.penalty import FinalTimePenalty, time_shift
from meshes.grading import refined_levels

__all__ = ["PWRSystem", "build_spacetime", "compile_pwr_forms", "release_petsc_garbage",
           "solve_pwr"]


def release_petsc_garbage(comm) -> None:
    """Destroy the PETSc objects Python has let go of (collective).

    petsc4py defers destroying objects on a parallel communicator to this call, so that a
    garbage collection on one rank cannot deadlock the others; without it every run in a
    process (figures, benchmarks, slabs) would keep its factorizations (measured: 57 MB a
    run of 4e4 DOFs).
    """
    PETSc.garbage_cleanup(comm)


def compile_pwr_forms(forms: dict, extra: tuple = ()) -> dict:
    """Compile what a PWR system needs (``a + a_final`` as one matrix), plus ``extra`` keys
    (``a_final`` alone, for a system that also keeps ``a``: :class:`PWRSystem`)."""
    wanted = {"a_system": forms["a"] + forms["a_final"], "a_penalty": forms["a_penalty"],
              "L": forms.get("L"), "L_penalty": forms.get("L_penalty")}
    wanted.update({key: forms[key] for key in extra})
    return compile_forms(wanted)


class PWRSystem:
    """The factored PWR matrix of one space V, with what its right-hand sides need.

    ``bcs`` fixes which DOFs are Dirichlet (their values may change between solves).
    MUMPS factors the natural row order fastest (it pivots; measured 35 % faster than the
    time-shifted order at 4e5 DOFs); the other solvers get the time-shifted order
    (app.spacetime.penalty.time_shift).

    With ``continuation`` the system continues a solution from an earlier slab instead of
    starting from (u0, v0): the final-time rows, which the penalty would take, hold the
    equations of the initial-time test functions instead (the Galerkin equations of the
    whole domain at that vertex), whose missing half is the earlier slab's reaction; see
    :meth:`continued`.

    With ``keep_a`` it keeps the matrix of ``a`` alone as ``a_matrix`` (the slabs' hand-off
    multiplies by it). A continuation and a kept ``a`` come from the one assembly of
    ``a + a_final``, less the facet matrix of ``a_final`` (compiled as an extra key): the
    integral over the cells, the dear part, is assembled once a system.
    """

    def __init__(self, V, forms: dict, bcs: list, columns: TimeColumns, timings: Phases,
                 solver: str = "mumps", petsc_options: dict | None = None,
                 continuation: bool = False, keep_a: bool = False):
        self.V, self.columns = V, columns
        with timings("assemble"):
            A = dolfinx.fem.petsc.assemble_matrix(forms["a_system"])
            A.assemble()
            self.a_matrix = None
            if continuation or keep_a:
                final = dolfinx.fem.petsc.assemble_matrix(forms["a_final"])
                final.assemble()
                a_only = A.copy()
                a_only.axpy(-1.0, final, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
                final.destroy()
                if continuation:
                    A.destroy()
                    A = a_only.copy() if keep_a else a_only
                self.a_matrix = a_only if keep_a else None
        with timings("coupling"):
            self._penalty = penalty = FinalTimePenalty(columns)
            if continuation:
                C = penalty.S.matMult(A)  # the initial-level equations, at the final level
                A.zeroRows(penalty.final_rows, diag=0.0)
            else:
                C = penalty.operator(forms["a_penalty"])
            A.axpy(1.0, C, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            C.destroy()
            local = np.unique(np.concatenate([bc.dof_indices()[0][:bc.dof_indices()[1]]
                                              for bc in bcs] or [np.zeros(0, np.int32)]))
            self._bc_local = local.astype(np.int32)
            bc_global = columns.owned_dofs[local].astype(PETSc.IntType)
            rows = PETSc.IS().createGeneral(columns.owned_dofs.astype(PETSc.IntType),
                                            comm=columns.comm)
            cols = PETSc.IS().createGeneral(bc_global, comm=columns.comm)
            self._lift = A.createSubMatrix(rows, cols)  # the Dirichlet columns, kept
            A.zeroRowsColumns(bc_global, diag=1.0)
            self._shift = None
            if not SOLVERS[solver].pivots:
                self._shift = time_shift(columns, bcs)
                shifted = self._shift.matMult(A)
                A.destroy()
                A = shifted
        with timings("solve"):
            self.solver = LinearSolver(A, solver, petsc_options)
        self.A = A
        # work vectors, reused by every right-hand side of this system
        self._load = create_petsc_vector(V)
        self._values, self._b = A.createVecLeft(), A.createVecLeft()
        self._moved, self._shifted = A.createVecLeft(), A.createVecLeft()
        self._g = self._lift.createVecRight()
        self._final = self.columns.at_level(self.columns.shape[0] - 1)

    def load(self, *compiled_forms) -> PETSc.Vec:
        """The assembled sum of linear forms (None entries skipped), in a reused vector."""
        b = self._load
        with b.localForm() as local:
            local.set(0.0)
        for form in compiled_forms:
            if form is not None:
                dolfinx.fem.petsc.assemble_vector(b, form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        return b

    def continued(self, load: PETSc.Vec, reaction: np.ndarray) -> PETSc.Vec:
        """A continuation load: ``load`` with its final rows replaced by its initial rows plus
        the earlier slab's reaction (a profile over the positions)."""
        self._penalty.S.mult(load, self._moved)
        local, positions, components = self._final
        load.array[local] = self._moved.array_r[local] + reaction[positions, components]
        return load

    def rhs(self, load: PETSc.Vec, bcs: list) -> PETSc.Vec:
        """Right-hand side (a reused vector) for a load and the current Dirichlet values."""
        values, b = self._values, self._b
        values.set(0.0)
        dolfinx.fem.petsc.set_bc(values, bcs)
        self._g.array[:] = values.array_r[self._bc_local]
        self._lift.mult(self._g, b)
        b.aypx(-1.0, load)
        b.array[self._bc_local] = values.array_r[self._bc_local]
        if self._shift is None:
            return b
        self._shift.mult(b, self._shifted)
        return self._shifted

    def destroy(self) -> None:
        """Free the factorization and the matrices now rather than at some collection."""
        self.solver.destroy()
        for obj in (self.A, self.a_matrix, self._lift, self._shift, self._load, self._values,
                    self._b, self._moved, self._shifted, self._g):
            if obj is not None:
                obj.destroy()

    def solve_into(self, b: PETSc.Vec, uh: fem.Function) -> fem.Function:
        """Solve with the kept factor into the Function uh (its ghosts updated)."""
        self.solver.solve(b, petsc_vec(uh))
        uh.x.scatter_forward()
        return uh


def solve_pwr(V, forms: dict, bcs: list, columns: TimeColumns, timings: Phases,
              solver: str = "mumps", petsc_options: dict | None = None) -> fem.Function:
    """Assemble, factor and solve one PWR system with its own data (u0, v0, f, ends).

    ``forms`` are the compiled forms of :func:`compile_pwr_forms`. The system is freed
    before returning: a caller that wants more right-hand sides keeps a :class:`PWRSystem`.
    """
    system = PWRSystem(V, forms, bcs, columns, timings, solver, petsc_options)
    with timings("assemble"):
        b = system.rhs(system.load(forms["L"], forms["L_penalty"]), bcs)
    with timings("solve"):
        uh = system.solve_into(b, fem.Function(V))
    system.destroy()
    return uh


def build_spacetime(values: dict, comm, t_nodes, variant: Variant | None = None,
                    x_nodes=None) -> tuple:
    """Mesh, space, problem, boundary conditions and the DOF grid of one space-time domain.

    Returns (problem, bcs, columns, UFL forms); ``variant`` is a script's own forms and
    problem (None: the wave's); ``x_nodes`` graded vertices in x (1D, --adapt). A
    script's forms are checked (app/problems/user_forms.py), and in every form the mesh's time
    coordinate is the run's time (a slab mesh stands for later slabs:
    :func:`app.problems.user_forms.global_time`).
    """
    variant = variant or Variant()
    problem, node_lines = spacetime_problem(values, comm, t_nodes, variant, x_nodes=x_nodes)
    bcs = problem.boundary_conditions()
    columns = TimeColumns(problem.V, refined_levels(t_nodes, values["degree"]), node_lines)
    return problem, bcs, columns, problem_forms(problem, variant)
