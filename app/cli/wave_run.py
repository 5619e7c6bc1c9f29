"""The wave equation ``u_tt + c u_t = a^2 u_xx + f`` on the (x, t) domain: the command line.

    /usr/bin/python3 -m app.wave                      # the paper's example 5
    mpirun -n 2 --allow-run-as-root /usr/bin/python3 -m app.wave --degree 2 --nx 40 \\
        --elements 250 --xdmf out/u.xdmf

/usr/bin/python3 is Debian's interpreter, the one that sees DOLFINx (a python3 first on
PATH may not); ``make run`` runs the first line, with every output into out/. A missing
output folder (out/) is made when the folder above it exists.

The options (app/cli/wave_options.py), their check, whole, before any mesh is made
(app/cli/wave_checks.py), and the run: PWR on the semi-discrete system element by element
(app/tensor/tensor_wave.py, what ``--assembly auto`` takes where the problem separates), the whole
(x, t) domain at once (app/spacetime/whole_domain.py), in slabs (app/spacetime/slabs.py), or a
time-stepping baseline (app/baselines/newmark.py, app/baselines/gauss.py), then the outputs
(app/cli/wave_output.py). A time axis that would blow up is refused before anything is assembled.
"""

import difflib
import sys
import time
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from app.checks.growth import check_growth
from app.checks.guards import check_wave_data, check_wave_size
from app.cli.assembly_choice import check_tensor
from app.cli.option_paths import check_honoured
from app.cli.wave_checks import (
    check,
    check_dimension,
    check_time_ranks,
    check_window,
    guard_frequency,
)
from app.cli.wave_options import (
    OPTIONS,
    PROG,
    build_time_axis,
    element_sizes,
    expression_variables,
    output_files,
)
from app.cli.wave_output import series_writer, write_outputs
from app.common.errors import InputError
from app.common.launch import ranks_on_this_machine
from app.common.timing import program_start, warn_initial_velocity
from app.inputs.options import resolve
from app.io.output import RunFiles
from app.problems.results import WaveResult
from app.problems.spatial_mesh import asked_on, space_dimension
from app.problems.wave_problem import Variant, WaveProblem
from app.tensor.tensor_wave import assembly_keys, run_tensor_wave, serve_tensor_windows

__all__ = ["OPTIONS", "PROG", "Solution", "arguments", "build_time_axis", "check",
           "element_sizes", "execute", "main", "solve"]


def execute(argv, forms=None, w_max=None, problem=None, options=()):
    """Resolve, check and solve; (values, WaveResult). Nothing is written under a final name:
    the slab series goes to the run's staging folder, which main commits with the rest."""
    started, process_start = time.perf_counter(), program_start()
    variant = Variant(forms, problem or WaveProblem)
    values = resolve(OPTIONS + list(options), [str(a) for a in argv], PROG, __doc__, "wave",
                     variables=expression_variables)
    check_dimension(values)
    variant.problem.check(values)

    check_tensor(values, forms is not None, variant.problem)

    # deferred, after --help and the option errors: loads MPI (a third of a second)
    from app.io.state_files import check_state_inputs
    from app.problems.monitor import check_level_outputs, is_stepped
    from mpi4py import MPI

    check_level_outputs(values, space_dimension(values))
    check_state_inputs(values, space_dimension(values), is_stepped(values))
    check_honoured(values, values.on_command_line)

    comm = MPI.COMM_WORLD
    space_size = check_time_ranks(values, comm.size)
    dimension = 1 if values["height"] is None and values["mesh"] is None else 2
    components = int(np.prod(variant.problem.value_shape(dimension)))
    check_wave_size(values, components, ranks_on_this_machine(comm), comm.size)
    axis = build_time_axis(values)
    w_max = guard_frequency(w_max, variant, values, axis.nodes, comm, forms is not None)
    stability = check(values, axis, space_size, w_max)
    check_window(values, axis, stability)
    check_wave_data(values, axis)

    # deferred, after every check of the input: loads DOLFINx, UFL, PETSc
    from app.common.compat import DOLFINX_VERSION, HAS_VTX, quiet_logging
    from app.spacetime.system import release_petsc_garbage

    quiet_logging()

    release_petsc_garbage(comm)  # what earlier runs in this process left
    if values["vtx"] and not HAS_VTX:
        raise InputError("vtx", f"DOLFINx {DOLFINX_VERSION} has no VTXWriter (ADIOS2 output "
                                "needs 0.7 or newer, as on Debian 13): use --xdmf")

    checks = time.perf_counter() - started  # the options, guards and imports above
    result = _run_in_groups(values, axis, stability, comm, variant)
    if isinstance(result, WaveResult):  # a worker group's has no timings
        result.timings.before("checks", checks)
        if process_start is not None:  # the interpreter and the imports, before main
            result.timings.before("start", started - process_start)
    return values, result


