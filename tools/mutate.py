"""Break the code on purpose, one plausible bug at a time, and check that the suite notices.

    /usr/bin/python3 tools/mutate.py                  # every mutation, the table into docs/
    /usr/bin/python3 tools/mutate.py --only NAME ...  # some of them, their rows updated
    /usr/bin/python3 tools/mutate.py --hints-only     # only each mutation's own tests (quick)

The mutations are listed in ``tools/mutations/*.toml``, one ``[[mutation]]`` table each:

    [[mutation]]
    name = "vertex-error-over-last-row"     # unique
    kind = "error measure"                  # the class of bug it stands for
    file = "app/problems/results.py"
    find = "np.abs(u - exact).max()"        # must occur exactly once (or ``count`` times)
    replace = "np.abs(u - exact)[-1].max()"
    tests = ["tests/test_wave.py"]          # run first: where it should be caught

The working tree (uncommitted changes included) is copied into a scratch folder once. For
each mutation the file is changed there and the test suite runs with ``-x``: the mutation's
own tests first, then the whole ``make test`` selection, so that a caught mutation stops
at its first failing test and a surviving one has been through every test. pytest's exit
code 1 (a test failed) counts as caught, 0 as survived; anything else (an import error, an
interrupted run) is reported as such, since it shows the mutation, not the suite, is wrong.
A mutation that truly changes no output is listed with ``equivalent = "why"`` and not run.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
LISTS = REPO / "tools" / "mutations"
TABLE = REPO / "docs" / "mutations.md"
RESULTS = LISTS / "results.json"  # the last result of each mutation, from which the table is
PYTHON = "/usr/bin/python3" if Path("/usr/bin/python3").exists() else sys.executable


def load_mutations():
    """Every mutation of tools/mutations/*.toml, checked for a unique name and a known file."""
    mutations, names = [], set()
    for path in sorted(LISTS.glob("*.toml")):
        with open(path, "rb") as stream:
            for entry in tomllib.load(stream).get("mutation", []):
                entry["list"] = path.stem
                missing = {"name", "kind", "file", "find", "replace", "tests"} - set(entry)
                if missing:
                    raise SystemExit(f"{path.name}: {entry.get('name')}: missing {missing}")
                if entry["name"] in names:
                    raise SystemExit(f"{path.name}: {entry['name']} is listed twice")
                names.add(entry["name"])
                mutations.append(entry)
    return mutations


def apply(root, mutation):
    """Change the file in the scratch copy; returns its original text."""
    path = root / mutation["file"]
    text = path.read_text()
    found, wanted = text.count(mutation["find"]), mutation.get("count", 1)
    if found != wanted:
        raise ValueError(f"{mutation['name']}: {mutation['find']!r} occurs {found} times in "
                         f"{mutation['file']}, expected {wanted}")
    path.write_text(text.replace(mutation["find"], mutation["replace"]))
    return text


def copy_tree(target):
    """The working tree's files (tracked and new, not ignored) into ``target``."""
    listing = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard",
                              "-z"], cwd=REPO, capture_output=True, check=True).stdout
    for name in filter(None, listing.decode().split("\0")):
        source = REPO / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)


def run_suite(root, tests, hints_only, timeout):
    """pytest -x on the mutation's own tests, then (unless hints_only) the whole selection."""
    command = [PYTHON, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-m", "not slow",
               *tests]
    if not hints_only:  # then every other test file (pytest would run a file named twice twice)
        command += [str(path.relative_to(root)) for path in sorted(root.glob("tests/test_*.py"))
                    if str(path.relative_to(root)) not in tests]
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONDONTWRITEBYTECODE="1")
    start = time.perf_counter()
    try:
        result = subprocess.run(command, cwd=root, capture_output=True, text=True,
                                timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return "timed out", "", time.perf_counter() - start
    seconds = time.perf_counter() - start
    failed = [line.split(" - ")[0].split(" ", 1)[1] for line in result.stdout.splitlines()
              if line.startswith(("FAILED ", "ERROR "))]  # a test id may hold spaces
    status = {0: "SURVIVED", 1: "caught"}.get(result.returncode,
                                              f"pytest exit {result.returncode}")
    return status, failed[0] if failed else "", seconds


def record(rows, mutations):
    """Merge these results into RESULTS (by name; a mutation no longer listed is dropped)
    and return every listed mutation's last result, in the lists' order."""
    known = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    known.update({row["name"]: {key: row[key] for key in ("status", "caught_by", "seconds")}
                  for row in rows})
    known = {m["name"]: known[m["name"]] for m in mutations if m["name"] in known}
    RESULTS.write_text(json.dumps(known, indent=1) + "\n")
    return [dict(m, **known[m["name"]]) for m in mutations if m["name"] in known]


def write_table(rows):
    """docs/mutations.md: one row a mutation, with the test that caught it."""
    caught = sum(row["status"] == "caught" for row in rows)
    run = sum(row["status"] != "equivalent" for row in rows)
    total_seconds = sum(row["seconds"] for row in rows)
    lines = ["# Mutation table", "",
             "Written by `tools/mutate.py` (the mutations are in `tools/mutations/*.toml`): "
             "each plausible bug is applied alone in a scratch copy and the suite runs with "
             "`-x`, the mutation's own tests first, then the whole `make test` selection.", "",
             f"{caught} of {run} mutations caught; their runs took {total_seconds / 60:.0f} "
             "minutes on 2 cores (`make mutate` reruns them all; `--only NAME` one, whose row "
             "is then updated).", "",
             "| mutation | kind | file | change | result | first failing test | s |",
             "|---|---|---|---|---|---|---|"]
    for row in rows:
        change = f"`{row['find']}` -> `{row['replace']}`".replace("|", "\\|") \
            .replace("\n", " ")
        lines.append(f"| {row['name']} | {row['kind']} | {row['file']} | {change} | "
                     f"{row['status']} | {row['caught_by'] or row.get('equivalent', '')} | "
                     f"{row['seconds']:.0f} |")
    TABLE.write_text("\n".join(lines) + "\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run these mutations only")
    parser.add_argument("--hints-only", action="store_true",
                        help="run only each mutation's own tests (a quick check, no table)")
    parser.add_argument("--timeout", type=float, default=1800, help="seconds per mutation")
    args = parser.parse_args()
    mutations = everything = load_mutations()
    if args.only:
        unknown = set(args.only) - {m["name"] for m in mutations}
        if unknown:
            raise SystemExit(f"unknown mutations: {', '.join(sorted(unknown))}")
        mutations = [m for m in mutations if m["name"] in args.only]
    for mutation in mutations:  # every one applies, before an hour is spent on the others
        text = (REPO / mutation["file"]).read_text()
        if text.count(mutation["find"]) != mutation.get("count", 1):
            raise SystemExit(f"{mutation['name']}: its find occurs "
                             f"{text.count(mutation['find'])} times in {mutation['file']}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="pwr-mutate-") as scratch:
        root = Path(scratch)
        copy_tree(root)
        for mutation in mutations:
            row = dict(mutation, caught_by="", seconds=0.0)
            if "equivalent" in mutation:
                row["status"] = "equivalent"
            else:
                original = apply(root, mutation)
                try:
                    row["status"], row["caught_by"], row["seconds"] = run_suite(
                        root, mutation["tests"], args.hints_only, args.timeout)
                finally:
                    (root / mutation["file"]).write_text(original)
            rows.append(row)
            print(f"{row['status']:>10}  {row['seconds']:6.0f} s  {mutation['name']}  "
                  f"{row['caught_by']}", flush=True)
    if not args.hints_only:
        write_table(record(rows, everything))
    survived = [row["name"] for row in rows if row["status"] not in ("caught", "equivalent")]
    if survived:
        print("not caught:", ", ".join(survived))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
