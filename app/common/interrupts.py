"""Ctrl-C and SIGTERM end a program's run at once, in any phase, and leave nothing behind.

A long PETSc, MUMPS or FFCx call does not return to Python before it is done, and Python
runs its SIGINT handler (KeyboardInterrupt) only between bytecodes: a 40 s factorization
kept a Ctrl-C waiting for 40 s. So a program (:func:`as_program`, called by the command
lines only, never in a user's own process) gives SIGINT and SIGTERM their default action:
the kernel ends the process at once wherever it is, status 130 or 143, on every rank.

What the run had begun on disk is then removed by a sweeper, a small process that reads
the other end of a pipe: the run tells it each path it makes (:func:`sweep_if_ended`:
a staging folder, an output folder it made) and each it is done with (:func:`done_with`).
When the pipe closes before the run said goodbye (the atexit hook, or :func:`farewell`
before an MPI abort), the run was ended by a signal: the sweeper removes what is left and
prints the program's one line. Under mpirun a rank that aborts the others on purpose
leaves a note first, so that the line is not printed for the ranks it ends.

Putting the outputs in place holds the signals until it is done (:func:`held`: all of
them or none). An FFCx compile is cut at once but cleaned first (:func:`cleaned_on_signal`:
a half-written JIT cache entry would make the next run wait for it).
"""

import atexit
import json
import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

__all__ = ["as_program", "cleaned_on_signal", "done_with", "farewell", "held",
           "leave_abort_note", "sweep_if_ended"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)

# The sweeper's whole program (run with -I -S: no site, nothing of the run's imported).
# argv: the line to print if the run ends unannounced ("" prints none), the abort note's
# path ("" if none), the read end of the run's signal pipe (-1 if none), the run's pid.
# stdin: JSON lines ["+tree"|"+folder"|"-", path] and ["end"]. A SIGTERM on the signal pipe
# (under mpirun, which ends its ranks so) is spoken for at once, while mpirun still
# forwards the rank's stderr, and ends the run after GRACE if it is in a long call.
GRACE = 0.8  # s: within mpirun's own SIGTERM-to-SIGKILL second
SWEEPER = r"""
import json, os, select, shutil, signal, sys, time
for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    signal.signal(s, signal.SIG_IGN)  # it outlives the run by a moment, to clean up
line, note = sys.argv[1], sys.argv[2]
wake, pid, grace = int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
paths, ended, spoken, pending, deadline = {}, False, False, b"", None
watched = [0] + ([wake] if wake >= 0 else [])


def speak():
    if not line or (note and os.path.exists(note)):
        return  # no line on this rank, or another rank aborted the run on purpose
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass


while True:
    wait = None if deadline is None else max(0.0, deadline - time.monotonic())
    ready = select.select(watched, [], [], wait)[0]
    if not ready:  # the grace is over: the run is in a long call
        os.kill(pid, signal.SIGKILL)
        deadline = None
        continue
    if wake in ready:
        data = os.read(wake, 64)
        if not data:
            watched.remove(wake)
        elif signal.SIGTERM in data and deadline is None and not ended:
            if not spoken:
                speak()
                spoken = True
            deadline = time.monotonic() + grace
    if 0 in ready:
        data = os.read(0, 65536)
        if not data:
            break
        *lines, pending = (pending + data).split(b"\n")
        for text in lines:
            word, *path = json.loads(text)
            if word == "end":
                ended, deadline = True, None
            elif word == "-":
                paths.pop(path[0], None)
            else:
                paths[path[0]] = word
if not ended and not spoken:
    speak()  # first: mpirun exits a moment after its ranks, and its stderr with it
for path, kind in reversed(list(paths.items())):
    if kind == "+tree":
        shutil.rmtree(path, ignore_errors=True)
    else:
        try:
            os.rmdir(path)
        except OSError:
            pass
if note:
    try:
        os.unlink(note)
    except OSError:
        pass
"""


class _Program:
    """The state of a run as a program: its sweeper's pipe and what holds the signals."""

    def __init__(self):
        self.line = None  # set by as_program
        self.sweeper = None
        self.holding = 0
        self.caught = []


_program = _Program()


def _rank():
    """This process's rank under mpirun, read from the launcher (before MPI starts)."""
    for name in ("OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"):
        if os.environ.get(name, "").isdigit():
            return int(os.environ[name])
    return 0


def _abort_note():
    """The file a rank that aborts the others on purpose makes first (None serially)."""
    job = os.environ.get("PMIX_NAMESPACE", os.environ.get("OMPI_MCA_orte_hnp_uri"))
    if job is None:
        return None
    tag = "".join(c if c.isalnum() else "-" for c in job)[-80:]
    return Path(os.environ.get("TMPDIR", "/tmp")) / f"pwr-abort-{os.getuid()}-{tag}"


def _ranks():
    """How many ranks this process's launcher started (1 serially)."""
    for name in ("OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE"):
        if os.environ.get(name, "").isdigit():
            return int(os.environ[name])
    return 1


