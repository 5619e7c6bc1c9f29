"""What is solved: the wave problem's data and forms, the spatial domain, exact solutions,
the semi-discrete M, C, K, the stepping loop, the result type, probes and energy, a
script's own forms.

May import app.io and the floors below it, meshes and forms.
"""
