"""PWR time finite elements for ODE systems ``M u'' + C u' + K u = f(t)`` (paper examples 1-4)."""

from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI

from app.common.timing import Phases
from meshes.grading import refined_levels
from meshes.tags import INITIAL
from meshes.time_mesh import create_time_mesh


@dataclass
class Oscillator:
    """An n-DOF linear system with constant matrices and initial state (u0, v0).

    ``forces`` holds one :class:`app.inputs.expressions.Expression` in t per DOF, or None for zero.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    u0: np.ndarray
    v0: np.ndarray
    forces: list = field(default_factory=list)

    def __post_init__(self):
        self.M, self.C, self.K = (np.atleast_2d(np.asarray(X, dtype=float))
                                  for X in (self.M, self.C, self.K))
        self.u0, self.v0 = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (self.u0, self.v0))
        if not self.forces:
            self.forces = [None] * self.n
        self.forces = [None if f is None or f.is_zero() else f for f in self.forces]

    @property
    def n(self):
        return self.M.shape[0]

    @property
    def damped(self):
        return bool(np.any(self.C != 0.0))

    @property
    def forced(self):
        return any(f is not None for f in self.forces)

    def force_values(self, t) -> np.ndarray:
        """f(t) as an array of shape (len(t), n)."""
        t = np.atleast_1d(t)
        return np.stack([np.zeros_like(t) if f is None else f.evaluate(t=t)
                         for f in self.forces], axis=-1)


def solve_oscillator(problem: Oscillator, nodes, degree: int, eps: float,
                     penalty: str = "identity", comm=MPI.COMM_WORLD, solver: str = "mumps",
                     petsc_options: dict | None = None, timings: Phases | None = None,
                     stabilization: str = "none"):
    """Solve the whole time domain at once; returns a :class:`TimeSolution`.

    ``stabilization`` "projection" takes the K term projected in time (forms/ode.py).
    """
    # deferred: loads DOLFINx, UFL, PETSc
    from app.spacetime.system import solve_pwr

    timings = timings or Phases()
    V, forms, bcs, columns = pwr_setup(problem, nodes, degree, eps, penalty, comm, timings,
                                       stabilization)
    return TimeSolution(solve_pwr(V, forms, bcs, columns, timings, solver, petsc_options),
                        degree)


def pwr_setup(problem: Oscillator, nodes, degree: int, eps: float, penalty: str = "identity",
              comm=MPI.COMM_WORLD, timings: Phases | None = None, stabilization: str = "none"):
    """Time mesh, space, compiled PWR forms, the u0 condition and the DOF grid of an ODE.

    Returns (V, compiled forms, bcs, columns), what :func:`app.spacetime.system.solve_pwr` and
    :class:`app.spacetime.system.PWRSystem` take.
    """
    # deferred: loads DOLFINx, UFL, PETSc
    import ufl
    from dolfinx import fem
    from petsc4py import PETSc

    from app.spacetime.columns import TimeColumns
    from app.common.compat import lagrange_element
    from app.common.jit import function_space
    from app.spacetime.system import compile_pwr_forms
    from forms.ode import pwr_ode_forms

    timings = timings or Phases()
    n = problem.n
    with timings("mesh"):
        mesh, facet_tags = create_time_mesh(comm, nodes)
        # One DOF is a scalar space: DOLFINx 0.5 takes a 1-vector element for a mixed one.
        V = function_space(mesh, lagrange_element("interval", degree, shape=(n,) if n > 1 else ()))

    def value(array):
        """A matrix or vector of the problem as the space's shape wants it."""
        return array if n > 1 else array.ravel()[0]

    with timings("compile"):
        M = fem.Constant(mesh, value(problem.M))
        K = fem.Constant(mesh, value(problem.K))
        C = fem.Constant(mesh, value(problem.C)) if problem.damped else None
        W = M if penalty == "mass" else (ufl.Identity(n) if n > 1 else 1.0)
        v0 = fem.Constant(mesh, value(problem.v0)) if np.any(problem.v0 != 0.0) else None
        f = None
        if problem.forced:
            t = ufl.SpatialCoordinate(mesh)[0]
            components = [0.0 if g is None else g.to_ufl(t=t) for g in problem.forces]
            f = ufl.as_vector(components) if n > 1 else components[0]
        eps_c = fem.Constant(mesh, float(eps))
        projection = degree if stabilization == "projection" else None
        forms = compile_pwr_forms(pwr_ode_forms(V, facet_tags, M, K, W, eps_c, v0=v0, C=C, f=f,
                                                projection=projection))
    with timings("assemble"):
        initial_dofs = fem.locate_dofs_topological(V, 0, facet_tags.find(INITIAL))
        u0 = value(problem.u0) if n > 1 else PETSc.ScalarType(problem.u0[0])
        bcs = [fem.dirichletbc(u0, initial_dofs, V)]
    with timings("coupling"):
        columns = TimeColumns(V, refined_levels(nodes, degree))
    return V, forms, bcs, columns


