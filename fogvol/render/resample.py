"""Fog at another resolution than the surfaces, and the resolve of samples.

``fog_scale`` (1, 1/2 or 1/4) shades the sampling planes at that fraction of the output
resolution. Such a frame is made by two Renderers of the same scene (fogvol.render.split_frame):
one at the output's resolution with every light lighting surfaces only (primary rays, surfaces,
depth), one at the fog's resolution for the planes. The fog is brought to the surfaces'
resolution by a joint bilateral upsampling guided by both depth buffers (each high-resolution
pixel takes the bilinear neighbours of its low-resolution position whose depth is within a few
percent of its own, or the neighbour nearest its depth when none is: fog never bleeds across a
depth edge; fog shaded at the surfaces' resolution takes the one neighbour of matching depth
nearest the pixel instead, so that it is not blurred), added to the surfaces, and resolved to
the output pixels. ``aa = N`` then refines the frame at N x N samples per pixel where it needs
them (fogvol.render.multisample), each listed pixel resolved from its samples by
``resolve_samples``, the same resolve:

* beauty, fog and surface: the mean of the samples (a box filter);
* depth: the nearest of the samples (a compositing tool's depth stays a surface's);
* cost (fill and shaded): the fragments the fog's planes rasterized and shaded, spread evenly
  over the output pixels each fog pixel covers, so that their sums are the frame's fragments.
"""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

from ..launch import RESOLVE_NS
from .device import View
from .kernels import background_seen

DEPTH_SIGMA = 0.05  # relative depth difference at which a fog sample's weight halves (1 / (1 + g^4))


@wp.func
def tap(k: int, gx: int, gy: int, wl: int, hl: int):
    # bilinear neighbour k (0-3: x fastest) of the cell at (gx, gy), clamped to the grid
    return wp.vec2i(wp.clamp(gx + k % 2, 0, wl - 1), wp.clamp(gy + k / 2, 0, hl - 1))


@wp.func
def tap_weight(k: int, fx: float, fy: float):
    # its bilinear weight at the fractions (fx, fy) of the cell
    return wp.where(k % 2 == 0, 1.0 - fx, fx) * wp.where(k / 2 == 0, 1.0 - fy, fy)


@wp.func
def upsampled(fog: wp.array2d(dtype=wp.vec3), depth_lo: wp.array2d(dtype=float), d: float, x: int, y: int,
              W: int, H: int, sigma: float, nearest: int):
    # the fog at pixel (x, y) of a W x H grid whose depth is d, from the fog's grid and depths.
    # nearest = 1: the one neighbour of matching depth nearest the pixel (the fog pixel it lies
    # in, away from depth edges), for fog shaded at the output's resolution (aa): a bilinear
    # filter there would blur it
    hl = fog.shape[0]
    wl = fog.shape[1]
    inv_gap = 1.0 / (sigma * wp.max(d, 1.0e-30))
    if nearest != 0:
        # the fog pixel the sample lies in has the largest bilinear weight of the four (strictly,
        # for 1 to 4 samples a side): where its depth matches, it is the one the loop would take
        xc = x * wl / W
        yc = y * hl / H
        if wp.abs(depth_lo[yc, xc] - d) * inv_gap < 1.0:
            return fog[yc, xc]
    # the pixel centre in the low-resolution grid, and its four bilinear neighbours
    u = (float(x) + 0.5) * float(wl) / float(W) - 0.5
    v = (float(y) + 0.5) * float(hl) / float(H) - 0.5
    gx = int(wp.floor(u))
    gy = int(wp.floor(v))
    fx = u - float(gx)
    fy = v - float(gy)
    if nearest != 0:
        near = wp.vec3(0.0)
        near_w = float(-1.0)
        for k in range(4):
            t = tap(k, gx, gy, wl, hl)
            xi = t[0]
            yi = t[1]
            wxy = tap_weight(k, fx, fy)
            if wp.abs(depth_lo[yi, xi] - d) * inv_gap < 1.0 and wxy > near_w:
                near_w = wxy
                near = fog[yi, xi]
        if near_w >= 0.0:
            return near
    acc = wp.vec3(0.0)
    wsum = float(0.0)
    for k in range(4):
        t = tap(k, gx, gy, wl, hl)
        xi = t[0]
        yi = t[1]
        wxy = tap_weight(k, fx, fy)
        gap = wp.abs(depth_lo[yi, xi] - d) * inv_gap
        g2 = gap * gap
        w = wxy / (1.0 + g2 * g2)
        acc = acc + w * fog[yi, xi]
        wsum = wsum + w
    if wsum > 1.0e-4:
        return acc / wsum
    # every neighbour across a depth edge: the one nearest in depth (the first of equal gaps)
    best = wp.vec3(0.0)
    best_gap = float(1.0e30)
    for k in range(4):
        t = tap(k, gx, gy, wl, hl)
        xi = t[0]
        yi = t[1]
        gap = wp.abs(depth_lo[yi, xi] - d) * inv_gap
        if gap < best_gap:
            best_gap = gap
            best = fog[yi, xi]
    return best


