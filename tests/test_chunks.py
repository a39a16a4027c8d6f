"""Planes split over several threads per pixel (the GPU path for small light footprints) give the
image of one thread per pixel: chunks are composited alone and joined with the closed-form
transmittance to their front, so only the order of the additions differs."""

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol import Renderer, RenderOptions
from fogvol.launch import chunk_rows
from fogvol.render.device import View, image_plane, light_interval
from conftest import DEFAULT_SCENES, scene_path, small


def chunked(n=None, **kw):
    return RenderOptions(plane_chunks=n, **kw)


@pytest.mark.parametrize("name", DEFAULT_SCENES)
@pytest.mark.parametrize("jitter", [False, True])
def test_chunked_planes_match_one_thread_per_pixel(name, jitter):
    sc = small(fv.load_scene(scene_path(name)), 96, 54)
    one = Renderer(sc, threads=1).render(planes=48, jitter=jitter, stats=True)
    for chunks in (3, 7):
        got = Renderer(sc, threads=1, options=chunked(chunks)).render(planes=48, jitter=jitter, stats=True)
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
    assert all(s.n_chunks == 1 for s in R.light_setups() if s is not None)  # the CPU's cores: pixels
    forced = Renderer(sc, options=chunked(64))
    forced.render(planes=16)
    assert all(s.n_chunks == 16 for s in forced.light_setups() if s is not None)  # never more than planes


def test_chunk_rows_by_hand():
    """Rows of 10, 20 and 40 planes, 4 pixels wide, chunks of 8 planes at least: P = 10 gives them
    1, 2 and 4 chunks (28 threads); P = 8 or 9 would need 2, 3 and 5 (40 threads), over the
    target of 30. The rows' last chunks (which hold the remainder and the surface) come last. With
    12 planes at least, P = 12 (1, 2 and 4 chunks again)."""
    c = chunk_rows(np.array([10, 20, 40]), 4, target=30, options=RenderOptions(min_chunk_planes=12))
    assert c.per_row.tolist() == [1, 2, 4] and set(c.table[:, 3].tolist()) == {12}
    eight = RenderOptions(min_chunk_planes=8)
    c = chunk_rows(np.array([10, 20, 40]), 4, target=30, options=eight)
    assert c.per_row.tolist() == [1, 2, 4]
    assert c.table.tolist() == [[1, 0, 2, 10], [2, 0, 4, 10], [2, 1, 4, 10], [2, 2, 4, 10],
                                [0, 0, 1, 10], [1, 1, 2, 10], [2, 3, 4, 10]]
    assert chunk_rows(np.array([10, 20, 40]), 4, target=12, options=eight) is None  # one thread per pixel fills it
    assert chunk_rows(np.array([8, 8]), 4, target=1000, options=eight) is None  # chunks below the least planes
    c = chunk_rows(np.array([0, 5, 12]), 4, forced=3)
    assert c.per_row.tolist() == [3, 3, 3] and c.table[:, 3].tolist() == [1, 1, 2, 2, 4, 4, 1, 2, 4]


