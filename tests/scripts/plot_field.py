"""The snapshots a wave run's --plot would draw, saved as numpy arrays (no picture).

Run serially or under mpirun: ``python tests/scripts/plot_field.py OUT.npz WAVE-OPTIONS...``;
rank 0 saves ``t`` and ``field`` (the gathered plot_field) to OUT.npz.
"""

import sys
import tempfile
from pathlib import Path

import numpy as np
from mpi4py import MPI

from app.wave import execute

out, options = sys.argv[1], sys.argv[2:]
folder = MPI.COMM_WORLD.bcast(tempfile.mkdtemp() if MPI.COMM_WORLD.rank == 0 else None)
values, result = execute([*options, "--plot", str(Path(folder) / "u.png"), "--quiet"])
result.files.discard()
if MPI.COMM_WORLD.rank == 0:
    t, field = result.plot_field
    np.savez(out, t=t, field=field)
    Path(folder).rmdir()
