"""The table of which path honours which option (app/cli/option_paths.py, issue 30 item 1).

Every cell is tried: an option given to a path that ignores it is refused before any work
with one line naming it; given to a path that uses it, it passes every check. The checks
stop at the run (``app.cli.wave_run._run`` raises instead), so each cell costs the checks
only. Which path a run takes is seen independently: each engine's entry point replaced by
one that names itself.
"""

import pytest

import app.cli.wave_run
from app.cli.option_paths import HONOURED_BY, IN_DIMENSIONS, PATHS, markdown_table, run_path
from app.common.errors import InputError
from app.wave import execute
from tests.conftest import REPO
from tests.test_bad_input import assert_plain, checkpoint, nodal_csv

# the default interval [0, 20] of 20 P1 cells, as the checkpoint and CSV files below
BASE = ["--elements", 8, "--t-end", 2]
TAKE = {  # the words that take each path
    "spacetime": ["--assembly", "spacetime"],
    "slabs": ["--assembly", "spacetime", "--slabs", 2],
    "tensor": ["--assembly", "tensor"],
    "adapt-tensor": ["--assembly", "tensor", "--adapt", "--slabs", 2],
    "adapt-spacetime": ["--assembly", "spacetime", "--adapt", "--slabs", 2],
    "newmark": ["--method", "newmark"],
    "gauss": ["--method", "gauss"],
}
GIVE = {  # a valid value of each option of the table ({name}: a file of the fixture)
    "eps": ["--eps", 1e-6],
    "petsc_option": ["--petsc-option", "pc_factor_mat_ordering_type=nd"],
    "solver_rtol": ["--solver-rtol", 1e-8],
    "handoff": ["--handoff", "weak"],
    "slab_rebuild": ["--slab-rebuild"],
    "adapt_coarse": ["--adapt-coarse", 4],
    "adapt_threshold": ["--adapt-threshold", 0.01],
    "adapt_margin": ["--adapt-margin", 2],
    "adapt_every": ["--adapt-every", 2],
    "adapt_transfer": ["--adapt-transfer", "project"],
    "adapt_cells": ["--adapt-cells", "quadrilateral", "--height", 1, "--ny", 2],
    "newmark_beta": ["--newmark-beta", 0.3],
    "newmark_gamma": ["--newmark-gamma", 0.5],
    "stages": ["--stages", 2],
    "probe": ["--probe", 7, "--probe-csv", "{folder}/p.csv"],
    "probe_csv": ["--probe", 7, "--probe-csv", "{folder}/p.csv"],
    "energy": ["--energy", "{folder}/e.csv"],
    "checkpoint": ["--checkpoint", "{folder}/written.json"],
    "restart": ["--restart", "{checkpoint}"],
    "u0_file": ["--u0-file", "{u0}"],
    "v0_file": ["--v0-file", "{u0}"],
    "window": ["--window", 2],
    "alpha_circulant": ["--window", 2, "--alpha-circulant", 1e-6],
    "time_rtol": ["--window", 2, "--time-rtol", 1e-10],
    "time_ranks": ["--window", 2, "--time-ranks", 1],
    "window_solver": ["--window", 2, "--window-solver", "ksp"],
}
CELLS = [(key, path) for key in HONOURED_BY for path in PATHS]


class Ran(Exception):
    """Raised in place of the run: the checked values."""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paths")
    for method in ("newmark", "gauss"):
        (folder / method).mkdir()
    return {"folder": folder, "u0": nodal_csv(folder), "pwr": checkpoint(folder),
            "newmark": checkpoint(folder / "newmark", method="newmark"),
            "gauss": checkpoint(folder / "gauss", method="gauss")}


def checked(argv, files, monkeypatch, path):
    """The checked values of ``argv`` on ``path``, or the InputError that refused it."""
    def stop(values, *_):
        raise Ran(values)

    monkeypatch.setattr(app.cli.wave_run, "_run", stop)
    names = {**files, "checkpoint": files.get(path, files["pwr"])}
    words = [str(a).format(**{k: str(v) for k, v in names.items()})
             for a in BASE + TAKE[path] + argv]
    with pytest.raises((Ran, InputError)) as caught:
        execute(words + ["--quiet"])
    return caught.value


