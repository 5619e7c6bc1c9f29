"""Ctrl-C and SIGTERM end a run at once in every phase of every path, serial and under
mpirun, and leave nothing behind (app/common/interrupts.py).

Each run is stopped where a test can reach it reliably: the hook ``PWR_PAUSE_IN``
(app/common/timing.py) makes a flag file when the run enters the phase and waits there. The
run's previous output (a JSON of the same name, replaced with ``--overwrite``) must come
through untouched, the folder must hold nothing else, stderr must be the program's one
line, and every process of the run (its ranks and its sweeper) must be gone.
"""

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from app.common.launch import launch_environment
from tests.conftest import PYTHON, REPO, mpirun_forwards_output_after_a_signal, mpirun_prefix

SMALL_WAVE = ["--scene", "ex5", "--t-end", "10.01", "--elements", "11"]
WAVE_PATHS = {  # the options of each path of app.wave
    "tensor": ["--assembly", "tensor"],
    "spacetime": ["--assembly", "spacetime"],
    "slabs": ["--assembly", "spacetime", "--slabs", "4"],
    "newmark": ["--method", "newmark"],
    "gauss": ["--method", "gauss"],
    "adapt": ["--adapt", "--slabs", "4"],
    "adapt-spacetime": ["--adapt", "--slabs", "4", "--assembly", "spacetime"],
}
PHASES = ["mesh", "compile", "assemble", "solve", "postprocess", "output"]
# Within 2 s of the signal (the bound). A serial run is ended by the kernel at once;
# mpirun sends its ranks SIGCONT, then SIGTERM (Open MPI 4: 1 s later, SIGKILL 2 s later;
# Open MPI 5: 0.25 s later, SIGKILL at 0.5 s), and ends when they have.
SECONDS = 2.0


def descendants(pid):
    """Every process whose chain of parents leads to ``pid`` (from /proc)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(entry.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def interrupt(tmp_path, command, phase, sig=signal.SIGINT, ranks=None, wait=60, env=()):
    """Start ``command`` (a program's words, its JSON into ``tmp_path``), signal it once it
    is in ``phase``; returns (exit code, seconds to end, stderr, what the folder holds)."""
    report = tmp_path / "r.json"
    report.write_text('{"old": true}\n')
    flag = tmp_path.parent / f"{tmp_path.name}.flag"
    words = [PYTHON, "-m", *command, "--json", str(report), "--overwrite"]
    if ranks is not None:
        words = mpirun_prefix(ranks) + words
    env = launch_environment(PYTHONPATH=str(REPO), PWR_PAUSE_IN=f"{phase}:{flag}:{wait}",
                             OMPI_MCA_rmaps_base_oversubscribe="1", **dict(env))
    run = subprocess.Popen(words, cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while not flag.exists():
        if run.poll() is not None:
            pytest.fail(f"ended before {phase}: {run.returncode} {run.stderr.read()}")
        assert time.monotonic() < deadline, f"never reached {phase}"
        time.sleep(0.02)
    time.sleep(0.05 if wait else 0.3)  # in the pause, or 0.3 s into the phase's own work
    processes = descendants(run.pid)
    start = time.monotonic()
    run.send_signal(sig)
    try:
        err = run.communicate(timeout=30)[1]
    except subprocess.TimeoutExpired:
        os.killpg(run.pid, signal.SIGKILL)
        pytest.fail(f"still running 30 s after {sig.name} in {phase}")
    seconds = time.monotonic() - start
    flag.unlink()
    left = [p for p in processes if alive(p)]
    end = time.monotonic() + SECONDS
    while left and time.monotonic() < end:
        time.sleep(0.05)
        left = [p for p in left if alive(p)]
    assert not left, f"processes left after {sig.name} in {phase}: {left}"
    return run.returncode, seconds, err, sorted(p.name for p in tmp_path.iterdir())


def assert_clean_end(result, sig, prog, ranks=None):
    code, seconds, err, left = result
    if ranks is None:
        assert code == -sig, (code, err)  # the shell's 128 + n: 130 or 143
        assert seconds < SECONDS, seconds
    else:
        assert code != 0, err  # Open MPI's mpirun answers a signal with its own 1
        assert seconds < 1.0 + SECONDS, seconds
    line = f"/usr/bin/python3 -m {prog}: interrupted"
    if ranks is None or mpirun_forwards_output_after_a_signal():
        assert err.splitlines() == [line], err
    else:  # Open MPI 5 shows nothing its ranks write once it got the signal
        assert err.splitlines() in ([line], []), err
    assert left == ["r.json"], left


@pytest.mark.parametrize("path,phase", [
    *[("tensor", phase) for phase in PHASES],
    *[("spacetime", phase) for phase in ["mesh", "compile", "assemble", "coupling", "solve",
                                        "output"]],
    ("slabs", "solve"), ("slabs", "output"),
    ("newmark", "solve"), ("gauss", "assemble"), ("gauss", "solve"),
    ("adapt", "mesh"), ("adapt", "solve"), ("adapt", "output"),
    ("adapt-spacetime", "solve"),
])
def test_ctrl_c_ends_every_phase_of_every_wave_path_at_once(tmp_path, path, phase):
    result = interrupt(tmp_path, ["app.wave", *SMALL_WAVE, *WAVE_PATHS[path]], phase)
    assert_clean_end(result, signal.SIGINT, "app.wave")
    assert (tmp_path / "r.json").read_text() == '{"old": true}\n'


@pytest.mark.parametrize("phase", ["mesh", "compile", "assemble", "solve", "output"])
def test_sigterm_ends_the_ode_program_at_once(tmp_path, phase):
    result = interrupt(tmp_path, ["app.oscillator", "--scene", "ex1"], phase,
                       sig=signal.SIGTERM)
    assert_clean_end(result, signal.SIGTERM, "app.oscillator")
    assert (tmp_path / "r.json").read_text() == '{"old": true}\n'


@pytest.mark.parametrize("path,phase", [("tensor", "compile"), ("spacetime", "output")])
def test_sigterm_ends_a_wave_run_at_once(tmp_path, path, phase):
    result = interrupt(tmp_path, ["app.wave", *SMALL_WAVE, *WAVE_PATHS[path]], phase,
                       sig=signal.SIGTERM)
    assert_clean_end(result, signal.SIGTERM, "app.wave")


def test_a_long_factorization_does_not_swallow_ctrl_c(tmp_path):
    """The report's case: 0.3 s into the whole-domain solve, inside MUMPS (a solve of
    several seconds), the run ends at once; Python's own handler waited for the factor."""
    long_solve = ["app.wave", "--scene", "ex5", "--nx", "300", "--degree", "2", "--elements",
                  "300", "--t-end", "20", "--assembly", "spacetime", "--stabilization",
                  "projection"]
    result = interrupt(tmp_path, long_solve, "solve", wait=0)
    assert_clean_end(result, signal.SIGINT, "app.wave")


