"""The check of a resolved wave run, whole, before any mesh is made: dimension, sides,
exact solution, outputs, solver, and the stability guard of the time axis.

Each refusal is an :class:`app.common.errors.InputError` naming its option (a one-line message
and exit code 2 on the command line).
"""

from types import SimpleNamespace

import numpy as np

from app.checks.form_frequency import check_w_max, element_frequency
from app.checks.guards import side_points, spatial_samples
from app.checks.stability import check_newmark, check_stability, wave_frequency_bound
from app.cli.wave_options import (
    OPTIONS,
    STEPPERS,
    element_sizes,
    first_element,
    output_files,
    slab_mode,
)
from app.common.errors import InputError
from app.io.output_checks import check_run_files
from app.problems.spatial_mesh import (
    boundary_data,
    cell_count,
    check_mesh_options,
    file_mesh,
    frequency_bound,
)
from app.problems.wave_problem import WaveProblem, problem_forms, spacetime_problem
from meshes.grading import windows_of

# --time-ranks without --window: windows of this many elements a group in time, the fewest
# that cost no more an element than larger windows (docs/time-parallel.md, "Window size")
ELEMENTS_PER_TIME_RANK = 4
# the smallest --solver-rtol: the computed residual of any answer carries round-off of
# about 1e-16 of the right-hand side (measured: 1e-15 reached on a 2D Q2 run with amg,
# 1e-16 failing at 1.05e-16), so a tolerance below this ends in a failed solve
RTOL_FLOOR = 1e-15


def check(values, axis, comm_size=1, w_max=None):
    """Check a resolved scene whole before any mesh is made; returns the stability figures
    (stabilization, dt_first, w_max, stability_ratio; empty for the baseline).

    ``w_max`` (a function of the values) replaces the spatial frequency bound of the
    built-in form for custom forms that change it; it keeps its limit under
    ``--stabilization projection``, which lifts the built-in form's (stability_ratio None).
    """
    if values["mesh"] is None:
        element_sizes(values)  # refuses cells too small for 1/h^2 on every path
    check_sides(values, axis)
    if values["exact"] == "reflections":
        plain = values["v0"].is_zero() and values["force"].is_zero() and \
            values["damping"] == 0.0
        ends = {values["left"] if values["left"] == "free" else values["left"].text,
                values["right"] if values["right"] == "free" else values["right"].text}
        if not plain or len(ends) != 1 or ends - {"free", "0"}:
            raise InputError("exact", "'reflections' needs v0 = 0, no force, no damping and "
                                      "both ends free or both fixed at 0")
    check_output_names(values)
    if comm_size > 1 and values["solver"] == "petsc":
        raise InputError("solver", "petsc runs on one process only; under mpirun use mumps "
                                   "or superlu_dist")
    if values["solver"] == "amg" and values["method"] == "pwr" and \
            values.get("assembly") != "tensor":
        raise InputError("solver", "amg is for --assembly tensor, --method newmark and "
                                   "--method gauss")
    if values["solver_rtol"] < RTOL_FLOOR:
        raise InputError("solver_rtol", f"{values['solver_rtol']:g} is below {RTOL_FLOOR:g}, "
                                        "the residual's own round-off in double precision: "
                                        "no solver reaches it")

    stepping = values["method"] in STEPPERS or values.get("assembly") == "tensor"
    cells = cell_count(values) * (1 if stepping else axis.elements)
    if comm_size > cells:
        raise InputError("mesh" if values["mesh"] else "nx", f"{comm_size} ranks for {cells} "
                                                             "cells: some ranks would have no cell")
    check_run_files(values, OPTIONS, output_files(values))
    if values["method"] != "pwr" and values["stabilization"] != "none":
        raise InputError("stabilization", f"is for the PWR method, not --method "
                                          f"{values['method']}")
    if values["method"] == "newmark":
        bound = spatial_frequency(values, w_max)[0]
        fixed = any(bc != "free" for bc in boundary_data(values).values())
        check_newmark(values["newmark_beta"], values["newmark_gamma"], bound,
                      float(np.diff(axis.nodes).max()), fixed, values["allow_unstable"],
                      step_key="elements")
    if values["method"] in STEPPERS:  # Gauss-Legendre: stable for any step; Newmark: above
        return {}
    return stability_figures(values, axis, w_max)


