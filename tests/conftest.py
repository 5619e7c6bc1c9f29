"""Shared helpers: running the command-line programs (serial or under mpirun) as a user would."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
PYTHON = sys.executable


def mpirun_prefix(ranks):
    """The mpirun words for ``ranks`` processes (app.launch), a failure when it is missing."""
    from app.launch import mpirun_prefix as words

    try:
        return words(ranks)
    except FileNotFoundError as err:
        pytest.fail(str(err))


def run_module(module, *args, ranks=None, cwd=REPO, timeout=600):
    """Run ``python -m module args`` (under mpirun when ranks is given); returns the result."""
    command = [PYTHON, "-m", module, *map(str, args)]
    if ranks is not None:
        command = mpirun_prefix(ranks) + command
    env = dict(os.environ, PYTHONPATH=str(REPO), OMPI_MCA_rmaps_base_oversubscribe="1")
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=env)


def assert_same_to_round_off(a, b, relative=1e-11):
    """Two runs of one computation (e.g. on 1 and 2 ranks, which eliminate in different
    orders) agree to round-off relative to the size of the result."""
    assert a.shape == b.shape
    assert np.abs(a - b).max() < relative * np.abs(a).max()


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

    from app.compat import compile_forms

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


def pytest_report_header(config):
    from app.compat import DOLFINX_VERSION

    release = Path("/etc/debian_version")
    debian = release.read_text().strip() if release.exists() else "not Debian"
    return f"DOLFINx {DOLFINX_VERSION} (Debian {debian}), Python {sys.version.split()[0]}"


@pytest.fixture(scope="session", autouse=True)
def _quiet_dolfinx():
    from app.compat import quiet_logging

    quiet_logging()
