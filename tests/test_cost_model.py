"""Per-plane fill and frame cost: the model against the renderer's own fragment counters, the
frame-time formula against the part's published fill rate, and `fogvol cost`."""

import json

import numpy as np
import pytest

import fogvol as fv
from fogvol.cost.model import Part, frame_cost, scene_cost
from fogvol.render import Renderer
from conftest import DEFAULT_SCENES, run_cli, scene_path, small


@pytest.mark.parametrize("jitter", [False, True], ids=["uniform", "interleaved"])
@pytest.mark.parametrize("name", DEFAULT_SCENES)
def test_model_fill_matches_the_fragments_the_renderer_shades(name, jitter):
    # interleaved: each plane's 16 shifted copies, one per sub-image of pixels, against the
    # renderer's per-pixel offsets
    sc = small(fv.load_scene(scene_path(name)), 160, 90)
    sc = sc.replace(render=sc.render.replace(jitter=jitter))
    fc = scene_cost(sc, planes=48)
    r = Renderer(sc).render(planes=48, stats=True)
    assert len(fc.lights) == len(r.lights)
    for light, model, measured in zip(sc.lights, fc.lights, r.lights):
        if not light.volumetric:  # a surfaces-only light rasterizes no planes, in both
            assert not model.planes and measured.fragments_rasterized == 0
            continue
        ras = np.array([p.rasterized for p in model.planes])
        shd = np.array([p.shaded for p in model.planes])
        edge = np.array([p.edge_pixels for p in model.planes])
        assert np.all(np.abs(ras - measured.per_plane_rasterized) <= edge)
        assert np.all(np.abs(shd - measured.per_plane_shaded) <= edge)
        assert abs(int(shd.sum()) - measured.fragments_shaded) <= 0.001 * measured.fragments_shaded + 10
        # each plane's slab is the one the renderer placed (its fp32 bounds)
        bounds = np.asarray(measured.plane_bounds, np.float32)
        assert [(p.near, p.far) for p in model.planes] == [(float(a), float(b)) for a, b in zip(bounds, bounds[1:])]
        for p in model.planes:  # a clipped polygon's pixel-centre count is its area, up to its boundary
            assert abs(p.rasterized - p.area) <= p.edge_pixels


def test_frame_time_formula_and_the_published_fill_rate():
    part = Part()
    assert part.fill_rate == pytest.approx(2.6e9)  # 8 pipes x 325 MHz: the 9700 Pro's 2.6 Gpix/s
    sc = small(fv.load_scene(scene_path("dusty_room")), 160, 90)
    fc = scene_cost(sc, planes=32)
    t = fc.totals
    lc = fc.lights[0]
    assert lc.counts["fits_ps20"] and lc.split is None
    cyc = max(lc.counts["r3x0_cycles"], lc.counts["ps20_tex_slots"], 1)
    # and the interleaved planes' gather: one fragment per pixel
    assert [(p.listing, p.fragments) for p in fc.passes] == [("interleave", 160 * 90)]
    want = (t["shaded"] * cyc + t["rejected"] * part.z_cost + fc.passes[0].clocks) / part.fill_rate
    assert fc.seconds == pytest.approx(want)
    assert t["alu_cycles"] == t["shaded"] * lc.counts["r3x0_cycles"] and t["blends"] == t["shaded"]
    # a part twice as wide is twice as fast
    assert scene_cost(sc, planes=32, part=Part(pipes=16)).seconds == pytest.approx(fc.seconds / 2)


def test_a_shader_over_ps20_costs_its_passes():
    part = Part()
    sc = small(fv.load_scene(scene_path("stage_spot")), 160, 90)
    sc = sc.replace(render=sc.render.replace(exact_slabs=False))  # every plane with the one listing
    fc = scene_cost(sc, planes=32)
    t, lc = fc.totals, fc.lights[0]
    assert not lc.counts["fits_ps20"] and len(lc.split.passes) == 2
    per_fragment = sum(max(p.counts["r3x0_cycles"], p.counts["ps20_tex_slots"], 1) for p in lc.split.passes)
    assert per_fragment > max(lc.counts["r3x0_cycles"], 1)  # the split costs more than the one pass would
    want = (t["shaded"] * per_fragment + t["rejected"] * part.z_cost * 2 + fc.passes[0].clocks) / part.fill_rate
    assert fc.seconds == pytest.approx(want) and t["blends"] == t["shaded"]


