"""``--assembly tensor``: the PWR wave run on the semi-discrete system (app/tensor/tensor.py).

The same spatial system as the baselines (:func:`app.problems.semidiscrete.semidiscrete_wave`), the
same stepping loop and report (:func:`app.problems.stepping.run_stepped_wave`), and the same
numbers as the space-time path: loads at the space-time forms' own quadrature (asked of
UFL on a one-cell space-time mesh, :func:`spacetime_load_degrees`), the penalty's data
``int v v0`` at its facet quadrature, and the space-time L2 error by the space-time
measure's rule.
"""

import numpy as np

from app.common.timing import Phases
from app.problems.exact import wave_exact_solution
from app.problems.results import PlotSamples, WaveResult
from app.problems.spatial_mesh import has_spacetime_mesh
from app.problems.wave_problem import (
    SPACE_NAMES,
    L2Error,
    WaveProblem,
    peak_rss_mb,
    spatial_arguments,
    spatial_extent,
)
from meshes.grading import refined_levels
from meshes.spacetime import create_spacetime_mesh

__all__ = ["assembly_keys", "fine_space_keys", "load_degrees", "run_tensor_wave",
           "serve_tensor_windows", "spacetime_load_degrees", "tensor_report", "tensor_stepper"]


def spacetime_load_degrees(values) -> dict:
    """The quadrature degrees FFCx gives the space-time forms ``L`` (the source) and
    ``L_penalty`` (v0) of the run (keys present where the form is): the same UFL of
    forms/wave.py on a one-cell space-time mesh, through the analysis FFCx runs. None
    where the run has no space-time mesh (the box, a mesh file other than quadrilaterals):
    the spatial loads then take their integrands' own estimates, and the source k + 2 Gauss
    points in t (exact for a source of degree k + 3 in t). Without a source and v0, no form:
    {} at once."""
    # deferred: loads DOLFINx, UFL, MPI
    import ufl
    from mpi4py import MPI
    from ufl.algorithms import compute_form_data

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    if not has_spacetime_mesh(values):
        return None
    if values["force"].is_zero() and values["v0"].is_zero():
        return {}  # neither form exists: no mesh, space or analysis (6-12 ms a run)
    extent = (1.0, 1.0) if values.get("mesh") is not None else spatial_extent(values)[0]
    mesh, tags = create_spacetime_mesh(MPI.COMM_SELF, extent, [1] * len(extent), [0.0, 1.0])
    cell = "quadrilateral" if len(extent) == 1 else "hexahedron"
    V = function_space(mesh, lagrange_element(cell, values["degree"]))
    forms = WaveProblem(values, mesh, tags, V).default_forms()
    degrees = {}
    for key in ("L", "L_penalty"):
        if forms[key] is not None:
            data = compute_form_data(
                forms[key], do_apply_function_pullbacks=True, do_apply_integral_scaling=True,
                do_apply_geometry_lowering=True, preserve_geometry_types=(ufl.classes.Jacobian,),
                do_apply_restrictions=True, do_append_everywhere_integrals=False)
            degrees[key] = int(max(np.max(i.metadata()["estimated_polynomial_degree"])
                                   for d in data.integral_data for i in d.integrals))
    return degrees


def _v0_load(values, V, degree):
    """``int v v0 dx`` on the spatial space at the given quadrature degree ("own": its
    integrand's estimate; None: v0 = 0)."""
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    import dolfinx.fem.petsc
    import ufl
    from petsc4py import PETSc

    from app.common.jit import compile_forms

    if degree is None:
        return None
    coordinates = ufl.SpatialCoordinate(V.mesh)
    symbols = {name: coordinates[i]
               for i, name in enumerate(SPACE_NAMES[:V.mesh.topology.dim])}
    v = ufl.TestFunction(V)
    integrand = values["v0"].to_ufl(**symbols) * v
    if degree == "own":
        # deferred: loads UFL
        from ufl.algorithms import estimate_total_polynomial_degree

        degree = estimate_total_polynomial_degree(integrand)
    form = compile_forms({"v0": integrand * ufl.dx(
        metadata={"quadrature_degree": degree})})["v0"]
    vec = dolfinx.fem.petsc.assemble_vector(form)
    vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    return vec


def _spatial_error(values, V, exact):
    """||u_h - u(t)|| of owned values at each of the times (one column of values each): the
    exact expression as UFL (quadrature degree 2k + 4, the space-time measure's), a numpy
    solution at the interpolation nodes, at every time in one call (None: no exact)."""
    # deferred: loads DOLFINx, UFL, MPI
    import ufl
    from dolfinx import fem

    if exact is None:
        return None
    k, dimension = values["degree"], V.mesh.topology.dim
    if values["exact"] == "reflections":
        measure = L2Error(V, k)
        nodes = spatial_arguments(measure.nodes[:, :, None], dimension)

        def error_of_numpy(columns, times):
            table = exact(**nodes, t=np.asarray(times)[None, :])
            return [measure(columns[:, q], table[:, q]) for q in range(len(times))]
        return error_of_numpy
    time = fem.Constant(V.mesh, 0.0)
    coordinates = ufl.SpatialCoordinate(V.mesh)
    symbols = {name: coordinates[i] for i, name in enumerate(SPACE_NAMES[:dimension])}
    measure = L2Error(V, k, values["exact"].to_ufl(**symbols, t=time))

    def error(columns, times):
        found = []
        for q, t in enumerate(times):
            time.value = t
            found.append(measure(columns[:, q]))
        return found
    return error


