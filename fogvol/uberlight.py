"""The Überlight as Warp code: feature sets, host-side constants, and the specialized shading function.

Frequency of evaluation follows the seed talk: everything that is constant for a frame is computed
here on the host in float64 (reciprocal smoothstep widths, functions of roundness, packed
parameters, logarithms of the falloff distances) and, in fp24/fp16, rounded as the constant
registers would be. What varies per fragment is written in the ps_2_0 operations of
:class:`fogvol.precision.ShaderOps`, so an fp24 kernel rounds after every instruction.

Stable forms chosen where the classic formulas break (DESIGN.md §1, "known traps"):

* superellipse: ``q = a b ((b x)^n + (a y)^n)^(-1/n)`` is rewritten with the normalized radius
  ``rho = max(u, v) * (1 + (min/max)^n)^(1/n)``, ``u = x/a``, ``v = y/b`` (so ``q = 1/rho_in``,
  ``r = 1/rho_out``) and ``smoothstep(q, r, 1)`` as ``sat(rho_out (rho_in - 1) / (rho_in - rho_out))``:
  nothing is raised to a power above 1 in magnitude, so tiny roundness (huge n) neither overflows nor
  underflows; the centre Q = 0 gives 0 (fully lit) and equal inner/outer shapes give a hard edge;
* smoothstep with equal edges is a step (0 at and below the edge, 1 above): the host uses a huge
  reciprocal width (2**60; 2**15 in fp16) instead of dividing by zero, so the step is resolved to
  within 2**-60 of the edge;
* spot points at z <= 0 get zero light: the near edge of the depth window is clamped at z = 0 and
  the projection uses max(z, tiny);
* near-falloff with maxintensity = intensity (M = 1, the defaults) is the limit of the formula, a
  constant 1 inside falloffdist; maxintensity < intensity is treated as M = 1; falloffdist = 0 gives
  (0/r)^falloff = 0; powers use log2 of floored arguments, never log(0) times 0; in fp32 an
  integer falloff's far side is a product of quotients (see falloff_power);
* beam distribution uses max(cos, tiny): behind the light the depth window is zero anyway;
* intensity 0 simply gives 0 (M is not formed from it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .light import Uberlight
from .precision import codegen_key, fclamp, round_to, shader_ops
from .shadow import unpack_bounds
from .textures import NOISE_PERIOD, fetch, load_cookie, noise_texture, sample_bilinear

MAX_BLOCKERS = 8  # blockers a light may carry (the full kernel loops over a runtime count)
SQUARE_ROUNDNESS = 1e-6  # below this the classic square-case formula is used
LOG2E = 1.0 / math.log(2.0)

# floors and ceilings that keep every intermediate finite, per precision
LIMITS = {
    "fp32": dict(tiny=2.0**-60, eps=2.0**-60, big=2.0**60, max=3.4e38),
    "fp24": dict(tiny=2.0**-60, eps=2.0**-60, big=2.0**60, max=1.8e19),
    "fp16": dict(tiny=2.0**-14, eps=2.0**-14, big=2.0**15, max=6.5e4),
}


# --------------------------------------------------------------------------------------------------
# feature sets
# --------------------------------------------------------------------------------------------------

ON, OFF, RUNTIME = "on", "off", "runtime"


@dataclass(frozen=True)
class Features:
    """What a light's shading code contains. ``full=True`` compiles everything, switched at run time."""

    omni: bool = False
    parallel: bool = False
    rounded: bool = True
    shear: bool = False
    falloff: bool = False
    falloff_power: int = 0  # fp32, falloff 1-4: the far side as a product (see falloff_power)
    beam: bool = False
    cookie: bool = False
    noise: bool = False
    shadow: str = "none"  # "none", "nearest", "bilinear"
    footprint_bounds: bool = False  # the fp32 filter reads ShadowMapData.bounds (FOOTPRINT_BOUNDS*)
    blockers: tuple = ()  # one entry per blocker: True if rounded
    precision: str = "fp32"
    rounding: str = "nearest"
    full: bool = False
    # built for a CPU core, which predicts branches, where a GPU's warps would diverge on them:
    # the same values either way, chosen per device as the precision is
    cpu: bool = True

    def key(self) -> tuple:
        return tuple(sorted(self.__dict__.items()))

    @property
    def blocker_shape(self) -> str:
        if all(self.blockers):
            return "rounded"
        return "square" if not any(self.blockers) else "mixed"

    @property
    def occlusion(self) -> bool:
        return self.full or self.shadow != "none" or len(self.blockers) > 0

    def describe(self) -> str:
        if self.full:
            return f"full/{self.precision}"
        parts = ["omni" if self.omni else ("spot-parallel" if self.parallel else "spot")]
        if not self.omni:
            parts.append("rounded" if self.rounded else "square")
        for name in ("shear", "falloff", "beam", "cookie", "noise"):
            if getattr(self, name):
                parts.append(name)
        if self.shadow != "none":
            parts.append(f"shadow-{self.shadow}")
        if self.blockers:
            parts.append(f"blockers{len(self.blockers)}")
        parts.append(self.precision + ("" if self.rounding == "nearest" or self.precision == "fp32" else "-trunc"))
        return "+".join(parts)


