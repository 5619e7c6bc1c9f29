"""The oscillator command line as a user meets it: outputs, bad input, MPI."""

import csv
import json

import numpy as np
import pytest

from app.inputs.options import load_scene, run_cli, shipped_scenes
from app.oscillator import PROG, main
from tests.conftest import assert_same_figures, pixels_of, png_pixels, run_module

ODE_SCENES = [s for s in shipped_scenes() if load_scene(s).get("problem") == "oscillator"]


def read_csv(path):
    with open(path) as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def test_csv_and_json_of_the_forced_case(tmp_path, monkeypatch):
    import app.cli.oscillator_run  # where the program looks the drawer up
    import app.io.plots

    drawn = {}

    def plot(path, title, pwr, nodes, exact=None, baseline=None, component=0):
        drawn.update(pwr=pwr, nodes=nodes, exact=exact, baseline=baseline)
        draw(path, title, pwr, nodes, exact, baseline, component)

    draw = app.io.plots.plot_time_history
    monkeypatch.setattr(app.cli.oscillator_run, "plot_time_history", plot)
    out_csv, out_json, out_png = tmp_path / "u.csv", tmp_path / "u.json", tmp_path / "u.png"
    assert main(["--scene", "fig7", "--csv", out_csv, "--json", out_json, "--plot", out_png,
                 "--quiet"]) == 0
    header, data = read_csv(out_csv)
    assert header == ["t", "u", "v", "exact"]
    assert len(data) == 3 * 32 + 1 and np.all(np.diff(data[:, 0]) > 0)
    t = data[:, 0]
    A, W = -10.0, 0.2
    exact = -2 * np.cos(t) + (0.2 - A * W / (1 - W**2)) * np.sin(t) + A / (1 - W**2) * np.sin(W * t)
    assert np.allclose(data[:, 3], exact, atol=1e-10, rtol=0)
    assert np.abs(data[:, 1] - exact).max() < 0.05 * np.abs(exact).max()
    report = json.loads(out_json.read_text())
    assert report["dofs"] == 97 and report["degree"] == 3 and report["eps"] == 1e-4
    # the vertices are every third node (the fine samples' max_error: test_reported_figures)
    assert report["max_vertex_error"] == pytest.approx(np.abs(data[::3, 1] - exact[::3]).max(),
                                                       rel=1e-9)
    assert report["max_node_error"] == pytest.approx(np.abs(data[:, 1] - exact).max(), rel=1e-6)
    assert report["u_end"] == pytest.approx(data[-1, 1])
    assert report["newmark"]["max_step_error"] > 4 * report["max_error"]
    assert set(report["timings_s"]) >= {"mesh", "compile", "assemble", "coupling", "solve"}
    # the plot: the nodes of the CSV, the exact solution, PWR finely sampled and the
    # trapezoidal rule, drawn on a 9 x 4.2 inch figure at 120 dpi
    def exact_at(t):
        return (-2 * np.cos(t) + (0.2 - A * W / (1 - W**2)) * np.sin(t)
                + A / (1 - W**2) * np.sin(W * t))

    assert np.abs(drawn["nodes"][0] - t).max() < 1e-12
    assert np.abs(drawn["nodes"][1][:, 0] - data[:, 1]).max() < 1e-12
    t_fine, u_fine = drawn["pwr"]
    assert len(t_fine) > 10 * len(t) and t_fine[-1] == pytest.approx(t[-1], rel=1e-12)
    assert np.abs(u_fine[:, 0] - exact_at(t_fine)).max() == pytest.approx(report["max_error"],
                                                                         rel=1e-9)
    assert np.abs(drawn["exact"][1][:, 0] - exact_at(drawn["exact"][0])).max() < 1e-10
    (t_newmark, u_newmark), _, label = drawn["baseline"]
    assert label == "trapezoidal rule, dt = 0.5"
    assert np.abs(u_newmark[:, 0] - exact_at(t_newmark)).max() > 4 * report["max_error"]
    rgb = png_pixels(out_png, 1080, 504)
    # measured: 5163 tab:blue and 3040 tab:red pixels, 7.8 % of the picture drawn
    assert pixels_of(rgb, "tab:blue") > 2500 and pixels_of(rgb, "tab:red") > 1500


