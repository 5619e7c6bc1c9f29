"""The tools behind "Tests on any CPU" (docs/development.md): the ulp jitter does what it says
(a quarter of the outputs one ulp off, types, out= and where= kept, only when asked for), and
the SIMD helper names features numpy can switch off."""

import json
import os
import subprocess
import sys

from tests.conftest import PYTHON, REPO

PROBE = r"""
import json, numpy as np
x = np.linspace(0.1, 3.0, 20001)
y = np.sin(x)
out = np.zeros_like(x)
returned = np.sin(x, out=out, where=x > 1.0)
print(json.dumps({
    "jittered": hasattr(np, "ulp_jitter"),
    "fraction": float(np.mean(np.sin(x) != np.sin.__wrapped__(x))) if hasattr(np, "ulp_jitter")
    else 0.0,
    "max_ulp": float(np.max(np.abs(np.sin(x) - np.sin.__wrapped__(x)) / np.spacing(y)))
    if hasattr(np, "ulp_jitter") else 0.0,
    "same_twice": bool(np.array_equal(np.sin(x), y)),
    "scalar": type(np.sin(0.3)).__name__, "f32": str(np.exp(np.float32(0.5)).dtype),
    "out": returned is out, "where_kept": bool(np.all(out[x <= 1.0] == 0.0)),
    "exact": [float(np.sin(0.0)), float(np.cos(0.0)), float(np.exp(0.0)), float(np.log(1.0))],
    "power": float(np.mean(np.power(x, 2.0) != np.power.__wrapped__(x, 2.0)))
    if hasattr(np, "ulp_jitter") else 0.0,
    "ufunc_attrs": [np.sin.nin, np.sin.nout, np.add.reduce([1.0, 2.0])],
}))
"""


def probe(**env):
    found = subprocess.run([PYTHON, "-c", PROBE], cwd=REPO, capture_output=True, text=True,
                           env={k: v for k, v in dict(os.environ, **env).items()
                                if v is not None}, timeout=120)
    assert found.returncode == 0, found.stderr
    return json.loads(found.stdout)


def test_the_jitter_moves_a_quarter_by_one_ulp_and_only_when_asked():
    jitter = str(REPO / "tools" / "ulp_jitter")
    on = probe(PYTHONPATH=jitter)
    assert on["jittered"] and 0.2 < on["fraction"] < 0.3 and on["max_ulp"] <= 1.0
    assert on["same_twice"]                                 # deterministic within a run
    assert on["scalar"] == "float64" and on["f32"] == "float32"
    assert on["out"] and on["where_kept"]
    assert on["exact"] == [0.0, 1.0, 1.0, 0.0] and 0.2 < on["power"] < 0.3
    assert on["ufunc_attrs"] == [1, 1, 3.0]
    other = probe(PYTHONPATH=jitter, PWR_ULP_JITTER_SEED="1")
    assert 0.2 < other["fraction"] < 0.3
    assert not probe(PYTHONPATH=jitter, PWR_ULP_JITTER="0")["jittered"]
    assert not probe(PYTHONPATH=None)["jittered"]


def test_the_simd_helper_names_only_what_numpy_can_switch_off():
    sys.path.insert(0, str(REPO / "tools"))
    try:
        from simd_features import to_disable
    finally:
        sys.path.remove(str(REPO / "tools"))
    dispatched = ["SSSE3", "AVX", "FMA3", "AVX2", "AVX512F", "AVX512_SKX"]
    assert to_disable({"AVX2": True, "FMA3": True, "AVX512F": True, "AVX512_SKX": True,
                       "AVX512VL": True}, dispatched) == ["AVX512F", "AVX512_SKX"]
    assert to_disable({"AVX2": True, "FMA3": True, "AVX512F": False}, dispatched) == \
        ["FMA3", "AVX2"]
    assert to_disable({"SSSE3": True}, dispatched) == []
    listed = subprocess.run([PYTHON, "tools/simd_features.py"], cwd=REPO, capture_output=True,
                            text=True, timeout=60)
    assert listed.returncode == 0, listed.stderr
    off = listed.stdout.split()
    check = subprocess.run([PYTHON, "tools/simd_features.py", "--check"], cwd=REPO,
                           capture_output=True, text=True, timeout=60,
                           env=dict(os.environ, NPY_DISABLE_CPU_FEATURES=" ".join(off)))
    assert check.returncode == 0, check.stderr             # numpy imports with them off
    assert not set(off) & set(check.stdout.split(":")[1].split())
