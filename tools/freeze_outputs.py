"""Freeze the CSV/JSON outputs of a set of runs, and compare two frozen sets to round-off.

A guard for moving code: freeze before, freeze after, compare.

    /usr/bin/python3 tools/freeze_outputs.py run DIR        # every case's outputs into DIR
    /usr/bin/python3 tools/freeze_outputs.py compare A B    # numbers equal to 1e-12 relative

Timings, memory and the DOLFINx release are not compared; every other number in the JSON
and every CSV entry is.
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MANUFACTURED = ["--scene", "manufactured"]
PULSE = ["--scene", "pulse"]
CASES = {
    "ex5": ["-m", "app.wave", "--scene", "ex5"],
    "fig10": ["-m", "app.wave", "--scene", "fig10"],
    "pulse-q2": ["-m", "app.wave", *PULSE, "--degree", "2", "--nx", "20", "--t-end", "4",
                 "--elements", "25", "--dt-first", "0.01"],
    "manufactured-q3-damped": ["-m", "app.wave", *MANUFACTURED, "--degree", "3", "--nx", "12",
                               "--t-end", "1", "--elements", "16", "--dt-first", "0.002",
                               "--damping", "0.3"],
    "slabs-weak": ["-m", "app.wave", *MANUFACTURED, "--degree", "2", "--nx", "12", "--t-end",
                   "2", "--elements", "24", "--slabs", "4"],
    "slabs-residual": ["-m", "app.wave", *PULSE, "--degree", "1", "--nx", "20", "--t-end",
                       "3", "--elements", "30", "--slabs", "3", "--handoff", "residual"],
    "slabs-derivative": ["-m", "app.wave", *PULSE, "--degree", "2", "--nx", "20", "--t-end",
                         "3", "--elements", "40", "--slab-length", "1", "--handoff",
                         "derivative", "--slab-dt-last", "0.01"],
    "newmark": ["-m", "app.wave", *MANUFACTURED, "--method", "newmark", "--degree", "2",
                "--nx", "20", "--t-end", "2", "--elements", "40"],
    "gauss": ["-m", "app.wave", *MANUFACTURED, "--method", "gauss", "--stages", "3",
              "--degree", "2", "--nx", "20", "--t-end", "2", "--elements", "40",
              "--damping", "0.3"],
    "klein-gordon": ["examples/klein_gordon.py", "--b", "2", "--u0", "cos(pi*x/20)",
                     "--degree", "2", "--elements", "30", "--t-end", "3", "--exact",
                     "cos(pi*x/20)*cos(sqrt((pi/20)**2 + 2)*t)"],
    "ex1": ["-m", "app.oscillator", "--scene", "ex1"],
    "fig5-cubic": ["-m", "app.oscillator", "--scene", "fig5-cubic"],
    "fig6": ["-m", "app.oscillator", "--scene", "fig6"],
    "fig7": ["-m", "app.oscillator", "--scene", "fig7"],
    "fig7-gauss": ["-m", "app.oscillator", "--scene", "fig7", "--gauss-dt", "0.5"],
}
IGNORED = {"timings_s", "peak_rss_mb", "peak_rss_mb_slab2", "peak_rss_mb_end", "dolfinx",
           "slab_first_s", "slab_median_s", "first_element_s", "later_element_median_s",
           "window_setup_s", "window_solve_s", "window_phases_s"}


def run(folder):
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, args in CASES.items():
        csv_option = "--csv" if "app.oscillator" in args else "--final-csv"
        command = [sys.executable, *args, "--quiet", "--overwrite", "--json",
                   str(folder / f"{name}.json"), csv_option, str(folder / f"{name}.csv")]
        result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
        if result.returncode != 0:
            sys.exit(f"{name}: exit {result.returncode}\n{result.stderr}")
        print(name, "frozen")


def numbers(value, path=""):
    """(path, number) pairs of a JSON value, leaving out the ignored keys."""
    if isinstance(value, dict):
        for key, item in value.items():
            if key not in IGNORED:
                yield from numbers(item, f"{path}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from numbers(item, f"{path}[{i}]")
    else:
        yield path, value


def close(a, b, scale):
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(a - b) <= 1e-12 * max(scale, 1e-300)
    return a == b


def compare(first, second):
    bad = 0
    for name in CASES:
        old = dict(numbers(json.loads((Path(first) / f"{name}.json").read_text())))
        new = dict(numbers(json.loads((Path(second) / f"{name}.json").read_text())))
        for key in sorted(set(old) | set(new)):
            a, b = old.get(key, "<missing>"), new.get(key, "<missing>")
            scale = max(abs(a), abs(b)) if isinstance(a, float) and isinstance(b, float) else 1
            if not close(a, b, scale):
                print(f"{name}.json {key}: {a!r} -> {b!r}")
                bad += 1
        rows = [list(csv.reader(open(Path(f) / f"{name}.csv"))) for f in (first, second)]
        if rows[0][0] != rows[1][0] or len(rows[0]) != len(rows[1]):
            print(f"{name}.csv: header or length differs")
            bad += 1
            continue
        table = [[[float(v) for v in row] for row in r[1:]] for r in rows]
        scale = max(abs(v) for row in table[0] for v in row)
        worst = max((abs(a - b) for ra, rb in zip(*table) for a, b in zip(ra, rb)), default=0)
        if worst > 1e-12 * scale:
            print(f"{name}.csv: differs by {worst:.3e} (scale {scale:.3e})")
            bad += 1
    print("identical to 1e-12" if not bad else f"{bad} differences")
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(sys.argv[2])
    else:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
