"""Fog at a reduced resolution and anti-aliasing (fogvol.render.resample): the depth-guided
upsampling never mixes across a depth edge, the resolve is a box filter with the nearest depth,
aa=N is the N-times-larger frame resolved, and the fog converges to the closed form."""

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol.reference import airlight_image, away_from_light, beside_the_rays, relative_rmse
from fogvol.render import Renderer
from fogvol.render.resample import DEPTH_SIGMA, joint_upsample, split_scenes
from conftest import resolve_samples, scene_path


def _upsample(fog_lo, depth_lo, depth_hi, nearest=0):
    out = wp.empty(depth_hi.shape, dtype=wp.vec3, device="cpu")
    wp.launch(joint_upsample, dim=depth_hi.shape, inputs=[0, wp.array(fog_lo, dtype=wp.vec3, device="cpu"),
                                                          wp.array(depth_lo, dtype=float, device="cpu"),
                                                          wp.array(depth_hi, dtype=float, device="cpu"), DEPTH_SIGMA,
                                                          nearest, out], device="cpu")
    return out.numpy()


def test_upsampling_never_mixes_across_a_depth_edge():
    # a near wall (depth 2, fog A) left of a far one (depth 20, fog B), the edge of the full
    # resolution falling between the low resolution's pixels and off their grid
    H, W = 12, 16
    depth_hi = np.where(np.arange(W)[None, :] < 7, 2.0, 20.0).repeat(H, 0).astype(np.float32)
    depth_lo = depth_hi[1::2, 1::2].copy()  # the low resolution's pixel centres
    A, B = np.array([0.3, 0.2, 0.1]), np.array([0.01, 0.05, 0.02])
    fog_lo = np.where((depth_lo < 10)[..., None], A, B).astype(np.float32)
    want = np.where((depth_hi < 10)[..., None], A, B)
    for nearest in (0, 1):
        assert np.allclose(_upsample(fog_lo, depth_lo, depth_hi, nearest), want, rtol=1e-6, atol=0)


def test_upsampling_is_bilinear_where_the_depth_is_flat():
    rng = np.random.default_rng(3)
    fog_lo = rng.random((5, 7, 3)).astype(np.float32)
    up = _upsample(fog_lo, np.ones((5, 7), np.float32), np.ones((10, 14), np.float32))
    # pixel (y, x) of the doubled grid sits at (y + 0.5) / 2 - 0.5 of the original
    y, x = 4, 9
    u, v = (x + 0.5) / 2 - 0.5, (y + 0.5) / 2 - 0.5
    x0, y0, fx, fy = int(np.floor(u)), int(np.floor(v)), u - np.floor(u), v - np.floor(v)
    want = ((1 - fx) * (1 - fy) * fog_lo[y0, x0] + fx * (1 - fy) * fog_lo[y0, x0 + 1]
            + (1 - fx) * fy * fog_lo[y0 + 1, x0] + fx * fy * fog_lo[y0 + 1, x0 + 1])
    assert np.allclose(up[y, x], want, rtol=1e-5)


def test_resolve_is_the_box_mean_and_the_nearest_depth():
    rng = np.random.default_rng(1)
    n, H, W = 3, 4, 5
    fog_hi, surf_hi = (rng.random((H * n, W * n, 3)).astype(np.float32) for _ in range(2))
    depth = (1 + 10 * rng.random((H * n, W * n))).astype(np.float32)

    def box(a):
        return a.reshape(H, n, W, n, -1).mean(axis=(1, 3))

    fog, surf, beauty, d = resolve_samples(n, fog_hi, surf_hi, depth)
    assert np.allclose(fog, box(fog_hi), rtol=1e-5) and np.allclose(surf, box(surf_hi), rtol=1e-5)
    assert np.allclose(beauty, box(surf_hi + fog_hi), rtol=1e-5)  # the surfaces plus the fog
    assert np.array_equal(d, depth.reshape(H, n, W, n).min(axis=(1, 3)))


def test_cost_layers_keep_the_frames_fragments():
    # fog at half the resolution: each output pixel has a quarter of its fog pixel's fragments
    sc = fv.load_scene(scene_path("stage_spot"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(64, 36)))
    got = Renderer(sc).render(planes=24, fog_scale=0.5)
    lo = Renderer(split_scenes(sc, 0.5, 1)[1]).render(planes=24)
    assert lo.fill.shape == (18, 32) and lo.fill.sum() > 0
    for layer in ("fill", "shaded"):
        want = np.kron(getattr(lo, layer), np.ones((2, 2))) / 4
        assert np.allclose(getattr(got, layer), want, rtol=1e-6, atol=0), layer
    assert got.fragments_shaded == lo.fragments_shaded


