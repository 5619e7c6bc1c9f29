"""The layout: app/ in layer packages, every import downward, no cycle, small modules.

Every import in app/, forms/, meshes/ and bench/ counts, at any depth of a package and of
its code (the ones inside functions too). A module may import its own package and the
floors below it; packages on one floor do not import each other; meshes/ and forms/ take
nothing from app/ but the error type and the release shims. An import inside a function
must pay for itself: it defers a heavy library (DOLFINx, UFL, FFCx, PETSc, MPI,
Matplotlib, Gmsh, h5py, SciPy) that the module's own header does not load, and says so in
a comment, or it takes a name that only one DOLFINx release has (a "release" comment).
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

PACKAGES = ("app", "forms", "meshes", "bench")
# bottom to top; the packages of one floor side by side
FLOORS = [
    ("common", {"app.common"}),
    ("meshes", {"meshes"}),
    ("forms", {"forms"}),
    ("inputs and algebra", {"app.inputs", "app.algebra"}),
    ("io", {"app.io"}),
    ("problems", {"app.problems"}),
    ("engines and checks", {"app.spacetime", "app.baselines", "app.checks"}),
    ("tensor", {"app.tensor"}),
    ("adapt", {"app.adapt"}),
    ("cli", {"app.cli"}),
    ("doors", {"app"}),
    ("benchmarks", {"bench"}),
]
MESHES_AND_FORMS_MAY_USE = {"app.common.errors", "app.common.compat"}
# what adds a tenth of a second or more to the start-up (measured in docs/development.md,
# "Imports inside functions"); numpy every module pays
HEAVY = ("dolfinx", "ufl", "ffcx", "petsc4py", "mpi4py.MPI", "matplotlib", "gmsh", "h5py",
         "scipy")
ALSO_LOADS = {"dolfinx": {"ufl", "mpi4py.MPI"}, "ffcx": {"ufl"}}  # in both releases
DOORS = {"app.wave", "app.oscillator", "app.figures", "app.integrator"}


def modules():
    """Every module of the packages, by dotted name, with its path (__init__ included)."""
    found = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def import_nodes(tree):
    """(node, inside a function) for every import statement of a module."""
    return [(node, inside) for node, inside, _ in import_runs(tree)]


def import_runs(tree):
    """(node, inside a function, first line of its run) for every import statement: a run
    is the consecutive import statements of one block, which one comment may explain."""
    found = []

    def walk(node, inside):
        for field in ("body", "orelse", "finalbody", "handlers"):
            run_start = None
            for child in getattr(node, field, ()):
                if isinstance(child, (ast.Import, ast.ImportFrom)):
                    run_start = run_start or child.lineno
                    found.append((child, inside, run_start))
                else:
                    run_start = None
                    walk(child, inside or isinstance(child, (ast.FunctionDef,
                                                             ast.AsyncFunctionDef)))

    walk(tree, False)
    return found


def imported_names(node):
    """The dotted names an import statement may load."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.module is None or node.level:
        return []
    # "from app import wave" imports app.wave; "from app.x import y" imports app.x
    return [f"{node.module}.{alias.name}" for alias in node.names] + [node.module]


def imports_of(path, known, inside=None):
    """The project modules a file imports (only those inside functions if inside=True)."""
    targets = set()
    for node, in_function in import_nodes(ast.parse(path.read_text())):
        if inside is None or inside == in_function:
            targets |= modules_imported(node, known)
    return targets


def modules_imported(node, known):
    """The project modules an import statement loads: "from app.x import y" loads the
    module app.x.y if there is one, else app.x."""
    if isinstance(node, ast.Import):
        return {alias.name for alias in node.names if alias.name in known}
    if node.module is None or node.level:
        return set()
    found = {f"{node.module}.{alias.name}" for alias in node.names} & set(known)
    if len(found) < len(node.names) and node.module in known:
        found.add(node.module)
    return found


def package_of(name, known):
    """The package a module belongs to: its own name if it is one, else its parent."""
    is_package = known[name].name == "__init__.py"
    return name if is_package else name.rpartition(".")[0]


def floor_of(name, known):
    package = package_of(name, known)
    while package:
        for index, (_, members) in enumerate(FLOORS):
            if package in members:
                return index, package
        package = package.rpartition(".")[0]
    return None, None


def graph():
    known = modules()
    return {name: imports_of(path, known) for name, path in known.items()}


def test_every_module_has_a_floor():
    known = modules()
    assert [name for name in known if floor_of(name, known)[0] is None] == []


def test_imports_go_downward_only():
    known = modules()
    wrong = [f"{source} ({FLOORS[floor_of(source, known)[0]][0]}) imports {target} "
             f"({FLOORS[floor_of(target, known)[0]][0]})"
             for source, targets in graph().items() for target in sorted(targets)
             if floor_of(target, known)[0] > floor_of(source, known)[0]]
    assert wrong == []


def test_packages_of_one_floor_do_not_import_each_other():
    known = modules()
    wrong = [f"{source} imports {target}"
             for source, targets in graph().items() for target in sorted(targets)
             if floor_of(target, known)[0] == floor_of(source, known)[0]
             and floor_of(target, known)[1] != floor_of(source, known)[1]]
    assert wrong == []


def test_meshes_and_forms_use_only_the_foundation_of_app():
    wrong = [f"{source} imports {target}" for source, targets in graph().items()
             if source.split(".")[0] in ("meshes", "forms") for target in sorted(targets)
             if target.startswith("app.") and target not in MESHES_AND_FORMS_MAY_USE]
    assert wrong == []