@wp.kernel(enable_backward=False, module="unique")
def joint_upsample(y0: int, fog: wp.array2d(dtype=wp.vec3), depth_lo: wp.array2d(dtype=float),
                   depth_hi: wp.array2d(dtype=float), sigma: float, nearest: int, out: wp.array2d(dtype=wp.vec3)):
    # the upsampling alone, pixel by pixel of depth_hi's grid (the cost model's listing mirrors it)
    ty, x = wp.tid()
    y = ty + y0
    out[y, x] = upsampled(fog, depth_lo, depth_hi[y, x], x, y, out.shape[1], out.shape[0], sigma, nearest)


@wp.struct
class Resolved:
    fog: wp.vec3
    surface: wp.vec3
    beauty: wp.vec3
    depth: float


@wp.func
def resolve_samples(x: int, y: int, n: int, fog_lo: wp.array2d(dtype=wp.vec3), depth_lo: wp.array2d(dtype=float),
                    sigma: float, nearest: int, view_hi: View, background: wp.vec3, sigma_t: float,
                    surf_hi: wp.array2d(dtype=wp.vec3), depth_hi: wp.array2d(dtype=float)):
    # output pixel (x, y) from its n x n samples, each sample's fog upsampled where it is needed
    # and its beauty composited: colours by their mean, depth by the nearest
    H = depth_hi.shape[0]
    W = depth_hi.shape[1]
    f = wp.vec3(0.0)
    s = wp.vec3(0.0)
    b = wp.vec3(0.0)
    d = float(1.0e30)
    for k in range(n * n):
        yi = y * n + k / n
        xi = x * n + k % n
        dk = depth_hi[yi, xi]
        fk = upsampled(fog_lo, depth_lo, dk, xi, yi, W, H, sigma, nearest)
        f = f + fk
        sk = surf_hi[yi, xi]
        s = s + sk
        b = b + (sk + background_seen(view_hi, xi, yi, dk, background, sigma_t)) + fk
        d = wp.min(d, dk)
    inv = 1.0 / float(n * n)
    r = Resolved()
    r.fog = f * inv
    r.surface = s * inv
    r.beauty = b * inv
    r.depth = d
    return r


