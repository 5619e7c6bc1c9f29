"""``python -m app.oscillator``: ``M u'' + C u' + K u = f(t)``, the paper's examples 1-4.

The command's body, its usage text and its options are app/cli/oscillator_run.py; this
door holds the names a script takes and the ``__main__`` line (``pwr-oscillator`` in
pyproject.toml calls :func:`main`).
"""

import sys

from app.cli.oscillator_run import OPTIONS, PROG, check, execute, main
from app.inputs.options import run_program

__all__ = ["OPTIONS", "PROG", "check", "execute", "main"]

if __name__ == "__main__":
    sys.exit(run_program(PROG, main))
