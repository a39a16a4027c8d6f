"""Host values into the kernels' structs: the view, a launch's index split, a light's frame and
the medium's shader constants (float64 here, rounded once as the device or the shader would)."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .. import planes as PL
from ..constants import LIMITS, LOG2E
from ..light import Uberlight
from ..memo import Memo
from ..precision import round_to
from ..scene import Camera
from ..structs import copy_struct, float_run, floats_of
from .device import LightFrame, Split, View


def make_view(cam: Camera) -> View:
    vw = View()
    vw.width, vw.height = cam.width, cam.height
    vw.ty = cam.tan_half_fov
    vw.tx = vw.ty * cam.width / cam.height
    vw.near, vw.far = cam.near, cam.far
    # sx = (2 (px + 1/2) / W - 1) tx as px dsx + sx0 (float64 here, one rounding each)
    vw.dsx, vw.sx0 = 2.0 * vw.tx / cam.width, vw.tx / cam.width - vw.tx
    vw.dsy, vw.sy0 = -2.0 * vw.ty / cam.height, vw.ty - vw.ty / cam.height
    m = cam.to_world
    vw.cam_pos = wp.vec3(*m[:3, 3])
    vw.right = wp.vec3(*m[:3, 0])
    vw.up = wp.vec3(*m[:3, 1])
    vw.fwd = wp.vec3(*(-m[:3, 2]))
    return vw


def divisor(d: int) -> tuple[int, int]:
    """(m, s) with n // d == (n m) >> s for every 0 <= n < 2^31 (m < 2^33, so n m < 2^63)."""
    d = int(d)
    if d < 1 or d >= 1 << 31:
        raise ValueError(f"divisor {d} out of range")
    s = 31 + (d - 1).bit_length()  # 31 + ceil(log2 d)
    return (1 << s) // d + 1, s


def make_split(width: int, rows: int) -> Split:
    sp = Split()
    sp.width, sp.rows = width, rows
    m, sp.s_width = divisor(width)
    sp.m_width = wp.int64(m)
    return sp


_MEDIUM = Memo(256)  # medium_constants by the exact values they are made from


def medium_constants(medium, light: Uberlight, precision: str, rounding: str) -> dict:
    """The medium's shader constants for one light (rounded to the shader precision); kept by the
    exact bits of what they depend on (a moving light's frame needs them every frame)."""
    return _medium_entry(medium, light, precision, rounding)[1]


def _medium_entry(medium, light: Uberlight, precision: str, rounding: str) -> tuple:
    # (key, constants): the key is the exact bits of what they depend on
    key = (precision, rounding) + tuple(float(x).hex() for x in (medium.sigma_t, medium.sigma_s, medium.g,
                                                                  light.shearx, light.sheary))
    return key, _MEDIUM.get(key, lambda: _medium_constants(medium, light, precision, rounding))


def _medium_constants(medium, light: Uberlight, precision: str, rounding: str) -> dict:
    rnd = lambda x: float(round_to(np.float64(x), precision, rounding))  # noqa: E731
    g = medium.g
    pdir = np.array([light.shearx, light.sheary, 1.0])
    return dict(att_log2=rnd(-medium.sigma_t * LOG2E),
                phase=(rnd(medium.sigma_s * (1 - g * g) / (4 * math.pi)), rnd(1 + g * g), rnd(2 * g)),
                iso=rnd(medium.sigma_s / (4 * math.pi)), tiny=rnd(LIMITS[precision]["tiny"]),
                par_len=rnd(np.linalg.norm(pdir)), par_dir=tuple(pdir / np.linalg.norm(pdir)))


def set_medium(fr: LightFrame, mc: dict):
    fr.att_log2, fr.iso, fr.tiny, fr.par_len = mc["att_log2"], mc["iso"], mc["tiny"], mc["par_len"]
    fr.phase = wp.vec3(*mc["phase"])
    fr.par_dir = wp.vec3(*mc["par_dir"])


_PLACED = float_run(LightFrame, "origin", "clip5")  # the fields that a moved light changes, in order
_FRAMES = Memo(16)  # LightFrames by what they hold but the light's placement and planes (light_frame)


def light_frame(light: Uberlight, cam: Camera, fp: PL.LightFootprint, ps: PL.PlaneSet, medium, precision: str,
                rounding: str, sm, jitter: bool, reach_margin: float) -> LightFrame:
    """A light's frame for the plane kernel: its placement seen from the camera, its clip planes,
    its planes' spacing, the medium's constants and the shadow map's footprint (``sm`` or None).
    A copy of a kept frame with the placement and planes set: the rest stays while a light moves."""
    mkey, mc = _medium_entry(medium, light, precision, rounding)
    footprint = (0.0, 0.0) if sm is None else tuple(float(x) * light.shadow.slopebias for x in sm.footprint)
    # the margin is far above the rounding of the shader's distance in any precision (fp16:
    # 2^-11), so no fragment it leaves out has a nonzero depth window
    reach = light.depth_range[1] * (1.0 + reach_margin) if light.type == "omni" else 0.0
    key = (mkey, bool(jitter), light.volumetric) + tuple(float(x).hex() for x in (
        medium.sigma_t, footprint[0], footprint[1], reach, light.falloffdist))

    def template():
        t = LightFrame()
        t.jitter, t.fog, t.sigma_t = int(jitter), int(light.volumetric), medium.sigma_t
        set_medium(t, mc)
        t.footprint = wp.vec2(*footprint)
        t.reach, t.fall_h = reach, light.falloffdist
        return t

    fr = copy_struct(_FRAMES.get(key, template))
    to_light = light.to_light
    m = to_light @ cam.to_world  # PL.light_to_camera
    # origin, dir_f, dir_x, dir_y: the camera in light space, and a ray's direction per unit view
    # depth = dir_f + sx dir_x + sy dir_y; to_light's rotation; the six clip planes
    floats_of(fr, _PLACED)[:] = np.concatenate((m[:3, 3], -m[:3, 2], m[:3, 0], m[:3, 1], to_light[:3, :3].ravel(),
                                                 fp.halfspaces.ravel()))
    fr.start, fr.spacing, fr.count = ps.start, ps.spacing, ps.count
    fr.inv_spacing = float(np.float32(1.0) / np.float32(ps.spacing))
    return fr
