"""How to start N ranks of this machine's MPI: the one mpirun prefix of tests and benchmarks."""

import os
import shutil

__all__ = ["mpirun_prefix", "ranks_on_this_machine"]


def mpirun_prefix(ranks: int) -> list[str]:
    """The words that start ``ranks`` processes: Open MPI's mpirun, as root or not.

    Open MPI refuses root without ``--allow-run-as-root``; ``--oversubscribe`` lets a test
    or a benchmark ask for more ranks than the machine has cores.
    """
    mpirun = shutil.which("mpirun")
    if mpirun is None:
        raise FileNotFoundError("mpirun is not installed (make setup installs openmpi-bin)")
    words = [mpirun, "-n", str(ranks), "--oversubscribe"]
    if os.geteuid() == 0:
        words.append("--allow-run-as-root")
    return words


def ranks_on_this_machine(comm) -> int:
    """How many ranks of ``comm`` share this machine's memory (collective)."""
    from mpi4py import MPI

    local = comm.Split_type(MPI.COMM_TYPE_SHARED)
    size = local.size
    local.Free()
    return size
