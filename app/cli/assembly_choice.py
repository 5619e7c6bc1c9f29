"""Which path a wave run takes (``--assembly auto``, ``tensor``, ``spacetime``) and why,
and the one-line refusal of a run that no path can take.

``auto`` takes the tensor path (app/tensor/tensor_wave.py) wherever the problem separates and
nothing asks for the space-time path (app/spacetime/whole_domain.py, app/spacetime/slabs.py),
and the space-time path where only it runs the run; the report's ``assembly_reason`` says which
condition decided, and the run's dimension and mesh.
"""

from app.adapt.adapt_triangles import check_triangle_blocks
from app.common.errors import InputError
from app.problems.spatial_mesh import file_mesh, has_spacetime_mesh, space_dimension
from app.problems.wave_problem import WaveProblem

__all__ = ["check_adapt", "check_tensor"]


def _conditions(values, custom_forms, problem) -> list:
    """(holds, option key, why the space-time path, what --assembly tensor is told) of each
    condition under which the problem does not separate in the tensor path's way (a
    refusal of None: the tensor path runs it too, auto only prefers the space-time path)."""
    in_slabs = next((key for key in ("slabs", "slab_length") if values[key] is not None), None)
    return [
        (values["method"] != "pwr", "method", f"--method {values['method']} (not PWR)",
         "--assembly is for --method pwr"),
        (custom_forms, "assembly", "a script's own space-time forms",
         "tensor needs the built-in wave form: a script's own forms run on --assembly "
         "spacetime"),
        (problem not in (None, WaveProblem), "assembly", "a script's own problem",
         "tensor runs the scalar wave only: use --assembly spacetime"),
        (values["mesh"] is not None and has_spacetime_mesh(values), "mesh",
         "a mesh file of quadrilaterals (--mesh)", None),
        (values["mesh"] is not None and any(values[key] for key in ("xdmf", "vtx")),
         "xdmf" if values["xdmf"] else "vtx", "a mesh file's XDMF or VTX",
         "--assembly tensor writes no XDMF or VTX on a mesh file yet: use --assembly "
         "spacetime (quadrilaterals) or drop them"),
        (values["handoff"] != "weak", "handoff", f"--handoff {values['handoff']}",
         "--assembly tensor hands off weakly: drop --handoff or use --assembly spacetime"),
        (bool(values["petsc_option"]), "petsc_option", "--petsc-option",
         "not with --assembly tensor"),
        (in_slabs is not None and not values.get("adapt") and not one_element_slabs(values),
         in_slabs or "slabs",
         f"slabs asked (--{(in_slabs or '').replace('_', '-')}): the space-time slab solve",
         None),
    ]


def one_element_slabs(values) -> bool:
    """Whether --slabs asks for one time element a slab, and no option of the space-time
    slabs' own (--handoff, --slab-rebuild, --slab-dt-first, --slab-dt-last): what the
    tensor path steps anyway, to the same numbers, so auto takes it."""
    own = ("handoff", "slab_rebuild", "slab_dt_first", "slab_dt_last")
    return values["slabs"] is not None and values["slabs"] == values["elements"] and \
        not any(key in values.on_command_line or values[key] not in (None, False, "weak")
                for key in own)


def _tensor_only(values) -> tuple | None:
    """(option key, why) of the first part of a PWR run that only the tensor path runs: a
    domain without a space-time mesh (the box, a mesh file that does not extrude, --adapt's
    triangles) or an output, input or solver of the semi-discrete system; None if the
    space-time path could run it."""
    in_slabs = values["slabs"] is not None or values["slab_length"] is not None
    if values["mesh"] is not None and not has_spacetime_mesh(values):
        return "mesh", f"the mesh file (--mesh) {values['mesh']!r} has " \
                       f"{file_mesh(values).cell} cells, which the space-time path does not " \
                       "extrude (quadrilaterals only)"
    if values["mesh"] is None and values["depth"] is not None:
        return "depth", "the box (--depth) has no space-time mesh (DOLFINx has no 4D cells)"
    if values.get("adapt") and values["height"] is not None:
        return "adapt", "--adapt beyond 1D is made on the tensor path only (its graded " \
                        "meshes are the fine grid's algebra, or triangles)"
    for key in ("energy", "checkpoint", "restart", "u0_file", "v0_file"):
        if values[key]:
            return key, f"--{key.replace('_', '-')} needs the semi-discrete system"
    if values["solver"] == "amg":
        return "solver", "--solver amg solves the semi-discrete system"
    if values["probe"] and in_slabs:
        return "probe", "--probe is not written on the space-time path in slabs"
    return None


