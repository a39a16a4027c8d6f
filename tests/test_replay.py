"""The GPU's path, forced on a one-thread CPU Renderer: launches recorded once and replayed, kept
frame buffers and g-buffer, and repeated frames run as one captured graph. Every frame equals a
fresh Renderer's."""

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol import Renderer, RenderOptions
from conftest import scene_path, small


def test_chunked_planes_replayed_over_frames():
    """The GPU's path: chunked planes with kept buffers and replayed launches (forced on a one-thread
    CPU Renderer). The partial sums are cleared every frame, so a frame whose light has moved
    holds nothing of the last one's."""
    sc = small(fv.load_scene(scene_path("stage_spot")), 96, 54)
    R = Renderer(sc, threads=1, options=RenderOptions(plane_chunks=5, replay=True))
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
    R = Renderer(sc, threads=1, options=RenderOptions(plane_chunks=3, replay=True))
    light = sc.lights[0]

    def check():
        got = R.render(planes=32)
        want = Renderer(sc, threads=1, options=RenderOptions(plane_chunks=3)).render(planes=32)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fill, want.fill)
        return got.beauty

    def repeats():  # a changed light's first frame sets it up between launches, its second is kept
        check()
        n = R.counters.lights_set_up
        frames = [check() for _ in range(3)]
        assert R.counters.lights_set_up == n and all(np.array_equal(f, frames[0]) for f in frames)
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
    R = Renderer(sc, threads=1, options=RenderOptions(plane_chunks=chunks, replay=True, graphs=True))
    light = sc.lights[0]

    def frame():
        got = R.render(planes=32)
        want = Renderer(sc, threads=1, options=RenderOptions(plane_chunks=chunks)).render(planes=32)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fill, want.fill)
        return got

    def graph_now():
        return R.captured_graph

    frame()  # sets the light up: not a whole frame's ops
    frame()  # the frame's ops, run as they are recorded: not captured
    assert graph_now() is None
    frame()
    graph = graph_now()
    assert graph is not None and R.counters.graphs_captured == 1
    kept = R.render(planes=32, to_host=False)  # the Renderer's own buffers, scribbled over
    for layer in (kept.fog, kept.surface):
        layer.fill_(wp.vec3(7.0, 7.0, 7.0))
    kept.fill.fill_(3.0)
    kept.shaded.fill_(3.0)
    kept.beauty.zero_()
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
    R = Renderer(sc, threads=1, options=RenderOptions(replay=True, graphs=True))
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
def test_kept_primary_rays_follow_the_camera_and_meshes(replay):
    """A frame that changes neither the camera nor the meshes keeps the last frame's depth, normal
    and albedo (no primary rays), and only then: a moved camera or a mesh taken away shows in the
    very next frame as a fresh Renderer renders it, and a caller's edit of a returned depth layer
    does not reach the kept one."""
    sc = small(fv.load_scene(scene_path("lantern_omni")), 64, 36)
    R = Renderer(sc, threads=1, options=RenderOptions(replay=replay))

    def check(scene):
        R.set_scene(scene)
        got = R.render(planes=32)
        want = Renderer(scene, threads=1).render(planes=32)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.depth, want.depth)
        return got

    def rays():  # frames that traced primary rays so far (either path)
        return R.counters.primary_rays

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
    every = Renderer(sc, threads=1, reuse_shadow_maps=False, options=RenderOptions(replay=replay))
    r1, r2 = every.render(planes=16), every.render(planes=16)
    assert np.array_equal(r1.beauty, r2.beauty)


def test_aa_frames_replayed_equal_the_direct_paths():
    """aa on the GPU's path: the pixels to refine listed in one launch and the lights launched over
    every pixel's samples (those past the list returning at once). A moving light's frames and a
    repeated frame (captured) equal the CPU's direct path, whose list is joined on the host."""
    sc = small(fv.load_scene(scene_path("sun_sweep")), 64, 36)
    R = Renderer(sc.frame(0), threads=1, options=RenderOptions(replay=True))
    for f in (0, 30, 30, 30):
        frame = sc.frame(f)
        R.set_scene(frame)
        got = R.render(planes=16, aa=2)
        want = Renderer(frame, threads=2).render(planes=16, aa=2)
        for layer in ("beauty", "fog", "surface", "depth"):
            assert np.array_equal(getattr(got, layer), getattr(want, layer)), (f, layer)
        assert np.isfinite(got.beauty).all()


