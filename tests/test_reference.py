"""The plane renderer against the independent float64 integrator, on small images of every default scene."""

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol.reference import ShadowMapF64, relative_rmse, render_reference
from fogvol import Renderer, RenderOptions
from fogvol.shadow import ShadowMapData, build_shadow_map
from conftest import DEFAULT_SCENES, scene_path, small

_REF = {}


def reference(name):
    if name not in _REF:
        sc = small(fv.load_scene(scene_path(name)))
        _REF[name] = (sc, render_reference(sc, samples=1024))
    return _REF[name]


@pytest.mark.parametrize("name", DEFAULT_SCENES)
def test_plane_renderer_within_one_percent_at_256_planes(name):
    sc, ref = reference(name)
    assert ref.error_bound < 1e-3  # the reference's own quadrature error (Richardson estimate)
    r = Renderer(sc).render(planes=256)
    assert np.all(np.isfinite(r.beauty))
    assert relative_rmse(r.beauty, ref.beauty) < 0.01
    assert relative_rmse(r.fog, ref.fog) < 0.01
    assert relative_rmse(r.surface, ref.surface) < 1e-3


@pytest.mark.parametrize("name", DEFAULT_SCENES)
def test_error_falls_as_planes_increase(name):
    sc, ref = reference(name)
    R = Renderer(sc)
    errs = [relative_rmse(R.render(planes=n).fog, ref.fog) for n in (16, 64, 256)]
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < errs[0] / 8  # at least first-order convergence over a factor 16 in planes


@pytest.mark.parametrize("method", ["rays", "raster"])
@pytest.mark.parametrize("name", DEFAULT_SCENES)
def test_shadow_maps_agree_with_the_reference_ray_caster(name, method):
    sc = fv.load_scene(scene_path(name))
    light = sc.lights[0]
    v, f, _ = sc.geometry()
    ref = ShadowMapF64.build(light, v[f])
    R = Renderer(sc)
    got = build_shadow_map(light, R.mesh, R.device, keep_host=True, method=method).depth
    a, b = np.minimum(got, 1e4), np.minimum(ref.depth, 1e4)
    close = np.abs(a - b) <= 1e-4 * np.maximum(1.0, b)
    assert close.mean() > 0.9999  # a handful of texels graze a triangle edge


def test_api_returns_arrays_and_stats():
    sc, _ = reference("stage_spot")
    r = Renderer(sc).render(planes=32, stats=True)
    H, W = sc.camera.height, sc.camera.width
    for img in (r.beauty, r.fog, r.surface):
        assert img.shape == (H, W, 3) and img.dtype == np.float32
    assert r.depth.shape == (H, W) and r.fill.shape == (H, W)
    st = r.lights[0]
    assert st.per_plane_shaded.sum() == st.fragments_shaded == r.shaded.sum()
    assert st.per_plane_rasterized.sum() == st.fragments_rasterized == r.fill.sum()
    assert r.fragments_shaded <= r.fragments_rasterized


def test_interleaved_planes_keep_the_midpoint_order():
    """Interleaved offsets move each slab with its sample: per pixel the rule stays second order,
    within a small factor of the uniform planes' error (with samples off the slab centres the error
    was first order, ~ (1/2 - j) sigma_t ds: 11x the uniform error at 256 planes here)."""
    import dataclasses

    sc = small(fv.load_scene(scene_path("stage_spot")))
    sc = sc.replace(lights=[dataclasses.replace(l, shadow=dataclasses.replace(l.shadow, enabled=False))
                            for l in sc.lights])
    ref = render_reference(sc, samples=2048)
    R = Renderer(sc)
    uniform = [relative_rmse(R.render(planes=n).fog, ref.fog) for n in (64, 256)]
    jittered = [relative_rmse(R.render(planes=n, jitter=True).fog, ref.fog) for n in (64, 256)]
    assert jittered[1] < 1.5 * uniform[1], (jittered, uniform)
    assert jittered[1] < jittered[0] / 16, jittered  # second order over a factor 4 in planes


