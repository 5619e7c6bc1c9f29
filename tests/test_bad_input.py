"""Bad input as a careless or hostile user gives it: one line naming the option, exit 2.

Every row runs a program on input that must be refused before any work: the exit code is
2, standard error is one line that names the option, there is no traceback, no file is
left in the folder (no staging folder either), and the refusal comes in under 10 s.
"""

import os
import subprocess
import time
import tomllib

import numpy as np
import pytest

from app import oscillator, wave
from app.common.errors import InputError, SolveError
from app.common.launch import launch_environment
from app.inputs.options import run_cli
from tests.conftest import PYTHON, REPO, mpirun_prefix, our_lines, run_module

BIG = "1" + "0" * 400


def folder(d):
    (d / "dir.json").mkdir()
    return d / "dir.json"


def fifo(d):
    os.mkfifo(d / "fifo.json")
    return d / "fifo.json"


def text_file(d, name, content):
    path = d / name
    path.write_bytes(content)
    return path


def msh(d, scale):
    """One unit square cell, scaled, as a Gmsh 2.2 file."""
    nodes = "".join(f"{i + 1} {x * scale} {y * scale} 0\n"
                    for i, (x, y) in enumerate([(0, 0), (1, 0), (1, 1), (0, 1)]))
    return text_file(d, "tiny.msh", ("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n"
                                     f"{nodes}$EndNodes\n$Elements\n1\n1 3 2 1 1 1 2 3 4\n"
                                     "$EndElements\n").encode())


def nodal_csv(d, nodes=21, shift=0.0):
    """x,u,v at the P1 nodes of the default interval [0, 20] (20 elements), the last of
    ``nodes`` rows moved by ``shift``."""
    x = np.linspace(0.0, 20.0, 21)[:nodes]
    x[-1] += shift
    rows = "".join(f"{float(p)!r},0.0,0.0\n" for p in x)
    return text_file(d, "nodal.csv", f"x,u,v\n{rows}".encode())


def checkpoint(d, **changed):
    """A checkpoint of the default run at t = 1 (P1, 21 nodes), some fields changed."""
    import json

    x = np.linspace(0.0, 20.0, 21).tolist()
    data = {"format": "pwr-wave-checkpoint 1", "method": "pwr", "degree": 1,
            "stabilization": "none", "t": 1.0, "x": x, "u": [0.0] * 21, "v": [0.0] * 21,
            "r": [0.0] * 21, **changed}
    return text_file(d, "c.json", json.dumps(data).encode())


def system(d, n):
    eye = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    return text_file(d, "system.toml", f"m = {eye}\nk = {eye}\nu0 = {[1.0] * n}\n".encode())


