"""The plane loop's slab arithmetic and an omni light's reach, against float64 and against the
renderer with the reach test switched off."""

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol import RenderOptions
from fogvol.render import Renderer, slab, sphere_interval

MARGIN = RenderOptions().reach_margin
from conftest import scene_path, small


@wp.kernel
def _slabs(sigma_t: wp.array(dtype=float), ds: wp.array(dtype=float), out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    out[i] = slab(sigma_t[i], ds[i])


@wp.kernel
def _spheres(o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), radius: float, out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    out[i] = sphere_interval(o[i], d[i], radius)


def test_slab_transmittance_and_weight_match_float64():
    # x = sigma_t ds from 1e-9 to 60, densely around the series' cut at 1/4, and sigma_t = 0
    x = np.concatenate([np.geomspace(1e-9, 60.0, 4000), np.linspace(0.2, 0.3, 2001), [0.25]])
    ds = np.geomspace(1e-3, 1e3, len(x))
    sigma = (x / ds).astype(np.float32)
    ds = ds.astype(np.float32)
    sigma = np.append(sigma, np.float32(0.0))
    ds = np.append(ds, np.float32(2.5))
    out = wp.empty(len(ds), dtype=wp.vec2)
    wp.launch(_slabs, dim=len(ds), inputs=[wp.array(sigma), wp.array(ds)], outputs=[out])
    got = out.numpy().astype(np.float64)
    x64 = sigma.astype(np.float64) * ds.astype(np.float64)  # the kernel's x, up to its one rounding
    T = np.exp(-x64)
    w = np.where(x64 > 0, ds * -np.expm1(-x64) / np.where(x64 > 0, x64, 1.0), ds)
    # fp32 rounding of x itself moves T by up to x * 2^-24 relative
    assert np.all(np.abs(got[:, 0] - T) <= 2.5e-7 * T + 6e-8 * x64 * T)
    assert np.all(np.abs(got[:, 1] - w) <= 3e-7 * w)
    # the old form ds (1 - T) / x loses ~1e-7 / x of w to the cancellation in 1 - T: the series
    # must do much better where x is small
    small_x = (x64 > 1e-4) & (x64 < 1e-2)
    assert np.all(np.abs(got[small_x, 1] - w[small_x]) <= 3e-7 * w[small_x])


def _interval64(o, d, radius):
    a = np.einsum("ij,ij->i", d, d)
    b = np.einsum("ij,ij->i", o, d)
    disc = b * b - a * (np.einsum("ij,ij->i", o, o) - radius ** 2)
    root = np.sqrt(np.maximum(disc, 0.0))
    return disc > 0, (-b - root) / a, (-b + root) / a


def test_sphere_interval_holds_the_reach_against_float64():
    """What the renderer needs: the fp32 interval of the widened reach contains every point of
    the light's own sphere on the ray (float64), and lies inside a sphere a little wider still."""
    rng = np.random.default_rng(7)
    n = 20000
    radius = 3.0
    reach = radius * (1.0 + MARGIN)
    # origins inside, near and far outside (up to 1000 radii), directions of any length
    o = rng.normal(size=(n, 3)) * np.geomspace(0.1, 3000.0, n)[:, None]
    d = rng.normal(size=(n, 3)) * rng.uniform(0.2, 5.0, (n, 1))
    # aim half of them at the sphere, so that most of those hit it (some graze it)
    aim = rng.normal(size=(n, 3)) * radius * 0.8 - o
    d[::2] = aim[::2] * rng.uniform(0.01, 2.0, (n // 2, 1))
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    out = wp.empty(n, dtype=wp.vec2)
    wp.launch(_spheres, dim=n, inputs=[wp.array(o32, dtype=wp.vec3), wp.array(d32, dtype=wp.vec3), reach],
              outputs=[out])
    got = out.numpy().astype(np.float64)
    o64, d64 = o32.astype(np.float64), d32.astype(np.float64)
    hit, lo, hi = _interval64(o64, d64, radius)
    assert hit.sum() > n // 3
    assert np.all(got[hit, 0] <= lo[hit]) and np.all(got[hit, 1] >= hi[hit])
    wide_hit, wlo, whi = _interval64(o64, d64, radius * (1.0 + 2.0 * MARGIN))
    empty = got[:, 1] < got[:, 0]
    assert np.all(wide_hit[~empty])
    assert np.all(got[~empty, 0] >= wlo[~empty]) and np.all(got[~empty, 1] <= whi[~empty])


def _omni_scenes():
    sc = small(fv.load_scene(scene_path("lantern_omni")), 96, 54)
    outside = sc.replace(camera=sc.camera.replace(position=(19.0, 6.0, 21.0)))  # 28 from the light, reach 11
    return {"inside": sc, "outside": outside}


@pytest.mark.parametrize("where", ["inside", "outside"])
@pytest.mark.parametrize("placement", ["equiangular", "uniform"])
def test_omni_reach_skips_only_fragments_the_light_does_not_reach(where, placement):
    sc = _omni_scenes()[where]
    kw = dict(planes=64, placement=placement, stats=True)
    with_reach = Renderer(sc, threads=1).render(**kw)
    # reach 0: every fragment of the box is shaded
    without = Renderer(sc, threads=1, options=RenderOptions(reach_margin=-1.0)).render(**kw)
    assert with_reach.fog.max() > 0
    assert np.abs(with_reach.fog - without.fog).max() <= 1e-6 * without.fog.max()
    assert np.array_equal(with_reach.surface, without.surface)
    # the counters are the hardware's (the clipped planes' fragments), not the skipped work
    assert np.array_equal(with_reach.fill, without.fill) and np.array_equal(with_reach.shaded, without.shaded)
    # and the comparison can fail: a reach short of the light's range drops lit fragments
    short = Renderer(sc, threads=1, options=RenderOptions(reach_margin=-0.5)).render(**kw)
    assert np.abs(short.fog - without.fog).max() > 1e-3 * without.fog.max()
