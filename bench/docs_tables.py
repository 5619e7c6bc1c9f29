"""The measured tables of the documentation, written from the committed CSVs of bench/results/.

The engine of ``make docs`` (``python -m bench.docs_spec``: the spec is the program, its
TABLES the tables): :func:`pages` replaces the text between the markers

    <!-- table:NAME -->
    ...
    <!-- /table:NAME -->

in a page of docs/ by the table NAME of the tables it is given, so that a number in the
docs is always that of a committed result file; the prose around the markers stays
hand-written. This module knows no spec.

A table is declarative: which CSV, which rows (``where``), and one ``(header, template)``
pair a column (a third element: the column's own ``missing``), the template a
:meth:`str.format` string over the row's fields (numbers already numbers:
``{error_final:.2e}``); ``scale`` adds fields in other units, ``derive`` fields
computed from a row's (a verdict the CSV does not hold; None gives ``missing``). With
``pivot`` the rows that agree in the key columns become one line, each row of the group
reachable by its ``pivot_by`` label, e.g. ``{newmark[seconds]:.3g}``. A field with no
value (an empty CSV cell, a group without that row) makes its cell ``missing`` ("-"). A
new result file is one more entry of TABLES (bench/docs_spec.py).
"""

import csv
import re
import string
from dataclasses import dataclass, field
from pathlib import Path

from bench.common import RESULTS

DOCS = Path(__file__).resolve().parent.parent / "docs"


@dataclass(frozen=True)
class Table:
    """One generated table: its marker name, its CSV and how each column is written."""

    name: str
    csv: str
    columns: tuple
    where: dict = field(default_factory=dict)  # column -> allowed CSV text (str or tuple)
    pivot: tuple = ()  # key columns: rows that agree in them make one line
    pivot_by: str = ""  # template naming each row of a group (e.g. "{method}")
    page: str = "performance.md"
    missing: str = "-"
    scale: dict = field(default_factory=dict)  # column or suffix -> (new one, factor): units
    derive: dict = field(default_factory=dict)  # new field -> function of the (scaled) row


class _Missing(Exception):
    """A field without a value: the cell becomes the table's ``missing`` text."""


class _CellFormatter(string.Formatter):
    def format_field(self, value, format_spec):
        if value is None:
            raise _Missing
        return super().format_field(value, format_spec)


FORMATTER = _CellFormatter()


def number(text):
    """A CSV cell as an int, a float, the text itself, or None when it is empty."""
    if text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_rows(name):
    """The rows of bench/results/NAME, every cell as :func:`number` reads it."""
    with open(RESULTS / name, newline="") as stream:
        return [{key: number(value) for key, value in row.items()}
                for row in csv.DictReader(stream)]


def selected(table):
    """The table's rows in CSV order: those whose columns hold the allowed texts."""
    def allowed(row, column, values):
        values = (values,) if isinstance(values, str) else values
        text = "" if row[column] is None else str(row[column])
        return text in values

    rows = [scaled(row, table.scale) for row in read_rows(table.csv)
            if all(allowed(row, column, values) for column, values in table.where.items())]
    for row in rows:
        row.update({name: rule(row) for name, rule in table.derive.items()})
    return rows


def scaled(row, scale):
    """The row with a field in other units for each column that ``scale`` names (as a
    whole, or as its suffix): ``{"_s": ("_ms", 1e3)}`` adds mesh_ms for mesh_s."""
    out = dict(row)
    for column, value in row.items():
        for old, (new, factor) in scale.items():
            if column == old or column.endswith(old):
                name = new if column == old else column[:-len(old)] + new
                out[name] = value * factor if isinstance(value, (int, float)) else None
    return out


def lines(table):
    """The namespaces a table's lines are written from: a row, or a pivoted group."""
    rows = selected(table)
    if not table.pivot:
        return rows
    groups = {}
    for row in rows:
        groups.setdefault(tuple(row[key] for key in table.pivot), []).append(row)
    empty = dict.fromkeys(rows[0]) if rows else {}
    out = []
    for group in groups.values():
        line = dict(group[0])
        labels = {FORMATTER.format(table.pivot_by, **row): row for row in group}
        line.update(labels)
        line["_labels"] = labels
        out.append(_WithEmptyGroups(line, empty))
    return out


class _WithEmptyGroups(dict):
    """A pivoted line: a label without a row of its group gives a row of empty cells."""

    def __init__(self, line, empty):
        super().__init__(line)
        self.empty = empty

    def __missing__(self, key):
        return self.empty


def cell(line, template, missing, *_):
    """One cell: ``template`` written from ``line``, or ``missing`` (the column's own, when
    the column gives a third element, else the table's) for a field without a value."""
    try:
        text = FORMATTER.vformat(template, (), line)
    except _Missing:
        text = missing
    return text.replace("|", "\\|")


def render(table):
    """The Markdown table, one line a row (or a pivoted group)."""
    headers = [column[0] for column in table.columns]
    out = ["| " + " | ".join(headers) + " |", "| " + " | ".join("---" for _ in headers) + " |"]
    for line in lines(table):
        out.append("| " + " | ".join(cell(line, *column[1:], table.missing)
                                     for column in table.columns) + " |")
    return "\n".join(out)


def marker_pattern(name):
    name = re.escape(name)
    return re.compile(rf"(<!-- table:{name} -->\n)(.*?)(<!-- /table:{name} -->)", re.DOTALL)


def fill(text, tables):
    """The page text with each of ``tables`` written between its markers.

    Raises:
        KeyError: a table whose markers are not in the page (exactly once).
    """
    for table in tables:
        pattern = marker_pattern(table.name)
        if len(pattern.findall(text)) != 1:
            raise KeyError(f"docs/{table.page}: the markers of table {table.name!r} "
                           "are not there exactly once")
        found = pattern.search(text)
        text = text[:found.end(1)] + "\n" + render(table) + "\n\n" + text[found.start(3):]
    return text


def pages(tables):
    """{page path: (its committed text, the text with every table of ``tables`` written)}."""
    by_page = {}
    for table in tables:
        by_page.setdefault(table.page, []).append(table)
    out = {}
    for page, members in by_page.items():
        path = DOCS / page
        text = path.read_text()
        out[path] = (text, fill(text, members))
    return out
