"""A first afternoon's commands (issue 22): the help's examples, a missing output folder,
the printed timings, the plots' curves and colour bars, the ODE baselines' last step."""

import io
import json
import math
import re
import shlex
import time

import numpy as np
import pytest

from app import oscillator, wave
from app.inputs.options import run_cli
from tests.conftest import run_module
from tests.figures_reference import trapezoidal


def help_text(program, capsys):
    with pytest.raises(SystemExit):
        run_cli(program.PROG, program.main, ["--help"])
    return capsys.readouterr().out


@pytest.mark.parametrize("name", ["app.wave", "app.oscillator", "examples/klein_gordon.py",
                                  "examples/elastodynamics.py",
                                  "examples/elastodynamics3d.py"])
def test_the_help_names_the_interpreter_that_sees_dolfinx(name, capsys):
    """Every command in --help starts with /usr/bin/python3 (or mpirun ... /usr/bin/python3),
    never a bare ``python`` (the scripts of examples/ show app.wave's help)."""
    from tests.test_tensor_outputs import example

    program = {"app.wave": wave, "app.oscillator": oscillator}.get(name) or \
        example(name.split("/")[1][:-3])
    text = help_text(program, capsys)
    commands = [line.strip() for line in text.splitlines() if "python" in line]
    assert commands and all(re.match(r"(usage: |mpirun .*)?/usr/bin/python3 ", line)
                            for line in commands), commands
    assert not re.search(r"(^|\s)python(\s|$)", text)


def test_the_interpreter_named_imports_dolfinx():
    import subprocess

    seen = subprocess.run(["/usr/bin/python3", "-c", "import dolfinx"], capture_output=True)
    assert seen.returncode == 0, seen.stderr


def test_the_oscillator_help_example_runs_as_printed(tmp_path, capsys):
    """The second example of the oscillator's --help, joined over its backslash and run in
    a fresh folder: both baselines end at T = 42.2 (before: at 43.0, T rounded up to a
    step), 42 steps of 1 and one of 0.2; Newmark's last state against the trapezoidal
    rule by hand, the errors at T against the closed-form damped oscillation."""
    text = help_text(oscillator, capsys).replace("\\\n", " ")
    line = next(line.strip() for line in text.splitlines()
                if line.strip().startswith("/usr/bin/python3 -m app.oscillator --m "))
    argv = shlex.split(line)[3:]  # after /usr/bin/python3 -m app.oscillator
    result = run_module("app.oscillator", *argv, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "out.json").read_text())
    wd = math.sqrt(1 - 0.15 ** 2)  # u'' + 0.3 u' + u = 0, u(0) = 0, u'(0) = 1

    def exact(t):
        return (math.exp(-0.15 * t) * math.sin(wd * t) / wd,
                math.exp(-0.15 * t) * (math.cos(wd * t) - 0.15 * math.sin(wd * t) / wd))

    u_end, v_end = exact(42.2)
    for name in ("newmark", "gauss"):
        block = report[name]
        assert block["t_last"] == 42.2 and block["steps"] == 43, block
        assert block["last_step"] == pytest.approx(0.2, rel=1e-12)
        assert block["error_u_last"] == pytest.approx(abs(block["u_last"] - u_end), rel=1e-9)
        assert block["error_v_last"] == pytest.approx(abs(block["v_last"] - v_end), rel=1e-9)
    # Newmark by hand (m = 1, c = 0.3, k = 1, no force, beta 1/4, gamma 1/2)
    u, v = 0.0, 1.0
    a = -0.3 * v - u
    for h in [1.0] * 42 + [42.2 - 42.0]:
        up, vp = u + h * v + 0.25 * h * h * a, v + 0.5 * h * a
        a = (-up - 0.3 * vp) / (1 + 0.3 * 0.5 * h + 0.25 * h * h)
        u, v = up + 0.25 * h * h * a, vp + 0.5 * h * a
    # the recurrence in Python against the app's: 43 steps of a stable 2x2 update, each a
    # few roundings (~1e-15); 1e-9 leaves the regrouped solves room and is far under a wrong
    # coefficient (O(1e-2))
    assert report["newmark"]["u_last"] == pytest.approx(u, rel=1e-9, abs=1e-14)
    assert report["newmark"]["v_last"] == pytest.approx(v, rel=1e-9, abs=1e-14)
    assert report["error_u_end"] == pytest.approx(abs(report["u_end"] - u_end), rel=1e-9)
    assert report["error_v_end"] == pytest.approx(abs(report["v_end"] - v_end), rel=1e-9)