def _listed(R: Renderer) -> np.ndarray:
    # the pixels the last aa frame of R lit by their samples
    return R._split.multisampled.listed()


@pytest.mark.parametrize("background, n", [((0.0, 0.0, 0.0), 2), ((0.2, 0.5, 1.25), 2), ((0.2, 0.5, 1.25), 3)],
                         ids=["black", "lit background", "lit background, aa 3"])
def test_aa_is_the_larger_frame_resolved_where_it_lists_pixels(background, n):
    # aa=n lists the pixels whose samples see different surfaces or whose light varies: their
    # surfaces and beauty are those of the frame at n times the resolution, box filtered; the
    # others are the plain frame's, lit at their centres. Depth: the nearest sample everywhere;
    # the background, seen through the fog past the far plane, composited sample by sample
    sc = fv.load_scene(scene_path("stage_spot"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(48, 27)), render=sc.render.replace(background=background))
    big_scene = sc.replace(camera=sc.camera.replace(resolution=(48 * n, 27 * n)))
    big = Renderer(big_scene).render(planes=32)
    R = Renderer(sc)
    aa = R.render(planes=32, aa=n)
    listed = _listed(R)
    plain = R.render(planes=32)

    def blocks(a):  # (27, n, 48, n, ...): each output pixel's samples
        return a.reshape(27, n, 48, n, *a.shape[2:])

    def box(a):
        return blocks(a).mean(axis=(1, 3))

    # every silhouette: samples of one pixel whose normals or albedos differ, or whose depths
    # jump (from the primary rays at n times the resolution)
    _, normal, albedo = (blocks(a.numpy().reshape(27 * n, 48 * n, -1)) for a in Renderer(big_scene).primary())
    n0, a0 = normal[:, :1, :, :1], albedo[:, :1, :, :1]
    jumps = np.ptp(blocks(big.depth), axis=(1, 3)) > 0.2 * aa.depth
    edges = ((np.sum(normal * n0, axis=-1) < np.cos(np.radians(5.0))).any(axis=(1, 3))
             | (albedo != a0).any(axis=(1, 3, 4)) | jumps)
    assert edges.any() and listed[edges].all()
    assert 0 < listed.sum() < listed.size
    assert np.allclose(aa.surface[listed], box(big.surface)[listed], rtol=1e-5, atol=1e-7)
    assert np.allclose((aa.beauty - aa.fog)[listed], box(big.beauty - big.fog)[listed], rtol=1e-5, atol=1e-7)
    for layer in ("surface", "fog", "beauty"):
        assert np.array_equal(getattr(aa, layer)[~listed], getattr(plain, layer)[~listed]), layer
    assert np.array_equal(aa.depth, blocks(big.depth).min(axis=(1, 3)))
    assert aa.fragments_shaded == pytest.approx(plain.fragments_shaded, rel=1e-6)
    if any(background):
        assert (big.depth >= sc.camera.far).any() and not np.allclose(big.beauty - big.fog, big.surface)
    # the whole surface layer: near the supersampled one, far nearer than the plain frame's
    err, err_plain = relative_rmse(aa.surface, box(big.surface)), relative_rmse(plain.surface, box(big.surface))
    assert err < 0.1 * err_plain and err < 0.02
    # fog away from the silhouettes is the plain frame's fog (shaded at the output resolution,
    # taken by the samples of each pixel as they are)
    flat = np.abs(box(big.depth) - aa.depth) < 1e-3 * aa.depth
    assert np.array_equal(aa.fog[flat], plain.fog[flat])


