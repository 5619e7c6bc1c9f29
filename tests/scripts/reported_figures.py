"""The runs of tests/test_reported_figures.py under mpirun, in one process (one start-up).

``mpirun -n 2 python -m tests.scripts.reported_figures OUT``: each run of RUNS writes
OUT/NAME.json and OUT/NAME.csv; OUT/peaks.json holds every rank's peak memory (VmHWM, MB)
just before and just after each run, for the test of the reported peak memory.
"""

import json
import sys
from pathlib import Path

from mpi4py import MPI

from app.oscillator import main as oscillator
from app.timing import peak_rss_mb
from app.wave import main as wave
from tests.figures_reference import RUNS

comm = MPI.COMM_WORLD
out, peaks = Path(sys.argv[1]), {}
for name, (program, *argv) in RUNS:
    before = comm.allgather(peak_rss_mb())
    run, table = (oscillator, "--csv") if program == "oscillator" else (wave, "--final-csv")
    assert run([*map(str, argv), "--json", str(out / f"{name}.json"), table,
                str(out / f"{name}.csv"), "--quiet"]) == 0
    peaks[name] = {"before": before, "after": comm.allgather(peak_rss_mb())}
if comm.rank == 0:
    (out / "peaks.json").write_text(json.dumps(peaks))