@pytest.mark.parametrize("placement", ["uniform", "equiangular"])
@pytest.mark.parametrize("exact_slabs", [True, False])
def test_interleaved_offsets_add_no_bias_at_the_ends(placement, exact_slabs):
    """The camera inside an omni light's volume: the light is on at the first plane's slab. Slabs
    shifted with their samples there (and unequal slabs' samples off their middles) left an error
    linear in each pixel's offset, ~0.4% of the fog at 128 planes, that no pixel filter removes:
    per offset class of the 4x4 pattern, the mean error must be as small as the uniform planes'."""
    sc = small(fv.load_scene(scene_path("lantern_omni"))).replace(meshes=[])
    ref = render_reference(sc, samples=1024).fog
    R = Renderer(sc)
    kw = dict(planes=128, placement=placement, exact_slabs=exact_slabs)
    err = (R.render(jitter=True, **kw).fog - ref)[..., 0] / ref[..., 0].mean()
    base = np.abs((R.render(jitter=False, **kw).fog - ref)[..., 0]).mean() / ref[..., 0].mean()
    yy, xx = np.mgrid[0:sc.camera.height, 0:sc.camera.width]
    x0, x1, y0, y1 = xx & 1, (xx >> 1) & 1, yy & 1, (yy >> 1) & 1
    offset = 8 * (x0 ^ y0) + 4 * y0 + 2 * (x1 ^ y1) + y1  # the kernel's Bayer index
    bias = np.array([err[offset == k].mean() for k in range(16)])
    assert np.abs(bias).max() < max(2 * base, 5e-4), (bias, base)


@pytest.mark.parametrize("name", ["lantern_omni", "dusty_room"])
def test_shadow_samples_average_the_shadow_edges(name):
    """Shadow edges crossing the slabs are the largest error at few planes (docs/performance.md's
    budget): with 4 shadow samples in the slabs an edge crosses, 128 planes come at least 2x
    closer to the reference (32 planes 1.2x: there the light's own edges weigh in too), and the
    error still falls as planes grow."""
    sc = small(fv.load_scene(scene_path(name)))
    ref = render_reference(sc, samples=1024).fog
    R = Renderer(sc)
    err = {(n, s): relative_rmse(R.render(planes=n, shadow_samples=s).fog, ref) for n in (32, 128) for s in (1, 4)}
    assert err[32, 4] < err[32, 1] / 1.2 and err[128, 4] < err[128, 1] / 2, err
    assert err[128, 4] < err[32, 4] / 3, err


@pytest.mark.parametrize("name,resolution", [("dusty_room", 300), ("stage_spot", 512), ("lantern_omni", 77)])
def test_fp32_texel_addressing_equals_the_texture_coordinates(name, resolution):
    """The fp32 kernels index shadow texels as integers; the all-features kernel forms the texture
    coordinates (floor(X) + 1/2) / res and addresses them as the texture unit does. Every tap must
    be the same texel, so the images are equal bit for bit (a parallel and a radial spot's map, an
    omni light's six faces; power-of-two and other resolutions)."""
    import dataclasses

    sc = small(fv.load_scene(scene_path(name)), 96, 54)
    sc = sc.replace(lights=[dataclasses.replace(l, shadow=dataclasses.replace(l.shadow, resolution=resolution))
                            for l in sc.lights])
    R = Renderer(sc)
    a = R.render(planes=48).beauty
    b = R.render(planes=48, full=True).beauty
    assert np.array_equal(a, b)


@pytest.mark.parametrize("name,resolution", [("dusty_room", None), ("stage_spot", None), ("stage_spot", 77),
                                             ("lantern_omni", None), ("lantern_omni", 77)])
