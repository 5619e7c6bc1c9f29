"""Ranks in time x space: the world split into time groups, and the exchanges a window
needs across them.

``--time-ranks P_t`` splits the P ranks into P_t groups of P / P_t consecutive ranks. Each
group builds the spatial mesh, the matrices and the solvers on its own communicator
(``space``), so that the groups hold the same DOFs in the same order, rank by rank; the
ranks of one space rank across the groups form ``time``, over which a window's elements
and its Fourier modes are shared out (app/tensor/window.py). Group 0 runs the program as a
sequential run on its space communicator would (the elements outside windows, every
output); the other groups, the workers, take part in the windows only.
"""

from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

from app.common.errors import SolveError

__all__ = ["TimeGroups", "alltoall_blocks", "check_same_space", "mode_owners", "share",
           "split_ranks"]


@dataclass
class TimeGroups:
    """The communicators of a run: ``world``, this group's ``space`` and this space rank's
    ``time``; ``index`` is the group's number (0: the one that writes) of ``count``."""

    world: MPI.Comm
    space: MPI.Comm
    time: MPI.Comm
    index: int
    count: int

    @property
    def worker(self) -> bool:
        return self.index > 0


def split_ranks(world: MPI.Comm, time_ranks: int) -> TimeGroups:
    """The groups of ``time_ranks`` (which divides the world's size: checked before)."""
    if time_ranks == 1:
        return TimeGroups(world, world, MPI.COMM_SELF, 0, 1)
    per_group = world.size // time_ranks
    index = world.rank // per_group
    space = world.Split(index, world.rank)
    time = world.Split(world.rank % per_group, world.rank)
    return TimeGroups(world, space, time, index, time_ranks)


def share(total: int, parts: int, which: int) -> range:
    """The ``which``-th of ``parts`` nearly equal consecutive ranges of range(total)."""
    bounds = np.linspace(0, total, parts + 1).round().astype(int)
    return range(bounds[which], bounds[which + 1])


def mode_owners(size: int, groups: int) -> np.ndarray:
    """The group that solves each of the W // 2 + 1 modes of a window of ``size``: the
    largest cost first to the least loaded group, a real mode (0, and W / 2 for an even W:
    k solves of N) costing half a complex one (k of 2N)."""
    count = size // 2 + 1
    cost = np.ones(count)
    cost[0] = 0.5
    if size % 2 == 0:
        cost[-1] = 0.5
    owners, load = np.empty(count, dtype=int), np.zeros(groups)
    for m in sorted(range(count), key=lambda m: (-cost[m], m)):
        owners[m] = int(np.argmin(load))
        load[owners[m]] += cost[m]
    return owners


def alltoall_blocks(comm: MPI.Comm, blocks: list) -> list:
    """Send ``blocks[q]`` (a float64 or complex128 array) to rank q of ``comm``; returns
    the flat float64 arrays received, one from each rank (complex data as pairs)."""
    if comm.size == 1:
        return [np.ascontiguousarray(blocks[0]).view(np.float64).ravel()]
    flat = [np.ascontiguousarray(block).view(np.float64).ravel() for block in blocks]
    counts = np.array([part.size for part in flat], dtype=np.int64)
    received = np.empty(comm.size, dtype=np.int64)
    comm.Alltoall(counts, received)
    send, recv = np.concatenate(flat), np.empty(int(received.sum()))
    displacements = np.concatenate([[0], np.cumsum(counts)[:-1]])
    arrived = np.concatenate([[0], np.cumsum(received)[:-1]])
    comm.Alltoallv([send, (counts, displacements), MPI.DOUBLE],
                   [recv, (received, arrived), MPI.DOUBLE])
    return np.split(recv, np.cumsum(received)[:-1])


def check_same_space(groups: TimeGroups, ownership: tuple, coordinates: np.ndarray) -> None:
    """Refuse a run whose groups did not partition the spatial mesh alike (the exchanges
    pair DOFs by their position on each rank): same ownership range and DOF positions
    across ``time`` (collective)."""
    mine = (tuple(int(i) for i in ownership), np.round(np.asarray(coordinates, dtype=float),
                                                      12).tobytes())
    found = groups.time.allgather(mine)
    same = all(item == found[0] for item in found)
    if not groups.world.allreduce(same, op=MPI.LAND):
        raise SolveError("the time groups partitioned the spatial mesh differently, so their "
                         "DOFs do not pair up: run with --time-ranks 1 or with one rank in "
                         "space")
