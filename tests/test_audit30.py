"""The audit of the newer features (issue 30): its cases, by class, as the user typed them.

Each case ended in exit 0 with a wrong or ignored answer, or in a traceback; each must now
end in exit 2 and one line that names the option, with nothing written. The classes are
those of docs/reliability.md: an option the run's path ignores (1, 4), a data file's
values checked as an option's are (5), a message that says what is true (6).
"""

import json

import numpy as np
import pytest

from app.cli.wave_options import OPTIONS
from app.common.errors import InputError
from app.inputs.options import convert, run_cli
from app.wave import PROG, main
from tests.test_bad_input import assert_plain, checkpoint, nodal_csv

# the default interval [0, 20] of 20 P1 cells, as the checkpoint and CSV files below
BASE = ["--elements", 8, "--t-end", 2]
BOX = ["--length", 1, "--height", 1, "--depth", 1, "--nx", 2, "--ny", 2, "--nz", 2,
       "--u0", "sin(pi*x)"]
RECTANGLE = ["--height", 2, "--nx", 16, "--ny", 8]
NODES = np.linspace(0.0, 20.0, 21).tolist()


def state(folder, name, **changed):
    """A checkpoint of the default run at t = 1, some fields replaced (JSON's NaN too)."""
    data = json.loads(checkpoint(folder).read_text())
    path = folder / f"{name}.json"
    path.write_text(json.dumps({**data, **changed}))
    return path