def test_aa_with_a_reduced_fog_refines_the_reduced_fogs_frame():
    # fog_scale 0.5 with aa 2: the frame at fog_scale 0.5 alone, its listed pixels made from
    # their samples (surfaces lit at each, the fog upsampled to each from the half-resolution fog)
    sc = fv.load_scene(scene_path("stage_spot"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(48, 28)))
    R = Renderer(sc)
    aa = R.render(planes=24, fog_scale=0.5, aa=2)
    listed = _listed(R)
    reduced = Renderer(sc).render(planes=24, fog_scale=0.5)
    big = Renderer(sc.replace(camera=sc.camera.replace(resolution=(96, 56)))).render(planes=24)
    blocks = big.surface.reshape(28, 2, 48, 2, 3)
    assert 0 < listed.sum() < listed.size
    assert np.allclose(aa.surface[listed], blocks.mean(axis=(1, 3))[listed], rtol=1e-5, atol=1e-7)
    for layer in ("surface", "fog", "beauty", "fill", "shaded"):
        assert np.array_equal(getattr(aa, layer)[~listed], getattr(reduced, layer)[~listed]), layer
    assert np.array_equal(aa.depth, big.depth.reshape(28, 2, 48, 2).min(axis=(1, 3)))
    # a listed pixel's fog: the mean of its samples' fog, each upsampled from the half-resolution
    # fog with the sample's own depth as the guide
    lo = Renderer(split_scenes(sc, 0.5, 1)[1]).render(planes=24)
    want = _upsample(lo.fog, lo.depth, big.depth).reshape(28, 2, 48, 2, 3).mean(axis=(1, 3))
    assert np.allclose(aa.fog[listed], want[listed], rtol=1e-5, atol=1e-7)
    assert not np.allclose(aa.fog[listed], reduced.fog[listed], rtol=1e-3)


