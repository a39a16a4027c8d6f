"""The light's parameters as the kernels receive them: Warp structs filled from LightConstants
(shader constants rounded to the shader precision, interpolator constants in fp32) and the
light's textures uploaded to the device once."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..constants import SQUARE_ROUNDNESS
from ..light import Uberlight
from ..memo import Memo
from ..precision import round_to
from .host import NO_SHADOW, LightConstants, rounded_values, shader_constants

@wp.struct
class BlockerParams:
    rot: wp.mat33  # light space -> blocker space (a per-vertex transform: fp32)
    org: wp.vec3
    src: wp.vec3  # the light's origin in blocker space (radial rays)
    inv_axes: wp.vec4  # 1/a, 1/b, 1/A, 1/B
    sq: wp.vec4  # square case: x/(A-a) - a/(A-a), y/(B-b) - b/(B-b)
    expo: wp.vec2  # n = 2/roundness, 1/n
    clip_k: wp.vec2  # bounds for the superellipse's early outs (see clip_rounded)
    rounded: int


@wp.struct
class LightParams:
    # run-time switches, read only by the full kernel
    omni: int
    parallel: int
    rounded: int
    noise_on: int
    shadow_on: int
    shadow_nearest: int
    nblockers: int
    fall_power: int  # falloff_power(), 0: the log2 form
    cookie_wrap: int
    # shader constants (rounded to the shader precision)
    win: wp.vec4  # depth window: (1/(e1-e0), -e0/(e1-e0)) for cuton and cutoff
    shear: wp.vec2
    tiny: float
    eps: float
    inv_axes: wp.vec4
    sq: wp.vec4
    expo: wp.vec2
    clip_k: wp.vec2
    shadow_black: int  # shadowcolor == 0: a fully occluded point is black
    fall_far: wp.vec2  # far = ex2(l * x + y), l = log2(r^2)
    fall_near: wp.vec4  # near = ex2(ex2(l * x + y) * z + w)
    fall_split: float  # l >= fall_split: far branch
    fall_pow: wp.vec2  # (fd^2, fd): far = (fd^2 / r^2)^(n/2) for r^2 >= fd^2 (falloff_power n)
    beam: float
    color: wp.vec3  # intensity * color
    shadowcolor: wp.vec3  # intensity * shadowcolor
    noise_mad: wp.vec2  # amp, 0.5 - 0.5 amp
    shadow_ref: wp.vec2  # reference depth = d * x + y (bias folded in)
    sm_k: wp.vec4  # 1/res, 0.5/res, 1 - 0.5/res, res/2
    sm_c: float  # res/2 - 0.5
    sm_six: float  # 1/6: the cube faces' atlas
    # interpolator-side constants (texture coordinates, transforms): fp32
    cookie_scale: wp.vec2
    cookie_offset: wp.vec2
    noise_scale: float
    noise_offset: wp.vec2
    sm_tex: wp.vec4  # texel-space coordinates: X = (x Px + y Pz) / w, Y = (z Py + w' Pz) / w
    sm_par: wp.vec2  # parallel rays: the constant terms (w = 1)
    sm_res: int
    cookie: wp.array2d(dtype=wp.vec3)
    noise: wp.array2d(dtype=float)
    shadow: wp.array2d(dtype=float)  # (faces * res, res): an omni light's six faces stacked
    shadow_bounds: wp.array2d(dtype=wp.uint32)  # the footprints' bounds by blocks (ShadowMapData.bounds)
    blockers: wp.array(dtype=BlockerParams)



def _upload(arr: np.ndarray, dtype, device, cache):
    """A texture on the device; ``cache`` (a dict the caller keeps) avoids re-uploading it per frame."""
    if cache is None:
        return wp.array(arr, dtype=dtype, device=device)
    key = (id(arr), arr.shape, str(device))
    hit = cache.get(key)
    if hit is None or hit[0] is not arr:
        hit = (arr, wp.array(arr, dtype=dtype, device=device))
        cache[key] = hit
    return hit[1]


def to_params(light: Uberlight, lc: LightConstants, device, cache: dict | None = None) -> LightParams:
    f = lc.features
    p = LightParams()
    spot = light.type == "spot"
    p.omni = int(not spot)
    p.parallel = int(spot and light.parallelrays)
    p.rounded = int(light.roundness >= SQUARE_ROUNDNESS)
    p.noise_on = int(light.noiseamp > 0.0)
    p.shadow_on = int(lc.interp["sm_res"] > 1)
    p.shadow_nearest = int(light.shadow.filter == "nearest")
    p.nblockers = len(lc.blockers)
    p.shadow_black = int(max(light.shadowcolor) == 0.0)
    for k, v in _constant_fields(lc):
        setattr(p, k, v)
    tex = lc.textures
    p.cookie = _upload(tex["cookie"], wp.vec3, device, cache)
    p.noise = _upload(tex["noise"], float, device, cache)
    set_shadow(p, tex["shadow"], tex.get("shadow_bounds"), device, cache)
    rnd = lambda v: tuple(float(x) for x in round_to(np.asarray(v, np.float64), f.precision, f.rounding))  # noqa: E731
    blk = []
    for b in lc.blockers:
        bp = BlockerParams()
        bp.rot = wp.mat33(*np.asarray(b["rot"], np.float32).ravel())
        bp.org = wp.vec3(*np.asarray(b["org"], np.float32))
        bp.src = wp.vec3(*rnd(b["src"]))  # a constant register
        bp.inv_axes = wp.vec4(*rnd(b["inv_axes"]))
        bp.sq = wp.vec4(*rnd(b["sq"]))
        bp.expo = wp.vec2(*rnd(b["expo"]))
        bp.clip_k = wp.vec2(*b["clip_k"])
        bp.rounded = b["rounded"]
        blk.append(bp)
    if blk:
        p.blockers = wp.array(blk, dtype=BlockerParams, device=device)
    else:  # the kernels read no element of it: one kept array (an array of structs is slow to make)
        p.blockers = _kept(("no blockers", str(device)), cache,
                           lambda: wp.array([BlockerParams()], dtype=BlockerParams, device=device))
    return p


_FIELDS = Memo(256)  # the fields' values by the constants they are made from


def set_shadow(p: LightParams, sm, bounds, device, cache: dict | None = None):
    """``p``'s shadow map: a device array (faces, res, res) or (res, res), a host array, or
    NO_SHADOW; and the footprints' bounds of its blocks (None: none)."""
    if isinstance(sm, wp.array):
        p.shadow = sm.reshape((sm.shape[0] * sm.shape[1], sm.shape[2])) if sm.ndim == 3 else sm
    elif sm is NO_SHADOW:
        p.shadow = _upload(sm, float, device, cache)
    else:
        sm = np.asarray(sm, np.float32)
        p.shadow = wp.array(sm.reshape(-1, sm.shape[-1]), dtype=float, device=device)
    if bounds is None:
        p.shadow_bounds = _kept(("no bounds", str(device)), cache,
                                lambda: wp.zeros((1, 1), dtype=wp.uint32, device=device))
    else:
        p.shadow_bounds = bounds if bounds.device == wp.get_device(device) else bounds.to(device)


