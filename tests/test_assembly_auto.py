"""--assembly auto (issue 28): every combination where one path could run the problem runs
on that path, the others are one line naming the option at fault; ``assembly_reason``
says why and what the run is made on (dimension; uniform, graded or a mesh file's cells).

Most rows stop at the decision: ``app.cli.wave_run._run`` is replaced by one that hands back the
checked values, so each row costs the checks only (every check of a run is made before
``_run``). A few runs are made in full (at the end) to see that the path taken runs.
"""

import json

import numpy as np
import pytest

import app.cli.wave_run
from app.common.errors import InputError
from app.wave import execute
from tests.conftest import REPO, run_module
from tests.test_bad_input import checkpoint, nodal_csv
from tests.test_mesh_file import gmsh_cube, gmsh_rectangle

BOX = ["--length", 1, "--height", 1.8, "--depth", 0.7, "--nx", 2, "--ny", 2, "--nz", 2,
       "--elements", 10, "--t-end", 0.5]
LINE = ["--nx", 4, "--elements", 20, "--t-end", 1]
PLANE = ["--nx", 4, "--height", 1, "--ny", 2, "--elements", 20, "--t-end", 1]
ADAPT_1D = ["--nx", 8, "--adapt", "--slabs", 2, "--elements", 20, "--t-end", 1]
ADAPT_2D = ["--nx", 16, "--height", 1, "--ny", 16, "--adapt", "--slabs", 2, "--elements",
            40, "--t-end", 1]
PETSC = ["--petsc-option", "pc_factor_mat_ordering_type=nd"]
SEPARATES = "auto: the problem separates (the built-in wave form, coefficients constant " \
            "in t, the weak hand-off)"


class Decided(Exception):
    """Raised in place of the run: the checked values."""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("auto")
    return {"quads": gmsh_rectangle(folder / "quads.msh", nx=3, ny=2),
            "triangles": gmsh_rectangle(folder / "triangles.msh", size=0.5, triangles=True),
            "cube": gmsh_cube(folder / "cube.msh"), "folder": folder,
            "u0": nodal_csv(folder), "checkpoint": checkpoint(folder)}


def decide(argv, files, monkeypatch, forms=None):
    """The values of ``argv`` as checked for the run (``{name}`` in argv: a file above)."""
    def stop(values, *_):
        raise Decided(values)

    monkeypatch.setattr(app.cli.wave_run, "_run", stop)
    argv = [str(a).format(**{k: str(v) for k, v in files.items()}) for a in argv]
    with pytest.raises(Decided) as decided:
        execute(argv + ["--quiet"], forms=forms)
    return decided.value.args[0]


def own_forms(problem):
    return problem.default_forms()