@pytest.mark.parametrize("mode", [dict(aa=2), dict(fog_scale=0.5), dict(fog_scale=0.5, aa=2)])
def test_split_frame_sees_a_scene_changed_in_place(mode):
    """A split frame (aa, fog_scale) keeps its parts' scenes while the scene stays, but not past a
    change in place: a light's intensity, the camera's field of view, the medium's density, a
    mesh's albedo. Each shows in the very next frame, as a fresh Renderer renders it."""
    sc = small(fv.load_scene(scene_path("dusty_room")), 48, 27)
    R = Renderer(sc, threads=1)

    def check():
        got = R.render(planes=24, **mode)
        want = Renderer(sc, threads=1).render(planes=24, **mode)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.depth, want.depth)
        return got.beauty

    first = check()
    assert np.array_equal(check(), first)  # repeated: the kept parts give the same frame
    changes = [lambda: setattr(sc.lights[0], "intensity", 0.5 * sc.lights[0].intensity),
               lambda: setattr(sc.camera, "fov", 0.8 * sc.camera.fov),
               lambda: setattr(sc.medium, "sigma_s", 2.0 * sc.medium.sigma_s),
               lambda: setattr(sc.meshes[0], "albedo", (0.1, 0.9, 0.1))]
    for change in changes:
        before = check()
        change()
        assert not np.array_equal(check(), before)


@pytest.mark.parametrize("replay", [False, True])
def test_a_light_moving_for_hundreds_of_frames_beside_one_that_stays(replay):
    """A moving light adds a set-up a frame while the other light keeps its own; past the kept
    set-ups' limit (256) the store is emptied, and the light that stays is set up again rather
    than looked up after the store was cleared. The last frame equals a fresh Renderer's."""
    import dataclasses

    sc = small(fv.load_scene(scene_path("dusty_room")), 8, 6)
    sun = sc.lights[0]
    sun = sun.replace(shadow=dataclasses.replace(sun.shadow, resolution=8))
    R = Renderer(sc, threads=1, options=RenderOptions(replay=replay, graphs=False))
    for i in range(300):
        moved = sc.replace(lights=[sun.replace(position=tuple(np.add(sun.position, (1e-4 * i, 0.0, 0.0))))]
                           + list(sc.lights[1:]))
        R.set_scene(moved)
        got = R.render(planes=8)
    want = Renderer(moved, threads=1).render(planes=8)
    assert np.array_equal(got.beauty, want.beauty)


def test_a_moving_light_keeps_a_bounded_number_of_shadow_maps():
    """Each frame of a moving light makes a shadow map and a set-up; the Renderer keeps only the
    most recent ones, so a long sequence's memory stays bounded (a 4096^2 map is 128 MB), while a
    repeated frame still finds its own."""
    import dataclasses
    import gc

    from fogvol.shadow import ShadowMapData

    def alive():
        gc.collect()
        return sum(isinstance(o, ShadowMapData) for o in gc.get_objects())

    sc = small(fv.load_scene(scene_path("dusty_room")), 8, 6)
    sun = sc.lights[0]
    sun = sun.replace(shadow=dataclasses.replace(sun.shadow, resolution=8))
    R = Renderer(sc, threads=1)
    before = alive()
    for i in range(100):
        R.set_scene(sc.replace(lights=[sun.replace(position=tuple(np.add(sun.position, (1e-4 * i, 0.0, 0.0))))]
                               + list(sc.lights[1:])))
        R.render(planes=8)
    assert alive() - before <= 16
    # the params kept for a moved light's shape hold no map of their own (light_params)
    assert all(p.shadow.shape == (1, 1) for p in R._params._kept.values())
    made = R.counters.shadow_maps, R.counters.lights_set_up
    R.render(planes=8)  # the last frame again: nothing made anew
    assert (R.counters.shadow_maps, R.counters.lights_set_up) == made


