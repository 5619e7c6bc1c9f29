"""PWR on a space-time (or time-only) mesh: DOF columns, the penalty, the system, the
nodal grid, the slab map, the whole domain at once, slabs, the ODE.

May import app.problems and the floors below it; not app.baselines or app.checks, which
stand beside it.
"""
