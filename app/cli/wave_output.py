"""What a wave run writes: XDMF/VTX fields, the u(x) series, the final CSV, the plot, the JSON.

Every file is written whole or not at all (app/io/output.py); the whole field's XDMF and HDF5
collectively by all ranks, the u(x) series (app/io/series.py) and the small files by rank 0.
The outputs take a :class:`app.problems.results.WaveResult`, whichever method made it.
"""


import time

import numpy as np

from app.adapt.adapt_triangles import block_grid
from app.cli.wave_options import output_files, slab_mode
from app.io.output import write_csv, write_json, write_report
from app.io.plots import plot_mesh_density, plot_snapshots, plot_spacetime, plot_triangles
from app.io.series import SeriesWriter, lattice_cells
from app.problems.results import WaveResult, exact_at, stability_note
from app.problems.spatial_mesh import file_mesh
from app.problems.wave_problem import spatial_extent
from meshes.mesh_file import extrude_file_mesh, point_keys
from meshes.spacetime import create_spacetime_mesh, spatial_levels

__all__ = ["refined_field", "series_mesh", "series_writer", "write_level_files",
           "write_outputs"]


def series_writer(values, comm, files):
    """The u(x) series' writer of a run that writes it as it goes, and in slabs (where the
    whole field is never in memory at once) the space-time field's too (staged); with
    --adapt the series on its changing meshes is FILE.xdmf itself."""
    names = output_files(values)["xdmf"]
    if values.get("adapt"):  # FILE.xdmf is the series, a mesh per graded slab
        return SeriesWriter(files.stage(names[1]), series_mesh(values), comm)
    field = files.stage(names[1]) if slab_mode(values) else None
    return SeriesWriter(files.stage(names[3]), series_mesh(values), comm, field=field)


def write_outputs(values, result: WaveResult, comm):
    """XDMF and VTX (all ranks), then CSV, PNG and JSON (rank 0), into the run's staging
    folders, then all of them in place together (:meth:`app.io.output.RunFiles.commit`)."""
    timings, report, files = result.timings, result.report, result.files
    start = time.perf_counter()
    with timings("output"):
        if values["xdmf"] and result.grid is not None:
            write_xdmf(values, result.grid, comm, files, series=not result.series_written)
        if values["vtx"]:
            # deferred: loads DOLFINx, UFL, MPI
            from app.common.compat import write_vtx

            write_vtx(files.stage(values["vtx"]), result.solution if result.solution is not
                      None else refined_field(values, result.grid, comm))
        if comm.rank == 0:
            if values["final_csv"]:
                write_final_csv(files.stage(values["final_csv"]), result)
            write_level_files(values, result, files)
            if values["plot"]:
                plot(values, result, files.stage(values["plot"]))
            if values["json"]:
                write_report(files.stage(values["json"]), report, timings, start)
        files.commit()
    report.setdefault("timings_s", timings.rounded())


def write_final_csv(path, result: WaveResult):
    """x,u,v (2D: x,y,u,v; 3D: x,y,z,u,v) at t = T, one row per position; a vector unknown
    has a column per component (x,y,ux,uy,vx,vy). Positions run x fastest, then y, then z:
    sorted by z, then y, then x."""
    space = ["x"] if result.x_levels.ndim == 1 else list("xyz"[:result.x_levels.shape[1]])
    u = result.u_final[0]
    fields = ["u", "v"] if u.ndim == 1 else \
        [f"{f}{name}" for f in "uv" for name in space[:u.shape[1]]]
    rows = np.column_stack([result.x_levels, u, result.v_final])
    write_csv(path, space + fields, rows.tolist())


