"""The penalty's operator (moved rows equal their source rows) and the time-shifted row order,
on a time axis, (x, t) meshes, an (x, y, t) box and a quadrilateral mesh extruded in t."""

import json

import pytest

from tests.conftest import PYTHON, REPO, mpirun_prefix

SCRIPT = REPO / "tests" / "scripts" / "coupling_rows.py"


def coupling_report(kind, degree, ranks):
    import os
    import subprocess

    command = [PYTHON, str(SCRIPT), kind, str(degree)]
    if ranks > 1:
        command = mpirun_prefix(ranks) + command
    result = subprocess.run(command, capture_output=True, text=True, timeout=300,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("kind, degree", [("time", 1), ("time", 3), ("spacetime", 2),
                                          ("box", 1), ("box", 2), ("extruded", 2),
                                          ("spacetime", 3)])
@pytest.mark.parametrize("ranks", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_moved_rows_equal_their_source_rows(kind, degree, ranks):
    report = coupling_report(kind, degree, ranks)
    assert report["ranks"] == ranks
    assert report["B_norm"] > 0 and report["moved_nonzero_rows"] > 0
    assert report["mismatch"] == 0.0  # moved rows are copies of their source rows: exact
    assert report["other_rows_max"] == 0.0
    assert report["shift_is_permutation"] and report["shift_wrong_rows"] == 0