IGNORED = [  # an option the path does not use (classes 1 and 4)
    (["--adapt", "--slabs", 2, "--restart", "{checkpoint}"], "restart"),
    (["--adapt", "--slabs", 2, "--u0-file", "{u0}"], "u0-file"),
    (["--adapt", "--slabs", 2, "--v0-file", "{u0}"], "v0-file"),
    (["--adapt", "--slabs", 2, "--checkpoint", "{folder}/a.json"], "checkpoint"),
    (["--adapt", "--slabs", 2, "--probe", 7, "--probe-csv", "{folder}/a.csv"], "probe"),
    (["--adapt", "--slabs", 2, "--energy", "{folder}/a.csv"], "energy"),
    (RECTANGLE + ["--adapt", "--slabs", 2, "--energy", "{folder}/a.csv"], "energy"),  # 2D too
    (RECTANGLE + ["--adapt", "--slabs", 2, "--probe", "7,1", "--probe-csv", "{folder}/a.csv"],
     "probe"),
    (["--method", "newmark", "--petsc-option", "foo_bar=3"], "petsc-option"),
    (["--adapt-coarse", 4], "adapt-coarse"),
    (["--solver", "mumps", "--solver-rtol", 1e-6], "solver-rtol"),
    (["--handoff", "residual"], "handoff"),  # auto took the whole domain, which drops it
    (["--method", "gauss", "--eps", 1e-6], "eps"),
    (["--slab-rebuild"], "slab-rebuild"),
    (BOX + ["--plot", "{folder}/a.png"], "plot"),  # a blank picture
    (BOX + ["--xdmf", "{folder}/a.xdmf"], "xdmf"),  # a traceback after the solve
]
DATA = [  # a data file's values (class 5), each as the audit found it or a variant
    (["--restart", "{nan}"], "restart", "not finite"),
    (["--restart", "{infinite}"], "restart", "not finite"),
    (["--restart", "{huge}"], "restart", "beyond 1e+100"),
    (["--restart", "{nested}"], "restart", "lists of numbers"),
    (["--restart", "{strings}"], "restart", "lists of numbers"),
    (["--restart", "{flag}"], "restart", "lists of numbers"),
    (["--u0-file", "{huge_csv}"], "u0-file", "beyond 1e+100"),
    (["--v0-file", "{huge_csv}"], "v0-file", "beyond 1e+100"),
    (["--solver", "amg", "--solver-rtol", 1e-300], "solver-rtol", "below 1e-15"),  # no end
]
RANGES = [  # a number beyond its option's bound (class 4), caught at the bound by construction
    (["--adapt", "--slabs", 2, "--adapt-threshold", 2], "adapt-threshold", "<= 1"),  # none fine
    (["--window", 4, "--time-rtol", 1], "time-rtol", "< 1"),
    (["--window", 4, "--alpha-circulant", 1.5], "alpha-circulant", "< 1"),
    (["--solver", "amg", "--solver-rtol", 1], "solver-rtol", "< 1"),
]
MESSAGES = [  # what the message says (class 6)
    (["--restart", "{long_ago}"], "restart", "t = -1e+300: a run's time starts at 0"),
    (["--restart", "{text_degree}"], "restart", "--degree '1', not 1"),
    (["--length", 2, "--probe", "2.0000000001", "--probe-csv", "{folder}/a.csv"], "probe",
     "the point 2.0000000001 is outside the domain [0, 2.0]"),  # was "the point 2"
    # variants, tried when the class was fixed
    (["--restart", "{text_time}"], "restart", "t = 'one': a checkpoint's t is a finite "
     "number"),  # was "--t-end 2 must come after it"
    (["--u0-file", "{word_csv}"], "u0-file", "holds a value that is no number: 'abc'"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("audit")
    huge = folder / "huge.csv"
    huge.write_text("x,u,v\n" + "".join(f"{x!r},{1e200 if i == 3 else 0.0},0.0\n"
                                        for i, x in enumerate(NODES)))
    word = folder / "word.csv"  # Python's own words were: could not convert string to float
    word.write_text("x,u,v\n" + "".join(f"{x!r},{'abc' if i == 3 else 0.0},0.0\n"
                                        for i, x in enumerate(NODES)))
    zeros = [0.0] * 21
    return {"folder": folder, "u0": nodal_csv(folder), "checkpoint": checkpoint(folder),
            "nan": state(folder, "nan", u=[float("nan")] + zeros[1:]),
            "infinite": state(folder, "infinite", r=zeros[1:] + [float("inf")]),
            "huge": state(folder, "huge", v=[1e200] + zeros[1:]),
            "nested": state(folder, "nested", u=[[0.0]] * 21),
            "strings": state(folder, "strings", u=["0"] * 21),
            "flag": state(folder, "flag", v=[True] * 21),
            "long_ago": state(folder, "long_ago", t=-1e300),
            "text_degree": state(folder, "text_degree", degree="1"),
            "text_time": state(folder, "text_time", t="one"),
            "huge_csv": huge, "word_csv": word}


def refused(argv, files, capsys) -> str:
    """The one line of a refusal (exit 2), nothing written."""
    words = [str(a).format(**{k: str(v) for k, v in files.items()}) for a in BASE + argv]
    assert run_cli(PROG, main, words + ["--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert_plain(err[0])
    assert not list(files["folder"].glob("a.*"))
    return err[0]


@pytest.mark.parametrize("argv, flag", IGNORED)
def test_an_ignored_option_is_refused(argv, flag, files, capsys):
    assert f"--{flag}:" in refused(argv, files, capsys)


@pytest.mark.parametrize("argv, flag, said", DATA + RANGES + MESSAGES)
def test_a_data_file_is_checked_as_an_option_is(argv, flag, said, files, capsys):
    line = refused(argv, files, capsys)
    assert f"--{flag}:" in line and said in line


@pytest.mark.parametrize("option", [o for o in OPTIONS if o.maximum is not None],
                         ids=lambda o: o.key)
def test_every_bounded_option_is_refused_beyond_its_bound(option):
    """The bound is the option's, not one check's: just beyond it is refused, at it as the
    option says (a fraction of 1 is taken, a tolerance of 1 is not)."""
    beyond = option.maximum * (1 + 1e-12)
    with pytest.raises(InputError) as caught:
        convert(option, repr(beyond), from_scene=False)
    assert caught.value.key == option.key
    if option.exclusive_maximum:
        with pytest.raises(InputError):
            convert(option, repr(option.maximum), from_scene=False)
    else:
        assert convert(option, repr(option.maximum), from_scene=False) == option.maximum
    below = option.maximum * (1 - 1e-12)
    assert convert(option, repr(below), from_scene=False) == below


def test_the_same_checkpoint_well_formed_is_taken(files, tmp_path):
    """The files above differ from a good one by one field: the good one runs."""
    out = tmp_path / "r.json"
    assert run_cli(PROG, main, [str(a) for a in BASE] + ["--restart", str(files["checkpoint"]),
                                                         "--json", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["restarted_at"] == 1.0


def test_solve_takes_words_not_a_string():
    """solve("--nx 8") said "unrecognized arguments: - - n x 8"."""
    from app.wave import solve

    with pytest.raises(InputError) as refused:
        solve("--nx 8")
    assert "not the string '--nx 8'" in str(refused.value) and "['--nx', '8']" in str(
        refused.value)