WAVE = [  # (argv as a function of the folder, the option the message names)
    (lambda d: ["--u0", f"{BIG}*x"], "u0"),
    (lambda d: ["--assembly", "spacetime", "--solver", "amg"], "solver"),  # not SPD
    (lambda d: ["--method", "newmark", "--solver", "amg", "--solver-rtol", "1"], "solver-rtol"),
    (lambda d: ["--method", "gauss", "--solver-rtol", "-1e-3"], "solver-rtol"),
    (lambda d: ["--u0", "1e400"], "u0"),
    (lambda d: ["--force", "1/0"], "force"),
    (lambda d: ["--force", "exp(700*t)"], "force"),
    (lambda d: ["--u0", "1/x"], "u0"),
    (lambda d: ["--u0", "log(x)"], "u0"),
    (lambda d: ["--v0", "1/(x - 10)"], "v0"),
    (lambda d: ["--exact", "1/(x - 3)"], "exact"),
    (lambda d: ["--u0", "x", "--left", "log(1 - t)"], "left"),
    (lambda d: ["--dt-first", "1e-300"], "dt-first"),
    (lambda d: ["--elements", "1000000000000"], "elements"),
    (lambda d: ["--slab-length", "1e-8"], "slab-length"),
    (lambda d: ["--assembly", "spacetime", "--degree", "3", "--nx", "2000", "--elements",
                "21000", "--dt-first", "0.001"], "elements"),  # one space-time system: 908 GB
    (lambda d: ["--method", "newmark", "--elements", "10000000000"], "elements"),
    (lambda d: ["--method", "newmark", "--newmark-gamma", "0.3"], "newmark-gamma"),
    (lambda d: ["--method", "newmark", "--newmark-beta", "0", "--left", "0", "--u0", "sin(x)"],
     "newmark-beta"),
    (lambda d: ["--method", "newmark", "--newmark-beta", "0"], "elements"),
    (lambda d: ["--eps", "1e-320"], "eps"),
    (lambda d: ["--damping", "1e308"], "damping"),
    (lambda d: ["--length", "1e101"], "length"),
    (lambda d: ["--alpha", "1e200"], "alpha"),
    (lambda d: ["--petsc-option", "bogus_option=1"], "petsc-option"),
    (lambda d: ["--petsc-option", "mat_mumps_icntl_14=abc"], "petsc-option"),
    (lambda d: ["--json", folder(d)], "json"),
    (lambda d: ["--json", folder(d), "--overwrite"], "json"),
    (lambda d: ["--json", f"{d}/sub/"], "json"),
    (lambda d: ["--json", "/proc/pwr.json"], "json"),
    (lambda d: ["--json", d / ("a" * 250 + ".json")], "json"),
    (lambda d: ["--json", fifo(d), "--overwrite"], "json"),
    (lambda d: ["--json", d / "a.json", "--final-csv", d / "a.json"], "json"),
    (lambda d: ["--xdmf", d / "r.xdmf", "--final-csv", d / "r.h5"], "xdmf"),
    (lambda d: ["--xdmf", d / "r.xdmf", "--json", d / "r-series.xdmf"], "xdmf"),
    (lambda d: ["--scene", text_file(d, "s.toml", b"nx = 10\n"), "--json", d / "s.toml",
                "--overwrite"], "json"),
    (lambda d: ["--vtx", folder(d).rename(d / "v.bp"), "--overwrite"], "vtx"),
    (lambda d: ["--plot", d / "p.jpg"], "plot"),
    (lambda d: ["--xdmf", d / "f.h5"], "xdmf"),
    (lambda d: ["--slabs", "100"], "slabs"),
    (lambda d: ["--exact", "reflections", "--force", "1"], "exact"),
    (lambda d: ["--left", "5"], "left"),
    (lambda d: ["--scene", text_file(d, "s.toml", b"nx = 10\x00\n")], "scene"),
    (lambda d: ["--scene", text_file(d, "s.toml", b'u0 = "\xff\xfe"\n')], "scene"),
    (lambda d: ["--scene", text_file(d, "s.toml", b"# " + b"x" * (1 << 21) + b"\n")], "scene"),
    (lambda d: ["--scene", text_file(d, "s.toml", b'u0 = "1/x"\n')], "u0"),
    (lambda d: ["--stages", "2"], "stages"),
    # input classes (issue 18)
    (lambda d: ["--length", "1e-300"], "length"),
    (lambda d: ["--height", "1e-160", "--ny", "2"], "height"),
    (lambda d: ["--alpha", "1e-50"], "alpha"),
    (lambda d: ["--t-end", "1e-300"], "t-end"),
    (lambda d: ["--slab-length", "1e-45"], "slab-length"),
    (lambda d: ["--length", "1e-39", "--nx", "100"], "nx"),
    (lambda d: ["--height", "1e-39", "--ny", "100"], "ny"),
    (lambda d: ["--elements", "1"], "elements"),
    (lambda d: ["--nx", "100000000"], "nx"),
    (lambda d: ["--height", "1", "--ny", "10000000000"], "ny"),
    (lambda d: ["--u0", "sin(-" * 150 + "x" + ")" * 150], "u0"),
    (lambda d: ["--force", "-" * 1000 + "t"], "force"),
    (lambda d: ["--petsc-option", "ksp_type=preonly\npc_type=lu"], "petsc-option"),
    (lambda d: ["--json", d / "a\nb.json"], "json"),
    (lambda d: ["--u0", "exp(-x**2)\x1b[2J"], "u0"),
    (lambda d: ["--scene", folder(d)], "scene"),
    (lambda d: ["--mesh", msh(d, 1e-45)], "mesh"),
    # the box (issue 19)
    (lambda d: ["--depth", "1", "--nz", "2"], "depth"),
    (lambda d: ["--height", "1", "--ny", "2", "--depth", "1"], "depth"),
    (lambda d: ["--height", "1", "--ny", "2", "--depth", "1", "--nz", "2", "--assembly",
                "spacetime"], "depth"),  # auto takes the tensor path (issue 28)
    (lambda d: ["--nz", "2"], "nz"),
    (lambda d: ["--back", "0"], "back"),
    (lambda d: ["--height", "1", "--ny", "2", "--depth", "1e-39", "--nz", "100",
                "--method", "gauss"], "nz"),
    (lambda d: ["--height", "1", "--ny", "2", "--depth", "1", "--nz", "100000",
                "--method", "gauss"], "nz"),
    # output and fault classes (issue 18)
    (lambda d: ["--mesh", quad_mesh(d), "--final-csv", d / "quad.msh", "--overwrite"],
     "final-csv"),
    (lambda d: ["--mesh", quad_mesh(d), "--json", linked(d / "quad.msh", d / "q.json"),
                "--overwrite"], "json"),
    (lambda d: ["--mesh", quad_mesh(d), "--json", linked(d / "quad.msh", d / "q.json", True),
                "--overwrite"], "json"),
    (lambda d: ["--scene", text_file(d, "s.toml", f'mesh = "{quad_mesh(d)}"\n'.encode()),
                "--xdmf", d / "quad.xdmf", "--final-csv", d / "quad.msh", "--overwrite"],
     "final-csv"),
    (lambda d: ["--scene", text_file(d, "s.toml", b"nx = 10\n"), "--final-csv",
                linked(d / "s.toml", d / "s.csv", True), "--overwrite"], "final-csv"),
    (lambda d: ["--petsc-option", f"ksp_view=ascii:{d}/view.txt"], "petsc-option"),
    (lambda d: ["--petsc-option", f"ksp_view=:{d}/view.txt:ascii_info_detail"],
     "petsc-option"),
    (lambda d: ["--petsc-option", f"ksp_view_mat=binary:{d}/a.bin:native"], "petsc-option"),
    (lambda d: ["--petsc-option", f"ksp_monitor=ascii:{d}/monitor.txt"], "petsc-option"),
    (lambda d: ["--petsc-option", "ksp_view_mat=binary"], "petsc-option"),
    (lambda d: ["--json", d / ("a" * 5000 + ".json")], "json"),
    (lambda d: ["--json", text_file(d, "f.txt", b"") / "r.json"], "json"),
    (lambda d: ["--json", loop(d)], "json"),
    (lambda d: ["--json", loop(d) / "r.json"], "json"),
    (lambda d: ["--final-csv", dangling(d)], "final-csv"),
    (lambda d: ["--assembly", "tensor", "--method", "gauss"], "method"),
    (lambda d: ["--assembly", "tensor", "--handoff", "residual", "--slabs", 2], "handoff"),
    # probes, energy, checkpoints and nodal data (issue 22)
    (lambda d: ["--probe", "21", "--probe-csv", d / "p.csv"], "probe"),  # outside [0, 20]
    (lambda d: ["--probe", "1,2", "--probe-csv", d / "p.csv"], "probe"),  # 1D: one number
    (lambda d: ["--probe", "abc", "--probe-csv", d / "p.csv"], "probe"),
    (lambda d: ["--probe", "1"], "probe"),
    (lambda d: ["--probe-csv", d / "p.csv"], "probe-csv"),
    (lambda d: ["--probe", "1", "--probe-csv", d / "p.csv", "--assembly", "spacetime",
                "--slabs", 2], "probe"),
    (lambda d: ["--mesh", quad_mesh(d), "--probe", "5,5", "--probe-csv", d / "p.csv",
                "--assembly", "tensor", "--elements", 4, "--t-end", 0.1], "probe"),
    (lambda d: ["--energy", d / "e.csv", "--assembly", "spacetime"], "energy"),
    (lambda d: ["--checkpoint", d / "c.json", "--assembly", "spacetime"], "checkpoint"),
    (lambda d: ["--restart", text_file(d, "c.json", b"{}")], "restart"),
    (lambda d: ["--restart", text_file(d, "c.json", b"not json")], "restart"),
    (lambda d: ["--restart", checkpoint(d, degree=2)], "restart"),
    (lambda d: ["--restart", checkpoint(d, t=60.0)], "restart"),
    (lambda d: ["--restart", checkpoint(d, r=None)], "restart"),
    (lambda d: ["--restart", checkpoint(d, x=[0.0, 1.0])], "restart"),
    (lambda d: ["--restart", checkpoint(d), "--assembly", "spacetime"], "restart"),
    (lambda d: ["--restart", checkpoint(d), "--u0-file", nodal_csv(d)], "u0-file"),
    (lambda d: ["--u0-file", text_file(d, "u0.csv", b"x,u\n0,1\n")], "u0-file"),
    (lambda d: ["--u0-file", text_file(d, "u0.csv", b"x,u,v\n0,1,nan\n")], "u0-file"),
    (lambda d: ["--u0-file", text_file(d, "u0.csv", b"x,u,v\n0,one,2\n")], "u0-file"),
    (lambda d: ["--u0-file", nodal_csv(d, nodes=20)], "u0-file"),  # 20 rows, 21 nodes
    (lambda d: ["--v0-file", nodal_csv(d, shift=0.5)], "v0-file"),
    (lambda d: ["--u0-file", nodal_csv(d), "--u0", "x"], "u0-file"),
    (lambda d: ["--restart", checkpoint(d), "--checkpoint", d / "c.json", "--overwrite"],
     "checkpoint"),  # the next checkpoint on the one it reads
    (lambda d: ["--v0-file", nodal_csv(d), "--final-csv", d / "nodal.csv", "--overwrite"],
     "final-csv"),
    # --adapt (issue 20)
    (lambda d: ["--adapt"], "adapt"),  # no slabs
    (lambda d: ["--adapt", "--slabs", 2, "--height", 1, "--ny", 2, "--adapt-cells",
                "triangle"], "adapt"),  # 8 | 2?
    (lambda d: ["--adapt", "--slabs", 2, "--height", 1, "--ny", 12, "--nx", 24,
                "--adapt-coarse", 6, "--adapt-cells", "triangle"], "adapt"),  # in halves
    (lambda d: ["--adapt", "--slabs", 2, "--height", 1, "--ny", 8, "--nx", 16,
                "--adapt-transfer", "project", "--adapt-cells", "triangle"],
     "adapt"),  # triangles interpolate
    (lambda d: ["--adapt", "--slabs", 2, "--height", 1, "--ny", 2, "--depth", 1, "--nz", 2,
                "--adapt-cells", "quadrilateral"], "adapt-cells"),  # the box's own cells
    (lambda d: ["--adapt", "--slabs", 2, "--adapt-cells", "triangle"], "adapt-cells"),
    (lambda d: ["--adapt", "--slabs", 2, "--height", 1, "--ny", 8, "--nx", 16,
                "--assembly", "spacetime"], "adapt"),  # 2D: the tensor path only
    (lambda d: ["--adapt", "--slabs", 2, "--method", "newmark"], "adapt"),
    (lambda d: ["--adapt", "--slabs", 2, "--assembly", "spacetime", "--handoff", "residual"],
     "adapt"),  # the space-time variant hands off weakly between meshes
]

