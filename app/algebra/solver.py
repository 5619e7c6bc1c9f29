"""Direct, iterative (CG + AMG, app/algebra/amg.py) or user-chosen PETSc solves that refuse to
return a wrong answer silently."""

import io
import os
import re
import sys
import tempfile
from contextlib import contextmanager

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.algebra.amg import iteration_summary, jacobi_ksp, krylov, relative_residual
from app.common.errors import InputError, SolveError

__all__ = ["AMG_FROM", "SOLVERS", "Direct", "LinearSolver", "choose_solver", "row_abs_bound",
           "solver_report"]


class Direct:
    """A direct solver: its PETSc factor package, whether it runs on several ranks, whether
    it pivots during the factorization (MUMPS does; SuperLU_dist pivots statically, PETSc's
    own LU not at all), and the options it starts from."""

    def __init__(self, package, parallel, pivots, options=None):
        self.package, self.parallel, self.pivots = package, parallel, pivots
        self.options = options or {}


# MUMPS on PWR systems delays many pivots: ICNTL(14) = 100 gives it 100 % more workspace than
# its analysis estimates (MUMPS's own default is 20 %); a retry doubles that percentage.
SOLVERS = {"mumps": Direct("mumps", True, True, {"mat_mumps_icntl_14": "100"}),
           "superlu_dist": Direct("superlu_dist", True, False),
           "petsc": Direct("petsc", False, False),
           "amg": Direct(None, True, False)}  # iterative: CG + AMG or PRESB (app/algebra/amg.py)
_WORKSPACE_ERRORS = (-8, -9)  # MUMPS INFOG(1): integer or real workspace too small
_ARGUMENT_ERRORS = range(60, 70)  # PETSc's PETSC_ERR_ARG_*: a bad argument, not a bad matrix


AMG_FROM = 250_000  # spatial DOFs from which time stepping takes CG + AMG (docs/solvers.md)
MUMPS_3D_FROM = 2_000  # 3D spatial DOFs from which MUMPS's factor beats PETSc's on one rank


def choose_solver(name: str | None, ranks: int, stepping: bool = False,
                  size: int = 0, dimension: int = 1) -> str:
    """The solver a run uses: the one asked for, else MUMPS, or for the many small solves of
    time stepping on one rank PETSc's own LU (~3-7 us a solve against ~100 us for MUMPS),
    but MUMPS in 3D from :data:`MUMPS_3D_FROM` spatial DOFs (PETSc's factors fill 4-10 times
    slower there: docs/solvers.md), and for time stepping on ``size`` >= :data:`AMG_FROM`
    spatial DOFs CG + AMG."""
    if name is not None:
        return name
    if stepping and size >= AMG_FROM:
        return "amg"
    if stepping and ranks == 1:
        return "mumps" if dimension == 3 and size >= MUMPS_3D_FROM else "petsc"
    return "mumps"


