"""Cookies (EXR / PNG slides, wrap and clamp), the generated noise, and their bilinear lookups."""

import numpy as np
import pytest
from PIL import Image

import fogvol as fv
from fogvol import io
from fogvol.errors import FieldError, FogvolError
from fogvol.textures import bilinear_numpy, load_cookie, noise_texture
from fogvol.uberlight import evaluate
from test_scene import BASE


def test_noise_is_deterministic_tileable_and_centred():
    a, b = noise_texture(), noise_texture()
    assert np.array_equal(a, b)
    assert a.shape == (256, 256) and a.dtype == np.float32
    assert 0.0 <= a.min() and a.max() <= 1.0 and abs(float(a.mean()) - 0.5) < 0.05
    # seamless: the wrap-around step is no larger than the steps inside the tile
    inner = np.abs(np.diff(a, axis=1)).max()
    assert np.abs(a[:, 0] - a[:, -1]).max() <= 1.5 * inner


def test_bilinear_by_hand():
    tex = np.array([[0.0, 1.0], [2.0, 3.0]])
    # texel centres at 0.25 and 0.75; halfway between all four -> mean
    assert bilinear_numpy(tex, 0.5, 0.5, False) == pytest.approx(1.5)
    assert bilinear_numpy(tex, 0.25, 0.75, False) == pytest.approx(2.0)
    assert bilinear_numpy(tex, 0.0, 0.25, False) == pytest.approx(0.0)  # clamp at the edge
    assert bilinear_numpy(tex, 0.0, 0.25, True) == pytest.approx(0.5)  # wrap blends with the far column


def test_cookie_from_png_and_exr(tmp_path):
    img = np.zeros((4, 6, 3), np.uint8)
    img[:, :3] = 255
    Image.fromarray(img).save(tmp_path / "c.png")
    c = load_cookie(str(tmp_path / "c.png"))
    assert c.shape == (4, 6, 3) and c[0, 0, 0] == pytest.approx(1.0) and c[0, 5, 0] == 0.0
    lin = np.random.default_rng(0).uniform(0, 4, (5, 7, 3)).astype(np.float32)
    io.write_exr(str(tmp_path / "c.exr"), {"R": lin[..., 0], "G": lin[..., 1], "B": lin[..., 2]})
    assert np.allclose(load_cookie(str(tmp_path / "c.exr")), lin)
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(FieldError) as info:
        load_cookie(str(tmp_path / "bad.png"))
    assert "cookie" in str(info.value)


@pytest.mark.parametrize("width, mode", [(4, 2), (6, 1)])
def test_cookie_wrap_and_clamp_in_the_shader(width, mode):
    # the slide is not sheared with the beam, so a sheared beam reads it beyond [0, 1]; a slide
    # whose sizes are powers of two wraps by a mask (mode 2), any other by a remainder (mode 1)
    from fogvol.uberlight import features_of, light_constants

    slide = np.zeros((1, width, 3), np.float32)
    # s = 0.375 is texel coordinate 1.0 (4 wide: texel 1's centre) or 1.75 (6 wide: texels 1 and 2)
    slide[0, 1:3 if width == 6 else 2] = 1.0
    kw = dict(cookie=slide, width=1.0, height=1.0, wedge=0.0, hedge=0.0, roundness=0.0, cuton=0.0, shearx=1.5)
    P = [[1.75, 0.0, 1.0]]  # Q.x = 0.25 (inside the beam), s = 0.5 + 0.5 * 1.75 = 1.375
    wrapped = fv.Uberlight(cookiewrap="wrap", **kw)
    assert light_constants(wrapped, features_of(wrapped)).interp["cookie_wrap"] == mode
    assert evaluate(wrapped, P)[0, 0] == pytest.approx(1.0)  # s -> 0.375
    assert evaluate(fv.Uberlight(cookiewrap="clamp", **kw), P)[0, 0] == 0.0  # the last texel


