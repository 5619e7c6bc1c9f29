"""One table of options per command: it builds the command line and checks scene files.

Every command-line option ``--dt-first`` is the scene key ``dt_first`` and the other way
round. Values are resolved as defaults <- scene file <- command line, each checked and
converted by the option's kind, so a bad value is reported the same way from either source.
Nothing here imports DOLFINx: ``--help`` and validation stay fast.
"""

import argparse
import difflib
import math
import os
import sys
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from app.errors import InputError, OutputError, SolveError, shown
from app.expressions import ExpressionError, parse
from app.launch import end_other_ranks

SCENES = Path(__file__).resolve().parent.parent / "scenes"
LARGEST = 1e100  # the largest number an option takes: the system's entries stay finite
EXPRESSION_KINDS = ("expr", "bc", "exact", "exprs", "bcs")  # the kinds that hold expressions


@dataclass(frozen=True)
class Option:
    """A command-line option and scene key.

    kind: "float" (a number or a constant expression such as "pi/40"), "int", "choice",
    "text", "expr" (an expression in ``variables``), "bc" ("free" or an expression),
    "exact" ("reflections" or an expression), "matrix"/"vector" (a number, or in a scene a
    list), "exprs" (an expression or a list of them), "output" (a file to write), "input"
    (a file to read), "flag", "pairs" (repeatable KEY=VALUE), "bcs" (repeatable NAME=free or
    NAME=expression, or a table: named boundary data).
    """

    key: str
    kind: str
    help: str
    default: object = None
    choices: tuple = ()
    variables: tuple = ()
    minimum: float | None = None
    exclusive_minimum: bool = True
    metavar: str | None = None

    @property
    def flag(self):
        return "--" + self.key.replace("_", "-")


