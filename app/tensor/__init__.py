"""PWR on the semi-discrete system, one element after another, decoupled through the
element's time pencil; its wave run; the integrator for a user's own forms.

May import app.spacetime, app.baselines, app.checks and the floors below them (it takes
spacetime's NodalGrid, which its level grid extends).
"""