def test_footprint_bounds_leave_the_image_unchanged(name, resolution, monkeypatch):
    """The fp32 filter's shortcut through the bounds of its four texels (by blocks of footprints on
    a CPU) gives the four-tap filter's value bit for bit, against a render with no bounds at all:
    for the omni light's cube map and for spot maps (a CPU kernel reads them for both, a GPU one
    for the cube map only; also at a resolution the blocks do not divide); and the shortcut is
    taken: bounds that claim every footprint lit change the image."""
    import dataclasses

    sc = small(fv.load_scene(scene_path(name)), 96, 54)
    if resolution is not None:
        sc = sc.replace(lights=[dataclasses.replace(l, shadow=dataclasses.replace(l.shadow, resolution=resolution))
                                for l in sc.lights])
    none = RenderOptions(footprint_bounds_gpu=(), footprint_bounds_cpu=())
    R = Renderer(sc, options=none)
    plain = R.render(planes=48)
    assert not any(s.features.footprint_bounds for s in R.light_setups() if s is not None)
    both = RenderOptions(footprint_bounds_gpu=("omni", "spot"), footprint_bounds_cpu=("omni", "spot"))
    R = Renderer(sc, options=both)
    got = R.render(planes=48)
    assert all(s.features.footprint_bounds for s in R.light_setups() if s is not None and s.features.shadow != "none")
    assert np.array_equal(got.beauty, plain.beauty) and np.array_equal(got.fog, plain.fog)

    def all_lit(self, block=1, bands=None):
        d = self.device_depth  # both bounds 2^127 (bfloat16 0x7f00), above every reference depth
        m = -(-d.shape[1] // block)
        return wp.full((d.shape[0] * m, m), 0x7F007F00, dtype=wp.uint32, device=d.device)

    monkeypatch.setattr(ShadowMapData, "bounds", all_lit)
    assert not np.array_equal(Renderer(sc, options=both).render(planes=48).fog, plain.fog)


@pytest.mark.parametrize("name", ["stage_spot", "lantern_omni"])
def test_gpu_variant_equals_cpu_variant(name):
    """The kernels built for a GPU (the shader's cmp chains, both smoothsteps in full) and for a
    CPU (branches around them) give the same image bit for bit, run on the same device: a spot
    with a cuton ramp and the omni light's cube faces."""
    sc = small(fv.load_scene(scene_path(name)), 96, 54)
    want = Renderer(sc).render(planes=48)
    R = Renderer(sc, options=RenderOptions(variant="gpu"))
    got = R.render(planes=48)
    assert all(not s.features.cpu for s in R.light_setups() if s is not None)
    assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fog, want.fog)


