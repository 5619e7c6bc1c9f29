"""Every guard at just inside and just outside its limit.

"Just" is the guard's own accuracy: the stability limits are known to four or five digits
(DESIGN.md section 2), so a run at 0.99 of one must pass and at 1.01 be refused; the size
estimates are measured rates, checked against the runs they were measured on and, at the
edge of the budget, against the same rates computed here from their documentation. Every
limit and every frequency is computed here independently of the code under test: from
DESIGN.md's numbers, from theory (Newmark), or from element matrices and dense eigenvalues
made with numpy alone.
"""

import types

import numpy as np
import pytest

from app import oscillator, wave
from app.cli import wave_run
from app.common.errors import InputError

# DESIGN.md section 2: w h beyond which PWR elements of degree k grow without bound
LIMITS = {1: 3.4641, 2: 3.1623, 3: 3.1425}
INSIDE, OUTSIDE = 0.99, 1.01


def lagrange_pencil(k):
    """Mass and stiffness of one equispaced Lagrange element of degree k on [0, 1] (numpy)."""
    nodes = np.linspace(0.0, 1.0, k + 1)
    x, w = np.polynomial.legendre.leggauss(k + 1)
    x, w = (x + 1.0) / 2.0, w / 2.0
    C = np.linalg.inv(np.vander(nodes, k + 1, increasing=True))  # column j: phi_j's coefficients
    phi = np.vander(x, k + 1, increasing=True) @ C
    dphi = np.vander(x, k, increasing=True) @ (np.arange(1, k + 1)[:, None] * C[1:])
    return phi.T @ (w[:, None] * phi), dphi.T @ (w[:, None] * dphi)


def largest_eigenvalue(M, K):
    return float(np.linalg.eigvals(np.linalg.solve(M, K)).real.max())


def free_mesh(k, cells, h):
    """Assembled 1D P_k mass and stiffness of ``cells`` cells of size h, free ends."""
    M_e, K_e = lagrange_pencil(k)
    size = cells * k + 1
    M, K = np.zeros((size, size)), np.zeros((size, size))
    for c in range(cells):
        dofs = np.arange(c * k, c * k + k + 1)
        M[np.ix_(dofs, dofs)] += h * M_e
        K[np.ix_(dofs, dofs)] += K_e / h
    return M, K


def c_k(k):
    """w_max h_x / a of P_k in x: the element's largest frequency (exact for free ends)."""
    return np.sqrt(largest_eigenvalue(*lagrange_pencil(k)))


def test_numpy_element_frequencies_are_the_known_ones():
    """The reference itself: sqrt(12) for P1, sqrt(60) for P2 (closed forms), 13.04 for P3."""
    assert [c_k(k) for k in (1, 2, 3)] == pytest.approx([12 ** 0.5, 60 ** 0.5, 13.04], abs=5e-3)


@pytest.fixture
def before_solve(monkeypatch):
    """A wave run up to its solve, as the command line does it: every check, nothing built."""
    monkeypatch.setattr(wave_run, "_run", lambda *args: types.SimpleNamespace(report={}, levels=()))

    def run(*args, w_max=None):
        return wave.execute([str(a) for a in args], w_max=w_max)[0]

    return run


def resolve_ode(*args):
    from app.inputs.options import resolve

    return resolve(oscillator.OPTIONS, [str(a) for a in args], oscillator.PROG, "",
                   "oscillator")


def wave_values(*args):
    from app.inputs.options import resolve
    from app.cli.wave_options import OPTIONS, PROG, expression_variables

    return resolve(OPTIONS, [str(a) for a in args], PROG, "", "wave",
                   variables=expression_variables)


def uniform(h, elements=10, first=True):
    """Time-axis options of ``elements`` elements of size h; with ``first`` (the wave's
    default first element is 0.01) the first one h / 2 (a given size above the limit would
    be named in place of --elements)."""
    if not first:
        return ["--t-end", elements * h, "--elements", elements]
    return ["--t-end", (elements - 0.5) * h, "--elements", elements, "--dt-first", h / 2]


def outcome(call):
    """None when ``call`` passes, else the InputError's key and message."""
    try:
        call()
    except InputError as error:
        return error.key, error.message
    return None


# --- PWR stability, ODE ---------------------------------------------------------------------