def features_from_name(name: str) -> tuple[Features, bool]:
    """Invert ``listing_name``: 'uberlight:spot+rounded+...+fp24+hg' -> (Features, hg)."""
    if not name.startswith("uberlight:"):
        raise ValueError(f"{name!r} is not a listing name")
    parts = name[len("uberlight:"):].split("+")
    hg = parts[-1] == "hg"
    if parts[-1] not in ("hg", "iso"):
        raise ValueError(f"{name!r} must end in +hg or +iso")
    parts = parts[:-1]
    prec = parts.pop()
    rounding = "nearest"
    if prec.endswith("-trunc"):
        prec, rounding = prec[:-6], "truncate"
    if prec not in ("fp32", "fp24", "fp16") or not parts:
        raise ValueError(f"bad precision in {name!r}")
    kind = parts.pop(0)
    kw = dict(omni=kind == "omni", parallel=kind == "spot-parallel", precision=prec, rounding=rounding)
    if kind not in ("spot", "omni", "spot-parallel"):
        raise ValueError(f"bad light type {kind!r}")
    kw["rounded"] = not kw["omni"] and "square" not in parts
    for p in parts:
        if p in ("shear", "falloff", "beam", "cookie", "noise"):
            kw[p] = True
        elif p.startswith("shadow-"):
            kw["shadow"] = p[len("shadow-"):]
        elif p.startswith("blockers"):
            kw["blockers"] = (True,) * int(p[len("blockers"):])
        elif p not in ("rounded", "square"):
            raise ValueError(f"unknown feature {p!r}")
    return Features(**kw), hg


# Light types whose fp32 bilinear shadow filter first reads the bounds of its four texels
# (ShadowMapData.bounds) and, away from a shadow's edge, skips the four taps; for GPU kernels, and
# for CPU ones. On an H100 it saves lantern_omni 0.4%; for spots too, it ran the shadowless
# coverage spot 12% faster but dusty_room 2% slower (bench/gpu_tune.py). On this CPU, with two
# floats per footprint, it took lantern_omni's cube map frame 10% down and the spots of dusty_room
# and stage_spot 0-5% up; with the packed bounds in 4x4 blocks (below) those spots' two-core
# frames ran 14% and 9% faster (75 to 64 and 178 to 162 ms).
FOOTPRINT_BOUNDS = ("omni",)
FOOTPRINT_BOUNDS_CPU = ("omni", "spot")
# The bounds' block on a CPU: 4x4 footprints share one word (ShadowMapData.bounds), so that a cube
# map's 6x512^2 texels need 0.4 MB of bounds, which stay cached beside two cores' other data, where
# one word per footprint (6.3 MB) was evicted: lantern_omni's two-core frame 2.3% faster (one core
# 1%), though fewer fragments are decided by them (blocks of 2 or 8: 1.5% and 1%; both sizes
# checked in turn, 4x4 first then 1x1: slower than 4x4 alone). A GPU's 50 MB L2 keeps one per
# footprint.
BOUNDS_BLOCK_SHIFT_CPU = 2


def bounds_shift(F: Features) -> int:
    """log2 of the footprints per side of a block of the shadow map's bounds that F's filter reads."""
    return BOUNDS_BLOCK_SHIFT_CPU if F.cpu else 0


def bounds_block(F: Features) -> int:
    return 1 << bounds_shift(F)


def falloff_power(light: Uberlight, precision: str) -> int:
    """The falloff exponent where the fp32 kernels take its far side, (falloffdist / r)^n, as a
    product of n / 2 quotients (and a square root for odd n) instead of ex2(log2(r^2) x + y): two
    transcendental calls fewer per fragment, and closer to the float64 value. 0 for other
    exponents, for a falloffdist whose square fp32 cannot hold, and for the rounding precisions,
    whose listing takes the log2 form."""
    ok = precision == "fp32" and light.falloff in (1.0, 2.0, 3.0, 4.0) and light.falloffdist < 2.0**60
    return int(light.falloff) if ok else 0


def features_of(light: Uberlight, precision: str = "fp32", rounding: str = "nearest",
                shadow: bool = True, full: bool = False, cpu: bool = True) -> Features:
    """The smallest feature set that renders ``light`` exactly as the full kernel would, for a CPU
    (``cpu``) or a GPU."""
    if full:
        return Features(full=True, precision=precision, rounding=rounding,
                        shadow="bilinear", blockers=(True,) * MAX_BLOCKERS, cpu=cpu)
    spot = light.type == "spot"
    filt = light.shadow.filter if shadow and light.shadow.enabled else "none"
    return Features(
        omni=not spot,
        parallel=spot and light.parallelrays,
        rounded=spot and light.roundness >= SQUARE_ROUNDNESS,
        shear=spot and (light.shearx != 0.0 or light.sheary != 0.0),
        falloff=light.falloff != 0.0,
        falloff_power=falloff_power(light, precision),
        beam=spot and not light.parallelrays and light.beamdistribution > 0.0,
        cookie=spot and light.cookie is not None,
        noise=light.noiseamp > 0.0,
        shadow=filt,
        footprint_bounds=filt == "bilinear" and precision == "fp32"
        and light.type in (FOOTPRINT_BOUNDS_CPU if cpu else FOOTPRINT_BOUNDS),
        blockers=tuple(b.roundness >= SQUARE_ROUNDNESS for b in light.blockers),
        precision=precision,
        rounding=rounding if precision != "fp32" else "nearest",
        cpu=cpu,
    )


# --------------------------------------------------------------------------------------------------
# parameters passed to the kernels
# --------------------------------------------------------------------------------------------------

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


def _smooth_coeffs(e0: float, e1: float, big: float, top: float = 3.4e38) -> tuple[float, float]:
    """(inv, c) with smoothstep's t = sat(x * inv + c); equal edges give a step through a huge inv.

    inv is also capped so that c = -e0 inv stays well inside the precision's range (``top``): a
    saturated c would move the edge."""
    w = e1 - e0
    inv = 1.0 / w if w > 1.0 / big else big
    inv = min(inv, 0.25 * top / max(abs(e0), abs(e1), 1.0))
    return inv, -e0 * inv


