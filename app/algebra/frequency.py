"""The largest frequency of a semi-discrete system ``M u'' + K u = 0`` from its assembled
matrices: the stability guard of the Python integrator, whose forms are anyone's.

``w_max^2`` is the largest eigenvalue of ``K x = lambda M x``, found by Lanczos in the M
inner product (each step one mat-vec with K and one solve with M, by CG and Jacobi: a
mass matrix is well conditioned) with full reorthogonalization. The largest Ritz value
approaches lambda_max from below; the run stops when its residual ``|K y - theta M y|``
(in the M^-1 norm) is below ``TOLERANCE`` theta, and the bound returned is the Ritz value
raised by that residual (some eigenvalue lies within it of theta), so that it is not
below the extreme eigenvalue it converged to. Dirichlet DOFs are not eliminated: the free
system's largest frequency bounds the constrained one's (interlacing).
"""

import numpy as np
from petsc4py import PETSc

from app.common.errors import SolveError

__all__ = ["largest_frequency"]

TOLERANCE = 1e-6  # the largest Ritz pair's residual, relative to its value
MAX_STEPS = 80
MASS_RTOL = 1e-12


def _mass_solver(M):
    ksp = PETSc.KSP().create(M.getComm())
    ksp.setOperators(M)
    ksp.setType("cg")
    ksp.getPC().setType("jacobi")
    ksp.setTolerances(rtol=MASS_RTOL, max_it=10000)
    ksp.setOptionsPrefix("pwr_frequency_")
    return ksp


def largest_frequency(M, K, steps=MAX_STEPS) -> float:
    """An upper estimate of sqrt(lambda_max(K, M)) (collective); see the module's text."""
    comm = M.getComm().tompi4py()

    def dot(a, b):
        return comm.allreduce(float(np.dot(a, b)))

    ksp = _mass_solver(M)
    q, w, z = M.createVecRight(), M.createVecRight(), M.createVecRight()
    basis, mass_basis, alphas, betas = [], [], [], []
    q.array[:] = np.random.default_rng(comm.rank).standard_normal(q.getLocalSize())
    M.mult(q, w)
    q.scale(1.0 / np.sqrt(q.dot(w)))
    try:
        for _ in range(min(steps, q.getSize())):
            M.mult(q, w)
            basis.append(q.array_r.copy())
            mass_basis.append(w.array_r.copy())
            K.mult(q, w)
            alphas.append(q.dot(w))                   # q_j' K q_j
            ksp.solve(w, z)                           # z = M^-1 K q_j
            if ksp.getConvergedReason() < 0:
                raise SolveError("the mass matrix is not positive definite: the stability "
                                 "guard finds no frequency (allow_unstable=True steps "
                                 "without it)")
            r = z.array_r.copy()
            for _ in range(2):                        # full reorthogonalization, twice
                for vector, mass_vector in zip(basis, mass_basis):
                    r -= vector * dot(mass_vector, r)
            q.array[:] = r
            M.mult(q, w)
            beta = float(np.sqrt(max(q.dot(w), 0.0)))
            T = np.diag(alphas) + np.diag(betas, 1) + np.diag(betas, -1)
            values, vectors = np.linalg.eigh(T)
            theta, residual = values[-1], beta * abs(vectors[-1, -1])  # |A y - theta y|_M
            if residual <= TOLERANCE * abs(theta) or beta <= 1e-14 * abs(theta):
                break
            betas.append(beta)
            q.scale(1.0 / beta)
        return float(np.sqrt(max(theta + residual, 0.0)))
    finally:
        ksp.destroy()
        for vector in (q, w, z):
            vector.destroy()
