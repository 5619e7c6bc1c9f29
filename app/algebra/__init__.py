"""PETSc solves (direct, CG + AMG, PRESB), the Kronecker systems P (x) M + Q (x) K with
the decomposition of their k x k pencil, and the largest frequency of M and K.

May import app.common; not app.inputs, which stands beside it.
"""
