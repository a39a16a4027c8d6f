"""The full-screen passes of a split frame in the cost model: their ps_2_0 listings compute the
Warp kernels' pixels (interpreted in fp32), their counts are the hand-counted ones, and a scene
with fog_scale or aa is costed at the fog's resolution plus the passes' fragments."""

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol.cost.counts import count
from fogvol.cost.interp import Interpreter
from fogvol.cost.model import scene_cost
from fogvol.cost.passes import (interleave_listing, interleave_values, resample_passes, resolve_listing,
                                resolve_values, tiled, upsample_listing, upsample_values)
from fogvol.render import Renderer
from fogvol.render.resample import DEPTH_SIGMA, joint_upsample
from conftest import resolve_samples, run_cli, scene_path, small


def _warp_upsample(fog, dlo, dhi, nearest):
    out = wp.empty(dhi.shape, dtype=wp.vec3, device="cpu")
    wp.launch(joint_upsample, dim=dhi.shape, inputs=[0, wp.array(fog, dtype=wp.vec3), wp.array(dlo, dtype=float),
                                                     wp.array(dhi, dtype=float), DEPTH_SIGMA, nearest, out],
              device="cpu")
    return out.numpy().reshape(-1, 3)


@pytest.mark.parametrize("sizes", [(7, 5, 14, 10), (8, 6, 32, 24), (8, 6, 8, 6)], ids=["half", "quarter", "same"])
@pytest.mark.parametrize("nearest", [False, True])
def test_upsample_listing_computes_the_kernels_pixels(sizes, nearest):
    wl, hl, W, H = sizes
    rng = np.random.default_rng(5)
    fog = rng.random((hl, wl, 3)).astype(np.float32)
    dlo = (1 + 3 * rng.random((hl, wl))).astype(np.float32)
    dhi = (1 + 3 * rng.random((H, W))).astype(np.float32)
    dhi[:, : W // 3] = 50.0  # a depth edge: pixels whose neighbours are all across it (the fallback)
    dhi[: H // 3] = dlo[0, 0]  # equal depths: ties between neighbours
    L = upsample_listing(nearest)
    inputs, consts, samplers = upsample_values(L, fog, dlo, dhi, DEPTH_SIGMA)
    got = Interpreter(L.program, "fp32").run(inputs, consts, samplers)["oC0"][:, :3]
    want = _warp_upsample(fog, dlo, dhi, int(nearest))
    assert np.abs(got - want).max() <= 1e-6 * np.abs(want).max()


@pytest.mark.parametrize("aa", [2, 3])
def test_resolve_listing_computes_the_kernels_pixels(aa):
    rng = np.random.default_rng(1)
    H, W = 4, 5
    fog_hi, surf_hi = (rng.random((H * aa, W * aa, 3)).astype(np.float32) for _ in range(2))
    depth = (1 + 10 * rng.random((H * aa, W * aa))).astype(np.float32)
    fog, surf, beauty, d = resolve_samples(aa, fog_hi, surf_hi, depth)
    L = resolve_listing(aa)
    # the surfaces' beauty is their surface where the background is black
    regs = Interpreter(L.program, "fp32").run(*resolve_values(L, aa, fog_hi, surf_hi, surf_hi, depth))
    for reg, layer in (("oC0", beauty), ("oC1", fog), ("oC2", surf)):
        assert np.allclose(regs[reg][:, :3], layer.reshape(-1, 3), rtol=1e-6, atol=0)
    assert np.array_equal(regs["oC3"][:, 0], d.ravel())


def test_pass_counts_are_the_hand_counted_ones():
    # resolve at 2x2: 4 samples x 4 layers fetched; 3 coordinate adds, 4 ops for the first sample
    # and 5 for each other (three sums, beauty's second add, the depth's min), 3 scales, 4 outputs
    c = count(resolve_listing(2).program)
    assert (c["ps20_tex_slots"], c["ps20_alu_slots"], c["fits_ps20"]) == (16, 3 + 4 + 3 * 5 + 3 + 4, True)
    assert not count(resolve_listing(3).program)["fits_ps20"]  # 36 fetches: more than ps_2_0's 32
    up = count(upsample_listing().program)
    assert up["ps20_tex_slots"] == 9 and up["fits_ps20"] and up["dependent_read_levels"] == 1
    assert count(upsample_listing(nearest=True).program)["ps20_alu_slots"] > up["ps20_alu_slots"]


def test_a_plain_frame_has_no_passes():
    assert resample_passes((64, 36), 1.0, 1) == []
    # interleaved planes: the gather from their sub-images, at the fog's resolution
    assert [(p.listing, p.fragments) for p in resample_passes((64, 36), 1.0, 1, jitter=True)] == [("interleave", 64 * 36)]
    assert [p.listing for p in resample_passes((64, 36), 0.5, 1, jitter=True)] == ["interleave", "upsample"]
    assert resample_passes((64, 36), 0.5, 1, jitter=True)[0].fragments == 32 * 18


@pytest.mark.parametrize("size", [(16, 8), (13, 7), (1, 1)], ids=["multiple of 4", "odd", "one pixel"])
def test_interleave_listing_gathers_each_pixel_from_its_sub_image(size):
    # every pixel's fog from its tile (x mod 4, y mod 4) of the tiled target, bit for bit
    W, H = size
    fog = np.random.default_rng(2).random((H, W, 3)).astype(np.float32)
    target = tiled(fog)
    assert target.shape[:2] == (4 * -(-H // 4), 4 * -(-W // 4))
    assert np.array_equal(target[0, 0], fog[0, 0]) and (W < 2 or np.array_equal(target[0, -(-W // 4)], fog[0, 1]))
    L = interleave_listing()
    c = count(L.program)
    assert (c["ps20_alu_slots"], c["ps20_tex_slots"], c["fits_ps20"]) == (5, 1, True)
    got = Interpreter(L.program, "fp32").run(*interleave_values(L, target, size))["oC0"][:, :3]
    assert np.array_equal(got, fog.reshape(-1, 3))


def test_a_split_frame_costs_its_planes_at_the_fogs_resolution_and_its_passes():
    sc = small(fv.load_scene(scene_path("stage_spot")), 160, 90)
    plain = scene_cost(sc, planes=32)
    half = sc.replace(render=sc.render.replace(fog_scale=0.5))
    fc = scene_cost(half, planes=32)
    # the planes' fragments: the renderer's own count for the frame (its cost layers keep the sums)
    measured = Renderer(half).render(planes=32)
    edge = sum(p.edge_pixels for lc in fc.lights for p in lc.planes)
    assert abs(fc.totals["shaded"] - measured.fragments_shaded) <= edge
    assert fc.totals["shaded"] < 0.3 * plain.totals["shaded"]
    assert [(p.listing, p.fragments) for p in fc.passes] == [("interleave", 80 * 45), ("upsample", 160 * 90)]
    aa = scene_cost(sc.replace(render=sc.render.replace(aa=2)), planes=32)
    assert aa.totals == plain.totals  # the fog at the output's resolution: the same planes
    assert [(p.listing, p.fragments) for p in aa.passes] == [("interleave", 160 * 90), ("upsample:nearest", 320 * 180),
                                                             ("resolve:2x2", 160 * 90)]
    extra = sum(p.fragments * p.clocks_per_fragment for p in aa.passes[1:]) / aa.part.fill_rate
    assert aa.seconds == pytest.approx(plain.seconds + extra)  # plain's own passes: the interleave


def test_fogvol_cost_prints_the_passes():
    r = run_cli("cost", scene_path("stage_spot"), "--resolution", "64x36", "--planes", "8", "--aa", "2")
    assert r.returncode == 0, r.stderr
    assert "pass upsample:nearest: 9216 fragments" in r.stdout and "pass resolve:2x2: 2304 fragments" in r.stdout
