"""The Überlight in float64, transcribed from the classic formulas (docs/model.md), with the
limits fogvol documents where they break; nothing here calls the Warp kernels."""

from __future__ import annotations

import math

import numpy as np

from ..constants import SQUARE_ROUNDNESS
from ..light import Uberlight
from ..images import load_cookie
from ..textures import NOISE_PERIOD, bilinear_numpy, noise_texture


def smoothstep(e0, e1, x):
    """Classic smoothstep; equal edges are a step (0 at and below the edge, 1 above)."""
    x = np.asarray(x, dtype=np.float64)
    e0 = np.broadcast_to(np.asarray(e0, dtype=np.float64), x.shape)
    e1 = np.broadcast_to(np.asarray(e1, dtype=np.float64), x.shape)
    w = e1 - e0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.where(w > 0, (x - e0) / np.where(w > 0, w, 1.0), 0.0), 0.0, 1.0)
    s = t * t * (3.0 - 2.0 * t)
    return np.where(w > 0, s, (x > e0).astype(np.float64))


def clip_superellipse(qx, qy, a, b, A, B, roundness):
    """0 inside the inner superellipse, 1 outside the outer, smooth between (Gritz's shader)."""
    x = np.abs(np.asarray(qx, dtype=np.float64))
    y = np.abs(np.asarray(qy, dtype=np.float64))
    if roundness < SQUARE_ROUNDNESS:
        return 1.0 - (1.0 - smoothstep(a, A, x)) * (1.0 - smoothstep(b, B, y))
    n = 2.0 / roundness
    # q = a b ((b x)^n + (a y)^n)^(-1/n), evaluated through logs so that large n cannot overflow
    with np.errstate(divide="ignore"):
        lq = np.logaddexp(n * np.log(b * x), n * np.log(a * y))
        lr = np.logaddexp(n * np.log(B * x), n * np.log(A * y))
        q = np.exp(np.log(a * b) - lq / n)
        r = np.exp(np.log(A * B) - lr / n)
    centre = (x == 0) & (y == 0)
    q = np.where(centre, np.inf, q)
    r = np.where(centre, np.inf, r)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(r > q, (1.0 - q) / (r - q), np.where(1.0 >= r, 1.0, 0.0))
    t = np.where(centre, 0.0, np.clip(np.nan_to_num(t, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0))
    return t * t * (3.0 - 2.0 * t)


class Textures:
    """The light's textures as numpy data (cookie, noise) plus its shadow map, if any."""

    def __init__(self, light: Uberlight, shadow_map=None):
        self.cookie = None
        if light.cookie is not None:
            self.cookie = light.cookie if isinstance(light.cookie, np.ndarray) else load_cookie(light.cookie)
        self.noise = _noise() if light.noiseamp > 0 else None
        self.shadow = shadow_map


_NOISE = []


def _noise():
    if not _NOISE:
        _NOISE.append(noise_texture())
    return _NOISE[0]


def light_f64(light: Uberlight, P: np.ndarray, tex: Textures | None = None) -> np.ndarray:
    """Überlight colour x attenuation at light-space points P (N, 3), float64, shadow map included."""
    P = np.asarray(P, dtype=np.float64)
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    length = np.sqrt(x * x + y * y + z * z)
    spot = light.type == "spot"
    d = z if spot else length
    atten = smoothstep(light.cuton - light.nearedge, light.cuton, d) * (
        1.0 - smoothstep(light.cutoff, light.cutoff + light.faredge, d))
    if spot:
        atten = np.where(z > 0, atten, 0.0)
    if light.falloff != 0:
        r = np.maximum(z, 0.0) if light.parallelrays else length
        fd = light.falloffdist
        with np.errstate(divide="ignore"):
            far = np.where(r > 0, (fd / np.where(r > 0, r, 1.0)) ** light.falloff, 1.0)
        M = light.maxintensity / light.intensity if light.intensity > light.maxintensity * 2.0**-60 else 2.0**60
        M = min(max(M, 1.0), 2.0**60) if light.intensity > 0 else 1.0  # as the shader's (docs/model.md)
        s = math.log(1.0 / M)
        if abs(s) < 1e-6:
            near = np.ones_like(r)
        else:
            beta = -light.falloff / s
            with np.errstate(divide="ignore", over="ignore"):
                u = r / fd if fd > 0 else np.zeros_like(r)
                near = M * np.exp(s * np.power(u, beta))
        atten = atten * np.where(r > fd, far, near)
    if spot and not light.parallelrays and light.beamdistribution > 0:
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.where(length > 0, z / np.where(length > 0, length, 1.0), 0.0)
        atten = atten * np.power(np.maximum(c, 0.0), light.beamdistribution)
    zz = np.where(z > 0, z, 1.0)
    if spot:
        if light.parallelrays:
            qx, qy = x - light.shearx * z, y - light.sheary * z
        else:
            qx, qy = x / zz - light.shearx, y / zz - light.sheary
        atten = atten * (1.0 - clip_superellipse(qx, qy, light.width, light.height, light.outer_width,
                                                 light.outer_height, light.roundness))
    color = np.broadcast_to(np.asarray(light.color, dtype=np.float64), P.shape).copy()
    if spot and tex is not None and tex.cookie is not None:
        cs = x / light.outer_width
        ct = y / light.outer_height
        if not light.parallelrays:
            cs, ct = cs / zz, ct / zz
        color = color * bilinear_numpy(tex.cookie, 0.5 + 0.5 * cs + light.cookieoffset[0],
                                       0.5 - 0.5 * ct + light.cookieoffset[1], light.cookiewrap == "wrap")
    if light.noiseamp > 0 and tex is not None and tex.noise is not None:
        k = light.noisefreq / NOISE_PERIOD
        n = bilinear_numpy(tex.noise, k * (x + light.noiseoffset[0]), k * (y + light.noiseoffset[1]), True)
        atten = atten * smoothstep(0.0, 1.0, 0.5 + light.noiseamp * (n - 0.5))
    unocc = np.ones(len(P))
    if tex is not None and tex.shadow is not None:
        unocc = unocc * tex.shadow.lookup(P, d)
    for blk in light.blockers:
        unocc = unocc * blocker_f64(light, blk, P)
    if light.blockers or (tex is not None and tex.shadow is not None):
        sc = np.asarray(light.shadowcolor, dtype=np.float64)
        color = sc + (color - sc) * unocc[:, None]
    return light.intensity * atten[:, None] * color


def blocker_f64(light: Uberlight, blk, P):
    m = np.linalg.inv(blk.to_world) @ light.to_world
    pb1 = P @ m[:3, :3].T + m[:3, 3]
    if light.parallelrays:
        flat = P.copy()
        flat[:, 2] = 0.0
        pb2 = flat @ m[:3, :3].T + m[:3, 3]
    else:
        pb2 = np.broadcast_to(m[:3, 3], P.shape)
    z1, z2 = pb1[:, 2], pb2[:, 2]
    straddle = z1 * z2 < 0
    v = pb1 - pb2
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(straddle, z1 / np.where(straddle, v[:, 2], 1.0), 0.0)
    pp = pb1 - v * k[:, None]
    c = clip_superellipse(pp[:, 0], pp[:, 1], blk.width, blk.height, blk.width + blk.wedge,
                          blk.height + blk.hedge, blk.roundness)
    return np.where(straddle, c, 1.0)
