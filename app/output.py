"""Files written whole or not at all: a temporary name in the same folder, then a rename.

An interrupted or failed run never leaves a truncated CSV, JSON or PNG under the final
name. Only rank 0 writes these small files; the others wait for it.
"""

import csv
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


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
    with atomic_path(path) as tmp, open(tmp, "w") as stream:
        json.dump(data, stream, indent=2, sort_keys=False)
        stream.write("\n")


@contextmanager
def atomic_files(paths, comm):
    """Write files that belong together (an XDMF and its HDF5) whole or not at all.

    All ranks write into a fresh folder next to the targets (its name broadcast from rank
    0); rank 0 then moves the files into place in the order given, the XDMF last, so a
    readable-looking XDMF never points to an unfinished HDF5 file.
    """
    import shutil

    parent = Path(paths[0]).resolve().parent
    folder = tempfile.mkdtemp(prefix=".pwr-", dir=parent) if comm.rank == 0 else None
    folder = Path(comm.bcast(folder, root=0))
    try:
        yield folder
        comm.barrier()
        if comm.rank == 0:
            for path in paths:
                if Path(path).is_dir():  # an ADIOS2 .bp folder being replaced
                    shutil.rmtree(path)
                os.replace(folder / Path(path).name, path)
    finally:
        if comm.rank == 0:
            shutil.rmtree(folder, ignore_errors=True)