OSCILLATOR = [
    (lambda d: ["--force", "1/0"], "force"),
    (lambda d: ["--force", "exp(800*t)"], "force"),
    (lambda d: ["--force", "1/(t - 5)", "--t-end", "10", "--elements", "10"], "force"),
    (lambda d: ["--u0", "1e400"], "u0"),
    (lambda d: ["--newmark-dt", "1e-9"], "newmark-dt"),
    (lambda d: ["--elements", "100000000"], "elements"),
    (lambda d: ["--newmark-dt", "0.5", "--newmark-gamma", "0.4"], "newmark-gamma"),
    (lambda d: ["--newmark-dt", "2.5", "--newmark-beta", "0"], "newmark-dt"),
    (lambda d: ["--dt-first", "1e-300"], "dt-first"),
    (lambda d: ["--eps", "1e-320"], "eps"),
    (lambda d: ["--m", "1e101"], "m"),
    (lambda d: ["--c", "1e308"], "c"),
    (lambda d: ["--petsc-option", "ksp_typo=gmres"], "petsc-option"),
    (lambda d: ["--system", text_file(d, "y.toml", b"m = 1\x00\n")], "system"),
    (lambda d: ["--system", text_file(d, "y.toml", b'force = ["\xff"]\n')], "system"),
    (lambda d: ["--system", system(d, 40)], "system"),
    (lambda d: ["--system", system(d, 2), "--json", d / "system.toml", "--overwrite"], "json"),
    (lambda d: ["--csv", d / "a.csv", "--json", d / "a.csv"], "json"),
    (lambda d: ["--csv", folder(d)], "csv"),
    (lambda d: ["--json", "/proc/pwr.json"], "json"),
    (lambda d: ["--plot", fifo(d), "--overwrite"], "plot"),
    # input classes (issue 18)
    (lambda d: ["--t-end", "1e-300"], "t-end"),
    (lambda d: ["--dt-second", "1e-45"], "dt-second"),
    (lambda d: ["--newmark-dt", "1e-300"], "newmark-dt"),
    (lambda d: ["--gauss-dt", "1e-45"], "gauss-dt"),
    (lambda d: ["--m", "1e-300"], "m"),
    (lambda d: ["--k", "-1e-300"], "k"),
    (lambda d: ["--system", text_file(d, "y.toml", b"m = [[1e-50, 0], [0, 1e-50]]\n")], "m"),
    (lambda d: ["--elements", "1", "--dt-first", "1"], "elements"),
    (lambda d: ["--t-end", "1e-39", "--elements", "100"], "elements"),
    (lambda d: ["--force", "sin(-" * 150 + "t" + ")" * 150], "force"),
    (lambda d: ["--force", "t" + "**t" * 3000], "force"),
    (lambda d: ["--petsc-option", "ksp_type=pre\x1b[2Jonly"], "petsc-option"),
    (lambda d: ["--csv", d / "a\tb.csv"], "csv"),
    # output and fault classes (issue 18)
    (lambda d: ["--system", system(d, 2), "--csv", linked(d / "system.toml", d / "y.csv", True),
                "--overwrite"], "csv"),
    (lambda d: ["--system", system(d, 2), "--json", linked(d / "system.toml", d / "y.json"),
                "--overwrite"], "json"),
    (lambda d: ["--scene", text_file(d, "s.toml", f'system = "{system(d, 2)}"\n'.encode()),
                "--csv", d / "system.toml", "--overwrite"], "csv"),
    (lambda d: ["--petsc-option", f"ksp_view=hdf5:{d}/view.h5"], "petsc-option"),
    (lambda d: ["--petsc-option", f"ksp_converged_reason=ascii:{d}/reason.txt"],
     "petsc-option"),
    (lambda d: ["--petsc-option", f"ksp_view_solution=vtk:{d}/x.vtk"], "petsc-option"),
    (lambda d: ["--csv", "/".join([str(d)] + ["a"] * 2500) + ".csv"], "csv"),
    (lambda d: ["--json", loop(d), "--overwrite"], "json"),
    (lambda d: ["--csv", text_file(d, "f.txt", b"") / "u.csv"], "csv"),
]

