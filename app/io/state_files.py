"""Nodal states read from files: ``--u0-file``/``--v0-file`` (a CSV of nodal values) and
``--restart`` (a checkpoint of ``--checkpoint``), put on the owned DOFs by position.

A nodal CSV has the columns of ``--final-csv`` (x,u,v; x,y,u,v; x,y,z,u,v): one row a
DOF position. A checkpoint is JSON: the time, the method, degree and stabilization that
made it, and per DOF position u, v and, for PWR, the reaction r of the weak hand-off
(``L(phi_k) - a(u_h, phi_k)`` of the last element: what the next element's first equation
needs, app/tensor/tensor.py). Floats are written by ``repr`` (CSV and JSON alike), so a state read
back is the state written, bit for bit. Every row of a file must be a DOF position of the
run's mesh and every DOF position a row: otherwise one line (:func:`on_owned`).
"""

import csv
import json
import math

import numpy as np
from mpi4py import MPI

from app.common.errors import LARGEST, InputError, shown

__all__ = ["CHECKPOINT_FORMAT", "check_state_inputs", "checkpoint_data", "initial_state",
           "on_owned", "read_checkpoint", "read_nodal_csv"]

CHECKPOINT_FORMAT = "pwr-wave-checkpoint 1"
MATCH = 1e-9  # positions closer than this times the domain's extent are the same node


def _columns(dimension: int) -> list:
    return list("xyz"[:dimension])


def read_nodal_csv(key: str, path: str, dimension: int) -> tuple:
    """(positions (n, d), u, v) of a nodal CSV with the final CSV's columns."""
    header = _columns(dimension) + ["u", "v"]
    try:
        with open(path, newline="", encoding="utf-8") as stream:
            rows = list(csv.reader(stream))
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(key, f"{shown(path)} cannot be read: "
                              f"{getattr(err, 'strerror', None) or err}") from None
    if not rows or [c.strip() for c in rows[0]] != header:
        found = ",".join(rows[0]) if rows else "nothing"
        raise InputError(key, f"{shown(path)} must have the columns {','.join(header)} "
                              f"(those of --final-csv), not {found[:80]!r}")
    try:
        table = np.array([[float(c) for c in row] for row in rows[1:]], dtype=float)
    except ValueError:
        bad = next(c for row in rows[1:] for c in row if not _is_number(c))
        raise InputError(key, f"{shown(path)} holds a value that is no number: "
                              f"{bad.strip()[:40]!r}") from None
    if table.ndim != 2 or table.shape[0] == 0 or table.shape[1] != len(header):
        raise InputError(key, f"{shown(path)} needs one row of {len(header)} numbers a node")
    _check_range(key, path, table)
    return table[:, :dimension], table[:, dimension], table[:, dimension + 1]


def _check_range(key, path, numbers) -> None:
    """Refuse a state file's numbers as an option's are refused: NaN, infinity, or beyond
    LARGEST (the system's entries would overflow)."""
    if not np.all(np.isfinite(numbers)):
        raise InputError(key, f"{shown(path)} holds a value that is not finite")
    if numbers.size and np.abs(numbers).max() > LARGEST:
        raise InputError(key, f"{shown(path)} holds {np.abs(numbers).max():g}, beyond "
                              f"{LARGEST:g}: its products with the other terms of the system "
                              "would overflow")


def _numbers(data, name, width=None) -> np.ndarray:
    """A checkpoint's field as floats: a list of numbers (``width`` given: of lists of
    ``width`` numbers, or numbers when it is 1); ValueError otherwise, strings included."""
    items = data[name]
    if not isinstance(items, list):
        raise ValueError(name)
    rows = [item if isinstance(item, list) else [item] for item in items] \
        if width is not None else [[item] for item in items]
    flat = [number for row in rows for number in row]
    if any(isinstance(n, bool) or not isinstance(n, (int, float)) for n in flat) or \
            any(len(row) != (width or 1) for row in rows):
        raise ValueError(name)
    return np.array(flat, dtype=float).reshape(len(rows), -1)


def _is_number(text) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_state_inputs(values, dimension: int, stepped: bool) -> None:
    """Read --restart, --u0-file and --v0-file before any work (a stepped run only: the
    space-time path takes its data as expressions): ``values["t_start"]`` is the
    checkpoint's time (0 without one), ``values["initial_state"]`` what each file gives."""
    keys = [key for key in ("restart", "u0_file", "v0_file") if values[key]]
    values["t_start"], values["initial_state"] = 0.0, {}
    if not keys:
        return
    if not stepped:
        raise InputError(keys[0], "needs the semi-discrete system: --assembly tensor, or "
                                  "--method newmark or gauss (this run is on the space-time "
                                  f"path: {values.get('assembly_reason')})")
    if values["restart"] and len(keys) > 1:
        raise InputError(keys[1], "not with --restart: the checkpoint holds the state")
    for key in ("u0", "v0"):
        if values[f"{key}_file"] and key in values.given:
            raise InputError(f"{key}_file", f"give --{key} or --{key}-file, not both")
    if values["restart"]:
        state = read_checkpoint(values["restart"], values, dimension)
        values["t_start"], values["initial_state"]["restart"] = state["t"], state
        return
    for key, column in (("u0_file", 1), ("v0_file", 2)):
        if values[key]:
            found = read_nodal_csv(key, values[key], dimension)
            values["initial_state"][key] = (found[0], found[column])


