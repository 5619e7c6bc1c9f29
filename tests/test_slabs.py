"""Slabs: successive bands of the (x, t) domain, their hand-off and the reuse of one system."""

import json

import numpy as np
import pytest

from app.inputs.options import run_cli
from app.wave import PROG, main
from tests.conftest import (
    assert_same_figures,
    assert_same_to_round_off,
    read_series,
    reports_by_rank,
    run_module,
)
from tests.test_wave import MANUFACTURED, PULSE, read_csv, report_of, stable_axis


def final_state(args, tmp_path, name="final.csv"):
    """The final CSV's rows (the JSON report beside it, NAME.json)."""
    out = tmp_path / name
    assert main([*map(str, args), "--final-csv", str(out), "--json", str(out.with_suffix(".json")),
                 "--quiet", "--overwrite"]) == 0
    return read_csv(out)[1]


def report_beside(tmp_path, name):
    return json.loads((tmp_path / name).with_suffix(".json").read_text())


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_one_slab_is_the_whole_domain_solve(degree, tmp_path):
    args = [*MANUFACTURED, "--degree", degree, *stable_axis(degree, 12, 2.0)]
    whole = final_state([*args, "--assembly", "spacetime"], tmp_path)  # the space-time solve
    one = final_state([*args, "--slabs", 1], tmp_path, "one.csv")
    assert np.abs(whole - one).max() < 5e-12  # measured <= 5.2e-13
    assert_same_figures(report_beside(tmp_path, "final.csv"), report_beside(tmp_path, "one.csv"),
                        f"Q{degree}", absolute=1e-10, common=True)


@pytest.mark.parametrize("case", ["pulse", "manufactured"])
@pytest.mark.parametrize("slabs", [3, "one-element"])
def test_weak_handoff_reproduces_the_whole_domain_solution(case, slabs, tmp_path):
    data = PULSE if case == "pulse" else MANUFACTURED
    args = [*data, "--degree", 2, "--eps", 1e-12, *stable_axis(2, 16, 3.0)]
    count = args[args.index("--elements") + 1] if slabs == "one-element" else slabs
    whole = final_state([*args, "--assembly", "spacetime"], tmp_path)
    sliced = final_state([*args, "--slabs", count, "--assembly", "spacetime"], tmp_path,
                         "slabs.csv")
    assert np.abs(whole - sliced).max() < 1e-12 * max(1.0, np.abs(whole).max())  # <= 6.0e-14
    assert_same_figures(report_beside(tmp_path, "final.csv"), report_beside(tmp_path, "slabs.csv"),
                        case, absolute=1e-9 * max(1.0, np.abs(whole).max()), common=True)


@pytest.mark.parametrize("degree, meshes", [(2, (20, 40)), (3, (20, 40))])
def test_default_handoff_keeps_the_whole_domain_order(degree, meshes, tmp_path):
    rates = {}
    for mode in ("whole", "slabs"):
        errors = []
        for nx in meshes:
            args = [*PULSE, "--degree", degree, "--eps", 1e-12, *stable_axis(degree, nx, 8.0)]
            if mode == "slabs":  # one time element per slab: the hardest hand-off
                args += ["--slabs", args[args.index("--elements") + 1]]
            errors.append(report_of(args, tmp_path)["max_error_final"])
        rates[mode] = np.log2(errors[0] / errors[1])
    assert degree + 1 - 0.3 <= rates["slabs"] <= 2 * degree + 0.5, rates  # 4.09, 4.91
    assert rates["slabs"] == pytest.approx(rates["whole"], abs=0.05)


def test_weak_handoff_is_the_most_accurate(tmp_path):
    """One-element slabs, where the hand-off matters most."""
    args = [*PULSE, "--degree", 2, "--eps", 1e-12, *stable_axis(2, 40, 8.0)]
    args += ["--slabs", args[args.index("--elements") + 1]]
    errors = {handoff: report_of([*args, "--handoff", handoff], tmp_path)["max_error_final"]
              for handoff in ("weak", "residual", "derivative")}
    whole = report_of(args[:-2], tmp_path)["max_error_final"]
    assert errors["weak"] == pytest.approx(whole, rel=1e-6)
    assert errors["weak"] < errors["residual"] and errors["weak"] < errors["derivative"]


def test_reusing_the_factorization_equals_rebuilding_every_slab(tmp_path):
    args = [*MANUFACTURED, "--degree", 2, *stable_axis(2, 12, 3.0), "--slabs", 6]
    reused = report_of(args, tmp_path, "reused.json")
    rebuilt = report_of([*args, "--slab-rebuild"], tmp_path, "rebuilt.json")
    assert reused["slab_shapes"] < rebuilt["slab_shapes"] == 6
    a = final_state(args, tmp_path, "a.csv")
    b = final_state([*args, "--slab-rebuild"], tmp_path, "b.csv")
    assert np.abs(a - b).max() < 5e-14 * max(1.0, np.abs(a).max())  # measured 3.8e-15


