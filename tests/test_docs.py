"""The README and docs/ say what the code and the committed results say.

- the measured tables of docs/ are what ``make docs`` writes from bench/results/*.csv;
- every program's ``--help`` and docs/cli.md name the same options;
- every relative link (and its #anchor) of README.md and docs/*.md resolves;
- the README's Python snippet runs and gives the exact solution's values it quotes.
"""

import math
import re
import subprocess
import sys

import pytest

from tests.conftest import REPO

PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def test_the_committed_tables_are_what_make_docs_writes():
    from bench.docs_spec import TABLES
    from bench.docs_tables import pages

    stale = [str(path) for path, (old, new) in pages(TABLES).items() if old != new]
    assert stale == [], "run `make docs` (python -m bench.docs_spec) and commit the pages"


def test_a_table_is_written_from_its_csv(tmp_path, monkeypatch):
    """A small CSV and a spec of each feature (a filter, a pivot, a missing cell, a unit, a
    '|' to escape) against the Markdown written here by hand."""
    import bench.docs_tables as docs_tables

    (tmp_path / "r.csv").write_text("case,ranks,time_s,note\n"
                                    "a,1,2.0,x|y\na,2,1.25,\nb,1,4.5,z\nc,1,9.0,skip\n")
    monkeypatch.setattr(docs_tables, "RESULTS", tmp_path)
    table = docs_tables.Table(
        "t", "r.csv", (("case", "{case}"), ("1 rank (ms)", "{r1[time_ms]:.0f}"),
                       ("2 ranks (s)", "{r2[time_s]:.2f}"), ("note", "{r1[note]}", "none")),
        where={"case": ("a", "b")}, pivot=("case",), pivot_by="r{ranks}",
        scale={"_s": ("_ms", 1e3)})
    assert docs_tables.render(table) == (
        "| case | 1 rank (ms) | 2 ranks (s) | note |\n"
        "| --- | --- | --- | --- |\n"
        "| a | 2000 | 1.25 | x\\|y |\n"
        "| b | 4500 | - | z |")
    page = "text\n<!-- table:t -->\nold\n<!-- /table:t -->\nmore\n"
    filled = docs_tables.fill(page, [table])
    assert filled == page.replace("old\n", "\n" + docs_tables.render(table) + "\n\n")
    assert docs_tables.fill(filled, [table]) == filled
    with pytest.raises(KeyError):
        docs_tables.fill("no markers", [table])



def test_a_derived_field_is_written_from_its_row(tmp_path, monkeypatch):
    """``derive``: a field computed from each row (after ``scale``), before the pivot; None
    gives the missing text; against the Markdown written here by hand."""
    import bench.docs_tables as docs_tables

    (tmp_path / "g.csv").write_text("case,target,ratio_s,met\n"
                                    "a,1,2.5,False\na,2,0.5,True\nb,1,,False\n")
    monkeypatch.setattr(docs_tables, "RESULTS", tmp_path)
    table = docs_tables.Table(
        "g", "g.csv", (("case", "{case}"), ("at 1", "{t1[verdict]}"),
                       ("at 2", "{t2[verdict]}"), ("ms at 1", "{t1[twice_ms]:.0f}")),
        pivot=("case",), pivot_by="t{target}", scale={"_s": ("_ms", 1e3)},
        derive={"verdict": lambda r: None if r["ratio_s"] is None else
                f"{'met' if r['met'] == 'True' else 'not met'} ({r['ratio_s']:.2f})",
                "twice_ms": lambda r: None if r["ratio_ms"] is None else 2 * r["ratio_ms"]})
    assert docs_tables.render(table) == (
        "| case | at 1 | at 2 | ms at 1 |\n"
        "| --- | --- | --- | --- |\n"
        "| a | not met (2.50) | met (0.50) | 5000 |\n"
        "| b | - | - | - |")