KLEIN_GORDON, ELASTODYNAMICS = "klein_gordon", "elastodynamics"
EXAMPLES = [  # (the script in examples/, argv, the option the message names)
    (KLEIN_GORDON, ["--b", "nan"], "b"),
    (KLEIN_GORDON, ["--b", "1e400"], "b"),
    (KLEIN_GORDON, ["--b", "-1e10", "--nx", "0"], "nx"),  # a negative value is a value
    (KLEIN_GORDON, ["--assembly", "tensor"], "assembly"),  # its own forms: space-time only
    (ELASTODYNAMICS, ["--height", "1", "--ny", "2", "--assembly", "tensor"], "assembly"),
    (ELASTODYNAMICS, ["--rho", "inf"], "rho"),
    (ELASTODYNAMICS, ["--lame-mu", "inf"], "lame-mu"),
    (ELASTODYNAMICS, ["--height", "1", "--ny", "2", "--rho", "1e-300"], "rho"),
    (ELASTODYNAMICS, ["--height", "1", "--ny", "2", "--lame-lambda", "-1e10"], "lame-lambda"),
    (ELASTODYNAMICS, ["--mode", "bogus"], "mode"),
]


# what a message shows of Python itself instead of the user's input (issue 30, item 5)
REPR_NOISE = ("object at 0x", "np.float64(", "np.int64(", "array(", "<class ", "<function ",
              "Traceback", "PosixPath(", "dict_keys(", "frozenset(")


