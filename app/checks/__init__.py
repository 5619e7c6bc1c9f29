"""The guards run before any work (finite data, memory and time, the stability limits, a
script's form frequency) and the growth check after.

May import app.problems and the floors below it; not app.spacetime or app.baselines,
which stand beside it.
"""
