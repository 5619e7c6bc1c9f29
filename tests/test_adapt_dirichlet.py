"""--adapt with a moving Dirichlet end carrying the wave through the hand-offs
(app/adapt/adapt_mesh.py: GradedSpace.transfer and state_of give the new mesh's end DOF the
data g(t) and the velocity g'(t) at the hand-off time).

The pulse u = f(x + t), f(s) = exp(-(s - 3)^2), travels left out of [0, 20] through
x = 0, where u(0, t) = f(t) (x = 20: f(20 + t)); five slabs to T = 5 regrade the mesh at
t = 2 and t = 4, where the pulse is half out: g = e^-1 and g' = +-2 e^-1 there. Against
the exact solution, the graded run must be as accurate as the uniform fine grid's
(measured 2.86e-4 and 2.89e-4 at T; 8.15e-4 and 8.30e-4 in L2): the hand-offs are exact
where the new mesh is the finer, and in its coarse blocks the pulse is below 1 % of its
peak; a wrong end value or rate at a hand-off puts an error of the size of g or h g' there.
"""

import numpy as np
import pytest
from mpi4py import MPI

from app.adapt.adapt_mesh import GradedSpace, IntervalFunction, graded_vertices
from app.cli.wave_options import expression_variables
from app.common.timing import Phases
from app.inputs.options import resolve
from app.wave import OPTIONS, PROG, execute
from tests.conftest import ADAPT_EVERY_SLAB

F = "exp(-({s} - 3)**2)"
PULSE = ["--length", 20, "--nx", 80, "--degree", 2, "--u0", F.format(s="x"),
         "--v0", f"-2*(x - 3)*{F.format(s='x')}", "--left", F.format(s="t"),
         "--right", F.format(s="(20 + t)"), "--exact", F.format(s="(x + t)"),
         "--t-end", 5, "--elements", 100, "--eps", 1e-10, "--quiet",
         "--stabilization", "projection"]  # no limit on the time elements


def report(*extra):
    return execute([str(a) for a in [*PULSE, *extra]])[1].report


@pytest.fixture(scope="module")
def uniform():
    return report("--assembly", "tensor")


@pytest.mark.parametrize("transfer", ["project", "interpolate"])
@pytest.mark.parametrize("assembly", ["tensor", "spacetime"])
def test_moving_end_through_the_handoffs_keeps_the_fine_grids_accuracy(uniform, transfer,
                                                                       assembly):
    graded = report("--adapt", *ADAPT_EVERY_SLAB, "--slabs", 5, "--adapt-threshold", 0.01,
                    "--adapt-transfer", transfer, "--assembly", assembly)
    # the meshes change at t = 2 and 4 (a hand-off error of their own), not at 1 and 3
    assert graded["dofs_per_slab"] == [77, 77, 63, 63, 49]
    assert [e > 0 for e in graded["handoff_error"]] == [False, True, False, True]
    # 1.05: the measured 1.017 (interpolation's L2) with a margin, far below what a wrong
    # end value (e^-1) or rate (h g' = 0.09) at a hand-off costs
    assert graded["max_error_final"] < 1.05 * uniform["max_error_final"]
    assert graded["l2_error"] < 1.05 * uniform["l2_error"]
    assert uniform["max_error_final"] < 5e-4  # the fine grid resolves the pulse


@pytest.mark.parametrize("transfer", ["project", "interpolate"])
def test_transfer_gives_the_end_its_data_and_rate_whatever_the_state_holds(transfer):
    """A state whose end value is not the data (u = cos x, v = sin x; g = 1/2 + sin 2t)
    moved onto a finer mesh at t = 0.9: the end DOF takes g(t) and g'(t) = 2 cos 2t (to
    1e-9: g' by fourth-order differences of step 1e-4, error below 1e-12); the reaction
    is M v of that v (the free DOFs' transfer: tests/test_adapt.py, on nested meshes)."""
    comm = MPI.COMM_WORLD
    values = resolve(OPTIONS, ["--length", "8", "--nx", "16", "--degree", "2", "--u0", "0.5",
                               "--left", "0.5 + sin(2*t)", "--quiet"], PROG, "", "wave",
                     variables=expression_variables)

    def space(marked):
        return GradedSpace(values, comm, 0.0, Phases(comm), None,
                           graded_vertices(np.array(marked), 16, 4, 8.0))

    coarse, fine = space([False, True, False, False]), space([True, True, False, False])
    V = coarse.system.V
    x = V.tabulate_dof_coordinates()[:V.dofmap.index_map.size_local, 0]
    state = IntervalFunction.gather(V, np.column_stack([np.cos(x), np.sin(x)]), 2)
    t = 0.9
    u, v, reaction, _ = fine.transfer(state, t, transfer, 1.0)
    assert len(fine.fixed) == 1
    assert u[fine.fixed] == pytest.approx(0.5 + np.sin(2 * t), rel=0, abs=1e-15)
    assert v[fine.fixed] == pytest.approx(2 * np.cos(2 * t), rel=0, abs=1e-9)
    assert np.abs(reaction - fine.mass_times(v)).max() < 1e-14  # M v of these v
    coarse.destroy(), fine.destroy()