class LinearSolver:
    """KSP for one matrix, factored once and reused for every right-hand side.

    ``solver`` names a direct solver from SOLVERS; ``options`` are extra PETSc options
    (``{"ksp_type": "gmres", "pc_type": "ilu"}``) applied on top, so any PETSc solver can be
    tried. Every answer is checked: converged, finite, and a componentwise backward error
    ``max_i |b - A x|_i / (sum_j |A_ij| max|x| + |b_i|)`` below ``tolerance``. A small eps
    and a tiny first element scale rows by 1e16 and more; where the factorization loses
    digits to that, up to ``refinements`` steps of iterative refinement win them back.
    Should MUMPS run out of workspace, the factorization is retried with more.

    ``lines`` (app/algebra/separable.py: a product grid's :class:`SeparableLines`) take the
    factor's place, with the same checks (``row_abs``: the rows' absolute sums of an A that
    is only applied). ``solver="amg"`` is iterative (app/algebra/amg.py): CG + AMG on A,
    or with ``presb`` (a pair's block system) FGMRES preconditioned by it, set up once;
    ``"jacobi"`` CG (GMRES for a nonsymmetric A) + Jacobi, for a system close to the mass
    matrix. Their answers are accepted on the relative residual ``||b - A x|| / ||b||``
    below ``rtol``, through the same checks, and ``iterations`` keeps the count of every
    solve.
    """

    _count = 0

    def __init__(self, A, solver="mumps", options=None, tolerance=1e-8, refinements=3,
                 checked=True, rtol=1e-10, presb=None, lines=None, row_abs=None):
        comm = A.getComm().tompi4py()
        direct = SOLVERS["amg" if solver == "jacobi" else solver]  # jacobi: not a user's choice
        if comm.size > 1 and not direct.parallel:
            raise SolveError(f"solver {solver!r} runs on one process only; use mumps or "
                             "superlu_dist under mpirun")
        self.A, self.tolerance, self.refinements = A, tolerance, refinements
        self.comm, self.checked, self._residual, self._factored = comm, checked, None, None
        self.iterative, self.iterations, self.presb, self.setup_s = False, [], presb, 0.0
        self.lines = lines
        if lines is not None:  # a product grid's lines in place of a factor of A
            self._row_abs, self.ksp = _row_abs_sums(A) if row_abs is None else row_abs, None
            return
        if solver in ("amg", "jacobi"):  # answers checked on the relative residual
            self.iterative, self.tolerance = True, rtol
            self.ksp, self.setup_s = krylov(A, rtol, presb) if solver == "amg" else \
                jacobi_ksp(A, rtol, symmetric=A.getType() != "python" and A.isSymmetric(0.0))
            return
        self._row_abs = _row_abs_sums(A)
        settings = {**direct.options, **(options or {})}
        for _ in range(4):
            self.ksp = self._factor(direct.package, settings, set(options or {}))
            failure = self._mumps_failure() if direct.package == "mumps" else 0
            if failure not in _WORKSPACE_ERRORS or "mat_mumps_icntl_14" in (options or {}):
                break
            self.ksp.destroy()
            settings["mat_mumps_icntl_14"] = str(2 * int(settings["mat_mumps_icntl_14"]))
        if failure == -10:
            raise SolveError("the matrix is singular (MUMPS error -10)")
        if failure < 0:
            hint = {-13: ": out of memory", -8: ": raise mat_mumps_icntl_14",
                    -9: ": raise mat_mumps_icntl_14"}.get(failure, "")
            raise SolveError(f"the factorization failed (MUMPS error {failure}{hint})")

    def _factor(self, package, settings, given=frozenset()):
        """A KSP whose PC is the LU factorization of A with the given options.

        The user's options (``given``) are checked: a value PETSc cannot read, or a name no
        object of this solver reads, is the user's mistake (InputError naming it).
        """
        LinearSolver._count += 1
        prefix = f"pwr{LinearSolver._count}_"
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(self.A)
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType(package)
        petsc_options = PETSc.Options()
        for key, value in settings.items():
            petsc_options[prefix + key] = value
        try:
            with _names_read(prefix, self.comm, watch=bool(given)) as read:
                try:
                    ksp.setFromOptions()
                except PETSc.Error as err:
                    raise InputError("petsc_option", f"PETSc cannot use {_pairs(given, settings)}"
                                                     f" (PETSc error {err.ierr})") from None
                try:
                    ksp.setUp()  # the factorization, which reads the factor's options
                except PETSc.Error as err:
                    if given and err.ierr in _ARGUMENT_ERRORS:  # a value PETSc cannot read
                        raise InputError("petsc_option", f"PETSc cannot use "
                                                         f"{_pairs(given, settings)} (PETSc "
                                                         f"error {err.ierr})") from None
                    raise SolveError(f"factorization with {package} failed (PETSc error "
                                     f"{err.ierr}): the system is singular or the solver ran "
                                     "out of memory") from None
                if given:  # options read at solve time too (reports after a solve)
                    zero, x = self.A.createVecLeft(), self.A.createVecRight()
                    ksp.solve(zero, x)
                    zero.destroy(), x.destroy()
        finally:
            for key in settings:
                petsc_options.delValue(prefix + key)
        unused = sorted(given - read) if given else []
        if unused:
            ksp.destroy()
            raise InputError("petsc_option", f"no PETSc object of this solver reads "
                                             f"{', '.join(unused)}")
        return ksp

    def _mumps_failure(self):
        """MUMPS's INFOG(1) after the factorization (0 when it went well)."""
        pc = self.ksp.getPC()
        if pc.getType() != "lu" or pc.getFactorSolverType() != "mumps":
            return 0
        factor = pc.getFactorMatrix()
        info = int(factor.getMumpsInfog(1))
        factor.destroy()  # this reference only; the PC keeps the factor
        return info

    def solve(self, b: PETSc.Vec, x: PETSc.Vec) -> float | None:
        """Solve A x = b into x, or raise SolveError; returns the backward error.

        An unchecked solver (``checked=False``, for the many small solves of time stepping,
        whose caller checks the end result) only solves.
        """
        if not self.checked:
            (self._substitute if self.iterative else self.bare())(b, x)
            return None
        residual, correction = b.duplicate(), x.duplicate()
        self._substitute(b, x)
        error = self._error(b, x, residual)
        for _ in range(self.refinements):
            if error <= self.tolerance:
                break
            self._substitute(residual, correction)
            x.axpy(1.0, correction)
            error = self._error(b, x, residual)
        residual.destroy(), correction.destroy()
        if not error <= self.tolerance:
            measure = "relative residual" if self.iterative else "backward error"
            raise SolveError(f"the solution does not satisfy the system: {measure} "
                             f"{error:.2e} > {self.tolerance:.0e}")
        return error

    def _error(self, b, x, residual) -> float:
        """What an answer is accepted on: the relative residual ||b - A x|| / ||b|| of an
        iterative solve, the componentwise backward error of a direct one."""
        if self.iterative:
            return relative_residual(self.A, b, x, residual)
        return self._backward_error(b, x, residual)

    def _substitute(self, b, x):
        """One forward/back substitution with the factor (or one Krylov solve, its
        iterations counted), checked for failure and NaN."""
        try:
            (self.ksp or self.lines).solve(b, x)
        except PETSc.Error as err:
            raise SolveError(f"the linear solve failed (PETSc error {err.ierr})") from None
        reason = self.ksp.getConvergedReason() if self.ksp else 0
        if self.iterative:
            self.iterations.append(self.ksp.getIterationNumber())
        if reason < 0:
            names = {v: k for k, v in vars(PETSc.KSP.ConvergedReason).items()
                     if isinstance(v, int)}
            raise SolveError(f"the linear solver stopped with {names.get(reason, reason)}"
                             + (": the factorization failed, the system is singular"
                                if names.get(reason) == "DIVERGED_PC_FAILED" else ""))
        finite = self.comm.allreduce(bool(np.all(np.isfinite(x.array_r))), op=MPI.LAND)
        if not finite:
            raise SolveError("the solution has NaN or infinite entries")

    def bare(self):
        """The bare solve ``(b, x) -> x = A^-1 b`` for unchecked inner loops, whose caller
        checks the answers: the factor's own substitution (MatSolve) for a direct solve,
        which skips KSPSolve's bookkeeping (measured 1-2 us a call), else KSPSolve; on a
        product grid its lines' solve (app/algebra/separable.py)."""
        if self.lines is not None:
            return self.lines.solve
        pc = self.ksp.getPC()
        if self.ksp.getType() == "preonly" and pc.getType() == "lu":
            self._factored = pc.getFactorMatrix()
            return self._factored.solve
        if self.iterative:
            return self._substitute  # the iteration stopped short is an error, counted
        return self.ksp.solve

    def backward_error(self, b, x) -> float:
        """Componentwise backward error of x for A x = b (the relative residual for amg;
        collective; a reused work vector)."""
        if self._residual is None:
            self._residual = b.duplicate()
        return self._error(b, x, self._residual)

    def _backward_error(self, b, x, residual):
        """Componentwise backward error of x; leaves b - A x in ``residual``."""
        self.A.mult(x, residual)
        residual.aypx(-1.0, b)
        r = np.abs(residual.array_r)
        scale = self._row_abs * x.norm(PETSc.NormType.NORM_INFINITY) + np.abs(b.array_r)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(scale > 0, r / scale, r)
        return self.comm.allreduce(ratio.max(initial=0.0), op=MPI.MAX)

    def destroy(self) -> None:
        if self._factored is not None:  # bare()'s reference to the factor: else it stays
            self._factored.destroy()
            self._factored = None
        (self.ksp or self.lines).destroy()
        if self.presb is not None:
            self.presb.release()
        if self._residual is not None:
            self._residual.destroy()


