"""A mistake every rank meets, rank 0 last: ``mpirun -n N python tests/scripts/late_rank_0.py
KIND`` ends through app.inputs.options.run_cli with an InputError (KIND input) or a SolveError
(KIND solve), rank 0 a second after the others, before MPI is started (as a bad option is
found). Its one line must still be out; a rank that leaves before rank 0 got there says so
(Open MPI 4 waits for rank 0 anyway, Open MPI 5 would cut its line)."""

import os
import sys
import time

from app.common.errors import InputError, SolveError
from app.inputs.options import run_cli

RANK_0 = os.environ.get("OMPI_COMM_WORLD_RANK", "0") == "0"


def main(argv):
    if RANK_0:
        time.sleep(1.0)
    if argv[0] == "input":
        raise InputError("length", "rank 0 came last")
    raise SolveError("rank 0 came last")


start = time.monotonic()
code = run_cli("/usr/bin/python3 -m app.late", main, sys.argv[1:])
if not RANK_0 and time.monotonic() - start < 0.9:
    print("a rank left before rank 0 got there", file=sys.stderr)
sys.exit(code)
