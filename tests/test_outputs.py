"""A run's outputs appear together or not at all, whatever phase a kill hits.

The commit point is the XDMF, moved last: an XDMF under its final name has its HDF5 (of the
same run) beside it, and the JSON and every data file were put in place before it.
"""

import os
import subprocess

import pytest

from tests.conftest import PYTHON, REPO

RUN = ["--scene", "ex5", "--quiet", "--overwrite"]
NAMES = ("ex5.h5", "ex5-series.h5", "ex5.csv", "ex5.json", "ex5.xdmf", "ex5-series.xdmf")


def outputs(folder):
    return ["--xdmf", folder / "ex5.xdmf", "--json", folder / "ex5.json",
            "--final-csv", folder / "ex5.csv"]


def killed_at_move(folder, move, extra=()):
    """Run the default scene in a process that kills itself (SIGKILL) before its n-th move
    of a file into place; returns the exit code."""
    code = ("import os, signal, sys\n"
            "import app.io.output as output\n"
            "real, count = output._move, [0]\n"
            "def move(source, target, *rest):\n"
            "    count[0] += 1\n"
            f"    if count[0] == {move}:\n"
            "        os.kill(os.getpid(), signal.SIGKILL)\n"
            "    real(source, target, *rest)\n"
            "output._move = move\n"
            "from app.wave import main\n"
            f"main({[str(a) for a in [*RUN, *outputs(folder), *extra]]!r})\n")
    return subprocess.run([PYTHON, "-c", code], cwd=REPO, capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(REPO)), timeout=300).returncode


def contents(path):
    """What a file holds: an HDF5 file's datasets (its bytes carry timestamps), else bytes."""
    if path.suffix != ".h5":
        return path.read_bytes()
    import h5py

    found = {}
    with h5py.File(path) as h5:
        h5.visititems(lambda name, item: found.__setitem__(name, item[()].tobytes())
                      if isinstance(item, h5py.Dataset) else None)
    return found


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference")
    assert killed_at_move(folder, 0) == 0
    return {name: contents(folder / name) for name in NAMES}


@pytest.mark.parametrize("move", range(1, len(NAMES) + 1))
def test_a_kill_during_the_moves_never_shows_an_xdmf_without_its_run(move, reference,
                                                                      tmp_path):
    assert killed_at_move(tmp_path, move) != 0
    present = {p.name for p in tmp_path.iterdir() if not p.name.startswith(".")}
    assert len(present) == move - 1  # the moves before the kill, no more
    for name in present - {"ex5.json"}:  # complete: the reference's bytes (JSON has timings)
        assert contents(tmp_path / name) == reference[name], name
    for xdmf, data in (("ex5.xdmf", "ex5.h5"), ("ex5-series.xdmf", "ex5-series.h5")):
        if xdmf in present:
            assert {data, "ex5.json", "ex5.csv"} <= present
    if "ex5.json" in present:
        assert {"ex5.h5", "ex5-series.h5", "ex5.csv"} <= present


def test_an_old_xdmf_never_points_at_new_data(tmp_path):
    """With --overwrite the old XDMFs go first: killed at the first move, the old HDF5 may
    stay, but no XDMF describes it wrongly."""
    assert killed_at_move(tmp_path, 0, ["--nx", "10"]) == 0
    assert killed_at_move(tmp_path, 1) != 0
    assert not (tmp_path / "ex5.xdmf").exists() and not (tmp_path / "ex5-series.xdmf").exists()


def test_only_a_killed_runs_own_staging_folder_is_removed_by_the_next_run(tmp_path):
    """A killed run's staging folder carries the marker its run wrote: the next run removes
    it. Folders named like one that this program cannot prove it made are left alone: a
    user's own, one whose marker is gone or altered, one of a process still running."""
    assert killed_at_move(tmp_path, 1) != 0  # SIGKILL before the first move
    (dead,) = [p for p in tmp_path.iterdir() if p.name.startswith(".pwr-")]
    pid, token = dead.name.split("-")[1:]
    marker = next(p for p in dead.iterdir() if p.name not in NAMES)
    kept = {".pwr-999999999-mine": None,  # a user's folder: no marker
            f".pwr-{pid}-{token}0": marker.read_text(),  # a marker of another folder
            f".pwr-{pid}-{token}1": marker.read_text().replace("pwr", "PWR"),
            f".pwr-{os.getpid()}-{token}": marker.read_text().replace(pid, str(os.getpid()), 1)}
    for name, text in kept.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "mine.txt").write_text("keep me\n")
        if text is not None:
            (tmp_path / name / marker.name).write_text(text)
    assert killed_at_move(tmp_path, 0) == 0
    assert not dead.exists()
    assert {p.name for p in tmp_path.iterdir()} == set(NAMES) | set(kept)
    assert all((tmp_path / name / "mine.txt").exists() for name in kept)