@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_ode_stability_limit(degree, factor):
    """u'' + 4 u = 0 (w = 2): refused exactly when 2 h exceeds the degree's limit."""
    values = resolve_ode("--k", 4, "--degree", degree,
                         *uniform(factor * LIMITS[degree] / 2, first=False))
    refused = outcome(lambda: oscillator.check(values))
    if factor < 1:
        assert refused is None
        assert oscillator.check(values)[2] == pytest.approx(factor, abs=1e-4)
    else:
        assert refused[0] == "elements" and "unstable time axis" in refused[1]


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
def test_ode_system_stability_limit_uses_the_largest_frequency(factor, tmp_path):
    """A coupled 2-DOF system with a full mass matrix: w_max from numpy's dense pencil."""
    M, K = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([[6.0, -2.0], [-2.0, 3.0]])
    w_max = np.sqrt(largest_eigenvalue(M, K))
    system = tmp_path / "system.toml"
    system.write_text(f"m = {M.tolist()}\nk = {K.tolist()}\nu0 = [1.0, 0.0]\nv0 = [0.0, 0.0]\n")
    values = resolve_ode("--system", system, "--degree", 2,
                         *uniform(factor * LIMITS[2] / w_max, first=False))
    refused = outcome(lambda: oscillator.check(values))
    assert (refused is None) if factor < 1 else (refused[0] == "elements")


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
def test_ode_stability_limit_counts_the_largest_element(factor):
    """Small first and last elements (h / 4): the 8 middle ones carry the limit (w = 2)."""
    h = factor * LIMITS[2] / 2
    values = resolve_ode("--k", 4, "--degree", 2, "--t-end", 8.5 * h, "--elements", 10,
                         "--dt-first", h / 4, "--dt-last", h / 4)
    refused = outcome(lambda: oscillator.check(values))
    assert (refused is None) if factor < 1 else (refused[0] == "elements")


def test_ode_refusal_keeps_a_given_element_and_counts_the_rest():
    """A fixed first element above the limit is named; else the smallest stable count."""
    h = LIMITS[1] / 2  # w = 2
    values = resolve_ode("--k", 4, "--degree", 1, "--t-end", 10 * h, "--elements", 5,
                         "--dt-first", 1.01 * h)
    assert outcome(lambda: oscillator.check(values))[0] == "dt_first"
    values = resolve_ode("--k", 4, "--degree", 1, "--t-end", 10 * h, "--elements", 5)
    key, message = outcome(lambda: oscillator.check(values))
    assert key == "elements" and "use --elements 10 or more" in message


# --- PWR stability, wave --------------------------------------------------------------------

