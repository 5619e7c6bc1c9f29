"""A run's output files: checked before any work, written aside, put in place together.

The outputs are checked first (app/io/output_checks.py). Every output of a run is written
into a staging folder ``.pwr-<pid>-<token>`` next to its final name, made before the solve
(so that an unwritable place or a name too long is refused up front) with a marker file
that says which process made it. At the end
:meth:`RunFiles.commit` puts them in place: with ``--overwrite`` the old XDMF files go
first (no old XDMF ever points at a new HDF5), then the data files (HDF5, CSV, PNG, VTX)
and the JSON, and the XDMF files (what a user opens) last: an XDMF under its final name
means that the whole run is there. Without ``--overwrite`` no name is ever replaced, not
even one taken after the check. A run that fails or is interrupted leaves nothing; one
ended by a signal leaves nothing either (app/common/interrupts.py: its sweeper removes the staging
folders); one killed with its sweeper leaves its staging folder, which the next run
removes (only a folder whose marker is this program's and whose process is gone). No
existing folder is ever replaced or deleted. An output's missing folder is made when the
folder above it exists (``--json out/run.json`` in a fresh clone makes ``out/``), and
removed again if the run leaves nothing in it; a deeper missing path is refused, naming the
option.
"""

import csv
import errno
import json
import os
import re
import secrets
import shutil
import socket
import tempfile
import time
import traceback
from contextlib import contextmanager
from pathlib import Path

from app.common.errors import InputError, OutputError, SolveError, shown
from app.common.interrupts import done_with, held, sweep_if_ended

__all__ = ["RunFiles", "atomic_path", "write_csv", "write_json", "write_report"]

STAGING = ".pwr-"
MARKER = ".pwr-staging"  # in each staging folder: who made it (_marker_text)


