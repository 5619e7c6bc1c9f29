"""``python -m app.wave``: the wave equation on (x, t), and the names scripts import.

The command's body, its usage text and its options are app/cli/wave_run.py; this door
holds the names a script or an example takes (``from app.wave import solve``) and the
``__main__`` line.
"""

import sys

from app.cli.wave_run import (
    OPTIONS,
    PROG,
    Solution,
    arguments,
    element_sizes,
    execute,
    main,
    solve,
)
from app.inputs.options import run_program

__all__ = ["OPTIONS", "PROG", "Solution", "arguments", "element_sizes", "execute", "main",
           "solve"]

if __name__ == "__main__":
    sys.exit(run_program(PROG, main))
