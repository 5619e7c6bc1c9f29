"""One table of options per command: it builds the command line and checks scene files.

Every command-line option ``--dt-first`` is the scene key ``dt_first`` and the other way
round. Values are resolved as defaults <- scene file <- command line, each checked and
converted by the option's kind, so a bad value is reported the same way from either source.
Nothing here imports DOLFINx: ``--help`` and validation stay fast.
"""

import argparse
import difflib
import os
import sys
import tomllib
import traceback
from dataclasses import dataclass, replace
from pathlib import Path

from app.common.errors import InputError, OutputError, SolveError, shown
from app.common.interrupts import as_program, farewell
from app.common.launch import end_other_ranks, exit_program, leave_after_rank_0
from app.common.timing import mark_program_start
from app.inputs.option_values import (
    check_characters,
    check_range,
    check_smallest,
    expression_value,
    glue_negative_values,
    named_boundary_data,
    number_value,
)

SCENES = Path(__file__).resolve().parents[2] / "scenes"
EXPRESSION_KINDS = ("expr", "bc", "exact", "exprs", "bcs")  # the kinds that hold expressions


@dataclass(frozen=True)
class Option:
    """A command-line option and scene key.

    kind: "float" (a number or a constant expression such as "pi/40"), "int", "choice",
    "text", "expr" (an expression in ``variables``), "bc" ("free" or an expression),
    "exact" ("reflections" or an expression), "matrix"/"vector" (a number, or in a scene a
    list), "exprs" (an expression or a list of them), "output" (a file to write), "input"
    (a file to read), "flag", "pairs" (repeatable KEY=VALUE), "bcs" (repeatable NAME=free or
    NAME=expression, or a table: named boundary data), "texts" (repeatable text; in a scene
    a text or a list of texts).

    minimum, maximum: the bounds of a number ("int", "float"), each exclusive unless
    exclusive_minimum or exclusive_maximum is False.
    smallest: for a length, time, element size or coefficient (a "float", or a "matrix"'s
    largest entry), the smallest magnitude other than 0 it may have (app.common.errors.SMALLEST).
    """

    key: str
    kind: str
    help: str
    default: object = None
    choices: tuple = ()
    variables: tuple = ()
    minimum: float | None = None
    exclusive_minimum: bool = True
    maximum: float | None = None
    exclusive_maximum: bool = True
    metavar: str | None = None
    smallest: float | None = None

    @property
    def flag(self):
        return "--" + self.key.replace("_", "-")


