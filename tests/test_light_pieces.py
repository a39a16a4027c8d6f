"""The light model's pieces against values computed by hand, through the Warp shader (evaluate)
and through the float64 reference: smoothstep, depth window, falloff, beam, superellipse."""

import math

import numpy as np

import fogvol as fv
from fogvol.reference import light_f64
from fogvol.uberlight import evaluate


def both(light, points):
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    warp = evaluate(light, p)[:, 0].astype(np.float64)
    ref = light_f64(light, p)[:, 0]
    return warp, ref


def check(light, points, expected, rel=2e-6, abs_=1e-7):
    warp, ref = both(light, points)
    exp = np.asarray(expected, dtype=np.float64)
    assert np.allclose(ref, exp, rtol=1e-12, atol=1e-12), (ref, exp)
    assert np.allclose(warp, exp, rtol=rel, atol=abs_), (warp, exp)


def smooth(t):
    t = min(max(t, 0.0), 1.0)
    return t * t * (3 - 2 * t)


# a spot whose cross-section is wide open, so only the piece under test varies along the axis
WIDE = dict(width=100.0, height=100.0, wedge=1.0, hedge=1.0)


def test_depth_window_near_edge():
    L = fv.Uberlight(cuton=1.0, nearedge=1.0, **WIDE)
    check(L, [[0, 0, 0.5], [0, 0, 0.25], [0, 0, 1.5], [0, 0, -0.5]],
          [smooth(0.5), 0.25**2 * 2.5, 1.0, 0.0])


def test_near_ramp_wider_than_cuton_is_the_published_one():
    """cuton 0.30, nearedge 0.44: smoothstep(-0.14, 0.30, d) for every d > 0, by hand (t = (d +
    0.14) / 0.44), for a spot along its axis (and none at z <= 0) and for an omni light at that
    distance (whose d = |P| is never negative). Clamping the ramp's start at 0 would rescale it:
    at d = 0.05 it gives 0.074 where the published ramp gives 0.398."""
    e0, e1 = 0.30 - 0.44, 0.30
    want = [smooth((d - e0) / (e1 - e0)) for d in (0.02, 0.05, 0.1, 0.2, 0.29)]
    assert abs(want[1] - 0.398362) < 1e-6 and abs(smooth(0.05 / 0.30) - want[1]) > 0.3
    spot = fv.Uberlight(cuton=0.30, nearedge=0.44, **WIDE)
    check(spot, [[0, 0, d] for d in (0.02, 0.05, 0.1, 0.2, 0.29)] + [[0, 0, 0.0], [0, 0, -0.05], [0.01, 0, -0.1]],
          want + [0.0, 0.0, 0.0])
    for kw in (dict(parallelrays=True), dict(roundness=0.0)):  # behind the light whatever the shape
        check(spot.replace(**kw), [[0, 0, 0.05], [0, 0, -0.05]], [want[1], 0.0])
    omni = fv.Uberlight(type="omni", cuton=0.30, nearedge=0.44)
    check(omni, [[d, 0, 0] for d in (0.02, 0.05, 0.1)] + [[0, 0, -0.2], [0, -0.29, 0]],
          want[:3] + [want[3], want[4]])
    assert evaluate(spot, [[0, 0, 0.05]], full=True)[0, 0] == np.float32(evaluate(spot, [[0, 0, 0.05]])[0, 0])


def test_depth_window_far_edge():
    L = fv.Uberlight(cuton=0.0, cutoff=10.0, faredge=2.0, **WIDE)
    check(L, [[0, 0, 11.0], [0, 0, 10.5], [0, 0, 12.5]], [0.5, 1 - smooth(0.25), 0.0])


def test_equal_edges_are_a_step():
    L = fv.Uberlight(cuton=2.0, nearedge=0.0, cutoff=5.0, faredge=0.0, **WIDE)
    check(L, [[0, 0, 1.999], [0, 0, 2.001], [0, 0, 4.999], [0, 0, 5.001]], [0.0, 1.0, 1.0, 0.0])


def test_omni_depth_window_uses_distance():
    L = fv.Uberlight(type="omni", cuton=0.0, cutoff=3.0, faredge=2.0)
    check(L, [[4.0, 0, 0], [0, -4.0, 0], [0, 0, 4.0]], [0.5] * 3)