def test_aa_lists_a_shadow_edge_on_a_flat_floor():
    # one plane, one albedo: no silhouette, but the shadow of a box crosses it; the pixels the
    # shadow's edge crosses are listed (their light varies), the ones away from it are not
    import trimesh

    floor = trimesh.creation.box(extents=(20.0, 0.1, 20.0))
    floor.apply_translation((0.0, -0.05, 0.0))
    block = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    block.apply_translation((0.0, 0.5, 0.0))
    sc = fv.Scene(camera=fv.Camera(resolution=(48, 32), position=(0.0, 6.0, 0.0), look_at=(0.0, 0.0, 0.0),
                                   up=(0.0, 0.0, -1.0)),
                  lights=[fv.Uberlight(position=(5.0, 3.0, 1.0), aim=(-2.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                                       volumetric=False, width=2.0, height=2.0)],
                  meshes=[fv.Mesh(mesh=floor), fv.Mesh(mesh=block)])
    big = Renderer(sc.replace(camera=sc.camera.replace(resolution=(96, 64)))).render(planes=8)
    R = Renderer(sc)
    aa = R.render(planes=8, aa=2)
    listed = _listed(R)
    box = big.surface.reshape(32, 2, 48, 2, 3).mean(axis=(1, 3))
    plain = R.render(planes=8).surface
    # where the centre's light is off the pixel's mean: an edge inside the pixel
    off = np.abs(plain - box).max(axis=2) > 0.05 * box.max()
    assert off.any() and listed[off].all()
    assert np.allclose(aa.surface[listed], box[listed], rtol=1e-5, atol=1e-7)
    assert np.abs(aa.surface - box).max() < 0.01 * box.max()
    assert relative_rmse(aa.surface, box) < 0.05 * relative_rmse(plain, box)
    assert listed.sum() < 0.5 * listed.size


@pytest.mark.parametrize("fog_scale", [0.5, 0.25])
def test_reduced_fog_converges_to_the_closed_form(fog_scale):
    # a smooth fog (the omni light beside the view rays, no meshes): the upsampled fog tends to the
    # closed-form airlight as planes grow, to within what its resolution can hold
    # (pixels more than 8 px from the light's image: its peak is narrower than a fog pixel)
    sc = beside_the_rays(100.0)
    truth = airlight_image(sc)
    away = away_from_light(sc, 8.0)
    R = Renderer(sc)
    err = [relative_rmse(R.render(planes=n, fog_scale=fog_scale).fog[away], truth[away]) for n in (8, 32, 128)]
    assert err[2] < err[1] < err[0], err
    assert err[2] < {0.5: 0.005, 0.25: 0.015}[fog_scale], err


@pytest.mark.parametrize("precision", ["fp24", "fp16"])
@pytest.mark.parametrize("mode", [dict(fog_scale=0.5), dict(fog_scale=0.25), dict(aa=2), dict(aa=3, fog_scale=0.5),
                                  dict(shadow_samples=4), dict(shadow_samples=3, aa=2)])
def test_every_mode_is_finite_in_every_precision(precision, mode):
    sc = fv.load_scene(scene_path("lantern_omni"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(40, 24)))
    r = Renderer(sc).render(planes=16, precision=precision, **mode)
    for layer in (r.beauty, r.fog, r.surface, r.depth, r.fill, r.shaded):
        assert np.all(np.isfinite(layer))
    assert r.beauty.shape == (24, 40, 3) and r.fog.max() > 0


def test_bad_modes_name_the_field():
    sc = fv.load_scene(scene_path("stage_spot"))
    with pytest.raises(fv.FogvolError, match="fog_scale"):
        Renderer(sc).render(fog_scale=0.3)
    with pytest.raises(fv.FogvolError, match="aa"):
        Renderer(sc).render(aa=0)
    wide = sc.replace(camera=sc.camera.replace(resolution=(5000, 60)))  # 20000 samples across: past 16384
    with pytest.raises(fv.FogvolError, match=r"aa = 4: 5000x60 pixels x 4x4 samples"):
        Renderer(wide).render(aa=4, planes=1)


def _split_shadow_maps(frames: list, **modes) -> dict:
    """Render ``frames`` (aa 2 and ``modes``) with one Renderer, each against a fresh Renderer's
    frame; the shadow maps each of its split frames' two renders made."""
    R = Renderer(frames[0])
    for i, frame in enumerate(frames):
        R.set_scene(frame)
        got = R.render(planes=16, aa=2, **modes)
        want = Renderer(frame).render(planes=16, aa=2, **modes)
        for layer in ("beauty", "fog", "surface", "depth"):
            assert np.array_equal(getattr(got, layer), getattr(want, layer)), (i, layer)
    return {part: r.counters.shadow_maps for part, r in R._split.renderers.items()}


def test_a_moving_light_renders_one_shadow_map_for_all_renders():
    # the split frame's renders share the meshes' shadow maps: a moved light's map is rendered
    # once a frame, and the frame is the one a fresh Renderer makes
    sc = fv.load_scene(scene_path("sun_sweep"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(64, 36)))
    frames = [sc.frame(f) for f in (0, 40, 80)]
    # made by the render that runs first: the plain frame's (aa) or the fog's (fog_scale)
    assert _split_shadow_maps(frames) == {"lit": 3, "samples": 0}
    assert _split_shadow_maps(frames, fog_scale=0.5) == {"fog": 3, "surface": 0, "samples": 0}


def test_a_split_frames_time_leaves_out_only_its_own_compiling(monkeypatch):
    # every kernel load is said to take 100 s: the first frame (which loads) has them taken off
    # its time; the next one (the same scene, nothing loaded) takes off nothing
    import fogvol.render.renderer as renderer_module

    loads = []

    def slow_load(*args, **kwargs):
        loads.append(args)
        return 100.0

    monkeypatch.setattr(renderer_module, "load", slow_load)
    sc = fv.load_scene(scene_path("dusty_room"))
    R = Renderer(sc.replace(camera=sc.camera.replace(resolution=(32, 18))))
    first = R.render(planes=8, aa=2, fog_scale=0.5)
    n = len(loads)
    second = R.render(planes=8, aa=2, fog_scale=0.5)
    assert n > 0 and len(loads) == n
    assert first.seconds < -100.0 * n + 60.0
    assert 0.0 < second.seconds < 60.0


def test_moving_meshes_render_one_shadow_map_for_all_renders():
    # a mesh that moves every frame: all renders move to the frame before any renders, so the
    # shared maps are dropped once and made once, by the render that runs first
    sc = fv.load_scene(scene_path("stage_spot"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(48, 27)))

    def moved(f):
        meshes = list(sc.meshes)
        meshes[1] = meshes[1].replace(translate=(0.1 * f, 0.0, 0.0))
        return sc.replace(meshes=meshes)

    assert _split_shadow_maps([moved(f) for f in range(3)]) == {"lit": 3, "samples": 0}
    maps = _split_shadow_maps([moved(f) for f in range(3)], fog_scale=0.5)
    assert maps == {"fog": 3, "surface": 0, "samples": 0}


def test_a_renderer_of_split_frames_builds_no_mesh_of_its_own(monkeypatch):
    # its two internal Renderers trace the meshes; its own copy (a BVH) is built only when one
    # of its frames needs it
    built = []
    real_mesh = wp.Mesh

    def counted(*args, **kwargs):
        built.append(1)
        return real_mesh(*args, **kwargs)

    monkeypatch.setattr(wp, "Mesh", counted)
    sc = fv.load_scene(scene_path("stage_spot"))
    R = Renderer(sc.replace(camera=sc.camera.replace(resolution=(32, 18))))
    split = R.render(planes=8, aa=2)
    assert len(built) == 2 and np.isfinite(split.beauty).all()
    R.render(planes=8)
    assert len(built) == 3
