"""``--adapt`` on the tensor path without DOLFINx per mesh: graded meshes nested in the fine grid.

The fine grid (``--nx`` cells on the interval, ``--nx`` x ``--ny`` quadrilaterals on the
rectangle, ``--nx`` x ``--ny`` x ``--nz`` hexahedra in the box) is assembled once
(:class:`FineGrid`: its system, the penalty's data, the error measure). A graded mesh keeps
some of the fine vertices of each axis (whole blocks fine, one cell a block elsewhere,
app/adapt/adapt_mesh.py): a product of graded point sets, whose cells are unions of fine
cells. With equispaced nodes its Q_k space is a subspace of the fine one, the columns of the
prolongation P (app/algebra/prolongation.py). So a graded mesh (:class:`NestedMesh`) is
algebra on the fine grid's matrices:

- its operators are P^T M P, P^T K P (and P^T C P), PETSc's PtAP, its loads P^T f(t), its
  initial data the fine nodal values at its nodes;
- its error is the fine error measure of P u, the same function;
- a hand-off from another graded mesh takes the fine nodal values of the old state, P_old u,
  and either picks the new mesh's nodes among them (``interpolate``) or solves the Galerkin
  projection M_new x = P_new^T M P_old u (``project``): both exact where the new mesh is the
  finer;
- the hand-off error is the energy norm of P_new u_new - P_old u_old in the fine M and K.

No mesh, compile or assembly happens after the fine grid's.
"""

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.adapt.adapt_mesh import MassSolves
from app.algebra.prolongation import prolongation
from app.algebra.solver import solver_report
from app.io.series import lattice_cells
from app.problems.semidiscrete import SemiDiscrete, semidiscrete_wave, with_product
from app.problems.stepping import final_state
from app.tensor.level_grid import LevelOutputs
from meshes.grading import refined_levels

__all__ = ["FineGrid", "NestedMesh", "NestedState", "SteppedMesh", "fine_axes"]


def fine_axes(values) -> list:
    """(extent, fine cells) of each axis of the run's domain: x, then y and z where given."""
    return [(values[side], values[cells]) for side, cells in
            (("length", "nx"), ("height", "ny"), ("depth", "nz")) if values.get(side) is not None]


