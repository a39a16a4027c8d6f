"""Anti-aliasing by adaptive multisampling: an aa x aa frame lit where the image needs it.

An aa frame (with its fog at the output's resolution) is a plain frame at the output's resolution
(fog, and the surfaces lit at each pixel's centre) refined from a surfaces-only frame of aa x aa
samples per pixel, the way multisampling hardware shades a triangle once per pixel:

1. ``coherence`` (once per pair of traced g-buffers): a pixel is coherent (``base`` 1) where its
   samples and its centre (the plain frame's ray) all see one plane of one surface, or all the
   background; ``nearest`` is the nearest of its samples' depths (the output's depth layer).
2. ``select`` (every frame, from the plain frame's surface layer, the guide): a coherent pixel
   stays so unless its centre's light differs from one of its four neighbours' by more than
   CONTRAST of the brighter (a shadow, cookie or spot edge, or a noise texture's detail: the light
   varies across it). The others are listed: their samples are lit (plane_kernel's surfaces-only
   path, ``samples`` > 0) and
3. ``resolve_edges`` makes them from their samples (fogvol.render.resample's resolve) in place of
   the plain frame's.

A coherent pixel keeps its centre's light, which is the mean of the light over the pixel where it
varies linearly across it; where every pixel is listed the frame is the supersampled one. The
list is made in the CPU's row bands, each band listing its pixels in a range of its own (a CPU's
atomic add is a plain read-modify-write), and then joined on the host (``join``); a GPU lists in
one launch and its launches run over every pixel, those past the list's end returning at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .device import View
from .resample import DEPTH_SIGMA, SplitLayers, resolve_samples

PLANE_TOLERANCE = 1.0e-4  # a point off the first sample's plane by this fraction of its depth: another surface
NORMAL_COS = 0.999  # normals further apart than this (about 2.6 degrees): another surface
CONTRAST = 1.0 / 16.0  # a neighbour's light this fraction of the brighter one away: the light varies


@wp.func
def seen_point(view: View, fx: float, fy: float, d: float):
    # the point at view depth d on the ray through (fx, fy) of the image (in pixels, x right, y
    # down; integers are pixel centres), relative to the camera
    sx = fx * view.dsx + view.sx0
    sy = fy * view.dsy + view.sy0
    return d * (view.fwd + sx * view.right + sy * view.up)


@wp.func
def same_surface(view: View, d0: float, p0: wp.vec3, n0: wp.vec3, a0: wp.vec3, d: float, p: wp.vec3, n: wp.vec3,
                 a: wp.vec3):
    # whether a sample sees the first sample's surface: both the background, or one albedo, about
    # one normal and a point on the first's plane
    if d0 >= view.far or d >= view.far:
        return d0 >= view.far and d >= view.far
    if a[0] != a0[0] or a[1] != a0[1] or a[2] != a0[2]:
        return False
    return wp.dot(n, n0) >= NORMAL_COS and wp.abs(wp.dot(p - p0, n0)) <= PLANE_TOLERANCE * d0


@wp.kernel(enable_backward=False, module="unique")
def coherence(y0: int, n: int, view: View, depth: wp.array2d(dtype=float), normal: wp.array2d(dtype=wp.vec3),
              albedo: wp.array2d(dtype=wp.vec3), guide_depth: wp.array2d(dtype=float), base: wp.array2d(dtype=int),
              nearest: wp.array2d(dtype=float)):
    # per output pixel (x, y) of its n x n samples (view, depth, normal, albedo: the samples')
    ty, x = wp.tid()
    y = ty + y0
    sx = x * n
    sy = y * n
    d0 = depth[sy, sx]
    p0 = seen_point(view, float(sx), float(sy), d0)
    n0 = normal[sy, sx]
    a0 = albedo[sy, sx]
    coherent = bool(True)
    near = d0
    for k in range(1, n * n):
        px = sx + k % n
        py = sy + k / n
        d = depth[py, px]
        near = wp.min(near, d)
        if not same_surface(view, d0, p0, n0, a0, d, seen_point(view, float(px), float(py), d), normal[py, px],
                            albedo[py, px]):
            coherent = False
    # the centre's ray (the plain frame's) sees the same plane, or the background with them
    c = float(n - 1) * 0.5
    dc = guide_depth[y, x]
    if coherent and not same_surface(view, d0, p0, n0, a0, dc, seen_point(view, float(sx) + c, float(sy) + c, dc),
                                     n0, a0):
        coherent = False
    base[y, x] = wp.where(coherent, 1, 0)
    nearest[y, x] = near


@wp.func
def differs(c: wp.vec3, o: wp.vec3):
    top = wp.max(wp.max(wp.max(c[0], c[1]), wp.max(c[2], o[0])), wp.max(o[1], o[2]))
    gap = wp.max(wp.max(wp.abs(c[0] - o[0]), wp.abs(c[1] - o[1])), wp.abs(c[2] - o[2]))
    return gap > CONTRAST * top


@wp.func
def varies(guide: wp.array2d(dtype=wp.vec3), x: int, y: int):
    # whether the guide's light at (x, y) differs from one of its four neighbours'
    H = guide.shape[0]
    W = guide.shape[1]
    c = guide[y, x]
    if x > 0:
        if differs(c, guide[y, x - 1]):
            return True
    if x + 1 < W:
        if differs(c, guide[y, x + 1]):
            return True
    if y > 0:
        if differs(c, guide[y - 1, x]):
            return True
    if y + 1 < H:
        if differs(c, guide[y + 1, x]):
            return True
    return False


@wp.kernel(enable_backward=False, module="unique")
def select(y0: int, band: int, base: wp.array2d(dtype=int), guide: wp.array2d(dtype=wp.vec3),
           counters: wp.array(dtype=int), pixels: wp.array(dtype=wp.vec2i)):
    # per output pixel: listed where it is not coherent or its light varies; a band lists its
    # pixels from its first pixel's index on
    ty, x = wp.tid()
    y = ty + y0
    if base[y, x] == 0 or varies(guide, x, y):
        slot = wp.atomic_add(counters, band, 1)
        pixels[1 + y0 * guide.shape[1] + slot] = wp.vec2i(x, y)


@wp.kernel(enable_backward=False, module="unique")
def list_length(counters: wp.array(dtype=int), pixels: wp.array(dtype=wp.vec2i)):
    # a list made in one launch (a GPU's): its length in its header
    pixels[0] = wp.vec2i(counters[0], 0)


@wp.kernel(enable_backward=False, module="unique")
def clear_listed(first: int, n: int, pixels: wp.array(dtype=wp.vec2i), surf: wp.array2d(dtype=wp.vec3)):
    # the listed pixels' samples' surface layer, which the lights add to (the rest is not read)
    slot = wp.tid() + first
    if slot < pixels[0][0]:
        p = pixels[1 + slot]
        for k in range(n * n):
            surf[p[1] * n + k / n, p[0] * n + k % n] = wp.vec3(0.0)


@wp.kernel(enable_backward=False, module="unique")
def resolve_edges(first: int, n: int, pixels: wp.array(dtype=wp.vec2i), fog_lo: wp.array2d(dtype=wp.vec3),
                  depth_lo: wp.array2d(dtype=float), nearest: int, view_hi: View, background: wp.vec3,
                  sigma_t: float, surf_hi: wp.array2d(dtype=wp.vec3), depth_hi: wp.array2d(dtype=float),
                  surf: wp.array2d(dtype=wp.vec3), beauty: wp.array2d(dtype=wp.vec3),
                  fog_edges: wp.array(dtype=wp.vec3)):
    # the listed pixels from their samples, their fog upsampled from the fog's frame (fog_lo,
    # depth_lo; nearest: at the output's resolution): surf and beauty rewritten in the frame's
    # layers, the fog into fog_edges (the fog's frame may be the frame itself, which the other
    # listed pixels read)
    slot = wp.tid() + first
    if slot < pixels[0][0]:
        p = pixels[1 + slot]
        r = resolve_samples(p[0], p[1], n, fog_lo, depth_lo, DEPTH_SIGMA, nearest, view_hi, background, sigma_t,
                            surf_hi, depth_hi)
        fog_edges[slot] = r.fog
        surf[p[1], p[0]] = r.surface
        beauty[p[1], p[0]] = r.beauty


@wp.kernel(enable_backward=False, module="unique")
def place_edges(first: int, pixels: wp.array(dtype=wp.vec2i), fog_edges: wp.array(dtype=wp.vec3),
                fog: wp.array2d(dtype=wp.vec3)):
    slot = wp.tid() + first
    if slot < pixels[0][0]:
        p = pixels[1 + slot]
        fog[p[1], p[0]] = fog_edges[slot]


@dataclass(eq=False)
class Multisample:
    """An aa frame's per-pixel state and its list of pixels lit by samples, kept with the Renderer
    of its samples."""

    n: int
    base: wp.array  # (H, W) per output pixel: 1 coherent, 0 not (coherence)
    nearest: wp.array  # (H, W) the nearest of each pixel's samples' depths
    pixels: wp.array  # (1 + H W) the listed pixels (x, y), their count first (select)
    counters: wp.array  # per band of select's launch: the pixels it listed
    fog_edges: wp.array  # (H W) the listed pixels' fog (resolve_edges)
    traced_for: tuple | None = None  # the g-buffers coherence last ran on (see stale)
    length: int | None = None  # the list's length, where it was joined on the host (a CPU's)

    @staticmethod
    def new(n: int, W: int, H: int, bands: int, device) -> "Multisample":
        """For a frame of W x H samples, n x n per output pixel, listed in ``bands`` row bands."""
        w, h = W // n, H // n
        return Multisample(n, base=wp.empty((h, w), dtype=int, device=device),
                           nearest=wp.empty((h, w), dtype=float, device=device),
                           pixels=wp.zeros(1 + h * w, dtype=wp.vec2i, device=device),
                           counters=wp.zeros(bands, dtype=int, device=device),
                           fog_edges=wp.empty(h * w, dtype=wp.vec3, device=device))

    def fits(self, n: int, W: int, H: int) -> bool:
        return self.n == n and self.base.shape == (H // n, W // n)

    @property
    def capacity(self) -> int:
        return self.fog_edges.shape[0]

    def stale(self, *gbuffers) -> bool:
        """Whether coherence must run (again): it last ran on other g-buffers than these objects;
        they are then taken as its own."""
        old = self.traced_for
        if old is not None and len(old) == len(gbuffers) and all(a is b for a, b in zip(old, gbuffers)):
            return False
        self.traced_for = gbuffers
        return True

    def coherence_inputs(self, view: View, depth, normal, albedo, guide) -> list:
        return [self.n, view, depth, normal, albedo, guide.depth, self.base, self.nearest]

    def select_inputs(self, band: int, guide) -> list:
        return [band, self.base, guide.surface, self.counters, self.pixels]

    def join(self, bands: list):
        """The bands' lists as one (a CPU's: its arrays are host memory); ``bands``: (first row,
        band) of each band select ran in."""
        W = self.base.shape[1]
        p, c = self.pixels.numpy(), self.counters.numpy()
        joined = np.concatenate([p[1 + a * W:1 + a * W + c[b]] for a, b in bands] + [np.zeros((0, 2), np.int32)])
        p[1:1 + len(joined)] = joined
        p[0] = (len(joined), 0)
        self.length = len(joined)

    def listed(self) -> np.ndarray:
        """(H, W) bool: the pixels the last frame listed (reads them back)."""
        p = self.pixels.numpy()
        out = np.zeros(self.base.shape, bool)
        xy = p[1:1 + p[0][0]]
        out[xy[:, 1], xy[:, 0]] = True
        return out


@dataclass(eq=False)
class Guide:
    """What a Renderer of samples refines (its ``multisample``): its samples per pixel a side and
    the plain frame's surface and depth layers (on the device)."""

    n: int
    surface: wp.array
    depth: wp.array


