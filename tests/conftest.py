"""Shared helpers: running the command-line programs (serial or under mpirun) as a user would."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.common.launch import launch_environment

REPO = Path(__file__).resolve().parent.parent
PYTHON = sys.executable
# A child's module path: the repository, then this run's own PYTHONPATH (tools/ulp_jitter under
# `make test-jitter`, so that the programs the tests start are jittered too).
CHILD_PYTHONPATH = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))

# Round-off units for tolerances that must hold on any CPU (docs/development.md, "Tests on any
# CPU"). EPS: the spacing of doubles at 1, so one ulp of y is at most EPS * |y|. NUMPY_ULP:
# how far numpy's float64 transcendental functions may be from the true value on any of its
# SIMD paths: numpy's own accuracy test allows 4 ulp for sin, cos, tan and 2-3 for exp, log,
# arcsin, ... (numpy/core/tests/data/umath-validation-set-*.csv, column ulperrortol).
# LIBM_ULP: glibc's sin, exp, log, pow (math.*, Python's **, FFCx's compiled kernels) are
# within 1 ulp. So numpy and libm agree to NUMPY_ULP + LIBM_ULP = 5 ulp per call.
EPS = float(np.finfo(float).eps)
# --adapt as the paper grades its slabs: a mesh of its own every slab, fine where the wave is
# and where it travels in that slab (no margin beyond)
ADAPT_EVERY_SLAB = ["--adapt-every", 1, "--adapt-margin", 0]
NUMPY_ULP = 4
LIBM_ULP = 1


def mpirun_prefix(ranks):
    """The mpirun words for ``ranks`` processes (app.common.launch), a failure when it is
    missing."""
    from app.common.launch import mpirun_prefix as words

    try:
        return words(ranks)
    except FileNotFoundError as err:
        pytest.fail(str(err))


def our_lines(stderr):
    """The lines of our programs (``/usr/bin/python3 -m app...``) in a run's stderr, each
    stripped of blanks and NUL bytes: Open MPI 5's forwarding may set a rank's line after its
    abort banner with a NUL in front (seen on Debian 13 under load; shown as a space)."""
    junk = " \t\r\n\0"
    return [line.strip(junk) for line in stderr.splitlines()
            if line.strip(junk).startswith("/usr/bin/python3 -m app")]


def mpirun_forwards_output_after_a_signal():
    """Whether mpirun still forwards its ranks' stderr once it got SIGINT or SIGTERM: Open
    MPI 4 does (it sends the ranks SIGTERM a second later, and their lines get out), Open
    MPI 5 does not (its IOF stops at once: nothing a rank writes then is shown)."""
    version = subprocess.run(mpirun_prefix(1)[:1] + ["--version"], capture_output=True,
                             text=True).stdout
    return "Open MPI) 4." in version


def run_module(module, *args, ranks=None, cwd=REPO, timeout=600, jit_cache=None):
    """Run ``python -m module args`` (under mpirun when ranks is given); returns the result.
    ``jit_cache``: a JIT cache folder of the run's own (PWR_JIT_CACHE), for a test that
    counts what the run compiles (the shared one also fills with other processes' forms)."""
    command = [PYTHON, "-m", module, *map(str, args)]
    if ranks is not None:
        command = mpirun_prefix(ranks) + command
    extra = {} if jit_cache is None else {"PWR_JIT_CACHE": str(jit_cache)}
    env = launch_environment(PYTHONPATH=CHILD_PYTHONPATH, OMPI_MCA_rmaps_base_oversubscribe="1",
                             **extra)
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=env)


def jit_modules(cache):
    """The compiled forms in a JIT cache folder: one C file each."""
    return {p.name for p in Path(cache).rglob("*.c")}


def assert_same_to_round_off(a, b, relative=1e-11):
    """Two runs of one computation (e.g. on 1 and 2 ranks, which eliminate in different
    orders) agree to round-off relative to the size of the result."""
    assert a.shape == b.shape
    assert np.abs(a - b).max() < relative * np.abs(a).max()


# what two runs of one computation may report differently: timings, memory, the rank count,
# why the path ran (asked for, or auto's condition), whether a product grid's solves ran
# (serial only)
NOT_FIGURES = {"ranks", "timings_s", "peak_rss_mb", "peak_rss_mb_slab2", "peak_rss_mb_end",
               "slab_first_s", "slab_median_s", "first_element_s", "later_element_median_s",
               "window_setup_s", "window_solve_s", "window_phases_s",
               "assembly_reason", "separable"}


def assert_same_figures(serial, parallel, where="", relative=1e-8, absolute=1e-12,
                        common=False):
    """Two reports of one computation (1 and 2 ranks, slabs and the whole domain) give the
    same figures: every key but NOT_FIGURES, numbers to round-off; with ``common`` the keys
    both have (a slab report has its own, the whole domain's v0_error)."""
    keys = set(serial) & set(parallel)
    if not common:
        assert set(serial) == set(parallel), where
    keys -= NOT_FIGURES
    for key in keys:
        a, b = serial[key], parallel[key]
        if isinstance(a, dict):
            assert_same_figures(a, b, f"{where}/{key}", relative, absolute)
        elif isinstance(a, list) and any(isinstance(item, list) for item in a):
            # a table of numbers (the tensor path's time_pencil_shifts): as arrays
            assert np.asarray(b, dtype=float) == pytest.approx(
                np.asarray(a, dtype=float), rel=relative, abs=absolute), (where, key, a, b)
        elif isinstance(a, (float, list)):
            assert b == pytest.approx(a, rel=relative, abs=absolute), (where, key, a, b)
        else:
            assert a == b, (where, key, a, b)


