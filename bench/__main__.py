"""Run the benchmarks: ``python -m bench [NAME ...]`` (all by default).

PWR_BENCH_QUICK=1 (``make bench-quick``) runs reduced sizes in a few minutes.
"""

import importlib
import sys

NAMES = ("startup", "work_precision", "slabs", "stability", "parallel")

if __name__ == "__main__":
    for name in sys.argv[1:] or NAMES:
        if name not in NAMES:
            sys.exit(f"unknown benchmark {name!r} (known: {', '.join(NAMES)})")
        print(f"== bench/{name}.py", file=sys.stderr, flush=True)
        importlib.import_module(f"bench.{name}").main()
