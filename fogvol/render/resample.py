"""Fog at another resolution than the surfaces, and anti-aliasing.

``fog_scale`` (1, 1/2 or 1/4) shades the sampling planes at that fraction of the output
resolution; ``aa = N`` traces the primary rays, the surfaces and the depth buffer at N x N
samples per output pixel. A frame with either is made by two Renderers of the same scene: one at
N x N the output resolution with every light lighting surfaces only (primary rays, surfaces,
depth), one at the fog's resolution for the planes. The fog is brought to the surfaces'
resolution by a joint bilateral upsampling guided by both depth buffers (each high-resolution
pixel takes the bilinear neighbours of its low-resolution position whose depth is within a
few percent of its own, or the neighbour nearest its depth when none is: fog never bleeds across
a depth edge; fog shaded at the output's resolution, as with aa alone, takes the one neighbour
of matching depth nearest the pixel instead, so that it is not blurred), added to the surfaces,
and the whole resolved to the output pixels:

* beauty, fog and surface: the mean of the N x N samples (a box filter);
* depth: the nearest of the N x N samples (a compositing tool's depth stays a surface's);
* cost (fill and shaded): the fragments the fog's planes rasterized and shaded, spread evenly
  over the output pixels each fog pixel covers, so that their sums are the frame's fragments.

The two Renderers keep their own shadow maps (each renders a map for a light with one).
"""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

DEPTH_SIGMA = 0.05  # relative depth difference at which a fog sample's weight halves (1 / (1 + g^4))


@wp.kernel(enable_backward=False, module="unique")
def joint_upsample(y0: int, fog: wp.array2d(dtype=wp.vec3), depth_lo: wp.array2d(dtype=float),
                   depth_hi: wp.array2d(dtype=float), sigma: float, nearest: int, out: wp.array2d(dtype=wp.vec3)):
    # nearest = 1: the one neighbour of matching depth nearest the pixel (the fog pixel it lies in,
    # away from depth edges), for fog shaded at the output's resolution (aa): a bilinear filter
    # there would blur it
    ty, x = wp.tid()
    y = ty + y0
    hl = fog.shape[0]
    wl = fog.shape[1]
    # the pixel centre in the low-resolution grid, and its four bilinear neighbours
    u = (float(x) + 0.5) * float(wl) / float(out.shape[1]) - 0.5
    v = (float(y) + 0.5) * float(hl) / float(out.shape[0]) - 0.5
    gx = int(wp.floor(u))
    gy = int(wp.floor(v))
    fx = u - float(gx)
    fy = v - float(gy)
    d = depth_hi[y, x]
    acc = wp.vec3(0.0)
    wsum = float(0.0)
    best = wp.vec3(0.0)
    best_gap = float(1.0e30)
    near = wp.vec3(0.0)
    near_w = float(-1.0)
    for k in range(4):
        dx = k % 2
        dy = k / 2
        xi = wp.clamp(gx + dx, 0, wl - 1)
        yi = wp.clamp(gy + dy, 0, hl - 1)
        wx = wp.where(dx == 0, 1.0 - fx, fx)
        wy = wp.where(dy == 0, 1.0 - fy, fy)
        dl = depth_lo[yi, xi]
        gap = wp.abs(dl - d) / (sigma * wp.max(d, 1.0e-30))
        g2 = gap * gap
        w = wx * wy / (1.0 + g2 * g2)
        acc = acc + w * fog[yi, xi]
        wsum = wsum + w
        if gap < best_gap:
            best_gap = gap
            best = fog[yi, xi]
        if gap < 1.0 and wx * wy > near_w:
            near_w = wx * wy
            near = fog[yi, xi]
    if nearest != 0 and near_w >= 0.0:
        out[y, x] = near
    elif wsum > 1.0e-4:
        out[y, x] = acc / wsum
    else:
        out[y, x] = best