def test_falloff_far_branch():
    L = fv.Uberlight(falloff=2.0, falloffdist=1.0, **WIDE)
    check(L, [[0, 0, 2.0], [0, 0, 4.0], [0, 0, 1.0]], [0.25, 1 / 16, 1.0])
    L1 = fv.Uberlight(falloff=1.0, falloffdist=2.0, intensity=3.0, **WIDE)
    check(L1, [[0, 0, 8.0]], [3.0 * 0.25])


def test_falloff_near_branch():
    L = fv.Uberlight(falloff=2.0, falloffdist=1.0, maxintensity=4.0, **WIDE)
    s = math.log(1 / 4.0)
    beta = -2.0 / s
    want = [4.0 * math.exp(s * 0.5**beta), 4.0 * math.exp(s * 0.1**beta)]
    check(L, [[0, 0, 0.5], [0, 0, 0.1]], want, rel=1e-5)


def test_falloff_default_maxintensity_is_a_clamp():
    # M = 1 is 0 * inf in the classic formula; its limit is the intensity itself
    L = fv.Uberlight(falloff=2.0, falloffdist=1.0, **WIDE)
    check(L, [[0, 0, 0.5], [0, 0, 0.02]], [1.0, 1.0])


def test_beam_distribution():
    L = fv.Uberlight(beamdistribution=2.0, **WIDE)
    check(L, [[0.3, 0, 1.0], [0, 0.5, 2.0]], [1 / 1.09, 4.0 / 4.25])


def test_superellipse_ellipse_on_axis_and_diagonal():
    L = fv.Uberlight(width=1.0, height=0.5, wedge=0.5, hedge=0.5, roundness=1.0, cuton=0.0)
    # on the x axis: q = a / x, r = A / x
    t = (1 - 1 / 1.25) / (1.5 / 1.25 - 1 / 1.25)
    # (0.9, 0.6): rho_in = 1.5, rho_out = sqrt(0.72)
    q, r = 1 / 1.5, 1 / math.sqrt(0.72)
    t2 = (1 - q) / (r - q)
    check(L, [[1.25, 0, 1.0], [0.6, 0.4, 1.0], [0.9, 0.6, 1.0], [2.0, 0.0, 1.0], [0.0, 0.0, 1.0]],
          [1 - smooth(t), 1.0, 1 - smooth(t2), 0.0, 1.0], rel=1e-5)


def test_superellipse_projection_and_shear():
    L = fv.Uberlight(width=1.0, height=0.5, wedge=0.5, hedge=0.5, roundness=1.0, cuton=0.0, shearx=0.5)
    t = (1 - 1 / 1.25) / (1.5 / 1.25 - 1 / 1.25)
    # at depth 2 the point (3.5, 0, 2) projects to x/z - shearx = 1.25
    check(L, [[3.5, 0, 2.0]], [1 - smooth(t)], rel=1e-5)


def test_superellipse_square_case():
    L = fv.Uberlight(width=1.0, height=0.5, wedge=0.5, hedge=0.5, roundness=0.0, cuton=0.0)
    check(L, [[1.25, 0.75, 1.0], [1.25, 0.0, 1.0], [0.9, 0.45, 1.0]], [0.25, 0.5, 1.0])


def test_parallel_rays_cross_section_does_not_scale():
    L = fv.Uberlight(parallelrays=True, width=1.0, height=1.0, wedge=0.5, hedge=0.5, roundness=0.0, cuton=0.0)
    check(L, [[1.25, 0, 1.0], [1.25, 0, 10.0], [0.5, 0, 50.0]], [0.5, 0.5, 1.0])


def test_behind_the_spot_and_zero_intensity():
    L = fv.Uberlight(cuton=0.0, nearedge=0.0, **WIDE)
    # the step of equal edges is resolved to 2**-60: 1e-15 beyond the edge is fully on
    check(L, [[0, 0, -1.0], [0.5, 0.5, 0.0], [0, 0, 1e-15]], [0.0, 0.0, 1.0])
    L0 = fv.Uberlight(intensity=0.0, falloff=2.0, maxintensity=3.0)
    check(L0, [[0, 0, 0.5], [0.1, 0, 3.0]], [0.0, 0.0])


def test_colour_and_intensity_scale():
    L = fv.Uberlight(intensity=2.5, color=(1.0, 0.5, 0.25), **WIDE)
    out = evaluate(L, [[0, 0, 1.0]])[0]
    assert np.allclose(out, [2.5, 1.25, 0.625], rtol=1e-7)
