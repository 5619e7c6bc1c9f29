"""Refusals of the state files (app/io/state_files.py): a nodal CSV must have one row per DOF
position, no more; a checkpoint must end before --t-end (a restart at T itself has no
time left to run)."""

import numpy as np
import pytest

from app.common.errors import InputError
from app.wave import solve

BASE = dict(length=1.0, nx=8, degree=1, u0="sin(pi*x)", left=0, right=0, t_end=0.5,
            elements=10, quiet=True, overwrite=True, assembly="tensor")


def nodal_csv(path, rows):
    np.savetxt(path, rows, delimiter=",", header="x,u,v", comments="")
    return path


def test_a_nodal_csv_with_a_row_more_than_the_nodes_is_refused(tmp_path):
    x = np.linspace(0.0, 1.0, 9)
    rows = np.column_stack([x, np.sin(np.pi * x), 0 * x])
    base = {key: value for key, value in BASE.items() if key != "u0"}
    solve(u0_file=nodal_csv(tmp_path / "nodes.csv", rows), **base)  # the nodes: taken
    extra = np.vstack([rows, [[0.4375, 0.5, 0.0]]])  # and a point between two nodes
    with pytest.raises(InputError, match="has 10 rows for the mesh's 9 DOF positions") as err:
        solve(u0_file=nodal_csv(tmp_path / "extra.csv", extra), **base)
    assert err.value.key == "u0_file"


def test_a_checkpoint_at_t_end_is_refused(tmp_path):
    checkpoint = tmp_path / "c.json"
    solve(checkpoint=checkpoint, **BASE)
    with pytest.raises(InputError, match="must come after it") as err:
        solve(restart=checkpoint, **BASE)  # it ends at 0.5, as this run would
    assert err.value.key == "restart"
    later = solve(restart=checkpoint, **{**BASE, "t_end": 0.6, "elements": 2})
    assert later.report["restarted_at"] == 0.5