class Values(dict):
    """The resolved values of a command, by key; ``given`` holds the keys that the scene or
    the command line set (the others are defaults), ``on_command_line`` those of the
    command line."""

    given: frozenset = frozenset()
    on_command_line: frozenset = frozenset()  # the keys of given that the scene did not set


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors raised as InputError."""

    def error(self, message):
        raise InputError(None, message)


def build_parser(prog, description, options):
    parser = _Parser(prog=prog, description=description, allow_abbrev=False,  # --de: depth?
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", metavar="NAME|FILE", default=None,
                        help="the name of a shipped scene in scenes/ (a bare name such as "
                             "ex5, without a suffix or a folder, is always the shipped "
                             "scene when there is one: write ./ex5 for a file of that "
                             "name), or a scene file (TOML); options on the command line "
                             "override it")
    for option in options:
        help_text = option.help
        if option.default is not None and option.kind != "flag":
            help_text += f" (default: {option.default})"
        if option.kind == "flag":
            parser.add_argument(option.flag, action="store_const", const=True, default=None,
                                help=help_text)
        elif option.kind in ("pairs", "bcs", "texts"):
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
    """The file of a scene given by name (scenes/NAME.toml) or by path.

    A bare name (no suffix, no folder) is the shipped scene when one has that name, even if
    the current folder holds a file or folder of that name (``./NAME`` reads that).
    """
    name = str(name)
    shipped = SCENES / f"{name}.toml"
    bare = not Path(name).suffix and os.sep not in name and "/" not in name
    return shipped if bare and shipped.is_file() else Path(name)


MAX_SCENE_BYTES = 1 << 20  # a scene is a page of text; a larger file is a mistake


def load_scene(name, key="scene"):
    """The key/value table of a scene given by name (scenes/NAME.toml) or by path.

    ``key`` names the option that gave the file in error messages (--scene, --system).
    """
    path = scene_file(name) if key == "scene" else Path(name)
    if path.is_dir():
        raise InputError(key, f"{str(name)!r} is a folder, not a "
                              f"{'scene' if key == 'scene' else 'file'}")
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
    given = vars(parser.parse_args(glue_negative_values(argv, options)))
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
    values.on_command_line = frozenset(key for key, value in given.items() if value is not None)
    values.given = values.on_command_line | frozenset(scene if scene_name is not None else ())
    if variables is not None:
        allowed = variables(values)
        for key, (value, from_scene, scene) in deferred.items():
            option = replace(table[key], variables=allowed.get(key, table[key].variables))
            try:
                values[key] = convert(option, value, from_scene=from_scene)
            except InputError as err:
                raise InputError(key, err.message, scene=scene) from None
    return values


def convert(option, value, from_scene):
    """Check and convert one value for an option; raise InputError naming the key.

    Long because it has one branch per option kind, kept together so that the checks of
    every kind read side by side.
    """
    key, kind = option.key, option.kind

    def fail(message):
        raise InputError(key, message)

    check_characters(key, value, whitespace=kind in EXPRESSION_KINDS)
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
        return named_boundary_data(option, value)
    if kind == "texts":
        texts = value if isinstance(value, list) else [value]
        texts = [repr(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
                 for v in texts]  # a scene's probe = [0.5, 2]
        if not texts or not all(isinstance(v, str) and v for v in texts):
            fail("must be a text or a list of texts")
        return texts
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
        return check_range(option, number)
    if kind == "float":
        return check_smallest(option, check_range(option, number_value(key, value)))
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
            if not folder.is_dir() and (os.path.lexists(folder) or
                                        not folder.parent.is_dir()):
                fail(f"the folder {shown(folder)} does not exist, nor the folder above it"
                     if not os.path.lexists(folder) else f"{shown(folder)} is not a folder")
            if not folder.is_dir():  # a missing folder is made by the run (app/io/output.py)
                folder = folder.parent
        except (OSError, RuntimeError) as err:
            fail(f"{shown(value)} cannot be used: {getattr(err, 'strerror', None) or err}")
        if not os.access(folder, os.W_OK):
            fail(f"the folder {shown(folder)} is not writable")
        return value
    if kind == "expr":
        return expression_value(key, value, option.variables)
    if kind == "bc":
        return "free" if value == "free" else expression_value(key, value, option.variables)
    if kind == "exact":
        if value in ("reflections", "none"):
            return None if value == "none" else value
        return expression_value(key, value, option.variables)
    if kind == "exprs":
        if isinstance(value, list):
            return [expression_value(key, v, option.variables) for v in value]
        return [expression_value(key, value, option.variables)]
    if kind == "vector":
        if isinstance(value, list):
            return [number_value(key, v) for v in value]
        return [number_value(key, value)]
    if kind == "matrix":
        if isinstance(value, list):
            if not all(isinstance(row, list) for row in value):
                fail("must be a number or a list of rows (lists of numbers)")
            return check_smallest(option, [[number_value(key, v) for v in row] for row in value])
        return check_smallest(option, [[number_value(key, value)]])
    raise AssertionError(f"unknown option kind {kind}")


def run_cli(prog, main, argv):
    """Run ``main(argv)``; a user's mistake becomes one line on stderr and exit code 2, a
    solve or output fault one line and 1, Ctrl-C one line and 130.

    Under mpirun an unexpected error on one rank aborts all of them, instead of leaving
    the others waiting forever in a collective call.
    """
    try:
        return main(argv)
    except InputError as err:
        farewell()  # the run ends by itself: no "interrupted" when mpirun ends the others
        _say_once(f"{prog}: error: {err.as_option()}")
        leave_after_rank_0()
        return 2
    except SolveError as err:
        farewell()
        _say_once(f"{prog}: solve failed: {err}")
        leave_after_rank_0()
        return 1
    except OutputError as err:  # a parallel HDF5 file left half closed aborts in its
        farewell()  # destructor: every rank ends here instead
        alone = getattr(err, "alone", False)
        if alone:
            print(f"{prog}: error: {err}", file=sys.stderr)
        else:
            _say_once(f"{prog}: error: {err}")
        end_other_ranks(1, after_rank_0=not alone)
        return 1
    except KeyboardInterrupt:  # Ctrl-C in a user's own process (a program ends at once:
        farewell()  # app/common/interrupts.py): the run removed its staging folders on the way out
        _say_once(f"{prog}: interrupted")
        end_other_ranks(130)  # they may be waiting in a collective call
        return 130
    except Exception as err:
        farewell()
        mpi = sys.modules.get("mpi4py.MPI")
        if mpi is None or mpi.COMM_WORLD.size == 1:
            raise
        # one line of ours first (the others may be cut by the abort), then the traceback
        print(f"{prog}: internal error on rank {mpi.COMM_WORLD.rank}: "
              f"{type(err).__name__}: {one_line(str(err))}", file=sys.stderr, flush=True)
        traceback.print_exc()
        end_other_ranks(1)  # its note first: the ranks it ends were not interrupted


def run_program(prog, main, argv=None):
    """:func:`run_cli` as the program ``prog`` (a command line's ``__main__``), then its exit
    with the code: a signal ends it at once and what it began is removed
    (app/common/interrupts.py); its timings begin at the process's start (the interpreter
    and the imports, the report's ``start``), and its exit skips Python's teardown
    (:func:`app.common.launch.exit_program`)."""
    mark_program_start()
    as_program(prog)
    exit_program(run_cli(prog, main, argv))


def one_line(text):
    """The text with every control character (a line break, a tab, an escape) written as
    its escape, so that a message stays one line whatever value it quotes."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _say_once(text):
    rank = int(os.environ.get("OMPI_COMM_WORLD_RANK", os.environ.get("PMI_RANK", "0")))
    if rank == 0:
        print(one_line(text), file=sys.stderr)