def guard_frequency(w_max, variant, values, t_nodes, comm, custom_forms: bool):
    """The ``w_max`` the guard takes: a script's own (refused unless a function), for a
    script's forms or problem without one on plain PWR the bound of its own form ``a``
    (:class:`FormFrequency`; not --alpha's), else None (the built-in form's bound)."""
    check_w_max(w_max)
    if w_max is None and (custom_forms or variant.problem is not WaveProblem) and \
            values["method"] == "pwr" and values["stabilization"] == "none":
        return FormFrequency(variant, t_nodes, comm)
    return w_max


class FormFrequency:
    """w_max of a script's forms as ``w_max(values)``, for the guard when the script gives
    none: the element bound of its form ``a`` (:func:`app.checks.form_frequency.element_frequency`)
    on the broken space of one time element, the run's largest, computed on the first call
    (collective)."""

    where = "the element bound of the script's form a"

    def __init__(self, variant, t_nodes, comm):
        self.variant, self.t_nodes, self.comm, self.value = variant, t_nodes, comm, None

    def __call__(self, values) -> float:
        if self.value is None:
            start, h = float(self.t_nodes[0]), float(np.diff(self.t_nodes).max())
            problem = spacetime_problem(values, self.comm, np.array([start, start + h]),
                                        self.variant, discontinuous=True)[0]
            self.value = element_frequency(problem, problem_forms(problem, self.variant)["a"])
        return self.value


def check_dimension(values):
    """--height and --ny, --depth and --nz together, --mesh and --boundary
    (app/problems/spatial_mesh.py); the sides, methods and outputs of each dimension."""
    check_mesh_options(values)
    if values["depth"] is None:
        if values["nz"] is not None:
            raise InputError("nz", "is for three space dimensions: give --depth too")
        for key in ("front", "back"):
            if values[key] != "free":
                raise InputError(key, "is a side of the box: three space dimensions need "
                                      "--depth and --nz")
    if values["mesh"] is not None:
        cell = file_mesh(values).cell
        if cell != "quadrilateral" and values["method"] == "pwr" and \
                values["assembly"] == "spacetime":
            raise InputError("mesh", f"{values['mesh']!r} has {cell} cells: the space-time "
                                     "path extrudes quadrilaterals only; use --assembly "
                                     "tensor, --method newmark or --method gauss")
        if values["vtx"] is not None:
            raise InputError("vtx", "not yet on a mesh file (--mesh): use --xdmf, "
                                    "--final-csv and --json")
        if values["plot"] is not None and cell not in ("triangle", "quadrilateral"):
            raise InputError("plot", f"draws a plane mesh: {values['mesh']!r} has {cell} "
                                     "cells (use --xdmf and ParaView)")
    elif values["height"] is None:
        if values["depth"] is not None:
            raise InputError("depth", "three space dimensions need --height and --ny too")
        if values["ny"] is not None:
            raise InputError("ny", "is for two space dimensions: give --height too")
        for key in ("bottom", "top"):
            if values[key] != "free":
                raise InputError(key, "is a side of the rectangle: two space dimensions need "
                                      "--height and --ny")
        return
    elif values["ny"] is None:
        raise InputError("height", "two space dimensions need --ny (it has no default)")
    elif values["depth"] is not None and values["nz"] is None:
        raise InputError("depth", "three space dimensions need --nz (it has no default)")
    if values["exact"] == "reflections":
        raise InputError("exact", "'reflections' is d'Alembert's solution in one space "
                                  "dimension: give the exact solution as an expression")
    if values["depth"] is not None and values["method"] == "pwr" and \
            values["assembly"] == "spacetime":
        raise InputError("depth", "the box has no space-time mesh (DOLFINx has no 4D cells): "
                                  "use --assembly auto or tensor, --method newmark or "
                                  "--method gauss")


COMPATIBILITY = 1e-4  # u0 and a side's data at t0 may differ by this much of their scale