def test_gauss_block_in_the_json(tmp_path):
    """The forced case of fig7 (exact solution known): Gauss-Legendre with s = 3 at the
    trapezoidal rule's step, far more accurate; the stages default to the degree."""
    reports = []
    for extra in (["--gauss-stages", "1"], []):
        out = tmp_path / f"g{len(extra)}.json"
        assert main(["--scene", "fig7", "--gauss-dt", "0.5", *extra, "--json", out,
                     "--quiet"]) == 0
        reports.append(json.loads(out.read_text()))
    one, three = reports[0]["gauss"], reports[1]["gauss"]
    assert one["stages"] == 1 and three["stages"] == reports[1]["degree"] == 3
    assert one["dt"] == 0.5 and one["steps"] == reports[1]["newmark"]["steps"]
    assert set(three) >= {"t_last", "u_last", "v_last", "max_step_error"}
    # the midpoint rule and the trapezoidal rule agree in error size, s = 3 is order 6
    # measured 4.2e-5 against 4.7 (8.9e-6 of it)
    assert three["max_step_error"] < 3e-5 * reports[1]["newmark"]["max_step_error"]
    assert 0.2 < one["max_step_error"] / reports[1]["newmark"]["max_step_error"] < 5


def test_system_from_a_file(tmp_path):
    system = tmp_path / "two.toml"
    system.write_text('m = [[1.0, 0.0], [0.0, 2.0]]\nk = [[2.0, -1.0], [-1.0, 1.0]]\n'
                      'u0 = [1.0, 0.0]\nv0 = [0.0, 0.0]\nforce = ["0", "sin(t)"]\n')
    out_csv, out_json = tmp_path / "s.csv", tmp_path / "s.json"
    assert main(["--system", system, "--degree", "3", "--t-end", "5", "--elements", "21",
                 "--dt-first", "0.01", "--eps", "1e-10", "--csv", out_csv, "--json", out_json,
                 "--quiet"]) == 0
    header, data = read_csv(out_csv)
    assert header == ["t", "u0", "u1", "v0", "v1", "exact0", "exact1"]
    assert np.abs(data[:, 1:3] - data[:, 5:7]).max() < 2e-5  # measured 4.0e-6
    report = json.loads(out_json.read_text())
    assert report["dofs"] == 2 * (3 * 21 + 1) and len(report["u_end"]) == 2
    assert "period_ratio" not in report


# the scenes' forces as w' = S w, f = F.w, w(0) = w0 (the rest are unforced)
FORCE_GENERATORS = {"-9.81": ([[0.0]], [-9.81], [1.0]),
                    "-10*sin(0.2*t)": ([[0.0, 0.2], [-0.2, 0.0]], [-10.0, 0.0], [0.0, 1.0])}


@pytest.mark.parametrize("scene", ODE_SCENES)
def test_every_shipped_ode_scene_runs(scene, tmp_path):
    """u_end against the exact u(T) (scipy's expm of the first-order system with the force's
    generator appended): off by no more than the largest vertex error, T being a vertex."""
    from scipy.linalg import expm

    from app import oscillator
    from app.inputs.options import resolve

    out = tmp_path / "r.json"
    assert main(["--scene", scene, "--json", out, "--quiet"]) == 0
    report = json.loads(out.read_text())
    values = resolve(oscillator.OPTIONS, ["--scene", scene], PROG, "", "oscillator")
    m, c, k, u0, v0 = (float(np.ravel(values[key])[0]) for key in ("m", "c", "k", "u0", "v0"))
    S, F, w0 = (np.array(x, dtype=float) for x in
                FORCE_GENERATORS.get(values["force"][0].text, (np.zeros((0, 0)), [], [])))
    A = np.zeros((2 + len(w0), 2 + len(w0)))
    A[0, 1], A[1, 0], A[1, 1], A[1, 2:], A[2:, 2:] = 1.0, -k / m, -c / m, F / m, S
    u_T = (expm(A * values["t_end"]) @ np.concatenate([[u0, v0], w0]))[0]
    assert report["scene"] == scene and report["max_vertex_error"] < 1.5
    assert abs(report["u_end"] - u_T) <= report["max_vertex_error"] * (1 + 1e-9) + 1e-13


BAD = [
    (["--degree", "4"], "degree"),
    (["--eps", "0"], "eps"),
    (["--eps", "-1e-3"], "eps"),
    (["--dt-first", "-0.1"], "dt-first"),
    (["--t-end", "1", "--elements", "3", "--dt-first", "0.6", "--dt-second", "0.5"], "t-end"),
    (["--force", "sinx(t)"], "force"),
    (["--force", "t^2"], "force"),
    (["--force", "__import__('os')"], "force"),
    (["--elements", "0"], "elements"),
    (["--elements", "2.5"], "elements"),
    (["--t-end", "abc"], "t-end"),
    (["--m", "-1"], "m"),
    (["--m", "0"], "m"),
    (["--penalty", "weird"], "penalty"),
    (["--newmark-dt", "0"], "newmark-dt"),
    (["--gauss-dt", "0"], "gauss-dt"),
    (["--gauss-dt", "11"], "--gauss-dt: is longer"),
    (["--gauss-stages", "2"], "--gauss-stages: needs --gauss-dt"),
    (["--gauss-dt", "1", "--gauss-stages", "4"], "--gauss-stages"),
    (["--scene", "fig5-cubc"], "scene"),
    (["--system", "/nonexistent/system.toml"], "system"),
    (["--frobnicate", "1"], "frobnicate"),
    (["--csv", "/nonexistent/folder/out.csv"], "csv"),
    (["--force", "sin(50*t)", "--t-end", "3", "--elements", "10"], "force"),
]