def test_a_signal_inside_a_compile_leaves_the_jit_cache_usable(tmp_path):
    """Ended while the C compiler runs (a stand-in that waits, as CC: the compile of a
    cold private cache), the run ends at once, its compiler with it, and the next start
    compiles and runs as usual: no unfinished cache entry for it to wait on."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    cache.mkdir()
    out.mkdir()
    started = tmp_path / "cc.pid"
    compiler = tmp_path / "slow-cc"
    compiler.write_text(f"#!/bin/sh\necho $$ > {started}\nexec sleep 60\n")
    compiler.chmod(0o755)
    command = [PYTHON, "-m", "app.wave", *SMALL_WAVE, "--assembly", "spacetime", "--json",
               str(out / "r.json")]
    run = subprocess.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True,
                           env=launch_environment(PYTHONPATH=str(REPO), CC=str(compiler),
                                                  XDG_CACHE_HOME=str(cache)))
    deadline = time.monotonic() + 120
    while not started.exists() or not started.read_text().strip():
        assert run.poll() is None and time.monotonic() < deadline, run.stderr.read()
        time.sleep(0.02)
    start = time.monotonic()
    run.send_signal(signal.SIGINT)
    err = run.communicate(timeout=30)[1]
    assert run.returncode == -signal.SIGINT and time.monotonic() - start < SECONDS, err
    assert err.splitlines() == ["/usr/bin/python3 -m app.wave: interrupted"], err
    assert not alive(int(started.read_text())), "the compiler outlived the run"
    assert list(out.iterdir()) == []
    again = subprocess.run(command[:-2] + ["--quiet"], cwd=REPO, text=True,
                           capture_output=True, timeout=120,
                           env=launch_environment(PYTHONPATH=str(REPO),
                                                  XDG_CACHE_HOME=str(cache)))
    assert again.returncode == 0 and again.stderr == "", again.stderr


@pytest.mark.mpi
@pytest.mark.parametrize("command,phase,sig", [
    (["app.wave", *SMALL_WAVE, "--assembly", "tensor"], "solve", signal.SIGINT),
    (["app.wave", *SMALL_WAVE, "--assembly", "spacetime"], "compile", signal.SIGTERM),
    (["app.wave", *SMALL_WAVE, "--assembly", "spacetime", "--slabs", "4"], "output",
     signal.SIGINT),
    (["app.oscillator", "--scene", "ex1", "--elements", "40"], "solve", signal.SIGINT),
], ids=["tensor-solve", "spacetime-compile", "slabs-output", "ode-solve"])
def test_a_signal_to_mpirun_ends_every_rank_and_leaves_nothing(tmp_path, command, phase, sig):
    result = interrupt(tmp_path, command, phase, sig=sig, ranks=2)
    assert_clean_end(result, sig, command[0], ranks=2)
    assert (tmp_path / "r.json").read_text() == '{"old": true}\n'


def test_ctrl_c_in_a_users_own_process_is_a_keyboard_interrupt_that_leaves_nothing(
        tmp_path, monkeypatch, capsys):
    """As a library (run_cli in someone's process, not a program), Ctrl-C stays Python's
    KeyboardInterrupt: the run removes its staging folder on the way out and returns 130."""
    import app.common.timing
    from app import wave
    from app.inputs.options import run_cli

    def ctrl_c_in_solve(name):
        if name == "solve":
            raise KeyboardInterrupt

    monkeypatch.setattr(app.common.timing, "_pause_if_asked", ctrl_c_in_solve)
    argv = [*SMALL_WAVE, "--json", str(tmp_path / "r.json"), "--quiet"]
    before = signal.getsignal(signal.SIGINT)  # Python's, or SIG_DFL once gmsh 4.13 has run
    assert run_cli(wave.PROG, wave.main, argv) == 130
    assert capsys.readouterr().err == "/usr/bin/python3 -m app.wave: interrupted\n"
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGINT) is before  # left as it was


def test_a_new_output_folder_goes_with_the_run(tmp_path):
    """An output folder the run made (``--json new/r.json``) is removed with its staging
    folder when a signal ends the run."""
    flag = tmp_path / "flag"
    run = subprocess.Popen([PYTHON, "-m", "app.wave", *SMALL_WAVE, "--json",
                            str(tmp_path / "new" / "r.json")], cwd=REPO,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           env=launch_environment(PYTHONPATH=str(REPO),
                                                  PWR_PAUSE_IN=f"solve:{flag}"))
    deadline = time.monotonic() + 60
    while not flag.exists():
        assert run.poll() is None and time.monotonic() < deadline, run.stderr.read()
        time.sleep(0.02)
    assert (tmp_path / "new").is_dir()
    run.send_signal(signal.SIGTERM)
    run.communicate(timeout=30)
    assert run.returncode == -signal.SIGTERM
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flag"]


# A program that commits three outputs and sends itself SIGINT during the first move.
COMMIT_CUT = """
import os, signal, sys
from mpi4py import MPI
import app.io.output as output
from app.common.interrupts import as_program
as_program("commit")
files = output.RunFiles({"a": [sys.argv[1]], "b": [sys.argv[2]], "c": [sys.argv[3]]},
                        MPI.COMM_WORLD)
for path in sys.argv[1:]:
    files.stage(path).write_text("new")
move = output._move
def move_and_signal(source, target, overwrite):
    move(source, target, overwrite)
    os.kill(os.getpid(), signal.SIGINT)
output._move = move_and_signal
files.commit()
print("not reached", file=sys.stderr)
"""


def test_a_signal_during_the_commit_waits_for_its_end(tmp_path):
    """SIGINT during the moves into place ends the run once every output is there: all of
    them new, none missing, no staging folder, and the process ended by the signal."""
    names = [str(tmp_path / f"{key}.csv") for key in "abc"]
    run = subprocess.run([PYTHON, "-c", COMMIT_CUT, *names], cwd=REPO, text=True,
                         capture_output=True, timeout=60,
                         env=launch_environment(PYTHONPATH=str(REPO)))
    assert run.returncode == -signal.SIGINT, run.stderr
    assert "not reached" not in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv", "c.csv"]
    assert all(Path(name).read_text() == "new" for name in names)


# Rank 1 fails on its own while rank 0 waits for it: run_cli aborts the job from rank 1.
ONE_RANK_FAILS = """
import sys
from mpi4py import MPI
from app.inputs.options import run_program

def main(argv):
    MPI.COMM_WORLD.barrier()  # both ranks have started: rank 0 has its sweeper
    if MPI.COMM_WORLD.rank == 1:
        raise RuntimeError("rank 1 alone")
    MPI.COMM_WORLD.barrier()

sys.exit(run_program("one-rank-fails", main, []))
"""


@pytest.mark.mpi
def test_ranks_ended_by_another_ranks_abort_are_not_called_interrupted(tmp_path):
    """Rank 0, ended by mpirun after rank 1's MPI_Abort, was not interrupted by anyone:
    its sweeper prints no line (rank 1 left a note before aborting), and the note goes."""
    run = subprocess.run(mpirun_prefix(2) + [PYTHON, "-c", ONE_RANK_FAILS], cwd=REPO,
                         text=True, capture_output=True, timeout=120,
                         env=launch_environment(PYTHONPATH=str(REPO), TMPDIR=str(tmp_path),
                                                OMPI_MCA_rmaps_base_oversubscribe="1"))
    assert run.returncode != 0
    assert "RuntimeError: rank 1 alone" in run.stderr
    assert "interrupted" not in run.stderr, run.stderr
    deadline = time.monotonic() + 5  # the sweeper removes the note once rank 0 has ended
    while list(tmp_path.glob("pwr-abort-*")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list(tmp_path.glob("pwr-abort-*")) == []


def test_reading_a_mesh_file_keeps_the_callers_ctrl_c(tmp_path):
    """gmsh 4.13 (Debian 13) gives SIGINT its default action when it starts unless told
    not to: a mesh file read in someone's Python session must leave their handler."""
    from meshes.mesh_file import read_msh
    from tests.test_mesh_file import gmsh_rectangle

    path = tmp_path / "r.msh"
    gmsh_rectangle(path, nx=2, ny=2)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        read_msh(str(path))
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, previous)
