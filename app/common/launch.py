"""How to start N ranks of this machine's MPI: the one mpirun prefix of tests and benchmarks;
and how to end them all when one stops."""

import atexit
import os
import shutil
import sys
import time

from app.common.interrupts import leave_abort_note

__all__ = ["end_other_ranks", "exit_program", "launch_environment", "leave_after_rank_0",
           "mpirun_prefix", "ranks_on_this_machine"]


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


def launch_environment(**extra) -> dict:
    """The environment for a child mpirun: this process's own as it started (``os.environ``,
    with ``extra``), not the C-level one. Once this process has started MPI (an Open MPI
    singleton), the C-level environment holds its OMPI_/PMIX_ variables, and a child mpirun
    that inherits them fails at once with no message."""
    return dict(os.environ, **extra)


def ranks_on_this_machine(comm) -> int:
    """How many ranks of ``comm`` share this machine's memory (collective)."""
    # deferred: loads MPI
    from mpi4py import MPI

    local = comm.Split_type(MPI.COMM_TYPE_SHARED)
    size = local.size
    local.Free()
    return size


def end_other_ranks(code, after_rank_0=False):
    """Under mpirun, end every rank with exit code ``code`` (MPI_Abort): the others may be
    waiting in a collective call. ``after_rank_0`` (every rank is here): rank 0 aborts once
    all have arrived, so that its message is out first. Nothing to do in a serial run."""
    mpi = sys.modules.get("mpi4py.MPI")
    if mpi is None or mpi.COMM_WORLD.size == 1:
        return
    sys.stderr.flush()
    world = mpi.COMM_WORLD
    leave_abort_note()  # the ranks it ends were not interrupted by the user
    if after_rank_0:
        world.barrier()
        if world.rank != 0:
            world.barrier()  # never completes: rank 0's abort ends this rank
    world.Abort(code)


def leave_after_rank_0(seconds=10.0):
    """Under mpirun, hold a rank that ends with an error every rank meets (a bad option, a
    failed solve) until rank 0 has written the one message: mpirun ends the job at the first
    rank that exits non-zero, and would cut rank 0's line. A rank left waiting alone gives
    up after ``seconds``. Nothing to do in a serial run."""
    mpi = sys.modules.get("mpi4py.MPI")
    if mpi is None:
        if int(os.environ.get("OMPI_COMM_WORLD_SIZE", os.environ.get("PMI_SIZE", "1"))) == 1:
            return
        # deferred: loads MPI
        from mpi4py import MPI as mpi
    if mpi.COMM_WORLD.size == 1:
        return
    sys.stderr.flush()
    arrived = mpi.COMM_WORLD.Ibarrier()
    deadline = time.monotonic() + seconds
    while not arrived.Test() and time.monotonic() < deadline:
        time.sleep(0.002)


def exit_program(code):
    """End a program with ``code`` once its work is done and its outputs are in place: the
    exit functions run (the sweeper's goodbye), the streams are flushed, PETSc and MPI are
    finalized as at a normal exit, and then the process ends without Python's teardown of
    the modules, which after DOLFINx is loaded takes 0.1 s of every run (bench/startup.py).
    Before MPI is loaded, or where petsc4py lacks its finalizer, the normal exit."""
    petsc = sys.modules.get("petsc4py.PETSc")
    mpi = sys.modules.get("mpi4py.MPI")
    if mpi is None or petsc is None or not hasattr(petsc, "_finalize"):
        sys.exit(code)
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    petsc._finalize()  # PETSc's own checks and logs at the end of a run, and MPI_Finalize
    if mpi.Is_initialized() and not mpi.Is_finalized():
        mpi.Finalize()
    os._exit(code)