# the programs with options: (how it is started, its section of docs/cli.md, whether it
# takes every option of python -m app.wave as well)
PROGRAMS = [
    (["-m", "app.wave"], "`python -m app.wave`", False),
    (["-m", "app.oscillator"], "`python -m app.oscillator`", False),
    (["examples/klein_gordon.py"], "`examples/klein_gordon.py`", True),
    (["examples/elastodynamics.py"], "`examples/elastodynamics.py`", True),
    (["examples/elastodynamics3d.py"], "`examples/elastodynamics3d.py`", False),
]
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def help_options(command):
    """The options ``--help`` lists (its invocation lines: a description may name others)."""
    out = subprocess.run([sys.executable, *command, "--help"], cwd=REPO, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    invocations = re.findall(r"^  (-\S.*?)(?:  |$)", out.stdout, flags=re.MULTILINE)
    return set(OPTION.findall(" ".join(invocations))) - {"--help"}


def section(text, heading):
    """The text of the ``## heading`` section (its subsections included), code blocks out
    (they hold mpirun's own options)."""
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    body = text[start:end if end > 0 else None]
    return re.sub(r"```.*?```", "", body, flags=re.DOTALL)


def page_options(heading, with_wave):
    text = (REPO / "docs" / "cli.md").read_text()
    names = set(OPTION.findall(section(text, heading)))
    if with_wave:
        names |= page_options("`python -m app.wave`", False)
    return names


def test_every_program_with_options_is_on_the_page():
    """A new ``python -m app.X`` with an OPTIONS table needs its section too: the tables live
    in app/cli/ (the wave's in wave_options.py, the oscillator's in oscillator_run.py), and
    each door that runs one re-exports it."""
    with_options = {path.stem for path in (REPO / "app").rglob("*.py")
                    if re.search(r"^OPTIONS = \[", path.read_text(), re.MULTILINE)}
    assert with_options == {"wave_options", "oscillator_run"}
    doors = {path.stem for path in (REPO / "app").glob("*.py")
             if re.search(r"^    OPTIONS,$|import .*\bOPTIONS\b", path.read_text(), re.MULTILINE)}
    on_page = {command[1].split(".")[1] for command, _, _ in PROGRAMS if command[0] == "-m"}
    assert doors == on_page == {"wave", "oscillator"}


@pytest.mark.parametrize("command, heading, with_wave", PROGRAMS,
                         ids=[p[1].strip("`") for p in PROGRAMS])
def test_help_and_the_command_line_page_name_the_same_options(command, heading, with_wave):
    documented, listed = page_options(heading, with_wave), help_options(command)
    assert sorted(listed - documented) == [], "in --help, not on docs/cli.md"
    assert sorted(documented - listed) == [], "on docs/cli.md, not in --help"


def slug(heading):
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(path):
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.DOTALL)
    return {slug(line.lstrip("#")) for line in text.splitlines() if line.startswith("#")}


def test_every_relative_link_resolves():
    broken = []
    for page in PAGES:
        text = re.sub(r"```.*?```", "", page.read_text(), flags=re.DOTALL)
        text = re.sub(r"`[^`\n]*`", "", text)  # code spans: "f(t)" is not a link
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue
            path, _, anchor = target.partition("#")
            resolved = (page.parent / path).resolve() if path else page
            if not resolved.exists():
                broken.append(f"{page.name}: {target}")
            elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
                broken.append(f"{page.name}: {target} (no such heading)")
    assert broken == []


def test_the_slug_is_githubs():
    assert slug(" The paper's figures, redrawn") == "the-papers-figures-redrawn"
    assert slug("`examples/elastodynamics.py`") == "exampleselastodynamicspy"


def test_the_readme_is_short():
    assert len((REPO / "README.md").read_text().splitlines()) <= 200


def test_the_readme_snippet_gives_the_exact_membrane():
    """The ten lines run as printed (from the repository's folder) and give, at t = 1, the
    exact sin(pi x) sin(pi y) cos(sqrt(2) pi t): its minimum over the nodes (the centre is
    one) and v's maximum; the README quotes what it prints."""
    readme = (REPO / "README.md").read_text()
    code = re.search(r"## The Python API.*?```python\n(.*?)```", readme, re.DOTALL).group(1)
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    t, u_min, v_max, later = out.stdout.split()
    w = math.sqrt(2) * math.pi
    assert float(t) == 1.0 and later == "diagonalized"
    assert abs(float(u_min) - math.cos(w)) < 2e-5  # measured 5e-6
    assert abs(float(v_max) - w * abs(math.sin(w))) < 1e-2  # measured 1.1e-3 (the end slope)
    quoted = re.search(r"prints u's minimum (\S+)\s+and v's maximum (\S+) at", readme)
    assert quoted.group(1) == f"{float(u_min):.6f}" and quoted.group(2) == f"{float(v_max):.4f}"
