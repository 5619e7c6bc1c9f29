"""Scenes and the promises around them: checked whole before work, nothing built or
written that the scene does not ask for, no half-written file, quiet compilers."""

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from app import oscillator, wave
from app.cli import wave_run
from app.inputs.options import load_scene, run_cli, shipped_scenes
from tests.conftest import PYTHON, REPO, jit_modules, run_module


@pytest.mark.parametrize("scene", shipped_scenes())
def test_every_shipped_scene_validates(scene):
    """All of them, the heavy ones too: resolved and checked, nothing solved."""
    from app.inputs.options import resolve

    table = load_scene(scene)
    command = oscillator if table["problem"] == "oscillator" else wave
    variables = wave_run.expression_variables if command is wave else None
    values = resolve(command.OPTIONS, ["--scene", scene], command.PROG, "", table["problem"],
                     variables=variables)
    if command is wave:
        wave_run.check_dimension(values)
        ratio = wave_run.check(values, wave_run.build_time_axis(values))["stability_ratio"]
    else:
        ratio = oscillator.check(values)[2]
    assert 0 <= ratio <= 1 + 1e-9  # no shipped scene needs --allow-unstable
    assert values["scene"] == scene and table.get("description")


OSCILLATOR_BAD = [
    ("degre = 2", "did you mean 'degree'"),
    ("degree = 4", "degree"),
    ('degree = "two"', "degree"),
    ("eps = 0.0", "eps"),
    ("eps = -1e-3", "eps"),
    ('t_end = "abc"', "t_end"),
    ("elements = 2.5", "elements"),
    ("t_end = 10.0\nelements = 20\ndt_first = 20.0", "t-end"),
    ('force = "sinus(t)"', "did you mean 'sin'"),
    ('force = "x + t"', "unknown name 'x'"),
    ("m = [[1.0, 2.0], [3.0]]", "different lengths"),
    ("m = -1.0", "m"),
    ("m = [[1.0, 0.0], [0.0, 1.0]]\nu0 = [1.0, 2.0, 3.0]", "square 3 x 3"),
    ('csv = "/nonexistent/deeper/x.csv"', "does not exist"),
    ('problem = "wave"', "solves 'oscillator'"),
    ("degree = = 2", "not valid TOML"),
    ("newmark_dt = 100.0", "newmark"),
    ('penalty = "weird"', "penalty"),
    ("k = 1e6\ndegree = 3", "unstable"),
    ("elements = 1\nt_end = 1.0\ndt_first = 0.5\ndt_second = 0.5", "dt-second"),
    ("overwrite = 1", "overwrite"),
    ("petsc_option = 3", "petsc_option"),
]
WAVE_BAD = [
    ("lenght = 20.0", "did you mean 'length'"),
    ('left = "1"', "left"),
    ('u0 = "sin(t)"', "unknown name 't'"),
    ('exact = "reflections"\nforce = "1"', "exact"),
    ("nx = 0", "nx"),
    ('xdmf = "out.vtk"', "xdmf"),
    ("slabs = 2\nslab_length = 1.0", "slab-length"),
    ("degree = 2\nnx = 20\nelements = 20", "unstable"),
    ('alpha = "fast"', "alpha"),
    ('handoff = "magic"', "handoff"),
    ('plot = "x.jpg"', "plot"),
    ("slab_dt_first = 0.1", "slab-dt-first"),
    ("damping = -1.0", "damping"),
    ('right = "free2"', "free2"),
    ("slabs = 1000", "slabs"),
    ("u0 = [1, 2]", "u0"),
]


@pytest.mark.parametrize("problem, text, words",
                         [("oscillator", t, w) for t, w in OSCILLATOR_BAD]
                         + [("wave", t, w) for t, w in WAVE_BAD])
