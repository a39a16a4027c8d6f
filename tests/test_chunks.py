"""Planes split over several threads per pixel (the GPU path for small light footprints) give the
image of one thread per pixel: chunks are composited alone and joined with the closed-form
transmittance to their front, so only the order of the additions differs."""

import numpy as np
import pytest
import warp as wp

import fogvol as fv
import fogvol.render as render
from fogvol.render import Renderer, chunk_rows
from conftest import DEFAULT_SCENES, scene_path, small


@pytest.mark.parametrize("name", DEFAULT_SCENES)
@pytest.mark.parametrize("jitter", [False, True])
def test_chunked_planes_match_one_thread_per_pixel(name, jitter):
    sc = small(fv.load_scene(scene_path(name)), 96, 54)
    one = Renderer(sc, threads=1).render(planes=48, jitter=jitter, stats=True)
    for chunks in (3, 7):
        got = Renderer(sc, threads=1, plane_chunks=chunks).render(planes=48, jitter=jitter, stats=True)
        assert np.abs(got.fog - one.fog).max() <= 2e-6 * one.fog.max()
        assert np.array_equal(got.surface, one.surface)
        assert np.array_equal(got.fill, one.fill) and np.array_equal(got.shaded, one.shaded)
        for a, b in zip(got.lights, one.lights):
            assert np.array_equal(a.per_plane_shaded, b.per_plane_shaded)
            assert np.array_equal(a.per_plane_rasterized, b.per_plane_rasterized)
        assert got.fragments_shaded == one.fragments_shaded


def test_chunks_follow_the_footprint_on_a_gpu_only():
    sc = small(fv.load_scene(scene_path("stage_spot")))
    R = Renderer(sc)
    R.render(planes=32)
    assert all(s[7] == 1 for s in R._setup_cache.values() if s is not None)  # the CPU's cores: pixels
    forced = Renderer(sc, plane_chunks=64)
    forced.render(planes=16)
    assert all(s[7] == 16 for s in forced._setup_cache.values() if s is not None)  # never more than planes


def test_chunk_rows_by_hand(monkeypatch):
    """Rows of 10, 20 and 40 planes, 4 pixels wide, chunks of 8 planes at least: P = 10 gives them
    1, 2 and 4 chunks (28 threads); P = 8 or 9 would need 2, 3 and 5 (40 threads), over the
    target of 30. The rows' last chunks (which hold the remainder and the surface) come last. With
    12 planes at least, P = 12 (1, 2 and 4 chunks again)."""
    monkeypatch.setattr(render, "MIN_CHUNK_PLANES", 12)
    table, n = chunk_rows(np.array([10, 20, 40]), 4, target=30)
    assert n.tolist() == [1, 2, 4] and set(table[:, 3].tolist()) == {12}
    monkeypatch.setattr(render, "MIN_CHUNK_PLANES", 8)
    table, n = chunk_rows(np.array([10, 20, 40]), 4, target=30)
    assert n.tolist() == [1, 2, 4]
    assert table.tolist() == [[1, 0, 2, 10], [2, 0, 4, 10], [2, 1, 4, 10], [2, 2, 4, 10],
                              [0, 0, 1, 10], [1, 1, 2, 10], [2, 3, 4, 10]]
    assert chunk_rows(np.array([10, 20, 40]), 4, target=12) is None  # one thread per pixel fills it
    assert chunk_rows(np.array([8, 8]), 4, target=1000) is None  # chunks below MIN_CHUNK_PLANES
    table, n = chunk_rows(np.array([0, 5, 12]), 4, forced=3)
    assert n.tolist() == [3, 3, 3] and table[:, 3].tolist() == [1, 1, 2, 2, 4, 4, 1, 2, 4]