@wp.kernel(enable_backward=False, module="unique")
def upsample_resolve(y0: int, n: int, fog_lo: wp.array2d(dtype=wp.vec3), depth_lo: wp.array2d(dtype=float),
                     sigma: float, nearest: int, view_hi: View, background: wp.vec3, sigma_t: float,
                     surf_hi: wp.array2d(dtype=wp.vec3), depth_hi: wp.array2d(dtype=float),
                     fill_lo: wp.array2d(dtype=float), shaded_lo: wp.array2d(dtype=float),
                     fog: wp.array2d(dtype=wp.vec3), surf: wp.array2d(dtype=wp.vec3), beauty: wp.array2d(dtype=wp.vec3),
                     depth: wp.array2d(dtype=float), fill: wp.array2d(dtype=float), shaded: wp.array2d(dtype=float)):
    # an output pixel from its n x n samples (resolve_samples; the surfaces' render makes no
    # beauty), and its share of the fragments of the fog pixel it lies in. Fog given at the
    # samples' resolution (nearest = 1, its own depths) is taken as it is: this is then the
    # resolve alone
    ty, x = wp.tid()
    y = ty + y0
    r = resolve_samples(x, y, n, fog_lo, depth_lo, sigma, nearest, view_hi, background, sigma_t, surf_hi, depth_hi)
    fog[y, x] = r.fog
    surf[y, x] = r.surface
    beauty[y, x] = r.beauty
    depth[y, x] = r.depth
    hl = fill_lo.shape[0]
    wl = fill_lo.shape[1]
    ly = wp.min(y * hl / fill.shape[0], hl - 1)
    lx = wp.min(x * wl / fill.shape[1], wl - 1)
    share = float(hl * wl) / float(fill.shape[0] * fill.shape[1])
    fill[y, x] = fill_lo[ly, lx] * share
    shaded[y, x] = shaded_lo[ly, lx] * share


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


def combine(fog_frame, surf_frame, surf_view, scene, device, bands) -> SplitLayers:
    """The output layers of ``scene``'s split frame from the fog Renderer's frame and the surfaces
    Renderer's (both with their layers on ``device``, as from render(to_host=False); the
    surfaces' frame, at aa x aa the scene's resolution (aa = 1 for split frames, which multisample
    refines), has no beauty: it is composited here, from
    its ``surf_view``, the scene's background and the medium's sigma_t); each launch in the CPU's
    row ``bands`` (fogvol.launch.Bands)."""
    W, H = scene.camera.resolution
    aa = surf_frame.depth.shape[1] // W

    def run(kernel, shape, inputs):
        def launch(a, b, band):
            wp.launch(kernel, dim=(b - a, shape[1]), inputs=[a] + inputs, device=device)

        bands.run(kernel, shape[0], launch, work=shape[0] * shape[1] * aa * aa * RESOLVE_NS)

    nearest = int(fog_frame.depth.shape == (H, W))
    out = SplitLayers(*(wp.empty((H, W), dtype=t, device=device) for t in (wp.vec3, wp.vec3, wp.vec3, float, float,
                                                                              float)))
    backdrop = [wp.vec3(*scene.render.background), float(scene.medium.sigma_t)]
    run(upsample_resolve, (H, W), [aa, fog_frame.fog, fog_frame.depth, DEPTH_SIGMA, nearest, surf_view, *backdrop,
                                   surf_frame.surface, surf_frame.depth, fog_frame.fill, fog_frame.shaded, out.fog,
                                   out.surface, out.beauty, out.depth, out.fill, out.shaded])
    return out


def surfaces_scene(scene, aa: int = 1):
    """The scene of a split frame's surfaces: at aa x aa the output's resolution, every light
    lighting surfaces only, rendered without splitting again."""
    W, H = scene.camera.resolution
    return scene.replace(camera=scene.camera.replace(resolution=(W * aa, H * aa)), render=plain_settings(scene),
                         lights=[l.replace(volumetric=False) if l.volumetric else l for l in scene.lights])


def fog_scene(scene, fog_scale: float):
    """The scene of a split frame's fog: at fog_scale of the output's resolution with black
    meshes (they cut the planes and cast shadows, and the kernel does not light a black surface,
    which the frame takes from the surfaces' render instead)."""
    black = [m.replace(albedo=(0.0, 0.0, 0.0)) for m in scene.meshes]
    res = fog_resolution(scene.camera.resolution, fog_scale)
    return scene.replace(camera=scene.camera.replace(resolution=res), render=plain_settings(scene), meshes=black)


def plain_settings(scene):
    """The scene's [render] settings without fog_scale and aa."""
    return scene.render.replace(fog_scale=1.0, aa=1)


def split_scenes(scene, fog_scale: float, aa: int) -> tuple:
    """(surfaces_scene(scene, aa), fog_scene(scene, fog_scale))."""
    return surfaces_scene(scene, aa), fog_scene(scene, fog_scale)
