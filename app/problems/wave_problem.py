"""The wave problem on a space-time mesh: its data, its forms and its error measures.

``u_tt + c u_t = a^2 lap(u) + f`` on Omega x [0, T]: the prismatic Q_k mesh and space, the
boundary and initial data, the PWR weak form (forms/wave.py, or a user's own) and the
space-time L2 error. The whole-domain solve (app/spacetime/whole_domain.py), the slabs
(app/spacetime/slabs.py) and the baselines (app/baselines/newmark.py) use the same problem
and the same error measures.
"""

from dataclasses import dataclass

import numpy as np

from app.common.timing import peak_rss_mb as mine
from app.problems.exact import wave_exact_solution
from app.problems.spatial_mesh import boundary_data, cell_count, file_mesh
from app.problems.user_forms import check_forms, global_time
from meshes.mesh_file import extrude_file_mesh
from meshes.spacetime import create_spacetime_mesh, spatial_levels, time_coordinate
from meshes.tags import INITIAL, SIDES


__all__ = ["L2Error", "Variant", "WaveProblem", "problem_forms", "spacetime_l2_error",
           "spacetime_problem", "spatial_arguments"]

SPACE_NAMES = ("x", "y", "z")  # the names of the spatial coordinates in expressions


def spatial_extent(values: dict) -> tuple[tuple, tuple]:
    """(size, cells) of each spatial direction of the run: x, y with a height, z with a
    depth."""
    if values.get("depth") is not None:
        return ((values["length"], values["height"], values["depth"]),
                (values["nx"], values["ny"], values["nz"]))
    if values.get("height") is not None:
        return (values["length"], values["height"]), (values["nx"], values["ny"])
    return (values["length"],), (values["nx"],)


def spatial_arguments(X, dimension: int) -> dict:
    """Interpolation points X (rows x, y, t, ...) as the keyword arguments of an expression
    in space: {"x": X[0]} in one space dimension."""
    return {name: X[i] for i, name in enumerate(SPACE_NAMES[:dimension])}


