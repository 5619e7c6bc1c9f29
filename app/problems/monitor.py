"""What a stepped wave run records at every time level: u at probe points, and the energy.

The stepping loop (:func:`app.problems.stepping.run_stepped_wave`, shared by PWR on the tensor
path and the baselines) hands each new time level's owned values of u and v to a
:class:`LevelMonitor`. A probe is a fixed linear functional of u: ``u(x0) = sum_i
phi_i(x0) U_i``, its weights phi_i(x0) found once by evaluating the basis in the cell
that holds x0 (:func:`probe_weights`). The discrete energy of ``M u'' + K u = f`` is
``E = 1/2 v'Mv + 1/2 u'Ku`` with the assembled spatial M and K (no boundary conditions:
every DOF, fixed ones included). Both are sums over the owned DOFs, added over the ranks
once at the end (:meth:`LevelMonitor.finish`): no collective call a level.
"""

import numpy as np
from mpi4py import MPI

from app.common.errors import InputError
from app.inputs.option_values import number_value
from meshes.grading import refined_levels

__all__ = ["LevelMonitor", "check_level_outputs", "function_of", "is_stepped", "monitor_of",
           "probe_label", "probe_points", "probe_weights", "record_step", "spacetime_probes"]


def is_stepped(values) -> bool:
    """Whether the run steps the semi-discrete system (app.problems.stepping.run_stepped_wave):
    PWR on the tensor path, or a baseline; else the space-time path."""
    return values["method"] != "pwr" or values["assembly"] == "tensor"


def probe_points(values, dimension: int) -> np.ndarray:
    """The --probe points (rows), each of the run's dimension; on the interval, rectangle
    and box refused outside them here (a mesh file's in :func:`probe_weights`)."""
    points = []
    for text in values["probe"] or ():
        parts = text.split(",")
        if len(parts) != dimension:
            raise InputError("probe", f"{text!r} must be {dimension} coordinate(s) "
                                      f"{','.join('XYZ'[:dimension])} (the run's dimension)")
        points.append([number_value("probe", part.strip()) for part in parts])
    if values.get("mesh") is None:
        sides = [values[key] for key in ("length", "height", "depth")[:dimension]]
        for point in points:
            if any(c < -1e-12 * s or c > s * (1 + 1e-12) for c, s in zip(point, sides)):
                box = " x ".join(f"[0, {s!r}]" for s in sides)
                raise InputError("probe", f"the point {','.join(repr(c) for c in point)} "
                                          f"is outside the domain {box}")
    return np.array(points, dtype=float).reshape(len(points), dimension)


def check_level_outputs(values, dimension: int) -> None:
    """--probe with --probe-csv (and the other way round), each point in the domain;
    --energy and --checkpoint on a stepped run (:func:`is_stepped`), --probe also on the
    space-time path without slabs. Sets ``values["probe_points"]``."""
    if bool(values["probe"]) != bool(values["probe_csv"]):
        if values["probe"]:
            raise InputError("probe", "needs --probe-csv FILE, the file its values go to")
        raise InputError("probe_csv", "needs --probe X[,Y[,Z]], the points it holds")
    in_slabs = values["slabs"] is not None or values["slab_length"] is not None
    if values["probe"] and not is_stepped(values) and in_slabs:
        raise InputError("probe", "not on the space-time path in slabs: drop --slabs or "
                                  "--slab-length, or use --assembly tensor")
    for key in ("energy", "checkpoint"):
        if values[key] and not is_stepped(values):
            raise InputError(key, "needs the semi-discrete system: --assembly tensor, or "
                                  "--method newmark or gauss (this run is on the space-time "
                                  f"path: {values.get('assembly_reason')})")
    values["probe_points"] = probe_points(values, dimension)


def probe_label(point) -> str:
    """The CSV column of a probe: ``u(x=0.5)``, ``u(x=0.5;y=1)``."""
    return "u(" + ";".join(f"{name}={value:g}" for name, value in zip("xyz", point)) + ")"


def probe_weights(V, points) -> np.ndarray:
    """phi_i(x0) of this rank's owned DOFs of the scalar space V at each point (rows of
    coordinates): shape (owned DOFs, points); collective. The cell of a point is taken on
    the lowest rank that holds one; a point in no cell is refused (one line)."""
    # deferred: loads DOLFINx, UFL
    from dolfinx import fem

    from app.common.compat import cell_dofs, colliding_cells

    mesh, comm = V.mesh, V.mesh.comm
    points = np.atleast_2d(np.asarray(points, dtype=float))
    X = np.zeros((len(points), 3))
    X[:, :points.shape[1]] = points
    cells = colliding_cells(mesh, X)
    holder = np.array([comm.rank if len(c) else comm.size for c in cells], dtype=np.int64)
    comm.Allreduce(MPI.IN_PLACE, holder, op=MPI.MIN)
    for point, rank in zip(points, holder):
        if rank == comm.size:
            raise InputError("probe", f"the point {','.join(f'{c:g}' for c in point)} is "
                                      "outside the domain")
    index_map, dofs, unit = V.dofmap.index_map, cell_dofs(V), fem.Function(V)
    mine = []
    for p in np.flatnonzero(holder == comm.rank):
        cell = cells[p][:1]
        local = dofs[cell[0]]
        for dof in local:  # the basis at x0: the Function of the unit vector of each DOF
            unit.x.array[:] = 0.0
            unit.x.array[dof] = 1.0
            weight = float(np.ravel(unit.eval(X[p:p + 1], cell))[0])
            mine.append((p, int(index_map.local_to_global(np.array([dof], np.int32))[0]),
                         weight))
    first, owned = index_map.local_range[0], index_map.size_local
    weights = np.zeros((owned, len(points)))
    for p, dof, weight in (entry for part in comm.allgather(mine) for entry in part):
        if first <= dof < first + owned:
            weights[dof - first, p] = weight
    return weights


