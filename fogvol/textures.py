"""Textures the light projects: cookies (slides) and the tileable noise, plus their bilinear sampling.

Texture space: u grows to the right, v grows downwards (row 0 is the top of the slide), texel
centres at (i + 0.5) / size. Filtering happens "in the texture unit": in fp32, whatever the shader
precision; the shader rounds the fetched value.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import warp as wp

from .images import load_cookie  # noqa: F401 (slides are read there; kept importable here)

NOISE_PERIOD = 16  # lattice cells per tile of the noise texture
NOISE_TEXELS = 256  # texels per tile side (a power of two: sampled with wrap 2)
NOISE_SEED = 2003  # the seed talk's year: the texture is the same on every run and machine

_COORD_LIMIT = wp.constant(1.0e6)  # keeps float -> int conversion defined for wild coordinates


# A texel by its row and column, which the caller keeps in range (clamped or wrapped): Warp's own
# indexing also accepts negative indices (a test and an add per dimension) and forms the offset in
# 64-bit products of sign-extended ints, about twelve GPU instructions per 2-D fetch; a 32-bit
# unsigned byte offset takes three (every array here is far below 4 GiB). The plane kernels fetch
# up to twelve texels and two plane bounds per fragment.
_FETCH_2D = """
const unsigned off = (unsigned)j * (unsigned)a.strides[0] + (unsigned)i * (unsigned)a.strides[1];
return *reinterpret_cast<decltype(a.data)>(reinterpret_cast<char*>(a.data) + off);
"""
_FETCH_1D = """
return *reinterpret_cast<decltype(a.data)>(reinterpret_cast<char*>(a.data) + (unsigned)i * (unsigned)a.strides[0]);
"""


@wp.func_native(_FETCH_2D)
def fetch(a: wp.array2d(dtype=float), j: int, i: int) -> float: ...


@wp.func_native(_FETCH_2D)
def fetch(a: wp.array2d(dtype=wp.vec3), j: int, i: int) -> wp.vec3: ...  # noqa: F811 (an overload)


@wp.func_native(_FETCH_2D)
def fetch(a: wp.array2d(dtype=wp.vec2), j: int, i: int) -> wp.vec2: ...  # noqa: F811


@wp.func_native(_FETCH_2D)
def fetch(a: wp.array2d(dtype=wp.uint32), j: int, i: int) -> wp.uint32: ...  # noqa: F811


@wp.func_native(_FETCH_1D)
def fetch(a: wp.array(dtype=float), i: int) -> float: ...  # noqa: F811


@wp.func(inline=True)
def texel_pair(i: int, n: int, wrap: int):
    # the indices of texels i and i + 1: clamped to the edge (wrap 0) or wrapped, by one integer
    # remainder for both (wrap 1: a long sequence on a GPU, a division on a CPU) or, for a size
    # that is a power of two, by a mask (wrap 2), which is the remainder of a negative i too. A
    # caller's literal wrap leaves only its own case in the inlined code.
    if wrap != 0:
        r = int(0)
        if wrap == 2:
            r = i & (n - 1)
        else:
            r = i % n
            if r < 0:
                r = r + n
        r1 = r + 1
        if r1 == n:
            r1 = 0
        return wp.vec2i(r, r1)
    return wp.vec2i(wp.clamp(i, 0, n - 1), wp.clamp(i + 1, 0, n - 1))


@wp.func(inline=True)
def texel_coord(u: float, n: int):
    return wp.clamp(u, -_COORD_LIMIT, _COORD_LIMIT) * float(n) - 0.5


@wp.func(inline=True)
def sample_bilinear(tex: wp.array2d(dtype=Any), u: float, v: float, wrap: int):
    h = tex.shape[0]
    w = tex.shape[1]
    x = texel_coord(u, w)
    y = texel_coord(v, h)
    x0 = wp.floor(x)
    y0 = wp.floor(y)
    fx = x - x0
    fy = y - y0
    ii = texel_pair(int(x0), w, wrap)
    jj = texel_pair(int(y0), h, wrap)
    i0 = ii[0]
    i1 = ii[1]
    j0 = jj[0]
    j1 = jj[1]
    t00 = fetch(tex, j0, i0)
    t10 = fetch(tex, j0, i1)
    t01 = fetch(tex, j1, i0)
    t11 = fetch(tex, j1, i1)
    top = t00 + fx * (t10 - t00)
    bot = t01 + fx * (t11 - t01)
    return top + fy * (bot - top)


# --------------------------------------------------------------------------------------------------
# numpy twins (for the reference integrator, the ps_2_0 interpreter and tests)
# --------------------------------------------------------------------------------------------------

def bilinear_numpy(tex: np.ndarray, u, v, wrap: bool) -> np.ndarray:
    """Bilinear lookup of an (H, W) or (H, W, C) array at texture coordinates u, v (float64)."""
    h, w = tex.shape[:2]
    u = np.clip(np.asarray(u, dtype=np.float64), -1e6, 1e6)
    v = np.clip(np.asarray(v, dtype=np.float64), -1e6, 1e6)
    x = u * w - 0.5
    y = v * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)

    def idx(i, n):
        return np.mod(i, n) if wrap else np.clip(i, 0, n - 1)

    i0, i1, j0, j1 = idx(x0, w), idx(x0 + 1, w), idx(y0, h), idx(y0 + 1, h)
    t = tex.astype(np.float64)
    if t.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    top = t[j0, i0] + fx * (t[j0, i1] - t[j0, i0])
    bot = t[j1, i0] + fx * (t[j1, i1] - t[j1, i0])
    return top + fy * (bot - top)


def noise_texture(period: int = NOISE_PERIOD, texels: int = NOISE_TEXELS, seed: int = NOISE_SEED) -> np.ndarray:
    """Tileable 2-D gradient (Perlin) noise in [0, 1], mean 0.5, as float32 (texels, texels).

    One lattice cell spans texels / period texels; the shader divides its coordinates by ``period``
    so that noise(freq * x) has one cell per 1 / freq, like RenderMan's noise().
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    angle = rng.uniform(0.0, 2.0 * np.pi, size=(period, period))
    grad = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    c = (np.arange(texels) + 0.5) * period / texels
    X, Y = np.meshgrid(c, c)  # X along columns (u), Y along rows (v)
    xi, yi = np.floor(X).astype(int), np.floor(Y).astype(int)
    fx, fy = X - xi, Y - yi

    def dot_grad(ox, oy):
        g = grad[(yi + oy) % period, (xi + ox) % period]
        return g[..., 0] * (fx - ox) + g[..., 1] * (fy - oy)

    def fade(t):
        return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)

    sx, sy = fade(fx), fade(fy)
    n0 = dot_grad(0, 0) + sx * (dot_grad(1, 0) - dot_grad(0, 0))
    n1 = dot_grad(0, 1) + sx * (dot_grad(1, 1) - dot_grad(0, 1))
    n = n0 + sy * (n1 - n0)  # in about [-0.7, 0.7]
    n = 0.5 + n / (2.0 * np.sqrt(0.5))
    return np.clip(n, 0.0, 1.0).astype(np.float32)
