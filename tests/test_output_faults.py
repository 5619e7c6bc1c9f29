"""Faults while a run writes: a name taken meanwhile, a full disk, Ctrl-C (issue 18).

Each ends in one line on stderr naming the option and the file (or "interrupted"), its own
exit code (2: another run took the name, 1: the disk failed, 130: Ctrl-C), and nothing of
the run on disk: no output, no staging folder, and whatever appeared meanwhile untouched.
"""

import errno
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from app import oscillator
from app.inputs.options import run_cli
from tests.conftest import (
    PYTHON,
    REPO,
    mpirun_forwards_output_after_a_signal,
    mpirun_prefix,
    our_lines,
    run_module,
)

OTHER = b"the other run's file\n"


def one_line(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def run_oscillator(folder, *extra):
    return run_cli(oscillator.PROG, oscillator.main,
                   ["--scene", "ex1", "--quiet", "--csv", str(folder / "a.csv"),
                    "--json", str(folder / "r.json"), *map(str, extra)])


@pytest.fixture
def appears(monkeypatch):
    """The paths appended to the list appear (another run's files) just before the commit."""
    from app.io.output import RunFiles

    real, names = RunFiles.commit, []

    def commit(self):
        for path in names:
            Path(path).write_bytes(OTHER)
        real(self)

    monkeypatch.setattr(RunFiles, "commit", commit)
    return names


@pytest.mark.parametrize("name, key", [("a.csv", "csv"), ("r.json", "json")])
def test_a_name_taken_after_the_check_is_never_replaced(name, key, appears, tmp_path, capsys):
    """The CSV moves first, the JSON after it: the JSON's conflict undoes the CSV's move."""
    appears.append(tmp_path / name)
    assert run_oscillator(tmp_path) == 2
    err = one_line(capsys)
    assert f"--{key}:" in err and name in err and "appeared" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no staging folder either
    assert (tmp_path / name).read_bytes() == OTHER


def test_a_dangling_symlink_is_a_taken_name_before_any_work(tmp_path, capsys):
    """The name is taken even if its target is not there: refused up front (the commit would
    refuse it too, but only after the whole run and with a misleading "appeared")."""
    (tmp_path / "r.json").symlink_to(tmp_path / "nowhere")
    assert run_oscillator(tmp_path) == 2
    err = one_line(capsys)
    assert "--json:" in err and "exists; pass --overwrite" in err
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]
    assert os.readlink(tmp_path / "r.json") == str(tmp_path / "nowhere")


def test_with_overwrite_a_name_taken_meanwhile_is_replaced(appears, tmp_path, capsys):
    """The variant that differs: --overwrite replaces what appeared (the user asked)."""
    appears.append(tmp_path / "r.json")
    assert run_oscillator(tmp_path, "--overwrite") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "r.json"]
    assert (tmp_path / "r.json").read_text().startswith("{")


@pytest.mark.parametrize("late", ["u.bp", "r.json"])
def test_a_folder_output_is_never_put_onto_a_name_taken_meanwhile(late, tmp_path):
    """A VTX folder moves by claiming its name (mkdir) first; a JSON taken after it undoes
    the folder's move. Driven through RunFiles: this DOLFINx has no VTX writer."""
    from mpi4py import MPI

    from app.common.errors import InputError
    from app.io.output import RunFiles

    files = RunFiles({"vtx": [tmp_path / "u.bp"], "json": [tmp_path / "r.json"]},
                     MPI.COMM_WORLD)
    files.stage(tmp_path / "u.bp").mkdir()
    (files.stage(tmp_path / "u.bp") / "data.0").write_bytes(b"ours")
    files.stage(tmp_path / "r.json").write_text("{}\n")
    if late == "u.bp":
        (tmp_path / late).mkdir()
        (tmp_path / late / "theirs").write_bytes(OTHER)
    else:
        (tmp_path / late).write_bytes(OTHER)
    with pytest.raises(InputError) as caught:
        files.commit()
    assert caught.value.key == ("vtx" if late == "u.bp" else "json")
    assert sorted(p.name for p in tmp_path.iterdir()) == [late]
    if late == "u.bp":
        assert [p.name for p in (tmp_path / late).iterdir()] == ["theirs"]
    else:
        assert (tmp_path / late).read_bytes() == OTHER


