"""A run's output files: checked before any work, written aside, put in place together.

Every output of a run is written into a staging folder ``.pwr-<pid>-<random>`` next to its
final name, made before the solve (so that an unwritable place or a name too long is
refused up front). At the end :meth:`RunFiles.commit` puts them in place: with
``--overwrite`` the old XDMF files go first (no old XDMF ever points at a new HDF5), then
the data files (HDF5, CSV, PNG, VTX) and the JSON, and the XDMF files (what a user opens)
last: an XDMF under its final name means that the whole run is there. A run that fails
leaves nothing; one that is killed leaves its staging folder, which the next run removes.
No existing folder is ever replaced or deleted.
"""

import csv
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from app.errors import InputError

__all__ = ["RunFiles", "atomic_path", "check_output_paths", "write_csv", "write_json",
           "write_report"]

STAGING = ".pwr-"


def check_output_paths(outputs, inputs, overwrite):
    """Refuse outputs that would lose data, before any work.

    ``outputs`` maps an option key to the files it writes (an XDMF's HDF5 and series
    included); ``inputs`` maps an option key to a file the run reads (scene, system). Two
    outputs on one file, an output on an input, a folder, a FIFO or other special file, a
    name ending in a slash, and an existing file without ``overwrite`` are refused.
    """
    taken = {}
    read = {os.path.realpath(path): key for key, path in inputs.items() if path}
    for key, paths in outputs.items():
        for path in paths:
            text = str(path)
            if text.endswith(("/", os.sep)):
                raise InputError(key, f"{text!r} names a folder, not a file")
            real = os.path.realpath(text)
            if real in taken:
                other = taken[real]
                raise InputError(key, f"{text!r} is written by --{other.replace('_', '-')} "
                                      "too" if other != key else f"{text!r} is named twice")
            if real in read:
                raise InputError(key, f"{text!r} is the input of --{read[real]}: it would be "
                                      "overwritten")
            taken[real] = key
    for key, paths in outputs.items():
        for path in paths:
            text, target = str(path), Path(path)
            if target.is_dir():
                raise InputError(key, f"{text!r} is a folder: it is never replaced (remove it "
                                      "yourself)")
            if target.exists() and not target.is_file():
                raise InputError(key, f"{text!r} is not a regular file (a FIFO, a device or a "
                                      "socket)")
            if target.exists() and not overwrite:
                raise InputError(key, f"{text!r} exists; pass --overwrite to replace it")


class RunFiles:
    """The staging folders of one run's outputs and the order that puts them in place.

    ``outputs`` maps option keys to final paths (as :func:`check_output_paths` took them).
    Collective: every rank gets the same staging paths.
    """

    def __init__(self, outputs, comm, overwrite=False):
        self.comm, self.overwrite = comm, overwrite
        self.keys = {str(path): key for key, paths in outputs.items() for path in paths}
        self.finals = list(self.keys)
        folders, error = {}, None
        if comm.rank == 0:
            try:
                for path in self.finals:
                    parent = os.path.dirname(os.path.abspath(path))
                    if parent not in folders:
                        remove_leftovers(parent)
                        folders[parent] = tempfile.mkdtemp(prefix=f"{STAGING}{os.getpid()}-",
                                                           dir=parent)
                    probe = Path(folders[parent]) / Path(path).name
                    with atomic_path(probe):
                        pass  # the longest name the run will use there: its temporary one
                    probe.unlink()
            except OSError as err:
                error = (self.keys.get(path), f"{path!r} cannot be written: {err.strerror}")
                for folder in folders.values():
                    shutil.rmtree(folder, ignore_errors=True)
                folders = {}
        error, self.folders = comm.bcast((error, folders), root=0)
        if error is not None:
            raise InputError(*error)

    def stage(self, path):
        """Where the file with the final name ``path`` is written until the commit."""
        parent = os.path.dirname(os.path.abspath(str(path)))
        return Path(self.folders[parent]) / Path(str(path)).name

    def commit(self):
        """Put every staged file in place: old XDMFs out, data files, JSON, XDMFs last."""
        self.comm.barrier()
        if self.comm.rank == 0:
            xdmf = [p for p in self.finals if p.endswith(".xdmf")]
            if self.overwrite:
                for path in xdmf:
                    if os.path.isfile(path):
                        os.unlink(path)
            rest = [p for p in self.finals if p not in xdmf]
            ordered = [p for p in rest if not p.endswith(".json")] + \
                [p for p in rest if p.endswith(".json")] + xdmf
            for path in ordered:
                staged = self.stage(path)
                if staged.exists():
                    _move(staged, path)
        self.discard()

    def discard(self):
        """Remove the staging folders and what is left in them (collective)."""
        self.comm.barrier()
        if self.comm.rank == 0:
            for folder in self.folders.values():
                shutil.rmtree(folder, ignore_errors=True)
        self.folders = {}


def _move(source, target):
    """One rename into place (a folder of VTX output included)."""
    os.replace(source, target)


def remove_leftovers(folder):
    """Remove the staging folders of killed runs: ``.pwr-<pid>-*`` whose process is gone."""
    for entry in Path(folder).glob(f"{STAGING}*-*"):
        pid = entry.name[len(STAGING):].split("-", 1)[0]
        if entry.is_dir() and pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(entry, ignore_errors=True)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
    import time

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
