"""PETSc solves (direct, CG + AMG, PRESB) and the Kronecker systems P (x) M + Q (x) K with
the decomposition of their k x k pencil.

May import app.common; not app.inputs, which stands beside it.
"""
