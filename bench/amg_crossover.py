"""Where CG + AMG starts to beat a direct solve per time step: the 2D Q1 Newmark matrix
M + beta dt^2 K (beta = 1/4, dt = the mesh size, a step near the CFL size of explicit
schemes) on the unit square with n x n cells, one rank. Times: the set-up (factorization or
AMG hierarchy) and the median of 10 solves of one right-hand side (app.algebra.solver's
LinearSolver, bare solves as the steppers use them; amg to relative residual 1e-10).

    /usr/bin/python3 bench/amg_crossover.py 64 128 256 512
    SOLVERS=petsc,amg /usr/bin/python3 bench/amg_crossover.py 1024   # some solvers only
"""

import os
import sys
import time

import numpy as np
from mpi4py import MPI

sys.path.insert(0, ".")
from app.algebra.solver import LinearSolver  # noqa: E402


def q1_matrices(n):
    """Q1 mass and stiffness matrices on the unit square, n x n cells (DOLFINx)."""
    import dolfinx.fem.petsc
    import ufl

    from app.common.compat import lagrange_element
    from app.common.jit import compile_forms, function_space
    from app.problems.spatial_mesh import built_in_mesh

    mesh = built_in_mesh(MPI.COMM_SELF, [1.0, 1.0], [n, n])
    V = function_space(mesh, lagrange_element("quadrilateral", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    forms = compile_forms({"m": u * v * ufl.dx, "k": ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx})
    matrices = [dolfinx.fem.petsc.assemble_matrix(forms[key]) for key in ("m", "k")]
    for A in matrices:
        A.assemble()
    return matrices


for n in map(int, sys.argv[1:]):
    E, K = q1_matrices(n)
    E.axpy(0.25 * (1.0 / n) ** 2, K)  # M + beta dt^2 K, dt = h
    b, x = E.createVecLeft(), E.createVecRight()
    b.setRandom()
    row = [f"n = {n}, N = {E.getSize()[0]}"]
    for name in os.environ.get("SOLVERS", "petsc,mumps,amg").split(","):
        start = time.perf_counter()
        solver = LinearSolver(E, name, checked=False)
        setup = time.perf_counter() - start
        bare, times = solver.bare(), []
        for _ in range(10):
            start = time.perf_counter()
            bare(b, x)
            times.append(time.perf_counter() - start)
        extra = f", {solver.iterations[-1]} its" if solver.iterative else ""
        row.append(f"{name}: set-up {setup:.3g} s, solve {np.median(times) * 1e3:.3g} ms{extra}")
        solver.destroy()
    print("; ".join(row), flush=True)
