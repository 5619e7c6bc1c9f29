"""One benchmark run of app.wave in a process of its own, its figures as one JSON line.

    /usr/bin/python3 -m bench.one_run SCENARIO [app.wave options ...]

A process of its own, so that the peak memory (``resource.getrusage``'s ru_maxrss, and
/proc's VmHWM beside it) is this run's alone. The run is timed with ``--exact none`` and the
error at T is taken afterwards from the final row against the scenario's exact solution
(bench/tensor_search.py), as bench/work_precision.py does. The phases
(:func:`phases`): mesh; assembly (compile, assemble, coupling) less any solver set-up in it;
the solver set-up (every app.algebra.solver.LinearSolver made: factorizations, AMG hierarchies);
the first slab or step less the set-up made inside it; the later ones: the rest of the
stepping loop (a load assembled between steps included) less the set-up made there;
postprocess. On the space-time path in slabs the first slab is the report's
``slab_first_s``; a whole-domain run is one slab.
"""

import json
import resource
import sys
import time

STEPPERS = (("app.tensor.tensor", "TensorPWR"), ("app.baselines.gauss", "GaussLegendre"),
            ("app.baselines.newmark", "Newmark"))


def instrument():
    """Time every LinearSolver construction and every step of the three steppers; returns
    the log: {"setup": [seconds, ...], "steps": [(seconds, set-up seconds inside), ...]}."""
    import importlib

    from app.algebra.solver import LinearSolver

    log = {"setup": [], "steps": []}
    made = LinearSolver.__init__

    def timed_init(self, *args, **kwargs):
        start = time.perf_counter()
        made(self, *args, **kwargs)
        log["setup"].append(time.perf_counter() - start)
    LinearSolver.__init__ = timed_init
    for module, name in STEPPERS:
        cls = getattr(importlib.import_module(module), name)

        def timed_step(self, *args, _step=cls.step, **kwargs):
            before, start = sum(log["setup"]), time.perf_counter()
            _step(self, *args, **kwargs)
            log["steps"].append((time.perf_counter() - start, sum(log["setup"]) - before))
        cls.step = timed_step
    return log


def phases(timings, report, log):
    """The run's phases in seconds from its timings, report and :func:`instrument` log."""
    setup = sum(log["setup"])
    in_steps = sum(inside for _, inside in log["steps"])
    solve = timings.get("solve", 0.0)
    built = sum(timings.get(key, 0.0) for key in ("compile", "assemble", "coupling"))
    if log["steps"]:
        first = log["steps"][0][0] - log["steps"][0][1]
        # the rest of the stepping loop, a load assembled outside a step included
        later = solve - log["steps"][0][0] - sum(inside for _, inside in log["steps"][1:])
        assembly = built - (setup - in_steps)
    else:  # the space-time path: its set-up is inside its slabs
        first = report.get("slab_first_s") or solve
        later, assembly = solve - first, built
    return {"mesh_s": timings.get("mesh", 0.0), "assembly_s": assembly, "setup_s": setup,
            "first_slab_s": first, "later_slabs_s": later,
            "postprocess_s": timings.get("postprocess", 0.0),
            "work_s": timings.get("mesh", 0.0) + built + solve}


def peak_mb():
    """(ru_maxrss, VmHWM) of this process in MB."""
    from app.common.timing import peak_rss_mb

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, peak_rss_mb()


def main(argv):
    import numpy as np

    from app import wave
    from app.common.compat import quiet_logging
    from app.problems.results import exact_at
    from bench.common import tight_penalty
    from bench.tensor_search import exact_solution, scenario_spec

    quiet_logging()
    scenario, args = argv[0], argv[1:]
    log = instrument()
    start = time.perf_counter()
    _, result = wave.execute([*args, "--quiet", *tight_penalty(args), "--exact", "none"])
    wall = time.perf_counter() - start
    report, timings = result.report, result.timings.rounded()
    from mpi4py import MPI

    comm = MPI.COMM_WORLD  # under mpirun: the largest peak of a rank; rank 0 prints
    ru_maxrss, vmhwm = (comm.allreduce(mb, op=MPI.MAX) for mb in peak_mb())
    if comm.rank != 0:
        return
    t_end = scenario_spec(scenario)["t_end"]
    error = float(np.abs(result.u_final[0] - exact_at(exact_solution(scenario),
                                                      result.x_levels, t_end)).max())
    positions = len(result.u_final[0])
    shifts = report.get("time_pencil_shifts")
    out = {"error_final": error, "dofs": report["dofs"], "positions": positions,
           "time_levels": report.get("steps") or report.get("elements"),
           "assembly": report.get("assembly"), "later_elements": report.get("later_elements"),
           "run_s": wall, **phases(timings, report, log),
           "peak_rss_mb": ru_maxrss, "vmhwm_mb": vmhwm,
           "iterations": report.get("solver_iterations"), "ranks": comm.size,
           "shifts": None if shifts is None else len(shifts)}
    print("ONE_RUN " + json.dumps(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