def check_sides(values, axis):
    """Dirichlet sides whose data at t = t0 meet u0 at the nodes of the side, to
    COMPATIBILITY of the data's scale (the largest |u0| at the nodes and |data| on the
    sides at t0): a smaller mismatch is taken (the side's data hold at its nodes)."""
    if values.get("restart") or values.get("u0_file"):
        return  # u0 from a file: its nodes are the DOFs', whose fixed values the data set
    u0, t0, data = values["u0"], axis.nodes[0], boundary_data(values)
    found, scale = [], data_scale(values)
    for key, points in side_points(values).items():
        bc = data.get(key, "free")
        if bc == "free":
            continue
        if len(points) > 1 and values.get("mesh") is None:  # a side's grid of nodes
            points = dict(zip(points, np.meshgrid(*points.values(), indexing="ij")))
        start, initial = bc.evaluate(t=t0, **points), u0.evaluate(**points)
        scale = max(scale, float(np.abs(start).max(initial=0.0)))
        found.append((key, bc, points, start, initial))
    for key, bc, points, start, initial in found:
        worst = int(np.argmax(np.abs(start - initial)))
        gap = float(np.abs(start - initial).ravel()[worst])
        if gap <= COMPATIBILITY * scale:
            continue
        why = f": they differ by {gap:.3g}, more than {COMPATIBILITY:g} x {scale:.3g} " \
              "(the data's scale: the largest |u0| at the nodes, |data| on the sides at t0)"
        if len(points) == 1:
            raise InputError(key, f"{bc.text!r} at t = 0 is {float(bc.evaluate(t=0.0)):g} "
                                  f"but u0 at x = {float(points['x']):g} is "
                                  f"{float(initial):g}{why}")
        at = [float(np.broadcast_to(points[n], start.shape).ravel()[worst]) for n in points]
        named = key in (values["boundary"] or {})  # --boundary NAME=...: say the name
        raise InputError("boundary" if named else key,
                         f"{key + ': ' if named else ''}{bc.text!r} at t = {t0:g} is "
                         f"{start.ravel()[worst]:g} but u0 at ({', '.join(points)}) = "
                         f"({', '.join(f'{a:g}' for a in at)}) is "
                         f"{initial.ravel()[worst]:g}{why}")


def data_scale(values) -> float:
    """The largest |u0| at the spatial nodes: a mesh file's nodes, or the grid of node lines
    of the interval, rectangle or box (one plane of it at a time)."""
    u0, nodes = values["u0"], spatial_samples(values)[0]
    if "cloud" in nodes:
        return float(np.abs(u0.evaluate(**nodes["cloud"])).max(initial=0.0))
    names, lines = list(nodes), list(nodes.values())
    if len(lines) == 1:
        return float(np.abs(u0.evaluate(x=lines[0])).max(initial=0.0))
    inner = np.meshgrid(*lines[:-1], indexing="ij")
    return max(float(np.abs(u0.evaluate(**dict(zip(names, [*inner, v])))).max())
               for v in lines[-1])


def spatial_frequency(values, w_max=None) -> tuple[float, str]:
    """(w_max, where it comes from) of the run's spatial operator: ``w_max(values)`` of a
    custom form, the largest element eigenvalue of a mesh file's cells, or c_k a
    sqrt(sum h^-2) on the interval, the rectangle and the box (exact for their tensor-product
    elements)."""
    degree = values["degree"]
    if values["mesh"] is not None:
        spatial = file_mesh(values)
        bound = frequency_bound(spatial, degree, values["alpha"]) if w_max is None \
            else w_max(values)
        return bound, f"{_own(w_max)}{spatial.space(degree)} on the {len(spatial.cells)} " \
            f"cells of {values['mesh']}"
    sizes = element_sizes(values)
    names = "xyz"[:len(sizes)]
    where = ", ".join(f"h_{n} = {h:g}" for n, h in zip(names, sizes))
    if values.get("adapt") and values.get("adapt_cells") == "triangle" and w_max is None:
        return fine_triangles_frequency(degree, values["alpha"], *sizes), \
            f"P{degree} on the fine grid's triangles with {where}"
    bound = wave_frequency_bound(degree, values["alpha"], *sizes) if w_max is None \
        else w_max(values)
    space = f"P{degree} in x" if len(sizes) == 1 else \
        f"Q{degree} in ({', '.join(names)})"
    return bound, f"{_own(w_max)}{space} with {where}"


def fine_triangles_frequency(degree: int, alpha: float, h_x: float, h_y: float) -> float:
    """w_max of P_k on the triangles of --adapt's graded meshes: the element bound of the
    fine grid's right triangles (legs h_x, h_y), which every graded triangle is, or larger
    (app/adapt/adapt_triangles.py); 8-22 % above Q_k's on the same grid."""
    # what frequency_bound reads of a mesh file, the cells in DOLFINx's order already (a
    # SpatialMesh would import gmsh for the order: 0.8 s)
    fine = SimpleNamespace(cell="triangle", points=np.array([[0.0, 0.0], [h_x, 0.0],
                                                             [h_x, h_y], [0.0, h_y]]),
                           dolfinx_cells=np.array([[0, 1, 2], [0, 2, 3]]))
    return frequency_bound(fine, degree, alpha)