def _superellipse_constants(a, b, A, B, roundness, big, top):
    inv_axes = (1.0 / max(a, 1.0 / big), 1.0 / max(b, 1.0 / big), 1.0 / A, 1.0 / B)
    sx = _smooth_coeffs(a, A, big, top)
    sy = _smooth_coeffs(b, B, big, top)
    n = 2.0 / roundness if roundness >= SQUARE_ROUNDNESS else 2.0 / SQUARE_ROUNDNESS
    return inv_axes, (sx[0], sx[1], sy[0], sy[1]), (n, 1.0 / n)


CLIP_MARGIN = 2.0**-6  # relative margin of the superellipse early outs, far above fp16's rounding


def clip_bounds(expo) -> tuple[float, float]:
    n = expo[0]
    return (2.0 ** (1.0 / n) * (1.0 + CLIP_MARGIN), 1.0 - CLIP_MARGIN)


def _falloff_constants(light: Uberlight, big: float):
    """Constants of the distance falloff in log2 form (see module docstring)."""
    f = light.falloff
    fd = light.falloffdist
    log2fd = math.log2(fd) if fd > 0 else -math.log2(big)
    far = (-0.5 * f, f * log2fd)
    M = light.maxintensity / light.intensity if light.intensity > 0 else 1.0
    M = max(M, 1.0)
    s = math.log(1.0 / M)
    if f == 0.0 or abs(s) < 1e-6:
        near = (0.0, 0.0, 0.0, 0.0)  # the limit M -> 1: a constant 1 inside falloffdist
    else:
        beta = -f / s
        near = (0.5 * beta, -beta * log2fd, s * LOG2E, math.log2(M))
    return far, near, 2.0 * log2fd


@dataclass
class LightConstants:
    """Host-side precompute of one light for one frame, in float64 before rounding."""

    values: dict  # shader constants by LightParams field name
    interp: dict  # interpolator-side constants (fp32)
    textures: dict  # numpy textures: cookie (H, W, 3), noise (H, W), shadow (F, R, R)
    blockers: list  # dicts per blocker
    features: Features


def _wrap_mode(light: Uberlight) -> int:
    """sample_bilinear's wrap for the cookie: 0 clamp, 1 wrap, 2 wrap by a mask (power-of-two sizes)."""
    if light.cookiewrap != "wrap":
        return 0
    h, w = _cookie_texture(light).shape[:2] if light.cookie is not None else (1, 1)
    return 2 if (h & (h - 1)) == 0 and (w & (w - 1)) == 0 else 1


def light_constants(light: Uberlight, features: Features, shadow_map=None) -> LightConstants:
    lim = LIMITS[features.precision]
    big = lim["big"]
    spot = light.type == "spot"
    e0n, e1n = light.depth_range[0], max(light.cuton, 0.0)
    top = lim["max"]
    win_n = _smooth_coeffs(e0n, max(e1n, e0n), big, top)
    win_f = _smooth_coeffs(light.cutoff, light.cutoff + light.faredge, big, top)
    inv_axes, sq, expo = _superellipse_constants(light.width, light.height, light.outer_width,
                                                 light.outer_height, light.roundness, big, top)
    far, near, split = _falloff_constants(light, big)
    fd = light.falloffdist if light.falloffdist > 0 else 1.0 / big  # as the log2 form's
    amp = light.noiseamp
    color = np.asarray(light.color) * light.intensity
    shadowcolor = np.asarray(light.shadowcolor) * light.intensity
    bias = light.shadow.bias
    values = dict(
        win=(win_n[0], win_n[1], win_f[0], win_f[1]),
        shear=(light.shearx, light.sheary) if spot else (0.0, 0.0),
        tiny=lim["tiny"], eps=lim["eps"],
        inv_axes=inv_axes, sq=sq, expo=expo,
        fall_far=far, fall_near=near, fall_split=split, fall_pow=(min(fd * fd, top), fd),
        beam=light.beamdistribution if spot else 0.0,
        color=tuple(color), shadowcolor=tuple(shadowcolor),
        noise_mad=(amp, 0.5 - 0.5 * amp),
        shadow_ref=(1.0, -bias),
    )
    if shadow_map is not None:
        values["shadow_ref"] = (1.0 - shadow_map.slope, -bias - shadow_map.offset)
    A, B = light.outer_width, light.outer_height
    scale = light.noisefreq / NOISE_PERIOD
    off = np.asarray(light.noiseoffset)
    interp = dict(
        cookie_scale=(0.5 / A, 0.5 / B),
        cookie_offset=tuple(light.cookieoffset),
        noise_scale=scale,
        noise_offset=(scale * off[0], scale * off[1]),
        sm_res=shadow_map.resolution if shadow_map is not None else 1,
        cookie_wrap=_wrap_mode(light),
        fall_power=falloff_power(light, features.precision),
        clip_k=clip_bounds(expo),
    )
    res = float(interp["sm_res"])
    values["sm_k"] = (1.0 / res, 0.5 / res, 1.0 - 0.5 / res, 0.5 * res)
    values["sm_c"] = 0.5 * res - 0.5
    values["sm_six"] = 1.0 / 6.0
    if shadow_map is not None and light.type == "spot":
        mx_, my_, mz_, mw_ = shadow_map.mapping
        alpha, beta, gamma, delta = res * mx_, res * my_ - 0.5, res * mz_, res * mw_ - 0.5
        if light.parallelrays:  # X = alpha (x - shx z) + beta
            interp["sm_tex"] = (alpha, -alpha * light.shearx, gamma, -gamma * light.sheary)
            interp["sm_par"] = (beta, delta)
        else:  # X = (alpha x + beta z) / z
            interp["sm_tex"] = (alpha, beta, gamma, delta)
            interp["sm_par"] = (0.0, 0.0)
    else:
        interp["sm_tex"] = (0.0, 0.0, 0.0, 0.0)
        interp["sm_par"] = (0.0, 0.0)
    cookie = _cookie_texture(light) if light.cookie is not None else _WHITE
    textures = dict(
        cookie=cookie,
        noise=_NOISE() if light.noiseamp > 0 or features.full else _GREY,
        shadow=(shadow_map.device_depth if shadow_map.depth is None else shadow_map.depth)
        if shadow_map is not None else _NO_SHADOW,
        shadow_bounds=shadow_map.bounds(bounds_block(features))
        if shadow_map is not None and features.footprint_bounds else None,
    )
    blockers = []
    for blk in light.blockers:
        m = np.linalg.inv(blk.to_world) @ light.to_world  # light space -> blocker space
        b_inv, b_sq, b_expo = _superellipse_constants(blk.width, blk.height, blk.width + blk.wedge,
                                                      blk.height + blk.hedge, blk.roundness, big, top)
        blockers.append(dict(rot=m[:3, :3], org=m[:3, 3], src=m[:3, 3], inv_axes=b_inv, sq=b_sq, expo=b_expo,
                             clip_k=clip_bounds(b_expo), rounded=int(blk.roundness >= SQUARE_ROUNDNESS)))
    return LightConstants(values=values, interp=interp, textures=textures, blockers=blockers, features=features)


