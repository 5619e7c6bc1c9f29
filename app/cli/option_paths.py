"""Which path of ``python -m app.wave`` honours which option: one table, and the refusal of
an option that the run's path would ignore.

A run takes one path (:func:`run_path`, once ``--assembly`` is decided). An option listed
in :data:`HONOURED_BY` is used by the paths named there and no other; an option not listed
is used by every path. Given on the command line (or through ``solve``) to a path that
does not use it, it is refused before any work, in one line naming the option and the
paths that would take it: an ignored option would otherwise give the answer of a run the
user did not ask for, with exit 0. A scene's keys describe a problem and may hold a PWR
parameter that a baseline run of the same scene does not need: those are not refused.
docs/cli.md's table of options by path is written from this table (:func:`markdown_table`).
"""

from app.common.errors import InputError
from app.problems.spatial_mesh import space_dimension

__all__ = ["HONOURED_BY", "IN_DIMENSIONS", "PATHS", "check_honoured", "markdown_table",
           "run_path"]

PATHS = {  # each path: what the user asks for to take it
    "spacetime": "the whole-domain space-time solve (--assembly spacetime)",
    "slabs": "space-time slabs (--assembly spacetime --slabs N)",
    "tensor": "the tensor path without --adapt (--assembly tensor, auto's default)",
    "adapt-tensor": "--adapt on the tensor path",
    "adapt-spacetime": "--adapt on space-time slabs (--assembly spacetime, 1D)",
    "newmark": "--method newmark",
    "gauss": "--method gauss",
}
PWR = ("spacetime", "slabs", "tensor", "adapt-tensor", "adapt-spacetime")
ADAPT = ("adapt-tensor", "adapt-spacetime")
STEPPED = ("tensor", "newmark", "gauss")  # the paths with a semi-discrete state at each level
DIRECT = ("mumps", "superlu_dist", "petsc")  # --solver choices with no tolerance

HONOURED_BY = {
    "eps": PWR,
    "petsc_option": ("spacetime", "slabs", "adapt-spacetime"),
    "solver_rtol": ("tensor", "adapt-tensor", "newmark", "gauss"),  # and --solver amg
    "handoff": ("slabs", "adapt-spacetime"),
    "slab_rebuild": ("slabs", "adapt-spacetime"),
    "adapt_coarse": ADAPT,
    "adapt_threshold": ADAPT,
    "adapt_margin": ADAPT,
    "adapt_every": ADAPT,
    "adapt_transfer": ADAPT,
    "adapt_cells": ("adapt-tensor",),
    "newmark_beta": ("newmark",),
    "newmark_gamma": ("newmark",),
    "stages": ("gauss",),
    "probe": ("spacetime",) + STEPPED,
    "probe_csv": ("spacetime",) + STEPPED,
    "energy": STEPPED,
    "checkpoint": STEPPED,
    "restart": STEPPED,
    "u0_file": STEPPED,
    "v0_file": STEPPED,
    "window": ("tensor",),
    "alpha_circulant": ("tensor",),
    "time_rtol": ("tensor",),
    "time_ranks": ("tensor",),
    "window_solver": ("tensor",),
}
IN_DIMENSIONS = {"xdmf": (1, 2), "plot": (1, 2)}  # the space dimensions an output is drawn in


def run_path(values) -> str:
    """The key in :data:`PATHS` of the path the run takes (after ``--assembly`` is decided)."""
    if values["method"] != "pwr":
        return values["method"]
    engine = "tensor" if values["assembly"] == "tensor" else "spacetime"
    if values.get("adapt"):
        return f"adapt-{engine}"
    if engine == "spacetime" and (values["slabs"] is not None
                                  or values["slab_length"] is not None):
        return "slabs"
    return engine


def _flag(key) -> str:
    return "--" + key.replace("_", "-")


def _takers(paths) -> str:
    """The paths that use an option, as the user asks for them."""
    named = {PWR: "--method pwr", ADAPT: "--adapt"}
    return named.get(tuple(paths)) or "; ".join(PATHS[path] for path in paths)


def check_honoured(values, asked) -> None:
    """Refuse each option in ``asked`` (the keys given on the command line) that the run's
    path, or its space dimension, does not use."""
    path = run_path(values)
    for key in sorted(asked):
        paths = HONOURED_BY.get(key, PATHS)
        if path not in paths:
            raise InputError(key, f"is not used by {PATHS[path]}: it is for {_takers(paths)}")
        if key == "solver_rtol" and values["solver"] in DIRECT:
            raise InputError(key, f"is the tolerance of --solver amg; --solver "
                                  f"{values['solver']} is direct and has none")
        dimension = space_dimension(values)
        if dimension not in IN_DIMENSIONS.get(key, (dimension,)):
            raise InputError(key, f"is written in 1D and 2D only, not on this {dimension}D "
                                  "domain")


def markdown_table() -> str:
    """docs/cli.md's table: one row per option that not every path uses, a column a path,
    then the outputs limited to some space dimensions."""
    columns = list(PATHS)
    lines = ["| option | " + " | ".join(columns) + " |",
             "|---|" + "---|" * len(columns)]
    for key, paths in HONOURED_BY.items():
        marks = ["yes" if column in paths else "" for column in columns]
        lines.append(f"| `{_flag(key)}` | " + " | ".join(marks) + " |")
    for dims in sorted(set(IN_DIMENSIONS.values())):
        keys = [f"`{_flag(key)}`" for key, its in IN_DIMENSIONS.items() if its == dims]
        lines += ["", f"{' and '.join(keys)}: in {' and '.join(f'{d}D' for d in dims)} only."]
    return "\n".join(lines) + "\n"