# (argv, a script's own forms, path taken, its reason's start) -- before this issue each of
# the rows marked "was refused" exited 2 although the path given here runs it
TAKEN = [
    # the box: no space-time mesh, so the tensor path (was refused: "use --assembly tensor")
    (BOX, None, "tensor", f"{SEPARATES}; 3D, a uniform mesh in (x, y, z)"),
    (BOX + ["--slabs", 2], None, "tensor",  # was refused
     "auto: slabs asked (--slabs): the space-time slab solve, but the box (--depth) has no "
     "space-time mesh (DOLFINx has no 4D cells): the tensor path, element by element; 3D"),
    (BOX + ["--slab-length", 0.25], None, "tensor", "auto: slabs asked (--slab-length)"),
    # a mesh file that does not extrude, with slabs (was refused: "needs the space-time path")
    (["--mesh", "{triangles}", "--slabs", 2, "--elements", 10, "--t-end", 0.5], None,
     "tensor", "auto: slabs asked (--slabs): the space-time slab solve, but the mesh file "
               "(--mesh) '"),
    (["--mesh", "{cube}", "--slabs", 2, "--elements", 10, "--t-end", 0.5], None, "tensor",
     "auto: slabs asked"),
    # slabs or a mesh file of quadrilaterals with what only the semi-discrete system does
    # (each was refused: "needs the semi-discrete system" / "amg is for --assembly tensor")
    (LINE + ["--slabs", 2, "--energy", "{folder}/e.csv"], None, "tensor",
     "auto: slabs asked (--slabs): the space-time slab solve, but --energy needs the "
     "semi-discrete system: the tensor path, element by element; 1D, a uniform mesh in x"),
    (LINE + ["--slabs", 2, "--checkpoint", "{folder}/c1.json"], None, "tensor",
     "auto: slabs asked (--slabs): the space-time slab solve, but --checkpoint"),
    (["--elements", 20, "--t-end", 1, "--slabs", 2, "--u0-file", "{u0}"], None, "tensor",
     "auto: slabs asked (--slabs): the space-time slab solve, but --u0-file"),
    (["--elements", 20, "--t-end", 2, "--slabs", 2, "--restart", "{checkpoint}"], None,
     "tensor", "auto: slabs asked (--slabs): the space-time slab solve, but --restart"),
    (LINE + ["--slabs", 2, "--solver", "amg"], None, "tensor",
     "auto: slabs asked (--slabs): the space-time slab solve, but --solver amg"),
    (LINE + ["--slabs", 2, "--probe", 1, "--probe-csv", "{folder}/p.csv"], None, "tensor",
     "auto: slabs asked (--slabs): the space-time slab solve, but --probe"),
    (["--mesh", "{quads}", "--elements", 10, "--t-end", 0.5, "--energy", "{folder}/e.csv"],
     None, "tensor", "auto: a mesh file of quadrilaterals (--mesh), but --energy"),
    # --adapt in 1D with --petsc-option: the space-time slabs take it (was refused: "not
    # with --assembly tensor")
    (ADAPT_1D + PETSC, None, "spacetime",
     "--adapt, auto: --petsc-option (space-time slabs); 1D, graded meshes in x"),
    # unchanged: what separates takes the tensor path, what does not the space-time one
    (LINE, None, "tensor", f"{SEPARATES}; 1D, a uniform mesh in x"),
    (PLANE, None, "tensor", f"{SEPARATES}; 2D, a uniform mesh in (x, y)"),
    (LINE + ["--slabs", 2], None, "spacetime",
     "auto: slabs asked (--slabs): the space-time slab solve; 1D, a uniform mesh in x"),
    (PLANE + PETSC, None, "spacetime", "auto: --petsc-option; 2D, a uniform mesh in (x, y)"),
    (["--mesh", "{quads}", "--elements", 10, "--t-end", 0.5], None, "spacetime",
     "auto: a mesh file of quadrilaterals (--mesh); 2D, the quadrilateral cells of "),
    (["--mesh", "{triangles}", "--elements", 10, "--t-end", 0.5], None, "tensor",
     f"{SEPARATES}; 2D, the triangle cells of "),
    (["--mesh", "{cube}", "--elements", 10, "--t-end", 0.5], None, "tensor",
     f"{SEPARATES}; 3D, the tetrahedron cells of "),
    (LINE, own_forms, "spacetime", "auto: a script's own space-time forms; 1D"),
    # one element a slab: what the tensor path steps anyway (issue 31); an option of the
    # slabs' own, or longer slabs, keep the space-time slabs
    (LINE + ["--slabs", 20], None, "tensor",
     f"{SEPARATES}; one element a slab (--slabs = --elements)"),
    (LINE + ["--slabs", 20, "--handoff", "weak"], None, "spacetime", "auto: slabs asked"),
    (LINE + ["--slabs", 20, "--slab-rebuild"], None, "spacetime", "auto: slabs asked"),
    (LINE + ["--slabs", 10], None, "spacetime", "auto: slabs asked (--slabs)"),
    (ADAPT_1D, None, "tensor", "--adapt (the tensor path); 1D, graded meshes in x"),
    (ADAPT_2D, None, "tensor",
     "--adapt (the tensor path); 2D, graded quadrilateral meshes in (x, y)"),
    (ADAPT_2D + ["--adapt-cells", "triangle"], None, "tensor",
     "--adapt (the tensor path); 2D, graded triangle meshes in (x, y)"),
    (BOX + ["--adapt", "--slabs", 2], None, "tensor",
     "--adapt (the tensor path); 3D, graded hexahedral meshes in (x, y, z)"),
    (LINE + ["--assembly", "tensor"], None, "tensor",
     "asked for (--assembly tensor); 1D, a uniform mesh in x"),
    (BOX + ["--assembly", "tensor"], None, "tensor",
     "asked for (--assembly tensor); 3D, a uniform mesh in (x, y, z)"),
    (PLANE + ["--assembly", "spacetime"], None, "spacetime",
     "asked for (--assembly spacetime); 2D, a uniform mesh in (x, y)"),
]


@pytest.mark.parametrize("argv, forms, assembly, reason", TAKEN)
def test_auto_takes_the_path_that_runs_it(argv, forms, assembly, reason, files, monkeypatch):
    values = decide(argv, files, monkeypatch, forms)
    assert values["assembly"] == assembly
    assert values["assembly_reason"].startswith(reason), values["assembly_reason"]


