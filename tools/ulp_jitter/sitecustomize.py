"""One-ulp jitter on numpy's transcendental functions: the tests as another CPU would run them.

With this folder first on PYTHONPATH (`make test-jitter`, docs/development.md "Tests on any
CPU"), Python imports this module at start-up, before any test or app module.  It replaces
the attributes numpy.sin, numpy.cos, ... (the names in JITTERED) by callables that call the
original ufunc and then move a deterministic quarter of the outputs by one ulp, up or down, with
numpy.nextafter.  That is what a different vectorized implementation (SVML on AVX-512, the
AVX2 or the scalar libm path, another numpy release) does: each answers within about one ulp,
and they disagree in the last bit for some inputs.  The choice is a hash of the output's bits,
so the same input always gets the same answer in a run, as on a real machine.

Outputs that every implementation returns exactly are left alone: 0, +-1 (sin 0, cos 0, exp 0,
log 1, ...), inf and nan.  numpy.power is jittered at every exponent: SVML's pow (AVX-512)
differs from x*x for 28 % of np.power(x, 2.0), glibc's for 0.1 %.  sqrt is correctly rounded
everywhere (IEEE 754), so it is not jittered.
Only attribute look-ups are affected: ``np.sin(x)`` and ``getattr(np, "sin")`` (how
app/inputs/expression_tree.py evaluates user expressions) are; ``x ** 3`` (the operator calls the
power ufunc directly), math.sin and compiled code (UFL/FFCx kernels, PETSc) are not.

PWR_ULP_JITTER_SEED=n (an integer, default 0) picks another quarter: another machine.
Set PWR_ULP_JITTER=0 to switch it off with the folder still on the path, PWR_ULP_JITTER_VERBOSE=1
to print a line to stderr when it is installed.  Python's own sitecustomize (Debian's, which
this one shadows) is run afterwards.
"""
import importlib.machinery
import importlib.util
import os
import sys

JITTERED = ("sin", "cos", "tan", "exp", "expm1", "exp2", "log", "log1p", "log2", "log10",
            "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "arcsinh",
            "arccosh", "arctanh", "power", "cbrt")
_UINT = {2: "uint16", 4: "uint32", 8: "uint64"}
_SEED = None  # PWR_ULP_JITTER_SEED: another choice of the quarter (another "CPU"); set by install


def _selected(y, np):
    """Which outputs move (a quarter of the finite, non-trivial ones) and in which direction."""
    bits = np.ascontiguousarray(y).view(_UINT[y.dtype.itemsize]).astype(np.uint64) ^ _SEED
    with np.errstate(over="ignore"):
        mixed = (bits ^ (bits >> np.uint64(29))) * np.uint64(0x9E3779B97F4A7C15)
    pick = (mixed >> np.uint64(62)) == np.uint64(0)          # top two bits 00: one in four
    up = ((mixed >> np.uint64(61)) & np.uint64(1)).astype(bool)
    trivial = (y == 0) | (np.abs(y) == 1) | ~np.isfinite(y)
    return pick & ~trivial, up


def _nudge(y, mask, np):
    """y with one ulp added or taken where the hash says so (and mask allows); y's type kept."""
    if not isinstance(y, (np.ndarray, np.floating)) or y.dtype.kind != "f" \
            or y.dtype.itemsize not in _UINT:
        return y
    arr = np.asarray(y)
    pick, up = _selected(arr.reshape(-1), np)
    pick, up = pick.reshape(arr.shape), up.reshape(arr.shape)
    if mask is not None:
        pick &= np.broadcast_to(np.asarray(mask, dtype=bool), arr.shape)
    if not pick.any():
        return y
    toward = np.where(up, np.inf, -np.inf).astype(arr.dtype)
    moved = np.where(pick, np.nextafter(arr, toward), arr)
    if isinstance(y, np.ndarray):
        if y.flags.writeable:
            y[...] = moved
            return y
        return moved
    return moved.dtype.type(moved[()])                     # numpy scalar in, numpy scalar out


class JitteredUfunc:
    """Calls the wrapped ufunc and nudges its result; other attributes are the ufunc's."""

    def __init__(self, ufunc, np):
        self.__wrapped__ = ufunc
        self._np = np
        self.__name__ = ufunc.__name__
        self.__doc__ = ufunc.__doc__

    def __call__(self, *args, **kwargs):
        result = self.__wrapped__(*args, **kwargs)
        np = self._np
        where = kwargs.get("where")
        mask = None if where is None or where is True else where
        if isinstance(result, tuple):
            return tuple(_nudge(r, mask, np) for r in result)
        return _nudge(result, mask, np)

    def __getattr__(self, name):                       # nin, nout, types, reduce, outer, ...
        return getattr(self.__wrapped__, name)

    def __repr__(self):
        return f"<ulp-jittered {self.__wrapped__!r}>"


def install():
    import numpy as np
    global _SEED
    _SEED = np.uint64(int(os.environ.get("PWR_ULP_JITTER_SEED", "0")) * 0x5851F42D4C957F2D
                      % 2**64)
    for name in JITTERED:
        original = getattr(np, name, None)
        if isinstance(original, np.ufunc):
            setattr(np, name, JitteredUfunc(original, np))
    np.ulp_jitter = JITTERED                        # a mark a test or a run can check
    if os.environ.get("PWR_ULP_JITTER_VERBOSE"):
        print("ulp_jitter: one ulp on a quarter of numpy." + ", numpy.".join(JITTERED),
              file=sys.stderr)


def _run_next_sitecustomize():
    here = os.path.dirname(os.path.abspath(__file__))
    rest = [p for p in sys.path if os.path.abspath(p or ".") != here]
    spec = importlib.machinery.PathFinder.find_spec("sitecustomize", rest)
    if spec is not None and spec.loader is not None:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)


if os.environ.get("PWR_ULP_JITTER", "1") != "0":
    try:
        install()
    except ImportError:                             # no numpy: nothing to jitter
        pass
_run_next_sitecustomize()