class LevelMonitor:
    """Probe values and energies of the time levels a run passes, as they come.

    ``weights`` (owned DOFs x probes, or None: no probe) from :func:`probe_weights`;
    ``M``, ``K`` the assembled spatial matrices for the energy (None: no energy).
    """

    def __init__(self, comm, weights=None, M=None, K=None):
        self.comm, self.weights, self.M, self.K = comm, weights, M, K
        self.times, self.probes, self.kinetic, self.potential = [], [], [], []
        if M is not None:
            self._x, self._y = M.createVecRight(), M.createVecLeft()

    def _quadratic(self, A, columns: np.ndarray) -> list:
        """This rank's part of 1/2 c'Ac for each column c (owned values)."""
        found = []
        for column in columns.T:
            self._x.array[:] = column
            A.mult(self._x, self._y)
            found.append(0.5 * float(np.dot(self._y.array_r, column)))
        return found

    @property
    def wants_values(self) -> bool:
        """Whether probes or the energy need the levels' values (else only their times)."""
        return self.weights is not None or self.M is not None

    def record(self, times, U: np.ndarray = None, V: np.ndarray = None) -> None:
        """The levels at ``times``: owned u values ``U`` and v values ``V``, a column each
        (None where :attr:`wants_values` is false)."""
        self.times.extend(float(t) for t in times)
        if self.weights is not None:
            self.probes.append(self.weights.T @ U)
        if self.M is not None:
            self.kinetic.extend(self._quadratic(self.M, V))
            self.potential.extend(self._quadratic(self.K, U))

    def finish(self) -> dict:
        """Summed over the ranks (collective): ``probes`` (levels x probes) and ``energy``
        (levels x (kinetic, potential)) where asked for, and the level ``times``."""
        found = {"times": np.array(self.times)}
        if self.weights is not None:
            local = np.concatenate(self.probes, axis=1).T.copy()
            self.comm.Allreduce(MPI.IN_PLACE, local, op=MPI.SUM)
            found["probes"] = local
        if self.M is not None:
            local = np.column_stack([self.kinetic, self.potential])
            self.comm.Allreduce(MPI.IN_PLACE, local, op=MPI.SUM)
            found["energy"] = local
        return found


def spacetime_probes(uh, points, times) -> np.ndarray:
    """u at each probe point and time of the space-time path's solution ``uh`` (a
    Function on the (x, t) mesh, t its last coordinate): levels x probes on every rank;
    each (x0, t) evaluated on the lowest rank that holds it (collective)."""
    # deferred: loads DOLFINx, UFL
    from app.common.compat import colliding_cells

    comm, d = uh.function_space.mesh.comm, points.shape[1]
    X = np.zeros((len(times) * len(points), 3))
    X[:, :d] = np.repeat(points[None, :, :], len(times), axis=0).reshape(-1, d)
    X[:, d] = np.repeat(times, len(points))
    cells = colliding_cells(uh.function_space.mesh, X)
    holder = np.array([comm.rank if len(c) else comm.size for c in cells], dtype=np.int64)
    comm.Allreduce(MPI.IN_PLACE, holder, op=MPI.MIN)
    found = np.zeros(len(X))
    mine = np.flatnonzero(holder == comm.rank)
    if len(mine):
        first = np.array([cells[i][0] for i in mine], dtype=np.int32)
        found[mine] = np.ravel(uh.eval(X[mine], first))
    comm.Allreduce(MPI.IN_PLACE, found, op=MPI.SUM)
    return found.reshape(len(times), len(points))


def function_of(V, owned):
    """A DOLFINx Function on V from its owned values (ghosts updated)."""
    # deferred: loads DOLFINx, UFL
    from dolfinx import fem

    function = fem.Function(V)
    function.x.array[:len(owned)] = owned
    function.x.scatter_forward()
    return function


def monitor_of(values, system, comm):
    """The run's :class:`app.problems.monitor.LevelMonitor`: probes (--probe), the energy
    (--energy; M and K assembled without boundary conditions) and the level times."""
    points = values.get("probe_points")
    weights = probe_weights(system.V, points) if points is not None and len(points) else None
    energy = bool(values.get("energy"))
    return LevelMonitor(comm, weights, system.M if energy else None,
                        system.K if energy else None)


def record_step(stepper, monitor, t_nodes, n: int) -> None:
    """Hand the levels the last step made (u and v, owned values, a column each) to the
    monitor: a PWR element's k levels (``element_levels``), a baseline's step end."""
    own = getattr(stepper, "element_levels", None)
    times = refined_levels(t_nodes[n:n + 2], 1 if own is None else stepper.k)[1:]
    if not monitor.wants_values:  # the times alone: no level values made per step
        monitor.record(times)
        return
    U, V = own() if own is not None else (stepper.u.array_r[:, None],
                                          stepper.v.array_r[:, None])
    monitor.record(times, U, V)
