"""Which CSV of bench/results/ makes which table of docs/performance.md, docs/parallel.md,
docs/solvers.md,
docs/benchmarks-tensor.md, docs/adaptive-slabs.md and docs/time-parallel.md
(bench/docs_tables.py writes them).

    /usr/bin/python3 -m bench.docs_spec           # make docs: write the tables into the pages
    /usr/bin/python3 -m bench.docs_spec --check   # write nothing; fail if a page differs

``--check`` fails when a page differs from what it would write (tests/test_docs.py runs the
same comparison). One entry a table: a new result file is one more entry here and one pair
of markers in the page.
"""

import sys

from bench.docs_tables import Table, pages

OPENBLAS = "openblas-pthread"  # the BLAS that ``make setup`` installs


def precision(name, csv):
    """The fastest configuration of each method family at each target (work_precision*)."""
    def best(method):
        return f"{{{method}[seconds]:.3g}} s: {{{method}[fastest_measured]}}"

    return Table(name, csv, (
        ("case", "{scenario}"), ("target", "{target:.0e}"),
        ("best PWR", best("pwr")), ("best Newmark", best("newmark")),
        ("best Gauss-Legendre", best("gauss")),
        ("PWR / Newmark", "{pwr[ratio_to_newmark]}", "-"),
        ("PWR / Gauss", "{pwr[ratio_to_gauss]}", "-"),
    ), pivot=("scenario", "target"), pivot_by="{method}", missing="not reached")


def points(name, csv):
    """The two measured points each interpolated time of :func:`precision` stands on."""
    return Table(name, csv, (
        ("case", "{scenario}"), ("target", "{target:.0e}"), ("method", "{method}"),
        ("point above the target", "{from_point}"), ("point at or below it", "{to_point}"),
    ), where={"method": ("pwr", "newmark", "gauss")})


def phases(name, csv):
    """Where the time of each method's fastest run went (work_precision*_phases)."""
    def ms(column):
        return f"{{{column}:.1f}}"

    return Table(name, csv, (
        ("case", "{scenario} ({target:.0e})"), ("run", "{configuration}"),
        ("time levels", "{time_levels}"), ("work (ms)", "{work_ms:.1f}"),
        ("mesh", ms("mesh_ms")), ("compile", ms("compile_ms")), ("assemble", ms("assemble_ms")),
        ("coupling", ms("coupling_ms")), ("solve", ms("solve_ms")),
        ("first slab (ms)", ms("slab_first_ms")), ("later slab (us)", "{slab_median_us:.0f}"),
    ), scale={"_s": ("_ms", 1e3), "slab_median_s": ("slab_median_us", 1e6)})


