"""The mutation lists (tools/mutations/*.toml) still break the code they name: every find
occurs in its file as often as listed, so that the table of docs/mutations.md, which says
each was caught, does not go stale when the code it points at is rewritten."""

import importlib.util

from tests.conftest import REPO


def _mutate():
    spec = importlib.util.spec_from_file_location("mutate", REPO / "tools" / "mutate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_find_is_in_its_file():
    stale = [(m["list"], m["name"]) for m in _mutate().load_mutations()
             if (REPO / m["file"]).read_text().count(m["find"]) != m.get("count", 1)]
    assert stale == []