def _run_in_groups(values, axis, stability, world, variant):
    """The run on the ranks split into time groups (one without --time-ranks): group 0's
    WaveResult, its outputs staged; a worker group's :class:`WorkerResult`. A mesh file is
    asked for by each group on its own while they are split."""
    # deferred: loads MPI
    from app.tensor.time_groups import split_ranks

    groups = split_ranks(world, values["time_ranks"])
    asked_on(groups.space if groups.count > 1 else None)
    try:
        if groups.worker:  # a group in time of its own: the windows' work only
            serve_tensor_windows(values, axis, groups)
            return WorkerResult(groups)
        comm = groups.space
        files = RunFiles(output_files(values), comm, values["overwrite"])
        with files.removed_on_failure(), files.writing(agree=False):  # the slab series
            result = _run(values, axis, stability, comm, variant, files, groups)
            _spacetime_levels(values, axis, result)
            if values["restart"]:
                result.report["restarted_at"] = values["t_start"]
            if values["method"] == "pwr":
                result.report.update(assembly_keys(values))
    finally:
        asked_on(None)
    result.files, result.groups = files, groups
    if groups.count > 1:
        result.report["ranks"] = groups.world.size
    return result


@dataclass
class WorkerResult:
    """What a worker group's :func:`execute` returns: its groups, and group 0's report once
    written (:func:`_run_and_write`)."""

    groups: object
    report: dict | None = None


def _spacetime_levels(values, axis, result) -> None:
    """The space-time path's time levels and, with --probe, u at the points on each."""
    # deferred: loads MPI
    from app.problems.monitor import spacetime_probes

    if result.levels is not None:
        return
    result.levels = axis.levels(values["degree"])
    if result.solution is not None and len(values["probe_points"]):
        result.monitored = {"times": result.levels, "probes": spacetime_probes(
            result.solution, values["probe_points"], result.levels)}


def _run(values, axis, stability, comm, variant, files, groups=None):
    """The run of the chosen method, its answer checked for growth (app/checks/growth.py: a run
    that blew up ends with exit 1)."""
    result = _run_method(values, axis, stability, comm, variant, files, groups)
    check_growth(values, axis.nodes, result, comm)
    return result


def _run_method(values, axis, stability, comm, variant, files, groups=None):
    """The run of the chosen method: whole domain, slabs (staging their series), or a
    time-stepping baseline (Newmark, Gauss-Legendre)."""
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    from app.baselines.gauss import run_gauss_wave
    from app.baselines.newmark import run_newmark_wave
    from app.spacetime.whole_domain import run_whole_domain

    if values["method"] == "newmark":
        return run_newmark_wave(values, axis, comm)
    if values["method"] == "gauss":
        return run_gauss_wave(values, axis, comm)
    if values["assembly"] == "tensor" or values.get("adapt"):  # --adapt: either engine

        return run_tensor_writing_series(values, axis, stability, comm, files, groups)
    if axis.slabs is None:
        return run_whole_domain(values, axis, stability, comm, variant)

    return run_slabs_writing_series(values, axis, stability, comm, variant, files)


@dataclass
class Solution:
    """What :func:`solve` returns: ``u`` and ``v`` at T as DOLFINx Functions on the spatial
    P_k (Q_k) space (None for a script's vector-valued problem), the ``report`` (the JSON's
    dict), the time ``levels`` the run passed (PWR: k a time element, the baselines: the
    vertices), ``probes`` (levels x points, with --probe) and ``energy`` (levels x
    (kinetic, potential), with --energy) on every rank, the resolved ``values`` and the
    :class:`app.problems.results.WaveResult` (``result``)."""

    u: object
    v: object
    report: dict
    levels: np.ndarray
    probes: np.ndarray | None
    energy: np.ndarray | None
    values: dict
    result: object


def arguments(argv=None, **keywords) -> list:
    """Command-line words from ``argv`` and keyword options: ``t_end=2`` is ``--t-end 2``,
    ``quiet=True`` ``--quiet`` (False or None: left out), a list repeats the option
    (``probe=["1", "2.5"]``), a tuple inside it is one point (``probe=[(1.0, 0.5)]``)."""
    table = {option.key for option in OPTIONS} | {"scene"}
    if isinstance(argv, (str, bytes)):
        raise InputError(None, f"argv is a list of command-line words, not the string "
                               f"{argv!r}: give {str(argv).split()!r}, or keywords")
    words = [str(a) for a in (argv or ())]
    for key, value in keywords.items():
        if key not in table:
            close = difflib.get_close_matches(key, sorted(table), n=1)
            raise InputError(key, "unknown option" + (f"; did you mean {close[0]!r}?"
                                                      if close else ""))
        flag = "--" + key.replace("_", "-")
        if value is True:
            words.append(flag)
        elif value is not False and value is not None:
            items = value if isinstance(value, list) else [value]
            for item in items:
                text = ",".join(map(str, item)) if isinstance(item, tuple) else str(item)
                words += [flag, text]
    return words


