"""Wall time per phase of a run, echoed on rank 0 as each phase ends; the run's warnings."""

import os
import resource
import sys
import time
from contextlib import contextmanager

# "PHASE:FILE[:SECONDS]" (tests/test_signals.py): the run makes FILE the first time it enters
# PHASE and waits there SECONDS (60), so that a test can send a signal in a phase of its
# choosing (with 0, in the phase's own work).
PAUSE = "PWR_PAUSE_IN"
# "PHASE:RANK:FILE" (tests/test_output_faults.py): rank RANK makes FILE and raises a
# RuntimeError the first time it enters PHASE, so that a test sees how a bug on one rank
# ends a run under mpirun
FAIL = "PWR_FAIL_IN"
_paused = set()
_program_start = []  # a program's start on time.perf_counter()'s scale, until a run takes it


class Phases:
    """Accumulates seconds per named phase; ``with phases("solve"): ...``.

    A phase is echoed the first time it ends (so a long run shows where it is); repeats,
    as in time steps and slabs, only add to its total. :meth:`summary` prints the run's
    total and the totals of the repeated phases only: no figure is printed twice.
    """

    def __init__(self, comm=None, echo=False, stream=None):
        self.seconds, self.counts = {}, {}
        self.echo = echo and (comm is None or comm.rank == 0)
        self.stream = stream or sys.stdout

    @contextmanager
    def __call__(self, name):
        _pause_if_asked(name)
        _fail_if_asked(name)
        start = time.perf_counter()
        try:
            yield
        finally:
            elapsed = time.perf_counter() - start
            first = name not in self.seconds
            self.seconds[name] = self.seconds.get(name, 0.0) + elapsed
            self.counts[name] = self.counts.get(name, 0) + 1
            if self.echo and first:
                print(f"  {name:<12}{elapsed:8.3f} s", file=self.stream, flush=True)

    def before(self, name, seconds):
        """A phase that ended before these timings began (a run's checks of its options,
        guards and deferred imports): first in the report, counted once."""
        self.seconds = {name: seconds, **self.seconds}
        self.counts = {name: 1, **self.counts}

    def say(self, text):
        """Print a progress line on rank 0 unless quiet."""
        if self.echo:
            print(text, file=self.stream, flush=True)

    def warn(self, text):
        """A warning on stderr (rank 0, unless quiet)."""
        if self.echo:
            print(text, file=sys.stderr, flush=True)

    def summary(self):
        """One line (rank 0, unless quiet): the sum of every phase and, for the phases that
        ran more than once (their first run was echoed), their totals."""
        repeated = ", ".join(f"{name} {self.seconds[name]:.3f} s"
                             for name, count in self.counts.items() if count > 1)
        self.say(f"total {sum(self.seconds.values()):.3f} s" +
                 (f" (with every repeat: {repeated})" if repeated else ""))

    def rounded(self):
        """The totals rounded for a JSON report."""
        return {name: round(value, 6) for name, value in self.seconds.items()}


def _fail_if_asked(name):
    """The test hook of :data:`FAIL`, at the first entry into the phase ``name``."""
    phase, _, rest = os.environ.get(FAIL, "").partition(":")
    rank, _, flag = rest.partition(":")
    mpi = sys.modules.get("mpi4py.MPI")
    if phase != name or not flag or (mpi.COMM_WORLD.rank if mpi else 0) != int(rank):
        return
    with open(flag, "w") as stream:
        stream.write(f"{time.time()!r}\n")
    raise RuntimeError(f"a fault injected in the {name} phase ({FAIL})")


def _pause_if_asked(name):
    """The test hook of :data:`PAUSE`, at the first entry into the phase ``name``."""
    phase, _, rest = os.environ.get(PAUSE, "").partition(":")
    if phase != name or name in _paused or not rest:
        return
    flag, _, seconds = rest.partition(":")
    _paused.add(name)
    with open(flag, "w") as stream:
        stream.write(f"{os.getpid()}\n")
    time.sleep(float(seconds or 60))


def process_age():
    """Seconds since this process started, from Linux's /proc (to a clock tick, 10 ms);
    None where there is no /proc."""
    try:
        with open("/proc/self/stat") as stat:
            fields = stat.read().rpartition(")")[2].split()  # the name may hold spaces
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # starttime, the 22nd field
        return max(0.0, time.clock_gettime(time.CLOCK_BOOTTIME) - started)
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def mark_program_start():
    """A program's first line: its process started :func:`process_age` seconds ago."""
    age = process_age()
    _program_start[:] = [] if age is None else [time.perf_counter() - age]


def program_start():
    """The program's start (perf_counter's scale) for the first run that asks; None in a
    user's own process, for a later run, or where the process's age is unknown."""
    return _program_start.pop() if _program_start else None


def peak_rss_mb():
    """Peak resident memory of this process in MB (VmHWM, which a new program starts anew;
    getrusage's ru_maxrss would inherit the peak of the process that started this one)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def warn_initial_velocity(phases: Phases, error: float, eps: float, scale: float):
    """A warning when the penalty left the initial velocity visibly off (eps too large)."""
    if error > 1e-3 * scale:
        phases.warn(f"warning: the initial velocity is off by {error:.3g} (eps = {eps:g}); "
                    "a smaller --eps imposes it better")