TABLES = [
    Table("startup", "startup.csv", (
        ("command", "`{command}`"), ("median (s)", "{median_s:.2f}"), ("runs", "{runs}"))),
    Table("startup-phases", "startup_phases.csv", (
        ("run", "{run}"), ("wall (s)", "{wall_s:.3f}"), ("phases (s)", "{phases_s:.3f}"),
        ("phases / wall", "{phases_share:.2f}"), ("start (s)", "{start_s:.3f}"),
        ("work (s)", "{work_s:.3f}"), ("after the report (s)", "{after_report_s:.3f}"),
        ("work / Gauss-Legendre's", "{work_ratio_to_gauss:.2f}"))),
    Table("separable", "separable.csv", (
        ("case", "{case}"), ("method", "{method}"), ("sparse solver", "{sparse_solver}"),
        ("work, lines (s)", "{lines_work_s:.3f}"), ("work, sparse (s)", "{sparse_work_s:.3f}"),
        ("lines / sparse", "{lines_over_sparse:.2f}"), ("u apart", "{u_apart:.1e}")),
        page="solvers.md"),
    Table("stability-boundary", "stability_boundary.csv", (
        ("degree", "{degree}"), ("measured blow-up boundary w h", "{measured_boundary:.5f}"),
        ("the guard's limit", "{guard_critical:.5f}"),
        ("difference", "{difference_percent:+.4f} %"))),
    Table("stability-eps", "stability_eps.csv", (
        ("eps", "{eps:.0e}"), ("error, MUMPS", "{error_direct:.3e}"),
        ("condition number", "{condition:.1e}"), ("error, GMRES + ILU", "{error_gmres_ilu:.3e}"),
        ("GMRES + ILU", "{gmres_ilu}"))),
    Table("stability-cases", "stability_cases.csv", (
        ("case", "{case}"), ("exit code", "{exit_code}"), ("outcome", "{outcome}"),
        ("max error", "{max_error:.2e}"), ("v0 error", "{v0_error:.1e}"))),
    Table("stability-long", "stability_long.csv", (
        ("method", "{method}"), ("time levels", "{time_levels}"), ("periods", "{periods}"),
        ("amplitude error", "{amplitude_error:.2e}"), ("period ratio", "{period_ratio:.7f}"),
        ("phase drift (rad)", "{phase_drift_rad:.3g}"))),
    Table("handoff", "handoff.csv", (
        ("case", "{scenario}"), ("degree", "{degree}"), ("nx", "{nx}"),
        ("elements a slab", "{elements_per_slab}"),
        ("weak", "{weak[over_whole]:.4g}"), ("residual", "{residual[over_whole]:.3g}"),
        ("derivative", "{derivative[over_whole]:.3g}"),
        ("derivative, small last element", "{derivative, small last element[over_whole]:.3g}"),
    ), pivot=("scenario", "degree", "nx", "elements_per_slab"), pivot_by="{handoff}"),
    Table("slabs-reuse", "slabs_reuse.csv", (
        ("mode", "{mode}"), ("slab DOFs", "{slab_dofs}"), ("slabs", "{slabs}"),
        ("time levels a slab", "{time_levels_per_slab}"),
        ("first slab (s)", "{first_slab_s:.4f}"), ("a later slab (s)", "{later_slab_s:.4f}"))),
    Table("slabs-memory", "slabs_memory.csv", (
        ("slabs", "{slabs}"), ("slab DOFs", "{slab_dofs}"),
        ("peak RSS after slab 2 (MB)", "{peak_rss_mb_slab2}"),
        ("at the end (MB)", "{peak_rss_mb_end}"), ("growth", "{growth_percent} %"))),
    Table("slabs-long", "slabs_long.csv", (
        ("scene", "{scene}"), ("DOFs", "{dofs:.3g}"), ("slabs", "{slabs}"),
        ("slab DOFs", "{slab_dofs:.3g}"), ("first slab (s)", "{slab_first_s:.2f}"),
        ("median slab (s)", "{slab_median_s:.3f}"), ("total (s)", "{total_s:.1f}"),
        ("peak RSS (MB)", "{peak_rss_mb}"), ("whole domain (GB, estimate)",
                                            "{whole_domain_estimate_gb}"),
        ("error at T", "{max_error_final:.2e}"))),
    Table("slabs-levels", "slabs_levels.csv", (
        ("mesh", "P{degree}, nx = {nx}"),
        ("slab, a level", "{slab_us:.3g} / {slab_best_us:.3g}"),
        ("Newmark, a step", "{newmark_us:.3g} / {newmark_best_us:.3g}"),
        ("minimal slab loop", "{minimal_slab_us:.3g} / {minimal_slab_best_us:.3g}"),
        ("minimal Newmark loop", "{minimal_newmark_us:.3g} / {minimal_newmark_best_us:.3g}"),
        ("slab / Newmark", "{slab_over_newmark:.2f} / {slab_over_newmark_best:.2f}"),
        ("slab / minimal", "{slab_over_minimal:.2f} / {slab_over_minimal_best:.2f}"),
        ("Newmark / minimal", "{newmark_over_minimal:.2f} / {newmark_over_minimal_best:.2f}"))),
    Table("slabs2d", "slabs2d.csv", (
        ("slab", "Q{degree}, {n} x {n}"), ("DOFs", "{slab_dofs:.2g}"),
        ("factor (s), 1 / 2 ranks", "{r1[factor_s]:.2f} / {r2[factor_s]:.2f}"),
        ("a later slab (s), 1 / 2 ranks", "{r1[later_slab_s]:.3f} / {r2[later_slab_s]:.3f}"),
        ("MUMPS memory (MB), 1 rank; largest rank of 2",
         "{r1[mumps_mb_largest_rank]}; {r2[mumps_mb_largest_rank]}"),
        ("factor entries a DOF", "{r1[factor_entries_per_dof]:.0f}"),
    ), pivot=("degree", "n"), pivot_by="r{ranks}"),
    Table("parallel", "parallel.csv", (
        ("DOFs", "{dofs:.2g}"), ("1 rank", "{openblas-pthread-1[total_s]:.2f} s"),
        ("2 ranks", "{openblas-pthread-2[total_s]:.2f} s"),
        ("speed-up", "{openblas-pthread-2[speedup]:.2f}"),
        ("peak memory per rank (MB), 1 rank; 2 ranks",
         "{openblas-pthread-1[peak_rss_mb_per_rank]}; {openblas-pthread-2[peak_rss_mb_per_rank]}"),
        ("reference BLAS: 1 rank, 2 ranks (speed-up)",
         "{blas-1[total_s]:.2f} s, {blas-2[total_s]:.2f} s ({blas-2[speedup]:.2f})"),
    ), where={"solver": "mumps", "ordering": "auto"}, pivot=("nx",),
        pivot_by="{blas}-{ranks}", page="parallel.md"),
    Table("parallel-orderings", "parallel.csv", (
        ("DOFs", "{dofs:.2g}"), ("solver", "{solver}"), ("ordering", "{ordering}"),
        ("1 rank (s)", "{r1[total_s]:.2f}"), ("2 ranks (s)", "{r2[total_s]:.2f}"),
        ("peak memory, 1 rank (MB)", "{r1[peak_rss_mb_per_rank]}"), ("outcome", "{r1[outcome]}"),
    ), where={"blas": OPENBLAS}, pivot=("nx", "solver", "ordering"), pivot_by="r{ranks}",
        page="parallel.md"),
    precision("work-precision", "work_precision_table.csv"),
    points("work-precision-points", "work_precision_table.csv"),
    phases("work-precision-phases", "work_precision_phases.csv"),
    precision("membrane", "work_precision-membrane_table.csv"),
    phases("membrane-phases", "work_precision-membrane_phases.csv"),
    Table("xdmf", "xdmf.csv", (
        ("time levels", "{levels}"), ("positions", "{positions}"),
        ("series (s)", "{series_s:.3g}"), ("us a level and node", "{us_per_level_and_node}"),
        ("fitted exponent", "{fitted_exponent}"))),
    Table("xdmf-long", "xdmf_long.csv", (
        ("run", "`{run}`"), ("wall (s)", "{wall_s}"), ("solve (s)", "{solve_s}"),
        ("postprocess (s)", "{postprocess_s}"), ("with / without", "{with_over_without}"))),
    Table("tensor-step", "tensor_step.csv", (
        ("case", "{case}"), ("DOFs", "{dofs}"), ("steps", "{steps}"),
        ("PWR later element (ms)", "{pwr_later_element_ms:.3g}"),
        ("Gauss step (ms)", "{gauss_step_ms:.3g}"), ("PWR / Gauss", "{ratio:.2f}"),
        ("PWR set-up (s)", "{pwr_setup_s:.3f}"), ("Gauss set-up (s)", "{gauss_setup_s:.3f}")),
        scale={"_step_s": ("_step_ms", 1e3), "_element_s": ("_element_ms", 1e3)}),
]



