"""Outputs and scenes on a rectangle (issue 14, items 4 and 6): the snapshots of --plot are
the solution's own DOF values at their times, whole domain, slabs and 2 ranks alike; the
error map; VTX on hexahedra (DOLFINx 0.7+); the membrane, pulse2d and pulse2d-long scenes.
"""

import json

import numpy as np
import pytest

from app.wave import execute, main
from tests.conftest import (
    PYTHON,
    REPO,
    assert_same_to_round_off,
    mpirun_prefix,
    pixels_of,
    png_pixels,
)

MEMBRANE = ["--scene", "membrane"]
# the membrane scene on a mesh of half its elements in x, y and t (the same h_t / h_x)
MEMBRANE_COARSE = [*MEMBRANE, "--nx", 4, "--ny", 2, "--elements", 35, "--dt-first", 4 / 35]
# a short run of the membrane scene: Q2 on 4 x 2 elements, T = 0.6 over 6 elements
SHORT = [*MEMBRANE, "--nx", 4, "--ny", 2, "--t-end", 0.6, "--elements", 6,
         "--dt-first", 0.1]


def executed(args, tmp_path):
    """(values, WaveResult) of a run with a --plot, in this process; nothing is written."""
    values, result = execute([*map(str, args), "--plot", str(tmp_path / "u.png"), "--quiet",
                              "--overwrite"])
    result.files.discard()
    return values, result


def dof_values_at(uh, t):
    """The solution's DOF values at time t, sorted by y, then x (the grid's position order),
    read from the DOF coordinates of its space (serial), not through the DOF grid."""
    owned = uh.function_space.dofmap.index_map.size_local
    coords = uh.function_space.tabulate_dof_coordinates()[:owned]
    at = np.nonzero(np.isclose(coords[:, 2], t, rtol=0, atol=1e-12))[0]
    rounded = np.round(coords[at], 12)  # the mesh's coordinates carry round-off
    order = np.lexsort((rounded[:, 0], rounded[:, 1]))
    return coords[at[order], :2], uh.x.array[at[order]]


def test_snapshots_are_the_dofs_at_their_times(tmp_path):
    values, result = executed([*SHORT, "--assembly", "spacetime"], tmp_path)
    t, field = result.plot_field
    levels = result.grid.t_levels
    assert len(t) == 6 and t[0] == levels[0] and t[-1] == levels[-1]
    # the levels nearest to equal steps in t: 13 levels of 0.05 against steps of 0.12
    assert np.abs(t - np.linspace(0.0, 0.6, 6)).max() <= 0.025 + 1e-12
    for time, row in zip(t, field):
        points, dofs = dof_values_at(result.solution, time)
        # the panel's points are the dof coordinates (a few roundings apart at most) and its
        # values the solution's dofs, copied
        assert np.allclose(points, result.x_levels, rtol=0, atol=1e-14)
        assert np.array_equal(row, dofs)


def test_panels_are_oriented_and_the_error_map_is_the_final_error(tmp_path):
    values, result = executed(SHORT, tmp_path)
    from app.cli.wave_output import snapshot_panels

    panels = snapshot_panels(result)
    assert [same for _, _, same in panels] == [True] * 6 + [True, False]
    x, y = np.linspace(0.0, 2.0, 9), np.linspace(0.0, 1.0, 5)  # the Q2 nodes of 4 x 2
    label, first, _ = panels[0]
    assert label == "t = 0" and first.shape == (5, 9)  # rows in y, columns in x
    u0 = np.sin(np.pi * x[None, :] / 2) * np.sin(np.pi * y[:, None])
    assert np.abs(first - u0).max() < 1e-14  # u0 is imposed at the nodes
    error = panels[-1][1]
    # u_h(T) - u(T): the same subtraction of the same arrays, so the same bits
    assert np.array_equal(error, panels[5][1] - panels[-2][1])
    assert np.abs(error).max() == pytest.approx(result.report["max_error_final"], rel=1e-12)
    omega = np.pi * np.sqrt(5) / 2
    assert np.abs(panels[-2][1] - u0 * np.cos(omega * 0.6)).max() < 1e-14


def test_slabs_draw_the_whole_domain_snapshots(tmp_path):
    """The slabs gather the same levels as the whole domain, each slab its own."""
    _, whole = executed(SHORT, tmp_path)
    _, slabs = executed([*SHORT, "--slabs", 4], tmp_path)
    assert slabs.report["slabs"] == 4
    assert np.allclose(slabs.plot_field[0], whole.plot_field[0], rtol=0, atol=1e-12)
    assert_same_to_round_off(whole.plot_field[1], slabs.plot_field[1], relative=1e-10)


def test_the_plot_is_written(tmp_path):
    from matplotlib import colormaps

    png = tmp_path / "membrane.png"
    assert main([*map(str, SHORT), "--plot", str(png), "--quiet"]) == 0
    # 10 inches at 110 dpi, three rows of panels; measured: 34 % drawn, 18155 colours
    rgb = png_pixels(png, 1100, 770)
    assert (rgb < 0.95).any(axis=-1).mean() > 0.15
    for end in (0.0, 1.0):  # both ends of the symmetric colour scale (measured 302, 284)
        assert pixels_of(rgb, colormaps["RdBu_r"](end)[:3]) > 100
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.mpi
def test_two_ranks_plot_the_serial_snapshots(tmp_path):
    import os
    import subprocess

    fields = []
    for ranks in (1, 2):
        out = tmp_path / f"{ranks}.npz"
        command = [PYTHON, str(REPO / "tests" / "scripts" / "plot_field.py"), str(out),
                   *map(str, SHORT), "--slabs", "2"]
        result = subprocess.run(mpirun_prefix(ranks) + command if ranks > 1 else command,
                                capture_output=True, text=True, timeout=300,
                                env=dict(os.environ, PYTHONPATH=str(REPO)))
        assert result.returncode == 0, result.stderr
        fields.append(np.load(out))
    assert np.array_equal(fields[0]["t"], fields[1]["t"])
    assert_same_to_round_off(fields[0]["field"], fields[1]["field"], relative=1e-10)