@pytest.mark.parametrize("degree", [1, 2, 3])
def test_wave_refusal_advises_the_smallest_stable_count(degree, before_solve):
    """The count the refusal names passes, one element fewer does not (the default first
    element, 0.01, kept)."""
    import re

    args = ["--nx", 20, "--length", 20, "--degree", degree, "--t-end", 30]
    key, message = outcome(lambda: before_solve(*args, "--elements", 5))
    need = int(re.search(r"use --elements (\d+) or more", message)[1])
    h = LIMITS[degree] / c_k(degree)  # the largest stable element, h_x = 1
    assert need == 1 + int(np.ceil((30 - 0.01) / h))
    assert outcome(lambda: before_solve(*args, "--elements", need)) is None
    assert outcome(lambda: before_solve(*args, "--elements", need - 1))[0] == "elements"


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_wave_stability_limit_1d(degree, factor, before_solve):
    """a = 1.5, h_x = 1: w_max = c_k a / h_x, h_t at 0.99 and 1.01 of limit / w_max."""
    w_max = c_k(degree) * 1.5
    args = ["--alpha", 1.5, "--nx", 20, "--length", 20, "--degree", degree,
            *uniform(factor * LIMITS[degree] / w_max)]
    refused = outcome(lambda: before_solve(*args))
    if factor < 1:
        assert refused is None
    else:
        assert refused[0] == "elements" and "--stabilization projection" in refused[1]


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_wave_stability_limit_2d(degree, factor, before_solve):
    """Q_k rectangles 1 x 2 (a = 1): w_max = c_k sqrt(1 + 1/4)."""
    w_max = c_k(degree) * np.sqrt(1.0 + 0.25)
    args = ["--nx", 4, "--length", 4, "--height", 4, "--ny", 2, "--degree", degree,
            *uniform(factor * LIMITS[degree] / w_max, elements=4)]
    refused = outcome(lambda: before_solve(*args))
    assert (refused is None) if factor < 1 else (refused[0] == "elements")


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
def test_wave_stability_limit_on_a_mesh_file(factor, tmp_path, before_solve):
    """A gmsh file of 4 x 2 squares of 0.5 (tests/test_mesh_file.py), Q2: the file's element
    bound is that of equal rectangles, c_2 sqrt(2^2 + 2^2)."""
    pytest.importorskip("gmsh")
    from tests.test_mesh_file import gmsh_rectangle

    mesh = gmsh_rectangle(tmp_path / "rectangle.msh", nx=4, ny=2)
    w_max = c_k(2) * np.sqrt(8.0)
    args = ["--mesh", mesh, "--degree", 2, "--u0", "0",
            *uniform(factor * LIMITS[2] / w_max, elements=4)]
    refused = outcome(lambda: before_solve(*args))
    assert (refused is None) if factor < 1 else (refused[0] == "elements")


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_2d_frequency_bound_is_the_dense_largest_eigenvalue(degree):
    """A free 3 x 2 Q_k grid of 0.5 x 0.8 cells, a = 2: the Kronecker pencil's largest w."""
    from app.checks.stability import wave_frequency_bound

    (Mx, Kx), (My, Ky) = free_mesh(degree, 3, 0.5), free_mesh(degree, 2, 0.8)
    w = 2.0 * np.sqrt(largest_eigenvalue(np.kron(Mx, My), np.kron(Kx, My) + np.kron(Mx, Ky)))
    assert wave_frequency_bound(degree, 2.0, 0.5, 0.8) == pytest.approx(w, rel=1e-9)


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_stabilized_run_has_no_limit_but_a_custom_frequency_keeps_one(degree, before_solve):
    """--stabilization projection: 10x the plain limit passes; a custom form's w_max (terms it
    adds unprojected) is still held to 0.99 / 1.01 of the limit, with no advice to stabilize."""
    w_max = c_k(degree)
    base = ["--nx", 20, "--length", 20, "--degree", degree, "--stabilization", "projection"]
    assert before_solve(*base, *uniform(10 * LIMITS[degree] / w_max))["stabilization"] == \
        "projection"
    custom = 4.0
    assert outcome(lambda: before_solve(*base, *uniform(INSIDE * LIMITS[degree] / custom),
                                        w_max=lambda values: custom)) is None
    key, message = outcome(lambda: before_solve(*base, *uniform(OUTSIDE * LIMITS[degree] /
                                                                custom),
                                                w_max=lambda values: custom))
    assert key == "elements" and "--stabilization projection" not in message


def test_ode_stabilized_run_has_no_limit():
    values = resolve_ode("--k", 4, "--degree", 2, "--stabilization", "projection",
                         *uniform(10 * LIMITS[2] / 2))
    assert oscillator.check(values)[2] is None


# --- Newmark --------------------------------------------------------------------------------

def newmark_radius(beta, gamma, omega_dt):
    """Spectral radius of one Newmark step of u'' + w^2 u = 0 on (u, v dt, a dt^2)."""
    s = omega_dt ** 2
    predict = np.array([[1.0, 1.0, 0.5 - beta], [0.0, 1.0, 1.0 - gamma], [0.0, 0.0, 0.0]])
    a_new = -s / (1.0 + beta * s) * predict[0]  # the new acceleration, from the predictor
    step = predict + np.outer([beta, gamma, 1.0], a_new)
    return np.abs(np.linalg.eigvals(step)).max()


# (beta, gamma) and the textbook limit of w dt: central difference 2, Fox-Goodwin sqrt(6),
# linear acceleration sqrt(12); with gamma > 1/2 (undamped): (gamma/2 - beta)^(-1/2)
NEWMARK = [(0.0, 0.5, 2.0), (1 / 12, 0.5, 6 ** 0.5), (1 / 6, 0.5, 12 ** 0.5),
           (0.2, 0.6, 10 ** 0.5)]


