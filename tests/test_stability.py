"""Stiff media, the classic formulas' traps, extreme scales and odd geometry: no NaN or Inf in any
precision, and agreement with the float64 reference where it can follow."""

import numpy as np
import pytest

from fogvol.stability import cases, run_case

CASES = cases()


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_case_is_finite_in_every_precision(case):
    r = run_case(case, reference=False)
    assert r.non_finite == 0
    assert np.isfinite(r.max_value)
    # fp24 keeps 17 bits: it tracks fp32 in every case (fp16 is allowed to fail at extreme scales)
    assert r.fp24_vs_fp32 < 2e-3, r


THIN = [c for c in CASES if c.reference and not c.name.startswith(("optical thickness per plane 1", "one plane"))]


@pytest.mark.parametrize("case", THIN, ids=[c.name for c in THIN])
def test_case_agrees_with_the_reference(case):
    r = run_case(case, reference=True)
    assert r.error_vs_reference is not None and r.error_vs_reference < 0.02, r


def test_stiff_medium_converges_with_planes():
    """Thick fog: planes coarser than an optical depth miss light, but the error falls with planes."""
    from fogvol.reference import relative_rmse, render_reference
    from fogvol.render import Renderer

    case = next(c for c in CASES if c.name == "optical thickness per plane 1")
    ref = render_reference(case.scene, samples=1024).beauty
    R = Renderer(case.scene)
    errs = [relative_rmse(R.render(planes=n).beauty, ref) for n in (64, 512, 4096)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.02
