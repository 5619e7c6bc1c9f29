"""Graded time axes: the paper's SFD grids, and clear refusals of sizes that do not fit."""

import numpy as np
import pytest

from app.common.errors import InputError
from meshes.grading import time_nodes

pi = np.pi


def test_fig5_cubic_grid():
    nodes = time_nodes(11 * pi, 12, dt_first=pi / 10, dt_second=9 * pi / 10)
    sizes = np.diff(nodes)
    assert len(nodes) == 13 and nodes[0] == 0.0 and nodes[-1] == 11 * pi
    assert np.allclose(sizes[:2], [pi / 10, 9 * pi / 10]) and np.allclose(sizes[2:], pi)


def test_first_and_last_sizes():
    sizes = np.diff(time_nodes(10.0, 6, dt_first=0.5, dt_last=0.1))
    assert np.allclose(sizes, [0.5, 2.35, 2.35, 2.35, 2.35, 0.1])


def test_uniform_without_sizes():
    assert np.allclose(np.diff(time_nodes(3.0, 4)), 0.75)


def test_sizes_that_fill_the_axis_exactly():
    assert np.allclose(np.diff(time_nodes(1.0, 2, dt_first=0.25, dt_last=0.75)), [0.25, 0.75])


@pytest.mark.parametrize("kwargs, key", [
    ({"t_end": 1.0, "elements": 0}, "elements"),
    ({"t_end": 1.0, "elements": 2.5}, "elements"),
    ({"t_end": -1.0, "elements": 3}, "t_end"),
    ({"t_end": 1.0, "elements": 3, "dt_first": -0.1}, "dt_first"),
    ({"t_end": 1.0, "elements": 3, "dt_second": 0.0}, "dt_second"),
    ({"t_end": 1.0, "elements": 3, "dt_first": 0.6, "dt_second": 0.5}, "t_end"),
    ({"t_end": 1.0, "elements": 1, "dt_first": 0.1, "dt_last": 0.1}, "dt_last"),
    ({"t_end": 1.0, "elements": 2, "dt_first": 0.3, "dt_last": 0.3}, "elements"),
    ({"t_end": 1.0, "elements": 3, "dt_last": float("nan")}, "dt_last"),
])
def test_bad_sizes_name_their_key(kwargs, key):
    with pytest.raises(InputError) as info:
        time_nodes(**kwargs)
    assert info.value.key == key