class WaveProblem:
    """Everything a weak form needs on the space-time mesh: space, tags, symbols, data.

    A custom form is a function of a WaveProblem returning the dict of UFL forms ``a``,
    ``a_final``, ``a_penalty``, ``L`` and ``L_penalty`` (see :meth:`default_forms` and
    examples/klein_gordon.py). ``x`` is the first spatial coordinate, ``space`` all of them,
    ``t`` the time.

    A subclass solves another problem on the same machinery (examples/elastodynamics.py):
    its space (:meth:`value_shape`), its boundary conditions and initial data (keeping
    ``bc_data["initial"]``, which the slabs set), its exact solution and its checks.
    """

    @classmethod
    def value_shape(cls, dimension: int) -> tuple:
        """The value shape of the unknown: () for the scalar wave, (n,) for an n-vector."""
        return ()

    @classmethod
    def check(cls, values: dict) -> None:
        """Refuse what this problem cannot do (InputError), before any work is done."""

    @classmethod
    def exact_solution(cls, values: dict):
        """The exact solution as a numpy function of (x, t, y=None), or None; a vector
        problem's returns one column per component."""
        return wave_exact_solution(values)

    def __init__(self, values, mesh, facet_tags, V, side_tags=None):
        # deferred: loads DOLFINx, UFL, MPI
        import ufl
        from dolfinx import fem

        self.values, self.mesh, self.facet_tags, self.V = values, mesh, facet_tags, V
        # the facet tag of each named side (the rectangle's, or a mesh file's) and its data
        self.side_tags = SIDES if side_tags is None else side_tags
        self.side_data = boundary_data(values)
        self.dimension = time_coordinate(mesh)
        coordinates = ufl.SpatialCoordinate(mesh)
        # the mesh may stand for a later slab of the same shape: t = mesh time + tau
        self.tau = fem.Constant(mesh, 0.0)
        self.space = [coordinates[i] for i in range(self.dimension)]
        self.x = self.space[0]
        self.t = coordinates[self.dimension] + self.tau
        self.alpha = fem.Constant(mesh, float(values["alpha"]))
        self.eps = fem.Constant(mesh, float(values["eps"]))
        self.damping = fem.Constant(mesh, float(values["damping"])) \
            if values["damping"] else None
        symbols = dict(zip(SPACE_NAMES, self.space))
        self.v0 = None if values["v0"].is_zero() else values["v0"].to_ufl(**symbols)
        self.f = None if values["force"].is_zero() else \
            values["force"].to_ufl(**symbols, t=self.t)
        self.bc_data = {}

    def default_forms(self) -> dict:
        """The built-in penalized wave form of forms/wave.py (stabilized as the options say)."""
        # deferred: loads UFL
        from forms.wave import wave_forms

        projection = self.values["degree"] \
            if self.values.get("stabilization") == "projection" else None
        return wave_forms(self.V, self.facet_tags, self.alpha, self.eps, v0=self.v0, f=self.f,
                          damping=self.damping, projection=projection)

    def boundary_conditions(self) -> list:
        """u0 on t = 0 and the Dirichlet sides, as DOLFINx DirichletBCs.

        Their value Functions stay in ``bc_data`` ("initial" and the side names), so that a
        slab can set new initial values (:meth:`set_initial`) and move the side data in time
        (:meth:`update_ends`) without new boundary conditions.
        """
        # deferred: loads DOLFINx, UFL, MPI
        from dolfinx import fem

        fdim = self.mesh.topology.dim - 1
        sides = [(side, tag) for side, tag in self.side_tags.items()
                 if self.side_data.get(side, "free") != "free"]
        bcs = []
        for key, tag in [("initial", INITIAL), *sides]:
            g = fem.Function(self.V)
            self.bc_data[key] = g
            bcs.append(fem.dirichletbc(g, fem.locate_dofs_topological(
                self.V, fdim, self.facet_tags.find(tag))))
        self.set_initial_data()
        self.update_ends()
        return bcs

    def exact_ufl(self):
        """The exact solution as UFL in the mesh's coordinates (at t + tau), or None when it
        is known as a numpy function only (reflections)."""
        if self.values["exact"] == "reflections":
            return None
        symbols = dict(zip(SPACE_NAMES, self.space))
        return self.values["exact"].to_ufl(**symbols, t=self.t)

    def initial_velocity_at(self, points: dict) -> np.ndarray:
        """v0 at spatial points (keyword arrays x, y): what the penalty should give."""
        return self.values["v0"].evaluate(**points)

    def set_initial_data(self) -> None:
        """The initial displacement u0 of the options on t = 0."""
        u0, d = self.values["u0"], self.dimension
        self.bc_data["initial"].interpolate(lambda X: u0.evaluate(**spatial_arguments(X, d)))

    def update_ends(self) -> None:
        """Interpolate the Dirichlet side data at the current time offset tau."""
        tau, time = float(self.tau.value), self.dimension
        for key, g in self.bc_data.items():
            if key != "initial":
                data = self.side_data[key]
                g.interpolate(lambda X, data=data: data.evaluate(
                    **spatial_arguments(X, time), t=X[time] + tau) + 0.0 * X[0])

    def set_initial(self, columns, profile: np.ndarray) -> None:
        """Initial displacement from a profile over the spatial positions (a slab hand-off)."""
        local, positions, components = columns.at_level(0)
        g = self.bc_data["initial"]
        g.x.array[local] = profile[positions, components]
        g.x.scatter_forward()


@dataclass(frozen=True)
class Variant:
    """What a script changes of the wave run: ``forms``, a function of the problem giving
    its UFL forms (None: :meth:`WaveProblem.default_forms`), and ``problem``, the
    :class:`WaveProblem` subclass that gives the space, boundary conditions and data."""

    forms: object = None
    problem: type = WaveProblem


def spacetime_problem(values: dict, comm, t_nodes, variant: Variant,
                      discontinuous: bool = False, x_nodes=None) -> tuple:
    """(problem, node lines) on the space-time mesh of ``t_nodes``: Q_k of the run's
    degree, or its broken space with ``discontinuous`` (for element matrices); on the
    graded vertices ``x_nodes`` in x where they are given (1D)."""
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    degree = values["degree"]
    if values.get("mesh") is not None:  # a mesh file: positions from the DOFs
        mesh, facet_tags, side_tags, node_lines = file_spacetime_mesh(values, comm, t_nodes)
    else:
        extent, cells = spatial_extent(values)
        if x_nodes is not None:
            cells = (len(x_nodes) - 1, *cells[1:])
        mesh, facet_tags = create_spacetime_mesh(comm, extent, cells, t_nodes, x_nodes)
        side_tags, node_lines = None, spatial_levels(extent, cells, degree, x_nodes)
    dimension = mesh.topology.dim - 1
    cell = "quadrilateral" if dimension == 1 else "hexahedron"
    V = function_space(mesh, lagrange_element(cell, degree,
                                              variant.problem.value_shape(dimension),
                                              discontinuous))
    return variant.problem(values, mesh, facet_tags, V, side_tags), node_lines


