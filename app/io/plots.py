"""Pictures a person would rather look at than read. matplotlib is imported only here."""

import numpy as np

from app.io.output import atomic_path

EXACT_DASHES = (0, (5, 3))  # the exact curve: dashed, drawn above the discrete one
EXACT_ZORDER = 3


def _pyplot():
    # deferred: loads Matplotlib
    import matplotlib

    matplotlib.use("Agg")
    # deferred: loads Matplotlib
    import matplotlib.pyplot as plt

    return plt


def plot_time_history(path, title, pwr, nodes, exact=None, baseline=None, component=0):
    """Displacement against time: PWR solution, its nodes, the exact solution and Newmark.

    ``pwr`` and ``exact`` are (t, u) pairs sampled finely, ``nodes`` the PWR time nodes
    (t, u), ``baseline`` the Newmark curve: ((t, u) finely, (t, u) at its steps, label). As
    the paper's figures 3-7.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
    if exact is not None:  # dashed and on top: where PWR is right it shows through
        ax.plot(exact[0], exact[1][:, component], color="black", lw=1.1, ls=EXACT_DASHES,
                label="exact", zorder=EXACT_ZORDER)
    if baseline is not None:
        (t, u), (t_steps, u_steps), label = baseline
        ax.plot(t, u[:, component], color="tab:red", lw=0.9, label=label)
        ax.plot(t_steps, u_steps[:, component], "x", color="tab:red", ms=4)
    ax.plot(pwr[0], pwr[1][:, component], color="tab:blue", lw=1.4, label="PWR (present)")
    ax.plot(nodes[0], nodes[1][:, component], "o", color="tab:blue", ms=3, mfc="white")
    ax.set_xlabel("t")
    ax.set_ylabel("u" if pwr[1].shape[1] == 1 else f"u{component}")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format=str(path).rsplit(".", 1)[-1])
    plt.close(fig)


def plot_spacetime(path, title, x, t, field, final, final_exact=None):
    """u over the (x, t) plane, x across and t up (the paper's figure 8), and u(x, T)."""
    plt = _pyplot()
    fig, (ax, side) = plt.subplots(1, 2, figsize=(10, 5.2), constrained_layout=True,
                                   gridspec_kw={"width_ratios": [1.6, 1]})
    limit = max(abs(field.min()), abs(field.max()), 1e-300)
    mesh = ax.pcolormesh(x, t, field, shading="gouraud", cmap="RdBu_r", vmin=-limit,
                         vmax=limit)
    fig.colorbar(mesh, ax=ax, shrink=0.85, pad=0.02).set_label("u_h(x, t)")
    ax.set_xlabel("x")
    ax.set_ylabel("t")
    ax.set_title(title, fontsize=9)
    _final_profile(side, x, final, final_exact, t[-1], "final profile")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def _final_profile(side, x, final, final_exact, t_end, title):
    """u_h(x, T) beside a space-time picture, the exact profile dashed on top of it."""
    side.plot(x, final, color="tab:blue", lw=1.3, marker="o", ms=2.5, label="PWR")
    if final_exact is not None:  # dashed and on top of PWR, which would hide it
        side.plot(x, final_exact, color="black", ls=EXACT_DASHES, lw=1.1, label="exact",
                  zorder=EXACT_ZORDER)
    side.set_xlabel("x")
    side.set_ylabel(f"u(x, T = {t_end:g})")
    side.set_title(title, fontsize=9)
    side.grid(alpha=0.3)
    side.legend(fontsize=8)


def plot_mesh_density(path, title, bands, label, x, final, final_exact=None):
    """A measure of each graded mesh's fineness over the (x, t) band it served (``bands``:
    (start, end, x edges, a value between each two), its colour bar ``label``), and
    u(x, T) (on a rectangle every node's u against its x)."""
    plt = _pyplot()
    fig, (ax, side) = plt.subplots(1, 2, figsize=(10, 5.2), constrained_layout=True,
                                   gridspec_kw={"width_ratios": [1.6, 1]})
    low = min(rows.min() for *_, rows in bands)
    high = max(rows.max() for *_, rows in bands)
    for start, end, edges, rows in bands:
        shown = ax.pcolormesh(edges, [start, end], rows[None, :], cmap="viridis",
                              vmin=low, vmax=max(high, low * (1 + 1e-9)), shading="flat")
    fig.colorbar(shown, ax=ax, shrink=0.85, pad=0.02, label=label)
    ax.set_xlabel("x")
    ax.set_ylabel("t")
    ax.set_title(f"{title}: {len(bands)} meshes", fontsize=9)
    order = np.argsort(x if x.ndim == 1 else x[:, 0], kind="stable")
    _final_profile(side, (x if x.ndim == 1 else x[:, 0])[order], final[order],
                   None if final_exact is None else final_exact[order], bands[-1][1],
                   "final profile (last mesh's nodes)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_panels(path, title, panels):
    """Stacked time histories; each panel a list of (label, t, u, style) curves.

    A curve labelled "... nodes" takes the colour of the curve before it and stays out of
    the legend.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.9 * len(panels) + 0.6),
                             constrained_layout=True, squeeze=False)
    for ax, curves in zip(axes[:, 0], panels):
        colour = None
        for label, t, u, style in curves:
            nodes = label.endswith(" nodes")
            style = {"lw": 1.3, **style}
            if nodes:
                style.update(color=colour, mfc="white")
            line, = ax.plot(t, u, label=None if nodes else label, **style)
            colour = line.get_color()
        ax.set_xlabel("t")
        ax.set_ylabel("u")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_snapshots(path, title, x, y, panels, columns=3, shared_label="u(x, y)"):
    """Colour maps of u(x, y), three a row: ``panels`` are (label, values (len(y), len(x)),
    shared); the shared ones on one symmetric colour scale (its bar labelled
    ``shared_label``), each other one on its own (labelled by its panel's label up to the
    first comma)."""
    plt = _pyplot()
    rows = -(-len(panels) // columns)
    width = 10.0
    height = rows * (0.8 * width / columns * (y[-1] - y[0]) / (x[-1] - x[0]) + 0.7) + 0.9
    fig, axes = plt.subplots(rows, columns, figsize=(width, height), constrained_layout=True,
                             squeeze=False)
    shared = max((np.abs(values).max() for _, values, same in panels if same), default=0.0)
    on_shared = []  # (colour map, axes) of the panels on the shared scale
    for ax, (label, values, same) in zip(axes.flat, panels):
        limit = max(shared if same else np.abs(values).max(), 1e-300)
        mesh = ax.pcolormesh(x, y, values, shading="gouraud", cmap="RdBu_r", vmin=-limit,
                             vmax=limit)
        if same:
            on_shared.append((mesh, ax))
        else:
            fig.colorbar(mesh, ax=ax, location="bottom", shrink=0.8, aspect=30,
                         ticks=[-limit, 0.0, limit], format="%.2g").set_label(
                label.split(",")[0], fontsize=8)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x", fontsize=8)
        ax.set_ylabel("y", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    if on_shared:
        fig.colorbar(on_shared[0][0], ax=[ax for _, ax in on_shared],
                     shrink=0.85).set_label(shared_label)
    fig.suptitle(title, fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_triangles(path, title, points, triangles, panels):
    """Colour maps on a triangulation of the plane (a mesh file's), one a panel in a row:
    ``panels`` are (label, values at the points), each on its own symmetric scale, its
    colour bar labelled by the panel's label up to the first comma."""
    # deferred: loads Matplotlib
    import matplotlib.tri as mtri

    plt = _pyplot()
    span = np.ptp(points, axis=0)
    width = 4.2 * len(panels)
    fig, axes = plt.subplots(1, len(panels), figsize=(width, 4.2 * span[1] / span[0] + 1.2),
                             constrained_layout=True, squeeze=False)
    mesh = mtri.Triangulation(points[:, 0], points[:, 1], triangles)
    for ax, (label, values) in zip(axes[0], panels):
        limit = max(float(np.abs(values).max()), 1e-300)
        shaded = ax.tripcolor(mesh, values, shading="gouraud", cmap="RdBu_r", vmin=-limit,
                              vmax=limit)
        fig.colorbar(shaded, ax=ax, location="bottom", shrink=0.8).set_label(
            label.split(",")[0], fontsize=8)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x", fontsize=8)
        ax.set_ylabel("y", fontsize=8)
    fig.suptitle(title, fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
