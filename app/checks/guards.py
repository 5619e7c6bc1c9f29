"""Checks of a run before any work: data that is finite where it is used, and a size that fits.

Data (initial values, forces, side data, exact solutions) are evaluated at the points where
the program will interpolate or integrate them: the exact node coordinates of the mesh that
will be built (not the mesh's own coordinates, which carry round-off) and Gauss points of
every cell. A value that is not finite is refused, naming the option, instead of surfacing
as a C compiler error, a NaN solution or an ``Infinity`` in the JSON.

The size guard estimates a run's peak memory and its time from the options alone, before a
single array of the run is allocated, and refuses what cannot fit this machine, with the
estimate and the way out. ``--allow-large`` overrides it.
"""

import numpy as np

from app.common.errors import InputError
from app.problems.exact import wave_exact_solution
from app.problems.spatial_mesh import (
    BOX_SIDES,
    boundary_data,
    file_mesh,
    gauss_cloud,
    node_cloud,
    side_clouds,
    space_dimension,
)
from app.problems.wave_problem import SPACE_NAMES, spatial_extent
from meshes.grading import refined_levels
from meshes.spacetime import spatial_levels

__all__ = ["check_finite", "check_ode_data", "check_ode_dofs", "check_size", "check_wave_data",
           "check_wave_size", "fine_grid_bytes", "gauss_points", "ode_budget", "side_points",
           "spatial_samples", "tensor_grid_entries", "wave_budget"]

# measured: peak memory of a whole-domain solve (MUMPS, Q1-Q3) is 2.1-2.4 kB a DOF beyond
# the ~200 MB of the program itself; a slab run keeps two factored shapes
BYTES_PER_DOF = 2400.0
# measured in two space dimensions (whole domain, MUMPS, free square, Q1-Q3, 2.1e4-4.3e5
# DOFs, peak_rss_mb of one rank): 3.4-13.5 kB a DOF beyond the program, growing with the
# size as nested dissection of a 3D grid fills, like N^(1/3); 9.4 kB (N / 1e5)^(1/3) is
# within 17 % of each run (a constant would be 38 % off), e.g. Q2 3.8e5 DOFs 5.07 GB
# (estimate 5.8), Q3 4.3e5 5.99 GB (6.7), Q1 5.4e4 0.75 GB (0.62)
BYTES_PER_DOF_2D = 9400.0
BASE_BYTES = 200e6
AXIS_BYTES_PER_LEVEL = 64.0  # the time axis, its levels and the per-level outputs
SECONDS_PER_DOF = 1e-5       # whole-domain analysis + factorization + substitution
# measured in two space dimensions (whole domain, 1.9e5-4.3e5 DOFs): 1.0-1.5e-4 s a DOF;
# the factorization's work grows faster than its fill, so the rate grows as that does
SECONDS_PER_DOF_2D = 1.2e-4
# the tensor path and the baselines (one spatial factor per distinct shift, docs/meshes.md):
# peak memory beyond the program per spatial position and k^2 (the first element's coupled
# factor leads), at a reference size, growing as (positions / reference)^growth; measured
# with --assembly tensor and PETSc's LU in serial, 10 elements: 2D Q1 4.3e3 B at 1.6e5
# positions (3.7e3 at 4.0e4), Q2 1.8e4 (4.2 k^2 would say 1.7e4); 3D Q1 1.4e4 at 9.3e3
STEP_BYTES = {1: 9600.0, 2: 4300.0, 3: 14000.0}
STEP_REFERENCE = {1: 1e5, 2: 1.6e5, 3: 9.3e3}
STEP_GROWTH = {1: 0.0, 2: 0.11, 3: 0.33}
# and the time of the run's factorizations and solves per position and k^2, likewise: 2D Q1
# 3.6e-4 s at 1.6e5 (1.3e-4 at 4.0e4: growth 0.7), Q2 1.2e-3; 3D Q1 2.4e-3 at 9.3e3
STEP_SECONDS = {1: 1e-5, 2: 3.6e-4, 3: 2.4e-3}
STEP_SECONDS_GROWTH = {1: 0.0, 2: 0.7, 3: 1.0}
SECONDS_PER_SLAB = 1e-3      # a later slab's fixed cost
SECONDS_PER_STEP = 5e-6      # a time step's fixed cost (plus 1e-7 s a DOF)
# measured (bench/xdmf.py, 101-3201 positions, 4001 levels): the u(x) series of --xdmf
# costs 1.0e-4 s a level (its HDF5 dataset and XDMF grid) plus 5e-8 s a value; it is
# written by rank 0 alone
SERIES_SECONDS_PER_LEVEL = 1e-4
SERIES_SECONDS_PER_VALUE = 5e-8
TIME_LIMIT = 3600.0
MATRIX_BYTES_PER_ENTRY = 12.0  # an AIJ entry: its value and its column index (32 bits)
MAX_ODE_DOFS = 20            # FFCx unrolls the n x n matrices: 20 DOFs compile in ~20 s
CHUNK = 1 << 20              # points evaluated at once


