"""Newmark and Gauss-Legendre, the time-stepping baselines, on the same semi-discrete
system as the tensor path.

May import app.problems and the floors below it; not app.spacetime or app.checks, which
stand beside it.
"""