def write_level_files(values, result: WaveResult, files):
    """--probe-csv (t, then u at each point), --energy (t, kinetic, potential, energy) at
    every time level, and --checkpoint (the state at T that --restart continues)."""
    # deferred: loads MPI
    from app.problems.monitor import probe_label

    found = result.monitored or {}
    times = found.get("times")
    if values.get("probe_csv"):
        header = ["t"] + [probe_label(p) for p in values["probe_points"]]
        write_csv(files.stage(values["probe_csv"]), header,
                  np.column_stack([times, found["probes"]]).tolist())
    if values.get("energy"):
        energy = found["energy"]
        write_csv(files.stage(values["energy"]), ["t", "kinetic", "potential", "energy"],
                  np.column_stack([times, energy, energy.sum(axis=1)]).tolist())
    if values.get("checkpoint"):
        # deferred: loads MPI
        from app.io.state_files import checkpoint_data

        write_json(files.stage(values["checkpoint"]), checkpoint_data(
            values, result.report["t_end"], result.x_levels, result.u_final[0],
            result.v_final, result.reaction))


def write_xdmf(values, grid, comm, files, series=True):
    """The field on a refined Q1 mesh (every Q_k node a vertex) and, with ``series``, u(x)
    as a time series, into the run's staging folder (the HDF5 files beside their XDMF)."""
    # deferred: loads DOLFINx, UFL, MPI
    from dolfinx.io import XDMFFile

    names = output_files(values)["xdmf"]
    u1 = refined_field(values, grid, comm)
    with XDMFFile(comm, str(files.stage(names[1])), "w") as out:
        out.write_mesh(u1.function_space.mesh)
        out.write_function(u1)
    if series:
        with SeriesWriter(files.stage(names[3]), series_mesh(values), comm) as writer:
            writer.write(grid)


def refined_field(values, grid, comm):
    """The grid's field as a Q1 function on the space-time mesh through every Q_k node
    (the spatial mesh refined k times a cell, extruded through the grid's time levels)."""
    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    if values.get("mesh") is not None:  # the file's mesh through every Q_k node, extruded

        mesh = extrude_file_mesh(comm, file_mesh(values), grid.t_levels, [],
                                 values["degree"])[0]
    else:
        extent, cells = spatial_extent(values)
        mesh, _ = create_spacetime_mesh(comm, extent, [n * values["degree"] for n in cells],
                                        grid.t_levels)
    return nodal_function(function_space(mesh, lagrange_element(
        mesh.topology.cell_type.name, 1)), grid)


def nodal_function(V, grid):
    """A Q1 function on a mesh whose vertices are grid points, filled from the grid."""
    # deferred: loads DOLFINx, UFL, MPI
    from dolfinx import fem

    owned = V.dofmap.index_map.size_local
    u = fem.Function(V)
    u.name = "u"
    u.x.array[:owned] = grid.fetch(grid.indices_of(V.tabulate_dof_coordinates()[:owned]))
    u.x.scatter_forward()
    return u


def plot(values, result: WaveResult, path):
    """The picture of a run (rank 0): in one space dimension u over (x, t) as the paper's
    figure 8 and the final profile; on a rectangle snapshots of u(x, y) and, with an exact
    solution, u and the error at T (:func:`snapshot_panels`)."""
    exact, x = result.exact, result.x_levels
    if result.meshes is not None:  # --adapt: the mesh density over (x, t)
        if x.ndim == 1 or isinstance(result.meshes[0][2], tuple):
            # vertices in x: the interval's, a product mesh's first axis
            label = "cells a unit length in x (1/h_x)"
            bands = [(start, end, vertices, 1.0 / np.diff(vertices))
                     for start, end, layout in result.meshes
                     for vertices in [layout[0] if isinstance(layout, tuple) else layout]]
        else:  # the blocks' columns: how much of the height is fine
            label, edges = "fine share of the height (fine blocks / blocks)", \
                block_grid(values)[0]
            bands = [(start, end, edges, marked.mean(axis=0))
                     for start, end, marked in result.meshes]
        plot_mesh_density(path, f"{values['scene'] or 'wave'}: P{values['degree']}, graded "
                                "slabs", bands, label, x, result.u_final[0],
                          exact_at(exact, x, values["t_end"]) if exact is not None else None)
        return
    report = result.report
    slabs = f", {report['slabs']} slabs" if report.get("slabs") else ""
    cells = f"{report['cells']} cells" if values["mesh"] is not None else \
        " x ".join(str(values[key]) for key in ("nx", "ny") if values[key] is not None)
    space = f"Q{values['degree']}"
    if values["mesh"] is not None:
        space = file_mesh(values).space(values["degree"])
    title = (f"{values['scene'] or 'wave'}: {space}, {cells} x "
             f"{report['elements']} elements{slabs}, {stability_note(report)}")
    if values["mesh"] is not None:
        return plot_mesh_file(values, result, path, title)
    t, field = result.plot_field
    if x.ndim == 1:
        profile_exact = exact(x, t[-1]) if exact is not None else None
        plot_spacetime(path, title, x, t, field, result.u_final[0], profile_exact)
    else:
        across = int(np.count_nonzero(x[:, 1] == x[0, 1]))
        plot_snapshots(path, title, x[:across, 0], x[::across, 1], snapshot_panels(result))


