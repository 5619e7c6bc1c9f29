"""The runs of tests/test_reported_figures.py under mpirun, in one process (one start-up).

``mpirun -n 2 python -m tests.scripts.reported_figures OUT``: each run of RUNS writes
OUT/NAME.json and OUT/NAME.csv; OUT/peaks.json holds every rank's peak memory (VmHWM, MB)
just before and just after each run, for the test of the reported peak memory.
"""

import json
import sys
from pathlib import Path

from mpi4py import MPI

from app.common.timing import peak_rss_mb
from tests.figures_reference import RUNS, run_case

comm = MPI.COMM_WORLD
out, peaks = Path(sys.argv[1]), {}
for name, argv in RUNS:
    before = comm.allgather(peak_rss_mb())
    run_case(out, name, *argv, read=False)
    peaks[name] = {"before": before, "after": comm.allgather(peak_rss_mb())}
if comm.rank == 0:
    (out / "peaks.json").write_text(json.dumps(peaks))