def gauss_points(nodes, count: int) -> np.ndarray:
    """``count`` Gauss-Legendre points in every interval of the sorted ``nodes``."""
    nodes = np.asarray(nodes, dtype=float)
    points = (np.polynomial.legendre.leggauss(count)[0] + 1.0) / 2.0
    return (nodes[:-1, None] + np.diff(nodes)[:, None] * points[None, :]).ravel()


def check_finite(key: str, expression, label: str | None = None, cloud: dict | None = None,
                 **points) -> None:
    """Refuse ``expression`` (an app.inputs.expressions.Expression, or a numpy function when
    ``expression`` is callable, named by ``label``) where it is not finite at the points.

    ``points`` maps each variable to a 1D array; the check runs over their tensor grid, in
    chunks, so that no large array is made. ``cloud`` maps variables to arrays of one
    length that go together, point by point (the nodes of a mesh file), in place of a grid
    of them; ``points`` may then hold one more variable (t).
    """
    names = list(points)
    grids = [np.asarray(points[name], dtype=float) for name in names]
    if cloud:
        inner_names = list(cloud)
        inner = np.stack([np.asarray(cloud[n], dtype=float).ravel() for n in inner_names], -1)
        outer_names, outer = names, grids[0] if grids else np.zeros(1)
    else:
        inner_names, outer_names = names[:-1], names[-1:]
        outer = grids[-1] if grids else np.zeros(1)
        inner = np.stack([g.ravel() for g in np.meshgrid(*grids[:-1], indexing="ij")], -1) \
            if len(grids) > 1 else np.zeros((1, 0))
    step = max(1, CHUNK // max(len(inner), 1))
    for start in range(0, len(outer), step):
        last = np.repeat(outer[start:start + step], len(inner))
        columns = [np.tile(inner[:, i], len(last) // len(inner)) for i in range(inner.shape[1])]
        arguments = dict(zip(inner_names + outer_names, columns + [last]))
        with np.errstate(all="ignore"):
            values = expression(**arguments) if callable(expression) else \
                expression.evaluate(**arguments)
        bad = ~np.isfinite(values)
        if np.any(bad):
            where = np.argmax(bad)
            at = ", ".join(f"{n} = {float(a[where]):.6g}" for n, a in arguments.items())
            text = label or getattr(expression, "text", "")
            text = text if len(text) <= 60 else text[:57] + "..."
            raise InputError(key, f"{text!r} is {float(np.ravel(values)[where])} at "
                                  f"{at or 'every point'}: data must be finite where it is "
                                  "used")


def spatial_nodes(values: dict) -> list:
    """The node coordinates of each spatial direction of a wave run (x, and y in 2D)."""
    return spatial_levels(*spatial_extent(values), values["degree"])


def side_points(values: dict) -> dict:
    """The spatial nodes of each side, by side name, as keyword arguments of an expression:
    x = 0 and x = L in one space dimension; in two each side's line of nodes; on a mesh
    file the nodes of each named part with data (paired x and y)."""
    if values.get("mesh") is not None:
        return side_clouds(values)

    nodes = spatial_nodes(values)
    if len(nodes) == 1:
        return {"left": {"x": nodes[0][0]}, "right": {"x": nodes[0][-1]}}
    points = {}
    for i, (low, high) in enumerate(zip(BOX_SIDES[:2 * len(nodes):2], BOX_SIDES[1::2])):
        for side, end in ((low, slice(None, 1)), (high, slice(-1, None))):
            points[side] = {name: line[end] if j == i else line
                            for j, (name, line) in enumerate(zip(SPACE_NAMES, nodes))}
    return points


def check_wave_data(values: dict, axis) -> None:
    """Every expression of a wave run, finite at its nodes and quadrature points."""
    k, data = values["degree"], boundary_data(values)
    at_nodes, everywhere, inner = spatial_samples(values)
    t_nodes, t_levels = axis.nodes, axis.levels(k)
    for key in ("u0", "v0"):
        check_finite(key, values[key], **at_nodes)
    if not values["force"].is_zero():
        t_all = [t_levels, gauss_points(t_nodes, k + 4)]
        if values["method"] == "gauss":  # its stage times
            t_all.append(gauss_points(t_nodes, values["stages"] or k))
        check_finite("force", values["force"], **everywhere, t=np.concatenate(t_all))
    paired = values.get("mesh") is not None
    for key, points in side_points(values).items():
        if data.get(key, "free") != "free":
            name = "boundary" if key in (values.get("boundary") or {}) else key
            if len(points) == 1:  # an end: data in t alone
                check_finite(key, data[key], t=t_levels)
            else:
                check_finite(name, data[key], **({"cloud": points} if paired else points),
                             t=t_levels)
    if values["exact"] == "reflections":
        # d'Alembert's solution takes only values of u0 on [0, L]: finite where u0 is, at
        # its nodes and at the Gauss points of the cells (no (x, t) grid of the whole run)
        check_finite("exact", values["u0"], "the solution by reflections of u0",
                     x=everywhere["x"])
    elif values["exact"] is not None:
        exact = wave_exact_solution(values)
        label = values["exact"].text
        check_finite("exact", exact, label, **at_nodes, t=np.array([t_nodes[-1]]))
        if values["method"] == "pwr":
            check_finite("exact", exact, label, **inner, t=gauss_points(t_nodes, k + 3))


def spatial_samples(values: dict) -> tuple[dict, dict, dict]:
    """Where the data of a wave run are checked in space, as keyword arguments of
    :func:`check_finite`: the nodes, the nodes and k + 4 Gauss points of every cell, and
    k + 3 Gauss points of every cell (a grid on a box, a cloud on a mesh file)."""
    k = values["degree"]
    if values.get("mesh") is not None:
        nodes, gauss = node_cloud(values), gauss_cloud(values, k + 4)
        return ({"cloud": nodes}, {"cloud": {n: np.concatenate([nodes[n], gauss[n]])
                                             for n in nodes}},
                {"cloud": gauss_cloud(values, k + 3)})
    nodes = spatial_nodes(values)
    extent, cells = spatial_extent(values)
    names = SPACE_NAMES[:len(nodes)]

    def gauss(count):
        return [gauss_points(np.linspace(0.0, e, n + 1), count) for e, n in zip(extent, cells)]

    return (dict(zip(names, nodes)),
            {n: np.concatenate([line, g]) for n, line, g in zip(names, nodes, gauss(k + 4))},
            dict(zip(names, gauss(k + 3))))


def check_ode_data(problem, nodes, degree: int) -> None:
    """The forces of an ODE run, finite at its time nodes and quadrature points."""
    t = np.concatenate([refined_levels(nodes, degree), gauss_points(nodes, degree + 4)])
    for force in problem.forces:
        if force is not None:
            check_finite("force", force, t=t)


def available_bytes() -> float | None:
    """Memory this machine can still give (MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024.0
    except OSError:
        pass
    return None


def factor_bytes(dofs: float, dimension: int) -> float:
    """The memory of a PWR system of ``dofs`` unknowns beyond the program itself, in one or
    two space dimensions (the measured rates above)."""
    if dimension == 1:
        return BYTES_PER_DOF * dofs
    return BYTES_PER_DOF_2D * (dofs / 1e5) ** (1.0 / 3.0) * dofs


def solve_seconds(dofs: float, dimension: int) -> float:
    """The time of assembling and factoring a PWR system of ``dofs`` unknowns (the measured
    rates above)."""
    if dimension == 1:
        return SECONDS_PER_DOF * dofs
    return SECONDS_PER_DOF_2D * (dofs / 3e5) ** (1.0 / 3.0) * dofs


def wave_budget(values: dict, components: int = 1) -> tuple:
    """(peak bytes, seconds, what to change, the option to name) of a wave run, from the
    options alone; ``components`` of the unknown at each node (2 for a plane vector)."""
    k = values["degree"]
    positions, elements = values["nx"] * k + 1, values["elements"]
    if values.get("mesh") is not None:  # the P_k (Q_k) nodes of the file's cells

        positions = len(file_mesh(values).lagrange_nodes(k))
    elif values.get("height") is not None:
        positions *= values["ny"] * k + 1
        if values.get("depth") is not None:
            positions *= values["nz"] * k + 1
    positions *= components
    levels = elements * k + 1
    axis_bytes = AXIS_BYTES_PER_LEVEL * levels
    if values["method"] != "pwr" or values.get("assembly") == "tensor":
        return stepping_budget(values, positions, axis_bytes)
    slabs = values["slabs"]
    if values["slab_length"] is not None:
        slabs = min(elements, int(np.ceil(values["t_end"] / values["slab_length"])))
    flat = values.get("height") is None and values.get("mesh") is None
    dimension = 1 if flat else 2
    series_s = levels * (SERIES_SECONDS_PER_LEVEL + SERIES_SECONDS_PER_VALUE * positions) \
        if values.get("xdmf") else 0.0
    if not slabs:
        dofs = positions * levels
        return (BASE_BYTES + axis_bytes + factor_bytes(dofs, dimension),
                solve_seconds(dofs, dimension) + series_s,
                "solve in slabs (--slabs N) or use fewer elements", "elements")
    slab_dofs = positions * (int(np.ceil(elements / slabs)) * k + 1)
    factor_s = solve_seconds(slab_dofs, dimension)  # the first slab; a later one substitutes
    return (BASE_BYTES + axis_bytes + 2 * factor_bytes(slab_dofs, dimension),
            slabs * (SECONDS_PER_SLAB + factor_s / 10) + factor_s + series_s,
            "more slabs (--slabs N) or fewer elements", "elements")


def stepping_budget(values: dict, positions: int, axis_bytes: float) -> tuple:
    """(peak bytes, seconds, advice, option) of a run on the semi-discrete system (the
    baselines, --assembly tensor): the spatial factors of its shifts, k^2 times one
    position's bytes (k the degree of PWR or the stages of Gauss-Legendre, 1 for Newmark),
    and the elements' solves; the rates above."""
    d = space_dimension(values)
    k = {"newmark": 1, "gauss": values.get("stages") or values["degree"]}.get(
        values["method"], values["degree"])
    scale = positions / STEP_REFERENCE[d]
    peak = STEP_BYTES[d] * k ** 2 * scale ** STEP_GROWTH[d] * positions
    seconds = STEP_SECONDS[d] * k ** 2 * scale ** STEP_SECONDS_GROWTH[d] * positions
    return (BASE_BYTES + axis_bytes + peak,
            seconds + values["elements"] * (SECONDS_PER_STEP + 1e-7 * k * positions),
            "fewer --elements", "elements")


def ode_budget(values: dict, n: int) -> tuple:
    """(peak bytes, seconds, what to change, the option to name) of an ODE run of n DOFs
    (the Newmark baseline keeps every step: 3 n numbers a step)."""
    dofs = n * (values["elements"] * values["degree"] + 1)
    peak = BASE_BYTES + (BYTES_PER_DOF + AXIS_BYTES_PER_LEVEL) * dofs
    for key in ("newmark_dt", "gauss_dt"):
        if values.get(key) is None:
            continue
        steps = values["t_end"] / values[key]
        if steps * SECONDS_PER_STEP > SECONDS_PER_DOF * dofs:
            return (max(peak, BASE_BYTES + 3 * 8.0 * n * steps), steps * SECONDS_PER_STEP,
                    f"a larger --{key.replace('_', '-')}", key)
    return peak, SECONDS_PER_DOF * dofs, "fewer --elements", "elements"


def check_size(budget: tuple, ranks_here: int, ranks: int, allow: bool) -> None:
    """Refuse a run whose memory (on this machine's ranks) or time would not fit."""
    peak, seconds, advice, key = budget
    need = BASE_BYTES * ranks_here + (peak - BASE_BYTES) * ranks_here / ranks
    have = available_bytes()
    if allow:
        return
    if have is not None and need > 0.9 * have:
        raise InputError(key, f"needs about {need / 1e9:.3g} GB of memory, this machine has "
                              f"{have / 1e9:.3g} GB available: {advice}, or pass "
                              "--allow-large")
    if seconds / ranks > TIME_LIMIT:
        raise InputError(key, f"would take about {seconds / ranks / 3600:.3g} hours: {advice}, "
                              "or pass --allow-large")


def tensor_grid_entries(cells: list, k: int) -> int:
    """The nonzeros of a mass or stiffness matrix of Q_k on a tensor grid of ``cells`` per
    axis: two nodes couple where they share a cell along every axis, so the count is the
    product of the axes' P_k counts, the k n + 1 nodes and the k (k + 1) ordered pairs of
    distinct nodes of each of the n cells."""
    return int(np.prod([k * n + 1 + n * k * (k + 1) for n in cells]))


def fine_grid_bytes(values: dict) -> float:
    """What --adapt's nested meshes keep of the fine grid for the whole run: its M and K
    (and the graded mesh's P^T M P, P^T K P, at most as large), and P, (k + 1)^d entries a
    fine node at most."""
    cells = [values[key] for key in ("nx", "ny", "nz") if values.get(key) is not None]
    k = values["degree"]
    positions = int(np.prod([k * n + 1 for n in cells]))
    entries = 4 * tensor_grid_entries(cells, k) + positions * (k + 1) ** len(cells)
    return MATRIX_BYTES_PER_ENTRY * entries


def check_wave_size(values: dict, components: int, ranks_here: int, ranks: int) -> None:
    """The size guard of a wave run. It names the spatial option (the largest of --nx, --ny,
    --nz, or --mesh) and not --elements when one time element alone already does not fit;
    with --adapt on the tensor path first the fine grid's matrices alone
    (:func:`fine_grid_bytes`), which its nested meshes keep for the whole run."""
    counts = [key for key in ("nx", "ny", "nz") if values.get(key) is not None]
    key = "mesh" if values.get("mesh") is not None else max(counts, key=lambda k: values[k])
    if values.get("adapt") and values.get("assembly") == "tensor" and key != "mesh" and \
            values.get("adapt_cells") != "triangle":
        matrices = fine_grid_bytes(values) * components
        check_size((BASE_BYTES + matrices, 0.0, f"--adapt's fine grid: its matrices alone "
                    f"({matrices / 1e9:.3g} GB) do not fit; a smaller --{key}", key),
                   ranks_here, ranks, values["allow_large"])
    one = wave_budget(dict(values, elements=1, slabs=None, slab_length=None), components)
    advice = "a coarser mesh" if key == "mesh" else f"a smaller --{key}"
    check_size((*one[:2], advice, key), ranks_here, ranks, values["allow_large"])
    check_size(wave_budget(values, components), ranks_here, ranks, values["allow_large"])


def check_ode_dofs(n: int, allow: bool, key: str) -> None:
    """Refuse an ODE system whose forms would compile for minutes or hours."""
    if n > MAX_ODE_DOFS and not allow:
        raise InputError(key, f"{n} DOFs: the PWR forms of more than {MAX_ODE_DOFS} coupled "
                              "DOFs compile for minutes (FFCx writes out the n x n "
                              "matrices), or pass --allow-large")
