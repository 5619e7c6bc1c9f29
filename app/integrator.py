"""``from app.integrator import PWRIntegrator``: PWR in time for a user's own DOLFINx forms.

The integrator itself is app/tensor/integrator.py (it steps the tensor engine); this door
holds the name that scripts import (README.md, docs/api.md).
"""

from app.tensor.integrator import PWRIntegrator

__all__ = ["PWRIntegrator"]