def solve(argv=None, forms=None, w_max=None, problem=None, options=(), **keywords) -> Solution:
    """Run ``python -m app.wave`` from Python and return its :class:`Solution`: ``argv`` a
    list of command-line words, ``keywords`` options by key (:func:`arguments`), both
    together if you like. Outputs asked for are written as the command line writes them;
    a bad option raises :class:`app.common.errors.InputError` (a ValueError naming the option).
    ``forms``, ``w_max``, ``problem`` and ``options`` as for :func:`main`. docs/api.md."""
    values, result = _run_and_write(arguments(argv, **keywords), forms, w_max, problem,
                                    options)
    if isinstance(result, WorkerResult):
        return Solution(None, None, result.report, None, None, None, values, result)
    found = result.monitored or {}
    if result.u is None:
        _functions_at_end(values, result, result.groups.space)
    return Solution(result.u, result.v, result.report, result.levels, found.get("probes"),
                    found.get("energy"), values, result)


def _run_and_write(argv, forms, w_max, problem, options):
    """The run and its outputs, as the command line makes them: (values, WaveResult)."""
    values, result = execute(argv, forms, w_max, problem, options)
    groups = result.groups
    if groups.worker:  # group 0 writes; its report is every rank's
        result.report = groups.world.bcast(None, root=0)
        return values, result
    with result.files.removed_on_failure(), result.files.writing():
        write_outputs(values, result, groups.space)
    if groups.count > 1:
        groups.world.bcast(result.report, root=0)
    report, timings = result.report, result.timings
    timings.summary()
    if report.get("v0_error") is not None:
        warn_initial_velocity(timings, report["v0_error"], report["eps"],
                              np.abs(result.v_final).max(initial=1.0))
    if "max_error_final" in report:
        timings.say(error_line(report))
    return values, result


def _functions_at_end(values, result, comm) -> None:
    """u and v at T of the space-time path as Functions on the spatial space (the final
    profile put on its DOFs by position); none for a vector-valued problem."""
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    from app.common.compat import lagrange_element
    from app.common.jit import function_space
    from app.io.state_files import on_owned
    from app.problems.monitor import function_of
    from app.problems.semidiscrete import spatial_domain

    final = comm.bcast(None if comm.rank else (result.x_levels, result.u_final[0],
                                               result.v_final))
    if final[1].ndim > 1:
        return
    mesh = spatial_domain(comm, values)[0]
    V = function_space(mesh, lagrange_element(mesh.topology.cell_type.name, values["degree"]))
    points = V.tabulate_dof_coordinates()[:V.dofmap.index_map.size_local, :mesh.topology.dim]
    u, v = on_owned("final_csv", "the final state", points, final[0], final[1:], comm)
    result.u, result.v = function_of(V, u), function_of(V, v)


def main(argv=None, forms=None, w_max=None, problem=None, options=()):
    """The command line (returns the exit code 0; :func:`solve` returns the solution);
    ``forms``, ``w_max``, ``problem`` and ``options`` let a script solve
    its own UFL variant: its forms (a function of the problem), the largest frequency of its
    spatial operator (a function of the values), its problem, a subclass of
    :class:`app.problems.wave_problem.WaveProblem` (its space, boundary conditions, data, checks),
    and its own options (:class:`app.inputs.options.Option`, read, checked and reported like the
    program's, from the command line or a scene)."""
    _run_and_write([str(a) for a in (sys.argv[1:] if argv is None else argv)], forms, w_max,
                   problem, options)
    return 0


def error_line(report) -> str:
    """The errors as printed: what each is (absolute, relative; over which points)."""
    def relative(key):
        return "" if report.get(key) is None else f" (relative {report[key]:.2e})"

    v = f"; max |v_h - v| {report['max_error_final_v']:.3e}" \
        f"{relative('relative_error_final_v')}" if "max_error_final_v" in report else ""
    return (f"at t = T over the nodes: max |u_h - u| {report['max_error_final']:.3e}"
            f"{relative('relative_error_final')}{v}; space-time L2 ||u_h - u|| "
            f"{report['l2_error']:.3e} (absolute)")


def run_tensor_writing_series(values, axis, stability, comm, files, groups=None) -> WaveResult:
    """The tensor run (app/tensor/tensor_wave.py) or an adaptive run on either engine
    (app/adapt/adapt.py), its u(x) series written element by element (slab by slab) (staged)
    through the one series writer."""
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    from app.adapt.adapt import run_adaptive_wave

    writer = series_writer(values, comm, files) if values["xdmf"] else nullcontext()
    with writer as series:
        if values["adapt"]:
            return run_adaptive_wave(values, axis, comm, stability, series)
        return run_tensor_wave(values, axis, comm, stability, series, groups)


def run_slabs_writing_series(values, axis, stability, comm, variant, files) -> WaveResult:
    """The slab solve (app/spacetime/slabs.py), its u(x) series written slab by slab (staged)."""
    # deferred: loads DOLFINx, UFL, PETSc, MPI
    from app.spacetime.slabs import run_slabs

    if not values["xdmf"]:
        return run_slabs(values, axis, stability, comm, variant)
    with series_writer(values, comm, files) as series:
        # a later slab's first level is the previous slab's last
        return run_slabs(values, axis, stability, comm, variant,
                         on_slab=lambda index, grid:
                         series.write(grid, first_level=0 if index == 0 else 1))
