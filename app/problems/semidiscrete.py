"""The semi-discrete system ``M u'' + C u' + K u = f(t)`` that the steppers and the tensor
engine advance.

Constant PETSc matrices: for an ODE system the problem's own matrices (:func:`ode_system`),
for the wave equation the semi-discretization in space (:func:`semidiscrete_wave`, P_k on
an interval or simplices, Q_k on a rectangle, box or quadrilaterals) with its Dirichlet
sides. The loops that step it are app/problems/stepping.py.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from app.algebra.separable import product_of
from app.problems.spatial_mesh import (
    BOX_SIDES,
    boundary_data,
    built_in_mesh,
    dolfinx_mesh,
    file_mesh,
    named_facets,
)
from app.problems.wave_problem import SPACE_NAMES, spatial_arguments, spatial_extent
from meshes.spacetime import nearest_level, spatial_levels

__all__ = ["SemiDiscrete", "assemble_forms", "ode_system", "semidiscrete_wave",
           "spatial_domain"]


@dataclass
class SemiDiscrete:
    """An assembled ``M u'' + C u' + K u = f(t)`` with its initial state and Dirichlet DOFs.

    ``fixed`` are the global indices of this rank's Dirichlet DOFs, ``fixed_values(t)``
    their displacements at t; ``force_at(t)`` is f(t) as a PETSc Vec (one Vec, overwritten
    by each call), or None when ``forced`` is false. ``V`` and ``coordinates`` (of the owned
    DOFs) exist for the wave; ``restart`` for a run continued from a checkpoint.
    """

    M: PETSc.Mat
    K: PETSc.Mat
    C: PETSc.Mat | None
    u0: np.ndarray
    v0: np.ndarray
    force_at: Callable
    fixed: np.ndarray
    fixed_values: Callable
    forced: bool = False
    V: object = None
    coordinates: np.ndarray | None = None
    restart: dict | None = None  # a --restart's reaction ``r``
    product: object = None  # app.algebra.separable.Product where the grid is one (serial)
    product_checked: bool = False  # with_product looked (a run asks once per system)


def with_product(system: SemiDiscrete, values, comm) -> SemiDiscrete:
    """The system with its product structure (:func:`app.algebra.separable.product_of`,
    checked against its M and K) where its shifted systems may be solved by fast
    diagonalization: one rank, the rectangle or the box, the run's own solver (no
    ``--solver`` or ``--petsc-option`` asked for). Elsewhere, or not a product, unchanged.
    A system is looked at once: the graded meshes of --adapt ask for their mass solves and
    again for their stepper."""
    if comm.size == 1 and values["solver"] is None and not values.get("petsc_option") and \
            values.get("mesh") is None and values.get("height") is not None and \
            system.coordinates is not None and not system.product_checked:
        system.product = product_of(system.M, system.K, system.coordinates,
                                    np.asarray(system.fixed) - system.M.getOwnershipRange()[0],
                                    values["degree"])
    system.product_checked = True
    return system


def ode_system(problem) -> SemiDiscrete:
    """An :class:`app.spacetime.ode.Oscillator` as PETSc matrices on this rank alone (it is
    small)."""
    def matrix(dense):
        A = PETSc.Mat().createDense(dense.shape, array=np.array(dense, dtype=float),
                                    comm=MPI.COMM_SELF)
        A.assemble()
        return A

    M, K = matrix(problem.M), matrix(problem.K)
    force = M.createVecLeft() if problem.forced else None

    def force_at(t):
        if force is not None:
            force.array[:] = problem.force_values(t)[0]
        return force

    return SemiDiscrete(M, K, matrix(problem.C) if problem.damped else None, problem.u0,
                        problem.v0, force_at, np.zeros(0, dtype=PETSc.IntType),
                        lambda t: np.zeros(0), problem.forced)


def spatial_space(values) -> str:
    """"P2" on the interval and on simplices, "Q2" on the rectangle, the box, quadrilaterals
    and hexahedra."""
    if values.get("mesh") is not None:
        return file_mesh(values).space(values["degree"])
    return f"{'P' if values.get('height') is None else 'Q'}{values['degree']}"


def semidiscrete_wave(values, comm, t0: float, timings, load_degree=None,
                      mesh=None) -> SemiDiscrete:
    """The semi-discretization in space of a wave run, assembled, its data at t0: P_k on the
    interval [0, L], Q_k on the rectangle [0, L] x [0, H] (``--height``) or the box
    [0, L] x [0, H] x [0, D] (``--depth``), P_k or Q_k on the cells of a mesh file.

    ``coordinates`` are the owned DOFs' positions, x (shape (n,)) or points (shape (n, d)),
    on the interval, rectangle and box moved onto the exact node lines so that outputs sort
    and match them as the PWR run's (a mesh's coordinates carry round-off).
    ``load_degree`` is the load's quadrature degree (None: its integrand's estimate);
    ``mesh`` a graded interval or rectangle (app/adapt/adapt_mesh.py, app/adapt/adapt_triangles.py)
    in place of the uniform one: its nodes lie on the uniform one's Q_k node lines.
    """
    # deferred: loads DOLFINx, UFL
    from dolfinx import fem

    from app.common.compat import lagrange_element
    from app.common.jit import compile_forms, function_space

    k, data = values["degree"], boundary_data(values)
    with timings("mesh"):
        if mesh is None:
            mesh, grid = spatial_domain(comm, values)
        else:
            grid = spatial_extent(values)
        dimension = mesh.topology.dim
        V = function_space(mesh, lagrange_element(mesh.topology.cell_type.name, k))
        time = fem.Constant(mesh, float(t0))
        owned = V.dofmap.index_map.size_local
        first = V.dofmap.index_map.local_range[0]
        points = V.tabulate_dof_coordinates()[:owned, :dimension].T  # rows x (, y (, z))
        fixed_local, side_of, sides = _fixed_sides(V, _side_dofs(V, values, data, grid))
    with timings("compile"):
        forms = compile_forms(_semidiscrete_forms(values, V, time, dimension, load_degree))
    with timings("assemble"):
        matrices, force_at = assemble_forms(forms, V, time)
        on_side = [side_of == i for i in range(len(sides))]
        at_fixed = [spatial_arguments(points[:, fixed_local[mask]], dimension)
                    for mask in on_side]

        def fixed_values(t):
            g = np.empty(len(fixed_local))
            for key, mask, at in zip(sides, on_side, at_fixed):
                g[mask] = data[key].evaluate(**at, t=t)
            return g

        at_dofs = spatial_arguments(points, dimension)
        u0, v0 = (values[key].evaluate(**at_dofs) for key in ("u0", "v0"))
    return SemiDiscrete(matrices["m"], matrices["k"], matrices.get("c"), u0, v0, force_at,
                        (first + fixed_local).astype(PETSc.IntType), fixed_values,
                        "f" in forms, V, _coordinates(points, grid, k))


def _coordinates(points, grid, degree):
    """The owned DOFs' positions: on the node lines of a grid (extent, cells), as they are
    on a mesh file (grid None: (n, d))."""
    if grid is None:
        return points.T.copy()
    return _on_node_lines(points, *grid, degree)


def spatial_domain(comm, values):
    """(mesh, (extent, cells) of the interval, rectangle or box; None for a mesh file)."""
    if values.get("mesh") is not None:
        return dolfinx_mesh(comm, file_mesh(values)), None
    extent, cells = spatial_extent(values)
    return built_in_mesh(comm, extent, cells), (extent, cells)


def assemble_forms(forms, V, time) -> tuple[dict, Callable]:
    """The PETSc matrices of the compiled bilinear forms ``m``, ``k`` and ``c`` (those
    present, no boundary conditions) and f(t) of the linear form ``f`` (None without it;
    ``time`` the Constant it is assembled at)."""
    # deferred: loads DOLFINx, UFL
    import dolfinx.fem.petsc

    matrices = {}
    for key in ("m", "k", "c"):
        if forms.get(key) is not None:
            matrices[key] = dolfinx.fem.petsc.assemble_matrix(forms[key])
            matrices[key].assemble()
    return matrices, _load(V, forms.get("f"), time)


def _load(V, form, time) -> Callable:
    """f(t) as one PETSc Vec, overwritten by each call (None without a load form)."""
    # deferred: loads DOLFINx, UFL
    import dolfinx.fem.petsc

    from app.common.compat import create_petsc_vector

    force = create_petsc_vector(V) if form is not None else None

    def force_at(t):
        if force is None:
            return None
        time.value = t
        with force.localForm() as local:
            local.set(0.0)
        dolfinx.fem.petsc.assemble_vector(force, form)
        force.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        return force
    return force_at


def _on_node_lines(points, extent, cells, degree):
    """DOF positions (rows x (, y (, z))) moved to the nearest exact node of each
    direction: x (shape (n,)) in one space dimension, points (shape (n, d)) in more."""
    lines = spatial_levels(extent, cells, degree)
    exact = np.column_stack([line[nearest_level(row, line, "spatial")]
                             for row, line in zip(points, lines)])
    return exact[:, 0] if exact.shape[1] == 1 else exact


def _side_dofs(V, values, data, grid) -> dict:
    """name -> this rank's DOFs (local indices) of each side or named part with data: the
    sides of the interval, rectangle and box (left, right, bottom, top, front, back) by
    their coordinate, a mesh file's parts by their facets."""
    # deferred: loads DOLFINx, UFL
    import dolfinx.fem

    names = [name for name, bc in data.items() if bc != "free"]
    if grid is None:
        facets = named_facets(V.mesh, file_mesh(values), names)
        fdim = V.mesh.topology.dim - 1
        return {name: dolfinx.fem.locate_dofs_topological(V, fdim, facets[name])
                for name in names}
    extent = grid[0]
    places = {side: (i // 2, extent[i // 2] if i % 2 else 0.0)
              for i, side in enumerate(BOX_SIDES[:2 * len(extent)])}
    return {key: dolfinx.fem.locate_dofs_geometrical(
        V, lambda X, axis=places[key][0], at=places[key][1]: np.isclose(X[axis], at))
        for key in places if key in names}


def _fixed_sides(V, found: dict):
    """This rank's owned DOFs on the Dirichlet sides ``found`` (name -> local DOFs):
    (sorted local indices, the index into ``sides`` of the side whose data each takes,
    ``sides``, the names). A corner of two fixed sides takes the later side's data (left,
    right, bottom, top, front, back; a file's parts in --boundary's order), as the PWR
    run's boundary conditions, applied in that order, do."""
    owned = V.dofmap.index_map.size_local
    sides = list(found)
    found = [dofs[dofs < owned] for dofs in found.values()]
    fixed = np.unique(np.concatenate(found + [np.zeros(0, np.int32)])).astype(np.int32)
    side_of = np.full(len(fixed), -1)
    for i, dofs in enumerate(found):
        side_of[np.searchsorted(fixed, dofs)] = i
    return fixed, side_of, sides


def _semidiscrete_forms(values, V, time, dimension, load_degree=None):
    """Mass, stiffness, damping and load forms of the P_k or Q_k space (the last two only
    when asked); ``time`` is the Constant the load is evaluated at.

    The load's quadrature degree is its integrand's own estimate. FFCx adds the degree of
    the Jacobian on quadrilaterals, which is constant on a rectangle: with it, the load of
    a source independent of y would not be the interval's (measured 1e-5 apart at T).
    """
    # deferred: loads DOLFINx, UFL
    import ufl
    from dolfinx import fem
    from ufl.algorithms import estimate_total_polynomial_degree

    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    alpha, damping = (fem.Constant(V.mesh, float(values[key])) for key in ("alpha", "damping"))
    forms = {"m": u * v * ufl.dx, "k": alpha**2 * ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx}
    if values["damping"]:  # Constants, not literals: a literal is part of the signature
        forms["c"] = damping * u * v * ufl.dx
    if not values["force"].is_zero():
        coordinates = ufl.SpatialCoordinate(V.mesh)
        symbols = {name: coordinates[i] for i, name in enumerate(SPACE_NAMES[:dimension])}
        load = values["force"].to_ufl(**symbols, t=time) * v
        degree = estimate_total_polynomial_degree(load) if load_degree is None else load_degree
        forms["f"] = load * ufl.dx(metadata={"quadrature_degree": degree})
    return forms