def test_an_unfinished_jit_cache_entry_is_compiled_around(monkeypatch, capsys):
    """DOLFINx waits for a half-written cache entry and raises TimeoutError: the forms are
    compiled again in a private folder, with a warning."""
    import app.common.jit
    from app import oscillator

    real = app.common.jit.fem.form
    monkeypatch.delenv("PWR_JIT_CACHE", raising=False)  # the shared cache is the poisoned one

    def poisoned(form, **options):
        if "cache_dir" not in next(iter(options.values())):
            raise TimeoutError("JIT compilation timed out")
        return real(form, **options)

    monkeypatch.setattr(app.common.jit.fem, "form", poisoned)
    assert oscillator.main(["--scene", "ex1"]) == 0
    assert "unfinished entry" in capsys.readouterr().err


def test_the_json_timings_start_with_the_checks_and_lie_within_the_run(tmp_path):
    """The phases of the JSON are disjoint parts of the run: they start with ``checks``
    (the options, guards and deferred imports before the first mesh, untimed before), and
    their sum is at most the wall time around the run (no phase counted twice)."""
    import json
    import time

    from app.inputs.options import run_cli
    from app.wave import PROG, main

    out = tmp_path / "r.json"
    start = time.perf_counter()
    assert run_cli(PROG, main, ["--elements", "8", "--t-end", "2", "--quiet", "--json",
                                str(out)]) == 0
    wall = time.perf_counter() - start
    timings = json.loads(out.read_text())["timings_s"]
    assert list(timings)[0] == "checks" and timings["checks"] > 0.0
    assert sum(timings.values()) <= wall


def test_a_program_times_its_start_and_ends_with_its_outputs(tmp_path):
    """A program's JSON begins with ``start``, the time from its process's start to its
    options: a process that waits 0.5 s before it runs app.wave reports at least that, and
    all phases together at most the wall time around the process. Its exit without Python's
    teardown leaves the printed total (the sum of the phases) on a pipe and every output
    complete."""
    import json
    import time

    wait = 0.5
    code = ("import runpy, sys, time\n"
            f"time.sleep({wait})\n"
            "sys.argv[0] = 'app.wave'\n"
            "runpy.run_module('app.wave', run_name='__main__', alter_sys=True)\n")
    report, final = tmp_path / "r.json", tmp_path / "u.csv"
    begun = time.perf_counter()
    done = subprocess.run([PYTHON, "-c", code, "--elements", "8", "--t-end", "2", "--json",
                           str(report), "--final-csv", str(final)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    wall = time.perf_counter() - begun
    assert done.returncode == 0, done.stderr
    timings = json.loads(report.read_text())["timings_s"]
    assert list(timings)[:2] == ["start", "checks"]
    assert wait <= timings["start"] and sum(timings.values()) <= wall
    total = float(done.stdout.splitlines()[-1].split()[1])
    # the printed total: every phase, start included, and the output phase's end after
    # the JSON was written (moving the files into place), to its 3 printed decimals
    assert -5e-4 <= total - sum(timings.values()) <= 0.05
    assert len(final.read_text().splitlines()) == 20 * 1 + 1 + 1  # header, nx + 1 nodes


def test_the_exit_without_teardown_finalizes_and_keeps_the_code(tmp_path):
    """app.common.launch.exit_program, once PETSc is loaded: the exit code is the one
    given, the exit functions ran, a print left in the buffer of a pipe (PYTHONUNBUFFERED
    unset) reaches it, PETSc's finalize ran
    (``-options_left`` reports there), and Python's teardown did not (a module-level
    object's finalizer never prints)."""
    flag = tmp_path / "atexit.txt"
    code = ("import atexit, sys\n"
            "import petsc4py.PETSc\n"
            "from mpi4py import MPI\n"
            "from app.common.launch import exit_program\n"
            "class Loud:\n"
            "    def __del__(self):\n"
            "        print('torn down', flush=True)\n"
            "kept = Loud()\n"
            f"atexit.register(lambda: open({str(flag)!r}, 'w').write('ran'))\n"
            "print('last line')\n"
            "exit_program(3)\n")
    buffered = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    done = subprocess.run([PYTHON, "-c", code], cwd=REPO, capture_output=True, text=True,
                          timeout=120, env=dict(buffered, PETSC_OPTIONS="-options_left"))
    assert done.returncode == 3
    assert flag.read_text() == "ran"
    assert "last line" in done.stdout and "unused option" in done.stdout.lower()
    assert "torn down" not in done.stdout