class RunFiles:
    """The staging folders of one run's outputs and the order that puts them in place.

    ``outputs`` maps option keys to final paths (as
    :func:`app.io.output_checks.check_output_paths` took them). Collective: every rank gets
    the same staging paths.
    """

    def __init__(self, outputs, comm, overwrite=False):
        self.comm, self.overwrite = comm, overwrite
        self.keys = {str(path): key for key, paths in outputs.items() for path in paths}
        self.finals = list(self.keys)
        self.current = None  # the final name last staged: what a fault is reported on
        self.made = []  # output folders this run made (rank 0)
        folders, error = {}, None
        if comm.rank == 0:
            try:
                for path in self.finals:
                    parent = os.path.dirname(os.path.abspath(path))
                    if parent not in folders:
                        self._make_folder(parent, path)
                        remove_leftovers(parent)
                        folders[parent] = _make_staging(parent)
                    probe = Path(folders[parent]) / Path(path).name
                    with atomic_path(probe):
                        pass  # the longest name the run will use there: its temporary one
                    probe.unlink()
            except OSError as err:
                error = (self.keys.get(path), f"{shown(path)} cannot be written: "
                                              f"{err.strerror}")
            except InputError as err:  # every rank raises it, after the broadcast
                error = (err.key, err.message)
            except BaseException:
                _remove_all(folders.values())
                self._remove_made()
                raise
            if error is not None:
                _remove_all(folders.values())
                self._remove_made()
                folders = {}
        error, self.folders = comm.bcast((error, folders), root=0)
        if error is not None:
            raise InputError(*error)

    def _make_folder(self, parent, path):
        """Make an output's missing folder when the folder above it exists (rank 0); a
        deeper missing path is the user's mistake."""
        if os.path.isdir(parent) or os.path.lexists(parent):
            return  # there, or not a folder: staging in it says why
        if not os.path.isdir(os.path.dirname(parent)):
            raise InputError(self.keys.get(str(path)), f"{shown(path)}: neither its folder "
                                                       f"{shown(parent)} nor the folder above "
                                                       "it exists (make them first)")
        os.mkdir(parent)
        sweep_if_ended(parent, tree=False)
        self.made.append(parent)

    def _remove_made(self):
        """The output folders this run made, if they stayed empty (rank 0)."""
        for folder in reversed(self.made):
            try:
                os.rmdir(folder)
            except OSError:
                pass  # the run's outputs are in it
            done_with(folder)
        self.made = []

    def stage(self, path):
        """Where the file with the final name ``path`` is written until the commit."""
        self.current = str(path)
        parent = os.path.dirname(os.path.abspath(str(path)))
        return Path(self.folders[parent]) / Path(str(path)).name

    @contextmanager
    def writing(self, agree=True):
        """The body writes the outputs (entered on every rank): a fault (:func:`_is_fault`)
        once a file was staged becomes one OutputError naming the file last staged, on every
        rank (the others meet it at :meth:`commit`) or, if not ``agree`` (a solve, whose
        ranks meet nowhere), on this rank alone (``alone``: the command line then aborts
        the others)."""
        try:
            yield
        except (InputError, OutputError, SolveError):
            raise
        except (OSError, RuntimeError) as err:
            if self.current is None or not _is_fault(err):
                raise  # nothing was being written: not an output's fault
            reason = getattr(err, "strerror", None) or _why(err, self.current)
            fault = OutputError(self.keys.get(self.current, "output"), self.current, reason)
            fault.alone = not agree and self.comm.size > 1
            if fault.alone:
                raise fault from None
            self._agree(fault)

    def _agree(self, fault):
        """Every rank's fault (None if none): the first one is raised on every rank."""
        faults = [f for f in self.comm.allgather(fault) if f is not None]
        if faults:
            raise faults[0] from None

    def commit(self):
        """Put every staged file in place: old XDMFs out, data files, JSON, XDMFs last.

        Without ``--overwrite`` no name is replaced (:func:`_move`): if an output appeared
        since the check (another run), or the moves fail, what this commit had put in place
        is taken back and the run stops with one line naming the file.
        """
        self._agree(None)
        error = None
        if self.comm.rank == 0:
            try:
                with held():  # a signal now would leave some outputs new and some old
                    self._commit_on_root()
            except FileExistsError as err:
                error = ("input", self.keys.get(err.filename), f"{shown(err.filename)} appeared "
                         "while the run went on: nothing of the run was put in place (pass "
                         "--overwrite to replace it)")
            except OSError as err:
                error = ("output", self.keys.get(err.filename, "output"), err.filename,
                         err.strerror)
        error = self.comm.bcast(error, root=0)
        if error is not None:
            self.discard()
            raise InputError(*error[1:]) if error[0] == "input" else OutputError(*error[1:])
        self.discard()

    def _commit_on_root(self):
        """The moves (rank 0); on any failure the ones done are undone, and the error names
        the final name as ``filename``."""
        xdmf = [p for p in self.finals if p.endswith(".xdmf")]
        if self.overwrite:
            for path in xdmf:
                if os.path.isfile(path):
                    os.unlink(path)
        rest = [p for p in self.finals if p not in xdmf]
        ordered = [p for p in rest if not p.endswith(".json")] + \
            [p for p in rest if p.endswith(".json")] + xdmf
        placed = []
        try:
            for path in ordered:
                staged = self.stage(path)
                if staged.exists():
                    try:
                        _move(staged, path, self.overwrite)
                    except OSError as err:
                        err.filename = path
                        raise
                    placed.append(path)
        except BaseException:
            for path in reversed(placed):
                _remove(path)
            raise

    def discard(self, wait=True):
        """Remove the staging folders and what is left in them (collective unless not
        ``wait``: an interrupted rank does not wait for the others)."""
        if wait:
            self.comm.barrier()
        if self.comm.rank == 0:
            _remove_all(self.folders.values())
            self._remove_made()
        self.folders = {}

    @contextmanager
    def removed_on_failure(self):
        """The body's failure (Ctrl-C included) leaves nothing: the staging folders go. A
        rank interrupted, faulted alone, or stopped by an error that is no user's mistake,
        solve failure or agreed output fault (a bug may be on this rank only), does not
        wait for the others (they may never come: the command line aborts them)."""
        try:
            yield
        except BaseException as err:
            met_by_all = isinstance(err, (InputError, SolveError, OutputError)) and \
                not getattr(err, "alone", False)
            self.discard(wait=met_by_all)
            raise


def _is_fault(err):
    """An OS error, or a RuntimeError of a file writer: DOLFINx's (io) and h5py report
    HDF5's failures so ("Failed to close HDF5 dataset", "file write failed")."""
    if isinstance(err, OSError) or "HDF5" in str(err) or "ADIOS" in str(err):
        return True
    return any(part in frame.filename for frame in traceback.extract_tb(err.__traceback__)
               for part in ("h5py", "dolfinx/io", "adios2"))