def run_shape(values) -> str:
    """What the run is made on, for ``assembly_reason``: its dimension and its spatial
    mesh (uniform, graded by --adapt, or a mesh file's cells)."""
    dimension = space_dimension(values)
    if values["mesh"] is not None:
        return f"{dimension}D, the {file_mesh(values).cell} cells of {values['mesh']}"
    names = "x" if dimension == 1 else f"({', '.join('xyz'[:dimension])})"
    if values.get("adapt"):
        cells = {1: "", 2: f"{values.get('adapt_cells') or 'quadrilateral'} ", 3: "hexahedral "}
        return f"{dimension}D, graded {cells[dimension]}meshes in {names}"
    return f"{dimension}D, a uniform mesh in {names}"


SEPARATES = "the problem separates (the built-in wave form, coefficients constant in t, the " \
            "weak hand-off)"


def check_tensor(values, custom_forms=False, problem=None) -> None:
    """Decide the path (``values["assembly"]``: tensor or spacetime) and why
    (``values["assembly_reason"]``, ending in what the run is made on: :func:`run_shape`).

    ``auto`` takes the tensor path unless a condition of :func:`_conditions` holds, then
    the space-time path, unless a part of the run only the tensor path runs
    (:func:`_tensor_only`: the box, a mesh file of triangles, --energy, ...): then the
    tensor path where it runs the condition (slabs, a mesh file of quadrilaterals), else
    one line naming the condition's option and the part that needs the tensor path. With
    --adapt auto takes the tensor path, the space-time slabs (1D) only for a condition
    the tensor path refuses. ``tensor`` where a condition holds is refused (one line naming
    the option), except slabs, which the tensor path steps element by element to the same
    numbers. A baseline (``--method newmark|gauss``) with a script's own forms or problem
    is refused: it would solve the built-in wave instead."""
    asked = values["assembly"]
    if values["method"] != "pwr" and (custom_forms or problem not in (None, WaveProblem)):
        raise InputError("method", f"--method {values['method']} steps the built-in scalar "
                                   "wave: a script's own forms or problem run on --method pwr")
    if values.get("adapt"):
        check_adapt(values, custom_forms, problem)
    if values["method"] != "pwr":
        if asked == "tensor":
            raise InputError("method", "--assembly is for --method pwr")
        values["assembly"], values["assembly_reason"] = "spacetime", \
            f"auto: --method {values['method']} (not PWR)"
        return
    held = [(key, reason, refusal) for holds, key, reason, refusal
            in _conditions(values, custom_forms, problem) if holds]
    if asked == "spacetime":
        _decide(values, "spacetime", "--adapt --assembly spacetime (space-time slabs)"
                if values.get("adapt") else "asked for (--assembly spacetime)")
        return
    if asked == "tensor":
        refused = next(((key, refusal) for key, _, refusal in held if refusal), None)
        if refused is not None:
            raise InputError(*refused)
        _decide(values, "tensor", "asked for (--assembly tensor)")
        return
    _choose_for_auto(values, held, custom_forms, problem)