def test_scene_with_cookie_noise_and_blockers(write_scene, tmp_path):
    Image.fromarray(np.full((8, 8, 3), 200, np.uint8)).save(tmp_path / "slide.png")
    text = BASE + '''cookie = "slide.png"
noiseamp = 0.5
[[light.blocker]]
position = [0.0, 2.0, 0.0]
aim = [0.0, 0.0, 0.0]
width = 0.3
height = 0.2
roundness = 0.0
[[light.blocker]]
position = [0.5, 2.5, 0.0]
aim = [0.5, 0.0, 0.0]
'''
    sc = fv.load_scene(write_scene(text))
    light = sc.lights[0]
    assert len(light.blockers) == 2 and light.blockers[0].roundness == 0.0
    assert light.cookie.endswith("slide.png")
    # the flag below the light blocks the ray to the floor point straight under it
    P = light.to_light @ np.array([0.0, 0.0, 0.0, 1.0])
    assert evaluate(light, P[None, :3])[0].max() < 1e-6
    text_missing = BASE + 'cookie = "nope.png"\n'
    with pytest.raises(FogvolError) as info:
        fv.load_scene(write_scene(text_missing, "m.toml"))
    assert "light[0].cookie = 'nope.png'" in str(info.value)


@pytest.mark.parametrize("wrap, shape", [(1, (5, 7)), (0, (5, 7)), (2, (4, 8)), (1, (4, 8))])
def test_warp_bilinear_matches_numpy_twin_off_the_texture(wrap, shape):
    # texel pairs across the edges: wrapped (one remainder for both texels, negative indices
    # included; or a mask, for power-of-two sizes) and clamped, against the float64 twin, on
    # non-square textures
    import warp as wp
    from fogvol.textures import sample_bilinear

    @wp.kernel(enable_backward=False, module="unique")
    def lookups(tex: wp.array2d(dtype=float), uv: wp.array(dtype=wp.vec2), wrap: int, out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = sample_bilinear(tex, uv[i][0], uv[i][1], wrap)

    rng = np.random.default_rng(7)
    tex = rng.uniform(0.0, 1.0, shape).astype(np.float32)
    uv = np.concatenate([rng.uniform(-3.0, 4.0, (4000, 2)),
                         np.stack(np.meshgrid(np.arange(-8, 9) / shape[1] + 0.5 / shape[1], np.arange(-6, 7) / shape[0]),
                                  -1).reshape(-1, 2)])
    uv = uv.astype(np.float32)
    out = wp.empty(len(uv), dtype=float)
    wp.launch(lookups, dim=len(uv), inputs=[wp.array(tex), wp.array(uv, dtype=wp.vec2), wrap, out])
    want = bilinear_numpy(tex, uv[:, 0].astype(np.float64), uv[:, 1].astype(np.float64), bool(wrap))
    np.testing.assert_allclose(out.numpy(), want, rtol=0, atol=2e-6)


def test_fetch_follows_the_array_strides():
    # fetch forms its own byte offset from the array's strides: on a sliced (non-contiguous) 2-D
    # array and a strided 1-D one it must read the elements numpy's indexing reads
    import warp as wp
    from fogvol.textures import fetch

    @wp.kernel(enable_backward=False, module="unique")
    def read(a: wp.array2d(dtype=float), b: wp.array(dtype=float), out: wp.array2d(dtype=float),
             out1: wp.array(dtype=float)):
        j, i = wp.tid()
        out[j, i] = fetch(a, j, i)
        if j == 0:
            out1[i] = fetch(b, i)

    base = np.arange(7 * 9, dtype=np.float32).reshape(7, 9)
    a = wp.array(base)[1:6, 2:8]
    b = wp.array(base.ravel())[3::4]
    out = wp.empty((5, 6), dtype=float)
    out1 = wp.empty(6, dtype=float)
    wp.launch(read, dim=(5, 6), inputs=[a, b, out, out1])
    np.testing.assert_array_equal(out.numpy(), base[1:6, 2:8])
    np.testing.assert_array_equal(out1.numpy(), base.ravel()[3::4][:6])