@pytest.mark.parametrize("argv, key", BAD)
def test_bad_input_is_one_line_exit_2_and_no_file(argv, key, tmp_path, capsys):
    out = tmp_path / "out.json"
    assert run_cli(PROG, main, argv + ["--json", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_bad_system_matrices(tmp_path, capsys):
    system = tmp_path / "bad.toml"
    system.write_text("m = [[1.0, 0.0], [0.0, 1.0]]\nk = [[1.0, 2.0]]\nu0 = [1.0, 0.0]\n"
                      "v0 = [0.0, 0.0]\n")
    assert run_cli(PROG, main, ["--system", str(system), "--quiet"]) == 2
    assert "--k:" in capsys.readouterr().err


def test_existing_output_needs_overwrite(tmp_path, capsys):
    out = tmp_path / "r.json"
    out.write_text("keep me")
    assert run_cli(PROG, main, ["--scene", "ex1", "--json", str(out), "--quiet"]) == 2
    assert "--overwrite" in capsys.readouterr().err and out.read_text() == "keep me"
    assert main(["--scene", "ex1", "--json", str(out), "--quiet", "--overwrite"]) == 0
    assert json.loads(out.read_text())["max_error"] < 1e-13  # measured 7.1e-15


def test_no_traceback_from_a_real_process(tmp_path):
    result = run_module("app.oscillator", "--degree", "4", "--csv", tmp_path / "x.csv")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.csv").exists()


@pytest.mark.mpi
def test_two_ranks_give_the_serial_answer(tmp_path):
    outputs = {}
    for ranks in (1, 2):
        out_csv, out_json = tmp_path / f"{ranks}.csv", tmp_path / f"{ranks}.json"
        result = run_module("app.oscillator", "--scene", "fig7", "--csv", out_csv,
                            "--json", out_json, "--quiet", ranks=ranks)
        assert result.returncode == 0, result.stderr
        outputs[ranks] = (read_csv(out_csv)[1], json.loads(out_json.read_text()))
    (serial, report1), (parallel, report2) = outputs[1], outputs[2]
    assert report2["ranks"] == 2 and serial.shape == parallel.shape
    assert np.abs(serial - parallel).max() < 1e-10
    assert_same_figures(report1, report2, "fig7", relative=1e-9)


def test_a_large_eps_is_reported_and_warned_about(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["--scene", "fig5-cubic", "--json", out]) == 0
    assert json.loads(out.read_text())["v0_error"] < 1e-4  # eps = 1e-4 in the scene
    assert "warning" not in capsys.readouterr().err
    assert main(["--scene", "fig5-cubic", "--eps", "1", "--json", out, "--overwrite"]) == 0
    report = json.loads(out.read_text())
    assert report["v0_error"] > 1e-2
    assert "warning: the initial velocity is off" in capsys.readouterr().err


def test_an_unresolved_force_can_be_forced_through(tmp_path):
    out = tmp_path / "r.json"
    assert main(["--force", "sin(50*t)", "--t-end", "3", "--elements", "10", "--degree", "3",
                 "--allow-unstable", "--json", out, "--quiet"]) == 0
    assert json.loads(out.read_text())["max_error"] > 1e-3


def test_a_force_beyond_the_generator_cap_runs_without_an_exact_solution(tmp_path, capsys):
    """sin(t)**8*cos(t)**8 (a generator of 65536 rows, 32 GiB) is solved at once, said to
    have no exact solution; its end value agrees with scipy's integration of the ODE."""
    from scipy.integrate import solve_ivp

    out = tmp_path / "r.json"
    assert main(["--force", "sin(t)**8*cos(t)**8", "--degree", "3", "--elements", "200",
                 "--json", out]) == 0
    assert "no exact solution, no errors: the force's generator would have 65536 dimensions" \
        in capsys.readouterr().out
    report = json.loads(out.read_text())
    assert "max_error" not in report
    ode = solve_ivp(lambda t, z: [z[1], np.sin(t) ** 8 * np.cos(t) ** 8 - z[0]], (0.0, 10.0),
                    [1.0, 0.0], rtol=1e-12, atol=1e-12)
    assert report["u_end"] == pytest.approx(ode.y[0, -1], rel=0, abs=1e-6)