def plot_mesh_file(values, result: WaveResult, path, title):
    """u_h at T on a plane mesh file, drawn on triangles through its nodes (a
    quadrilateral's refined Q1 cells cut in two, a triangle's vertices), and with an exact
    solution u and the error u_h - u at T: the values at those nodes (rank 0)."""
    spatial, k = file_mesh(values), values["degree"]
    points, cells = spatial.refined(k) if spatial.cell == "quadrilateral" else \
        (spatial.points, spatial.cells)
    triangles = cells if cells.shape[1] == 3 else \
        np.concatenate([cells[:, [0, 1, 2]], cells[:, [0, 2, 3]]])
    where = {key: i for i, key in enumerate(map(tuple, point_keys(
        result.x_levels, spatial.extent).tolist()))}
    rows = np.array([where[key] for key in map(tuple, point_keys(
        points, spatial.extent).tolist())])
    t_end = float(result.report["t_end"])
    u = np.asarray(result.u_final[0])[rows]
    panels = [(f"u_h, t = {t_end:.4g}", u)]
    if result.exact is not None:
        exact = exact_at(result.exact, result.x_levels[rows], t_end)
        panels += [(f"exact u, t = {t_end:.4g}", exact),
                   (f"error u_h - u, t = {t_end:.4g}", u - exact)]
    plot_triangles(path, title, result.x_levels[rows], triangles, panels)


def snapshot_panels(result: WaveResult) -> list:
    """The panels of a rectangle's picture: (label, values over the positions as an array
    (y, x), on the snapshots' shared colour scale or not).

    u_h at each plotted time level, its DOF values as they are; with an exact solution also
    u at T and the error u_h - u at T (its own scale) at the same nodes.
    """
    t, field = result.plot_field
    points = result.x_levels
    shape = (-1, int(np.count_nonzero(points[:, 1] == points[0, 1])))
    panels = [(f"t = {time:.4g}", row.reshape(shape), True) for time, row in zip(t, field)]
    if result.exact is not None:
        exact = exact_at(result.exact, points, t[-1])
        panels += [(f"exact, t = {t[-1]:.4g}", exact.reshape(shape), True),
                   (f"error u_h - u, t = {t[-1]:.4g}", (field[-1] - exact).reshape(shape),
                    False)]
    return panels


def series_mesh(values) -> tuple[np.ndarray, np.ndarray]:
    """(points (n, 2), cells) of the series' mesh: a vertex at every spatial Q_k node;
    intervals (a 0 for y) in one space dimension, counter-clockwise quadrilaterals on a
    rectangle (points x fastest, then y) or a mesh file (its refined Q1 mesh)."""
    if values.get("mesh") is not None:
        points, cells = file_mesh(values).refined(values["degree"])
        return np.asarray(points, dtype=float)[:, :2], np.asarray(cells, dtype=np.int64)
    lines = spatial_levels(*spatial_extent(values), values["degree"])
    if len(lines) == 1:
        (x,) = lines
        first = np.arange(len(x) - 1)
        return np.column_stack([x, np.zeros_like(x)]), np.column_stack([first, first + 1])
    x, y = lines
    grid_y, grid_x = np.meshgrid(y, x, indexing="ij")
    return np.column_stack([grid_x.ravel(), grid_y.ravel()]), lattice_cells((len(x), len(y)))