def assert_plain(line):
    """One line that quotes what the user gave, not Python's representations of it."""
    assert "\n" not in line.strip() and not any(noise in line for noise in REPR_NOISE), line


def refused(program, argv, key, tmp_path, capsys):
    before = set(tmp_path.iterdir())
    start = time.perf_counter()
    code = run_cli(program.PROG, program.main, [str(a) for a in argv])
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert_plain(err)
    # the option at fault leads the message (argparse's own: "argument --degree: ...")
    assert err.partition(": error: ")[2].startswith((f"--{key}:", f"argument --{key}:")), err
    assert set(tmp_path.iterdir()) == before  # nothing written, no staging folder left
    assert elapsed < 10


@pytest.mark.parametrize("row", range(len(WAVE)))
def test_the_wave_program_refuses(row, tmp_path, capsys):
    make, key = WAVE[row]
    argv = make(tmp_path)
    refused(wave, argv, key, tmp_path, capsys)


@pytest.mark.parametrize("row", range(len(OSCILLATOR)))
def test_the_oscillator_refuses(row, tmp_path, capsys):
    make, key = OSCILLATOR[row]
    argv = make(tmp_path)
    refused(oscillator, argv, key, tmp_path, capsys)


@pytest.mark.parametrize("row", range(len(EXAMPLES)))
def test_the_examples_refuse_the_same_way(row, tmp_path, capsys):
    """The examples' own options go through the programs' checks (app/inputs/options.py)."""
    import importlib.util

    name, argv, key = EXAMPLES[row]
    spec = importlib.util.spec_from_file_location(name, REPO / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    refused(module, argv, key, tmp_path, capsys)


def test_a_bare_scene_name_is_the_shipped_scene(tmp_path, monkeypatch):
    """A folder or file named like a shipped scene does not hide it; ./NAME reads the local
    one (here a folder: refused as such)."""
    from app.inputs.options import load_scene, scene_file

    monkeypatch.chdir(tmp_path)
    (tmp_path / "ex5").mkdir()
    (tmp_path / "fig7").write_text("nx = 3\n")
    assert scene_file("ex5") == REPO / "scenes" / "ex5.toml"
    assert load_scene("fig7") == tomllib.loads((REPO / "scenes" / "fig7.toml").read_text())
    assert load_scene("./fig7") == {"nx": 3}
    with pytest.raises(InputError, match="is a folder"):
        load_scene("./ex5")


@pytest.mark.parametrize("error, code", [(InputError("json", "a\nb\x1b[2J"), 2),
                                         (SolveError("line\r\nbreak"), 1)])
def test_a_message_is_one_line_whatever_it_quotes(error, code, capsys):
    """Control characters in a message are written as their escapes."""
    def main(argv):
        raise error

    assert run_cli("prog", main, []) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\x1b" not in err and ("a\\nb\\x1b[2J" in err or
                                                            "line\\r\\nbreak" in err)


def test_the_table_is_large():
    assert len(WAVE) + len(OSCILLATOR) >= 60


@pytest.mark.mpi
@pytest.mark.parametrize("module, argv, key", [
    ("app.wave", ["--json", "/proc/pwr.json"], "json"),
    ("app.oscillator", ["--force", "1/0", "--elements", "4"], "force"),
    ("app.wave", ["--petsc-option", "bogus_option=1"], "petsc-option"),
    ("app.wave", ["--length", "1e-300"], "length"),
])
def test_refused_under_mpirun_too(module, argv, key, tmp_path):
    result = run_module(module, *argv, ranks=2, cwd=tmp_path, timeout=60)
    assert result.returncode == 2, result.stderr
    # one line of ours (once, not once a rank); the rest is mpirun's own report of the exit
    ours = our_lines(result.stderr)
    assert len(ours) == 1 and f"--{key}" in ours[0] and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.mpi
@pytest.mark.parametrize("kind, code, words", [("input", 2, "error: --length: rank 0 came"),
                                               ("solve", 1, "solve failed: rank 0 came")])
def test_the_line_is_out_when_rank_0_meets_the_mistake_last(kind, code, words):
    # mpirun (Open MPI 5) ends the job at the first rank that exits non-zero: the others
    # wait for rank 0's line
    command = [*mpirun_prefix(2), PYTHON, str(REPO / "tests" / "scripts" / "late_rank_0.py"),
               kind]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60,
                            env=launch_environment(PYTHONPATH=str(REPO)))
    assert result.returncode == code, result.stderr
    ours = [line for line in result.stderr.splitlines() if line.startswith("/usr/bin/python3")]
    assert ours == [f"/usr/bin/python3 -m app.late: {words} last"], result.stderr
    assert "left before rank 0" not in result.stderr


