"""PWR time finite elements on DOLFINx: the doors (``python -m app.wave``, ``app.oscillator``,
``app.figures``; ``app.wave.solve``, ``app.integrator.PWRIntegrator``) over a package per layer.

The doors may import every layer; the layers, bottom to top, are common; inputs and algebra;
io; problems; spacetime, baselines and checks; tensor; adapt; cli (docs/development.md).
"""