def test_slab_length_and_regraded_slabs(tmp_path):
    base = [*MANUFACTURED, "--degree", 1, "--nx", 20, "--t-end", 2.0, "--elements", 40,
            "--dt-first", 0.05]
    report = report_of([*base, "--slab-length", 0.7], tmp_path)
    assert report["slabs"] == 3 and report["elements"] == 40
    whole = report_of(base, tmp_path)
    assert report["max_error_final"] == pytest.approx(whole["max_error_final"], rel=1e-6)
    xdmf = tmp_path / "g.xdmf"
    regraded = report_of([*base, "--slabs", 4, "--slab-dt-first", 0.01, "--slab-dt-last",
                          0.01, "--xdmf", xdmf], tmp_path)
    assert regraded["slabs"] == 4 and regraded["max_error_final"] < 2 * whole["max_error_final"]
    times = read_series(tmp_path / "g-series.h5")[1]
    sizes = np.diff(times)
    assert len(sizes) == 40
    assert np.allclose(sizes[::10], 0.01) and np.allclose(sizes[9::10], 0.01)


def test_forms_that_depend_on_t_are_rebuilt_per_slab(tmp_path):
    """A custom form whose matrix changes in time must not reuse the first slab's system."""
    def pulsing_speed(problem):
        import ufl

        forms = problem.default_forms()
        u, v = ufl.TrialFunction(problem.V), ufl.TestFunction(problem.V)
        forms["a"] += 0.1 * ufl.sin(problem.t) * u.dx(0) * v.dx(0) * ufl.dx
        return forms

    out = tmp_path / "r.json"
    base = [*MANUFACTURED, "--degree", 1, "--eps", 1e-12, *stable_axis(1, 12, 2.0, safety=0.5),
            "--quiet"]
    args = [*base, "--slabs", 4, "--json", out, "--final-csv", tmp_path / "slabs.csv"]
    assert main(list(map(str, args)), forms=pulsing_speed) == 0
    assert json.loads(out.read_text())["slab_shapes"] == 4
    # and the answer is the whole domain's with the same form (a reused first-slab matrix
    # would miss the change of the speed in time)
    whole = tmp_path / "whole.csv"
    assert main(list(map(str, [*base, "--final-csv", whole])), forms=pulsing_speed) == 0
    slabbed, single = read_csv(tmp_path / "slabs.csv")[1], read_csv(whole)[1]
    assert np.abs(slabbed - single).max() < 1e-12 * np.abs(single).max()  # measured 6.7e-14


def test_xdmf_series_covers_every_level_of_every_slab(tmp_path):
    xdmf = tmp_path / "s.xdmf"
    args = [*PULSE, "--degree", 2, "--nx", 10, "--t-end", 1.0, "--elements", 10, "--slabs", 5,
            "--xdmf", xdmf]
    report = report_of(args, tmp_path)
    # the named field too (before: the series only; tests/test_series.py reads it)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "s-series.h5",
                                                          "s-series.xdmf", "s.h5", "s.xdmf"]
    times = read_series(tmp_path / "s-series.h5")[1]
    assert len(times) == 2 * report["elements"] + 1
    assert times[0] == 0.0 and times[-1] == pytest.approx(1.0)


@pytest.mark.mpi
def test_two_ranks_give_the_serial_slab_solution(tmp_path):
    finals = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.csv"
        result = run_module("app.wave", *MANUFACTURED, "--degree", 3,
                            *stable_axis(3, 16, 2.0), "--slabs", 4, "--final-csv", out,
                            "--json", tmp_path / f"{ranks}.json", "--quiet", ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals.append(read_csv(out)[1])
    assert_same_to_round_off(finals[0], finals[1])
    # the error figures to the round-off of the solution (sizes up to 40)
    assert_same_figures(*reports_by_rank(tmp_path), "slabs", absolute=1e-9)


@pytest.mark.parametrize("argv, key", [
    (["--slabs", "2", "--slab-length", "1"], "slab-length"),
    (["--slab-dt-first", "0.1"], "slab-dt-first"),
    (["--slabs", "100", "--elements", "51"], "slabs"),
    (["--slabs", "0"], "slabs"),
    (["--slabs", "5", "--slab-dt-first", "5"], "slab-dt-first"),
    (["--slabs", "5", "--handoff", "magic"], "handoff"),
])
def test_bad_slab_input(argv, key, tmp_path, capsys):
    assert run_cli(PROG, main, argv + ["--json", str(tmp_path / "r.json"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not list(tmp_path.iterdir())