def test_vtx_writes_the_hexahedral_field(tmp_path):
    """ADIOS2 (DOLFINx 0.7+): the Q2 field on the hexahedra at its own degree; the bytes of
    its DOF values and of their coordinates are in the BP4 data (no adios2 module here)."""
    from mpi4py import MPI

    from app.common.compat import HAS_VTX
    from app.cli.wave_output import write_outputs

    if not HAS_VTX:
        pytest.skip("this DOLFINx has no VTXWriter (0.7+; Debian 13)")
    bp = tmp_path / "u.bp"
    values, result = execute([*map(str, SHORT), "--assembly", "spacetime", "--vtx", str(bp),
                              "--quiet"])  # the space-time solution at its own degree
    write_outputs(values, result, MPI.COMM_WORLD)
    assert (bp / "md.idx").stat().st_size > 0
    data = b"".join(p.read_bytes() for p in sorted(bp.glob("data.*")))
    V = result.solution.function_space
    assert V.dofmap.index_map.size_global == 9 * 5 * 13  # every Q2 node
    assert result.solution.x.array.tobytes() in data
    assert np.ascontiguousarray(V.tabulate_dof_coordinates()).tobytes() in data
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def newton_cotes_weights(count, degree, length):
    """Weights of the closed Newton-Cotes rule of ``degree`` composed over ``count``
    elements: the exact integral of the Q_k interpolant along one direction."""
    nodes = np.linspace(0.0, 1.0, degree + 1)
    vandermonde = np.vander(nodes, increasing=True).T
    element = np.linalg.solve(vandermonde, 1.0 / np.arange(1, degree + 2))
    weights = np.zeros(count * degree + 1)
    for e in range(count):
        weights[e * degree:(e + 1) * degree + 1] += element * length / count
    return weights


def run(args, tmp_path, name="r"):
    report, final = tmp_path / f"{name}.json", tmp_path / f"{name}.csv"
    assert main([*map(str, args), "--json", str(report), "--final-csv", str(final),
                 "--quiet", "--overwrite"]) == 0
    from tests.test_wave2d import read_csv

    return json.loads(report.read_text()), read_csv(final)[1]


def test_membrane_converges_at_its_rate_and_stays_under_its_bound(tmp_path):
    """The scene and the same mode on half its elements in x, y and t: Q2 errors fall at
    least as 2^-(k + 1) (the L2 rate 3.3, the rate at T 3.9 measured), and the scene's own
    error at T is under 3e-3 (measured 2.70e-3)."""
    scene, _ = run(MEMBRANE, tmp_path, "scene")
    coarse, _ = run(MEMBRANE_COARSE, tmp_path, "coarse")
    assert scene["scene"] == "membrane" and scene["dofs"] == 17 * 9 * 141
    for key in ("l2_error", "max_error_final"):
        rate = np.log2(coarse[key] / scene[key])  # between k + 1 = 3 and 2k = 4
        assert 2.7 <= rate <= {"l2_error": 3.7, "max_error_final": 4.5}[key], (key, rate)
    assert scene["max_error_final"] < 3e-3 and scene["stability_ratio"] < 0.8


def test_pulse2d_keeps_its_mean_and_its_mirror_symmetry(tmp_path):
    """Free sides and v0 = 0: the equations of the test functions constant in space are
    the PWR system of m'' = 0 for the mean m(t), whose solution is m(0), so the integral of
    u_h(T) is that of the interpolated u0 to round-off. u0 is symmetric about y = 3, and so
    is u_h."""
    report, final = run(["--scene", "pulse2d"], tmp_path)
    assert report["scene"] == "pulse2d" and report["stability_ratio"] < 0.8
    weights = newton_cotes_weights(12, 2, 6.0)
    u = final[:, 2].reshape(25, 25)  # rows in y, columns in x
    x, y = final[:25, 0], final[::25, 1]
    u0 = np.exp(-2 * ((x[None, :] - 2.5) ** 2 + (y[:, None] - 3) ** 2))
    mean, start = weights @ u @ weights, weights @ u0 @ weights
    # eps = 1e-10 makes the condition number ~1e10: measured 3.2e-10 (mean), 1.7e-8 (mirror)
    assert abs(mean - start) < 2e-9 * start, (mean, start)
    assert np.abs(u).max() > 0.05  # the pulse has not left (no flux through free sides)
    assert_same_to_round_off(u, u[::-1], relative=1e-7)


def test_the_large_scene_fits_in_slabs_only():
    """pulse2d-long, from the estimate alone: more than this machine's 24 GiB as one
    system (refused, naming the way out), a few GB in its slabs (accepted)."""
    from app.common.errors import InputError
    from app.checks.guards import check_size, wave_budget
    from app.inputs.options import resolve
    from app.cli.wave_options import OPTIONS, PROG, expression_variables

    values = resolve(OPTIONS, ["--scene", "pulse2d-long"], PROG, "", "wave",
                     variables=expression_variables)
    whole = dict(values, slabs=None)
    assert values["slabs"] is not None and wave_budget(whole)[0] > 24 * 2**30
    with pytest.raises(InputError, match="memory") as refusal:
        check_size(wave_budget(whole), 1, 1, allow=False)
    assert refusal.value.key == "elements" and "--slabs" in refusal.value.message
    assert wave_budget(values)[0] < 6 * 2**30
    check_size(wave_budget(values), 1, 1, allow=False)  # no refusal