def test_row_bounds_hold_every_pixels_planes():
    """The chunks' per-row plane bound (render.planes_in over the rows' clipped ray spans) is at
    least the planes the kernel shades at every pixel of the row (its own counters), and close to
    it: the balance of the chunks rests on it."""
    for name in DEFAULT_SCENES:
        sc = small(fv.load_scene(scene_path(name)), 128, 72)
        for light in sc.lights:
            one = sc.replace(lights=[light])
            R = Renderer(one, threads=1)
            r = R.render(planes=48, stats=True)
            fp, ps, est = R._place_all([light], R._gbuffer[1][0], 48, sc.render.placement, rows=True)[0]
            if ps is None or not light.volumetric:
                continue
            x0, y0, x1, y1 = fp.rect
            most = r.shaded[y0:y1, x0:x1].max(axis=1)
            assert np.all(est >= most), name
            assert est.sum() <= 1.25 * most.sum() + len(est), name


def test_balanced_chunks_match_one_thread_per_pixel():
    """A small light's planes split as a GPU splits them (chunk_threads set on the CPU): rows with
    more planes get more chunks, and the image is the one-thread-per-pixel one."""
    import trimesh

    # a spot from the camera onto a floor: the floor's far rows have three times the near rows' planes
    cam = fv.Camera(position=(0, 3, 8), look_at=(0, 1, 0), fov=55, resolution=(160, 90), near=0.1, far=60)
    spot = fv.Uberlight(position=(0, 3, 8.01), aim=(0, 1, 0), width=0.23, height=0.13, wedge=0.02, hedge=0.02,
                        intensity=10, roundness=0.5, cuton=0.2)
    sc = fv.Scene(camera=cam, medium=fv.Medium(sigma_s=0.08, sigma_a=0.01, g=0.3), lights=[spot],
                  meshes=[fv.Mesh(mesh=trimesh.creation.box(extents=(60, 0.1, 60)), translate=(0, -0.05, 0))])
    one = Renderer(sc, threads=1).render(planes=48, stats=True)
    R = Renderer(sc, threads=1, chunk_threads=6 * 160 * 90 // 10)
    got = R.render(planes=48, stats=True)
    setup = next(s for s in R._setup_cache.values() if s is not None)
    assert len(np.unique(setup[10].numpy())) >= 3  # rows of different chunk counts
    assert np.abs(got.fog - one.fog).max() <= 2e-6 * one.fog.max()
    assert np.array_equal(got.surface, one.surface)
    assert np.array_equal(got.fill, one.fill) and np.array_equal(got.shaded, one.shaded)


def test_chunked_planes_replayed_over_frames():
    """The GPU's path: chunked planes with kept buffers and replayed launches (forced on a one-thread
    CPU Renderer). The partial sums are cleared every frame, so a frame whose light has moved
    holds nothing of the last one's."""
    sc = small(fv.load_scene(scene_path("stage_spot")), 96, 54)
    R = Renderer(sc, threads=1, plane_chunks=5)
    R.replay = True
    ref = Renderer(sc, threads=1)
    light = sc.lights[0]
    for scene in (sc, sc.replace(lights=[light.replace(intensity=0.25 * light.intensity)]), sc):
        R.set_scene(scene)
        ref.set_scene(scene)
        got, want = R.render(planes=48), ref.render(planes=48)
        assert np.abs(got.fog - want.fog).max() <= 2e-6 * want.fog.max()
        assert np.array_equal(got.surface, want.surface)


def test_repeated_frame_sees_a_light_changed_in_place():
    """A repeated frame skips its host work (no light is set up again), but not a light changed in
    place: a scalar field set anew, its placement matrix edited element by element, or its shadow
    settings. Each change shows in the very next frame, as a fresh Renderer renders it."""
    sc = small(fv.load_scene(scene_path("stage_spot")), 64, 36)
    R = Renderer(sc, threads=1, plane_chunks=3)
    R.replay = True
    setups = []
    real = R._setups
    R._setups = lambda *a, **k: (setups.append(1), real(*a, **k))[1]
    light = sc.lights[0]

    def check():
        got = R.render(planes=32)
        want = Renderer(sc, threads=1, plane_chunks=3).render(planes=32)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fill, want.fill)
        return got.beauty

    def repeats():  # a changed light's first frame sets it up between launches, its second is kept
        check()
        n = len(setups)
        frames = [check() for _ in range(3)]
        assert len(setups) == n and all(np.array_equal(f, frames[0]) for f in frames)
        return frames[0]

    check()
    before = repeats()
    light.intensity = 0.5 * light.intensity
    after = check()
    assert after.max() < 0.9 * before.max()
    before = repeats()
    light.to_world[:3, 3] += light.to_world[:3, 2] * 0.3  # along the light's axis
    assert not np.array_equal(check(), before)
    before = repeats()
    light.shadow.enabled = not light.shadow.enabled
    assert not np.array_equal(check(), before)
    repeats()


