"""One frame: primary rays (depth buffer), then per light its shadow map and its sampling planes.

For every light the kernel runs over the light's screen scissor only, one thread per pixel. A
pixel's ray is intersected with the light's six clip planes (the clipped plane polygons, seen per
pixel), so the loop visits only the planes whose fragment at this pixel lies inside the light
volume and in front of the depth buffer, back to front:

    C <- S_k w_k + T C,   T = exp(-sigma_t ds),   w = (1 - T) / sigma_t  (slab-exact in-scatter)

with ds the ray length between planes; the last slab in front of a surface ends at the surface.
S_k is the shader's output: Überlight x sigma_s x phase x exp(-sigma_t d_light). Blending is fp32
(the frame buffer); the shader part runs in the scene's precision. Surfaces hit by the same pixel
are lit by the same light function with their normal offset into the shadow map.
"""

from __future__ import annotations

import math
import operator
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from . import planes as PL
from .light import Uberlight
from .precision import codegen_key, fclamp, fma, fmax, round_to, shader_ops
from .scene import Scene
from .shadow import build_shadow_map
from .textures import fetch
from .uberlight import (LIMITS, LightParams, bounds_block, features_of, light_constants, light_function,
                        to_params, Features)

LOG2E = 1.0 / math.log(2.0)
REACH_MARGIN = 0.02  # an omni light's reach past its range, relative (see Renderer._frame)
# CUDA code generation of the plane kernel: a register cap (None: the compiler's choice, 96 for
# fp32) and threads per block, and the threads per SM a small light's chunks of planes aim at.
# bench/gpu_tune.py measures them side by side; on an H100, a cap of 80 registers in
# blocks of 128 ran the 1080p frames 9-12% faster than 96 in blocks of 256, with more warps resident.
# Chunks for 1536 threads per SM ran the 640x360 lights of ~10% and ~40% of the screen 8% and 5%
# faster than 2048 (fewer chunks, each repeating the pixel's set-up); 1024 ran the ~40% one 38% slower.
# Those were measured with an even split. With chunks that follow each row's planes (chunk_rows),
# side by side on an H100 (bench/gpu_tune.py, docs/tune_h100_chunks.json): a chunk of at least 12
# planes (10-14 alike) took the ~10% light at 640x360 from 24 to 22 us, against 8 (its threads
# repeat their pixel's set-up). A target of 2560-3072 threads per SM would split the full-screen
# 640x360 light too (149 to 116 us), but ran the ~10% light at 1080p 5-13% slower; left at 1536.
# The driver reports 64 registers and no local memory for the chunked coverage spot's kernel.
CUDA_MAX_REGISTERS = 80
CUDA_BLOCK_DIM = 128
CHUNK_THREADS_PER_SM = 1536
MIN_CHUNK_PLANES = 12  # a chunk's least planes
MAX_CHUNKS = 32
STRIP = 8  # rows of a CPU launch's strips (see shade_light)


@wp.struct
class View:
    width: int
    height: int
    tx: float
    ty: float
    near: float
    far: float
    # a pixel's ray through the image plane at unit depth: (sx, sy) = (px dsx + sx0, py dsy + sy0),
    # its pixel centre's; a multiply-add where the divisions by the width and height were
    dsx: float
    sx0: float
    dsy: float
    sy0: float
    cam_pos: wp.vec3
    right: wp.vec3
    up: wp.vec3
    fwd: wp.vec3


@wp.func(inline=True)
def image_plane(view: View, px: int, py: int):
    return wp.vec2(fma(float(px), view.dsx, view.sx0), fma(float(py), view.dsy, view.sy0))


@wp.struct
class Split:
    # A launch's index i = row width + x split into (x, row) by a multiplication with a
    # precomputed magic number (Granlund & Montgomery 1994) instead of a division: a GPU divides
    # integers in ~25 instructions, and each of a small light's chunk threads repeats its set-up.
    width: int
    rows: int
    m_width: wp.int64
    s_width: int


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


