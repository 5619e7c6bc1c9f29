"""Iterative spatial solves that scale: CG with algebraic multigrid for the real shifted
systems ``M + mu K`` (symmetric positive definite for mu >= 0), and for a complex pair's real
2N x 2N block system FGMRES preconditioned by PRESB (DESIGN.md section 7).

A pair ``a +- ib`` of the time pencil gives, in the interleaved (DOF-major) unknowns of
app/baselines/gauss.py's ``kron_matrix``, the system ``G = [[A, s E], [-s E, A]]`` with ``A = M + a
K``, ``E = |b| K`` and ``s`` the sign of b. It is ``D S D`` (``D = diag(I, s I)``) for
``S = [[A, -E], [E, A]]``, whose PRESB preconditioner (Axelsson, Neytcheva)
``P = [[A, -E], [E, A + 2E]]`` is applied by two solves with ``A + E = M + (a + |b|) K``::

    h = (A + E)^-1 (f - s g),  y = (A + E)^-1 (s g + E h),  P_G^-1 (f, g) = (h + y, s y),

(P_G = D P D), each of them CG + AMG; the preconditioned spectrum lies in [1/2, 1], so the
outer iteration count does not grow with the mesh.

A system close to the mass matrix (the short penalized first element's: ``M + mu h^2 K``
with ``mu h^2 w_max^2`` of order 1 or less) takes no hierarchy and no factor: Jacobi's
scaling leaves M's condition number bounded under refinement, and CG (GMRES for a pair's
block system) converges in tens of iterations (:func:`jacobi_ksp`; 57 to 1e-14 for 3D Q2).
"""

import time

import numpy as np
from petsc4py import PETSc

from app.common.compat import amg_package
from app.common.errors import SolveError

__all__ = ["INNER_RTOL", "JACOBI_ITERATIONS", "PRESB", "amg_ksp", "jacobi_ksp", "krylov"]

INNER_RTOL = 1e-6  # PRESB's inner CG solves (FGMRES takes inexact ones)
MAX_ITERATIONS = 1000
JACOBI_ITERATIONS = 300  # beyond them a system is no longer close to M: it is factored
JACOBI_RESTART = 60  # GMRES's Krylov vectors at most (a 2N vector each; 35 iterations used)


def _krylov_settings(ksp, kind, rtol, max_it=MAX_ITERATIONS):
    """The Krylov method, its stopping test on the true (unpreconditioned) relative
    residual, and no initial guess."""
    ksp.setType(kind)
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED if kind == "cg"
                    else PETSc.KSP.NormType.DEFAULT)
    ksp.setTolerances(rtol=rtol, atol=0.0, max_it=max_it)
    ksp.setInitialGuessNonzero(False)


def amg_ksp(A: PETSc.Mat, rtol: float) -> PETSc.KSP:
    """CG preconditioned by AMG for the SPD matrix A, its hierarchy set up here (once)."""
    ksp = PETSc.KSP().create(A.getComm())
    ksp.setOperators(A)
    _krylov_settings(ksp, "cg", rtol)
    pc = ksp.getPC()
    pc.setType(amg_package())
    if pc.getType() == "hypre":
        pc.setHYPREType("boomeramg")
    ksp.setUp()
    return ksp