_NOISE_CACHE: list = []


def _NOISE() -> np.ndarray:
    if not _NOISE_CACHE:
        _NOISE_CACHE.append(noise_texture())
    return _NOISE_CACHE[0]


_COOKIE_CACHE: dict = {}


def _cookie_texture(light: Uberlight) -> np.ndarray:
    if isinstance(light.cookie, np.ndarray):
        return light.cookie
    path = light.cookie
    if path not in _COOKIE_CACHE:
        _COOKIE_CACHE[path] = load_cookie(path)
    return _COOKIE_CACHE[path]


def _rounded_values(values: dict, precision: str, rounding: str) -> dict:
    # one rounding call for all of them: a moving light packs its constants every frame
    flat, sizes = [], []
    for v in values.values():
        if isinstance(v, (tuple, list)) or (isinstance(v, np.ndarray) and v.ndim):
            t = np.ravel(v).tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
            flat += t
            sizes.append(len(t))
        else:
            flat.append(v)
            sizes.append(0)
    r = round_to(np.array(flat, dtype=np.float64), precision, rounding).tolist()
    out, i = {}, 0
    for k, n in zip(values, sizes):
        out[k] = tuple(r[i:i + n]) if n else r[i]
        i += max(n, 1)
    return out


def shader_constants(lc: LightConstants) -> dict:
    """The shader constants as the constant registers hold them (rounded to the shader precision)."""
    f = lc.features
    return _rounded_values(lc.values, f.precision, f.rounding)


_WHITE = np.ones((1, 1, 3), np.float32)
_GREY = np.full((1, 1), 0.5, np.float32)
_NO_SHADOW = np.full((1, 1), 3.0e38, np.float32)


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
    for k, v in shader_constants(lc).items():
        setattr(p, k, _wp_value(v))
    interp = {k: v for k, v in lc.interp.items() if not isinstance(v, int)}
    for k, v in lc.interp.items():
        if isinstance(v, int):
            setattr(p, k, v)
    for k, v in _rounded_values(interp, "fp32", "nearest").items():  # the interpolators: fp32
        setattr(p, k, _wp_value(v))
    tex = lc.textures
    p.cookie = _upload(tex["cookie"], wp.vec3, device, cache)
    p.noise = _upload(tex["noise"], float, device, cache)
    sm = tex["shadow"]
    if isinstance(sm, wp.array):
        p.shadow = sm.reshape((sm.shape[0] * sm.shape[1], sm.shape[2])) if sm.ndim == 3 else sm
    elif sm is _NO_SHADOW:
        p.shadow = _upload(sm, float, device, cache)
    else:
        sm = np.asarray(sm, np.float32)
        p.shadow = wp.array(sm.reshape(-1, sm.shape[-1]), dtype=float, device=device)
    bounds = tex.get("shadow_bounds")
    if bounds is None:
        p.shadow_bounds = _kept(("no bounds", str(device)), cache,
                                lambda: wp.zeros((1, 1), dtype=wp.uint32, device=device))
    else:
        p.shadow_bounds = bounds if bounds.device == wp.get_device(device) else bounds.to(device)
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


# --------------------------------------------------------------------------------------------------
# the shading function, specialized by features
# --------------------------------------------------------------------------------------------------

_FUNCS: dict = {}