def test_a_whole_number_of_steps_is_unchanged():
    """T / dt whole: the steps are dt exactly (the trapezoidal rule in numpy)."""
    from app.baselines.newmark import newmark_ode
    from app.spacetime.ode import Oscillator

    t, u, v = newmark_ode(Oscillator(1.0, 0.0, 1.0, 1.0, 0.5), 0.25, 10.0)
    ts, us, vs = trapezoidal(lambda s: 0.0, 1.0, 0.5, 0.25, 40)
    assert np.array_equal(t, ts)  # i * 0.25 in both: products of small integers, exact
    assert np.allclose(u[:, 0], us, rtol=0, atol=1e-14)


def test_a_missing_output_folder_is_made_and_a_deeper_one_refused(tmp_path, capsys,
                                                                  monkeypatch):
    """out/ is made in a folder that has none; a/b/ (a missing too) is refused, one line,
    exit 2, nothing made; a run that fails after out/ was made takes it away again."""
    monkeypatch.chdir(tmp_path)
    argv = ["--scene", "ex1", "--quiet"]
    assert run_cli(oscillator.PROG, oscillator.main, [*argv, "--json", "out/r.json"]) == 0
    assert json.loads((tmp_path / "out" / "r.json").read_text())["scene"] == "ex1"
    assert run_cli(oscillator.PROG, oscillator.main, [*argv, "--json", "a/b/r.json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--json" in err and "a/b" in err, err
    from app.io.output import RunFiles

    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(RunFiles, "commit", interrupted)
    assert run_cli(oscillator.PROG, oscillator.main, [*argv, "--csv", "new/u.csv"]) == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_timings_are_printed_once():
    """A phase run once is echoed once (when it ends) and not again in the summary; the
    summary gives the run's total and the totals of the repeated phases."""
    from app.common.timing import Phases

    stream = io.StringIO()
    phases = Phases(echo=True, stream=stream)
    with phases("mesh"):
        time.sleep(0.002)
    for _ in range(3):
        with phases("solve"):
            time.sleep(0.002)
    phases.summary()
    lines = stream.getvalue().splitlines()
    assert sum("mesh" in line for line in lines) == 1, lines
    assert len(lines) == 3 and lines[-1].startswith("total"), lines
    figures = [float(f) for f in re.findall(r"(\d+\.\d+) s", lines[-1])]
    total, solve = figures
    assert solve == pytest.approx(sum(phases.seconds[k] for k in ["solve"]), abs=6e-4)
    assert total == pytest.approx(solve + float(lines[0].split()[1]), abs=1.1e-3)


def captured_figures(monkeypatch):
    """The matplotlib figures the plots close (kept open here for a look at their artists)."""
    from app.io import plots

    figures, plt = [], plots._pyplot()
    monkeypatch.setattr(plt, "close", figures.append)
    return figures


def exact_above_pwr(ax):
    lines = {line.get_label(): line for line in ax.get_lines()}
    exact, pwr = lines["exact"], [lines[k] for k in lines if k.startswith("PWR")][0]
    return exact.get_zorder() > pwr.get_zorder() and exact.get_linestyle() == "--"


def test_the_plots_show_the_exact_curve_above_pwr_and_label_their_colour_bars(tmp_path,
                                                                              monkeypatch):
    """Example 5's picture (the PWR profile would hide the exact one beneath it) and the
    ODE's time history: exact dashed, drawn above; the colour bars named."""
    figures = captured_figures(monkeypatch)
    assert wave.main(["--scene", "ex5", "--exact", "reflections", "--elements", 10,
                      "--t-end", "9.01", "--plot", str(tmp_path / "u.png"), "--quiet"]) == 0
    assert oscillator.main(["--scene", "ex1", "--plot", str(tmp_path / "o.png"),
                            "--quiet"]) == 0
    (field, profile, bar), (history,) = [f.axes for f in figures if not isinstance(f, str)]
    assert exact_above_pwr(profile) and exact_above_pwr(history)
    assert bar.get_ylabel() == "u_h(x, t)"
    assert (tmp_path / "u.png").stat().st_size > 0