def verdict(goal, ratio):
    """ "met (1.19)" from a goals row's True/False column ``goal`` and its median ``ratio``."""
    return lambda row: (f"{'met' if row[goal] == 'True' else 'not met'} "
                        f"({row[ratio]:.2f})")


def against(ratio):
    """A best PWR / baseline ratio of a pwr-tensor row; where the CSV has none, whether PWR
    or only the baseline missed the target."""
    def text(row):
        if row[ratio] is not None:
            return f"{row[ratio]:.2f}"
        return "-" if row["configuration"] is not None else "PWR (tensor) not reached"
    return text


# docs/benchmarks-tensor.md and docs/adaptive-slabs.md (issue 19's benchmarks)
SCALING_COLUMNS = (  # bench/scaling.py's rows, one table for each pair of caps
    ("dim", "{dim}D"), ("solver", "{solver}"), ("method", "{method}"), ("ranks", "{ranks}"),
    ("nx", "{nx}"), ("status", "{status}"), ("positions", "{positions}"),
    ("levels", "{time_levels}"), ("DOFs x levels", "{dofs}"),
    ("work s", "{work_s:.3g}", "-"), ("set-up s", "{setup_s:.3g}", "-"),
    ("first s", "{first_slab_s:.3g}", "-"), ("later s", "{later_slabs_s:.3g}", "-"),
    ("process s", "{wall_s:.3g}", "-"), ("peak MB (ru_maxrss)", "{peak_rss_mb:.4g}", "-"),
    ("error at T", "{error_final:.2g}", "-"), ("load", "{loadavg_1min}"),
)
TABLES += [
    Table("tensor-best", "tensor_precision_best.csv", (
        ("scenario", "{scenario}"), ("target", "{target}"), ("method", "{method}"),
        ("best configuration", "{configuration}", "not reached"),
        ("error", "{error_final:.2g}"), ("work s", "{work_s:.3g}"), ("mesh", "{mesh_s:.2g}"),
        ("assembly", "{assembly_s:.2g}"), ("set-up", "{setup_s:.2g}"),
        ("first", "{first_slab_s:.2g}"), ("later", "{later_slabs_s:.2g}"),
        ("post", "{postprocess_s:.2g}"), ("peak MB (ru_maxrss)", "{peak_rss_mb:.4g}"),
        ("best PWR / Newmark", "{best_pwr_over_newmark:.3g}", "-"),
        ("best PWR / GL", "{best_pwr_over_gauss:.3g}", "-"),
    ), page="benchmarks-tensor.md", missing=""),
    *(Table(f"scaling-{caps}", f"scaling-{caps}.csv", SCALING_COLUMNS,
            page="benchmarks-tensor.md", missing="")
      for caps in ("6gb-3min", "24gb-10min", "24gb-10min-amg")),
    Table("adaptive", "adaptive_table.csv", (
        ("scenario", "{scenario}"), ("target", "{target:.0e}"), ("method", "{method}"),
        ("fastest run at or below the target", "{fastest_config}"),
        ("its error at T", "{fastest_error:.2e}"), ("its DOF-levels", "{fastest_dof_levels:.2e}"),
        ("time (s)", "{fastest_s:.3f}"), ("peak RSS (MB)", "{fastest_peak_rss_mb:.0f}"),
        ("fewest DOF-levels there", "{fewest_dof_levels:.2e}"),
        ("uniform / adaptive: time, fewest DOF-levels",
         "{time_ratio_uniform_over_adaptive:.2f}, {dof_level_ratio_uniform_over_adaptive:.2f}"),
    ), page="adaptive-slabs.md", missing=""),
    Table("adaptive-margin", "adaptive_margin.csv", (
        ("case", "{case}"), ("run", "{method}"), ("margin B", "{margin}"),
        ("meshes after the first", "{remeshes}"),
        ("DOF-levels / uniform", "{dof_levels_over_uniform:.2f}"),
        ("error at T", "{error_at_t:.5e}"), ("from the uniform u at T", "{from_uniform:.1e}"),
        ("work / uniform", "{work_over_uniform:.2f}"), ("work (s)", "{work_s:.3f}"),
    ), page="adaptive-slabs.md"),
    Table("adaptive-cells", "adaptive_cells.csv", (
        ("case", "{case}"), ("mesh", "{cells}"), ("slabs", "{slabs}"),
        ("meshes after the first", "{remeshes}"), ("error at T", "{error_at_t:.3e}"),
        ("DOF-levels / uniform", "{dof_levels_over_uniform:.2f}"),
        ("work / uniform", "{work_s_over_uniform:.2f}"), ("work (s)", "{work_s:.2f}"),
        ("peak RSS / uniform", "{peak_rss_mb_over_uniform:.2f}"),
        ("peak RSS (MB)", "{peak_rss_mb:.0f}"),
    ), page="adaptive-slabs.md"),
]