# (argv, a script's own forms, the option named, words of the one line): neither path
# runs them; the line names the option that needs the space-time path and the part of the
# run that needs the tensor path
REFUSED = [
    (BOX + PETSC, None, "petsc_option", "the box (--depth) has no space-time mesh"),
    (BOX + ["--slabs", 2, "--handoff", "residual"], None, "handoff", "the box (--depth)"),
    (BOX, own_forms, "assembly", "a script's own space-time forms"),
    (["--mesh", "{triangles}", "--elements", 10, "--t-end", 0.5, "--xdmf",
      "{folder}/u.xdmf"], None, "xdmf", "triangle cells, which the space-time path does not"),
    (["--mesh", "{triangles}", "--elements", 10, "--t-end", 0.5] + PETSC, None,
     "petsc_option", "triangle cells"),
    (LINE + PETSC + ["--energy", "{folder}/e.csv"], None, "petsc_option", "--energy needs"),
    (LINE + ["--slabs", 2, "--handoff", "residual", "--checkpoint", "{folder}/c.json"],
     None, "handoff", "--checkpoint needs"),
    (LINE + PETSC + ["--solver", "amg"], None, "petsc_option", "--solver amg"),
    (ADAPT_2D + PETSC, None, "petsc_option", "--adapt beyond 1D is made on the tensor path"),
    # --adapt in 1D: the space-time slabs' own refusals (not the tensor path's, which
    # pointed at --assembly spacetime, where the run is refused as well)
    (ADAPT_1D + ["--handoff", "residual"], None, "adapt", "drop --handoff"),
    (ADAPT_1D, own_forms, "adapt", "runs the built-in wave form only"),
    # asked for: the one path refuses (unchanged)
    (BOX + ["--assembly", "spacetime"], None, "depth", "use --assembly auto or tensor"),
    (LINE + PETSC + ["--assembly", "tensor"], None, "petsc_option", "not with --assembly"),
]


@pytest.mark.parametrize("argv, forms, key, words", REFUSED)
def test_auto_refuses_what_no_path_runs_naming_the_option(argv, forms, key, words, files,
                                                         monkeypatch):
    with pytest.raises(InputError) as refused:
        decide(argv, files, monkeypatch, forms)
    line = refused.value.as_option()
    assert refused.value.key == key and "\n" not in line, line
    assert words in line, line
    if refused.value.key not in ("adapt", "depth") and "--assembly" not in argv:
        assert "needs the space-time path" in line and "no path runs both" in line, line


def test_the_box_of_the_issue_runs_on_the_tensor_path_by_default(tmp_path):
    """The command of issue 28 (its time axis shortened): exit 0, the tensor path, and why."""
    out = tmp_path / "r.json"
    done = run_module("app.wave", "--length", 1, "--height", 1.8, "--depth", 0.7, "--nx", 4,
                      "--ny", 7, "--nz", 3, "--degree", 2, "--elements", 10, "--t-end", 0.5,
                      "--quiet", "--json", out, cwd=REPO)
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    assert report["assembly"] == "tensor"
    assert report["assembly_reason"] == f"{SEPARATES}; 3D, a uniform mesh in (x, y, z)"


def test_a_box_the_tensor_path_cannot_take_is_one_line_naming_the_option(tmp_path):
    done = run_module("app.wave", *BOX, "--petsc-option", "pc_factor_mat_ordering_type=nd",
                      "--json", tmp_path / "r.json", cwd=REPO)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "error: --petsc-option: needs the space-time path" in lines[0], lines[0]
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("argv", [
    BOX + ["--slabs", 2],
    ["--mesh", "{triangles}", "--slabs", 2, "--elements", 10, "--t-end", 0.5],
    LINE + ["--slabs", 2, "--energy", "{folder}/e.csv"],
])
def test_the_path_auto_now_takes_runs(argv, files, tmp_path):
    """Slabs on the tensor path give the numbers of the run without slabs (same elements)."""
    argv = [str(a).format(**{k: str(v) for k, v in files.items()}) for a in argv]
    slabs = execute(argv + ["--quiet", "--overwrite"])[1]
    cut = argv.index("--slabs")
    whole = execute(argv[:cut] + argv[cut + 2:] + ["--quiet", "--overwrite"])[1]
    assert slabs.report["assembly"] == "tensor" == whole.report["assembly"]
    assert np.abs(slabs.u_final[0] - whole.u_final[0]).max() <= \
        1e-9 * max(np.abs(whole.u_final[0]).max(), 1e-300)