def test_an_enospc_while_writing_is_one_line_and_exit_1(monkeypatch, tmp_path, capsys):
    """A writer's OSError (the disk filling up) names the option and its file."""
    import app.cli.oscillator_run  # where the program looks the writer up

    def full(path, header, rows):
        Path(path).write_bytes(b"t,u,v\n0,")  # a part written, as a real full disk does
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(app.cli.oscillator_run, "write_csv", full)
    assert run_oscillator(tmp_path) == 1
    err = one_line(capsys)
    assert "--csv:" in err and str(tmp_path / "a.csv") in err and "No space left" in err
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def small_disk(tmp_path):
    """A 64 KiB tmpfs (needs root); unmounted afterwards."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount program to make a small tmpfs with (Debian's package mount)")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs to fill: {mounted.stderr.strip()}")
    yield disk
    for _ in range(50):  # the writers' file handles close a moment after the run
        if subprocess.run(["umount", str(disk)], capture_output=True).returncode == 0:
            return
        time.sleep(0.1)
    subprocess.run(["umount", "-l", str(disk)], check=True)


SLABS = ["--slabs", "2", "--nx", "80", "--elements", "400"]


@pytest.mark.parametrize("program, argv, key, name, named", [
    ("app.wave", ["--scene", "ex5", "--assembly", "spacetime", "--xdmf"], "xdmf", "u.xdmf",
     "u.xdmf"),  # u.h5: 66 kB
    # the tensor path writes the series during the run, before the whole field
    ("app.wave", ["--scene", "ex5", "--assembly", "tensor", "--xdmf"], "xdmf", "u.xdmf",
     "u-series.xdmf"),
    ("app.wave", ["--scene", "ex5", *SLABS, "--xdmf"], "xdmf", "u.xdmf", "u-series.xdmf"),
    ("app.oscillator", ["--scene", "ex1", "--elements", "2000", "--csv"], "csv", "a.csv",
     "a.csv"),
])
def test_a_full_disk_is_one_line_exit_1_and_nothing_left(program, argv, key, name, named,
                                                          small_disk):
    """A real full disk: HDF5's failure inside DOLFINx's XDMF writer (a RuntimeError, after
    HDF5's own error stack, which must not reach the terminal) at the end of the run and,
    in slabs and on the tensor path, during the solve (the series, the file named); and a
    CSV's OSError."""
    result = subprocess.run([PYTHON, "-m", program, "--quiet", *argv, str(small_disk / name)],
                            cwd=REPO, capture_output=True, text=True, timeout=120,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--{key}:" in lines[0], result.stderr
    assert f"{small_disk / named}'" in lines[0], result.stderr
    assert "space" in lines[0]  # "No space left on device", or HDF5's error with 0 bytes free
    assert list(small_disk.iterdir()) == []


@pytest.mark.mpi
@pytest.mark.parametrize("program, argv, key, name", [
    ("app.wave", ["--scene", "ex5", "--assembly", "spacetime", "--xdmf"], "xdmf",
     "u.xdmf"),  # written collectively
    ("app.oscillator", ["--scene", "ex1", "--elements", "2000", "--csv"], "csv", "a.csv"),
])
def test_a_full_disk_under_mpirun_is_one_line_of_ours(program, argv, key, name, small_disk):
    """Every rank learns of the fault (the CSV is rank 0's alone) and none is left waiting
    or aborting in a half-closed HDF5 file's destructor; the rest is mpirun's report."""
    result = run_module(program, "--quiet", *argv, small_disk / name, ranks=2, timeout=60)
    assert result.returncode == 1, result.stderr
    ours = our_lines(result.stderr)
    assert len(ours) == 1 and f"--{key}:" in ours[0] and name in ours[0], result.stderr
    assert "Traceback" not in result.stderr and "terminate called" not in result.stderr
    assert list(small_disk.iterdir()) == []


def start_long_run(folder, ranks=None):
    """A wave run of about 8 s that writes into ``folder``, returned once its staging
    folder is there (the checks are passed and the solve is starting)."""
    command = [PYTHON, "-m", "app.wave", "--scene", "ex5", "--nx", "50", "--elements",
               "12000", "--json", folder / "r.json", "--quiet"]
    if ranks is not None:
        command = mpirun_prefix(ranks) + command
    run = subprocess.Popen(list(map(str, command)), cwd=REPO, stderr=subprocess.PIPE,
                           text=True, env=dict(os.environ, PYTHONPATH=str(REPO),
                                               OMPI_MCA_rmaps_base_oversubscribe="1"))
    deadline = time.monotonic() + 60
    while not any(p.name.startswith(".pwr-") for p in folder.iterdir()):
        assert run.poll() is None and time.monotonic() < deadline, run.stderr.read()
        time.sleep(0.05)
    return run


SWEPT = 10.0  # s: a sweeper's rmtree of a staging folder, against mpirun's exit


def test_ctrl_c_is_one_line_exit_130_and_nothing_left(tmp_path):
    run = start_long_run(tmp_path)
    time.sleep(0.5)
    run.send_signal(signal.SIGINT)
    err = run.communicate(timeout=60)[1]
    assert run.returncode == -signal.SIGINT, err  # ended by the signal: a shell's 130
    assert err.strip() == "/usr/bin/python3 -m app.wave: interrupted"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.mpi
def test_ctrl_c_under_mpirun_ends_every_rank_and_leaves_nothing(tmp_path):
    """mpirun ends its ranks on SIGINT (no rank may wait forever for another); the staging
    folder goes with them (app/common/interrupts.py's sweeper), and the next run finds the
    folder empty. mpirun does not wait for rank 0's sweeper (a process in a session of its
    own), which removes the folder a moment after the ranks end: on a loaded machine
    (Debian 13, three busy loops on 2 cores) 2 of 5 runs still saw it when mpirun
    returned, so the folder has SWEPT seconds to go."""
    run = start_long_run(tmp_path, ranks=2)
    time.sleep(0.5)
    run.send_signal(signal.SIGINT)
    err = run.communicate(timeout=60)[1]
    assert run.returncode != 0
    shown = ["/usr/bin/python3 -m app.wave: interrupted"]  # Open MPI 5 shows no rank's
    assert err.strip() in shown + ([] if mpirun_forwards_output_after_a_signal() else [""])
    deadline = time.monotonic() + SWEPT
    while list(tmp_path.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list(tmp_path.iterdir()) == []
    assert run_cli(oscillator.PROG, oscillator.main,
                   ["--scene", "ex1", "--quiet", "--json", str(tmp_path / "o.json")]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["o.json"]


def test_a_killed_run_leaves_its_staging_folder_to_the_next_run(tmp_path):
    """SIGKILL to the run and its sweeper (nothing can clean up after that): the next run
    removes the staging folder (its marker, its pid gone)."""
    run = start_long_run(tmp_path)
    for child in children(run.pid):
        os.kill(child, signal.SIGKILL)
    run.kill()
    run.communicate(timeout=60)
    assert [p.name[:5] for p in tmp_path.iterdir()] == [".pwr-"]
    for left in tmp_path.iterdir():
        gone_by(int(left.name.split("-")[1]), time.monotonic() + 30)
    assert run_cli(oscillator.PROG, oscillator.main,
                   ["--scene", "ex1", "--quiet", "--json", str(tmp_path / "o.json")]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["o.json"]


def children(pid):
    """The processes whose parent is ``pid`` (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(stat.parent.name))
        except (OSError, ValueError):
            pass
    return found


def gone_by(pid, deadline):
    """Wait until process ``pid`` has ended (a failure after ``deadline``)."""
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        assert time.monotonic() < deadline, f"process {pid} still runs"
        time.sleep(0.1)


@pytest.mark.mpi
@pytest.mark.parametrize("phase, rank", [("output", 1), ("output", 0), ("postprocess", 1)])
def test_a_bug_on_one_rank_after_the_solve_ends_every_rank_at_once(phase, rank, tmp_path):
    """A fault injected after the solve (PWR_FAIL_IN, app/common/timing.py) on one rank:
    every rank ends within 2 s of it, with one line of ours naming the rank and the
    error before its traceback (the rest is mpirun's report), and nothing of the run is
    left, its staging folder swept (issue 30, item 2)."""
    from tests.conftest import launch_environment

    flag = tmp_path / "fault"
    command = [*mpirun_prefix(2), PYTHON, "-m", "app.wave", "--nx", 16, "--elements", 8,
               "--t-end", 2, "--quiet", "--json", tmp_path / "r.json", "--final-csv",
               tmp_path / "u.csv"]
    result = subprocess.run(list(map(str, command)), cwd=REPO, capture_output=True, text=True,
                            timeout=120, env=launch_environment(
                                PYTHONPATH=str(REPO), PWR_FAIL_IN=f"{phase}:{rank}:{flag}"))
    ended = time.time()
    assert result.returncode != 0, result.stderr
    assert ended - float(flag.read_text()) < 2.0
    ours = our_lines(result.stderr)
    assert ours == [f"/usr/bin/python3 -m app.wave: internal error on rank {rank}: "
                    f"RuntimeError: a fault injected in the {phase} phase (PWR_FAIL_IN)"], \
        result.stderr
    flag.unlink()
    deadline = time.monotonic() + SWEPT
    while list(tmp_path.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list(tmp_path.iterdir()) == []