TABLES += [
    Table("tensor-goals", "tensor_goals.csv", (
        ("scenario", "{scenario}"),
        ("goal 1: later element / GL step (<= 1)", "{goal1}"),
        ("goal 2: fixed cost / GL's (<= 1.2)", "{goal2}"),
    ), derive={"goal1": verdict("goal_later_per_level_s_met", "ratio_later_per_level_s"),
               "goal2": verdict("goal_fixed_s_met", "ratio_fixed_s")},
        page="benchmarks-tensor.md"),
    Table("tensor-goal3", "tensor_precision_best.csv", (
        ("scenario", "{scenario}"),
        ("1e-5: best PWR / best Newmark", "{t1e-05[newmark]}"),
        ("1e-5: best PWR / best GL", "{t1e-05[gauss]}"),
        ("1e-6: / Newmark", "{t1e-06[newmark]}"), ("1e-6: / GL", "{t1e-06[gauss]}"),
    ), where={"method": "pwr-tensor", "target": ("1e-05", "1e-06")}, pivot=("scenario",),
        pivot_by="t{target:.0e}", page="benchmarks-tensor.md",
        derive={"newmark": against("best_pwr_over_newmark"),
                "gauss": against("best_pwr_over_gauss")}),
]


def _alpha_columns(alphas=("1e-02", "1e-04", "1e-06", "1e-08", "1e-10")):
    """tp-iterations' columns: fewest-most iterations at each alpha."""
    return tuple((f"alpha {a}", f"{{a{a}[fewest]}}-{{a{a}[most]}}") for a in alphas)


