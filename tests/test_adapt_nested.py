"""--adapt on the interval without DOLFINx per mesh (app/adapt/nested.py,
app/algebra/prolongation.py), and the rule of when to remesh (app/adapt/adapt.py).

Against independent figures: polynomials of the degree on graded lattices (1D and a 2D
product) and their values at the fine nodes; the mass and stiffness matrices DOLFINx
assembles on the graded interval mesh itself; the remesh count a hand count of the margin
gives; the run that looks at every slab boundary.
"""

import numpy as np
import pytest
from mpi4py import MPI

from app.algebra.prolongation import kept_nodes, prolongation
from app.cli.wave_options import expression_variables
from app.common.timing import Phases
from app.inputs.options import resolve
from app.wave import OPTIONS, PROG, execute


def _apply(csr, numbers, graded_values):
    """P times graded nodal values given on the graded lattice (an array of its shape)."""
    pointer, columns, weights = csr
    flat = np.empty(numbers.size)
    flat[numbers.ravel()] = graded_values.ravel()
    return np.array([np.dot(weights[a:b], flat[columns[a:b]])
                     for a, b in zip(pointer[:-1], pointer[1:])])


@pytest.mark.parametrize("k", [1, 2, 3])
def test_prolongation_reproduces_the_graded_polynomials(k):
    """x^k on the graded nodes of 1D cells of 1, 2, 3 and 4 fine cells is x^k at every fine
    node (the nodes in lattice units, x = j / k: exact but for the rounding of the weights,
    a few ulp of 8^k); the weights of a row sum to 1; a graded node's row is itself."""
    kept = np.array([0, 1, 3, 6, 10])
    lattice = np.arange(k * 10 + 1)[:, None]
    mask, numbers, csr = prolongation(MPI.COMM_SELF, lattice, [kept], k)
    graded_x = kept_nodes(kept, k) / k
    fine_x = lattice[:, 0] / k
    assert np.abs(_apply(csr, numbers, graded_x**k) - fine_x**k).max() < 1e-13 * 10**k
    pointer, columns, weights = csr
    sums = np.add.reduceat(weights, pointer[:-1])
    assert np.abs(sums - 1).max() < 1e-14
    assert mask.sum() == len(graded_x) == 4 * k + 1
    own = pointer[:-1][mask]
    assert (np.diff(pointer)[mask] == 1).all() and (weights[own] == 1.0).all()


def test_prolongation_of_a_2d_product_grid():
    """Q2 on a product of graded point sets: x^2 y^2 + x y - y^2 at every fine node."""
    kx, ky, k = np.array([0, 4, 5, 6, 8]), np.array([0, 1, 2, 4]), 2
    lattice = np.array([(i, j) for j in range(4 * k + 1) for i in range(8 * k + 1)])
    mask, numbers, csr = prolongation(MPI.COMM_SELF, lattice, [kx, ky], k)
    gx, gy = (kept_nodes(kept, k) / k for kept in (kx, ky))
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    x, y = lattice[:, 0] / k, lattice[:, 1] / k
    found = _apply(csr, numbers, X**2 * Y**2 + X * Y - Y**2)
    assert np.abs(found - (x**2 * y**2 + x * y - y**2)).max() < 1e-12
    assert mask.sum() == numbers.size == len(gx) * len(gy)


def _values(*args):
    argv = [str(a) for a in ["--length", 12, "--nx", 24, "--u0", "exp(-(x - 6)**2)",
                             "--alpha", 1.5, "--quiet", *args]]
    return resolve(OPTIONS, argv, PROG, "", "wave", variables=expression_variables)


def _dense(A, order):
    rows = A.getSize()[0]
    dense = np.array([A.getValues(i, range(rows)) for i in range(rows)])
    return dense[np.ix_(order, order)]