def chunk_rows(est: np.ndarray, width: int, target: int | None = None, forced: int | None = None):
    """How a light's planes are split over threads, from ``est``, an upper bound of the planes of
    each pixel in each row of its scissor (a pixel's planes: the plane kernel's). Each chunk
    thread takes P of its pixel's planes, the last one the remainder, so a row with more planes
    has more chunks and every thread about as many planes: the heaviest pixels do not set the
    kernel's length (the GPU issues a thread's planes one after another). ``target``: the threads
    to aim at; P is the least (but >= MIN_CHUNK_PLANES) for which the launch stays within it.
    ``forced``: that many chunks for every row instead. Returns (table, row_chunks), the table's
    entries (row, chunk, chunks of the row, P) one per launch row, the last chunks of the rows
    at its end (they hold the remainder and the surface: the shortest threads go last); or None
    for one thread per pixel."""
    est = np.maximum(np.asarray(est, np.int64), 0)
    top = int(est.max(initial=0))
    if forced is not None:
        if forced <= 1:
            return None
        n = np.full(len(est), int(forced))
        per = np.maximum(-(-est // n), 1)
    else:
        n = per = None
        for P in range(MIN_CHUNK_PLANES, top):
            k = np.clip(-(-est // P), 1, MAX_CHUNKS)
            if width * int(k.sum()) <= target:
                n, per = k, np.full(len(est), P)
                break
        if n is None or n.max() <= 1:
            return None
    y = np.repeat(np.arange(len(est)), n)
    c = np.concatenate([np.arange(k) for k in n])
    table = np.stack([y, c, n[y], per[y]], axis=1).astype(np.int32)
    last = table[:, 1] == table[:, 2] - 1
    return np.concatenate([table[~last], table[last]]), n.astype(np.int32)


def planes_in(bounds: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Per row, the planes whose slab [bounds[k], bounds[k+1]] meets [lo, hi] (none where lo > hi):
    every sample a ray in that span can take lies in one of them."""
    n = len(bounds) - 1
    first = np.clip(np.searchsorted(bounds, lo, "left") - 1, 0, n - 1)
    last = np.clip(np.searchsorted(bounds, hi, "right") - 1, 0, n - 1)
    return np.where(lo <= hi, np.maximum(last - first + 1, 0), 0)


@wp.func(inline=True)
def udiv(n: int, m: wp.int64, s: int):
    # n // d for 0 <= n < 2^31, (m, s) = divisor(d)
    return int((wp.int64(n) * m) >> wp.int64(s))


@wp.struct
class LightFrame:
    fog: int  # 0: the light lights surfaces only
    origin: wp.vec3  # camera position in light space
    dir_f: wp.vec3  # light-space ray direction per unit view depth = dir_f + sx dir_x + sy dir_y
    dir_x: wp.vec3
    dir_y: wp.vec3
    to_light: wp.mat33  # world -> light rotation, for normals
    clip0: wp.vec4  # the light volume's six clip planes in camera space
    clip1: wp.vec4
    clip2: wp.vec4
    clip3: wp.vec4
    clip4: wp.vec4
    clip5: wp.vec4
    start: float  # planes at start + (k + j) spacing
    spacing: float
    inv_spacing: float  # 1 / spacing, rounded as the device's division would round it
    count: int
    jitter: int
    sigma_t: float
    # shader constants of the medium (rounded)
    att_log2: float  # -sigma_t * log2(e)
    phase: wp.vec3  # sigma_s (1 - g^2) / 4 pi, 1 + g^2, 2 g
    iso: float  # sigma_s / 4 pi
    tiny: float
    par_dir: wp.vec3  # parallel rays: propagation direction in light space
    par_len: float  # |(shearx, sheary, 1)|
    footprint: wp.vec2  # shadow texel footprint: per unit distance, constant (surface normal offset)
    reach: float  # omni: a radius (light space) beyond which the light is exactly 0; else 0


@wp.func(inline=True)
def slab(sigma_t: float, ds: float):
    # (T, w): a slab's transmittance exp(-x) and in-scatter weight ds (1 - T) / x, x = sigma_t ds.
    # Below x = 1/4 both come from one series, (1 - e^-x) / x = 1 - x/2 + x^2/6 - ..., cut after
    # x^5 (relative error < 5e-8, below fp32's rounding): no exponential, no division, and no
    # cancellation in 1 - T (whose relative error ~1e-7 / x the division would pass on to w).
    # Horner's steps, the plane samples and the compositing are fused multiply-adds, as a GPU's
    # compiler makes them and a CPU's does not (precision.fma): 6% off lantern_omni's CPU frame.
    x = sigma_t * ds
    if x < 0.25:
        p = fma(-x, fma(-x, fma(-x, fma(-x, fma(-x, 1.0 / 720.0, 1.0 / 120.0), 1.0 / 24.0), 1.0 / 6.0), 0.5), 1.0)
        return wp.vec2(fma(-x, p, 1.0), ds * p)
    T = wp.exp(-x)
    return wp.vec2(T, ds * (1.0 - T) / x)


@wp.func(inline=True)
def plane_sample(bounds: wp.array(dtype=float), k: int, j: float):
    # the view depth plane k samples: bounds[k] + j (bounds[k+1] - bounds[k])
    b0 = fetch(bounds, k)
    return fma(j, fetch(bounds, k + 1) - b0, b0)


@wp.func(inline=True)
def lower_bound(bounds: wp.array(dtype=float), j: float, x: float, n: int):
    # smallest k in [0, n] whose plane sample is >= x
    lo = int(0)
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if plane_sample(bounds, mid, j) < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@wp.func(inline=True)
def slab_start(bounds: wp.array(dtype=float), k: int, j: float):
    # where plane k's slab begins: its bound shifted with the sample by (j - 1/2) of its spacing,
    # so that every sample stays at the middle of its slab. (Slabs [bounds[k], bounds[k+1]] with
    # off-centre samples would make the rule first order in the plane spacing, an error
    # ~ (1/2 - j) sigma_t ds that does not average out.) bounds carries one extrapolated entry
    # past the last plane; j = 1/2 gives bounds[k] exactly.
    b0 = fetch(bounds, k)
    return fmax(fma(j - 0.5, fetch(bounds, k + 1) - b0, b0), 0.0)


@wp.func(inline=True)
def clip_interval(c: wp.vec4, v: wp.vec3, s0: float, s1: float):
    # selects, not branches: the six clips' divisions are then independent of one another, and a
    # GPU's compiler keeps the interval in registers (around branches it spilled them, ~50
    # instructions a clip). The quotient is used only where a != 0, so a = 0 is harmless.
    a = c[0] * v[0] + c[1] * v[1] + c[2] * v[2]
    t = -c[3] / a
    hi = wp.where(a > 0.0, wp.min(s1, t), wp.where(a < 0.0, s1, wp.where(c[3] > 0.0, -1.0, s1)))
    return wp.vec2(wp.where(a < 0.0, wp.max(s0, t), s0), hi)


@wp.func(inline=True)
def light_interval(v: wp.vec3, near: float, far: float, c0: wp.vec4, c1: wp.vec4, c2: wp.vec4, c3: wp.vec4,
                   c4: wp.vec4, c5: wp.vec4):
    # the view depths [s0, s1] of the ray s v inside the camera's near and far and the light
    # volume's six clip planes (empty when s1 < s0): the plane kernel's, and rect_extent's bound
    iv = wp.vec2(near, far)
    iv = clip_interval(c0, v, iv[0], iv[1])
    iv = clip_interval(c1, v, iv[0], iv[1])
    iv = clip_interval(c2, v, iv[0], iv[1])
    iv = clip_interval(c3, v, iv[0], iv[1])
    iv = clip_interval(c4, v, iv[0], iv[1])
    return clip_interval(c5, v, iv[0], iv[1])


@wp.func(inline=True)
def sphere_interval(o: wp.vec3, d: wp.vec3, radius: float):
    # the s with |o + s d| <= radius, from the ray's closest approach to the centre (well
    # conditioned for a far origin and for grazing rays); empty (lo > hi) when it misses
    a = wp.dot(d, d)
    sc = -wp.dot(o, d) / a
    q = o + sc * d
    h2 = radius * radius - wp.dot(q, q)
    if h2 < 0.0:
        return wp.vec2(1.0, -1.0)
    half = wp.sqrt(h2 / a)
    return wp.vec2(sc - half, sc + half)


@wp.func(inline=True)
def interleaved(px: int, py: int):
    # the 4x4 Bayer matrix's 16 offsets (k + 1/2) / 16: every 4x4 block samples 16 plane offsets,
    # so the pixel filter (or a 4x4 downsample) averages 16N planes' worth of depths
    x0 = px & 1
    x1 = (px >> 1) & 1
    y0 = py & 1
    y1 = (py >> 1) & 1
    b = 8 * (x0 ^ y0) + 4 * y0 + 2 * (x1 ^ y1) + y1
    return (float(b) + 0.5) / 16.0


@wp.kernel(enable_backward=False, module="unique")
def add_partials(partial: wp.array3d(dtype=wp.vec3), row_chunks: wp.array(dtype=int), x0: int, y0: int,
                 fog: wp.array2d(dtype=wp.vec3)):
    # the chunks of a chunked light, summed in a fixed order (the image does not depend on timing)
    ty, tx = wp.tid()
    C = wp.vec3(0.0)
    for c in range(row_chunks[ty]):
        C = C + partial[c, ty, tx]
    fog[ty + y0, tx + x0] = fog[ty + y0, tx + x0] + C


@wp.kernel(enable_backward=False, module="unique")
def primary_rays(view: View, x0: int, y0: int, mesh: wp.uint64, has_mesh: int, face_albedo: wp.array(dtype=wp.vec3),
                 depth: wp.array2d(dtype=float), normal: wp.array2d(dtype=wp.vec3),
                 albedo: wp.array2d(dtype=wp.vec3)):
    ty_, tx_ = wp.tid()
    px = tx_ + x0
    py = ty_ + y0
    sxy = image_plane(view, px, py)
    sx = sxy[0]
    sy = sxy[1]
    d = view.fwd + sx * view.right + sy * view.up
    lr = wp.length(d)
    dn = d / lr
    s = view.far
    n = -dn
    alb = wp.vec3(0.0)
    if has_mesh != 0:
        o = view.cam_pos + d * view.near
        q = wp.mesh_query_ray(mesh, o, dn, (view.far - view.near) * lr)
        if q.result:
            s = view.near + q.t / lr
            n = q.normal
            if wp.length(n) < 0.5:
                n = -dn
            n = wp.normalize(n)
            if wp.dot(n, dn) > 0.0:
                n = -n  # two-sided: inside-out and open meshes shade from the side we see
            alb = face_albedo[q.face]
    depth[py, px] = s
    normal[py, px] = n
    albedo[py, px] = alb


@wp.kernel(enable_backward=False, module="unique")
def composite(view: View, x0: int, y0: int, background: wp.vec3, sigma_t: float, fog: wp.array2d(dtype=wp.vec3),
              surf: wp.array2d(dtype=wp.vec3), depth: wp.array2d(dtype=float), beauty: wp.array2d(dtype=wp.vec3),
              partial: wp.array3d(dtype=wp.vec3), row_chunks: wp.array(dtype=int), rect: wp.vec4i):
    # ``partial``: the chunks of the frame's last light when it is chunked (else rect is empty),
    # summed here as add_partials would sum them, which saves that light a launch (a small light's
    # cost on a GPU is mostly fixed); rect = (x0, y0, width, height) of its footprint
    ty_, tx_ = wp.tid()
    px = tx_ + x0
    py = ty_ + y0
    f = fog[py, px]
    qx = px - rect[0]
    qy = py - rect[1]
    if qx >= 0 and qy >= 0 and qx < rect[2] and qy < rect[3]:
        C = wp.vec3(0.0)
        for k in range(row_chunks[qy]):
            C = C + partial[k, qy, qx]
        f = f + C
        fog[py, px] = f
    c = f + surf[py, px]
    # the background lies beyond the far plane, seen through the fog; a black one adds nothing
    # (skipping its exponential takes lantern_omni's one-core composite from 5.8 to 3.7 ms)
    lit = background[0] != 0.0 or background[1] != 0.0 or background[2] != 0.0
    if lit and depth[py, px] >= view.far:
        sxy = image_plane(view, px, py)
        lr = wp.sqrt(sxy[0] * sxy[0] + sxy[1] * sxy[1] + 1.0)
        c = c + background * wp.exp(-sigma_t * view.far * lr)
    beauty[py, px] = c


@wp.kernel(enable_backward=False, module="unique")
def rect_max(depth: wp.array2d(dtype=float), x0: int, y0: int, slot: int, out: wp.array(dtype=float)):
    j, i = wp.tid()
    wp.atomic_max(out, slot, depth[j + y0, i + x0])


@wp.kernel(enable_backward=False, module="unique")
def rect_extent(view: View, depth: wp.array2d(dtype=float), x0: int, y0: int, slot: int,
                clips: wp.array(dtype=wp.vec4), at: int, rows: int, out: wp.array(dtype=float)):
    # rect_max, and per row of the scissor the view depths its pixels' planes can span: the
    # least near end out[at + row] and the greatest far end out[at + rows + row] of their rays
    # clipped to the light volume and to the surface (as the plane kernel clips them)
    j, i = wp.tid()
    px = i + x0
    py = j + y0
    s = depth[py, px]
    wp.atomic_max(out, slot, s)
    sxy = image_plane(view, px, py)
    v = wp.vec3(sxy[0], sxy[1], -1.0)
    b = 6 * slot
    iv = light_interval(v, view.near, view.far, clips[b], clips[b + 1], clips[b + 2], clips[b + 3], clips[b + 4],
                        clips[b + 5])
    hi = wp.min(iv[1], s)
    if iv[0] <= hi:
        wp.atomic_min(out, at + j, iv[0])
        wp.atomic_max(out, at + rows + j, hi)


_RENDER_KERNELS: dict = {}


def _kernel_key(F: Features, hg: bool, stats: bool, equi: bool, chunked: bool) -> tuple:
    return (F.key(), hg, stats, equi, chunked, CUDA_MAX_REGISTERS) + codegen_key()


def render_kernel(F: Features, hg: bool, stats: bool, equi: bool = False, chunked: bool = False):
    """``chunked``: each launch row is a (row, chunk) of the light's scissor (``chunk_rows``'s
    table), a chunk being some of its pixels' planes, composited alone into ``partial`` (see
    add_partials): for light footprints too small to fill a GPU with one thread per pixel."""
    key = _kernel_key(F, hg, stats, equi, chunked)
    if key in _RENDER_KERNELS:
        return _RENDER_KERNELS[key]
    light = light_function(F)
    O = shader_ops(F.precision, F.rounding)
    mul, mad, rsq, ex2, mx, dp3, scl3, mul3 = O.mul, O.mad, O.rsq, O.ex2, O.mx, O.dp3, O.scl3, O.mul3
    parallel_static = F.parallel
    full = F.full
    tiny = LIMITS[F.precision]["tiny"]  # as the light function's: its r2 and rsq are shared

    @wp.func(inline=True)
    def planes_between(bounds: wp.array(dtype=float), j: float, lo: float, hi: float, start: float, inv: float,
                       nk: int):
        # (first, last): the planes whose samples lie in [lo, hi], none when last < first. Found in
        # the bounds (equiangular) or from the spacing (uniform: an estimate to the rounding; the
        # float is clamped first, so that a far bound keeps the int conversion defined)
        if wp.static(equi):
            return wp.vec2i(lower_bound(bounds, j, lo, nk), lower_bound(bounds, j, hi, nk) - 1)
        lim = float(nk + 1)
        return wp.vec2i(int(wp.ceil(wp.clamp((lo - start) * inv - j, -1.0, lim))),
                        int(wp.floor(wp.clamp((hi - start) * inv - j, -1.0, lim))))

    @wp.func(inline=True)
    def distance_and_cos(P: wp.vec3, dir_u: wp.vec3, fr: LightFrame, parallel: int):
        # distance from the light along its ray, and cos of the scattering angle
        if parallel != 0:
            return wp.vec2(mul(mx(P[2], 0.0), fr.par_len), -wp.dot(fr.par_dir, dir_u))
        r2 = mx(dp3(P, P), wp.static(tiny))
        rs = rsq(r2)
        return wp.vec2(mul(r2, rs), mul(-dp3(P, dir_u), rs))

    @wp.func(inline=True)
    def in_scatter(E: wp.vec3, P: wp.vec3, dir_u: wp.vec3, fr: LightFrame, parallel: int):
        dc = distance_and_cos(P, dir_u, fr, parallel)
        att = ex2(mul(dc[0], fr.att_log2))
        p = fr.iso
        if wp.static(hg):
            y = rsq(mad(dc[1], -fr.phase[2], fr.phase[1]))
            p = mul(fr.phase[0], mul(y, mul(y, y)))
        return scl3(E, mul(att, p))

    @wp.kernel(enable_backward=False, module="unique", cuda_max_registers=CUDA_MAX_REGISTERS,
               module_options={"fuse_fp": F.precision == "fp32"})
    def shade_light(view: View, x0: int, y0: int, slot: int, fr: LightFrame, lp: LightParams,
                    depth: wp.array2d(dtype=float),
                    normal: wp.array2d(dtype=wp.vec3), albedo: wp.array2d(dtype=wp.vec3),
                    fog: wp.array2d(dtype=wp.vec3), surf: wp.array2d(dtype=wp.vec3),
                    fill: wp.array2d(dtype=float), shaded: wp.array2d(dtype=float),
                    counts: wp.array2d(dtype=int), bounds: wp.array(dtype=float),
                    partial: wp.array3d(dtype=wp.vec3), chunk_rows: wp.array(dtype=wp.vec4i), split: Split):
        # a one-dimensional launch, split here (a multi-dimensional wp.tid() divides 64-bit
        # indices: on a GPU a test and a branch around a called routine for each)
        i = wp.tid()
        width = split.width
        rows = split.rows
        ty_ = udiv(i, split.m_width, split.s_width)
        tx_ = i - ty_ * width
        if wp.static(F.cpu and not chunked):
            # Strips of STRIP rows, taken column by column: a CPU thread runs its pixels one after
            # another, and a pixel's 128 samples touch as many cache lines of a shadow map; the
            # previous column's lines are then still cached, where a whole row's are not (3% off
            # lantern_omni's CPU frame; 4 or 16 rows did the same)
            strip = width * STRIP
            sb = i / strip
            q = i - sb * strip
            h = wp.min(STRIP, rows - sb * STRIP)
            tx_ = q / h
            ty_ = sb * STRIP + q - tx_ * h
        c = int(0)
        owner = True  # the thread that adds the pixel's counters and surface: one per pixel
        e = wp.vec4i(0)
        if wp.static(chunked):
            # a launch row is a (row, chunk) of the scissor: see chunk_rows
            e = chunk_rows[ty_]
            ty_ = e[0]
            c = e[1]
            # the last chunk has the fewest planes (the remainder), so the surface's extra light
            # evaluation lengthens the shortest of the pixel's threads
            owner = c == e[2] - 1
        px = tx_ + x0
        py = ty_ + y0
        parallel = int(wp.static(1 if parallel_static else 0))
        if wp.static(full):
            parallel = lp.parallel
        sxy = image_plane(view, px, py)
        sx = sxy[0]
        sy = sxy[1]
        v = wp.vec3(sx, sy, -1.0)
        lr = wp.length(v)
        # read before the clipping that may end the thread, so that the load's latency overlaps
        # the clip planes' arithmetic instead of following it (a GPU issues in order)
        s_surf = depth[py, px]
        iv = light_interval(v, view.near, view.far, fr.clip0, fr.clip1, fr.clip2, fr.clip3, fr.clip4, fr.clip5)
        s0 = iv[0]
        s1 = iv[1]
        if s1 < s0:
            if wp.static(chunked):
                partial[c, ty_, tx_] = wp.vec3(0.0)  # every chunk's sum is written: no clearing launch
            return
        dl = fr.dir_f + sx * fr.dir_x + sy * fr.dir_y
        dir_u = dl * (1.0 / lr)

        # ---- sampling planes inside [s0, min(s1, surface)], back to front
        j = float(0.5)
        if fr.jitter != 0:
            j = interleaved(px, py)
        nk = fr.count
        cut = s_surf < s1
        inv = float(0.0)
        if wp.static(not equi):
            inv = fr.inv_spacing
        span = planes_between(bounds, j, s0, s1, fr.start, inv, nk)
        k_lo = wp.max(span[0], 0)
        k_ras = wp.min(span[1], nk - 1)
        k_hi = k_ras
        if cut:
            if wp.static(equi):
                k_hi = lower_bound(bounds, j, s_surf, nk) - 1
            else:
                # the depth test compares the sample itself with the depth buffer: settle the
                # estimate's rounding against the actual sample depths
                k_hi = wp.clamp(int(wp.floor((s_surf - fr.start) * inv - j)), -1, k_ras)
                if k_hi + 1 <= k_ras:
                    if plane_sample(bounds, k_hi + 1, j) < s_surf:
                        k_hi = k_hi + 1
                if k_hi >= 0:
                    if plane_sample(bounds, k_hi, j) >= s_surf:
                        k_hi = k_hi - 1
        if fr.fog == 0:  # a surfaces-only light: no planes
            k_ras = k_lo - 1
            k_hi = k_lo - 1
        # The layers take atomic adds: one thread per pixel writes each, so the sum is the plain
        # add's, but a GPU does not wait for the pixel's old value (a reduction, not a load). On a
        # CPU Warp's atomic add is the plain read-modify-write.
        if k_ras >= k_lo and owner:
            wp.atomic_add(fill, py, px, float(k_ras - k_lo + 1))
            if wp.static(stats):
                wp.atomic_add(counts, slot, k_lo, 1)
                wp.atomic_add(counts, slot, k_ras + 1, -1)
        if k_hi >= k_lo and owner:
            wp.atomic_add(shaded, py, px, float(k_hi - k_lo + 1))
            if wp.static(stats):
                wp.atomic_add(counts, slot, nk + 1 + k_lo, 1)
                wp.atomic_add(counts, slot, nk + 1 + k_hi + 1, -1)
        # Outside an omni light's reach the depth window is exactly 0, so its fragments are not
        # shaded: behind the reach C stays 0, and the slabs in front of it only attenuate, which
        # the closing transmittance (below) does in closed form.
        if wp.static(full or F.omni):
            if fr.reach > 0.0 and k_hi >= k_lo:
                rv = sphere_interval(fr.origin, dl, fr.reach)
                if rv[1] < rv[0]:
                    k_hi = k_lo - 1
                else:
                    r = planes_between(bounds, j, rv[0], rv[1], fr.start, inv, nk)
                    if r[1] < k_hi:
                        k_hi = r[1]
                        cut = False  # the slab the surface ends is not shaded
                    k_lo = wp.max(k_lo, r[0])
        # this thread's planes: all of them, or one chunk of them. In a homogeneous medium the
        # transmittance to a chunk's front is known in closed form, so chunks are independent.
        c_lo = k_lo
        c_hi = k_hi
        if wp.static(chunked):
            c_lo = k_lo + c * e[3]
            if not owner:
                c_hi = wp.min(c_lo + e[3] - 1, k_hi)
        if c_hi >= c_lo:
            # uniform slabs share one transmittance and weight; the last may end at the surface
            Tw = slab(fr.sigma_t, fr.spacing * lr)
            T_u = Tw[0]
            w_u = Tw[1]
            # Uniform slabs but two: the first visited may end at the surface, and the eye may clip
            # the start of plane 0's (no other: its start is >= half a spacing). Theirs are found
            # here: written in the loop, the compiler evaluates the exponential for every fragment.
            T_first = T_u
            w_first = w_u
            T_last = T_u
            w_last = w_u
            # (a chunk finds only the end slabs it holds: chunk threads repeat their set-up)
            if wp.static(not equi):
                if c_hi == k_hi:
                    b_first = slab_start(bounds, k_hi, j)
                    if cut or b_first == 0.0:
                        ds = (slab_start(bounds, k_hi + 1, j) - b_first) * lr
                        if cut:
                            ds = (s_surf - b_first) * lr
                        Tw = slab(fr.sigma_t, ds)
                        T_first = Tw[0]
                        w_first = Tw[1]
                if c_lo == k_lo:
                    b_last = slab_start(bounds, k_lo, j)
                    if b_last == 0.0:
                        ds = (slab_start(bounds, k_lo + 1, j) - b_last) * lr
                        Tw = slab(fr.sigma_t, ds)
                        T_last = Tw[0]
                        w_last = Tw[1]
            C = wp.vec3(0.0)
            b_next = float(0.0)  # equiangular: where the slab behind the current one starts
            if wp.static(equi):
                b_next = slab_start(bounds, c_hi + 1, j)
            for kk in range(c_hi - c_lo + 1):
                k = c_hi - kk
                T = T_u
                w = w_u
                if wp.static(equi):
                    b0 = slab_start(bounds, k, j)
                    ds = (b_next - b0) * lr
                    b_next = b0
                    if k == k_hi and cut:
                        ds = (s_surf - b0) * lr
                    Tw = slab(fr.sigma_t, ds)
                    T = Tw[0]
                    w = Tw[1]
                else:
                    if k == k_hi:
                        T = T_first
                        w = w_first
                    elif k == k_lo:
                        T = T_last
                        w = w_last
                s = plane_sample(bounds, k, j)
                P = fr.origin + s * dl
                E = light(P, lp)
                C = C * T
                if E[0] != 0.0 or E[1] != 0.0 or E[2] != 0.0:  # in_scatter(0) is exactly 0
                    L = in_scatter(E, P, dir_u, fr, parallel)  # C + L w, fused (see precision.fma)
                    C = wp.vec3(fma(L[0], w, C[0]), fma(L[1], w, C[1]), fma(L[2], w, C[2]))
            C = C * wp.exp(-fr.sigma_t * lr * slab_start(bounds, c_lo, j))
            if wp.static(chunked):
                partial[c, ty_, tx_] = C
            else:
                wp.atomic_add(fog, py, px, C)
        elif wp.static(chunked):
            partial[c, ty_, tx_] = wp.vec3(0.0)

        # ---- the surface this pixel sees, if it lies in the light volume
        if s_surf < view.far and s_surf >= s0 and s_surf <= s1 and owner:
            P = fr.origin + s_surf * dl
            n = fr.to_light * normal[py, px]
            dist = wp.length(P)
            if parallel != 0:
                dist = wp.max(P[2], 0.0)
            P = P + n * (fr.footprint[0] * dist + fr.footprint[1])
            ndl = float(0.0)
            if parallel != 0:
                ndl = -dp3(n, fr.par_dir)
            else:
                ndl = mul(-dp3(n, P), rsq(mx(dp3(P, P), fr.tiny)))
            if ndl > 0.0:
                E = light(P, lp)
                dc = distance_and_cos(P, dir_u, fr, parallel)
                att = ex2(mul(mad(lr, s_surf, dc[0]), fr.att_log2))
                k_d = mul(mul(ndl, att), 0.31830988618379067)
                wp.atomic_add(surf, py, px, scl3(mul3(albedo[py, px], E), k_d))

    @wp.kernel(enable_backward=False, module="unique", module_options={"fuse_fp": F.precision == "fp32"})
    def shade_fragments(fr: LightFrame, lp: LightParams, points: wp.array(dtype=wp.vec3),
                        dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
        # the fog-plane shader alone, on given light-space points and view directions
        i = wp.tid()
        parallel = int(wp.static(1 if parallel_static else 0))
        if wp.static(full):
            parallel = lp.parallel
        P = points[i]
        out[i] = in_scatter(light(P, lp), P, dirs[i], fr, parallel)

    _RENDER_KERNELS[key] = shade_light
    _RENDER_KERNELS[key + ("fragments",)] = shade_fragments
    return shade_light


def shade_fragments(light: Uberlight, medium, points, dirs, precision="fp32", rounding="nearest",
                    shadow_map=None, device="cpu"):
    """The fog-plane shader's output (light x sigma_s x phase x light-to-sample transmittance) at
    light-space points seen along light-space unit directions ``dirs`` (both (N, 3))."""
    F = features_of(light, precision, rounding, shadow=shadow_map is not None, cpu=wp.get_device(device).is_cpu)
    hg = medium.g != 0.0
    render_kernel(F, hg, False)
    kernel = _RENDER_KERNELS[_kernel_key(F, hg, False, False, False) + ("fragments",)]
    lp = to_params(light, light_constants(light, F, shadow_map), device)
    fr = LightFrame()
    set_medium(fr, medium_constants(medium, light, precision, rounding))
    pts = wp.array(np.asarray(points, np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
    drs = wp.array(np.asarray(dirs, np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
    out = wp.empty(len(pts), dtype=wp.vec3, device=device)
    wp.launch(kernel, dim=len(pts), inputs=[fr, lp, pts, drs, out], device=device)
    return out.numpy()


# --------------------------------------------------------------------------------------------------
# host side
# --------------------------------------------------------------------------------------------------

def medium_constants(medium, light: Uberlight, precision: str, rounding: str) -> dict:
    """The medium's shader constants for one light (rounded to the shader precision)."""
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


@dataclass
class LightStats:
    features: str
    planes: int
    placement: str
    plane_bounds: np.ndarray
    rect: tuple
    fragments_rasterized: int | None = None  # counted with stats=True
    fragments_shaded: int | None = None
    per_plane_rasterized: np.ndarray | None = None
    per_plane_shaded: np.ndarray | None = None


@dataclass
class RenderResult:
    beauty: np.ndarray  # (H, W, 3) float32, linear
    fog: np.ndarray
    surface: np.ndarray
    depth: np.ndarray  # (H, W) view depth; camera far where nothing was hit
    fill: np.ndarray  # (H, W) fragments rasterized per pixel (all lights)
    shaded: np.ndarray  # (H, W) fragments shaded per pixel
    seconds: float
    planes: int
    precision: str
    lights: list = field(default_factory=list)

    @property
    def fragments_shaded(self) -> int:
        return int(round(float(np.sum(_host(self.shaded), dtype=np.float64))))

    @property
    def fragments_rasterized(self) -> int:
        return int(round(float(np.sum(_host(self.fill), dtype=np.float64))))


def _host(a):
    return a.numpy() if isinstance(a, wp.array) else a


_SCALARS = (float, int, str, bool, type(None))


def _key(obj):
    """A hashable snapshot of a scene object's fields (identity for large arrays), so that an object
    changed in place is not mistaken for the one cached. Taken every frame for every light, so the
    common field types are handled without recursion."""
    out = [type(obj)]
    for k, v in vars(obj).items():
        if k[0] == "_":
            continue
        t = type(v)
        if t in _SCALARS:
            out.append(v)
        elif t is tuple and all(type(x) in _SCALARS for x in v):
            out.append(v)
        else:
            out.append(_freeze(v))
    return tuple(out)


def _freeze(v):
    if isinstance(v, np.ndarray):
        return (v.shape, v.dtype.str, v.tobytes() if v.size <= 64 else id(v))
    if isinstance(v, (list, tuple)):
        return tuple(_freeze(x) for x in v)
    if hasattr(v, "__dataclass_fields__"):
        return _key(v)
    return v


class _Token:
    """A scene object's key with its hash kept: a frame's setup keys hash it once per frame."""
    __slots__ = ("key", "hash")

    def __init__(self, key):
        self.key = key
        self.hash = hash(key)

    def __hash__(self):
        return self.hash

    def __eq__(self, other):
        return self is other or (type(other) is _Token and self.hash == other.hash and self.key == other.key)


class _Keys:
    """The keys of scene objects (see _key), taken again only when one of an object's fields is not
    the object it was, or a mutable one (a small array, a list, a nested scene object) was changed
    in place: an unchanged light costs a comparison of its fields, not a snapshot of them."""

    def __init__(self):
        self._memo: dict = {}

    def _probe(self, v):
        # what shows an in-place change of a field whose object is the same (None: nothing can)
        t = type(v)
        if t is np.ndarray:
            return v.tobytes() if v.size <= 64 else None  # large arrays are keyed by identity
        if t is list:
            return (tuple(v), tuple(self._probe(x) for x in v))
        if t is tuple:
            probes = tuple(self._probe(x) for x in v)
            return None if all(p is None for p in probes) else probes
        if hasattr(v, "__dataclass_fields__"):
            return self(v)
        return None

    def _unchanged(self, v, p) -> bool:
        t = type(v)
        if t is np.ndarray:
            return v.tobytes() == p
        if t is list:
            return (len(v) == len(p[0]) and all(map(operator.is_, v, p[0]))
                    and all(q is None or self._unchanged(x, q) for x, q in zip(v, p[1])))
        if t is tuple:
            return all(q is None or self._unchanged(x, q) for x, q in zip(v, p))
        return self(v) is p

    def __call__(self, obj) -> _Token:
        fields = vars(obj)
        m = self._memo.get(id(obj))
        if m is not None and m[0] is obj:
            try:
                same = fields == m[1]  # values compared by identity first: no array is compared
            except ValueError:  # elementwise: an array field was replaced by another
                same = False
            if same and all(self._unchanged(fields[k], p) for k, p in m[2]):
                return m[3]
        if len(self._memo) > 1024:
            self._memo.clear()
        probes = tuple((k, p) for k, p in ((k, self._probe(v)) for k, v in fields.items()
                                          if type(v) not in _SCALARS) if p is not None)
        token = _Token(_key(obj))
        self._memo[id(obj)] = (obj, dict(fields), probes, token)  # obj is kept, so its id stays its own
        return token


def default_threads() -> int:
    return max(1, os.cpu_count() or 1)


class Renderer:
    """Owns the device arrays of one scene and renders frames of it."""

    def __init__(self, scene: Scene, device: str = "cpu", threads: int | None = None,
                 reuse_shadow_maps: bool = True, plane_chunks: int | None = None, chunk_threads: int | None = None):
        """``reuse_shadow_maps=False`` renders every frame from scratch (shadow maps included), as
        for a light that moves every frame; otherwise a light's shadow map is kept while the light
        stays where it is, and the primary rays' depth, normal and albedo while the camera and
        meshes do. ``plane_chunks`` splits every pixel's planes over that
        many threads (None: on a GPU, as many as a light's footprint needs to fill the device, more
        for the rows with more planes; one on the CPU, whose cores are filled by pixels).
        ``chunk_threads``: the threads a small light's chunks aim at (default on a GPU: its SMs
        times CHUNK_THREADS_PER_SM); set on a CPU, it splits planes as a GPU would."""
        self.plane_chunks = plane_chunks
        self.chunk_threads = chunk_threads
        self.scene = scene
        self.reuse_shadow_maps = reuse_shadow_maps
        self._maps: dict = {}
        self.device = wp.get_device(device)
        self.threads = threads or default_threads()
        self._build_meshes(scene)
        self._pool = ThreadPoolExecutor(self.threads) if self.device.is_cpu and self.threads > 1 else None
        self._loaded: set = set()
        self._uploads: dict = {}  # textures already on the device
        self._setup_cache: dict = {}  # per-light host-side setup of a frame
        self._view_cache = None
        self._keys = _Keys()
        self._no_counts = wp.zeros((1, 1), dtype=int, device=self.device)
        self._no_partial = wp.zeros((1, 1, 1), dtype=wp.vec3, device=self.device)
        self._no_table = wp.zeros(1, dtype=wp.vec4i, device=self.device)
        self._no_rows = wp.zeros(1, dtype=int, device=self.device)
        # On a GPU the frame buffers are kept and every launch is recorded once (wp.Launch) and
        # replayed while its inputs are the same objects: a light's host cost per frame is then a
        # key and a replay, not the packing of fifteen arguments (at 640x360 the host time of a
        # launch is as long as the light's kernel).
        self._buffers = None
        self._launches: dict = {}
        self.replay = self.device.is_cuda  # (tests set it on a one-thread CPU Renderer)
        # A frame that repeats the last one runs its launches as one captured graph: one host call
        # for the frame, and on a GPU none of the gaps between its kernels that each launch's
        # own submission leaves. (Tests set it on a CPU, where Warp >= 1.20 replays a capture.)
        self.graphs = self.device.is_cuda
        # (inputs, buffers, ops, light stats, setups, graph or None) of the last replayed frame
        self._frame_memo = None
        self._gbuffer = None  # ((camera key, geometry), (depth, normal, albedo)) of the CPU's last frame
        self.bands = self.threads * 8 if self._pool is not None else 1

    @staticmethod
    def _geometry_key(scene: Scene):
        return tuple((m.file, id(m.vertices), id(m.mesh), m.to_world.tobytes(), m.albedo) for m in scene.meshes)

    def _build_meshes(self, scene: Scene):
        v, f, alb = scene.geometry()
        self.has_mesh = len(f) > 0
        if self.has_mesh:
            self.mesh = wp.Mesh(points=wp.array(v.astype(np.float32), dtype=wp.vec3, device=self.device),
                                indices=wp.array(f.ravel(), dtype=int, device=self.device))
            self.face_albedo = wp.array(alb, dtype=wp.vec3, device=self.device)
        else:
            self.mesh = None
            self.face_albedo = wp.zeros(1, dtype=wp.vec3, device=self.device)
        self._geometry = self._geometry_key(scene)
        self._maps.clear()
        self._gbuffer = None
        self._setup_cache = {}
        self._launches = {}

    def set_scene(self, scene: Scene):
        """Render another state of the scene (a frame of its animation): the meshes are rebuilt only
        when they changed."""
        if self._geometry_key(scene) != self._geometry:
            self._build_meshes(scene)
        self.scene = scene

    def close(self):
        self._frame_memo = None
        if self._pool is not None:
            self._pool.shutdown()

    # -- helpers ---------------------------------------------------------------------------------
    def _shadow_map(self, light: Uberlight):
        """The light's shadow map, re-rendered only when the light's placement or shape changed
        (the meshes are fixed for a Renderer)."""
        key = (light.to_world.tobytes(), light.type, light.parallelrays, light.shearx, light.sheary,
               light.outer_width, light.outer_height, light.shadow.resolution, light.shadow.slopebias)
        if self.reuse_shadow_maps:
            hit = self._maps.get(key)
            if hit is not None:
                return hit
        sm = build_shadow_map(light, self.mesh, self.device, pool=self._pool, bands=self.bands)
        if self.reuse_shadow_maps:
            if len(self._maps) > 64:
                self._maps.clear()
            self._maps[key] = sm
        return sm

    def _view(self, cam_key=None) -> View:
        cam = self.scene.camera
        cam_key = self._keys(cam) if cam_key is None else cam_key
        if self._view_cache is not None and self._view_cache[0] == cam_key:
            return self._view_cache[1]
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
        self._view_cache = (cam_key, vw)
        return vw

    @property
    def _chunking(self) -> bool:
        return self.plane_chunks is not None or self.chunk_threads is not None or self.device.is_cuda

    def _chunks_for(self, rect, est, planes: int):
        """chunk_rows for a light's scissor, ``est`` its rows' plane bounds (see _place_all)."""
        if self.plane_chunks is not None:
            return chunk_rows(est, rect[2] - rect[0], forced=max(1, min(int(self.plane_chunks), planes)))
        # a few resident threads per core of every SM hide the latency of the plane loop
        target = self.chunk_threads or self.device.sm_count * CHUNK_THREADS_PER_SM
        return chunk_rows(est, rect[2] - rect[0], target=target)

    def _launch_tiled(self, kernel, rect, make_inputs, block_dim=None, flat=False, bands=None):
        """``flat``: the kernel takes a one-dimensional launch of the rows' pixels.
        ``make_inputs(x0, y0, band, rows)``: the inputs of the launch of one band of rows.
        ``bands``: how many (default: self.bands, more than threads, for uneven work)."""
        x0, y0, x1, y1 = rect
        h = y1 - y0
        w = x1 - x0
        if self._pool is None or h < 2 * self.threads:
            wp.launch(kernel, dim=h * w if flat else (h, w), inputs=make_inputs(x0, y0, 0, h), device=self.device,
                      block_dim=block_dim)
            return
        # more bands than threads: light volumes are uneven on screen
        bands = min(h, bands or self.bands)
        edges = np.linspace(y0, y1, bands + 1).astype(int)

        def run(b):
            ya, yb = edges[b], edges[b + 1]
            if yb > ya:
                wp.launch(kernel, dim=(yb - ya) * w if flat else (yb - ya, w), inputs=make_inputs(x0, ya, b, yb - ya),
                          device=self.device, block_dim=block_dim)

        first = 0
        if kernel not in self._loaded:
            run(0)  # the first launch compiles or loads the module; threads must not race on it
            self._loaded.add(kernel)
            first = 1
        list(self._pool.map(run, range(first, bands)))

    def _frame_buffers(self, W: int, H: int) -> dict:
        """The GPU's frame buffers, kept between frames (and the launches that write them)."""
        b = self._buffers
        if b is None or b["size"] != (W, H):
            dev = self.device
            layers = wp.zeros((2, H, W), dtype=wp.vec3, device=dev)
            counters = wp.zeros((2, H, W), dtype=float, device=dev)
            b = dict(size=(W, H), layers=layers, counters=counters, fog=layers[0], surf=layers[1],
                     fill=counters[0], shaded=counters[1], depth=wp.empty((H, W), dtype=float, device=dev),
                     normal=wp.empty((H, W), dtype=wp.vec3, device=dev),
                     albedo=wp.empty((H, W), dtype=wp.vec3, device=dev),
                     beauty=wp.empty((H, W), dtype=wp.vec3, device=dev))
            self._buffers = b
            self._launches = {}
        return b

    def _replay(self, name, owners: tuple, kernel, dim, inputs, block_dim=None):
        """The launch of ``kernel`` recorded for ``name``, kept while ``owners`` (the objects its
        arguments come from) are the same objects; else recorded anew."""
        hit = self._launches.get(name)
        if hit is None or len(hit[0]) != len(owners) or any(a is not b for a, b in zip(hit[0], owners)):
            if len(self._launches) > 256:
                self._launches = {}
            cmd = wp.launch(kernel, dim=dim, inputs=inputs(), device=self.device, record_cmd=True,
                            block_dim=block_dim)
            hit = (owners, cmd)
            self._launches[name] = hit
        return hit[1]

    def _frame(self, light: Uberlight, fp, ps, medium, precision, rounding, sm, jitter) -> LightFrame:
        cam = self.scene.camera
        fr = LightFrame()
        m = PL.light_to_camera(light, cam)
        r = m[:3, :3]
        fr.origin = wp.vec3(*m[:3, 3])
        fr.dir_f = wp.vec3(*(-r[:, 2]))
        fr.dir_x = wp.vec3(*r[:, 0])
        fr.dir_y = wp.vec3(*r[:, 1])
        fr.to_light = wp.mat33(*light.to_light[:3, :3].astype(np.float32).ravel())
        for i in range(6):
            setattr(fr, f"clip{i}", wp.vec4(*fp.halfspaces[i]))
        fr.start, fr.spacing, fr.count = ps.start, ps.spacing, ps.count
        fr.inv_spacing = float(np.float32(1.0) / np.float32(ps.spacing))
        fr.jitter = int(jitter)
        fr.fog = int(light.volumetric)
        fr.sigma_t = medium.sigma_t
        set_medium(fr, medium_constants(medium, light, precision, rounding))
        fr.footprint = wp.vec2(*(np.asarray(sm.footprint) * light.shadow.slopebias)) if sm is not None else wp.vec2(0.0)
        # the margin is far above the rounding of the shader's distance in any precision (fp16:
        # 2^-11), so no fragment it leaves out has a nonzero depth window
        fr.reach = light.depth_range[1] * (1.0 + REACH_MARGIN) if light.type == "omni" else 0.0
        return fr

    def primary(self, view: View | None = None):
        """Primary rays: the depth buffer, normals and albedo as device arrays."""
        cam = self.scene.camera
        W, H = cam.width, cam.height
        dev = self.device
        view = self._view() if view is None else view
        depth = wp.empty((H, W), dtype=float, device=dev)
        normal = wp.empty((H, W), dtype=wp.vec3, device=dev)
        albedo = wp.empty((H, W), dtype=wp.vec3, device=dev)
        mesh_id = self.mesh.id if self.has_mesh else wp.uint64(0)
        self._launch_tiled(primary_rays, (0, 0, W, H), lambda ox, oy, band, rows: [
            view, ox, oy, mesh_id, int(self.has_mesh), self.face_albedo, depth, normal, albedo])
        return depth, normal, albedo

    def planes_for(self, light: Uberlight, depth, planes: int, placement: str):
        """The light's footprint and its planes: through its volume inside the camera frustum and in
        front of the farthest surface seen inside its scissor (None when nothing of it is visible)."""
        return self._place_all([light], depth, planes, placement)[0][:2]

    def _place_all(self, lights, depth, planes: int, placement: str, rows: bool = False):
        """Per light (footprint, planes, est): ``rows``: est, per row of the scissor, an upper
        bound of its pixels' planes (for chunk_rows), else None."""
        cam = self.scene.camera
        fps = [PL.footprint(light, cam) for light in lights]
        n = max(len(lights), 1)
        at = [n] * (len(lights) + 1)  # where each light's rows begin in ext
        for i, fp in enumerate(fps):
            at[i + 1] = at[i] + (2 * (fp.rect[3] - fp.rect[1]) if rows and fp.visible else 0)
        ext = np.zeros(at[-1], np.float32)
        for i, fp in enumerate(fps):
            h = (at[i + 1] - at[i]) // 2
            ext[at[i]:at[i] + h], ext[at[i] + h:at[i + 1]] = np.inf, -np.inf
        ext = wp.array(ext, dtype=float, device=self.device)
        clips = (wp.array(np.concatenate([fp.halfspaces for fp in fps]).astype(np.float32), dtype=wp.vec4,
                          device=self.device) if rows and fps else None)
        view = self._view()
        for i, fp in enumerate(fps):
            if fp.visible:
                x0, y0, x1, y1 = fp.rect
                if rows:
                    wp.launch(rect_extent, dim=(y1 - y0, x1 - x0), inputs=[view, depth, x0, y0, i, clips, at[i],
                                                                           y1 - y0, ext], device=self.device)
                else:
                    wp.launch(rect_max, dim=(y1 - y0, x1 - x0), inputs=[depth, x0, y0, i, ext], device=self.device)
        ext = ext.numpy()  # one read-back for all lights
        out = []
        for i, (light, fp) in enumerate(zip(lights, fps)):
            if not fp.visible:
                out.append((fp, None, None))
                continue
            kind = PL.placement_for(light, placement)
            focus = -float((np.linalg.inv(PL.light_to_camera(light, cam)) @ [0.0, 0.0, 0.0, 1.0])[2])
            ps = PL.place_planes(fp, planes, float(ext[i]), kind, focus)
            est = None
            if rows:
                h = (at[i + 1] - at[i]) // 2
                # (a light that lights surfaces only has no planes to split)
                est = (planes_in(ps.bounds, ext[at[i]:at[i] + h], ext[at[i] + h:at[i + 1]]) if light.volumetric
                       else np.zeros(h, int))
            out.append((fp, ps, est))
        return out

    def _setups(self, depth, planes, precision, rounding, jitter, placement, stats, full, keys,
                before_place=None):
        """Per light: (footprint, planes, features, LightParams, LightFrame, kernel, plane bounds,
        chunks, their partial sums' buffer),
        or None where the light is not seen. Kept while the light, camera, medium and settings stay
        the same, so a repeated frame spends its host time on launches only. ``keys``: the frame's
        (camera, medium, lights) keys (Renderer._keys)."""
        sc = self.scene
        cam_key, medium_key, light_keys = keys
        base = (cam_key, medium_key, self._geometry, planes, precision, rounding, jitter, placement, stats, full)
        keys = [(lk,) + base for lk in light_keys]
        if not self.reuse_shadow_maps:  # nothing carries over between frames
            self._setup_cache.clear()
        missing = [i for i, k in enumerate(keys) if k not in self._setup_cache]
        if missing:
            if before_place is not None:
                before_place()  # the depth buffer is read for the planes' far end
            placed = self._place_all([sc.lights[i] for i in missing], depth, planes, placement, rows=self._chunking)
            if len(self._setup_cache) > 256:
                self._setup_cache.clear()
            for i, (fp, ps, est) in zip(missing, placed):
                light = sc.lights[i]
                if ps is None:
                    self._setup_cache[keys[i]] = None
                    continue
                F = features_of(light, precision, rounding, shadow=self.has_mesh, full=full, cpu=self.device.is_cpu)
                sm = self._shadow_map(light) if self.has_mesh and light.shadow.enabled else None
                if sm is not None and F.footprint_bounds:
                    # kept with the map; light_constants reads it
                    sm.bounds(bounds_block(F), self._pool, self.bands)
                lp = to_params(light, light_constants(light, F, sm), self.device, self._uploads)
                fr = self._frame(light, fp, ps, sc.medium, precision, rounding, sm, jitter)
                split = self._chunks_for(fp.rect, est, planes) if self._chunking else None
                chunks = 1 if split is None else int(split[1].max())
                kernel = render_kernel(F, hg=(sc.medium.g != 0.0) or full, stats=stats, equi=ps.kind == "equiangular",
                                       chunked=chunks > 1)
                b = ps.bounds
                b = np.append(b, 2.0 * b[-1] - b[-2])  # the slab past the last plane (see slab_start)
                bounds = wp.array(b.astype(np.float32), dtype=float, device=self.device)
                x0, y0, x1, y1 = fp.rect
                partial, table, row_chunks = self._no_partial, self._no_table, self._no_rows
                if chunks > 1:
                    partial = wp.empty((chunks, y1 - y0, x1 - x0), dtype=wp.vec3, device=self.device)
                    table = wp.array(split[0], dtype=wp.vec4i, device=self.device)
                    row_chunks = wp.array(split[1], dtype=int, device=self.device)
                # (the chunk threads: a launch row of the scissor's width per table entry)
                self._setup_cache[keys[i]] = (fp, ps, F, lp, fr, kernel, bounds, chunks, partial, table, row_chunks)
        return [self._setup_cache[k] for k in keys]

    # -- one frame -----------------------------------------------------------------------------
    def render(self, planes: int | None = None, precision: str | None = None, rounding: str | None = None,
               jitter: bool | None = None, placement: str | None = None, stats: bool = False,
               full: bool = False, to_host: bool = True) -> RenderResult:
        """Render one frame. ``stats`` adds per-plane fragment counters (a kernel variant);
        ``full`` forces every light through the kernel with all features compiled in;
        ``to_host=False`` leaves the layers on the device (as wp arrays), the frame finished; on a
        GPU they are the Renderer's own buffers, overwritten by its next frame, and on either device
        the depth layer is the one the next frames reuse while the camera and meshes stay."""
        t0 = time.perf_counter()
        sc = self.scene
        rs = sc.render
        planes = rs.planes if planes is None else planes
        precision = rs.precision if precision is None else precision
        rounding = rs.rounding if rounding is None else rounding
        jitter = rs.jitter if jitter is None else jitter
        placement = rs.placement if placement is None else placement
        cam = sc.camera
        W, H = cam.width, cam.height
        dev = self.device
        keys = (self._keys(cam), self._keys(sc.medium), tuple(map(self._keys, sc.lights)))
        view = self._view(keys[0])
        replay = self.replay and self._pool is None and not stats
        memo_key = None
        if replay and self.reuse_shadow_maps:
            # A frame whose inputs are the last frame's reruns its recorded launches, with no
            # per-light host work (on an H100 at 640x360 that work was about 11 us of the 60 a small
            # light cost).
            memo_key = (keys, self._keys(rs), self._geometry, planes, precision, rounding, jitter, placement, full)
            m = self._frame_memo
            if m is not None and m[0] == memo_key and m[1] is self._buffers:
                self._rerun(m)
                return self._result(t0, _layers(m[1]), to_host, planes, precision, [_copied(st) for st in m[3]])
        mesh_id = self.mesh.id if self.has_mesh else wp.uint64(0)
        # The primary rays depend on the camera and the meshes only: a frame that changes neither
        # (a light's animation, a static scene) keeps the last frame's depth, normal and albedo.
        seen_by = (keys[0], self._geometry)
        if replay:
            b = self._frame_buffers(W, H)
            depth, normal, albedo = b["depth"], b["normal"], b["albedo"]
            layers, counters, beauty = b["layers"], b["counters"], b["beauty"]
            ops = [layers, counters]
            traced = not (self.reuse_shadow_maps and b.get("seen_by") == seen_by)
            if traced:  # ops[0]
                ops.insert(0, self._replay("primary", (view, self.mesh), primary_rays, (H, W), lambda: [
                    view, 0, 0, mesh_id, int(self.has_mesh), self.face_albedo, depth, normal, albedo]))
                b["seen_by"] = seen_by if self.reuse_shadow_maps else None
            fog, surf, fill, shaded = b["fog"], b["surf"], b["fill"], b["shaded"]
        else:
            g = self._gbuffer
            if self.reuse_shadow_maps and g is not None and g[0] == seen_by:
                depth, normal, albedo = g[1]
            else:
                depth, normal, albedo = self.primary(view)
                self._gbuffer = (seen_by, (depth, normal, albedo)) if self.reuse_shadow_maps else None
            # one allocation (and one clear) for each pair of layers the lights accumulate into
            layers = wp.zeros((2, H, W), dtype=wp.vec3, device=dev)
            counters = wp.zeros((2, H, W), dtype=float, device=dev)
            fog, surf, fill, shaded = layers[0], layers[1], counters[0], counters[1]
            beauty = wp.empty((H, W), dtype=wp.vec3, device=dev)
        light_stats = []
        pending = []

        def flush():  # a light's new setup reads the depth buffer: the ops so far run first
            nonlocal memo_key
            _run_ops(ops)
            ops.clear()
            memo_key = None  # the ops are no longer the whole frame's

        setups = self._setups(depth, planes, precision, rounding, jitter, placement, stats, full, keys,
                              before_place=flush if replay else None)
        # the last light's chunks are summed by the composite launch (the fog's sums keep their order);
        # by index: two equal lights share one setup, and its partial sums buffer
        seen = [i for i, s in enumerate(setups) if s is not None]
        last = seen[-1] if seen and setups[seen[-1]][7] > 1 else None
        folded = setups[last] if last is not None else None
        for i, (light, setup) in enumerate(zip(sc.lights, setups)):
            if setup is None:
                continue
            fp, ps, F, lp, fr, kernel, bounds, chunks, partial, table, row_chunks = setup
            # the counters are written only by the stats variant
            counts = (wp.zeros((self.bands, 2 * planes + 2), dtype=int, device=dev) if stats else self._no_counts)
            x0, y0, x1, y1 = fp.rect

            # called within this iteration only (a band's launch, or a launch being recorded)
            def args(ox=x0, oy=y0, band=0, rows=y1 - y0):
                return [view, ox, oy, band, fr, lp, depth, normal, albedo, fog, surf, fill, shaded, counts, bounds,
                        partial, table, make_split(x1 - x0, rows)]

            dim = (table.shape[0] if chunks > 1 else y1 - y0) * (x1 - x0)
            sums = lambda: [partial, row_chunks, x0, y0, fog]  # noqa: E731
            bd = CUDA_BLOCK_DIM if dev.is_cuda else None
            if replay:
                ops.append(self._replay(("light", i), (view, setup, b), kernel, dim, args, block_dim=bd))
                if chunks > 1 and i != last:
                    ops.append(self._replay(("sums", i), (setup, b), add_partials, (y1 - y0, x1 - x0), sums))
            elif chunks > 1:
                wp.launch(kernel, dim=dim, inputs=args(), device=dev, block_dim=bd)
                if i != last:
                    wp.launch(add_partials, dim=(y1 - y0, x1 - x0), inputs=sums(), device=dev)
            else:
                self._launch_tiled(kernel, fp.rect, args, block_dim=bd, flat=True)
            st = LightStats(features=F.describe(), planes=planes, placement=ps.kind, plane_bounds=ps.bounds,
                            rect=fp.rect)
            light_stats.append(st)
            pending.append((st, counts))
        for st, counts in pending:  # read the counters once every light has been launched
            if stats:
                c = counts.numpy().sum(axis=0)
                st.per_plane_rasterized = np.cumsum(c[:planes + 1])[:planes]
                st.per_plane_shaded = np.cumsum(c[planes + 1:])[:planes]
                st.fragments_rasterized = int(st.per_plane_rasterized.sum())
                st.fragments_shaded = int(st.per_plane_shaded.sum())
        bg = wp.vec3(*rs.background)
        sigma_t = float(sc.medium.sigma_t)
        fold = [self._no_partial, self._no_rows, wp.vec4i(0)]
        if folded is not None:
            fx0, fy0, fx1, fy1 = folded[0].rect
            fold = [folded[8], folded[10], wp.vec4i(fx0, fy0, fx1 - fx0, fy1 - fy0)]
        if replay:
            ops.append(self._replay(("composite", tuple(rs.background), sigma_t), (view, b, folded), composite, (H, W),
                                    lambda: [view, 0, 0, bg, sigma_t, fog, surf, depth, beauty] + fold))
            _run_ops(ops)
            # kept with the ops: the setups (their arrays live while the ops may be run)
            # (its replay needs no primary rays: the same camera and meshes; a memo_key means no
            # flush() cleared the ops, so a traced frame's first op is still its primary launch)
            kept_ops = ops[1:] if traced else ops
            self._frame_memo = None if memo_key is None else (memo_key, b, kept_ops, light_stats, setups, None)
            return self._result(t0, _layers(b), to_host, planes, precision, light_stats)
        # one band per thread: every pixel costs alike, and each launch's Python side (~0.15 ms,
        # under the GIL) would otherwise be a good part of the work
        self._launch_tiled(composite, (0, 0, W, H), lambda ox, oy, band, rows: [
            view, ox, oy, bg, sigma_t, fog, surf, depth, beauty] + fold, bands=self.threads)
        depth_kept = self._gbuffer is not None  # the depth buffer is kept for the next frame
        return self._result(t0, (beauty, fog, surf, depth, fill, shaded), to_host, planes, precision, light_stats,
                            kept=(False, False, False, depth_kept, False, False))

    def _rerun(self, memo):
        """The memo's frame again: its ops, captured as a graph at their first rerun (their first
        run is not captured, for it may load modules and place lights)."""
        if not self.graphs:
            _run_ops(memo[2])
            return
        graph = memo[5]
        if graph is None:
            try:
                wp.capture_begin(self.device, force_module_load=False)
            except Exception:  # noqa: BLE001 (a device or Warp that cannot capture: launch one by one)
                self.graphs = False
                _run_ops(memo[2])
                return
            try:
                _run_ops(memo[2])
            finally:
                graph = wp.capture_end(self.device)
            self._frame_memo = memo[:5] + (graph,)
        wp.capture_launch(graph)

    def _result(self, t0, layers: tuple, to_host: bool, planes: int, precision: str, light_stats,
                kept=True) -> RenderResult:
        """The frame's result from its layers (beauty, fog, surface, depth, fill, shaded); ``kept``
        (for all layers, or a tuple of one per layer): they are the Renderer's own buffers, which
        its later frames overwrite or reuse."""
        if to_host:
            # a CPU array's numpy() is a view: kept buffers are copied out
            keep = kept if isinstance(kept, tuple) else (kept,) * len(layers)
            arrays = [a.numpy().copy() if k and self.device.is_cpu else a.numpy() for a, k in zip(layers, keep)]
        else:
            wp.synchronize_device(self.device)
            arrays = list(layers)
        return RenderResult(*arrays, seconds=time.perf_counter() - t0, planes=planes, precision=precision,
                            lights=light_stats)


def _layers(b: dict) -> tuple:
    return b["beauty"], b["fog"], b["surf"], b["depth"], b["fill"], b["shaded"]


def _copied(st: LightStats) -> LightStats:
    # a shallow copy, so that a frame's stats are its own (copy.copy costs a few microseconds)
    out = object.__new__(LightStats)
    out.__dict__.update(st.__dict__)
    return out


def _run_ops(ops: list):
    for op in ops:
        if isinstance(op, wp.array):
            op.zero_()
        else:
            op.launch()


def render(scene: Scene, device: str = "cpu", **kwargs) -> RenderResult:
    r = Renderer(scene, device=device)
    try:
        return r.render(**kwargs)
    finally:
        r.close()