def _choose_for_auto(values, held, custom_forms, problem) -> None:
    """``auto``'s choice, given the conditions that hold (``held``: key, reason, refusal)."""
    hard = next(((key, reason) for key, reason, refusal in held if refusal), None)
    only = _tensor_only(values)
    if values.get("adapt"):  # auto: the tensor path unless it refuses a condition
        if hard is None:
            _decide(values, "tensor", "--adapt (the tensor path)")
        elif only is None:
            values["assembly"] = "spacetime"
            check_adapt(values, custom_forms, problem)  # what the space-time slabs refuse
            _decide(values, "spacetime", f"--adapt, auto: {hard[1]} (space-time slabs)")
        else:
            _refuse_both(hard, only)
        return
    if not held:
        _decide(values, "tensor", f"auto: {SEPARATES}" + (
            "; one element a slab (--slabs = --elements), as the tensor path steps anyway"
            if one_element_slabs(values) else ""))
    elif only is None:
        _decide(values, "spacetime", f"auto: {held[0][1]}")
    elif hard is None:
        _decide(values, "tensor", f"auto: {held[0][1]}, but {only[1]}: the tensor path, "
                                  "element by element")
    else:
        _refuse_both(hard, only)


def _decide(values, assembly, reason) -> None:
    """Set the path and the reason, which ends in what the run is made on."""
    values["assembly"], values["assembly_reason"] = assembly, f"{reason}; {run_shape(values)}"


def _refuse_both(hard, only) -> None:
    """One line naming the option that needs the space-time path (``hard``: key, reason)
    and the part of the run (``only``) that needs the tensor path."""
    said = "" if hard[1] == f"--{hard[0].replace('_', '-')}" else f" ({hard[1]})"
    raise InputError(hard[0], f"needs the space-time path{said}, but {only[1]}: no path "
                              "runs both; drop one")


# the rectangle's graded meshes unless --adapt-cells says (docs/adaptive-slabs.md,
# "Quadrilaterals or triangles")
PLANAR_CELLS = "quadrilateral"


def check_adapt(values, custom_forms=False, problem=None) -> None:
    """Refuse --adapt where it cannot run: on a mesh file, without slabs, with another
    method or VTX, beyond 1D on the space-time path; --adapt-cells off the rectangle; on
    triangles blocks that do not refine into the fine grid or an L2 transfer; on the
    space-time path a script's own forms or problem or a hand-off other than the weak one.
    Settle the rectangle's cells (``--adapt-cells``, :data:`PLANAR_CELLS` unless asked)
    and the transfer (``--adapt-transfer``: L2 projection, interpolation on triangles
    unless asked)."""
    spacetime = values["assembly"] == "spacetime"
    planar = values["height"] is not None and values["depth"] is None and \
        values["mesh"] is None
    if values.get("adapt_cells") is not None and (not planar or spacetime):
        raise InputError("adapt_cells", "is for the rectangle (2D) on the tensor path: the "
                                        "interval's and the box's graded meshes are of their "
                                        "own cells")
    if planar and values.get("adapt_cells") is None:
        values["adapt_cells"] = PLANAR_CELLS
    triangles = planar and values["adapt_cells"] == "triangle"
    blocks = check_triangle_blocks(values) if triangles else None
    if values["adapt_transfer"] is None:
        values["adapt_transfer"] = "interpolate" if triangles else "project"
    refusals = [
        (values["mesh"] is not None,
         "graded meshes are made on the interval, the rectangle and the box only: drop "
         "--mesh"),
        (triangles and values["adapt_transfer"] == "project",
         "on triangles u and v move between meshes by interpolation: drop --adapt-transfer "
         "project (or use --adapt-cells quadrilateral)"),
        (blocks is not None, blocks),
        (values["height"] is not None and spacetime,
         "beyond 1D the graded meshes run on the tensor path only: drop --assembly "
         "spacetime"),
        (values["slabs"] is None and values["slab_length"] is None,
         "needs --slabs or --slab-length (a mesh per slab)"),
        (values["method"] != "pwr", f"is for --method pwr, not {values['method']}"),
        (spacetime and (custom_forms or problem not in (None, WaveProblem)),
         "runs the built-in wave form only"),
        (spacetime and values["handoff"] != "weak", "hands off weakly between meshes: drop "
                                                    "--handoff"),
        (bool(values["vtx"]), "writes no VTX field (a mesh per slab): drop --vtx"),
    ]
    for holds, message in refusals:
        if holds:
            raise InputError("adapt", message)