def test_every_path_of_the_table_is_a_path_the_run_takes(files, monkeypatch):
    """run_path against the engine that was called, each replaced by one naming itself."""
    import app.adapt.adapt
    import app.baselines.gauss
    import app.baselines.newmark
    import app.spacetime.slabs
    import app.spacetime.whole_domain

    class Called(Exception):
        pass

    def engine(name):
        def called(values, *_, **__):
            raise Called(name, run_path(values))
        return called

    entries = [(app.spacetime.whole_domain, "run_whole_domain", "spacetime"),
               (app.spacetime.slabs, "run_slabs", "slabs"),
               (app.cli.wave_run, "run_tensor_wave", "tensor"),
               (app.baselines.newmark, "run_newmark_wave", "newmark"),
               (app.baselines.gauss, "run_gauss_wave", "gauss")]
    for module, name, path in entries:
        monkeypatch.setattr(module, name, engine(path))
    def adaptive(values, *_, **__):  # its engine is the assembly: tensor, or slabs
        raise Called(f"adapt-{values['assembly']}", run_path(values))

    monkeypatch.setattr(app.adapt.adapt, "run_adaptive_wave", adaptive)
    for path, words in TAKE.items():
        with pytest.raises(Called) as called:
            execute([str(a) for a in BASE + words] + ["--quiet"])
        assert called.value.args == (path, path)


@pytest.mark.parametrize("key, path", CELLS)
def test_an_option_is_refused_where_it_is_ignored_and_passes_where_it_is_used(
        key, path, files, monkeypatch):
    outcome = checked(GIVE[key], files, monkeypatch, path)
    if path in HONOURED_BY[key]:
        assert isinstance(outcome, Ran), f"{key} on {path}: {outcome}"
    else:
        assert isinstance(outcome, InputError), f"{key} on {path} was not refused"
        flag = "--" + key.replace("_", "-")
        # the table's line, or the older check's that came first: either names the option
        # (or --window, which the window's options need and which sorts before them)
        assert outcome.key in (key, "probe", "probe_csv", "window") or flag in outcome.message
        assert_plain(outcome.message)


def test_a_scene_key_that_the_path_does_not_use_is_not_refused(files, monkeypatch):
    """ex5 sets eps, a PWR parameter: the scene run by a baseline keeps its problem."""
    def stop(values, *_):
        raise Ran(values)

    monkeypatch.setattr(app.cli.wave_run, "_run", stop)
    with pytest.raises(Ran) as ran:
        execute(["--scene", "ex5", "--method", "newmark", "--quiet"])
    values = ran.value.args[0]
    assert "eps" in values.given and "eps" not in values.on_command_line
    with pytest.raises(InputError) as refused:
        execute(["--scene", "ex5", "--method", "newmark", "--eps", "1e-6", "--quiet"])
    assert refused.value.key == "eps" and "--method pwr" in refused.value.message


def test_the_tolerance_is_refused_with_a_direct_solver(files, monkeypatch):
    refused = checked(["--solver", "mumps", "--solver-rtol", 1e-8], files, monkeypatch,
                      "tensor")
    assert isinstance(refused, InputError) and refused.key == "solver_rtol"
    assert "direct" in refused.message
    assert isinstance(checked(["--solver", "amg", "--solver-rtol", 1e-8], files, monkeypatch,
                              "tensor"), Ran)


BOX = ["--length", 1, "--height", 1, "--depth", 1, "--nx", 2, "--ny", 2, "--nz", 2,
       "--u0", "sin(pi*x)"]
PLANE = ["--length", 1, "--height", 1, "--nx", 2, "--ny", 2, "--u0", "sin(pi*x)"]


@pytest.mark.parametrize("key", sorted(IN_DIMENSIONS))
def test_an_output_drawn_in_1d_and_2d_is_refused_on_the_box(key, files, monkeypatch, tmp_path):
    """The box wrote a blank plot and crashed in its XDMF after the solve (the audit)."""
    output = [f"--{key}", str(tmp_path / f"u.{'png' if key == 'plot' else 'xdmf'}")]
    refused = checked(BOX + output, files, monkeypatch, "tensor")
    assert isinstance(refused, InputError) and refused.key == key and "3D" in refused.message
    assert isinstance(checked(PLANE + output, files, monkeypatch, "tensor"), Ran)


def test_the_command_line_page_holds_the_table():
    assert markdown_table() in (REPO / "docs" / "cli.md").read_text()