def light_function(F: Features):
    """``light(P, lp) -> vec3``: colour x attenuation x (shadow/blocker mix) at light-space point P."""
    key = F.key() + codegen_key()
    if key in _FUNCS:
        return _FUNCS[key]
    O = shader_ops(F.precision, F.rounding)
    add, sub, mul, mad, rcp, rsq, pw = O.add, O.sub, O.mul, O.mad, O.rcp, O.rsq, O.pow
    ex2, lg2, mn, mx, sat, cmp, lrp, frc, dp3 = O.ex2, O.lg2, O.mn, O.mx, O.sat, O.cmp, O.lrp, O.frc, O.dp3
    R, r3, mul3, scl3, lrp3 = O.round, O.r3, O.mul3, O.scl3, O.lrp3
    full = F.full
    nblk = len(F.blockers)
    blk_rounded = {"rounded": 1, "square": 0, "mixed": -1}[F.blocker_shape]
    # a compile-time constant, so that the render kernel's own r2 = max(P.P, tiny) and its rsq are
    # recognised as this one and computed once
    tiny = LIMITS[F.precision]["tiny"]
    exact_addressing = F.precision == "fp32" and not full

    @wp.func(inline=True)
    def smooth(t: float):
        # t in [0, 1] already saturated: t^2 (3 - 2t)
        return mul(mul(t, t), mad(t, -2.0, 3.0))

    @wp.func(inline=True)
    def clip_rounded(x: float, y: float, inv_axes: wp.vec4, expo: wp.vec2, k: wp.vec2, tiny: float, eps: float):
        ui = mul(x, inv_axes[0])
        vi = mul(y, inv_axes[1])
        uo = mul(x, inv_axes[2])
        vo = mul(y, inv_axes[3])
        mi = mx(mx(ui, vi), tiny)
        mo = mx(mx(uo, vo), tiny)
        # max(u, v) <= rho <= 2^(1/n) max(u, v): clearly inside the inner shape (clip exactly 0) or
        # outside the outer one (exactly 1) needs no powers; k holds the bounds with a margin far
        # above the rounding error, so the skipped path would give the same value
        if mi * k[0] < 1.0:
            return 0.0
        if mo * k[1] > 1.0:
            return 1.0
        wi = mul(mn(ui, vi), rcp(mi))
        wo = mul(mn(uo, vo), rcp(mo))
        rho_i = mul(mi, pw(add(pw(wi, expo[0]), 1.0), expo[1]))
        rho_o = mul(mo, pw(add(pw(wo, expo[0]), 1.0), expo[1]))
        num = mul(rho_o, sub(rho_i, 1.0))
        den = mx(sub(rho_i, rho_o), eps)
        return smooth(sat(mul(num, rcp(den))))

    @wp.func(inline=True)
    def keep_square(x: float, y: float, sq: wp.vec4):
        # 1 - clip of the square case: (1 - smoothstep(a, A, x)) (1 - smoothstep(b, B, y))
        sx = smooth(sat(mad(x, sq[0], sq[1])))
        sy = smooth(sat(mad(y, sq[2], sq[3])))
        return mul(sub(1.0, sx), sub(1.0, sy))

    @wp.func(inline=True)
    def shadow_tap(lp: LightParams, face: int, u: float, v: float, dref: float):
        # one point-sampled texld (clamp addressing) and the depth compare; an omni light's faces
        # are one atlas of six stacked faces, addressed by v' = (v + face) / 6 as the shader does
        n = lp.sm_res
        i = wp.clamp(int(wp.floor(fclamp(u, -1.0, 2.0) * float(n))), 0, n - 1)
        rows = n
        vv = v
        if face >= 0:
            rows = 6 * n
            vv = mul(add(v, float(face)), lp.sm_six)
        j = wp.clamp(int(wp.floor(fclamp(vv, -1.0, 2.0) * float(rows))), 0, rows - 1)
        st = R(fetch(lp.shadow, j, i))
        return cmp(sub(st, dref), 1.0, 0.0)

    @wp.func(inline=True)
    def shadow_texel(lp: LightParams, face: int, i: int, j: int, dref: float):
        # shadow_tap's texel by its integer index: clamp addressing, an omni face's rows
        n = lp.sm_res
        row = wp.clamp(j, 0, n - 1)
        if face >= 0:
            row = row + face * n
        return cmp(sub(fetch(lp.shadow, row, wp.clamp(i, 0, n - 1)), dref), 1.0, 0.0)

    @wp.func(inline=True)
    def shadow_pcf(lp: LightParams, face: int, X: float, Y: float, dref: float, omni: int, nearest: int):
        # 2x2 percentage-closer filter at texel-space (X, Y) (texel centres on integers)
        fx = frc(X)
        fy = frc(Y)
        if wp.static(exact_addressing):
            # unrounded, the texture coordinates the shader forms, (floor(X) + 1/2) / res, address
            # texel floor(X) exactly (a margin of half a texel against an error of ~res ulps), so
            # the texel indices are taken directly; clamping X first keeps the int conversion
            # defined and gives the taps that clamp addressing gives
            lim = float(3 * lp.sm_res)
            ix = int(wp.floor(fclamp(X, -lim, lim)))
            iy = int(wp.floor(fclamp(Y, -lim, lim)))
            n = lp.sm_res
            if wp.static(F.footprint_bounds) and ix >= 0 and iy >= 0 and ix < n and iy < n:
                # Away from a shadow's edge the four taps agree: the reference depth on one side
                # of their min and max decides all four compares (subtraction is monotonic), and
                # the filter of four equal values is that value, exactly
                shift = int(wp.static(bounds_shift(F)))
                row = iy >> shift
                if face >= 0:
                    row = row + face * ((n + wp.static(bounds_block(F) - 1)) >> shift)
                b = unpack_bounds(fetch(lp.shadow_bounds, row, ix >> shift))
                if sub(b[0], dref) >= 0.0:
                    return 1.0
                if sub(b[1], dref) < 0.0:
                    return 0.0
            if nearest != 0:
                fx = cmp(sub(fx, 0.5), 1.0, 0.0)
                fy = cmp(sub(fy, 0.5), 1.0, 0.0)
            e00 = shadow_texel(lp, face, ix, iy, dref)
            e10 = shadow_texel(lp, face, ix + 1, iy, dref)
            e01 = shadow_texel(lp, face, ix, iy + 1, dref)
            e11 = shadow_texel(lp, face, ix + 1, iy + 1, dref)
            return lrp(fy, lrp(fx, e11, e01), lrp(fx, e10, e00))
        u0 = mad(sub(X, fx), lp.sm_k[0], lp.sm_k[1])
        v0 = mad(sub(Y, fy), lp.sm_k[0], lp.sm_k[1])
        u1 = add(u0, lp.sm_k[0])
        v1 = add(v0, lp.sm_k[0])
        if omni != 0:  # keep the taps inside the cube face (the faces share one atlas)
            u0 = mn(mx(u0, lp.sm_k[1]), lp.sm_k[2])
            v0 = mn(mx(v0, lp.sm_k[1]), lp.sm_k[2])
            u1 = mn(mx(u1, lp.sm_k[1]), lp.sm_k[2])
            v1 = mn(mx(v1, lp.sm_k[1]), lp.sm_k[2])
        if nearest != 0:  # the nearest texel is the bilinear footprint with snapped weights
            fx = cmp(sub(fx, 0.5), 1.0, 0.0)
            fy = cmp(sub(fy, 0.5), 1.0, 0.0)
        l00 = shadow_tap(lp, face, u0, v0, dref)
        l10 = shadow_tap(lp, face, u1, v0, dref)
        l01 = shadow_tap(lp, face, u0, v1, dref)
        l11 = shadow_tap(lp, face, u1, v1, dref)
        top = lrp(fx, l10, l00)
        bot = lrp(fx, l11, l01)
        return lrp(fy, bot, top)

    @wp.func(inline=True)
    def cube_coords(lp: LightParams, P: wp.vec3):
        # the cube face and its texel-space coordinates, chosen with cmp as a ps_2_0 shader must
        # (a CPU kernel branches on the same conditions)
        ax = wp.abs(P[0])
        ay = wp.abs(P[1])
        az = wp.abs(P[2])
        sc = float(0.0)
        tc = -P[1]
        ma = float(0.0)
        face = float(0.0)
        if wp.static(not F.cpu):
            kx = mn(sub(ax, ay), sub(ax, az))  # >= 0: x is the major axis
            kyz = sub(ay, az)  # >= 0: y rather than z
            sc = cmp(kyz, P[0], cmp(P[2], P[0], -P[0]))
            tc = cmp(kyz, cmp(P[1], P[2], -P[2]), -P[1])
            ma = cmp(kyz, ay, az)
            face = cmp(kyz, cmp(P[1], 2.0, 3.0), cmp(P[2], 4.0, 5.0))
            sc = cmp(kx, cmp(P[0], -P[2], P[2]), sc)
            tc = cmp(kx, -P[1], tc)
            ma = cmp(kx, ax, ma)
            face = cmp(kx, cmp(P[0], 0.0, 1.0), face)
        else:
            # on a CPU the same cmp conditions, min(ax - ay, ax - az) >= 0 for x and ay - az >= 0
            # for y, taken as branches: one case's selects instead of all three's (9% off
            # lantern_omni; a GPU's warps would diverge at the faces' edges)
            if sub(ax, ay) >= 0.0 and sub(ax, az) >= 0.0:
                sc = cmp(P[0], -P[2], P[2])
                ma = ax
                face = cmp(P[0], 0.0, 1.0)
            elif sub(ay, az) >= 0.0:
                sc = P[0]
                tc = cmp(P[1], P[2], -P[2])
                ma = ay
                face = cmp(P[1], 2.0, 3.0)
            else:
                sc = cmp(P[2], P[0], -P[0])
                ma = az
                face = cmp(P[2], 4.0, 5.0)
        ima = rcp(mx(ma, lp.tiny))
        X = mad(mul(sc, ima), lp.sm_k[3], lp.sm_c)
        Y = mad(mul(tc, ima), lp.sm_k[3], lp.sm_c)
        return wp.vec3(X, Y, face)

    @wp.func(inline=True)
    def shadow_coords(lp: LightParams, P: wp.vec3, omni: int, parallel: int, shader_divide: int):
        # (X, Y, face) in texel space: from the cube face selection (omni, face 0-5), else from the
        # interpolator (face -1), a radial spot's projective divide done by the shader (rounded,
        # as the filtering shader must) or by the texture unit (texldp: fp32)
        if omni != 0:
            return cube_coords(lp, P)
        tx = lp.sm_tex[0] * P[0] + lp.sm_tex[1] * P[2]
        ty = lp.sm_tex[2] * P[1] + lp.sm_tex[3] * P[2]
        if parallel != 0:
            return wp.vec3(tx + lp.sm_par[0], ty + lp.sm_par[1], -1.0)
        if shader_divide != 0:
            w = rcp(mx(P[2], lp.tiny))
            return wp.vec3(mul(tx, w), mul(ty, w), -1.0)
        iz = 1.0 / wp.max(P[2], 1.0e-30)
        return wp.vec3(tx * iz, ty * iz, -1.0)

    @wp.func(inline=True)
    def shadow_lookup(lp: LightParams, P: wp.vec3, d: float, omni: int, parallel: int, nearest: int):
        dref = mad(d, lp.shadow_ref[0], lp.shadow_ref[1])
        c = shadow_coords(lp, P, omni, parallel, 1)
        return shadow_pcf(lp, int(c[2]), c[0], c[1], dref, omni, nearest)

    @wp.func(inline=True)
    def shadow_nearest_lookup(lp: LightParams, P: wp.vec3, d: float, omni: int, parallel: int):
        # one texld at the nearest texel
        dref = mad(d, lp.shadow_ref[0], lp.shadow_ref[1])
        c = shadow_coords(lp, P, omni, parallel, 0)
        if omni != 0:  # the shader computes the face's texture coordinates
            return shadow_tap(lp, int(c[2]), mad(c[0], lp.sm_k[0], lp.sm_k[1]), mad(c[1], lp.sm_k[0], lp.sm_k[1]),
                              dref)
        inv = 1.0 / float(lp.sm_res)
        return shadow_tap(lp, -1, (wp.floor(c[0] + 0.5) + 0.5) * inv, (wp.floor(c[1] + 0.5) + 0.5) * inv, dref)

    @wp.func(inline=True)
    def blocker_factor(b: BlockerParams, P: wp.vec3, lp: LightParams, parallel: int, rounded: int):
        pb1 = b.rot * P + b.org
        pb2 = b.src
        if parallel != 0:
            pb2 = b.rot * wp.vec3(P[0], P[1], 0.0) + b.org
        z1 = pb1[2]
        z2 = pb2[2]
        vx = sub(pb1[0], pb2[0])
        vy = sub(pb1[1], pb2[1])
        vz = sub(z1, z2)
        vz = cmp(sub(wp.abs(vz), lp.tiny), vz, lp.tiny)
        k = mul(z1, rcp(vz))
        px = wp.abs(mad(-vx, k, pb1[0]))
        py = wp.abs(mad(-vy, k, pb1[1]))
        c = float(0.0)
        if rounded != 0:
            c = clip_rounded(px, py, b.inv_axes, b.expo, b.clip_k, lp.tiny, lp.eps)
        else:
            c = sub(1.0, keep_square(px, py, b.sq))
        return cmp(mul(z1, z2), 1.0, c)

    @wp.func(inline=True)
    def light(P: wp.vec3, lp: LightParams):
        omni = int(wp.static(1 if F.omni else 0))
        parallel = int(wp.static(1 if F.parallel else 0))
        if wp.static(full):
            omni = lp.omni
            parallel = lp.parallel
        spot = 1 - omni
        need_r2 = wp.static(full or F.omni or F.falloff or F.beam)
        r2 = float(1.0)
        if wp.static(need_r2):
            r2 = mx(dp3(P, P), wp.static(tiny))
        z = mx(P[2], lp.tiny)

        # 1. depth window (both smoothsteps at once in the listing)
        d = P[2]
        if wp.static(full or F.omni):
            if omni != 0:
                d = mul(r2, rsq(r2))
        xn = mad(d, lp.win[0], lp.win[1])
        xf = mad(d, lp.win[2], lp.win[3])
        tn = float(1.0)
        tf = float(0.0)
        if wp.static(F.cpu):
            # smooth(sat(x)) is exactly 1 for x >= 1 and 0 for x <= 0 (in every precision), where
            # most of a light's volume lies: on a CPU those skip the polynomial (7% off
            # lantern_omni; a GPU's warps would diverge at the window's ends)
            if xn < 1.0:
                tn = smooth(sat(xn))
            if xf > 0.0:
                tf = smooth(sat(xf))
        else:
            tn = smooth(sat(xn))
            tf = smooth(sat(xf))
        atten = mad(-tn, tf, tn)
        # Early exits below skip work whose result is known exactly: a zero attenuation or a fully
        # occluded point (with a black shadow colour) gives 0 whatever follows, so the image is the
        # one the branch-free listing computes. The order of independent pieces changes no value.
        if atten == 0.0:
            return wp.vec3(0.0)

        # 8. shadows and blockers -> unoccluded fraction (first: shadowed points skip the rest)
        unocc = float(1.0)
        if wp.static(F.occlusion):
            if wp.static(full):
                if lp.shadow_on != 0:
                    unocc = shadow_lookup(lp, P, d, omni, parallel, lp.shadow_nearest)
                for bi in range(lp.nblockers):
                    if unocc != 0.0:
                        b = lp.blockers[bi]
                        unocc = mul(unocc, blocker_factor(b, P, lp, parallel, b.rounded))
            else:
                if wp.static(F.shadow == "bilinear"):
                    unocc = shadow_lookup(lp, P, d, omni, parallel, 0)
                if wp.static(F.shadow == "nearest"):
                    unocc = shadow_nearest_lookup(lp, P, d, omni, parallel)
                for bi in range(wp.static(nblk)):
                    if unocc != 0.0:
                        b = lp.blockers[bi]
                        shape = int(wp.static(blk_rounded))
                        if wp.static(blk_rounded < 0):
                            shape = b.rounded
                        unocc = mul(unocc, blocker_factor(b, P, lp, parallel, shape))
            if unocc == 0.0 and lp.shadow_black != 0:
                return wp.vec3(0.0)

        # 4-5. cross-section
        if wp.static(full or not F.omni):
            if spot != 0:
                qx = P[0]
                qy = P[1]
                if parallel != 0:
                    if wp.static(full or F.shear):
                        qx = mad(P[2], -lp.shear[0], P[0])
                        qy = mad(P[2], -lp.shear[1], P[1])
                else:
                    iz = rcp(z)
                    if wp.static(full or F.shear):
                        qx = mad(P[0], iz, -lp.shear[0])
                        qy = mad(P[1], iz, -lp.shear[1])
                    else:
                        qx = mul(P[0], iz)
                        qy = mul(P[1], iz)
                x = wp.abs(qx)
                y = wp.abs(qy)
                if wp.static(full):
                    keep_r = float(0.0)
                    keep_s = float(0.0)
                    if lp.rounded != 0:
                        keep_r = sub(1.0, clip_rounded(x, y, lp.inv_axes, lp.expo, lp.clip_k, lp.tiny, lp.eps))
                    else:
                        keep_s = keep_square(x, y, lp.sq)
                    atten = mul(atten, wp.where(lp.rounded != 0, keep_r, keep_s))
                elif wp.static(F.rounded):
                    atten = mul(atten, sub(1.0, clip_rounded(x, y, lp.inv_axes, lp.expo, lp.clip_k, lp.tiny, lp.eps)))
                else:
                    atten = mul(atten, keep_square(x, y, lp.sq))
                if atten == 0.0:
                    return wp.vec3(0.0)

        # 2. distance falloff, in log2 form (the far side of an integer exponent in fp32: a product)
        if wp.static(full or F.falloff):
            rr = r2
            if wp.static(full or F.parallel):
                if parallel != 0:
                    rr = mul(z, z)
            power = int(wp.static(F.falloff_power))
            if wp.static(full):
                power = lp.fall_power
            f = float(0.0)
            if power > 0 and rr >= lp.fall_pow[0]:
                q = mul(lp.fall_pow[0], rcp(rr))
                f = q
                if power == 1:
                    f = mul(lp.fall_pow[1], rsq(rr))
                elif power == 3:
                    f = mul(q, mul(lp.fall_pow[1], rsq(rr)))
                elif power == 4:
                    f = mul(q, q)
            else:
                l = lg2(rr)
                # the listing computes both branches and selects (cmp); evaluating only the selected
                # one gives the same value
                if sub(l, lp.fall_split) >= 0.0:
                    f = ex2(mad(l, lp.fall_far[0], lp.fall_far[1]))
                else:
                    f = ex2(mad(ex2(mad(l, lp.fall_near[0], lp.fall_near[1])), lp.fall_near[2], lp.fall_near[3]))
            atten = mul(atten, f)

        # 3. beam distribution
        if wp.static(full or F.beam):
            if spot != 0 and parallel == 0:
                atten = mul(atten, pw(mul(z, rsq(r2)), lp.beam))

        # 6. cookie (projective texture: coordinates from the interpolators)
        lcol = lp.color
        if wp.static(full or F.cookie):
            if spot != 0:
                cs = P[0] * lp.cookie_scale[0]
                ct = P[1] * lp.cookie_scale[1]
                if parallel == 0:
                    izt = 1.0 / wp.max(P[2], 1.0e-30)
                    cs = cs * izt
                    ct = ct * izt
                slide = r3(sample_bilinear(lp.cookie, 0.5 + cs + lp.cookie_offset[0], 0.5 - ct + lp.cookie_offset[1],
                                      lp.cookie_wrap))
                lcol = mul3(lcol, slide)

        # 7. noise (z zeroed: projected along the light's axis)
        if wp.static(full or F.noise):
            nu = P[0] * lp.noise_scale + lp.noise_offset[0]
            nv = P[1] * lp.noise_scale + lp.noise_offset[1]
            nval = R(sample_bilinear(lp.noise, nu, nv, 2))
            nf = smooth(sat(mad(nval, lp.noise_mad[0], lp.noise_mad[1])))
            if wp.static(full):
                nf = wp.where(lp.noise_on != 0, nf, 1.0)
            atten = mul(atten, nf)

        if wp.static(F.occlusion):
            lcol = lrp3(unocc, lcol, lp.shadowcolor)

        # 9. intensity (folded into the colours on the host) x attenuation
        return scl3(lcol, atten)

    _FUNCS[key] = light
    return light