def _why(err, path):
    """A writer's error without an errno (HDF5's) as one line, with the free space of the
    disk when it is nearly full: HDF5 says "failed to close", not "the disk is full"."""
    text = str(err).strip()
    said = re.search(r"error message = '([^']+)'", text)  # HDF5's report of the OS error
    reason = said.group(1) if said else (text.splitlines() or [type(err).__name__])[0][:200]
    try:
        disk = os.statvfs(os.path.dirname(os.path.abspath(path)))
    except OSError:
        return reason
    free = disk.f_bavail * disk.f_frsize
    return f"{reason} (space left on its disk: {free} bytes)" if free < 1 << 20 else reason


def _move(source, target, overwrite):
    """One move into place. With ``overwrite`` a rename (a file replaces the old one).
    Without, never onto a name that exists, however late it appeared: a file is
    hard-linked under its final name (EEXIST if taken) and its staged name removed; a folder
    (VTX) is renamed onto an empty folder made for it (mkdir is the atomic claim)."""
    if os.path.isdir(source):
        if overwrite and os.path.lexists(target) and not os.path.isdir(target):
            os.unlink(target)  # a file (or link) of that name: --overwrite replaces it
        os.mkdir(target)
        try:
            os.rename(source, target)
        except BaseException:
            os.rmdir(target)
            raise
    elif overwrite:
        os.replace(source, target)
    else:
        try:
            os.link(source, target)
        except OSError as err:
            if err.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EMLINK):
                raise
            if os.path.lexists(target):  # no hard links here: check, then rename
                raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), target) from err
            os.rename(source, target)
            return
        os.unlink(source)


def _remove(path):
    """Take back what a commit put in place (a file or a VTX folder)."""
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    elif os.path.lexists(path):
        os.unlink(path)


def _remove_all(folders):
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
        done_with(folder)


def _marker_text(pid, token):
    """What the marker of the staging folder ``.pwr-<pid>-<token>`` holds."""
    return f"pwr staging folder\npid {pid}\nhost {socket.gethostname()}\ntoken {token}\n"


def _make_staging(parent):
    """A new staging folder in ``parent`` with its marker (none is left half made)."""
    token = secrets.token_hex(8)
    folder = Path(parent) / f"{STAGING}{os.getpid()}-{token}"
    folder.mkdir(mode=0o700)
    sweep_if_ended(folder)  # a signal from here on: the sweeper removes it
    try:
        (folder / MARKER).write_text(_marker_text(os.getpid(), token))
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return str(folder)


def remove_leftovers(folder):
    """Remove the staging folders of killed runs: only what this program can prove it
    made (:func:`_made_by_a_dead_run`); a user's folder named like one is left alone."""
    for entry in Path(folder).glob(f"{STAGING}*-*"):
        if _made_by_a_dead_run(entry):
            shutil.rmtree(entry, ignore_errors=True)


def _made_by_a_dead_run(entry):
    """A real folder ``.pwr-<pid>-<token>`` whose marker is exactly what this program
    writes for that pid and token on this host, and whose process is gone."""
    pid, _, token = entry.name[len(STAGING):].partition("-")
    if not pid.isdigit() or not token or entry.is_symlink() or not entry.is_dir():
        return False
    marker = entry / MARKER
    try:
        if marker.is_symlink() or not marker.is_file():
            return False
        with open(marker, encoding="utf-8") as stream:
            text = stream.read(1000)
    except (OSError, UnicodeDecodeError):
        return False
    return text == _marker_text(int(pid), token) and not _alive(int(pid))


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True  # running (PermissionError: someone else's)


@contextmanager
def atomic_path(path):
    """Yield a temporary path next to ``path``; rename it onto ``path`` if the body succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part" + path.suffix,
                               dir=path.resolve().parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_csv(path, header, rows):
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)


def write_report(path, report, timings, output_start):
    """The JSON summary, its timings including the output phase written so far."""
    report["timings_s"] = timings.rounded()
    report["timings_s"]["output"] = round(time.perf_counter() - output_start, 6)
    write_json(path, report)


def write_json(path, data):
    """Strict JSON: a number that is not finite is written as null, never as Infinity."""
    with atomic_path(path) as tmp, open(tmp, "w") as stream:
        json.dump(_finite(data), stream, indent=2, sort_keys=False, allow_nan=False)
        stream.write("\n")


def _finite(value):
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value