def resolve(ms: Multisample, frame, samples, view_hi: View, scene, device, bands, fog_lo, depth_lo):
    """The aa frame's layers (a SplitLayers) from the frame made so far (a RenderResult or
    SplitLayers at the output's resolution), its adaptively lit ``samples`` (with no beauty) and
    the fog's frame (``fog_lo``, ``depth_lo``: at the output's or the fog's resolution), all on
    ``device``: ``frame``'s layers, rewritten in place at the listed pixels, with the nearest
    samples' depth (a copy: ``ms`` keeps its own while the g-buffers stay)."""
    todo = ms.capacity if ms.length is None else ms.length

    def run(kernel, inputs):
        def launch(a, b, band):
            wp.launch(kernel, dim=b - a, inputs=[a] + inputs, device=device)

        # one band per thread: a launch's Python side is much of so little work
        bands.run(kernel, todo, launch, bands.threads)

    nearest = int(fog_lo.shape == frame.fog.shape)
    run(resolve_edges, [ms.n, ms.pixels, fog_lo, depth_lo, nearest, view_hi, wp.vec3(*scene.render.background),
                        float(scene.medium.sigma_t), samples.surface, samples.depth, frame.surface, frame.beauty,
                        ms.fog_edges])
    run(place_edges, [ms.pixels, ms.fog_edges, frame.fog])
    return SplitLayers(beauty=frame.beauty, fog=frame.fog, surface=frame.surface, depth=wp.clone(ms.nearest),
                       fill=frame.fill, shaded=frame.shaded)
