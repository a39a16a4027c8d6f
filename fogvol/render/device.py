"""The frame's device-side pieces: the structs its kernels share (the view, a light's frame, a
launch's index split) and the small functions the plane kernel is made of (a pixel's ray, its
clip to the light volume, the planes' slabs and their transmittance)."""

from __future__ import annotations

import warp as wp

from ..precision import fma, fmax
from ..textures import fetch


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
    fall_h: float  # falloffdist: an inverse-square light's floor of a ray's distance (radial_slab)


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
def radial_slab(u_a: float, u_b: float, h: float, sigma_t: float):
    # (u_m, W): a slab's sample and in-scatter weight for a light falling off as 1 / q^2, q^2 =
    # h^2 + u^2, u the distance along the ray from its closest approach to the light (u_a < u_b
    # the slab's ends, h that approach floored at falloffdist). With u = h tan(xi), du / q^2 =
    # dxi / h: in xi the peak at the light is flat, so the slab's integral of the inverse square
    # and the transmittance, int exp(-sigma_t (u - u_a)) G / q^2 du for a slowly varying G, is
    # (xi_b - xi_a) / h x G(u_m) exp(-sigma_t (u_m - u_a)) with u_m at the slab's middle in xi
    # (the equiangular midpoint); the fragment's light there is G / q^2, so W carries q_m^2. The
    # angle is an atan2 of the difference (no cancellation of two near pi/2 angles), and tan of
    # the middle angle is (sin a + sin b) / (cos a + cos b). Far from the light (h >> u_b - u_a)
    # this is the midpoint rule.
    q_a = wp.sqrt(fma(h, h, u_a * u_a))
    q_b = wp.sqrt(fma(h, h, u_b * u_b))
    u_m = (u_a * q_b + u_b * q_a) / (q_a + q_b)
    dxi = wp.atan2(h * (u_b - u_a), fma(h, h, u_a * u_b))
    return wp.vec2(u_m, dxi / h * fma(h, h, u_m * u_m) * wp.exp(-sigma_t * (u_m - u_a)))


@wp.func(inline=True)
def plane_sample(bounds: wp.array(dtype=float), k: int, j: float):
    # the view depth plane k samples: bounds[k] + j (bounds[k+1] - bounds[k])
    b0 = fetch(bounds, k)
    return fma(j, fetch(bounds, k + 1) - b0, b0)


@wp.func(inline=True)
def slab_start(bounds: wp.array(dtype=float), k: int, j: float):
    # where plane k's slab begins: its bound shifted with the sample by (j - 1/2) of its spacing,
    # so that every sample stays at the middle of its slab. (Slabs [bounds[k], bounds[k+1]] with
    # off-centre samples would make the rule first order in the plane spacing, an error
    # ~ (1/2 - j) sigma_t ds that does not average out.) The ends stay where they are: plane 0's
    # slab begins at bounds[0], and bounds repeats its last entry, so the last slab ends at it;
    # shifted, they would leave (j - 1/2) of a slab uncovered at one end and add as much past
    # the other, again first order wherever the light is on at the ends (a camera inside an
    # omni light's volume). j = 1/2 gives bounds[k] exactly.
    b0 = fetch(bounds, k)
    if k == 0:
        return b0
    return fmax(fma(j - 0.5, fetch(bounds, k + 1) - b0, b0), 0.0)


@wp.func(inline=True)
def slab_sample(bounds: wp.array(dtype=float), k: int, j: float):
    # the middle of plane k's slab: unequal (equiangular) slabs shifted by (j - 1/2) of their
    # spacings have their middle off plane_sample by (j - 1/2) of half the spacings' difference,
    # a first-order error where the spacing changes fast; j = 1/2 is plane_sample exactly
    if j == 0.5:
        return plane_sample(bounds, k, j)
    return 0.5 * (slab_start(bounds, k, j) + slab_start(bounds, k + 1, j))


@wp.func(inline=True)
def lower_bound(bounds: wp.array(dtype=float), j: float, x: float, n: int):
    # smallest k in [0, n] whose slab_sample is >= x (the equiangular planes')
    lo = int(0)
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if slab_sample(bounds, mid, j) < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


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
def inside_clips(p: wp.vec3, c0: wp.vec4, c1: wp.vec4, c2: wp.vec4, c3: wp.vec4, c4: wp.vec4, c5: wp.vec4):
    # whether the view-space point p is inside the six clip planes (c . (p, 1) <= 0, as
    # clip_interval keeps a ray's depths)
    d0 = wp.max(fma(c0[2], p[2], fma(c0[1], p[1], fma(c0[0], p[0], c0[3]))),
                fma(c1[2], p[2], fma(c1[1], p[1], fma(c1[0], p[0], c1[3]))))
    d1 = wp.max(fma(c2[2], p[2], fma(c2[1], p[1], fma(c2[0], p[0], c2[3]))),
                fma(c3[2], p[2], fma(c3[1], p[1], fma(c3[0], p[0], c3[3]))))
    d2 = wp.max(fma(c4[2], p[2], fma(c4[1], p[1], fma(c4[0], p[0], c4[3]))),
                fma(c5[2], p[2], fma(c5[1], p[1], fma(c5[0], p[0], c5[3]))))
    return wp.max(d0, wp.max(d1, d2)) <= 0.0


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
