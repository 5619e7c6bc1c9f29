"""Write docs/cli.md's table of which path uses which option, from app/cli/option_paths.py.

    /usr/bin/python3 tools/option_table.py      # (make docs runs it)

The table stands between the page's two marker lines; tests/test_option_paths.py checks
that what is there is what this writes.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.cli.option_paths import markdown_table  # noqa: E402

START, END = "<!-- option-paths: written by tools/option_table.py -->", "<!-- /option-paths -->"


def main():
    page = ROOT / "docs" / "cli.md"
    text = page.read_text()
    before, rest = text.split(START + "\n")
    _, after = rest.split(END + "\n")
    page.write_text(f"{before}{START}\n{markdown_table()}{END}\n{after}")


if __name__ == "__main__":
    main()
