"""The summary of a work-precision run: method families, the time each needs for an error
at T (along the lower envelope of its points), and the figure (bench/work_precision.py)."""

import numpy as np

from bench.common import figure

TARGETS = (1e-4, 1e-5, 1e-6)
FAMILIES = ("pwr", "pwr-plain", "pwr-stab", "newmark", "gauss")


def family(row):
    """The method families a row belongs to (all PWR rows are in ``pwr`` too)."""
    if row["method"] == "pwr":
        return ("pwr", "pwr-plain")
    if row["method"] == "pwr-stab":
        return ("pwr", "pwr-stab")
    return (row["method"],)


def label(row):
    """A configuration in one line."""
    if row["scenario"] == "forced":
        space = ""
    elif row.get("ny") in (None, ""):  # a row read back from a CSV has "" for None
        space = f" P{row['degree_x']} nx={row['nx']}"
    else:
        space = f" Q{row['degree_x']} {row['nx']}x{row['ny']}"
    degree = "" if row["method"] in ("newmark", "gauss") else f" k={row['degree_t']}"
    return f"{row['method']}{degree}{space} {row['variant']}"


def envelope(points):
    """The lower-left envelope (time increasing, error decreasing) of (time, error, row)."""
    best, out = np.inf, []
    for point in sorted(points, key=lambda p: (p[0], p[1])):
        if point[1] < best:
            out.append(point)
            best = point[1]
    return out


def reach(points, target):
    """(interpolated seconds, the point before, the point after, the fastest point at or
    below target) along the envelope; Nones where the target is not reached."""
    curve = envelope(points)
    fastest = next((p for p in curve if p[1] <= target), None)
    if fastest is None:
        return None, None, None, None
    if fastest is curve[0]:
        return fastest[0], None, fastest, fastest
    before = curve[curve.index(fastest) - 1]
    w = np.log(target / before[1]) / np.log(fastest[1] / before[1])
    seconds = float(np.exp(np.log(before[0]) + w * np.log(fastest[0] / before[0])))
    return seconds, before, fastest, fastest


def table(rows):
    out = []
    scenarios = list(dict.fromkeys(row["scenario"] for row in rows))
    for scenario in scenarios:
        for target in TARGETS:
            found = {}
            for name in FAMILIES:
                points = [(float(r["wall_s"]), float(r["error_final"]), r) for r in rows
                          if r["scenario"] == scenario and name in family(r)]
                found[name] = reach(points, target)
            for name in FAMILIES:
                seconds, before, after, fastest = found[name]

                def point(p):
                    return None if p is None else f"{label(p[2])}: {p[1]:.2e} in {p[0]:.4g} s"

                entry = {"scenario": scenario, "target": target, "method": name,
                         "seconds": None if seconds is None else round(seconds, 5),
                         "from_point": point(before), "to_point": point(after),
                         "fastest_measured": point(fastest)}
                if name == "pwr":
                    for base in ("newmark", "gauss"):
                        other = found[base][0]
                        entry[f"ratio_to_{base}"] = None if seconds is None or other is None \
                            else round(seconds / other, 3)
                out.append(entry)
                print(entry)
    return out


def draw(rows, stem="work_precision"):
    scenarios = list(dict.fromkeys(row["scenario"] for row in rows))
    colours = {"pwr-plain": "tab:blue", "pwr-stab": "tab:green", "newmark": "tab:red",
               "gauss": "tab:orange"}

    def paint(axes):
        for col, scenario in enumerate(scenarios):
            ax = axes[0, col]
            mine = [r for r in rows if r["scenario"] == scenario]
            for name, colour in colours.items():
                points = [(float(r["wall_s"]), float(r["error_final"]), r) for r in mine
                          if name in family(r)]
                if not points:
                    continue
                ax.loglog([p[0] for p in points], [p[1] for p in points], ".", color=colour,
                          alpha=0.25, ms=3)
                best = envelope(points)
                ax.loglog([p[0] for p in best], [p[1] for p in best], "-o", color=colour,
                          ms=3, label=f"{name} (envelope)")
            for target in TARGETS:
                ax.axhline(target, color="0.6", lw=0.5, ls=":")
            ax.set_title(scenario, fontsize=9)
            ax.set_xlabel("work time [s]")
            ax.set_ylabel("max error at T")
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=6)

    figure(stem, "Work against precision: every configuration (dots) and each "
           "method's lower envelope over degrees, meshes, slabs and steps (median of 3)",
           paint, shape=(1, len(scenarios)), size=(max(9.0, 4.5 * len(scenarios)), 4.5))