def cpu_captures() -> bool:
    """Whether this Warp replays a graph captured on a CPU (1.20 and later)."""
    try:
        wp.capture_begin("cpu")
        wp.capture_end("cpu")
    except Exception:  # noqa: BLE001 (an older Warp: captures are CUDA's only)
        return False
    return True


@pytest.mark.parametrize("chunks", [None, 4])
def test_repeated_frames_run_as_one_graph(chunks):
    """A frame that repeats the last one runs its launches as one captured graph (on a GPU; here
    forced on a one-thread CPU Renderer). The graph is captured at the first repeat and reused,
    it reruns every launch (layers scribbled over between frames are cleared and drawn again),
    its frames equal a fresh Renderer's, and a light changed in place drops it."""
    if not cpu_captures():
        pytest.skip("this Warp captures graphs on CUDA devices only")
    sc = small(fv.load_scene(scene_path("stage_spot")), 64, 36)
    R = Renderer(sc, threads=1, plane_chunks=chunks)
    R.replay = R.graphs = True
    light = sc.lights[0]

    def frame():
        got = R.render(planes=32)
        want = Renderer(sc, threads=1, plane_chunks=chunks).render(planes=32)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fill, want.fill)
        return got

    def graph_now():
        return R._frame_memo and R._frame_memo[5]

    frame()  # sets the light up: not a whole frame's ops
    frame()  # the frame's ops, run as they are recorded: not captured
    assert R._frame_memo is not None and graph_now() is None
    frame()
    graph = graph_now()
    assert graph is not None
    b = R._buffers
    b["layers"].fill_(wp.vec3(7.0, 7.0, 7.0))
    b["counters"].fill_(3.0)
    b["beauty"].zero_()
    again = frame()
    assert graph_now() is graph and again.beauty.max() > 0.0
    light.intensity = 0.5 * light.intensity
    frame()
    frame()
    assert not graph_now()
    frame()
    assert graph_now() and graph_now() is not graph


def test_a_device_that_cannot_capture_launches_one_by_one(monkeypatch):
    """Where a capture cannot begin, the repeated frame runs its launches one by one, renders the
    same image, and later frames do not try again."""
    sc = small(fv.load_scene(scene_path("stage_spot")), 48, 27)
    R = Renderer(sc, threads=1)
    R.replay = R.graphs = True
    tries = []

    def refuse(*a, **k):
        tries.append(1)
        raise RuntimeError("no capture here")

    monkeypatch.setattr(wp, "capture_begin", refuse)
    want = Renderer(sc, threads=1).render(planes=24).beauty
    for _ in range(4):
        assert np.array_equal(R.render(planes=24).beauty, want)
    assert len(tries) == 1 and not R.graphs