@pytest.mark.parametrize("beta, gamma, limit", NEWMARK)
def test_newmark_limit_is_where_the_step_grows(beta, gamma, limit):
    """The theory's limits against a dense eigenvalue computation of the step, and the guard
    at 0.99 and 1.01 of them."""
    from app.checks.stability import check_newmark

    assert newmark_radius(beta, gamma, INSIDE * limit) <= 1.0 + 1e-12
    assert newmark_radius(beta, gamma, OUTSIDE * limit) > 1.0 + 1e-3
    assert check_newmark(beta, gamma, 1.0, INSIDE * limit) == pytest.approx(INSIDE, rel=1e-12)
    with pytest.raises(InputError):
        check_newmark(beta, gamma, 1.0, OUTSIDE * limit)


def test_newmark_unconditional_and_refused_parameters():
    """2 beta >= gamma >= 1/2 passes at any step; gamma just below 1/2 is refused."""
    from app.checks.stability import check_newmark

    assert newmark_radius(0.25, 0.5, 1e3) <= 1.0 + 1e-12
    assert check_newmark(0.25, 0.5, 1.0, 1e3) == 0.0
    assert check_newmark(0.3, 0.6, 1.0, 1e3) == 0.0
    assert newmark_radius(0.25, 0.499, 1.0) > 1.0
    with pytest.raises(InputError) as refused:
        check_newmark(0.25, 0.499, 1.0, 0.1)
    assert refused.value.key == "newmark_gamma"


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
def test_newmark_limit_of_the_oscillator_and_the_wave(factor, before_solve):
    """Central differences (beta = 0): w dt <= 2, with w = 2 (ODE) and w = c_2 / h_x (wave)."""
    values = resolve_ode("--k", 4, "--t-end", 10, "--newmark-beta", 0,
                         "--newmark-dt", factor * 2.0 / 2.0)
    refused = outcome(lambda: oscillator.check(values))
    assert (refused is None) if factor < 1 else (refused[0] == "newmark_dt")
    for space, w_max in ((["--nx", 20, "--length", 20], c_k(2)),  # h_x = 1
                         (["--nx", 4, "--length", 4, "--height", 4, "--ny", 2],
                          c_k(2) * np.sqrt(1.25))):  # 1 x 2 rectangles
        args = ["--method", "newmark", "--newmark-beta", 0, *space, "--degree", 2,
                *uniform(factor * 2.0 / w_max, elements=20)]
        refused = outcome(lambda args=args: before_solve(*args))
        assert (refused is None) if factor < 1 else (refused[0] == "elements")


def test_newmark_without_beta_cannot_hold_a_fixed_end(before_solve):
    """beta = 0 divides a prescribed displacement by beta dt^2: refused with a Dirichlet end
    only, however small the step."""
    args = ["--method", "newmark", "--newmark-beta", 0, "--nx", 20, "--length", 20,
            *uniform(0.01, elements=20)]
    assert outcome(lambda: before_solve(*args)) is None
    assert outcome(lambda: before_solve(*args, "--u0", "sin(x)", "--left", "0"))[0] == \
        "newmark_beta"
    assert outcome(lambda: before_solve(*args, "--height", 2, "--ny", 2, "--u0", "sin(y)",
                                        "--bottom", "0"))[0] == "newmark_beta"


# --- force resolution -----------------------------------------------------------------------

@pytest.mark.parametrize("stabilization", ["none", "projection"])
@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
@pytest.mark.parametrize("degree", [1, 3])
def test_force_resolution_limit(degree, factor, stabilization):
    """A force cos(W t) + sin(W t / 3) with W h at 0.99 and 1.01 of the limit (h = 1, w = 1);
    the stabilization lifts the stability limit, not this one."""
    W = factor * LIMITS[degree]
    h = 1.0
    values = resolve_ode("--degree", degree, "--force", f"cos({W!r}*t) + sin({W / 3!r}*t)",
                         "--stabilization", stabilization, "--t-end", 10 * h,
                         "--elements", 10, "--dt-first", h)
    refused = outcome(lambda: oscillator.check(values))
    assert (refused is None) if factor < 1 else (refused[0] == "force")


# --- size: memory and time ------------------------------------------------------------------

BASE, PER_DOF, PER_LEVEL = 200e6, 2400.0, 64.0  # docs/reliability.md: 2.4 kB a DOF
PER_DOF_2D = 9400.0  # 9.4 kB (N / 1e5)^(1/3) a DOF


def documented_peak(dofs, levels, dimension=1):
    """The peak of a whole-domain PWR solve from the documented rates."""
    per_dof = PER_DOF if dimension == 1 else PER_DOF_2D * (dofs / 1e5) ** (1 / 3)
    return BASE + PER_LEVEL * levels + per_dof * dofs