class PRESB:
    """The PRESB preconditioner of a pair's block system (a PCSHELL context): ``block`` the
    pair's 2 x 2 time block ``[[a, b], [-b, a]]``, M and K the spatial matrices, ``fixed``
    the global Dirichlet DOFs (identity rows in the block system, kept so here).
    ``inner`` counts the inner CG iterations."""

    def __init__(self, M, K, block, fixed, inner_rtol=INNER_RTOL):
        start = time.perf_counter()
        a, b = (block[0, 0] + block[1, 1]) / 2, (block[0, 1] - block[1, 0]) / 2
        self.sign = 1.0 if b > 0 else -1.0
        structure = PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN
        self.shifted = M.copy()
        self.shifted.axpy(a + abs(b), K, structure=structure)  # A + E = M + (a + |b|) K
        self.E = K.copy()
        self.E.scale(abs(b))
        if M.getComm().tompi4py().allreduce(len(fixed)):
            self.shifted.zeroRowsColumns(fixed, diag=1.0)
            self.E.zeroRowsColumns(fixed, diag=0.0)
        self.ksp = amg_ksp(self.shifted, inner_rtol)
        self.f, self.h, self.y = (self.shifted.createVecLeft() for _ in range(3))
        self.inner, self.setup_s = 0, time.perf_counter() - start

    def _inner(self, b, x):
        self.ksp.solve(b, x)
        if self.ksp.getConvergedReason() < 0:
            raise SolveError("PRESB's inner CG solve did not converge")
        self.inner += self.ksp.getIterationNumber()

    def apply(self, pc, x, y):
        """y = P_G^-1 x (module docstring), x and y interleaved 2N vectors."""
        s, f, h, w = self.sign, self.f, self.h, self.y
        xa = x.array_r
        f.array[:] = xa[0::2] - s * xa[1::2]
        self._inner(f, h)                       # h = (A + E)^-1 (f - s g)
        self.E.mult(h, f)
        f.array[:] += s * xa[1::2]
        self._inner(f, w)                       # y = (A + E)^-1 (s g + E h)
        out = y.array
        out[0::2] = h.array_r + w.array_r
        out[1::2] = s * w.array_r

    def release(self):
        """Free the inner solver and matrices (not ``destroy``: PETSc calls a Python PC
        context's destroy(pc) itself when the outer KSP goes)."""
        self.ksp.destroy()
        for item in (self.shifted, self.E, self.f, self.h, self.y):
            item.destroy()


def krylov(A: PETSc.Mat, rtol: float, presb: PRESB | None = None):
    """(KSP, set-up seconds): CG + AMG on A, or with ``presb`` FGMRES on the pair's block
    system A preconditioned by it (its inner hierarchy set up when it was made)."""
    start = time.perf_counter()
    if presb is None:
        ksp = amg_ksp(A, rtol)
    else:
        ksp = PETSc.KSP().create(A.getComm())
        ksp.setOperators(A)
        _krylov_settings(ksp, "fgmres", rtol)
        ksp.setGMRESRestart(100)
        pc = ksp.getPC()
        pc.setType("python")
        pc.setPythonContext(presb)
        ksp.setUp()
    return ksp, time.perf_counter() - start + (presb.setup_s if presb else 0.0)


def jacobi_ksp(A: PETSc.Mat, rtol: float, symmetric: bool) -> tuple:
    """(KSP, set-up seconds): CG (GMRES unless ``symmetric``) preconditioned by A's
    diagonal, for a system close to the mass matrix, at most JACOBI_ITERATIONS iterations."""
    start = time.perf_counter()
    ksp = PETSc.KSP().create(A.getComm())
    ksp.setOperators(A)
    _krylov_settings(ksp, "cg" if symmetric else "gmres", rtol, JACOBI_ITERATIONS)
    if not symmetric:
        ksp.setGMRESRestart(JACOBI_RESTART)
    ksp.getPC().setType("jacobi")
    ksp.setUp()
    return ksp, time.perf_counter() - start


def relative_residual(A, b, x, residual) -> float:
    """||b - A x||_2 / ||b||_2 (0 for b = 0 solved by x = 0); leaves b - A x in residual."""
    A.mult(x, residual)
    residual.aypx(-1.0, b)
    norm_b = b.norm()
    r = residual.norm()
    return r / norm_b if norm_b > 0 else float(r)


def iteration_summary(counts) -> dict:
    """Total and largest count of a list (for the JSON)."""
    counts = np.asarray(counts, dtype=int)
    return {"total": int(counts.sum()), "max": int(counts.max(initial=0)),
            "solves": int(len(counts))}
