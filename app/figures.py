"""``python -m app.figures``: the paper's figures redrawn into docs/figures/.

The command's body is app/cli/figures.py; this door holds its :func:`main` and the
``__main__`` line.
"""

import sys

from app.cli.figures import PROG, main
from app.inputs.options import run_program

__all__ = ["PROG", "main"]

if __name__ == "__main__":
    sys.exit(run_program(PROG, main))