def test_bad_scene_is_one_line_exit_2_and_no_file(problem, text, words, tmp_path, capsys):
    scene = tmp_path / "bad.toml"
    scene.write_text(f'problem = "{problem}"\n{text}\n' if "problem" not in text
                     else text + "\n")
    outputs = tmp_path / "outputs"
    outputs.mkdir()
    command = oscillator if problem == "oscillator" else wave
    code = run_cli(command.PROG, command.main,
                   ["--scene", str(scene), "--json", str(outputs / "r.json"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err, err
    assert not list(outputs.iterdir())


def test_the_table_has_at_least_25_distinct_cases():
    cases = OSCILLATOR_BAD + WAVE_BAD
    assert len(set(cases)) == len(cases) >= 25


def test_command_line_overrides_the_scene(tmp_path):
    out = tmp_path / "r.json"
    assert oscillator.main(["--scene", "fig5-cubic", "--eps", "1e-6", "--json", out,
                            "--quiet"]) == 0
    report = json.loads(out.read_text())
    assert report["eps"] == 1e-6 and report["degree"] == 3 and report["scene"] == "fig5-cubic"


def run_python(code, timeout=300):
    return subprocess.run([PYTHON, "-c", code], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ, PYTHONPATH=str(REPO)))


HEAVY = ("dolfinx", "ufl", "ffcx", "petsc4py", "matplotlib")


@pytest.mark.parametrize("argv, heavy", [
    (["--help"], HEAVY + ("mpi4py.MPI",)), (["--nx", "0"], HEAVY + ("mpi4py.MPI",)),
    (["--scene", "ex5", "--nx", "0"], HEAVY), (["--degree", "2", "--elements", "20"], HEAVY)])
def test_help_and_validation_import_no_dolfinx(argv, heavy):
    """Not even MPI for --help and option errors (starting it takes a third of a second)."""
    code = (f"import sys\nfrom app.wave import main\nfrom app.inputs.options import run_cli\n"
            f"try:\n    run_cli('w', main, {argv!r})\nexcept SystemExit:\n    pass\n"
            f"print([m for m in {heavy!r} if m in sys.modules])")
    result = run_python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"


def test_matplotlib_only_when_plotting(tmp_path):
    code = ("import sys\nfrom app.oscillator import main\n"
            f"main(['--scene', 'fig6', '--json', {str(tmp_path / 'r.json')!r}, '--quiet'])\n"
            "print('matplotlib' in sys.modules, 'app.baselines.newmark' in sys.modules)")
    result = run_python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "True"]  # fig6 asks for the baseline


def captured_forms(monkeypatch, command, argv):
    """The UFL forms handed to the compiler during a run."""
    import app.spacetime.system

    seen = {}
    original = app.spacetime.system.compile_forms

    def spy(forms, *args, **kwargs):
        seen.update(forms)
        return original(forms, *args, **kwargs)

    monkeypatch.setattr(app.spacetime.system, "compile_forms", spy)
    assert command.main(argv) == 0
    return seen


def constants_of(form):
    from ufl.algorithms.analysis import extract_constants

    return extract_constants(form)


def test_no_damping_or_force_forms_unless_asked(monkeypatch, tmp_path):
    # the space-time forms: --assembly spacetime (the tensor path compiles no a_system)
    plain = captured_forms(monkeypatch, wave, ["--scene", "ex5", "--assembly", "spacetime",
                                               "--quiet"])
    assert plain["L"] is None and plain["L_penalty"] is None
    assert len(constants_of(plain["a_system"])) == 1  # alpha only
    rich = captured_forms(monkeypatch, wave, ["--scene", "ex5", "--assembly", "spacetime",
                                              "--damping", "0.1",
                                              "--force", "exp(-t)", "--v0", "0.1",
                                              "--exact", "none", "--quiet"])
    assert rich["L"] is not None and rich["L_penalty"] is not None
    assert len(constants_of(rich["a_system"])) == 2  # alpha and the damping
    ode = captured_forms(monkeypatch, oscillator, ["--scene", "fig5-cubic", "--quiet"])
    assert ode["L"] is None and ode["L_penalty"] is None
    assert len(constants_of(ode["a_system"])) == 2  # M and K, no C
    damped = captured_forms(monkeypatch, oscillator, ["--scene", "fig6", "--quiet"])
    assert len(constants_of(damped["a_system"])) == 3 and damped["L_penalty"] is not None


def test_a_second_run_compiles_nothing(tmp_path):
    """The forms of a repeated run come from the JIT cache (stable form signatures). The
    runs have a cache of their own: another process's compiles do not count as theirs."""
    args = ["--degree", "3", "--nx", "8", "--t-end", "0.4", "--elements", "4",
            "--force", "exp(-t)*sin(x)", "--damping", "0.25", "--quiet"]
    cache = tmp_path / "jit"
    first = run_module("app.wave", *args, jit_cache=cache)
    assert first.returncode == 0, first.stderr
    before = jit_modules(cache)
    assert before  # the first run compiled into its own folder
    second = run_module("app.wave", *args, jit_cache=cache)
    assert second.returncode == 0, second.stderr
    assert jit_modules(cache) == before


def test_runs_of_several_meshes_compile_each_form_once(tmp_path):
    """A run of four slabs (a mesh each) compiles the modules a run of one slab of another
    size does, no more; a form compiled after the first compile of a run (ex5's error
    integral) has one signature on a fresh cache and on a warm one (FFCx 0.5 swaps the
    mesh's coordinate element when it compiles, which gave it two)."""
    slabs = ["--scene", "ex5", "--assembly", "spacetime", "--t-end", "2", "--quiet"]
    one, four = tmp_path / "one", tmp_path / "four"
    for cache, more in ((one, ["--slabs", 1, "--elements", 4, "--nx", 10]),
                        (four, ["--slabs", 4, "--elements", 8, "--nx", 20])):
        result = run_module("app.wave", *slabs, *more, jit_cache=cache)
        assert result.returncode == 0, result.stderr
    assert jit_modules(one) and jit_modules(four) == jit_modules(one)
    tensor = ["--scene", "ex5", "--elements", 20, "--t-end", 4, "--quiet"]
    first = run_module("app.wave", *tensor, jit_cache=tmp_path / "tensor")
    assert first.returncode == 0, first.stderr
    modules = jit_modules(tmp_path / "tensor")
    second = run_module("app.wave", *tensor, jit_cache=tmp_path / "tensor")
    assert second.returncode == 0, second.stderr
    assert len(modules) >= 3 and jit_modules(tmp_path / "tensor") == modules


def test_the_speed_and_the_damping_are_no_part_of_a_signature(tmp_path):
    """Two tensor runs of other --alpha and --damping compile the same modules."""
    caches = [tmp_path / "slow", tmp_path / "fast"]
    for cache, alpha, damping in zip(caches, (1, 2.5), (0.1, 0.3)):
        result = run_module("app.wave", "--scene", "pulse", "--nx", 20, "--elements", 40,
                            "--t-end", 2, "--alpha", alpha, "--damping", damping,
                            "--exact", "none", "--assembly", "tensor", "--quiet",
                            jit_cache=cache)
        assert result.returncode == 0, result.stderr
    assert jit_modules(caches[0]) and jit_modules(caches[1]) == jit_modules(caches[0])


def test_compiling_prints_no_info_lines(tmp_path):
    """An empty JIT cache of the run's own: FFCx and the C compiler run, and stay quiet."""
    cache = tmp_path / "jit"
    result = run_module("app.oscillator", "--force", "sin(0.5*t + 1)", "--t-end", "1",
                        "--elements", "2", "--csv", tmp_path / "u.csv", jit_cache=cache)
    assert result.returncode == 0, result.stderr
    assert jit_modules(cache)  # it did compile
    assert "INFO" not in result.stdout + result.stderr
    assert "mesh" in result.stdout and "solve" in result.stdout  # the phases are shown
    quiet = run_module("app.oscillator", "--force", "sin(0.5*t + 1)", "--t-end", "1",
                       "--elements", "2", "--quiet", jit_cache=tmp_path / "jit-quiet")
    assert quiet.stdout == "" and quiet.stderr == ""


def test_a_killed_run_leaves_no_file_under_the_final_name(tmp_path):
    xdmf = tmp_path / "big.xdmf"
    command = [PYTHON, "-m", "app.wave", "--nx", "200", "--length", "200", "--t-end", "600",
               "--elements", "3000", "--xdmf", str(xdmf), "--json", str(tmp_path / "r.json"),
               "--quiet"]
    process = subprocess.Popen(command, cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and process.poll() is None:
        if any(p.name.startswith(".pwr-") and any(p.iterdir()) for p in tmp_path.iterdir()):
            break
        time.sleep(0.005)
    assert process.poll() is None, "the run ended before it was caught writing"
    process.send_signal(signal.SIGKILL)
    process.wait()
    finals = [tmp_path / n for n in ("big.xdmf", "big.h5", "big-series.xdmf",
                                     "big-series.h5", "r.json")]
    assert not any(p.exists() for p in finals)


@pytest.mark.mpi
def test_more_ranks_than_elements_is_refused():
    result = run_module("app.oscillator", "--scene", "ex1", "--quiet", ranks=2)
    assert result.returncode != 0
    assert "2 ranks for 1 time elements" in result.stderr
    assert "Traceback" not in result.stderr


def test_figures_are_drawn_from_the_scenes(tmp_path):
    from app.figures import main

    assert main(["fig5", "fig8", "--out", str(tmp_path)]) == 0
    import csv

    from tests.conftest import png_pixels

    png_pixels(tmp_path / "fig5.png", 990)  # 9 inches at 110 dpi, three panels drawn
    with open(tmp_path / "fig5.csv") as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == ["panel", "curve", "t", "u"]
    curves = {}
    for panel, curve, t, u in rows[1:]:
        curves.setdefault((int(panel), curve), []).append((float(t), float(u)))
    curves = {key: np.array(points) for key, points in curves.items()}
    assert {label for _, label in curves} == {"exact", "trapezoidal rule, dt = 1.047",
                                              *(f"PWR {d}{n}" for d in ("linear", "quadratic",
                                                                         "cubic")
                                                for n in ("", " nodes"))}

    def error(panel, label, ratio=1.0):  # m = k = 1, u0 = 1, v0 = 0: u = cos(t)
        t, u = curves[panel, label].T
        return np.abs(u - np.cos(t / ratio)).max()

    # each curve against cos(t / ratio), the period ratios of DESIGN.md (PWR's fig. 5 runs,
    # the trapezoidal rule at dt = pi/3: 1.0856); measured: fine curve 0.13, 0.070, 0.0094,
    # nodes 0.059, 0.0063, 0.0094, trapezoidal 0.011, and 1.3, 0.41, 0.014 against cos(t)
    for panel, (degree, ratio, fine, nodes) in enumerate([("linear", 1.0419, 0.3, 0.15),
                                                          ("quadratic", 1.0105, 0.15, 0.02),
                                                          ("cubic", 1.00017, 0.02, 0.02)], 1):
        assert error(panel, "exact") < 1e-12
        assert error(panel, f"PWR {degree}", ratio) < fine
        assert error(panel, f"PWR {degree} nodes", ratio) < nodes
        assert error(panel, "trapezoidal rule, dt = 1.047", 1.0856) < 0.03
        assert error(panel, "trapezoidal rule, dt = 1.047") > 1.5
    assert error(1, "PWR linear") > 1.0 and error(2, "PWR quadratic") > 0.3
    # fig8: ex5 (u0 = exp(-(x - 7)^2 / 8), a = 1, free ends on [0, 20]) at T = 50.01,
    # against d'Alembert's solution of the even 40-periodic extension of u0
    with open(tmp_path / "fig8.csv") as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == ["x", "u", "v"]
    x, u, v = np.array(rows[1:], dtype=float).T

    def extended(s):
        s = np.mod(s, 40.0)
        s = np.where(s > 20.0, 40.0 - s, s)
        return np.exp(-(s - 7.0) ** 2 / 8.0)

    def derivative(s):
        return (extended(s + 1e-6) - extended(s - 1e-6)) / 2e-6

    T = 50.01
    # the mesh's nodes against numpy's: a few roundings of numbers <= 20 (ulp 3.6e-15)
    assert np.allclose(x, np.linspace(0.0, 20.0, 21), rtol=0, atol=1e-13)
    # measured 1.24e-3 and 0.056 (Q1 with h = 1 on the stability limit)
    assert np.abs(u - (extended(x - T) + extended(x + T)) / 2).max() < 3e-3
    assert np.abs(v - (derivative(x + T) - derivative(x - T)) / 2).max() < 0.12
    png_pixels(tmp_path / "fig8.png", 1100)
