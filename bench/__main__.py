"""Run the benchmarks: ``python -m bench [NAME ...]`` (all by default).

Each benchmark runs in a fresh interpreter, so that one does not inherit the memory
another one grew. PWR_BENCH_QUICK=1 (``make bench-quick``) runs reduced sizes.
"""

import subprocess
import sys
from pathlib import Path

NAMES = ("startup", "stability", "slabs", "slabs2d", "parallel", "work_precision", "xdmf",
         "tensor_step", "separable", "adaptive", "adaptive_margin", "adaptive_cells",
         "tensor_precision", "scaling", "time_parallel", "first_element")

if __name__ == "__main__":
    for name in sys.argv[1:] or NAMES:
        if name not in NAMES:
            sys.exit(f"unknown benchmark {name!r} (known: {', '.join(NAMES)})")
        print(f"== bench/{name}.py", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-c", f"from bench.{name} import main; main()"],
                       cwd=Path(__file__).resolve().parent.parent, check=True)