@pytest.mark.parametrize("replay", [False, True])
def test_two_equal_chunked_lights_both_count(replay):
    """The frame's last light has its chunks summed by the composite launch, every other one by a
    launch of its own. Two equal lights share one setup (and its partial sums buffer), so the
    first one's sums must still be added before the second overwrites them: the fog is the one
    of one thread per pixel, twice one light's."""
    sc = small(fv.load_scene(scene_path("stage_spot")), 64, 36)
    light = sc.lights[0]
    two = sc.replace(lights=[light, light])
    R = Renderer(two, threads=1, plane_chunks=3)
    R.replay = replay
    got = R.render(planes=32)
    want = Renderer(two, threads=1).render(planes=32)
    one = Renderer(sc, threads=1).render(planes=32)
    assert np.abs(got.fog - want.fog).max() <= 2e-6 * want.fog.max()
    assert np.abs(got.fog - 2.0 * one.fog).max() <= 1e-5 * want.fog.max()
    assert one.fog.max() > 0.0


@pytest.mark.parametrize("replay", [False, True])
def test_kept_primary_rays_follow_the_camera_and_meshes(replay):
    """A frame that changes neither the camera nor the meshes keeps the last frame's depth, normal
    and albedo (no primary rays), and only then: a moved camera or a mesh taken away shows in the
    very next frame as a fresh Renderer renders it, and a caller's edit of a returned depth layer
    does not reach the kept one."""
    sc = small(fv.load_scene(scene_path("lantern_omni")), 64, 36)
    R = Renderer(sc, threads=1)
    R.replay = replay
    traced = []
    real = R.primary
    R.primary = lambda *a: (traced.append(1), real(*a))[1]
    real_replay = R._replay
    R._replay = lambda name, *a, **k: (traced.append(1) if name == "primary" else None, real_replay(name, *a, **k))[1]

    def check(scene):
        R.set_scene(scene)
        got = R.render(planes=32)
        want = Renderer(scene, threads=1).render(planes=32)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.depth, want.depth)
        return got

    def rays():  # frames that traced primary rays so far (either path)
        return len(traced)

    first = check(sc)
    n = rays()
    assert n == 1
    first.depth[:] = 0.0  # the caller's copy
    light = sc.lights[0]
    moved = sc.replace(lights=[light.replace(intensity=0.5 * light.intensity)])
    check(moved)
    assert rays() == n  # a light's change keeps them
    cam = sc.camera
    turned = moved.replace(camera=cam.replace(look_at=tuple(np.asarray(cam.look_at) + [0.4, 0.0, 0.0])))
    check(turned)
    assert rays() == n + 1
    check(turned.replace(meshes=turned.meshes[1:]))
    assert rays() == n + 2
    every = Renderer(sc, threads=1, reuse_shadow_maps=False)
    every.replay = replay
    r1, r2 = every.render(planes=16), every.render(planes=16)
    assert np.array_equal(r1.beauty, r2.beauty)


def test_index_split_by_multiplication_is_exact():
    """The plane kernel splits its launch index by multiplying with precomputed magic numbers
    (render.divisor, render.udiv): against Python's integer division, for divisors of every size
    and the dividends where a rounding error would show first (next to multiples, and 2^31 - 1)."""
    import warp as wp

    from fogvol.render import divisor, udiv

    @wp.kernel
    def split(n: wp.array(dtype=int), m: wp.int64, s: int, out: wp.array(dtype=int)):
        i = wp.tid()
        out[i] = udiv(n[i], m, s)

    rng = np.random.default_rng(7)
    ds = list(range(1, 70)) + [127, 128, 129, 184, 640, 1080, 1920, 4097, 65535, 65536, 1_000_003, 2**30 + 1,
                                2**31 - 1]
    for d in ds:
        q = np.unique(np.concatenate([np.arange(0, 40), rng.integers(0, (2**31 - 1) // d, 200)]))
        n = np.concatenate([q * d - 1, q * d, q * d + d - 1, [2**31 - 1, 2**31 - 2]])
        n = n[(n >= 0) & (n < 2**31)].astype(np.int64)
        m, s = divisor(d)
        assert m < 2**33
        out = wp.empty(len(n), dtype=int)
        wp.launch(split, dim=len(n), inputs=[wp.array(n.astype(np.int32), dtype=int), wp.int64(m), s, out])
        assert np.array_equal(out.numpy(), n // d), d
    with pytest.raises(ValueError):
        divisor(0)