@pytest.mark.parametrize("chunks", [None, 3])
def test_kept_lights_launched_while_a_moved_one_is_set_up(chunks):
    """On the replay path a frame whose light moved launches the lights it kept before setting
    the moved one up, where that leaves the order in which the lights add to the fog: any order
    for two lights, only the lights before the moved one for more. Each frame equals a fresh
    replaying Renderer's (which sets every light up in scene order), bit for bit."""
    import dataclasses

    sc = small(fv.load_scene(scene_path("dusty_room")), 48, 27)
    sun, lamp = sc.lights
    sun = sun.replace(shadow=dataclasses.replace(sun.shadow, resolution=16))
    lamp2 = lamp.replace(position=tuple(np.add(lamp.position, (0.4, -0.2, 0.3))), intensity=0.5 * lamp.intensity)
    opts = RenderOptions(replay=True, graphs=False, plane_chunks=chunks)
    for order in ("sun lamp", "lamp sun", "lamp sun lamp2", "sun lamp lamp2", "lamp lamp2 sun"):
        R = Renderer(sc, threads=1, options=opts)
        for step in range(3):
            moved = sun.replace(position=tuple(np.add(sun.position, (0.002 * step, 0.0, 0.0))))
            named = dict(sun=moved, lamp=lamp, lamp2=lamp2)
            scene = sc.replace(lights=[named[n] for n in order.split()])
            R.set_scene(scene)
            got = R.render(planes=16)
            want = Renderer(scene, threads=1, options=opts).render(planes=16)
            assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fog, want.fog), (order, step)
        # the lamp before the sun, or beside it alone, was launched early in each frame after the first
        assert R.counters.kept_lights_early == (2 if order in ("sun lamp", "lamp sun", "lamp sun lamp2") else
                                                4 if order == "lamp lamp2 sun" else 0), order


@pytest.mark.parametrize("name", ["dusty_room", "stage_spot", "lantern_omni", "sun_sweep"])
def test_a_moved_lights_kept_launch_and_params_equal_ones_made_anew(name):
    """A light that only moved takes its LightParams from those kept for its shape, with the new
    shadow map set (light_params), and its recorded launch is updated in place rather than
    recorded anew (Replay.record). Its params equal to_params of its constants byte for byte,
    and each frame, a move back to the first place included, equals a fresh Renderer's."""
    import dataclasses

    from fogvol.uberlight import light_constants, to_params

    sc = small(fv.load_scene(scene_path(name)), 24, 14)
    first = sc.lights[0]
    first = first.replace(shadow=dataclasses.replace(first.shadow, resolution=16))
    opts = RenderOptions(replay=True, graphs=False)
    R = Renderer(sc, threads=1, options=opts)
    for step in (0, 1, 2, 0):
        moved = first.replace(position=tuple(np.add(first.position, (0.01 * step, 0.005 * step, 0.0))))
        scene = sc.replace(lights=[moved] + list(sc.lights[1:]))
        R.set_scene(scene)
        got = R.render(planes=12)
        want = Renderer(scene, threads=1, options=opts).render(planes=12)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fog, want.fog), step
        setup = R.light_setups()[0]
        if setup is None:
            continue
        sm = R._shadow_map(moved) if R.has_mesh and moved.shadow.enabled else None
        anew = to_params(moved, light_constants(moved, setup.features, sm), R.device, R._uploads)
        assert bytes(setup.params._ctype) == bytes(anew._ctype), step
        assert setup.params.shadow is not None and setup.params.nblockers == anew.nblockers
        assert bytes(setup.frame._ctype) == bytes(_frame_field_by_field(moved, scene, setup, sm)._ctype), step
        assert (setup.frame.count, setup.frame.start) == (setup.planes.count, setup.planes.start)


def _frame_field_by_field(light, scene, setup, sm):
    """The LightFrame of a light's set-up, each field set on its own from its definition."""
    from fogvol.render.device import LightFrame
    from fogvol.render.values import medium_constants, set_medium

    rs, med = scene.render, scene.medium
    fr = LightFrame()
    m = np.linalg.inv(light.to_world) @ scene.camera.to_world  # camera space -> light space
    fr.origin = wp.vec3(*m[:3, 3])
    fr.dir_f, fr.dir_x, fr.dir_y = wp.vec3(*-m[:3, 2]), wp.vec3(*m[:3, 0]), wp.vec3(*m[:3, 1])
    fr.to_light = wp.mat33(*np.linalg.inv(light.to_world)[:3, :3].ravel())
    for i, h in enumerate(setup.footprint.halfspaces):
        setattr(fr, f"clip{i}", wp.vec4(*h))
    ps = setup.planes
    fr.start, fr.spacing, fr.count = ps.start, ps.spacing, ps.count
    fr.inv_spacing = float(np.float32(1.0) / np.float32(ps.spacing))
    fr.jitter, fr.fog, fr.sigma_t = int(rs.jitter), int(light.volumetric), med.sigma_t
    set_medium(fr, medium_constants(med, light, rs.precision, rs.rounding))
    fr.footprint = wp.vec2(*(np.asarray(sm.footprint) * light.shadow.slopebias)) if sm is not None else wp.vec2(0.0)
    omni = light.type == "omni"
    fr.reach = light.depth_range[1] * (1.0 + RenderOptions().reach_margin) if omni else 0.0
    fr.fall_h = light.falloffdist
    return fr