def load_degrees(values) -> dict:
    """The quadrature degrees of the run's loads (:func:`spacetime_load_degrees`, or "own"
    for the penalty's data without a space-time mesh) and ``points``, the load's Gauss
    points in t."""
    degrees = spacetime_load_degrees(values)
    if degrees is None:
        degrees = {} if values["v0"].is_zero() else {"L_penalty": "own"}
        return {**degrees, "points": values["degree"] + 2}
    return {**degrees, "points": (degrees.get("L", 0) + 2) // 2}


def fine_space_keys(values, system, degrees) -> dict:
    """What a stepper takes of the system's spatial space V: ``v0_load`` (W v0, None
    without v0), ``error`` (the spatial L2 errors of owned values, None without an exact
    solution) and ``dimension``."""
    return {"v0_load": _v0_load(values, system.V, degrees.get("L_penalty")),
            "error": _spatial_error(values, system.V, wave_exact_solution(values)),
            "dimension": system.V.mesh.topology.dim}


def tensor_stepper(values, comm, system, degrees, given=None):
    """The :class:`app.tensor.tensor.TensorPWR` of the run on a semi-discrete system (not yet
    started), its loads at ``degrees`` (:func:`load_degrees`); ``given`` the
    :func:`fine_space_keys` of a system without a space of its own (a nested graded mesh's,
    app/adapt/nested.py)."""
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    from app.algebra.solver import choose_solver
    from app.problems.semidiscrete import with_product
    from app.tensor.tensor import TensorPWR

    given = fine_space_keys(values, system, degrees) if given is None else given
    with_product(system, values, comm)
    return TensorPWR(
        system, values["degree"], values["eps"], values["stabilization"] == "projection",
        damping=values["damping"] or None,
        solver=choose_solver(values["solver"], comm.size, stepping=True,
                             size=system.M.getSize()[0], dimension=given["dimension"]),
        rtol=values["solver_rtol"], v0_load=given["v0_load"], load_points=degrees["points"],
        error=given["error"])


def run_tensor_wave(values, axis, comm, stability, series=None, groups=None) -> WaveResult:
    """The PWR wave on the semi-discrete system: the first element coupled with the
    penalty, every later one decoupled in time, or in windows with --window; returns the
    run's WaveResult. Each element's levels go to the field outputs (:func:`_level_outputs`):
    the u(x) series (``series``, a :class:`app.io.series.SeriesWriter`), the plot, the whole
    field. ``groups`` (app.tensor.time_groups.TimeGroups) are the time groups of
    --time-ranks, of which this is group 0 (``comm`` its space communicator)."""
    # deferred: loads PETSc, MPI
    from app.problems.stepping import run_stepped_wave

    k, t_nodes, steps = values["degree"], axis.nodes, axis.elements
    degrees = load_degrees(values)
    made = []

    def make_stepper(system):
        stepper = tensor_stepper(values, comm, system, degrees)
        stepper.start(t_nodes[0])
        if system.restart is not None:  # the weak hand-off of the run it continues
            stepper.reaction = np.array(system.restart["r"])
        outputs = _level_outputs(values, axis, comm, system, series)
        made.append((stepper, system, outputs))
        penalized = 0 if system.restart is None else -1  # no first element on a restart
        windows = _windows(values, stepper, t_nodes, penalized + 1, groups)
        made[-1] += (windows,)

        def advance(n):  # the last element's solves are checked
            if windows is None or not windows.advance(n):
                stepper.step(t_nodes[n], t_nodes[n + 1] - t_nodes[n], first=n == penalized,
                             checked=n == steps - 1)
            if outputs is not None:
                outputs.add(n, stepper.levels, refined_levels(t_nodes[n:n + 2], k))
        return stepper, advance

    windows_text = "" if values.get("window") is None else f", windows of {values['window']}"
    ranks = None if groups is None or groups.count == 1 else \
        f"{groups.world.size} ranks ({groups.count} in time x {comm.size} in space)"
    result = run_stepped_wave(values, axis, comm, "pwr",
                              f"PWR wave (tensor, k = {k}{windows_text})", make_stepper,
                              {"eps": values["eps"], **stability},
                              system_options={"load_degree": degrees.get("L")}, ranks=ranks)
    stepper, system, outputs, windows = made[0]
    if windows is not None:
        windows.finish()
    if result.v_final is None:  # off rank 0: empty, as the space-time path's
        result.v_final = np.zeros(0)
    if outputs is not None:
        result.grid, result.series_written = outputs.whole(), True
        if outputs.plot is not None and comm.rank == 0:
            result.plot_field = outputs.plot.field()
    result.report.update(tensor_report(values, comm, axis, stepper, system))
    if windows is not None:
        result.report.update(windows.report())
        windows.destroy()
    stepper.destroy()
    return result


def _windows(values, stepper, nodes, first_later, groups):
    """The run's windows (app/tensor/window_run.py), or None without --window; with time
    groups, once their spatial meshes are checked to pair up."""
    if values.get("window") is None:
        return None
    # deferred: loads PETSc, MPI
    from app.tensor.time_groups import check_same_space
    from app.tensor.window import WindowRun

    if groups is not None and groups.count > 1:
        check_same_space(groups, stepper.system.M.getOwnershipRange(),
                         stepper.system.coordinates)
    else:
        groups = None
    return WindowRun(stepper, nodes, first_later, values["window"],
                     values["alpha_circulant"], values["time_rtol"], groups,
                     values["window_solver"])


def serve_tensor_windows(values, axis, groups) -> None:
    """A worker group's part of a --time-ranks run (app/tensor/time_groups.py): the
    spatial system and stepper of its own, and its share of every window; nothing written."""
    # deferred: loads PETSc, MPI
    from app.problems.semidiscrete import semidiscrete_wave
    from app.tensor.window import serve_windows

    degrees = load_degrees(values)
    system = semidiscrete_wave(values, groups.space, axis.nodes[0],
                               Phases(groups.space, echo=False),
                               load_degree=degrees.get("L"))
    stepper = tensor_stepper(values, groups.space, system, degrees)
    windows = _windows(values, stepper, axis.nodes, 0 if values.get("restart") else 1,
                       groups)
    serve_windows(windows)
    windows.destroy()
    stepper.destroy()


def _level_outputs(values, axis, comm, system, series):
    """What the field outputs take of each element's levels (None: no field output): the
    series, the plot's levels, and every level where the whole field is written (``--xdmf``
    without slabs, ``--vtx``)."""
    # deferred: loads PETSc, MPI
    from app.tensor.level_grid import LevelOutputs

    in_slabs = values["slabs"] is not None or values["slab_length"] is not None
    keep = bool(values["xdmf"] and not in_slabs) or bool(values["vtx"])
    if series is None and not (values["plot"] and values["mesh"] is None) and not keep:
        return None
    plot = PlotSamples(axis.levels(values["degree"]), system.coordinates.ndim) \
        if values["plot"] and values["mesh"] is None else None  # a file's: u at T only
    return LevelOutputs(system.coordinates, comm, series, plot, keep)


def tensor_report(values, comm, axis, stepper, system) -> dict:
    """The tensor path's own keys: the path and why, the later elements' solve, the
    pencil's shifts (of the last element length factored, ``time_pencil_h``) and condition,
    v0_error, the space-time DOFs (positions x levels), each rank's peak memory (MB), and
    the wall time of the first element and the median of the later ones (the slowest
    rank's; factorizations included where an element length is first met)."""
    # deferred: loads PETSc, MPI
    from mpi4py import MPI

    from app.algebra.solver import solver_report

    positions = system.M.getSize()[0]
    rate, v0 = stepper.initial_rate, np.asarray(system.v0)
    local = float(np.abs(rate - v0).max(initial=0.0)) if rate is not None else None
    report = {"dofs": positions * (axis.elements * values["degree"] + 1),
              **assembly_keys(values),
              "first_element": stepper.first_path, "first_element_solvers": stepper.first_solvers,
              "later_elements": stepper.later_path,
              "time_pencil_condition": stepper.condition,
              "time_pencil_shifts": None if stepper.shifts is None else
              [[float(m.real), float(m.imag)] for m in stepper.shifts],
              "time_pencil_h": stepper.pencil_h,
              "v0_error": None if local is None else comm.allreduce(local, op=MPI.MAX),
              "first_element_s": comm.allreduce(stepper.seconds[0], op=MPI.MAX),
              "later_element_median_s": comm.allreduce(
                  float(np.median(stepper.seconds[1:])), op=MPI.MAX)
              if len(stepper.seconds) > 1 else None,
              "peak_rss_mb": peak_rss_mb(comm)}
    if axis.slabs is not None:
        report["slabs"] = len(axis.slabs)
    report.update(solver_report(stepper.solvers()))
    return report


def assembly_keys(values) -> dict:
    """The report's ``assembly`` (which path ran) and ``assembly_reason`` (why), as
    :func:`check_tensor` decided them."""
    return {"assembly": values["assembly"], "assembly_reason": values["assembly_reason"]}
