"""The SIMD features to switch off in numpy so that it takes its other code path (make test-simd).

Prints, space-separated, the AVX-512 features that this machine has and numpy dispatches to
(numpy's __cpu_features__ True, in __cpu_dispatch__); where there are none, the AVX2 ones
(AVX2, FMA3); where neither, nothing. That is the value for NPY_DISABLE_CPU_FEATURES: numpy
then runs its AVX2 (or baseline) loops and libm instead of SVML's AVX-512 ones, as a machine
without AVX-512 would. The list is computed here because numpy refuses, at import, to disable
a feature that is part of its baseline or that the machine lacks.

``--check`` (with NPY_DISABLE_CPU_FEATURES set) prints what numpy now reports, and fails if a
feature that was to be off is still on.
"""
import os
import sys


def _umath():
    try:                                   # numpy 2.x (Debian 13)
        from numpy._core import _multiarray_umath as umath
    except ImportError:                    # numpy 1.x (Debian 12)
        from numpy.core import _multiarray_umath as umath
    return umath


def to_disable(features, dispatched):
    """The names to switch off, given numpy's {feature: available} and dispatched list."""
    usable = [name for name in dispatched if features.get(name)]
    avx512 = [name for name in usable if name.startswith("AVX512")]
    return avx512 or [name for name in usable if name in ("AVX2", "FMA3")]


def main(argv):
    umath = _umath()
    features, dispatched = umath.__cpu_features__, list(umath.__cpu_dispatch__)
    if "--check" in argv:
        wanted = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()
        still_on = [name for name in wanted if features.get(name)]
        print("numpy", __import__("numpy").__version__, "dispatches to:",
              " ".join(name for name in dispatched if features.get(name)) or "(baseline only)")
        if still_on:
            print("still on:", " ".join(still_on), file=sys.stderr)
            return 1
        return 0
    print(" ".join(to_disable(features, dispatched)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
