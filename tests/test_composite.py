"""The composite: beauty = fog + surface, and where the depth buffer holds the far plane the
background, seen through the fog: background exp(-sigma_t far |v|), v = (sx, sy, -1) the view ray
per unit of depth. A black background adds nothing (the composite then skips that term)."""

import numpy as np
import pytest

import fogvol as fv
from fogvol import Renderer, RenderOptions
from conftest import scene_path, small


@pytest.mark.parametrize("replay", [False, True])
def test_background_seen_through_the_fog(replay):
    sc = small(fv.load_scene(scene_path("stage_spot")), 64, 36)
    bg = (0.2, 0.5, 1.25)
    lit = sc.replace(render=sc.render.replace(background=bg))
    frames = []
    for scene in (sc, lit):
        # replay: the GPU's path, kept buffers and recorded launches
        R = Renderer(scene, threads=1, options=RenderOptions(replay=replay))
        frames.append(R.render(planes=24))
    black, got = frames
    R.set_scene(sc)  # the background turned black again in a Renderer that drew it coloured
    assert np.array_equal(R.render(planes=24).beauty, black.beauty)
    assert np.array_equal(black.beauty, black.fog + black.surface)
    cam = sc.camera
    far = black.depth >= cam.far
    assert far.any() and (~far).any()  # the scene shows both the background and its meshes
    H, W = black.depth.shape
    ty = cam.tan_half_fov
    tx = ty * W / H
    sx = (2.0 * (np.arange(W) + 0.5) / W - 1.0) * tx
    sy = (1.0 - 2.0 * (np.arange(H) + 0.5) / H) * ty
    lr = np.sqrt(sx[None, :] ** 2 + sy[:, None] ** 2 + 1.0)
    seen = np.exp(-sc.medium.sigma_t * cam.far * lr)[..., None] * np.asarray(bg)
    want = black.beauty.astype(np.float64) + np.where(far[..., None], seen, 0.0)
    assert np.abs(got.beauty - want).max() <= 1e-6 * want.max()
    assert np.array_equal(got.beauty[~far], black.beauty[~far])


@pytest.mark.parametrize("name", ["dusty_room", "stage_spot", "lantern_omni"])
@pytest.mark.parametrize("replay", [False, True])
def test_a_surfaces_only_light_lights_the_surfaces_as_a_volumetric_one(name, replay):
    # a light that is not volumetric runs a kernel of its own (the depth first, no planes): the
    # surfaces it lights are those the same light lights with its fog, in every precision
    sc = small(fv.load_scene(scene_path(name)), 96, 54)
    flat = sc.replace(lights=[light.replace(volumetric=False) for light in sc.lights])
    for precision in ("fp32", "fp24"):
        want = Renderer(sc, threads=1, options=RenderOptions(replay=replay)).render(planes=16, precision=precision)
        got = Renderer(flat, threads=1, options=RenderOptions(replay=replay)).render(planes=16, precision=precision)
        assert np.abs(want.surface).max() > 0
        assert np.array_equal(got.surface, want.surface)
        assert not got.fog.any() and np.array_equal(got.depth, want.depth)