@pytest.fixture
def machine(monkeypatch):
    """Set the memory this machine has available (bytes, or None: unknown)."""
    import app.checks.guards

    def have(bytes_available):
        monkeypatch.setattr(app.checks.guards, "available_bytes", lambda: bytes_available)

    return have


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
@pytest.mark.parametrize("dimension", [1, 2])
def test_memory_limit_at_the_edge_of_the_budget(dimension, factor, machine, before_solve):
    """A Q2 run whose documented peak is 0.99 or 1.01 of 90 % of the memory available."""
    nx, elements = 40, 100
    args = ["--assembly", "spacetime", "--nx", nx, "--length", 40, "--degree", 2,
            *uniform(0.1, elements)]  # the space-time system's documented rates
    positions = 2 * nx + 1
    if dimension == 2:
        args += ["--height", 10, "--ny", 10]
        positions *= 21
    levels = 2 * elements + 1
    machine(documented_peak(positions * levels, levels, dimension) / (0.9 * factor))
    refused = outcome(lambda: before_solve(*args))
    if factor < 1:
        assert refused is None
    else:
        assert refused[0] == "elements" and "GB of memory" in refused[1]
        assert before_solve(*args, "--allow-large")["allow_large"]


def test_memory_of_slabs_and_ranks(machine):
    """Slabs keep two factored shapes of one slab; two ranks on one machine each hold the
    program and half of the rest, one rank of two on this machine only its half."""
    from app.checks.guards import check_size, wave_budget

    values = wave_values("--nx", 40, "--degree", 2, *uniform(0.1, 100), "--slabs", 10)
    slab = documented_peak(81 * 21, 0) - BASE
    peak = BASE + PER_LEVEL * 201 + 2 * slab
    assert wave_budget(values)[0] == pytest.approx(peak, rel=1e-12)
    for ranks_here, ranks, need in [(1, 1, peak), (2, 2, peak + BASE),
                                    (1, 2, BASE + (peak - BASE) / 2)]:
        for factor in (INSIDE, OUTSIDE):
            machine(need / (0.9 * factor))
            refused = outcome(lambda here=ranks_here, all_=ranks:
                              check_size(wave_budget(values), here, all_, False))
            assert (refused is None) if factor < 1 else (refused[0] == "elements")


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
def test_ode_memory_limit(factor, machine):
    """A 1-DOF ODE of 1e5 cubic elements: 2.4 kB + 64 B a DOF beyond the program."""
    values = resolve_ode("--degree", 3, "--elements", 100000, "--t-end", 1e5)
    dofs = 3 * 100000 + 1
    machine((BASE + (PER_DOF + PER_LEVEL) * dofs) / (0.9 * factor))
    refused = outcome(lambda: oscillator.check(values))
    assert (refused is None) if factor < 1 else (refused[0] == "elements")


# measured whole-domain peaks (one rank): docs/parallel.md table, the Q2 pulse (1D: DOFs,
# bytes); app/checks/guards.py's 2D runs on (x, y, t) hexahedra (degree, nx = ny, elements, bytes)
MEASURED_1D = [(1.7e6, 3.50e9), (3.5e5, 744e6)]
MEASURED_2D = [(2, 20, 113, 5.07e9), (3, 10, 149, 5.99e9), (1, 20, 121, 0.75e9)]


