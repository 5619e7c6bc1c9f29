"""What a run would write, checked against what it reads before any work.

An output may not replace an input (the scene, --mesh, --system: by real path or by device
and inode, so a symlink or a hard link to one is caught), another output, a folder or a
special file, nor an existing name without ``--overwrite``; a path the system refuses (a
name too long, a symlink loop) is the user's mistake. PETSc viewers may only print: a
viewer's file would be written by PETSc itself, outside the run's staging and commit
(app/io/output.py). Each refusal is one InputError naming the option.
"""

import os
from pathlib import Path

from app.common.errors import InputError, shown
from app.inputs.options import scene_file

__all__ = ["check_output_paths", "check_run_files", "check_viewer_targets", "run_inputs"]

# PETSc viewer types that write a file, open a window or a socket even without a file name
# (binary writes ./binaryoutput); PETSc matches a viewer type by the end of the word
WRITING_VIEWERS = ("binary", "draw", "socket", "matlab", "saws", "vtk", "hdf5", "glvis",
                   "exodusii", "adios", "cgns", "mathematica")


def check_run_files(values, options, outputs):
    """Everything a run would write against everything it reads, before any work: the
    outputs (``outputs``: option key -> files) and the PETSc viewers' targets."""
    check_viewer_targets(values.get("petsc_option") or {})
    check_output_paths(outputs, run_inputs(values, options), values["overwrite"])


def run_inputs(values, options):
    """The files a run reads, by option key: the scene and every option of kind "input"
    (--mesh, --system), whether the command line or the scene named them."""
    inputs = {o.key: values[o.key] for o in options if o.kind == "input" and values.get(o.key)}
    if values.get("scene"):
        inputs["scene"] = str(scene_file(values["scene"]))
    return inputs


def check_viewer_targets(pairs):
    """Refuse PETSc options that make PETSc write a file (or open a window or socket) itself.

    A viewer's value is ``TYPE[:FILE[:FORMAT[:MODE]]]``. PETSc would open FILE under its
    final name during the solve: outside the staging folder and the commit, replacing a file
    without ``--overwrite``, left behind by a failed run. Only printing is taken: TYPE empty
    or ascii and no FILE (``ksp_view=``, ``ksp_view=::ascii_info``).
    """
    for name, value in pairs.items():
        kind, _, rest = str(value).partition(":")
        target = rest.split(":", 1)[0]
        if target or kind.strip().lower().endswith(WRITING_VIEWERS):
            what = f"the file {shown(target)}" if target else f"a {kind} viewer's output"
            raise InputError("petsc_option", f"{name}={value} makes PETSc write {what} "
                                             "itself, outside the run's outputs: viewers "
                                             f"may only print here ({name}= or "
                                             f"{name}=::ascii_info)")


def _identity(key, text):
    """(real path, (st_dev, st_ino) or None if nothing is there) of a path; an OS error on
    it (a name too long, a symlink loop, a file as a folder) is the user's: one line."""
    try:
        info = os.stat(text)
    except FileNotFoundError:
        info = None
    except OSError as err:
        raise InputError(key, f"{shown(text)} cannot be used: {err.strerror}") from None
    return os.path.realpath(text), info and (info.st_dev, info.st_ino)


def check_output_paths(outputs, inputs, overwrite):
    """Refuse outputs that would lose data, before any work.

    ``outputs`` maps an option key to the files it writes (an XDMF's HDF5 and series
    included); ``inputs`` maps an option key to a file the run reads. Two outputs on one
    file, an output on an input (by real path, or by device and inode: a hard link), a
    folder, a FIFO or other special file, a name ending in a slash, a path the system
    refuses, and an existing name (a symlink too) without ``overwrite`` are refused.
    """
    read = {}
    for key, path in inputs.items():
        for mark in _identity(key, str(path)):
            if mark is not None:
                read.setdefault(mark, key)
    taken = {}
    for key, paths in outputs.items():
        for path in paths:
            text = str(path)
            if text.endswith(("/", os.sep)):
                raise InputError(key, f"{shown(text)} names a folder, not a file")
            marks = [mark for mark in _identity(key, text) if mark is not None]
            for mark in marks:
                if mark in taken:
                    other = taken[mark]
                    raise InputError(key, f"{shown(text)} is written by "
                                          f"--{other.replace('_', '-')} too" if other != key
                                     else f"{shown(text)} is named twice")
                if mark in read:
                    raise InputError(key, f"{shown(text)} is the input of "
                                          f"--{read[mark].replace('_', '-')}: it would be "
                                          "overwritten")
            taken.update(dict.fromkeys(marks, key))
    for key, paths in outputs.items():
        for path in paths:
            text, target = str(path), Path(path)
            if target.is_dir():
                raise InputError(key, f"{shown(text)} is a folder: it is never replaced "
                                      "(remove it yourself)")
            if target.exists() and not target.is_file():
                raise InputError(key, f"{shown(text)} is not a regular file (a FIFO, a "
                                      "device or a socket)")
            if os.path.lexists(text) and not overwrite:
                raise InputError(key, f"{shown(text)} exists; pass --overwrite to replace it")
