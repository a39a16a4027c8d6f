"""Host-side constants of one light for one frame: everything the shader needs that does not vary
per fragment, computed in float64 and rounded as the constant registers would hold it.

Frequency of evaluation follows the seed talk (docs/model.md, "Evaluated once a frame"): reciprocal
smoothstep widths, the two functions of roundness, packed superellipse sizes, logarithms of the
falloff distances and the texture-coordinate transforms are formed here, never per fragment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import LIMITS, LOG2E, NO_HIT, SQUARE_ROUNDNESS
from ..light import Uberlight
from ..precision import round_to
from ..images import load_cookie
from ..textures import NOISE_PERIOD, noise_texture
from .features import Features, falloff_power

def _smooth_coeffs(e0: float, e1: float, big: float, top: float = LIMITS["fp32"]["max"]) -> tuple[float, float]:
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
    # M = maxintensity / intensity in [1, 2^60]: a tiny intensity clamps at M's ceiling (its light
    # is then 0 to every precision anyway), never an infinite M and a log of 0
    M = light.maxintensity / light.intensity if light.intensity > light.maxintensity * 2.0**-60 else 2.0**60
    M = min(max(M, 1.0), 2.0**60) if light.intensity > 0 else 1.0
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
    h, w = cookie_texture(light).shape[:2] if light.cookie is not None else (1, 1)
    return 2 if (h & (h - 1)) == 0 and (w & (w - 1)) == 0 else 1


def light_constants(light: Uberlight, features: Features, shadow_map=None) -> LightConstants:
    lim = LIMITS[features.precision]
    big = lim["big"]
    spot = light.type == "spot"
    # the published ramp smoothstep(cuton - nearedge, cuton, d), whatever the sign of its start (a
    # spot's z <= 0 is cut on its own: Features.behind)
    top = lim["max"]
    win_n = _smooth_coeffs(light.cuton - light.nearedge, light.cuton, big, top)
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
    cookie = cookie_texture(light) if light.cookie is not None else _WHITE
    textures = dict(
        cookie=cookie,
        noise=shared_noise() if light.noiseamp > 0 or features.full else _GREY,
        shadow=(shadow_map.device_depth if shadow_map.depth is None else shadow_map.depth)
        if shadow_map is not None else NO_SHADOW,
        shadow_bounds=shadow_map.bounds(features.bounds_block)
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


def shared_noise() -> np.ndarray:
    if not _NOISE_CACHE:
        _NOISE_CACHE.append(noise_texture())
    return _NOISE_CACHE[0]


def cookie_texture(light: Uberlight) -> np.ndarray:
    """The light's slide as an (H, W, 3) array (read once per file version: fogvol.images)."""
    if isinstance(light.cookie, np.ndarray):
        return light.cookie
    return load_cookie(light.cookie)


def rounded_values(values: dict, precision: str, rounding: str) -> dict:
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
    return rounded_values(lc.values, f.precision, f.rounding)


_WHITE = np.ones((1, 1, 3), np.float32)
_GREY = np.full((1, 1), 0.5, np.float32)
NO_SHADOW = np.full((1, 1), NO_HIT, np.float32)  # the 1x1 map of a light without one