def _constant_fields(lc: LightConstants) -> list:
    """(field, value) of the shader constants (rounded to the shader's precision) and of the
    interpolators (fp32, or ints), as the struct takes them. Kept by the constants' values: a
    light that only moves has the same ones every frame, and rounding and converting them is
    most of to_params."""
    f = lc.features
    key = (f.precision, f.rounding, _exact_key(lc.values), _exact_key(lc.interp))
    return _FIELDS.get(key, lambda: _struct_fields(lc))


def _struct_fields(lc: LightConstants) -> list:
    out = [(k, _wp_value(v)) for k, v in shader_constants(lc).items()]
    interp = {k: v for k, v in lc.interp.items() if not isinstance(v, int)}
    out += [(k, v) for k, v in lc.interp.items() if isinstance(v, int)]
    return out + [(k, _wp_value(v)) for k, v in rounded_values(interp, "fp32", "nearest").items()]


def _exact_key(values: dict) -> tuple:
    """The names, types and exact bits of ``values`` (numbers or sequences of them): -0.0 and
    0.0, equal as floats, are different constants, and an int field is set as an int."""
    flat = []
    for v in values.values():
        if isinstance(v, (tuple, list, np.ndarray)):
            flat.extend(np.ravel(v).tolist() if isinstance(v, np.ndarray) else v)
        else:
            flat.append(v)
    return tuple((k, type(v)) for k, v in values.items()), np.array(flat, dtype=np.float64).tobytes()


def _kept(key, cache: dict | None, make):
    """An array no kernel reads an element of, made once per device and kept in ``cache``."""
    hit = cache.get(key) if cache is not None else None
    if hit is None:
        hit = make()
        if cache is not None:
            cache[key] = hit
    return hit


def _wp_value(v):
    if isinstance(v, tuple):
        return {2: wp.vec2, 3: wp.vec3, 4: wp.vec4}[len(v)](*v)
    return float(v)