@pytest.mark.parametrize("option", ["mat_mumps_icntl_7=0", "ksp_converged_reason=",
                                    "pc_factor_mat_ordering_type=rcm"])
def test_options_that_petsc_reads_are_taken(option, tmp_path, capsys):
    """Names read at set-up (a MUMPS control) and at solve time (a report after the solve)."""
    out = tmp_path / "r.json"
    code = run_cli(wave.PROG, wave.main, ["--petsc-option", option, "--json", str(out),
                                          "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert out.exists()


# helpers of the output and fault classes (issue 18)
QUAD = """$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 1 1 0\n4 0 1 0
$EndNodes\n$Elements\n1\n1 3 2 1 1 1 2 3 4\n$EndElements\n"""


def quad_mesh(d):
    """A Gmsh file of one unit square (an input of --mesh)."""
    return text_file(d, "quad.msh", QUAD.encode())


def linked(target, name, symbolic=False):
    """Another name of an input: a hard link, or a symlink."""
    (name.symlink_to if symbolic else name.hardlink_to)(target)
    return name


def loop(d):
    """A symlink pointing at itself."""
    (d / "loop").symlink_to("loop")
    return d / "loop"


def dangling(d):
    """A symlink to nothing: the name is taken all the same."""
    (d / "dangling.csv").symlink_to(d / "nowhere")
    return d / "dangling.csv"