def test_chunk_rows_takes_the_least_planes_that_fit():
    """The chunk size is the least P >= min_chunk_planes whose launch fits the target, checked
    against every P in turn (the rule the bisection must keep) over random rows."""
    rng = np.random.default_rng(5)
    opts = RenderOptions(min_chunk_planes=4, max_chunks=16)
    for _ in range(200):
        est = rng.integers(0, 300, rng.integers(1, 40))
        width, target = int(rng.integers(1, 50)), int(rng.integers(10, 20000))
        want = None
        for P in range(4, int(est.max())):
            k = np.clip(-(-est // P), 1, 16)
            if width * int(k.sum()) <= target:
                want = (k, P)
                break
        got = chunk_rows(est, width, target=target, options=opts)
        if want is None or want[0].max() <= 1:
            assert got is None
        else:
            assert got.per_row.tolist() == want[0].tolist() and set(got.table[:, 3].tolist()) == {want[1]}
        if width * len(est) > target:  # a scissor past the target is never split (chunked_up_to)
            assert got is None


def test_row_bounds_hold_every_pixels_planes():
    """The chunks' per-row plane bound (launch.planes_in over the rows' clipped ray spans) is at
    least the planes the kernel shades at every pixel of the row (its own counters), and close to
    it: the balance of the chunks rests on it."""
    for name in DEFAULT_SCENES:
        sc = small(fv.load_scene(scene_path(name)), 128, 72)
        for light in sc.lights:
            one = sc.replace(lights=[light])
            R = Renderer(one, threads=1)
            r = R.render(planes=48, stats=True)
            placed = R.place(planes=48, rows=True)[0]
            est = placed.rows
            if placed.planes is None or not light.volumetric:
                continue
            x0, y0, x1, y1 = placed.footprint.rect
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
    R = Renderer(sc, threads=1, options=RenderOptions(chunk_threads=6 * 160 * 90 // 10))
    got = R.render(planes=48, stats=True)
    setup = next(s for s in R.light_setups() if s is not None)
    assert len(np.unique(setup.chunks.per_row)) >= 3  # rows of different chunk counts
    assert np.abs(got.fog - one.fog).max() <= 2e-6 * one.fog.max()
    assert np.array_equal(got.surface, one.surface)
    assert np.array_equal(got.fill, one.fill) and np.array_equal(got.shaded, one.shaded)


@pytest.mark.parametrize("replay", [False, True])
def test_two_equal_chunked_lights_both_count(replay):
    """The frame's last light has its chunks summed by the composite launch, every other one by a
    launch of its own. Two equal lights share one setup (and its partial sums buffer), so the
    first one's sums must still be added before the second overwrites them: the fog is the one
    of one thread per pixel, twice one light's."""
    sc = small(fv.load_scene(scene_path("stage_spot")), 64, 36)
    light = sc.lights[0]
    two = sc.replace(lights=[light, light])
    R = Renderer(two, threads=1, options=chunked(3, replay=replay))
    got = R.render(planes=32)
    want = Renderer(two, threads=1).render(planes=32)
    one = Renderer(sc, threads=1).render(planes=32)
    assert np.abs(got.fog - want.fog).max() <= 2e-6 * want.fog.max()
    assert np.abs(got.fog - 2.0 * one.fog).max() <= 1e-5 * want.fog.max()
    assert one.fog.max() > 0.0


@wp.kernel
def _extent_per_pixel(view: View, depth: wp.array2d(dtype=float), x0: int, y0: int, slot: int,
                      clips: wp.array(dtype=wp.vec4), at: int, rows: int, out: wp.array(dtype=float)):
    # the depth range one atomic per pixel: the plain form the per-span kernels must equal
    j, i = wp.tid()
    px = i + x0
    py = j + y0
    s = depth[py, px]
    wp.atomic_max(out, slot, s)
    sxy = image_plane(view, px, py)
    iv = light_interval(wp.vec3(sxy[0], sxy[1], -1.0), view.near, view.far, clips[0], clips[1], clips[2], clips[3],
                        clips[4], clips[5])
    hi = wp.min(iv[1], s)
    if iv[0] <= hi:
        wp.atomic_min(out, at + j, iv[0])
        wp.atomic_max(out, at + rows + j, hi)


def test_depth_range_kernels_equal_the_per_pixel_reduction():
    """The placement's depth range (the scissor's farthest surface and each row's clipped ray
    span), reduced over runs of SPAN pixels in a thread, equals the per-pixel atomics exactly,
    for scissors narrower than, equal to and wider than a run and not a multiple of it; and the
    farthest surface equals NumPy's maximum of the depth buffer over the scissor."""
    from fogvol import planes as PL
    from fogvol.render.kernels import SPAN, rect_extent, rect_max

    sc = small(fv.load_scene(scene_path("stage_spot")), 160, 90)
    R = Renderer(sc, threads=1)
    view, depth = R.view(), R.primary()[0]
    clips = wp.array(PL.footprint(sc.lights[0], sc.camera).halfspaces.astype(np.float32), dtype=wp.vec4)
    host = depth.numpy()
    met = []
    for x0, y0, x1, y1 in [(0, 0, 160, 90), (3, 5, 3 + SPAN, 40), (10, 7, 17, 9), (1, 2, 1 + 3 * SPAN + 5, 88)]:
        rows = y1 - y0
        init = np.concatenate([[0.0], np.full(rows, np.inf), np.full(rows, -np.inf)]).astype(np.float32)
        want, got, got_max = (wp.array(init, dtype=float) for _ in range(3))
        wp.launch(_extent_per_pixel, dim=(rows, x1 - x0), inputs=[view, depth, x0, y0, 0, clips, 1, rows, want])
        spans = (rows, -(-(x1 - x0) // SPAN))
        wp.launch(rect_extent, dim=spans, inputs=[view, depth, x0, y0, x1, 0, clips, 1, rows, got])
        wp.launch(rect_max, dim=spans, inputs=[depth, x0, y0, x1, 0, got_max])
        assert np.array_equal(got.numpy(), want.numpy())
        assert got_max.numpy()[0] == max(0.0, host[y0:y1, x0:x1].max()) == got.numpy()[0]
        met.append(np.isfinite(got.numpy()[1:]).sum())
    assert met[0] > 100 and met[3] > 100  # most rows' rays meet the light: the spans are compared


def test_bands_follow_the_launchs_work():
    """A CPU launch is split into no more row bands than its work over min_band_ns (a band's own
    launch costs 0.15-0.2 ms of Python), into threads x 8 without a work estimate, and whole below
    two bands' worth; the frame is the same however its launches are banded."""
    import warp as wp

    from fogvol.launch import Bands

    def bands_of(work, rows=100, min_band_ns=1000.0):
        calls = []
        b = Bands(wp.get_device("cpu"), 2, min_band_ns)
        b.run("k", rows, lambda a, e, band: calls.append((a, e, band)), work=work)
        b.close()
        assert sorted((a, e) for a, e, _ in calls)[0][0] == 0 and sum(e - a for a, e, _ in calls) == rows
        return len(calls)

    assert bands_of(None) == 16
    assert bands_of(1e9) == 16
    assert bands_of(5500.0) == 5
    assert bands_of(1999.0) == 1
    assert bands_of(5500.0, rows=3) == 1  # fewer rows than two per thread
    sc = small(fv.load_scene(scene_path("dusty_room")), 96, 54)
    whole = Renderer(sc, threads=2).render(planes=32, stats=True)
    banded = Renderer(sc, threads=2, options=RenderOptions(min_band_ns=0.0)).render(planes=32, stats=True)
    assert np.array_equal(whole.beauty, banded.beauty) and np.array_equal(whole.fill, banded.fill)