@wp.kernel(enable_backward=False, module="unique")
def resolve_samples(y0: int, n: int, fog_hi: wp.array2d(dtype=wp.vec3), surf_hi: wp.array2d(dtype=wp.vec3),
                    beauty_hi: wp.array2d(dtype=wp.vec3), depth_hi: wp.array2d(dtype=float),
                    fog: wp.array2d(dtype=wp.vec3), surf: wp.array2d(dtype=wp.vec3), beauty: wp.array2d(dtype=wp.vec3),
                    depth: wp.array2d(dtype=float)):
    # an output pixel from its n x n samples: colours by their mean, depth by the nearest
    ty, x = wp.tid()
    y = ty + y0
    f = wp.vec3(0.0)
    s = wp.vec3(0.0)
    b = wp.vec3(0.0)
    d = float(1.0e30)
    for k in range(n * n):
        yi = y * n + k / n
        xi = x * n + k % n
        f = f + fog_hi[yi, xi]
        s = s + surf_hi[yi, xi]
        b = b + beauty_hi[yi, xi] + fog_hi[yi, xi]
        d = wp.min(d, depth_hi[yi, xi])
    inv = 1.0 / float(n * n)
    fog[y, x] = f * inv
    surf[y, x] = s * inv
    beauty[y, x] = b * inv
    depth[y, x] = d


@wp.kernel(enable_backward=False, module="unique")
def spread_counts(y0: int, fill_lo: wp.array2d(dtype=float), shaded_lo: wp.array2d(dtype=float),
                  fill: wp.array2d(dtype=float), shaded: wp.array2d(dtype=float)):
    # each output pixel's share of the fragments of the fog pixel it lies in
    ty, x = wp.tid()
    y = ty + y0
    hl = fill_lo.shape[0]
    wl = fill_lo.shape[1]
    yi = wp.min(y * hl / fill.shape[0], hl - 1)
    xi = wp.min(x * wl / fill.shape[1], wl - 1)
    share = float(hl * wl) / float(fill.shape[0] * fill.shape[1])
    fill[y, x] = fill_lo[yi, xi] * share
    shaded[y, x] = shaded_lo[yi, xi] * share


def fog_resolution(resolution: tuple, fog_scale: float) -> tuple:
    w, h = resolution
    return max(1, int(round(w * fog_scale))), max(1, int(round(h * fog_scale)))


@dataclass
class SplitLayers:
    """The output layers of a split frame, on the device."""

    beauty: wp.array
    fog: wp.array
    surface: wp.array
    depth: wp.array
    fill: wp.array
    shaded: wp.array


def combine(fog_frame, surf_frame, resolution: tuple, aa: int, device, bands) -> SplitLayers:
    """The output layers from the fog Renderer's frame and the surfaces Renderer's (both with
    their layers on ``device``, as from render(to_host=False)); each launch in the CPU's row
    ``bands`` (fogvol.launch.Bands)."""
    W, H = resolution

    def run(kernel, shape, inputs):
        def launch(a, b, band):
            wp.launch(kernel, dim=(b - a, shape[1]), inputs=[a] + inputs, device=device)

        bands.run(kernel, shape[0], launch)

    hi = surf_frame.depth.shape
    fog_hi = wp.empty(hi, dtype=wp.vec3, device=device)
    nearest = int(fog_frame.depth.shape == (H, W))
    run(joint_upsample, hi, [fog_frame.fog, fog_frame.depth, surf_frame.depth, DEPTH_SIGMA, nearest, fog_hi])
    out = SplitLayers(*(wp.empty((H, W), dtype=t, device=device) for t in (wp.vec3, wp.vec3, wp.vec3, float, float,
                                                                              float)))
    # the surfaces Renderer's beauty is its surfaces and the background seen through the fog
    run(resolve_samples, (H, W), [aa, fog_hi, surf_frame.surface, surf_frame.beauty, surf_frame.depth, out.fog,
                                  out.surface, out.beauty, out.depth])
    run(spread_counts, (H, W), [fog_frame.fill, fog_frame.shaded, out.fill, out.shaded])
    return out


def split_scenes(scene, fog_scale: float, aa: int) -> tuple:
    """(surfaces, fog): the scenes of a split frame's two Renderers, each rendering its part
    without splitting again; the surfaces' at aa x aa the output's resolution with every light
    lighting surfaces only, the fog's at fog_scale of it."""
    W, H = scene.camera.resolution
    plain = scene.render.replace(fog_scale=1.0, aa=1)
    surf = scene.replace(camera=scene.camera.replace(resolution=(W * aa, H * aa)), render=plain,
                         lights=[l.replace(volumetric=False) if l.volumetric else l for l in scene.lights])
    fog = scene.replace(camera=scene.camera.replace(resolution=fog_resolution((W, H), fog_scale)), render=plain)
    return surf, fog