# --------------------------------------------------------------------------------------------------
# evaluate(): the render kernels' light model on arbitrary light-space points
# --------------------------------------------------------------------------------------------------

_EVAL_KERNELS: dict = {}


def _eval_kernel(F: Features):
    key = F.key() + codegen_key()
    if key not in _EVAL_KERNELS:
        light = light_function(F)

        @wp.kernel(enable_backward=False, module="unique", module_options={"fuse_fp": False})
        def eval_light(points: wp.array(dtype=wp.vec3), lp: LightParams, out: wp.array(dtype=wp.vec3)):
            i = wp.tid()
            out[i] = light(points[i], lp)

        _EVAL_KERNELS[key] = eval_light
    return _EVAL_KERNELS[key]


def evaluate(light: Uberlight, points, precision: str = "fp32", rounding: str = "nearest",
             device: str = "cpu", full: bool = False) -> np.ndarray:
    """Light colour x attenuation at (N, 3) light-space points, as the render kernels compute it.

    No shadow map is involved (blockers, cookie and noise are). ``full=True`` runs the kernel with
    every feature compiled in and switched at run time instead of the specialized one.
    """
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3))
    F = features_of(light, precision, rounding, shadow=False, full=full, cpu=wp.get_device(device).is_cpu)
    lc = light_constants(light, F)
    params = to_params(light, lc, device)
    params.shadow_on = 0
    pa = wp.array(pts, dtype=wp.vec3, device=device)
    out = wp.empty(len(pts), dtype=wp.vec3, device=device)
    wp.launch(_eval_kernel(F), dim=len(pts), inputs=[pa, params, out], device=device)
    return out.numpy().astype(np.float32)


def compiled_source(kernel) -> str:
    """The C++ Warp generated for a kernel that has run on the CPU (to check what a variant contains)."""
    import glob
    import os

    pattern = os.path.join(wp.config.kernel_cache_dir, f"wp_{kernel.module.name}_*", "*.cpp")
    files = sorted(glob.glob(pattern), key=os.path.getmtime)
    if not files:
        raise FileNotFoundError(f"no generated source for {kernel.module.name}; launch it on the CPU first")
    with open(files[-1]) as fh:
        return fh.read()
