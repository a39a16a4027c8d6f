"""The default scenes' images at 160x90 against the recorded golden ones (tests/golden.py): bit
for bit where the kernels are compiled as they were when recorded (the same Warp, for the same
host CPU), else to the block means within a relative 1e-4 of the layer's peak."""

import json

import numpy as np
import pytest

import golden

with open(golden.DATA) as fh:
    RECORD = json.load(fh)


def _same_build() -> bool:
    import warp as wp

    return RECORD["warp"] == wp.__version__ and RECORD["cpu"] == golden.host_cpu()


@pytest.mark.parametrize("case", list(golden.cases()), ids=lambda c: golden.case_id(*c) if isinstance(c, tuple) else c)
def test_images_match_the_golden_ones(case):
    want = RECORD["cases"][golden.case_id(*case)]
    got = golden.fingerprint(golden.render_case(*case))
    if _same_build():
        assert {k: v["sha256"] for k, v in got.items()} == {k: v["sha256"] for k, v in want.items()}
    for k in golden.LAYERS:
        a, b = np.array(got[k]["blocks"]), np.array(want[k]["blocks"])
        assert np.abs(a - b).max() <= 1e-4 * max(np.abs(b).max(), 1e-30), k
