"""Checks an installed egocomp on the embedded sample alone, for the release workflow's runners,
which have no shared data: the version, a known motion estimated back, the compensation, and the
portable kernels giving the detected ones' results to the bit.

    python .ci/smoke.py          # exit 0 when every check passes
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.metadata import version

import egocomp
import numpy as np
from egocomp._core import kernels
from egocomp.data import load_sample

TRUTH = (3.0, 6.0, -4.0)  # rotation °, tx px, ty px: one of egocomp demo's head motions


def results() -> dict[str, str]:
    """This process's estimates and compensations of the sample, as exact hex floats and bytes."""
    disparity, image = load_sample()
    truth = egocomp.Motion(*TRUTH, shape=disparity.shape)
    curr = egocomp.compensate(disparity, truth.inverse(), interpolation="nearest")
    out = {}
    for name, config in (("default", egocomp.EstimatorConfig()), ("paper", egocomp.EstimatorConfig.paper())):
        m = egocomp.estimate_motion(disparity, curr, config=config)
        out[name] = " ".join(float(v).hex() for v in (m.rotation_deg, m.tx, m.ty, m.confidence))
        out[f"{name}/ok"] = str(m.ok)
    out["compensate"] = egocomp.compensate(image, truth).tobytes().hex()
    return out


def main() -> int:
    if sys.argv[1:] == ["--results"]:
        print(json.dumps(results()))
        return 0
    assert egocomp.__version__ == version("egocomp"), (egocomp.__version__, version("egocomp"))
    disparity, _ = load_sample()
    truth = egocomp.Motion(*TRUTH, shape=disparity.shape)
    curr = egocomp.compensate(disparity, truth.inverse(), interpolation="nearest")
    est = egocomp.estimate_motion(disparity, curr)
    errors = (abs(est.rotation_deg - TRUTH[0]), abs(est.tx - TRUTH[1]), abs(est.ty - TRUTH[2]))
    assert est.ok and errors[0] < 1.0 and max(errors[1:]) < 2.0, (est, errors)
    runs = {}
    for simd in ("auto", "portable"):
        env = {**os.environ, "EGOCOMP_SIMD": simd}
        run = subprocess.run([sys.executable, __file__, "--results"], env=env, capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        runs[simd] = json.loads(run.stdout)
    differ = [k for k in runs["auto"] if runs["auto"][k] != runs["portable"][k]]
    assert not differ, f"the portable kernels differ from the {kernels()} ones in {differ}"
    print(
        f"egocomp {egocomp.__version__} on CPython {sys.version.split()[0]}, NumPy {np.__version__}, "
        f"{kernels()} kernels: the sample's motion within {max(errors):.2f}, portable kernels to the bit"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