def test_plain_polygon_fill_by_hand():
    # a spot straight down the view axis: its cross-section at depth z is a square of half-side A z
    cam = fv.Camera(position=(0, 0, 0), look_at=(0, 0, -1), fov=90, resolution=(100, 100), near=0.1, far=100)
    light = fv.Uberlight(position=(0, 0, 0), aim=(0, 0, -1), width=0.2, height=0.2, wedge=0.0, hedge=0.0,
                         roundness=0.0, cuton=0.5, cutoff=10)
    sc = fv.Scene(camera=cam, medium=fv.Medium(sigma_s=0.1, sigma_a=0.0), lights=[light])
    from fogvol import planes as PL
    from fogvol.render import Placement

    fp = PL.footprint(light, cam)
    ps = PL.place_planes(fp, 4, cam.far)
    fc = frame_cost(sc, np.full((100, 100), cam.far, np.float32), [Placement(fp, ps)], shadows=False)
    for p in fc.lights[0].planes:
        # tan(45 deg) = 1: the square spans 0.2 of the half-screen, i.e. 20 x 20 pixels at any depth
        assert p.area == pytest.approx(400.0, rel=1e-6)
        assert p.rasterized == 400 and p.rejected == 0


def test_cli_cost(tmp_path):
    r = run_cli("cost", "--list", scene_path("stage_spot"))
    assert r.returncode == 0
    names = r.stdout.split()
    assert names[:3] == ["clip_superellipse_straight", "clip_superellipse_vectorized", "spotlight_volume"]
    assert any(n.startswith("uberlight:spot+rounded") for n in names)
    for name in names:
        r = run_cli("cost", "--listing", name, "--json")
        assert r.returncode == 0, r.stderr
        c = json.loads(r.stdout)
        for key in ("ps20_alu_slots", "ps20_tex_slots", "r3x0_cycles", "fits_ps20"):
            assert key in c
    r = run_cli("cost", scene_path("stage_spot"), "--resolution", "80x45", "--planes", "12", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert len(doc["lights"][0]["planes"]) == 12 and doc["predicted_seconds"] > 0
    r = run_cli("cost", scene_path("stage_spot"), "--resolution", "80x45", "--planes", "12")
    assert r.returncode == 0 and "predicted on 8 pipes at 325 MHz" in r.stdout
    r = run_cli("cost", "--listing", "nonsense")
    assert r.returncode != 0 and "--listing = 'nonsense'" in r.stderr


def test_exact_slab_planes_are_those_the_kernels_rule_picks():
    # the omni case of docs/model.md: camera at the origin looking down +z, a point light beside
    # the view rays; each pixel's closest approach to it by brute force along the ray
    from fogvol.cost.model import RadialRays

    light = fv.Uberlight(type="omni", position=(0.5, 0.3, 4.0), falloff=2.0, falloffdist=1e-3, cuton=0.0)
    cam = fv.Camera(position=(0, 0, 0), look_at=(0, 0, 1), up=(0, 1, 0), fov=60, resolution=(32, 32), near=0.001,
                    far=100.0)
    rays = RadialRays.of(light, cam)
    dirs = cam.pixel_directions()
    s = np.linspace(0, 10, 200001)
    for y, x in ((0, 0), (13, 19), (31, 7)):
        d = np.linalg.norm(s[:, None] * dirs[y, x] - np.array([0.5, 0.3, 4.0]), axis=1)
        assert rays.h2[y, x] == pytest.approx(d.min() ** 2 + 1e-6, rel=1e-6)
        assert rays.s_c[y, x] == pytest.approx(s[d.argmin()], abs=1e-4)
        assert rays.lr[y, x] == pytest.approx(np.linalg.norm(dirs[y, x]))
    sc = fv.Scene(camera=cam, medium=fv.Medium(sigma_s=0.04, sigma_a=0.01), lights=[light])
    fc = scene_cost(sc, planes=32)
    lc = fc.lights[0]
    assert lc.exact is not None and lc.exact.counts["ps20_alu_slots"] > lc.counts["ps20_alu_slots"]
    assert all(p.exact for p in lc.planes)  # 32 slabs over 100 m: every one long against its distance
    fine = [p.exact for p in scene_cost(sc, planes=512).lights[0].planes]
    assert any(fine) and not all(fine)  # 512: the slabs near the light's depth, not the far ones
    plain = scene_cost(sc.replace(render=sc.render.replace(exact_slabs=False)), planes=32)
    assert plain.lights[0].exact is None and plain.seconds < fc.seconds
    assert plain.totals["shaded"] == fc.totals["shaded"]


def test_shadow_samples_are_costed_on_every_shaded_fragment():
    # ps_2_0 cannot branch: every fragment of a shadowed light pays for the samples' lookups
    sc = small(fv.load_scene(scene_path("stage_spot")), 160, 90)
    plain = scene_cost(sc, planes=32)
    fc = scene_cost(sc.replace(render=sc.render.replace(shadow_samples=4)), planes=32)
    lc, lp = fc.lights[0], plain.lights[0]
    assert lc.listing == lp.listing + "/shadow-samples-4"
    assert lc.counts["ps20_tex_slots"] == lp.counts["ps20_tex_slots"] * 7  # the fragment, 2 ends, 4 samples
    assert fc.totals["shaded"] == plain.totals["shaded"] and fc.seconds > 2 * plain.seconds