def find_cycle(edges):
    """One import cycle as a list of modules, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for target in sorted(edges.get(node, ())):
            if state.get(target) == "open":
                return stack[stack.index(target):] + [target]
            if target not in state:
                cycle = visit(target)
                if cycle:
                    return cycle
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(edges):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_no_import_cycles():
    assert find_cycle(graph()) is None


def floors_high(edges):
    """The length of the longest import chain, in modules."""
    height = {}

    def climb(node):
        if node not in height:
            height[node] = 1 + max((climb(target) for target in edges.get(node, ())),
                                   default=0)
        return height[node]

    return max(climb(node) for node in edges)


def test_app_stands_at_most_ten_floors_high():
    edges = {source: {target for target in targets if target.startswith("app")}
             for source, targets in graph().items() if source.startswith("app")}
    assert floors_high(edges) <= 10


def test_the_checks_can_fail():
    """A planted cycle, an upward import and a chain are found."""
    edges = {"app.wave": {"app.slabs"}, "app.slabs": {"app.grid", "app.wave"}, "app.grid": set()}
    assert find_cycle(edges) == ["app.slabs", "app.wave", "app.slabs"]
    assert floors_high({"a": {"b"}, "b": {"c"}, "c": set(), "d": {"c"}}) == 3
    assert imports_of(Path(__file__), {"tests.conftest": None}) == {"tests.conftest"}
    known = modules()
    assert floor_of("app.cli.wave_run", known)[0] > floor_of("app.tensor.tensor", known)[0]
    assert floor_of("app.spacetime.slabs", known)[0] == floor_of("app.checks.guards", known)[0]


def heavy_libraries(imported):
    """The heavy libraries that importing a dotted name loads."""
    found = {lib for lib in HEAVY if imported == lib or imported.startswith(lib + ".")}
    return found.union(*(ALSO_LOADS.get(lib, set()) for lib in found))


def heavy_loads(known):
    """The heavy libraries each module loads when it is imported (its header, transitively)."""
    header = {}
    for name, path in known.items():
        loads, targets = set(), set()
        for node, inside in import_nodes(ast.parse(path.read_text())):
            if inside:
                continue
            for imported in imported_names(node):
                loads |= heavy_libraries(imported)
                if imported in known:
                    targets.add(imported)
        header[name] = (loads, targets - {name})
    done = {}

    def closure(name, seen=()):
        if name not in done:
            loads, targets = header[name]
            for target in targets:
                if target not in seen:
                    loads = loads | closure(target, seen + (name,))
            done[name] = loads
        return done[name]

    return {name: closure(name) for name in known}


def deferred_imports_without_a_cost():
    """Imports inside functions that load nothing heavy the module has not loaded already,
    or that do not say in a comment what they defer."""
    known = modules()
    loads = heavy_loads(known)
    wrong = []
    for name, path in known.items():
        if name.startswith("bench"):
            continue  # the benchmarks' programs: a start-up cost is theirs to pay
        lines = path.read_text().splitlines()
        for node, inside, run_start in import_runs(ast.parse("\n".join(lines))):
            if not inside:
                continue
            adds = set()
            for imported in imported_names(node):
                adds |= heavy_libraries(imported)
                if imported in known:
                    adds |= loads[imported]
            said = " ".join(lines[run_start - 2:node.end_lineno])
            # "release": a name that one DOLFINx release has and the other has not
            if "release" not in said and (not adds - loads[name] or "deferred" not in said):
                wrong.append(f"{name}:{node.lineno}")
    return wrong


def test_imports_inside_functions_defer_a_heavy_library():
    assert deferred_imports_without_a_cost() == []


@pytest.mark.parametrize("door", ["app.wave", "app.oscillator", "app.figures"])
def test_command_doors_load_no_heavy_library(door):
    """--help and an option error answer before DOLFINx, MPI or h5py start: the doors' header
    imports load none of them, read from the code and seen in a fresh interpreter."""
    assert heavy_loads(modules())[door] == set()
    code = f"import sys, {door}\nprint([m for m in {HEAVY!r} if m in sys.modules])"
    found = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                           text=True, timeout=120, env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert found.returncode == 0, found.stderr
    assert found.stdout.split("\n")[-2] == "[]"


@pytest.mark.parametrize("name", sorted(name for name in modules() if not name.startswith("bench")))
def test_modules_stay_small(name):
    """At most 400 lines; at least 30 unless a door or a package's docstring."""
    lines = len(modules()[name].read_text().splitlines())
    assert lines <= 400
    if name.startswith("app.") and name not in DOORS and modules()[name].name != "__init__.py":
        assert lines >= 30


def test_packages_say_what_they_may_import_and_export_nothing():
    for name, path in modules().items():
        if path.name == "__init__.py" and name.startswith("app."):
            tree = ast.parse(path.read_text())
            assert "may import" in (ast.get_docstring(tree) or "").lower(), name
            assert len(tree.body) == 1, name  # the docstring alone


def test_long_functions_say_why():
    """A function over 60 lines gives its reason in its docstring ("Long because ...")."""
    unexplained = []
    for name, path in modules().items():
        if name.startswith("bench"):
            continue  # the benchmarks' programs
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno >= 60 \
                    and "Long because" not in (ast.get_docstring(node) or ""):
                unexplained.append(f"{name}.{node.name}")
    assert unexplained == []