def test_memory_estimate_against_the_measured_peaks():
    """1D: never below a measured peak and at most 1.5x above it; 2D: within 20 % of each
    measured run (the rate's stated 17 %)."""
    from app.checks.guards import wave_budget

    for dofs, measured in MEASURED_1D:
        n = int(round(dofs / 161))  # nx = 80, Q2: 161 positions
        values = wave_values("--nx", 80, "--degree", 2, *uniform(0.1, (n - 1) // 2))
        assert 1.0 <= wave_budget(values)[0] / measured <= 1.5
    for degree, n, elements, measured in MEASURED_2D:
        values = wave_values("--nx", n, "--ny", n, "--height", 20, "--degree", degree,
                             *uniform(0.1, elements))
        assert abs(wave_budget(values)[0] / measured - 1.0) < 0.2, (degree, measured)


def test_time_estimate_against_the_measured_runs():
    """1D: the 1-rank totals of docs/parallel.md (0.90 s at 1.1e5 DOFs, 3.20 s at 3.5e5, 17.6 s at
    1.7e6) within 0.8-1.3x; 2D: the measured 1.0-1.5e-4 s a DOF at 1.9e5-4.3e5 DOFs."""
    from app.checks.guards import wave_budget

    for dofs, seconds in [(1.1e5, 0.90), (3.5e5, 3.20), (1.7e6, 17.6)]:
        values = wave_values("--nx", 80, "--degree", 2, *uniform(0.1, int(dofs / 161) // 2))
        assert 0.8 <= wave_budget(values)[1] / seconds <= 1.3
    for degree, n, elements, _ in MEASURED_2D[:2]:
        values = wave_values("--nx", n, "--ny", n, "--height", 20, "--degree", degree,
                             *uniform(0.1, elements))
        dofs = (degree * n + 1) ** 2 * (degree * elements + 1)
        assert 1.0e-4 <= wave_budget(values)[1] / dofs <= 1.5e-4


@pytest.mark.parametrize("factor", [INSIDE, OUTSIDE])
def test_time_limit_of_one_hour(factor, machine, before_solve):
    """1e-5 s a DOF (1D whole domain), 5e-6 s a Newmark step: refused past 3600 s."""
    machine(None)  # memory unknown: only the time counts
    levels = 2 * 5000 + 1
    positions = int(round(factor * 3600 / 1e-5 / levels))
    refused = outcome(lambda: before_solve("--assembly", "spacetime", "--nx", positions,
                                           "--length", positions, "--degree", 1,
                                           *uniform(0.2, 10000)))
    assert (refused is None) if factor < 1 else (refused[0] == "elements")
    steps = factor * 3600 / 5e-6
    values = resolve_ode("--t-end", 10, "--newmark-dt", 10 / steps)
    refused = outcome(lambda: oscillator.check(values))
    assert (refused is None) if factor < 1 else (refused[0] == "newmark_dt")


def test_ode_system_size_limit():
    """20 coupled DOFs compile in about 20 s and pass; 21 are refused."""
    from app.checks.guards import check_ode_dofs

    check_ode_dofs(20, False, "system")
    with pytest.raises(InputError):
        check_ode_dofs(21, False, "system")
    check_ode_dofs(21, True, "system")


# --- data: finite where it is used ----------------------------------------------------------

@pytest.mark.parametrize("shift, refused", [(0.0, False), (1e-6, True)])
def test_ode_force_finite_up_to_the_last_node(shift, refused):
    """sqrt(T - t) is finite on [0, T]; moved 1e-6 earlier it is NaN at the last node only."""
    values = resolve_ode("--force", f"sqrt({10 - shift!r} - t)", "--t-end", 10)
    assert (outcome(lambda: oscillator.check(values)) is not None) == refused


@pytest.mark.parametrize("key", ["u0", "v0", "force", "exact"])
@pytest.mark.parametrize("shift, refused", [(0.0, False), (1e-6, True)])
def test_wave_data_finite_up_to_the_last_node(key, shift, refused, before_solve):
    """sqrt(L - x) is finite on [0, L]; moved 1e-6 inwards it is NaN at x = L only."""
    expression = f"sqrt({20 - shift!r} - x)"
    if key == "force":
        expression += " * t"
    args = ["--nx", 20, "--length", 20, *uniform(0.2, 10), f"--{key.replace('_', '-')}",
            expression]
    result = outcome(lambda: before_solve(*args))
    assert (result is not None) == refused
    if refused:
        assert result[0] == key and "x = 20" in result[1]


@pytest.mark.parametrize("shift, refused", [(0.0, False), (1e-6, True)])
def test_side_data_finite_up_to_the_last_level(shift, refused, before_solve):
    """A moving end sqrt(T - t) - sqrt(T) (0 at t = 0, as u0 = 0): NaN at t = T only once
    moved 1e-6 earlier."""
    T = 9.5 * 0.2  # the t_end of uniform(0.2, 10), to its last bit
    end = f"sqrt({T - shift!r} - t) - sqrt({T - shift!r})"
    result = outcome(lambda: before_solve("--nx", 20, "--length", 20, *uniform(0.2, 10),
                                          "--u0", "0", "--right", end))
    assert (result is not None) == refused
    if refused:
        assert result[0] == "right" and "t = 1.9" in result[1]