TIME_PARALLEL = [  # docs/time-parallel.md (bench/time_parallel.py, issue 27)
    Table("tp-iterations", "time_parallel_iterations.csv", (
        ("space", "{dimension}D"), ("k", "{degree}"), ("variant", "{stabilization}"),
        ("h_t / plain limit", "{courant:g}"), *_alpha_columns(),
    ), where={"window": "64"}, pivot=("dimension", "degree", "stabilization", "courant"),
        pivot_by="a{alpha:.0e}", page="time-parallel.md"),
    Table("tp-shifted", "time_parallel_shifted.csv", (
        ("case", "{case}"), ("N", "{dofs}"), ("later element (ms)", "{later_solve_ms:.3g}"),
        ("complex mode (ms)", "{complex_mode_solve_ms:.3g}"),
        ("complex / later", "{complex_over_later:.2f}"),
        ("real mode (ms)", "{real_mode_solve_ms:.3g}"),
        ("residual an element (ms)", "{residual_per_element_ms:.3g}"),
        ("factors: later (s)", "{later_setup_s:.3g}"),
        ("factors: window of 8 (s)", "{window_setup_s:.3g}"),
        ("window / later", "{setup_over_later:.1f}"), ("pencil condition", "{condition:.3g}"),
    ), scale={"_s": ("_ms", 1e3)}, page="time-parallel.md"),
    Table("tp-wall", "time_parallel_wall.csv", (
        ("case", "{case}"), ("run", "{configuration}"), ("ranks", "{ranks}"),
        ("W", "{window}"), ("elements", "{elements}"), ("work (s)", "{work_s:.3g}"),
        ("window factors (s)", "{window_setup_s:.3g}"),
        ("window iterations (s)", "{window_solve_s:.3g}"),
        ("of which residual", "{window_residual_s:.3g}"),
        ("transform", "{window_transform_s:.3g}"),
        ("shifted solves", "{window_shifted_solves_s:.3g}"),
        ("peak MB (a rank)", "{peak_rss_mb:.0f}"),
    ), page="time-parallel.md"),
    Table("tp-network", "time_parallel_network.csv", (
        ("bytes", "{bytes}"), ("one way (us)", "{one_way_us:.3g}"),
    ), scale={"one_way_s": ("one_way_us", 1e6)}, page="time-parallel.md"),
    Table("tp-model-check", "time_parallel_model_check.csv", (
        ("run", "{configuration}"), ("N", "{dofs:.0f}"), ("model (s)", "{predicted_s:.3g}"),
        ("measured (s)", "{measured_s:.3g}"), ("model / measured", "{predicted_over_measured:.2f}"),
    ), page="time-parallel.md"),
    Table("tp-model", "time_parallel_model.csv", (
        ("ranks", "{ranks}"), ("best sequential stepper, in space (s)", "{best_sequential_s:.3g}"),
        ("windows, all in time (s)", "{time_parallel_s:.3g}"),
        ("speed-up, all in time", "{speedup_time_parallel:.3g}"),
        ("windows' best split: time x space", "{best_time_ranks} x {best_space_ranks}"),
        ("speed-up, windows' best split", "{speedup_best_split:.3g}"),
        ("speed-up, space alone", "{speedup_space_alone:.3g}"),
        ("all in time, factors left out", "{speedup_time_parallel_without_factors:.3g}"),
    ), page="time-parallel.md"),
    Table("tp-sizes", "time_parallel_sizes.csv", (
        ("case", "{case}"), ("ranks in time", "{time_ranks}"), ("W", "{window}"),
        ("elements a group", "{per_group}"), ("windows", "{windows}"),
        ("iterations an element (ms)", "{iterations_per_element_ms:.3g}"),
        ("factors (s)", "{factors_s:.3g}"), ("peak MB (a rank)", "{peak_rss_mb:.0f}"),
    ), scale={"iterations_per_element_s": ("iterations_per_element_ms", 1e3)},
        page="time-parallel.md"),
]
TABLES += TIME_PARALLEL


def main(argv=None):
    """Write the tables into their pages; ``--check``: only say which pages differ."""
    argv = sys.argv[1:] if argv is None else argv
    stale = []
    for path, (old, new) in pages(TABLES).items():
        if old != new:
            stale.append(path)
            if "--check" not in argv:
                path.write_text(new)
    for path in stale:
        print(("stale: " if "--check" in argv else "wrote ") + str(path), file=sys.stderr)
    return 1 if stale and "--check" in argv else 0


if __name__ == "__main__":
    sys.exit(main())