def problem_forms(problem: WaveProblem, variant: Variant) -> dict:
    """The UFL forms of a problem: a script's own (checked) or the problem's default, with
    the mesh's time coordinate made the run's time."""
    if variant.forms is None:
        forms = type(problem).default_forms(problem)
        if type(problem) is not WaveProblem:  # a script's problem: its forms are its own
            check_forms(forms)
    else:
        forms = check_forms(variant.forms(problem))
    return global_time(problem, forms)


def file_spacetime_mesh(values: dict, comm, t_nodes) -> tuple:
    """(mesh, facet tags, side tags, None): the mesh file extruded along t, its boundary
    parts with data tagged (no node lines: the positions come from the DOFs)."""
    names = [name for name, bc in boundary_data(values).items() if bc != "free"]
    return (*extrude_file_mesh(comm, file_mesh(values), t_nodes, names), None)


class L2Error:
    """L2 norm of u_h - u over the mesh of V, its form compiled once.

    ``reference`` is the exact solution as a UFL expression of the mesh's coordinates, or
    None: then each call interpolates the exact solution two degrees higher, from a function
    of the interpolation points (a numpy exact solution, at the time the caller knows): the
    Lagrange nodes' values, set directly (no callback from C++ per call: thousands of time
    levels, and a Ctrl-C raised inside such a callback is lost).
    """

    def __init__(self, V, degree, reference=None):
        # deferred: loads DOLFINx, UFL, MPI
        import ufl
        from dolfinx import fem

        from app.common.compat import lagrange_element
        from app.common.jit import compile_forms, function_space

        self.V = V
        self.owned = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
        self.u = fem.Function(V)
        self.interpolated = None
        if reference is None:
            cell = V.mesh.topology.cell_type.name
            high = function_space(V.mesh, lagrange_element(cell, degree + 2))
            reference = self.interpolated = fem.Function(high)
            self.nodes = np.ascontiguousarray(high.tabulate_dof_coordinates().T)
        error = self.u - reference
        integrand = ufl.inner(error, error) if error.ufl_shape else error**2
        self.form = compile_forms({"l2": integrand * ufl.dx(
            metadata={"quadrature_degree": 2 * degree + 4})})["l2"]

    def __call__(self, owned_values, exact_at=None):
        """||u_h - u|| for u_h given by its owned DOF values; when there is no UFL reference
        ``exact_at`` is the exact values at :attr:`nodes` (rows x, y, z), or the function of
        the nodes that gives them (collective)."""
        # deferred: loads DOLFINx, UFL, MPI
        from dolfinx import fem
        from mpi4py import MPI

        self.u.x.array[:self.owned] = owned_values
        self.u.x.scatter_forward()
        if self.interpolated is not None:
            self.interpolated.x.array[:] = exact_at(self.nodes) if callable(exact_at) \
                else exact_at
        local = fem.assemble_scalar(self.form)
        return float(np.sqrt(self.V.mesh.comm.allreduce(local, op=MPI.SUM)))


def spacetime_l2_error(problem: WaveProblem, exact):
    """The space-time L2 error of u_h on a problem's mesh, as a function of u_h.

    An exact expression enters as UFL; a numpy exact solution (reflections) is interpolated,
    at t + tau on a slab mesh that stands for a later slab.
    """
    values, V, time = problem.values, problem.V, problem.dimension
    reference = problem.exact_ufl()
    if reference is not None:
        measure = L2Error(V, values["degree"], reference)
        return lambda uh: measure(uh.x.array[:measure.owned])
    measure = L2Error(V, values["degree"])
    return lambda uh: measure(uh.x.array[:measure.owned], lambda X: exact(
        X[0], X[time] + float(problem.tau.value)))


def spatial_positions(columns):
    """The spatial positions of a DOF grid: x (shape (n,)) in one space dimension, the
    (x, y) points (shape (n, 2), x fastest) in two."""
    points = columns.points
    return points[:, 0] if points.shape[1] == 1 else points


def spatial_cells(values: dict) -> str:
    """"20" or "20 x 10": the spatial elements of a run, for its progress lines."""
    if values.get("mesh") is not None:
        return f"the {cell_count(values)} cells of {values['mesh']}"
    return " x ".join(str(n) for n in spatial_extent(values)[1])


def peak_rss_mb(comm) -> list[float]:
    """Peak resident memory of each rank, in MB."""
    return [round(mb, 1) for mb in comm.allgather(mine())]