def _own(w_max) -> str:
    """Where a script's w_max comes from, when it says (app.cli.wave_checks.FormFrequency)."""
    where = getattr(w_max, "where", None)
    return f"{where}, " if where else ""


def stability_figures(values, axis, w_max=None):
    """The guard of a PWR run (refuses an unstable time axis) and the figures it reports."""
    degree = values["degree"]
    bound, where = spatial_frequency(values, w_max)
    stabilization = values["stabilization"]
    figures = {"stabilization": stabilization, "dt_first": float(axis.nodes[1] - axis.nodes[0]),
               "w_max": bound, "stability_ratio": None}
    if stabilization == "projection" and w_max is None:
        return figures  # stable for any time element
    sizes = ("slab_dt_first", "slab_dt_last") if axis.slabs is not None and (
        values["slab_dt_first"] or values["slab_dt_last"]) else ("dt_first", "dt_second",
                                                                   "dt_last")
    given = {key: values[key] for key in sizes}
    if "dt_first" in given:
        given["dt_first"] = first_element(values)  # the default counts as a fixed size too
    figures["stability_ratio"] = check_stability(
        bound, axis.nodes, degree, given, values["allow_unstable"],
        source=f", {where}", stabilization=stabilization)
    return figures


def check_output_names(values):
    """Output names that the writers need, and outputs the chosen method cannot make."""
    if values["xdmf"] and not values["xdmf"].endswith(".xdmf"):
        raise InputError("xdmf", "the file name must end in .xdmf")
    if values["plot"] and not values["plot"].endswith(".png"):
        raise InputError("plot", "the file name must end in .png")
    if values["vtx"] and (not values["vtx"].endswith(".bp") or slab_mode(values)):
        raise InputError("vtx", "the folder name must end in .bp, and slabs write no VTX")
    if values["method"] in STEPPERS:
        for key in ("xdmf", "vtx", "plot", "slabs", "slab_length"):
            if values[key] is not None:
                raise InputError(key, f"is for the PWR method; --method {values['method']} "
                                      "writes --final-csv and --json")


def check_time_ranks(values, world_size: int) -> int:
    """--time-ranks: it divides the ranks, and without --window takes windows of
    :data:`ELEMENTS_PER_TIME_RANK` elements a group; returns the ranks in space."""
    groups = values["time_ranks"]
    if groups > 1 and values.get("window") is None:
        values["window"] = str(ELEMENTS_PER_TIME_RANK * groups)
    if world_size % groups:
        raise InputError("time_ranks", f"{groups} does not divide the {world_size} rank(s)")
    return world_size // groups


def check_window(values, axis, stability) -> None:
    """--window (a whole number of at least 2, or "all", made values["window"]) that fits the
    time axis's equal later elements; --alpha-circulant in (0, 1); --solver amg and plain PWR
    beyond its limit refused in windows (the shifted systems are indefinite; the iteration
    diverges there)."""
    text = values.get("window")
    if text is None:
        for key in ("alpha_circulant", "time_rtol", "window_solver"):
            if key in values.on_command_line:
                raise InputError(key, "is for --window")
        return
    if text != "all":
        try:
            size = int(text)
        except ValueError:
            raise InputError("window", f"must be a whole number or 'all', got {text!r}") \
                from None
        if size < 2:
            raise InputError("window", f"must be at least 2 elements, got {size}")
        values["window"] = size
    if values["time_rtol"] < RTOL_FLOOR:
        raise InputError("time_rtol", f"{values['time_rtol']:g} is below {RTOL_FLOOR:g}, the "
                                      "residual's own round-off in double precision")
    if values["solver"] == "amg":
        raise InputError("solver", "amg does not apply to --window: its shifted element "
                                   "systems are indefinite; use a direct solver")
    ratio = stability.get("stability_ratio")
    if ratio is not None and ratio > 1.0:
        raise InputError("window", f"plain PWR beyond its stability limit (ratio {ratio:.3g}) "
                                   "diverges in windows; use --stabilization projection or "
                                   "more elements")
    first_later = 0 if values.get("restart") else 1
    found = windows_of(axis.nodes, first_later, values["window"])
    if not found:
        raise InputError("window", f"no {values['window']} equal time elements in a row after "
                                   "the first: the window does not fit the time axis")
    smallest = min(width for _, width, _ in found)
    if values["time_ranks"] > smallest:
        raise InputError("time_ranks", f"{values['time_ranks']} groups for a window of "
                                       f"{smallest} elements: some group would have none")