def reports_by_rank(tmp_path, ranks=(1, 2)):
    """The JSON reports ``tmp_path/{ranks}.json`` of runs on 1 and 2 ranks."""
    import json

    return [json.loads((tmp_path / f"{r}.json").read_text()) for r in ranks]


def serial_and_two_ranks(argv, tmp_path):
    """A wave run in this process and the same run under ``mpirun -n 2``: (the serial
    WaveResult, the 2-rank final CSV's rows, the 2-rank JSON report)."""
    import json

    from app.wave import execute

    argv = [str(a) for a in argv]
    serial = execute(argv)[1]
    out, report = tmp_path / "final.csv", tmp_path / "r.json"
    result = run_module("app.wave", *argv, "--final-csv", out, "--json", report, ranks=2)
    assert result.returncode == 0, result.stderr
    return serial, np.loadtxt(out, delimiter=",", skiprows=1), json.loads(report.read_text())


def read_series(path):
    """(points, times, values (levels x points)) of a u(x) series' HDF5 file, read with
    h5py: the levels in the order of their dataset names."""
    import h5py

    with h5py.File(path) as h5:
        data = h5["Function/u"]
        return h5["Mesh/mesh/geometry"][:], h5["time"][:], \
            np.array([data[name][:].ravel() for name in sorted(data)])


def dense_matrices(ufl_forms: dict) -> dict:
    """The assembled bilinear forms (by key) as dense arrays: small reference computations."""
    import dolfinx.fem.petsc

    from app.common.jit import compile_forms

    dense = {}
    for key, form in compile_forms(ufl_forms).items():
        matrix = dolfinx.fem.petsc.assemble_matrix(form)
        matrix.assemble()
        dense[key] = matrix.convert("dense").getDenseArray().copy()
        matrix.destroy()
    return dense


def largest_frequency(mass_form, stiffness_form) -> float:
    """sqrt of the largest eigenvalue of K x = w^2 M x, from the dense matrices."""
    dense = dense_matrices({"m": mass_form, "k": stiffness_form})
    return float(np.sqrt(np.linalg.eigvals(np.linalg.solve(dense["m"], dense["k"])).real.max()))


def png_pixels(path, width, height=None):
    """The RGB pixels of a PNG of ``width`` x ``height`` pixels (the figure size times its
    dpi) that is not blank: more than 3 % of it drawn and many colours (antialiased curves
    or colour maps), not a white page with a frame."""
    import matplotlib.image

    rgb = matplotlib.image.imread(str(path))[..., :3]
    assert rgb.shape[1] == width and (height is None or rgb.shape[0] == height), rgb.shape
    drawn = (rgb < 0.95).any(axis=-1).mean()
    colours = len(np.unique((rgb * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    assert drawn > 0.03 and colours > 50, (drawn, colours)
    return rgb


def pixels_of(rgb, colour, tolerance=0.04) -> int:
    """How many pixels have ``colour`` (a matplotlib colour name), within ``tolerance``."""
    from matplotlib.colors import to_rgb

    return int((np.abs(rgb - np.array(to_rgb(colour))) < tolerance).all(axis=-1).sum())


def pytest_report_header(config):
    from app.common.compat import DOLFINX_VERSION

    release = Path("/etc/debian_version")
    debian = release.read_text().strip() if release.exists() else "not Debian"
    return f"DOLFINx {DOLFINX_VERSION} (Debian {debian}), Python {sys.version.split()[0]}"


@pytest.fixture(scope="session", autouse=True)
def _quiet_dolfinx():
    from app.common.compat import quiet_logging

    quiet_logging()


def blown_up(prog, main, argv, capsys, out) -> float:
    """Run a command line that must blow up: exit code 1, one line saying so, no ``out``
    left; returns the size of the answer the line gives (max |u(T)|)."""
    import re

    from app.inputs.options import run_cli

    assert run_cli(prog, main, [*map(str, argv), "--quiet", "--json", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the answer blew up" in err[0], err
    assert not out.exists()
    return float(re.search(r"max \|u\(T\)\| = ([^,;]+)", err[0]).group(1))


def mass_and_stiffness(mesh, cell: str, degree: int):
    """The assembled P_k (Q_k) mass and stiffness matrices of a mesh, no boundary
    conditions: what the tests of the spatial solvers and guards build their systems from."""
    import dolfinx.fem.petsc
    import ufl

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    V = function_space(mesh, lagrange_element(cell, degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    matrices = [dolfinx.fem.petsc.assemble_matrix(dolfinx.fem.form(a)) for a in
                (u * v * ufl.dx, ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)]
    for matrix in matrices:
        matrix.assemble()
    return tuple(matrices)


def resident_mb() -> float:
    """This process's resident memory (MB) once Python and malloc have given back what
    they can: for the tests that a run lets its memory go."""
    import ctypes
    import gc

    gc.collect()
    ctypes.CDLL("libc.so.6").malloc_trim(0)
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 1e6