def initial_state(values, system, comm) -> dict | None:
    """Put the files' states on the system's owned DOFs (its u0, v0); returns the
    checkpoint's reaction on the owned DOFs under ``r`` (None: no restart)."""
    files = values.get("initial_state") or {}
    state = files.get("restart")
    if state is not None:
        u, v, *r = on_owned("restart", values["restart"], system.coordinates,
                            state["positions"], [state["u"], state["v"]] +
                            ([state["r"]] if state["r"] is not None else []), comm)
        system.u0, system.v0 = u, v
        return {"r": r[0] if r else None}
    for key, name in (("u0_file", "u0"), ("v0_file", "v0")):
        if key in files:
            positions, column = files[key]
            setattr(system, name, on_owned(key, values[key], system.coordinates, positions,
                                           [column], comm)[0])
    return None


def read_checkpoint(path: str, values, dimension: int) -> dict:
    """The checkpoint's fields; refused (``--restart``, one line) if it is no checkpoint, or
    one of another method, degree or stabilization than the run's."""
    try:
        with open(path, encoding="utf-8") as stream:
            data = json.load(stream)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise InputError("restart", f"{shown(path)} is no checkpoint of --checkpoint: "
                                    f"{getattr(err, 'strerror', None) or err}") from None
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise InputError("restart", f"{shown(path)} is no checkpoint of --checkpoint (its "
                                    f"format is not {CHECKPOINT_FORMAT!r})")
    for name in ("method", "degree", "stabilization"):
        found = data.get(name)
        if found != values[name] or type(found) is not type(values[name]):
            said = found if type(found) is type(values[name]) else repr(found)
            raise InputError("restart", f"{shown(path)} was written by a run with --"
                                        f"{name} {said}, not {values[name]}: it "
                                        "continues only the same discretization")
    t = data.get("t")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or \
            not 0.0 <= t < values["t_end"]:
        number = not isinstance(t, bool) and isinstance(t, (int, float)) and math.isfinite(t)
        said = "a checkpoint's t is a finite number" if not number else \
            "a run's time starts at 0" if t < 0 else \
            f"--t-end {values['t_end']:g} must come after it"
        raise InputError("restart", f"{shown(path)} ends at t = {t!r}: {said}")
    try:
        arrays = {name: _numbers(data, name)[:, 0] for name in ("u", "v")}
        arrays["x"] = _numbers(data, "x", width=dimension)
        arrays["r"] = None if data.get("r") is None else _numbers(data, "r")[:, 0]
        if {len(a) for a in arrays.values() if a is not None} != {len(arrays["u"])}:
            raise ValueError("lengths differ")
    except (KeyError, ValueError):
        raise InputError("restart", f"{shown(path)} lacks its positions x or its u, v, r "
                                    "as lists of numbers of one length") from None
    for array in arrays.values():
        if array is not None:
            _check_range("restart", path, array)
    if data["method"] == "pwr" and arrays["r"] is None:
        raise InputError("restart", f"{shown(path)} has no reaction r: a PWR run continues "
                                    "from its weak hand-off's reaction")
    return {"t": float(t), "positions": arrays["x"],
            **{name: arrays[name] for name in ("u", "v", "r")}}


def checkpoint_data(values, t: float, positions, u, v, reaction) -> dict:
    """What ``--checkpoint`` writes (rank 0's gathered state, sorted as the final CSV)."""
    return {"format": CHECKPOINT_FORMAT, "method": values["method"],
            "degree": values["degree"], "stabilization": values["stabilization"],
            "t": float(t), "x": np.asarray(positions).tolist(), "u": np.asarray(u).tolist(),
            "v": np.asarray(v).tolist(),
            "r": None if reaction is None else np.asarray(reaction).tolist()}


def on_owned(key: str, path: str, coordinates, positions, columns, comm) -> list:
    """Each of ``columns`` (values at the file's ``positions``) at this rank's owned DOF
    ``coordinates`` (x (n,) or points (n, d)); collective. Refused in one line unless the
    file's rows are the mesh's DOF positions, each once."""
    mine = np.asarray(coordinates, dtype=float).reshape(len(coordinates), -1)
    theirs = np.asarray(positions, dtype=float).reshape(len(positions), -1)
    lows, highs = mine.min(axis=0, initial=np.inf), mine.max(axis=0, initial=-np.inf)
    comm.Allreduce(MPI.IN_PLACE, lows, op=MPI.MIN)
    comm.Allreduce(MPI.IN_PLACE, highs, op=MPI.MAX)
    scale = max(MATCH * float(np.max(highs - lows)), 1e-300)
    table = {}
    for row, k in enumerate(np.round(theirs / scale).astype(np.int64).tolist()):
        table.setdefault(tuple(k), []).append(row)
    rows = [table.get(tuple(k), []) for k in np.round(mine / scale).astype(np.int64).tolist()]
    missing = [i for i, found in enumerate(rows) if len(found) != 1]
    total, lost = comm.allreduce(len(mine)), comm.allgather(mine[missing[:1]].tolist())
    lost = [p for part in lost for p in part]
    if lost or len(theirs) != total:
        count = comm.allreduce(len(missing))
        where = f" (the first at {','.join(f'{c:g}' for c in lost[0])})" if lost else ""
        raise InputError(key, f"{shown(path)} has {len(theirs)} rows for the mesh's {total} "
                              f"DOF positions; {count} of those match no single row{where}")
    index = np.array([found[0] for found in rows], dtype=np.int64)
    return [np.asarray(column, dtype=float)[index] for column in columns]