def solver_report(solvers) -> dict:
    """The JSON keys of a run's solves: ``separable``, whether a system was solved on a
    product grid (app/algebra/separable.py); for iterative ones the iterations of
    every solve (total, max, count; PRESB's inner CG iterations apart) and the set-up
    seconds of the AMG hierarchies, summed over the solvers (the slowest rank's;
    collective)."""
    made = [s for s in solvers if s is not None]
    separable = {"separable": any(s.lines is not None for s in made)}
    iterative = [s for s in made if s.iterative]
    if not iterative:
        return separable
    counts = [n for s in iterative for n in s.iterations]
    report = {**separable, "solver_iterations": iteration_summary(counts),
              "solver_setup_s": iterative[0].comm.allreduce(sum(s.setup_s for s in iterative),
                                                            op=MPI.MAX)}
    inner = [s.presb.inner for s in iterative if s.presb is not None]
    if inner:
        report["solver_inner_iterations"] = int(sum(inner))
    return report


def _pairs(keys, settings):
    return ", ".join(f"{key}={settings[key]}" for key in sorted(keys)) or "the options"


@contextmanager
def _names_read(prefix, comm, watch):
    """The option names (without ``prefix``) that PETSc reads in the body, on every rank.

    PETSc's -help lists each option as an object reads it; its text is caught from the
    standard output of the process (rank 0 prints it; through Python's sys.stdout where
    petsc4py routes PETSc's printing, or straight to file descriptor 1) and parsed.
    Without ``watch`` nothing is caught and the set stays empty.
    """
    names = set()
    if not watch:
        yield names
        return
    options = PETSc.Options()
    options["help"] = ""
    sys.stdout.flush()
    saved, caught, python = os.dup(1), tempfile.TemporaryFile(), io.StringIO()
    os.dup2(caught.fileno(), 1)
    sys.stdout, stdout = python, sys.stdout
    try:
        yield names
    finally:
        sys.stdout = stdout
        os.dup2(saved, 1)
        os.close(saved)
        options.delValue("help")
        caught.seek(0)
        text = caught.read().decode(errors="replace") + python.getvalue()
        caught.close()
        found = set(re.findall(rf"-{re.escape(prefix)}([A-Za-z0-9_]+)", text))
        names.update(comm.bcast(found, root=0))


def row_abs_bound(M: PETSc.Mat, K: PETSc.Mat, block: np.ndarray, fixed_local) -> np.ndarray:
    """An upper bound of the row sums of |I (x) M + block (x) K| (levels interleaved, rows of
    the fixed DOFs 1): the backward error's scale for an operator that is only applied."""
    sums = _row_abs_sums(M)[:, None] + _row_abs_sums(K)[:, None] * \
        np.abs(block).sum(axis=1)[None, :]
    sums[np.asarray(fixed_local, dtype=np.int64)] = 1.0
    return sums.reshape(-1)


def _row_abs_sums(A):
    """Sum of |A_ij| over each locally owned row."""
    indptr, _, values = A.getValuesCSR()
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    return np.bincount(rows, weights=np.abs(values), minlength=len(indptr) - 1)
