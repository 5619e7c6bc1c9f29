"""The layout: modules import downward only, with no cycle, and stay small.

Every import in app/, forms/ and meshes/ counts, the ones inside functions too. A module
may import its own layer and the layers below it; meshes/ and forms/ may take nothing
from app/ but the error type and the release shims.
"""

import ast
from pathlib import Path

import pytest

from tests.conftest import REPO

PACKAGES = ("app", "forms", "meshes")
# bottom to top
LAYERS = [
    ("foundation", {"app.errors", "app.compat", "app.expression_tree", "app.expressions",
                    "app.interrupts",
                    "app.option_values", "app.options", "app.timing", "app.launch"}),
    ("meshes and forms", {"meshes.*", "forms.*"}),
    ("PWR algebra", {"app.columns", "app.penalty", "app.system", "app.solver", "app.grid",
                     "app.level_map", "app.time_pencil", "app.amg", "app.level_grid"}),
    ("problems", {"app.stability", "app.exact", "app.guards", "app.results", "app.ode",
                  "app.wave_problem", "app.slabs", "app.newmark", "app.semidiscrete",
                  "app.gauss", "app.spatial_mesh", "app.tensor", "app.tensor_wave",
                  "app.assembly_choice",
                  "app.decoupled", "app.integrator", "app.monitor", "app.state_files",
                  "app.user_forms", "app.growth", "app.adapt_mesh", "app.adapt_triangles",
                  "app.adapt", "app.adapt_slabs"}),
    ("command lines and outputs", {"app.wave", "app.wave_options", "app.wave_checks",
                                   "app.wave_output", "app.series", "app.oscillator",
                                   "app.output", "app.output_checks", "app.plots",
                                   "app.figures"}),
]
MESHES_AND_FORMS_MAY_USE = {"app.errors", "app.compat"}


def modules():
    """Every module of the three packages, by dotted name, with its path."""
    found = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).glob("*.py")):
            if path.name != "__init__.py":
                found[f"{package}.{path.stem}"] = path
    return found


def imports_of(path, known):
    """The project modules a file imports, at any depth of its code."""
    targets = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # "from app import slabs" imports app.slabs; "from app.x import y" imports app.x
            names = [f"{node.module}.{alias.name}" for alias in node.names] + [node.module]
        else:
            continue
        targets |= {name for name in names if name in known}
    return targets


def layer_of(name):
    for index, (_, members) in enumerate(LAYERS):
        if name in members or f"{name.split('.')[0]}.*" in members:
            return index
    return None


def graph():
    known = modules()
    return {name: imports_of(path, known) for name, path in known.items()}


def test_every_module_has_a_layer():
    assert [name for name in modules() if layer_of(name) is None] == []


def test_imports_go_downward_only():
    wrong = [f"{source} ({LAYERS[layer_of(source)][0]}) imports {target} "
             f"({LAYERS[layer_of(target)][0]})"
             for source, targets in graph().items() for target in sorted(targets)
             if layer_of(target) > layer_of(source)]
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


def test_the_cycle_finder_finds_a_cycle():
    """The check above must be able to fail: a planted cycle is found."""
    edges = {"app.wave": {"app.slabs"}, "app.slabs": {"app.grid", "app.wave"}, "app.grid": set()}
    assert find_cycle(edges) == ["app.slabs", "app.wave", "app.slabs"]
    assert imports_of(Path(__file__), {"tests.conftest": None}) == {"tests.conftest"}


@pytest.mark.parametrize("name", sorted(modules()))
def test_modules_stay_small(name):
    assert len(modules()[name].read_text().splitlines()) <= 400


def test_long_functions_say_why():
    """A function over 60 lines gives its reason in its docstring ("Long because ...")."""
    unexplained = []
    for name, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno >= 60 \
                    and "Long because" not in (ast.get_docstring(node) or ""):
                unexplained.append(f"{name}.{node.name}")
    assert unexplained == []