@pytest.mark.parametrize("k", [1, 2, 3])
def test_nested_operators_are_dolfinx_on_the_graded_mesh(k):
    """P^T M P and P^T K P (PtAP of the fine grid's) against the mass and stiffness matrices
    DOLFINx assembles on the graded interval mesh itself (a^2 in K), DOFs matched by
    position: to round-off (the entries are sums of a few h / k-sized terms)."""
    from app.adapt.adapt_mesh import interval_mesh
    from app.adapt.nested import FineGrid, NestedMesh
    from app.problems.semidiscrete import semidiscrete_wave
    from app.tensor.tensor_wave import fine_space_keys, load_degrees, tensor_stepper

    values = _values("--degree", k)
    degrees = load_degrees(values)
    grid = FineGrid(values, MPI.COMM_SELF, 0.0, Phases(), degrees, fine_space_keys)
    vertices = np.array([0.0, 2.0, 4.0, 4.5, 5.0, 5.5, 6.0, 8.0, 12.0])
    nested = NestedMesh(grid, 0.0, Phases(), lambda system, given: tensor_stepper(
        values, MPI.COMM_SELF, system, degrees, given=given), vertices)
    graded = semidiscrete_wave(values, MPI.COMM_SELF, 0.0, Phases(),
                               mesh=interval_mesh(MPI.COMM_SELF, vertices))
    ours, theirs = (np.argsort(s.coordinates) for s in (nested.system, graded))
    assert nested.system.coordinates[ours] == pytest.approx(graded.coordinates[theirs],
                                                            abs=1e-12)
    assert nested.positions == len(theirs) == k * 8 + 1
    for mine, dolfinx in ((nested.system.M, graded.M), (nested.system.K, graded.K)):
        a, b = _dense(mine, ours), _dense(dolfinx, theirs)
        assert np.abs(a - b).max() < 1e-13 * np.abs(b).max()
        assert np.abs(b).max() > 0.1  # not two empty matrices
    nested.destroy()
    grid.destroy()


MOVING = ["--length", 60, "--u0", "exp(-(x - 8)**2)", "--v0", "2*(x - 8)*exp(-(x - 8)**2)",
          "--exact", "exp(-(x - 8 - t)**2)", "--t-end", 40, "--nx", 240, "--degree", 2,
          "--elements", 200, "--slabs", 200, "--stabilization", "projection", "--quiet",
          "--eps", 1e-12, "--adapt", "--adapt-coarse", 4, "--adapt-threshold", 1e-3]


def moving(*args):
    return execute([str(a) for a in [*MOVING, *args]])[1]


@pytest.mark.parametrize("margin", [2, 6])
def test_remeshes_follow_the_distance_over_the_margin(margin):
    """A pulse moving right 40 (a = 1) through one-element slabs: a mesh is fine the blocks
    within m = margin x 4 x 0.25 (plus a slab's travel, 0.2) of the hot blocks, and is
    replaced once the hot blocks plus a slab's travel reach a block not fine: after a
    travel of m to m + 2.2 (the hot blocks' edge and the fine zone's lie on blocks of 1),
    so between 40 / (m + 2.2) and 40 / m remeshes, not one a slab (measured m + 1 apart);
    the error at T that of the uniform run to 1 %."""
    result = moving("--adapt-margin", margin)
    report = result.report
    m = margin * 4 * 0.25
    assert 40 / (m + 2.2) <= report["remeshes"] <= 40 / m
    assert len(report["remesh_times"]) == report["remeshes"]
    assert (report["adapt"]["margin"], report["adapt"]["every"]) == (margin, None)
    travel = np.diff([0.0, *report["remesh_times"]])
    assert np.all(travel >= m) and np.all(travel <= m + 2.2)
    assert report["handoff_error"].count(0.0) == 199 - report["remeshes"]
    uniform = execute([str(a) for a in MOVING[:MOVING.index("--slabs")]] +
                      ["--quiet", "--eps", "1e-12", "--stabilization", "projection"])[1]
    assert report["max_error_final"] == pytest.approx(uniform.report["max_error_final"],
                                                      rel=0.01)
    assert max(report["dofs_per_slab"]) < 0.6 * (2 * 240 + 1)  # measured 0.41, 0.51


def test_skipped_looks_are_the_run_that_looks_every_slab(monkeypatch):
    """Without a source the mesh is not looked at while the hot blocks cannot reach the
    coarse ones (half the slack at a): the same remeshes, meshes and u at T as a run that
    looks at every slab boundary (fine_slack 0)."""
    import app.adapt.adapt as adapt

    skipping = moving()
    looks = []
    original = adapt._marked
    monkeypatch.setattr(adapt, "_marked", lambda *a: looks.append(1) or original(*a))
    monkeypatch.setattr(adapt, "fine_slack", lambda *args: 0.0)
    every = moving()
    assert skipping.report["remesh_times"] == every.report["remesh_times"]
    assert skipping.report["dofs_per_slab"] == every.report["dofs_per_slab"]
    assert np.abs(skipping.u_final - every.u_final).max() == 0.0
    assert len(looks) >= 199  # the second run did look every time


def test_a_mesh_serves_at_most_adapt_every_slabs():
    """--adapt-every 10 with a margin that would serve 9 time units: a new marking every 10
    slabs (2 time units), a remesh every time, as the pulse has moved 2 blocks."""
    report = moving("--adapt-margin", 8, "--adapt-every", 10).report
    assert report["remeshes"] == 19
    apart = np.diff(report["remesh_times"])  # 10 equal slabs of about 0.2 each
    assert np.ptp(apart) < 1e-9 and apart[0] == pytest.approx(2.0, abs=0.02)