class FineGrid:
    """The fine grid of a nested run: its semi-discrete system at t0, the lattice point of
    each owned DOF (app/algebra/prolongation.py), and what a stepper takes of the fine space
    (the penalty's data, the error measure, the dimension: ``space_keys``'s)."""

    def __init__(self, values, comm, t0: float, timings, degrees, space_keys):
        self.values, self.comm, self.k = values, comm, values["degree"]
        self.system = semidiscrete_wave(values, comm, t0, timings, degrees.get("L"))
        points = self.system.coordinates.reshape(len(self.system.coordinates), -1)
        self.extents, self.cells = (list(column) for column in zip(*fine_axes(values)))
        spacing = np.array(self.extents) / np.array(self.cells) / self.k
        self.lattice = np.rint(points[:, :len(self.cells)] / spacing).astype(np.int64)
        # the owned DOFs at fine vertices, and each one's place in the vertex lattice
        self.on_vertex = np.all(self.lattice % self.k == 0, axis=1)
        self.vertex_of = np.ravel_multi_index(tuple((self.lattice[self.on_vertex] // self.k).T),
                                              self.vertex_shape)
        self._x, self._y = self.system.M.createVecRight(), self.system.M.createVecLeft()
        with timings("assemble"):  # app.tensor.tensor_wave.fine_space_keys
            self.keys = space_keys(values, self.system, degrees)

    @property
    def vertex_shape(self) -> tuple:
        return tuple(n + 1 for n in self.cells)

    def initial_state(self) -> "NestedState":
        """The initial data's nodal values, as a state."""
        return NestedState(self, self.system.u0, self.system.v0)

    def times(self, A, values: np.ndarray):
        """A values of fine owned values, as a fine Vec (a work vector: read it before the
        next call)."""
        self._x.array[:] = values
        A.mult(self._x, self._y)
        return self._y

    def energy(self, du: np.ndarray, dv: np.ndarray) -> float:
        """sqrt(dv' M dv + du' K du) of fine owned differences (K carries a^2)."""
        total = sum(self.times(A, x).dot(self._x)
                    for A, x in ((self.system.M, dv), (self.system.K, du)))
        return float(np.sqrt(max(total, 0.0)))

    def destroy(self):
        for A in (self.system.M, self.system.K, self.system.C, self._x, self._y,
                  self.keys["v0_load"]):
            if A is not None:
                A.destroy()


class NestedState:
    """A state (u, v) handed over between nested meshes: its fine owned nodal values."""

    def __init__(self, grid: FineGrid, u: np.ndarray, v: np.ndarray):
        self.grid, self.u, self.v = grid, u, v

    def vertex_indicator(self, alpha: float) -> np.ndarray:
        """|u| + |v| / a at the fine grid's vertices (an array of the vertex lattice's
        shape), on every rank."""
        grid = self.grid
        at = np.zeros(int(np.prod(grid.vertex_shape)))
        on = grid.on_vertex
        at[grid.vertex_of] = np.abs(self.u[on]) + np.abs(self.v[on]) / alpha
        if grid.comm.size > 1:
            grid.comm.Allreduce(MPI.IN_PLACE, at, op=MPI.MAX)
        return at.reshape(grid.vertex_shape)

    def axis_indicators(self, alpha: float) -> list:
        """The vertex indicator's largest value over each fine vertex of each axis (over
        the other axes): what marks that axis's blocks."""
        at = self.vertex_indicator(alpha)
        return [at.max(axis=tuple(b for b in range(at.ndim) if b != a))
                for a in range(at.ndim)]


class SteppedMesh:
    """What a graded mesh driving a tensor stepper does (``stepper``, ``outputs``, ``k``,
    ``values``, ``system``): its elements, and the run's report at the end."""

    def begin(self, t: float) -> None:
        self.stepper.start(t)

    def advance(self, axis, first: int, end: int, slab: int, record, timings) -> None:
        """Elements first .. end - 1 (slabs from ``slab`` on), their figures into
        ``record``."""
        t_nodes, last = axis.nodes, axis.elements - 1
        for n in range(first, end):
            with timings("solve"):
                self.stepper.step(t_nodes[n], t_nodes[n + 1] - t_nodes[n], first=n == 0,
                                  checked=n == last)
                if self.outputs is not None:
                    self.outputs.add(n, self.stepper.levels,
                                     refined_levels(t_nodes[n:n + 2], self.k))
            with timings("postprocess"):
                record.step(self.stepper, n == 0, axis)

    def finish(self, record, comm, axis, stability) -> tuple:
        """(x, u, v at T on rank 0; the run's report)."""
        x_levels, u_final, v_final, _ = final_state(self.system, self.stepper, comm)
        report = record.report(comm, axis, {"eps": self.values["eps"], **stability,
                                            **record.first})
        report.update(later_elements=self.stepper.later_path,
                      later_element_median_s=record.median_seconds(comm),
                      separable=solver_report(self.stepper.solvers())["separable"])
        return x_levels, u_final, np.zeros(0) if v_final is None else v_final, report


class NestedMesh(SteppedMesh, MassSolves):
    """One graded mesh nested in the fine grid (``layout``: its vertices on the interval, a
    tuple of each axis's vertices on the rectangle and the box): its prolongation P, its system
    P^T (M, K, C) P with the fine loads restricted, its mass solves and tensor stepper
    (``stepper_of(system, fine space keys)``)."""

    planar = False

    def __init__(self, grid: FineGrid, t: float, timings, stepper_of, layout, series=None):
        values, fine, comm = grid.values, grid.system, grid.comm
        self.grid, self.values, self.layout, self.k = grid, values, layout, grid.k
        axes = layout if isinstance(layout, tuple) else (layout,)
        kept = [np.rint(np.asarray(vertices) * n / extent).astype(np.int64)
                for vertices, extent, n in zip(axes, grid.extents, grid.cells)]
        with timings("assemble"):
            self.mask, numbers, (pointer, columns, weights) = prolongation(comm, grid.lattice,
                                                                           kept, self.k)
            csr = (pointer.astype(PETSc.IntType), columns.astype(PETSc.IntType), weights)
            n_fine, owned = len(grid.lattice), int(self.mask.sum())
            self.P = PETSc.Mat().createAIJ(
                ((n_fine, PETSc.DETERMINE), (owned, PETSc.DETERMINE)), csr=csr,
                comm=fine.M.getComm())
            self.P.assemble()
            self._x, self._y = self.P.createVecRight(), self.P.createVecLeft()
            M, K, C = (None if A is None else A.PtAP(self.P) for A in (fine.M, fine.K, fine.C))
            self._force = M.createVecRight() if fine.forced else None
            fine_fixed = fine.fixed - fine.M.getOwnershipRange()[0]  # owned, local
            fixed_here = self.mask[fine_fixed]
            local = np.cumsum(self.mask) - 1  # fine local index -> graded local index
            fixed = (M.getOwnershipRange()[0] + local[fine_fixed[fixed_here]]
                     ).astype(PETSc.IntType)
            system = SemiDiscrete(
                M, K, C, fine.u0[self.mask], fine.v0[self.mask], self._force_at, fixed,
                lambda time: fine.fixed_values(time)[fixed_here], fine.forced, None,
                fine.coordinates[self.mask])
        with timings("assemble"):
            with_product(system, values, comm)
        MassSolves.__init__(self, system, comm, timings)
        with timings("assemble"):
            self.stepper = stepper_of(system, self._given(grid.keys))
        self.outputs = None
        if series is not None:  # the u(x) series, from now on on this mesh's nodes
            self.outputs = LevelOutputs(system.coordinates, comm, series)
            if len(kept) == 1:
                series.new_mesh(self.outputs.points[:, 0])
            else:  # the node lattice's quadrilaterals, points x fastest as the outputs'
                series.new_mesh(self.outputs.points, lattice_cells(numbers.shape))

    def _given(self, keys: dict) -> dict:
        """The fine space's keys of the stepper restricted to this mesh: W v0 as P^T W v0,
        the error of owned values as the fine error of P u."""
        given = dict(keys)
        if keys["v0_load"] is not None:
            given["v0_load"] = self.restrict(keys["v0_load"])
        if keys["error"] is not None:
            error = keys["error"]
            given["error"] = lambda columns, times: error(self.prolong(columns), times)
        return given

    def _force_at(self, t: float):
        self.P.multTranspose(self.grid.system.force_at(t), self._force)
        return self._force

    def restrict(self, fine_vec):
        """P^T of a fine Vec, a new Vec of this mesh."""
        out = self.P.createVecRight()
        self.P.multTranspose(fine_vec, out)
        return out

    def prolong(self, columns: np.ndarray) -> np.ndarray:
        """P of owned values (a column per field), the fine owned values."""
        columns = np.asarray(columns).reshape(self.P.getLocalSize()[1], -1)
        out = np.empty((self.P.getLocalSize()[0], columns.shape[1]))
        for j in range(columns.shape[1]):
            self._x.array[:] = columns[:, j]
            self.P.mult(self._x, self._y)
            out[:, j] = self._y.array_r
        return out

    def state(self, t: float) -> NestedState:
        """The stepper's (u, v) at t as fine nodal values, v the reaction's velocity."""
        u = self.stepper.levels[:, -1]
        v = self.velocity(self.stepper.reaction, t)
        fine = self.prolong(np.column_stack([u, v]))
        return NestedState(self.grid, fine[:, 0], fine[:, 1])

    def probe(self, t: float) -> NestedState:
        """(u, v) at t for the indicator alone, without a mass solve: v the last element's
        end slope."""
        fine = self.prolong(np.column_stack([self.stepper.levels[:, -1],
                                             self.stepper.v.array_r]))
        return NestedState(self.grid, fine[:, 0], fine[:, 1])

    def take_over(self, state: NestedState, t: float, transfer: str, alpha: float) -> float:
        """Start the stepper at t from another nested mesh's state; returns the energy norm
        of the difference of the transferred state from it."""
        if transfer == "interpolate":  # the new nodes are fine nodes
            uv = np.column_stack([state.u[self.mask], state.v[self.mask]])
        else:  # M_new x = P_new^T M_fine (P_old u_old)
            uv = np.empty((int(self.mask.sum()), 2))
            for j, values in enumerate((state.u, state.v)):
                moments = self.restrict(self.grid.times(self.grid.system.M, values))
                uv[:, j] = self.mass_solve(moments.array_r)
                moments.destroy()
        if len(self.fixed):
            uv[self.fixed, 0] = self.system.fixed_values(t)
            uv[self.fixed, 1] = self.end_rate(t)
        fine = self.prolong(uv)
        error = self.grid.energy(fine[:, 0] - state.u, fine[:, 1] - state.v)
        self.system.v0 = uv[:, 1]
        self.stepper.resume(t, uv[:, 0], self.mass_times(uv[:, 1]))
        return error

    def destroy(self):
        self.stepper.destroy()
        MassSolves.destroy(self)
        for A in (self.system.M, self.system.K, self.system.C, self.P, self._force, self._x,
                  self._y):
            if A is not None:
                A.destroy()