@pytest.mark.parametrize("block", [1, 2, 4])
def test_footprint_bounds_are_the_clamped_two_by_two_extremes(block):
    """Each block of footprints' word holds the min of the texels their filters read rounded down
    and the max rounded up to bfloat16 (a float's upper 16 bits): bounds that still hold, within
    one bfloat16 step, exact where the extremes are bfloat16 values (the first face), and the
    map's no-hit 3e38 rounded up to a finite bound. Five texels a side: the last block of 2 or 4
    is clamped."""
    rng = np.random.default_rng(11)
    d = rng.uniform(-10, 10, (3, 5, 5)).astype(np.float32)
    d[0] = (d[0].view(np.uint32) & np.uint32(0xFFFF0000)).view(np.float32)  # bfloat16 values
    d[0, 0, 0] = 0.0
    d[1, 2, 2] = 3.0e38
    sm = ShadowMapData(depth=None, device_depth=wp.array(d, dtype=float), mapping=(0, 0, 0, 0), resolution=5,
                       slope=0.0, offset=0.0, footprint=(0.0, 0.0))
    m = -(-5 // block)
    bits = sm.bounds(block).numpy().reshape(3, m, m).astype(np.uint32)
    lo = (bits << np.uint32(16)).view(np.float32).astype(np.float64)
    hi = (bits & np.uint32(0xFFFF0000)).view(np.float32).astype(np.float64)
    mn, mx, step = (np.empty((3, m, m)) for _ in range(3))
    for j in range(m):
        for i in range(m):
            # the footprints of block (i, j) start at texels block i .. block i + block - 1 (those
            # on the face) and each reads its texel and the next, clamped to the face
            t = d[:, j * block:min(j * block + block + 1, 5), i * block:min(i * block + block + 1, 5)]
            t = t.reshape(3, -1).astype(np.float64)
            mn[:, j, i], mx[:, j, i] = t.min(axis=1), t.max(axis=1)
            step[:, j, i] = 2.0 ** (np.floor(np.log2(np.maximum(np.abs(t), 1e-30))) - 7).max(axis=1)
    assert np.all(lo <= mn) and np.all(hi >= mx)
    assert np.all(mn - lo < step) and np.all(hi - mx < step)  # within a bfloat16 step of a tap
    assert np.array_equal(lo[0], mn[0]) and np.array_equal(hi[0], mx[0])  # exact for bfloat16 extremes
    no_hit = mx[1] == np.float32(3.0e38)
    assert no_hit.any() and np.all(hi[1][no_hit] < 3.02e38)  # a finite bound
    assert sm.bounds(block) is sm.bounds(block)  # built once, kept with the map


def test_replayed_launches_render_the_same_frames():
    """On a GPU the Renderer keeps its frame buffers and replays recorded launches (here forced on
    a one-thread CPU Renderer). Frames must equal a Renderer that launches afresh, a changed light
    must be re-recorded rather than replayed stale, a resized camera must get new buffers, and the
    host copy of a frame must not change when the next one is rendered."""
    for name in ("dusty_room", "lantern_omni"):
        sc = small(fv.load_scene(scene_path(name)), 48, 27)
        A = Renderer(sc, threads=1, options=RenderOptions(replay=True))
        B = Renderer(sc, threads=1)
        first = A.render(planes=24)
        kept = first.beauty.copy()
        assert np.array_equal(first.beauty, B.render(planes=24).beauty)
        light = sc.lights[0]
        changed = sc.replace(lights=[light.replace(intensity=2 * light.intensity)] + sc.lights[1:])
        for scene in (changed, small(changed, 40, 30)):
            A.set_scene(scene)
            B.set_scene(scene)
            got, want = A.render(planes=24), B.render(planes=24)
            assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fog, want.fog)
        assert np.array_equal(first.beauty, kept)


def test_footprint_kernel_equals_the_numpy_footprint():
    """A frame's lights' footprints come from one float64 kernel (fogvol.render.footprint); the
    NumPy construction in fogvol.planes is the reference. Over random poses of every default
    light (inside, partly and wholly outside the view, behind the camera), shears and spreads,
    the kernel gives the same scissor, the same depth range to 1e-12 and the same visibility."""
    from fogvol import planes as PL
    from fogvol.render.footprint import Footprints

    rng = np.random.default_rng(11)
    kernel = Footprints()
    lights, cams = [], []
    for name in DEFAULT_SCENES + ["sun_sweep"]:
        sc = fv.load_scene(scene_path(name))
        lights += sc.lights
        cams.append(sc.camera)
    seen = {True: 0, False: 0}
    for trial in range(300):
        cam = cams[trial % len(cams)]
        light = lights[rng.integers(len(lights))]
        pos = tuple(np.asarray(light.position) + rng.normal(0.0, 4.0, 3))
        aim = tuple(np.asarray(pos) + rng.normal(0.0, 1.0, 3))
        changes = dict(position=pos, aim=aim)
        if light.type == "spot":
            changes.update(shearx=float(rng.uniform(-0.3, 0.3)), width=float(light.width * rng.uniform(0.5, 3)))
        moved = [light.replace(**changes) for _ in range(int(rng.integers(1, 3)))]
        got = kernel(moved, cam)
        for L, g in zip(moved, got):
            want = PL.footprint(L, cam)
            assert g.visible == want.visible and g.rect == want.rect, (trial, g.rect, want.rect)
            if want.visible:
                assert abs(g.z_near - want.z_near) <= 1e-12 * (1 + want.z_near)
                assert abs(g.z_far - want.z_far) <= 1e-12 * (1 + want.z_far)
            np.testing.assert_array_equal(g.halfspaces, want.halfspaces)
            seen[want.visible] += 1
    assert seen[True] > 50 and seen[False] > 20  # both cases were met