class TimeSolution:
    """A discrete solution on a time mesh, sampled on every rank alike."""

    def __init__(self, uh, degree):
        # deferred: loads DOLFINx, UFL
        from app.common.compat import reference_element

        self.uh, self.degree = uh, degree
        self.element = reference_element("interval", degree)
        self.dofs = uh.function_space.dofmap.index_map.size_global \
            * uh.function_space.dofmap.index_map_bs

    def sample(self, reference_points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, u, u') at the given points of every element's reference interval [0, 1].

        Returns arrays sorted by t, of shapes (N,), (N, n), (N, n), gathered on all ranks.
        A vertex shared by two elements appears twice, once with each one-sided derivative.
        """
        # deferred: loads DOLFINx, UFL
        from app.common.compat import cell_dofs, geometry_nodes

        V = self.uh.function_space
        mesh = V.mesh
        cells = mesh.topology.index_map(mesh.topology.dim).size_local
        r = np.asarray(reference_points, dtype=float)
        table = self.element.tabulate(1, r[:, None])[:, :, :, 0]
        nodes = geometry_nodes(mesh)[:cells]
        t0, t1 = mesh.geometry.x[nodes[:, 0], 0], mesh.geometry.x[nodes[:, -1], 0]
        bs = V.dofmap.index_map_bs
        coefficients = self.uh.x.array.reshape(-1, bs)[cell_dofs(V)[:cells]]
        u = np.einsum("pd,cdk->cpk", table[0], coefficients)
        du = np.einsum("pd,cdk->cpk", table[1], coefficients) / (t1 - t0)[:, None, None]
        t = t0[:, None] * (1.0 - r) + t1[:, None] * r
        parts = mesh.comm.allgather((t.ravel(), u.reshape(-1, bs), du.reshape(-1, bs)))
        t, u, du = (np.concatenate([p[i] for p in parts]) for i in range(3))
        order = np.argsort(t, kind="stable")
        return t[order], u[order], du[order]

    def nodes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, u, u') at every time node; u' at a vertex is the mean of its one-sided values."""
        t, u, du = self.sample(np.linspace(0.0, 1.0, self.degree + 1))
        times, index = np.unique(t, return_inverse=True)
        count = np.bincount(index)[:, None]

        def mean(values):
            return np.stack([np.bincount(index, weights=values[:, k])
                             for k in range(values.shape[1])], axis=-1) / count
        return times, mean(u), mean(du)

    def vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, u) at the element vertices."""
        t, u, _ = self.sample(np.array([0.0, 1.0]))
        return t, u

    def end_state(self) -> tuple[np.ndarray, np.ndarray]:
        """u(t_f) and the left derivative u'(t_f) of the discrete solution."""
        t, u, du = self.sample(np.array([1.0]))
        return u[-1], du[-1]


def period_ratio(t, u, exact_period: float) -> float | None:
    """Twice the mean spacing of successive zero crossings of u(t), over the exact period.

    ``t`` is a fine sampling (sorted) and ``u`` the values of one component; None when fewer
    than two crossings are seen.
    """
    u = np.asarray(u, dtype=float)
    crossing = np.nonzero((u[:-1] < 0.0) & (u[1:] >= 0.0) | (u[:-1] > 0.0) & (u[1:] <= 0.0))[0]
    crossing = crossing[t[crossing + 1] > t[crossing]]
    if len(crossing) < 2:
        return None
    a, b = crossing, crossing + 1
    zeros = t[a] - u[a] * (t[b] - t[a]) / (u[b] - u[a])
    return float(2.0 * np.mean(np.diff(zeros)) / exact_period)