def as_program(prog):
    """Run as the program ``prog``: SIGINT and SIGTERM end the process at once, and rank
    0's sweeper prints ``prog: interrupted`` when they do. Call before the run's work.

    Under mpirun rank 0 hears SIGTERM (mpirun's way of ending its ranks, one second after
    it got the user's signal) through a signal pipe instead: its sweeper speaks while
    mpirun still forwards stderr, and the rank ends at its next bytecode or after GRACE."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _program.line = f"{prog}: interrupted"
    if _rank() != 0:
        return
    wake = None
    if _ranks() > 1:
        wake = os.pipe()
        os.set_blocking(wake[1], False)
    _start_sweeper(wake)
    if wake is not None:
        os.close(wake[0])
        signal.set_wakeup_fd(wake[1])
        signal.signal(signal.SIGTERM, _end_now)


def _end_now(number, frame):
    """A Python-level handler that gives the signal its default action (status 128 + n)."""
    signal.signal(number, signal.SIG_DFL)
    os.kill(os.getpid(), number)


def _start_sweeper(wake=None):
    if _program.sweeper is not None:
        return
    note = _abort_note()
    line = _program.line if _rank() == 0 else ""
    _program.sweeper = subprocess.Popen(
        [sys.executable, "-I", "-S", "-c", SWEEPER, line, "" if note is None else str(note),
         str(-1 if wake is None else wake[0]), str(os.getpid()), str(GRACE)],
        stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, close_fds=True,
        pass_fds=() if wake is None else (wake[0],),
        start_new_session=True)  # a Ctrl-C to the terminal's group does not reach it
    atexit.register(farewell)


def _tell(*words):
    sweeper = _program.sweeper
    if sweeper is None or sweeper.stdin is None:
        return
    try:
        sweeper.stdin.write((json.dumps(words) + "\n").encode())
        sweeper.stdin.flush()
    except (OSError, ValueError):
        pass  # the sweeper is gone: nothing more to tell it


def sweep_if_ended(path, tree=True):
    """If a signal ends the run, remove ``path``: a folder and all in it (``tree``), or the
    folder only if it is empty. A no-op outside a program."""
    if _program.line is None:
        return
    _start_sweeper()
    _tell("+tree" if tree else "+folder", os.path.abspath(str(path)))


def done_with(path):
    """The run removed or kept ``path`` itself: not the sweeper's any more."""
    if _program.line is not None:
        _tell("-", os.path.abspath(str(path)))


def farewell():
    """The run ends by itself (its exit, or an MPI abort of its choosing): the sweeper
    removes what is left registered and prints nothing."""
    sweeper = _program.sweeper
    if sweeper is None:
        return
    _tell("end")
    try:
        sweeper.stdin.close()
    except OSError:
        pass
    try:
        sweeper.wait(timeout=10)  # what it removes is gone when the run's exit is seen
    except subprocess.TimeoutExpired:
        pass
    _program.sweeper = None


def leave_abort_note():
    """Before this rank aborts the others (MPI_Abort): the ranks it ends are not
    interrupted by the user, so rank 0's sweeper prints no line for them."""
    note = _abort_note()
    if note is None or _program.line is None:
        return
    try:
        note.touch()
    except OSError:
        pass


@contextmanager
def held():
    """Hold SIGINT and SIGTERM until the body is done, then end the run if one came. In a
    program only (elsewhere the body runs as it is); nested stretches hold once."""
    if _program.line is None or _program.holding:
        yield
        return
    _program.holding += 1
    previous = {s: signal.signal(s, lambda number, frame: _program.caught.append(number))
                for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _program.holding -= 1
        if _program.caught:
            os.kill(os.getpid(), _program.caught[0])  # the default action, now
            signal.pause()  # not reached: the signal ends the process


class _Signalled(BaseException):
    """A signal that cut a :func:`cleaned_on_signal` stretch."""

    def __init__(self, number):
        super().__init__(number)
        self.number = number


@contextmanager
def cleaned_on_signal(cleanup):
    """In a program, a signal during the body (its Python code, or a system call such as
    the wait for a compiler) cuts it at once: ``cleanup()`` runs, this process's children
    are ended, then the signal ends the process. Elsewhere the body runs as it is."""
    if _program.line is None or _program.holding:
        yield
        return

    def cut(number, frame):
        raise _Signalled(number)

    previous = {s: signal.signal(s, cut) for s in SIGNALS}
    try:
        yield
    except _Signalled as ended:
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        try:
            cleanup()
        finally:
            _end_children()
            signal.signal(ended.number, signal.SIG_DFL)
            os.kill(os.getpid(), ended.number)
            signal.pause()  # not reached
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _end_children():
    """SIGKILL every process below this one (a compiler and its passes) but the sweeper."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parents[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            pass
    keep = {_program.sweeper.pid} if _program.sweeper is not None else set()
    below, frontier = set(), {os.getpid()}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - below - keep
        below |= frontier
    for pid in below:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
