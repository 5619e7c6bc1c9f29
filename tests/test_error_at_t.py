"""The reported error at T is over every spatial position, the boundary's included
(app/problems/results.py: max_error_final, max_error_final_vertices, relative_error_final), on the
space-time path and the tensor path, in 1D and 2D.

The run is u = 1 (u0 = 1, v0 = 0, no force, free ends), which every path reproduces to
round-off, measured against the "exact" solution 1 + b with a bump b = 1/2 cos^2(pi x / 2)
(2D: times cos^2(pi y / 2)) largest at the corner x = 0 (y = 0) only: the error there is
1/2, at every other position less, so the figures are known by hand: max error 1/2 (a
vertex), relative 1/2 / (1 + 1/2) = 1/3.
"""

import json

import numpy as np
import pytest

from app.wave import main

BUMP = {1: "1 + cos(pi*x/2)**2/2", 2: "1 + (cos(pi*x/2)*cos(pi*y/2))**2/2"}
# projection-stabilized: no stability limit on the time elements; u = 1 solves every
# equation of any eps exactly, and a moderate eps keeps the penalty's 1/eps round-off small
COMMON = ["--length", 1, "--nx", 6, "--u0", "1", "--v0", "0", "--t-end", 0.4,
          "--elements", 8, "--eps", 1e-4, "--quiet", "--stabilization", "projection"]
PLANE = ["--height", 1, "--ny", 5]


@pytest.mark.parametrize("assembly", ["spacetime", "tensor"])
@pytest.mark.parametrize("dimension, degree", [(1, 1), (1, 2), (2, 1), (2, 2)])
def test_error_at_t_counts_the_boundary_positions(assembly, dimension, degree, tmp_path):
    report_file = tmp_path / "run.json"
    argv = [*COMMON, *(PLANE if dimension == 2 else []), "--degree", degree,
            "--assembly", assembly, "--exact", BUMP[dimension], "--json", report_file,
            "--final-csv", tmp_path / "final.csv"]
    assert main([str(a) for a in argv]) == 0
    report = json.loads(report_file.read_text())
    # the run is u = 1 (a linear solve of consistent data, round-off only), at every
    # position of the final CSV (x,u,v or x,y,u,v)
    table = np.loadtxt(tmp_path / "final.csv", delimiter=",", skiprows=1)
    assert len(table) == (6 * degree + 1) * ((5 * degree + 1) if dimension == 2 else 1)
    # 1e-6: above the round-off of u_h = 1 (measured up to 8e-9, 2D Q2 space-time, on
    # Debian 13's PETSc 3.22 and MUMPS; 4e-10 on Debian 12), far below the gap to the bump's
    # next-largest value (1/2 cos^2(pi h / 2) <= 0.49 at the nearest other position)
    assert np.abs(table[:, dimension] - 1.0).max() < 1e-6
    assert report["assembly"] == assembly
    assert report["max_error_final"] == pytest.approx(0.5, abs=1e-6)
    assert report["max_error_final_vertices"] == pytest.approx(0.5, abs=1e-6)
    assert report["relative_error_final"] == pytest.approx(1 / 3, abs=1e-6)
