"""Forms and function spaces compiled by FFCx: the shared JIT cache, and a signal's cleanup.

Every compile of the project goes through :func:`compile_forms` (and a function space
through :func:`function_space`, which 0.5 compiles too): $PWR_JIT_CACHE names the cache
folder (a test's own), an entry that a killed run left unfinished is compiled again in a
private folder, a mesh's coordinate element is kept as it was (so that a form's signature
does not depend on what the cache held), and in a program a signal during a compile marks
the unfinished entries failed before it ends the process (app/common/interrupts.py).
"""

import contextlib
import inspect
import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import dolfinx
import dolfinx.jit
from dolfinx import fem

from app.common.interrupts import cleaned_on_signal

__all__ = ["compile_forms", "function_space", "jit_cache_dir"]


# fem.form's keyword for the JIT settings: jit_params (0.5) or jit_options (0.6 and newer)
_JIT_KEYWORD = "jit_options" if "jit_options" in inspect.signature(fem.form).parameters \
    else "jit_params"


def function_space(mesh, element):
    """A DOLFINx function space on ``mesh`` for a UFL element (0.5 compiles its element and
    DOF layout with FFCx: a signal then leaves the JIT cache as :func:`compile_forms` does)."""
    with cleaned_on_signal(_unfinished_entries_failed({})), _compiler_lines_dropped():
        if hasattr(fem, "functionspace"):  # 0.7 and newer
            return fem.functionspace(mesh, element)
        return fem.FunctionSpace(mesh, element)


def compile_forms(forms, jit_options=None):
    """Compile a dict of UFL forms (None entries pass through) with one JIT setting."""
    compiled = {}
    for name, form in forms.items():
        with cleaned_on_signal(_unfinished_entries_failed(jit_options or {})), \
                _compiler_lines_dropped():
            compiled[name] = None if form is None else _compile(form, jit_options or {})
    return compiled


class _AtLeastWarnings(logging.Filter):
    def filter(self, record):
        return record.levelno >= logging.WARNING


@contextlib.contextmanager
def _compiler_lines_dropped():
    """The C compiler's command lines, which cffi logs at INFO on the root logger (it lowers
    its level while it builds), are dropped while a form compiles; a caller's own loggers
    and handlers keep their settings, and its warnings still show."""
    root, kept = logging.getLogger(), _AtLeastWarnings()
    root.addFilter(kept)
    try:
        yield
    finally:
        root.removeFilter(kept)


def _unfinished_entries_failed(jit_options):
    """What a signal during a compile leaves in the JIT cache undone: the C files begun
    since this compile started and not finished become ``.c.failed``, as FFCx marks its own
    failures, so that the next run compiles them again instead of waiting for them."""
    start = time.time() - 1.0  # a file system's times may be coarse

    def mark_failed():
        options = dict(jit_options)
        if jit_cache_dir() and "cache_dir" not in options:
            options["cache_dir"] = jit_cache_dir()
        getter = getattr(dolfinx.jit, "get_options", None) or dolfinx.jit.get_parameters
        cache = Path(getter(options)["cache_dir"])
        for source in cache.glob("*.c"):
            if source.stat().st_mtime >= start and \
                    not source.with_suffix(".c.cached").exists():
                os.replace(source, source.with_suffix(".c.failed"))
    return mark_failed


@contextlib.contextmanager
def _coordinate_elements_kept(form):
    """The coordinate elements of the meshes ``form`` lives on as they were before it compiled.

    FFCx 0.5 swaps a mesh's coordinate element for its equispaced variant when it compiles a
    form on it (a cache miss; a hit does not), which changed the signatures of the mesh's
    forms compiled after it: a run on a fresh cache and one on a warm cache asked for
    different modules (one more a run, each form compiled under two signatures). The
    element is put back after each compile: a signature no longer depends on what the
    cache held. The code FFCx generates is the same (it swaps again on every compile).
    """
    functions = form.arguments() + form.coefficients()
    domains = {id(d): d for d in (*form.ufl_domains(),
                                  *(f.ufl_function_space().ufl_domain() for f in functions))}
    kept = [(d, d._ufl_coordinate_element) for d in domains.values()]
    try:
        yield
    finally:
        for domain, element in kept:
            domain._ufl_coordinate_element = element


def jit_cache_dir():
    """The JIT cache folder set by $PWR_JIT_CACHE, or None: DOLFINx's own
    ($XDG_CACHE_HOME/fenics, default ~/.cache/fenics)."""
    return os.environ.get("PWR_JIT_CACHE") or None


def _compile(form, jit_options):
    """fem.form, and once more in a private cache folder when the shared JIT cache holds an
    unfinished entry (a run killed while compiling leaves one: DOLFINx then waits for it and
    raises TimeoutError). $PWR_JIT_CACHE, when set, is the cache folder (a test's own)."""
    if jit_cache_dir() and "cache_dir" not in jit_options:
        jit_options = {**jit_options, "cache_dir": jit_cache_dir()}
    try:
        with _coordinate_elements_kept(form):
            return fem.form(form, **{_JIT_KEYWORD: jit_options})
    except TimeoutError:
        private = tempfile.mkdtemp(prefix="pwr-jit-")
        shared = jit_options.get("cache_dir") or "~/.cache/fenics"
        print("warning: the JIT cache holds an unfinished entry (a run killed while "
              "compiling?); compiling in a private folder instead. Removing the FEniCS JIT "
              f"cache ({shared}) cleans it.", file=sys.stderr, flush=True)
        try:
            with _coordinate_elements_kept(form):
                return fem.form(form, **{_JIT_KEYWORD: {**jit_options, "cache_dir": private}})
        finally:
            shutil.rmtree(private, ignore_errors=True)  # the library stays loaded