class Values(dict):
    """The resolved values of a command, by key; ``given`` holds the keys that the scene or
    the command line set (the others are defaults)."""

    given: frozenset = frozenset()


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors raised as InputError."""

    def error(self, message):
        raise InputError(None, message)


def build_parser(prog, description, options):
    parser = _Parser(prog=prog, description=description,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", metavar="NAME|FILE", default=None,
                        help="scene file (TOML) or the name of a shipped scene in scenes/; "
                             "options on the command line override it")
    for option in options:
        help_text = option.help
        if option.default is not None and option.kind != "flag":
            help_text += f" (default: {option.default})"
        if option.kind == "flag":
            parser.add_argument(option.flag, action="store_const", const=True, default=None,
                                help=help_text)
        elif option.kind in ("pairs", "bcs"):
            parser.add_argument(option.flag, action="append", default=None,
                                metavar=option.metavar or "KEY=VALUE", help=help_text)
        else:
            choices = [str(c) for c in option.choices] or None
            parser.add_argument(option.flag, default=None, choices=choices,
                                metavar=option.metavar, help=help_text)
    return parser


def shipped_scenes():
    """Names of the scene files shipped in scenes/."""
    return sorted(p.stem for p in SCENES.glob("*.toml"))


def scene_file(name):
    """The file of a scene given by name (scenes/NAME.toml) or by path."""
    path = Path(name)
    return SCENES / f"{name}.toml" if not path.suffix and not path.exists() else path


MAX_SCENE_BYTES = 1 << 20  # a scene is a page of text; a larger file is a mistake


def load_scene(name, key="scene"):
    """The key/value table of a scene given by name (scenes/NAME.toml) or by path.

    ``key`` names the option that gave the file in error messages (--scene, --system).
    """
    path = scene_file(name)
    if not path.is_file():
        close = difflib.get_close_matches(str(name), shipped_scenes(), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else \
            f" (shipped scenes: {', '.join(shipped_scenes())})"
        raise InputError(key, f"no {'scene' if key == 'scene' else 'file'} {name!r}"
                              + (hint if key == "scene" else ""))
    try:
        if path.stat().st_size > MAX_SCENE_BYTES:
            raise InputError(key, f"{path} is larger than {MAX_SCENE_BYTES >> 20} MiB: not a "
                                  "scene")
        with open(path, "rb") as stream:
            return tomllib.load(stream)
    except tomllib.TOMLDecodeError as err:
        raise InputError(key, f"{path} is not valid TOML: {err}") from None
    except UnicodeDecodeError as err:
        raise InputError(key, f"{path} is not UTF-8 text (byte {err.start})") from None
    except OSError as err:
        raise InputError(key, f"{path} cannot be read: {err.strerror}") from None


def resolve(options, argv, prog, description, problem, variables=None):
    """Parse argv, merge with the scene and defaults; returns a dict of checked values.

    ``variables(values)``, when given, maps expression options to the variables they may
    use once scene and command line are merged (they may depend on other values, such as
    the number of space dimensions): every expression option is then converted last,
    against those variables (an option it omits keeps its own).
    """
    parser = build_parser(prog, description, options)
    given = vars(parser.parse_args(_glue_negative_values(argv, options)))
    table = {option.key: option for option in options}
    deferred = {}  # expression options: (value, from_scene, scene), converted after the merge

    def take(key, value, from_scene, scene=None):
        if variables is not None and table[key].kind in EXPRESSION_KINDS:
            deferred[key] = (value, from_scene, scene)
            return None
        return convert(table[key], value, from_scene=from_scene)

    values = {option.key: None if option.default is None else
              take(option.key, option.default, True) for option in options}
    scene_name = given.pop("scene")
    if scene_name is not None:
        scene = load_scene(scene_name)
        scene_problem = scene.pop("problem", problem)
        scene.pop("description", None)
        if scene_problem != problem:
            raise InputError("problem", f"this is a {scene_problem!r} scene, the command "
                                        f"solves {problem!r} ones", scene=scene_name)
        for key, value in scene.items():
            if key not in table:
                close = difflib.get_close_matches(key, list(table), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise InputError(key, f"unknown key{hint}", scene=scene_name)
            try:
                values[key] = take(key, value, True, scene_name)
            except InputError as err:
                raise InputError(key, err.message, scene=scene_name) from None
    for key, value in given.items():
        if value is not None:
            values[key] = take(key, value, False)
    values["scene"] = scene_name
    values = Values(values)
    values.given = frozenset(key for key, value in given.items() if value is not None) | \
        frozenset(scene if scene_name is not None else ())
    if variables is not None:
        allowed = variables(values)
        for key, (value, from_scene, scene) in deferred.items():
            option = replace(table[key], variables=allowed.get(key, table[key].variables))
            try:
                values[key] = convert(option, value, from_scene=from_scene)
            except InputError as err:
                raise InputError(key, err.message, scene=scene) from None
    return values


def _glue_negative_values(argv, options):
    """``--force -3*sin(t)`` as ``--force=-3*sin(t)``: argparse would take -3*... for a flag."""
    takes_value = {o.flag for o in options if o.kind != "flag"} | {"--scene"}
    flags = takes_value | {o.flag for o in options} | {"-h", "--help"}
    glued, i = [], 0
    while i < len(argv):
        word = argv[i]
        following = argv[i + 1] if i + 1 < len(argv) else None
        if word in takes_value and following is not None and following.startswith("-") \
                and following.split("=")[0] not in flags:
            glued.append(f"{word}={following}")
            i += 2
        else:
            glued.append(word)
            i += 1
    return glued


def convert(option, value, from_scene):
    """Check and convert one value for an option; raise InputError naming the key.

    Long because it has one branch per option kind, kept together so that the checks of
    every kind read side by side.
    """
    key, kind = option.key, option.kind

    def fail(message):
        raise InputError(key, message)

    if kind == "flag":
        if not isinstance(value, bool):
            fail(f"must be true or false, got {value!r}")
        return value
    if kind == "pairs":
        items = value.items() if isinstance(value, dict) else None
        if items is None:
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                fail("must be a list of KEY=VALUE strings (or a table)")
            items = [v.split("=", 1) if "=" in v else fail(f"{v!r} is not KEY=VALUE")
                     for v in value]
        return {str(k).lstrip("-"): str(v) for k, v in items}
    if kind == "bcs":
        return _named_boundary_data(option, value)
    if kind == "choice":
        text = str(value)
        if text not in [str(c) for c in option.choices]:
            fail(f"must be one of {', '.join(map(str, option.choices))}, got {value!r}")
        return type(option.choices[0])(text)
    if kind == "int":
        if isinstance(value, bool) or (from_scene and not isinstance(value, int)):
            fail(f"must be a whole number, got {value!r}")
        try:
            number = int(value)
        except ValueError:
            fail(f"must be a whole number, got {value!r}")
        return _check_minimum(option, number)
    if kind == "float":
        return _check_minimum(option, _number(key, value))
    if kind in ("text", "input"):
        if not isinstance(value, str) or not value:
            fail(f"must be a text, got {value!r}")
        if kind == "input" and not Path(value).is_file():
            fail(f"no file {value!r}")
        return value
    if kind == "output":
        if not isinstance(value, str) or not value:
            fail(f"must be a file name, got {value!r}")
        try:  # a name too long, a symlink loop (RuntimeError), a file as a folder
            folder = Path(os.path.abspath(value)).parent
            if not folder.is_dir():
                fail(f"the folder {shown(folder)} does not exist")
        except (OSError, RuntimeError) as err:
            fail(f"{shown(value)} cannot be used: {getattr(err, 'strerror', None) or err}")
        if not os.access(folder, os.W_OK):
            fail(f"the folder {shown(folder)} is not writable")
        return value
    if kind == "expr":
        return _expression(key, value, option.variables)
    if kind == "bc":
        return "free" if value == "free" else _expression(key, value, option.variables)
    if kind == "exact":
        if value in ("reflections", "none"):
            return None if value == "none" else value
        return _expression(key, value, option.variables)
    if kind == "exprs":
        if isinstance(value, list):
            return [_expression(key, v, option.variables) for v in value]
        return [_expression(key, value, option.variables)]
    if kind == "vector":
        if isinstance(value, list):
            return [_number(key, v) for v in value]
        return [_number(key, value)]
    if kind == "matrix":
        if isinstance(value, list):
            if not all(isinstance(row, list) for row in value):
                fail("must be a number or a list of rows (lists of numbers)")
            return [[_number(key, v) for v in row] for row in value]
        return [[_number(key, value)]]
    raise AssertionError(f"unknown option kind {kind}")


def _number(key, value):
    """A finite float from a number or a constant expression ("pi/40")."""
    if isinstance(value, bool):
        raise InputError(key, f"must be a number, got {value!r}")
    if isinstance(value, (int, float)):
        number = float(value)
    elif isinstance(value, str):
        try:
            number = parse(value, ()).constant_value()
        except ExpressionError as err:
            raise InputError(key, f"must be a number: {err}") from None
    else:
        raise InputError(key, f"must be a number, got {value!r}")
    if not math.isfinite(number):
        raise InputError(key, f"must be a finite number, got {value!r}")
    if abs(number) > LARGEST:
        raise InputError(key, f"{number:g} is beyond {LARGEST:g}: its products with the other "
                              "terms of the system would overflow")
    return number


def _expression(key, value, variables):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = repr(float(value))
    if not isinstance(value, str):
        raise InputError(key, f"must be an expression, got {value!r}")
    try:
        return parse(value, variables)
    except ExpressionError as err:
        raise InputError(key, str(err)) from None


def _named_boundary_data(option, value):
    """name -> "free" or an expression, from NAME=VALUE strings (or a table)."""
    key = option.key
    if isinstance(value, dict):
        items = list(value.items())
    elif isinstance(value, list) and all(isinstance(v, str) for v in value):
        items = []
        for text in value:
            name, equals, data = text.partition("=")
            if not equals or not name.strip() or not data.strip():
                raise InputError(key, f"{text!r} is not NAME=free or NAME=EXPR")
            items.append((name.strip(), data.strip()))
    else:
        raise InputError(key, "must be a list of NAME=VALUE strings (or a table)")
    data = {}
    for name, text in items:
        if name in data:
            raise InputError(key, f"{name!r} is given twice")
        data[str(name)] = "free" if text == "free" else \
            _expression(key, text, option.variables)
    return data


def _check_minimum(option, number):
    low = option.minimum
    if low is None:
        return number
    if number < low or (option.exclusive_minimum and number == low):
        relation = ">" if option.exclusive_minimum else ">="
        raise InputError(option.key, f"must be {relation} {low:g}, got {number!r}")
    return number


def run_cli(prog, main, argv):
    """Run ``main(argv)``; a user's mistake becomes one line on stderr and exit code 2, a
    solve or output fault one line and 1, Ctrl-C one line and 130.

    Under mpirun an unexpected error on one rank aborts all of them, instead of leaving
    the others waiting forever in a collective call.
    """
    try:
        return main(argv)
    except InputError as err:
        _say_once(f"{prog}: error: {err.as_option()}")
        return 2
    except SolveError as err:
        _say_once(f"{prog}: solve failed: {err}")
        return 1
    except OutputError as err:  # a parallel HDF5 file left half closed aborts in its
        alone = getattr(err, "alone", False)  # destructor: every rank ends here instead
        if alone:
            print(f"{prog}: error: {err}", file=sys.stderr)
        else:
            _say_once(f"{prog}: error: {err}")
        end_other_ranks(1, after_rank_0=not alone)
        return 1
    except KeyboardInterrupt:  # Ctrl-C: the run removed its staging folders on the way out
        _say_once(f"{prog}: interrupted")
        end_other_ranks(130)  # they may be waiting in a collective call
        return 130
    except Exception:
        mpi = sys.modules.get("mpi4py.MPI")
        if mpi is None or mpi.COMM_WORLD.size == 1:
            raise
        import traceback

        traceback.print_exc()
        sys.stderr.flush()
        mpi.COMM_WORLD.Abort(1)


def _say_once(text):
    rank = int(os.environ.get("OMPI_COMM_WORLD_RANK", os.environ.get("PMI_RANK", "0")))
    if rank == 0:
        print(text, file=sys.stderr)