def test_a_kept_chunked_light_launched_before_a_hidden_moved_one_is_placed():
    """A GPU frame launches the lights it kept while the placement's depth read-back is on its
    way, before it knows which new lights are seen: a moved light whose volume is in view but
    behind a wall proves unseen, so the kept chunked light launched beside it, its chunks' sums
    run as for a light that is not the last, is the frame's last light; the composite must not
    add its chunks again. Each frame equals a fresh Renderer's, bit for bit."""
    import trimesh

    import fogvol.planes as PL

    cam = fv.Camera(position=(0, 1, 8), look_at=(0, 1, 0), fov=50, resolution=(48, 27), near=0.1, far=100)
    front = fv.Uberlight(position=(0.5, 1.5, 5), aim=(0, 1, 0), width=0.15, height=0.1, intensity=10, cuton=0.2)
    behind = fv.Uberlight(position=(0, 1, -6), aim=(0, 1, -20), width=0.3, height=0.3, intensity=10, cuton=0.5)
    wall = fv.Mesh(mesh=trimesh.creation.box(extents=(40, 40, 0.1)))
    sc = fv.Scene(camera=cam, medium=fv.Medium(sigma_s=0.08, sigma_a=0.01), lights=[front, behind], meshes=[wall])
    opts = RenderOptions(replay=True, graphs=False, plane_chunks=3)
    R = Renderer(sc, threads=1, options=opts)
    for step in range(3):
        moved = behind.replace(position=(0.01 * step, 1, -6))
        assert PL.footprint(moved, cam).visible
        scene = sc.replace(lights=[front, moved])
        R.set_scene(scene)
        got = R.render(planes=16)
        kept, hidden = R.light_setups()
        assert kept is not None and kept.n_chunks > 1 and hidden is None
        want = Renderer(scene, threads=1, options=opts).render(planes=16)
        assert np.array_equal(got.beauty, want.beauty) and np.array_equal(got.fog, want.fog), step
    assert R.counters.kept_lights_early == 2


def test_frames_queued_without_waiting_equal_waited_ones():
    """render(to_host=False, wait=False), as a sequence renders its frames: each frame's layers,
    copied behind it as the sequence's read-back is, equal a waited frame's, a moving light's
    and a split frame's included; wait=False with to_host=True, or a wait that is not a bool, is
    refused."""
    import dataclasses

    sc = small(fv.load_scene(scene_path("dusty_room")), 48, 27)
    sun = sc.lights[0]
    sun = sun.replace(shadow=dataclasses.replace(sun.shadow, resolution=16))
    opts = RenderOptions(replay=True, plane_chunks=3)
    queued, waited = Renderer(sc, threads=1, options=opts), Renderer(sc, threads=1, options=opts)
    for step, split in ((0, {}), (1, {}), (1, {}), (2, {"fog_scale": 0.5}), (3, {})):
        moved = sun.replace(position=tuple(np.add(sun.position, (0.003 * step, 0.0, 0.0))))
        scene = sc.replace(lights=[moved, *sc.lights[1:]])
        queued.set_scene(scene)
        waited.set_scene(scene)
        got = queued.render(planes=16, to_host=False, wait=False, **split)
        copies = [wp.clone(a) for a in (got.beauty, got.fog, got.depth)]
        want = waited.render(planes=16, **split)
        for a, b in zip(copies, (want.beauty, want.fog, want.depth)):
            assert np.array_equal(a.numpy(), b), (step, split)
        assert got.seconds > 0.0
    with pytest.raises(fv.FogvolError, match=r"Renderer.render\(wait\) = False: needs to_host=False"):
        queued.render(planes=16, wait=False)
    with pytest.raises(fv.FogvolError, match=r"Renderer.render\(wait\) = 'no': must be true or false"):
        queued.render(planes=16, to_host=False, wait="no")
