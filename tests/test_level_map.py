"""The level map of reused one-element slabs (app/spacetime/level_map.py) against the general
path."""

import json

import numpy as np
import pytest

from app import wave
from app.common.errors import SolveError
from app.spacetime import slabs
from tests.conftest import assert_same_to_round_off, run_module
from tests.test_wave import MANUFACTURED, PULSE, stable_axis


def one_element_slabs(data, degree, nx=12, t_end=3.0, extra=()):
    args = [*data, "--degree", degree, "--eps", 1e-12, *stable_axis(degree, nx, t_end),
            *extra]
    # the space-time slabs asked for: auto steps one-element slabs on the tensor path
    return [*args, "--slabs", args[args.index("--elements") + 1], "--assembly", "spacetime",
            "--quiet"]


def solve(args, level_map, monkeypatch):
    """(u at T, u_t at T, report) of an in-process run, with or without the level map."""
    monkeypatch.setattr(slabs, "LEVEL_MAP", level_map)
    _, result = wave.execute([str(a) for a in args])
    return result.u_final.ravel(), np.asarray(result.v_final).ravel(), result.report


@pytest.mark.parametrize("degree", [1, 2, 3])
@pytest.mark.parametrize("extra", [(), ("--exact", "none"),
                                   ("--damping", "0.3", "--exact", "none")],
                         ids=["slab-by-slab", "batched", "damped"])
def test_level_map_gives_the_general_answer(degree, extra, monkeypatch):
    args = one_element_slabs(PULSE, degree, extra=extra)
    u_map, v_map, report = solve(args, True, monkeypatch)
    u_gen, v_gen, general = solve(args, False, monkeypatch)
    assert report["slabs_on_level_map"] == report["slabs"] - 2  # all but the first of a shape
    assert general["slabs_on_level_map"] == 0
    assert np.abs(u_map - u_gen).max() <= 1e-12 * np.abs(u_gen).max()
    # u_t at T is a difference quotient over one time element: round-off times ~k^2 / h
    assert np.abs(v_map - v_gen).max() <= 1e-10 * np.abs(v_gen).max()
    for key in ("max_error_final", "l2_error"):
        if key in general:
            assert report[key] == pytest.approx(general[key], rel=1e-10)


@pytest.mark.parametrize("data, extra, mapped", [
    (PULSE, (), True),
    (PULSE, ("--force", "exp(-t)*sin(x)", "--exact", "none"), False),
    (PULSE, ("--left", "0", "--exact", "none"), False),
    (PULSE, ("--right", "0.01*t", "--exact", "none"), False),
    (MANUFACTURED, (), False),
    (PULSE, ("--petsc-option", "mat_mumps_icntl_14=200", "--exact", "none"), False),
], ids=["free", "source", "fixed-left", "moving-right", "manufactured", "petsc-options"])
def test_level_map_only_where_it_serves(data, extra, mapped, monkeypatch):
    """Sources and Dirichlet ends take the general path, and their answers stay right."""
    args = one_element_slabs(data, 2, nx=8, t_end=2.0, extra=extra)
    u, _, report = solve(args, True, monkeypatch)
    assert (report["slabs_on_level_map"] > 0) == mapped
    u_gen, _, _ = solve([*args, "--slab-rebuild"], False, monkeypatch)
    assert np.abs(u - u_gen).max() <= 1e-12 * max(1.0, np.abs(u_gen).max())


def test_a_wrong_level_map_answer_is_refused(monkeypatch):
    """The cheap check (backward error on the first step, every N steps, at the end)."""
    from app.spacetime.level_map import LevelMap

    made = LevelMap.__init__

    def spoiled(self, *args, **kwargs):
        made(self, *args, **kwargs)
        self.B.scale(1.0 + 1e-4)  # the kept factor is now of a slightly different matrix

    monkeypatch.setattr(LevelMap, "__init__", spoiled)
    with pytest.raises(SolveError, match="backward error"):
        solve(one_element_slabs(PULSE, 2, extra=("--exact", "none")), True, monkeypatch)


@pytest.mark.mpi
def test_two_ranks_take_the_general_path_to_the_same_answer(tmp_path):
    """The level map is serial: under mpirun the general path solves every slab."""
    finals, reports = [], []
    for ranks in (1, 2):
        csv, out = tmp_path / f"{ranks}.csv", tmp_path / f"{ranks}.json"
        result = run_module("app.wave", *one_element_slabs(PULSE, 3, t_end=2.0),
                            "--final-csv", csv, "--json", out, ranks=ranks)
        assert result.returncode == 0, result.stderr
        finals.append(np.loadtxt(csv, delimiter=",", skiprows=1)[:, 1])
        reports.append(json.loads(out.read_text()))
    assert reports[0]["slabs_on_level_map"] > 0 and reports[1]["slabs_on_level_map"] == 0
    assert_same_to_round_off(finals[0], finals[1])
