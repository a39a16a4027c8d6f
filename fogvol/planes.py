"""Light volumes, view-parallel sampling planes and their clipped polygons (host side, float64).

The light's bounding volume is a convex polyhedron of six half-spaces (the hardware's six user
clip planes): for a spot the pyramid of its outer superellipse's box between the depth window's
ends, for parallel rays the corresponding prism, for an omni light the cube around its cutoff
sphere. Planes are spaced uniformly in view depth through that volume's extent inside the camera
frustum (and in front of the farthest visible surface); each plane's fragments are the pixels
whose centre ray meets the plane inside the volume.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .light import Uberlight
from .memo import Memo, read_only
from .scene import Camera


_SHAPES = Memo(64)  # light_halfspaces by the light's shape (a moving light's are the same every frame)


def light_halfspaces(light: Uberlight) -> np.ndarray:
    """(6, 4) rows h with h . (p, 1) <= 0 inside, in light space (read-only: shared)."""
    key = (light.type, light.parallelrays) + tuple(float(x).hex() for x in (
        *light.depth_range, light.outer_width, light.outer_height, light.shearx, light.sheary))
    return _SHAPES.get(key, lambda: read_only(_light_halfspaces(light)))


def _light_halfspaces(light: Uberlight) -> np.ndarray:
    z0, z1 = light.depth_range
    if light.type == "omni":
        r = z1
        return np.array([[1, 0, 0, -r], [-1, 0, 0, -r], [0, 1, 0, -r], [0, -1, 0, -r],
                         [0, 0, 1, -r], [0, 0, -1, -r]], dtype=np.float64)
    A, B = light.outer_width, light.outer_height
    sx, sy = light.shearx, light.sheary
    if light.parallelrays:
        sides = [[1, 0, -sx, -A], [-1, 0, sx, -A], [0, 1, -sy, -B], [0, -1, sy, -B]]
    else:
        sides = [[1, 0, -(sx + A), 0], [-1, 0, sx - A, 0], [0, 1, -(sy + B), 0], [0, -1, sy - B, 0]]
    return np.array(sides + [[0, 0, -1, z0], [0, 0, 1, -z1]], dtype=np.float64)


def camera_halfspaces(cam: Camera) -> np.ndarray:
    """The view frustum in camera space (x right, y up, looking down -z)."""
    ty = cam.tan_half_fov
    tx = ty * cam.width / cam.height
    return np.array([[0, 0, 1, cam.near], [0, 0, -1, -cam.far], [1, 0, tx, 0], [-1, 0, tx, 0],
                     [0, 1, ty, 0], [0, -1, ty, 0]], dtype=np.float64)


def light_to_camera(light: Uberlight, cam: Camera) -> np.ndarray:
    """4x4 taking camera-space points to light space."""
    return light.to_light @ cam.to_world


def halfspaces_in_camera(light: Uberlight, cam: Camera) -> np.ndarray:
    h = light_halfspaces(light) @ light_to_camera(light, cam)
    # normalise rows so tolerances below are in units of length (np.linalg.norm's sums, without
    # its checks: a moving light's footprint is made every frame)
    n = h[:, :3]
    return h / np.sqrt(np.add.reduce(n * n, axis=1, keepdims=True))


_TRIPLES: dict = {}


def polyhedron_vertices(h: np.ndarray) -> np.ndarray:
    """Vertices of the bounded convex polyhedron {p: h . (p, 1) <= 0} (rows of h normalised).

    Each triple of planes n . p = -d meets at p = -(d_i n_j x n_k + d_j n_k x n_i + d_k n_i x n_j)
    / (n_i . n_j x n_k) (Cramer's rule, from the pairs' cross products), as the renderer's
    footprint kernel (fogvol.render.footprint) computes it; this is its reference."""
    n = len(h)
    if n not in _TRIPLES:
        _TRIPLES[n] = np.array(list(itertools.combinations(range(n), 3))).T
    i, j, k = _TRIPLES[n]
    nrm, d = h[:, :3], h[:, 3]
    cross = np.cross(nrm[:, None, :], nrm[None, :, :])  # (n, n, 3): n_a x n_b
    det = np.einsum("tc,tc->t", nrm[i], cross[j, k])
    ok = np.abs(det) > 1e-12
    if not np.any(ok):
        return np.zeros((0, 3))
    i, j, k, det = i[ok], j[ok], k[ok], det[ok]
    p = -(d[i, None] * cross[j, k] + d[j, None] * cross[k, i] + d[k, None] * cross[i, j]) / det[:, None]
    scale = 1.0 + np.abs(p).max(axis=1)
    inside = np.all(p @ nrm.T + d <= 1e-9 * scale[:, None], axis=1)
    return p[inside]


@dataclass
class LightFootprint:
    """Where a light's volume is on screen and in view depth."""

    halfspaces: np.ndarray  # (6, 4) in camera space, rows normalised
    z_near: float  # view-depth extent of volume within the camera frustum
    z_far: float
    rect: tuple  # scissor (x0, y0, x1, y1), pixels, half-open
    visible: bool

    @property
    def pixels(self) -> int:
        x0, y0, x1, y1 = self.rect
        return (x1 - x0) * (y1 - y0)


def view_depth(point, cam: Camera) -> float:
    """The view depth (distance in front of the camera, along its axis) of a world-space point."""
    return -float((np.linalg.inv(cam.to_world) @ np.append(np.asarray(point, np.float64), 1.0))[2])


def footprint(light: Uberlight, cam: Camera) -> LightFootprint:
    h = halfspaces_in_camera(light, cam)
    verts = polyhedron_vertices(np.vstack([h, camera_halfspaces(cam)]))
    if len(verts) == 0:
        return LightFootprint(h, 0.0, 0.0, (0, 0, 0, 0), False)
    depth = -verts[:, 2]
    ty = cam.tan_half_fov
    tx = ty * cam.width / cam.height
    sx = verts[:, 0] / np.maximum(depth, 1e-300) / tx
    sy = verts[:, 1] / np.maximum(depth, 1e-300) / ty
    px = (sx + 1.0) * 0.5 * cam.width
    py = (1.0 - sy) * 0.5 * cam.height
    return footprint_of(h, cam, float(depth.min()), float(depth.max()), float(px.min()), float(px.max()),
                        float(py.min()), float(py.max()))


def footprint_of(h: np.ndarray, cam: Camera, z0: float, z1: float, px0: float, px1: float, py0: float,
                 py1: float) -> LightFootprint:
    """The footprint of a light volume (half-spaces ``h``) whose clipped vertices span view depths
    [z0, z1] and pixel coordinates [px0, px1] x [py0, py1]: a scissor one pixel wider on each
    side, clipped to the image (fogvol.render.footprint's kernel finds the same extents)."""
    def clip(v, hi):  # (clamped before rounding: a vertex near the eye plane can lie far off screen)
        return min(max(v, 0), hi)

    W, H = cam.width, cam.height
    x0, x1 = (min(max(v, -2.0), W + 2.0) for v in (px0, px1))
    y0, y1 = (min(max(v, -2.0), H + 2.0) for v in (py0, py1))
    rect = (clip(math.floor(x0) - 1, W), clip(math.floor(y0) - 1, H), clip(math.ceil(x1) + 1, W),
            clip(math.ceil(y1) + 1, H))
    zn, zf = max(z0, cam.near), min(z1, cam.far)
    visible = rect[2] > rect[0] and rect[3] > rect[1] and zf > zn
    return LightFootprint(h, zn, zf, rect, visible)


@dataclass
class PlaneSet:
    """N slabs [bounds[k], bounds[k+1]] in view depth; plane k samples bounds[k] + j (bounds[k+1] - bounds[k]).

    With an interleaved offset j != 1/2 the renderer shifts each slab with its sample by (j - 1/2)
    of its spacing, so the sample stays at the slab's middle and the rule stays second order.

    ``uniform``: equal slabs (Dobashi). ``equiangular``: slabs equal in the angle subtended at the
    light's view depth ``focus`` over a lateral scale ``scale`` (z = focus + scale tan(theta)), so
    the planes crowd where a radial light's in-scatter peaks (Kulla & Fajardo's equiangular
    sampling, applied to whole planes); as scale grows it tends to uniform.
    """

    bounds: np.ndarray
    kind: str = "uniform"
    focus: float = 0.0
    scale: float = 0.0

    @property
    def count(self) -> int:
        return len(self.bounds) - 1

    @property
    def start(self) -> float:
        return float(self.bounds[0])

    @property
    def spacing(self) -> float:
        return float(self.bounds[-1] - self.bounds[0]) / self.count



def placement_for(light: Uberlight, placement: str) -> str:
    if placement != "auto":
        return placement
    # measured against the reference (tests/test_reference.py): an omni light's in-scatter peaks
    # sharply at the light, a spot's is spread along its beam, where equal slabs do better
    return "equiangular" if light.type == "omni" else "uniform"


def place_planes(fp: LightFootprint, count: int, max_visible_depth: float, kind: str = "uniform",
                 focus: float = 0.0) -> PlaneSet | None:
    z0 = fp.z_near
    z1 = min(fp.z_far, max_visible_depth)
    if not fp.visible or not z1 > z0:
        return None
    if kind == "equiangular":
        scale = 0.1 * (z1 - z0)
        t0, t1 = np.arctan((z0 - focus) / scale), np.arctan((z1 - focus) / scale)
        bounds = focus + scale * np.tan(np.linspace(t0, t1, count + 1))
        bounds[0], bounds[-1] = z0, z1
        return PlaneSet(bounds=bounds, kind=kind, focus=focus, scale=scale)
    return PlaneSet(bounds=np.linspace(z0, z1, count + 1))


# --------------------------------------------------------------------------------------------------
# per-plane polygons, for the cost model
# --------------------------------------------------------------------------------------------------

def clip_polygon(poly: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: clip a convex polygon (M, 3) by half-spaces rows h . (p, 1) <= 0."""
    for plane in h:
        if len(poly) == 0:
            break
        d = poly @ plane[:3] + plane[3]
        out = []
        for a in range(len(poly)):
            b = (a + 1) % len(poly)
            pa, pb, da, db = poly[a], poly[b], d[a], d[b]
            if da <= 0:
                out.append(pa)
            if (da < 0 < db) or (db < 0 < da):
                out.append(pa + (pb - pa) * (da / (da - db)))
        poly = np.array(out) if out else np.zeros((0, 3))
    return poly


def plane_polygon(fp: LightFootprint, cam: Camera, z: float) -> np.ndarray:
    """The plane at view depth z clipped to the light volume, in pixel coordinates (M, 2)."""
    ty = cam.tan_half_fov
    tx = ty * cam.width / cam.height
    quad = np.array([[-tx, -ty, -1.0], [tx, -ty, -1.0], [tx, ty, -1.0], [-tx, ty, -1.0]]) * z
    poly = clip_polygon(quad, fp.halfspaces)
    if len(poly) < 3:
        return np.zeros((0, 2))
    px = (poly[:, 0] / z / tx + 1.0) * 0.5 * cam.width
    py = (1.0 - poly[:, 1] / z / ty) * 0.5 * cam.height
    return np.stack([px, py], axis=1)


def polygon_area(poly2: np.ndarray) -> float:
    if len(poly2) < 3:
        return 0.0
    x, y = poly2[:, 0], poly2[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def rasterize_rows(poly2: np.ndarray, width: int, height: int):
    """Pixel-centre coverage of a convex screen polygon: per row, the first and last covered column.

    Returns (rows, x_first, x_last) for rows with coverage (x_last >= x_first). The test is the
    hardware's: a pixel is a fragment when its centre lies inside the polygon.
    """
    if len(poly2) < 3:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0, int)
    ys = np.arange(height) + 0.5
    lo = np.full(height, np.inf)
    hi = np.full(height, -np.inf)
    n = len(poly2)
    for a in range(n):
        (xa, ya), (xb, yb) = poly2[a], poly2[(a + 1) % n]
        if ya == yb:
            continue
        y_lo, y_hi = min(ya, yb), max(ya, yb)
        sel = (ys >= y_lo) & (ys <= y_hi)
        x = xa + (ys[sel] - ya) * (xb - xa) / (yb - ya)
        lo[sel] = np.minimum(lo[sel], x)
        hi[sel] = np.maximum(hi[sel], x)
    first = np.maximum(np.ceil(lo - 0.5), 0)
    last = np.minimum(np.floor(hi - 0.5), width - 1)
    rows = np.nonzero((last >= first) & np.isfinite(lo))[0]
    return rows, first[rows].astype(int), last[rows].astype(int)


def interleaved_offset(x, y):
    """The plane offset j of pixel (x, y) with interleaved planes: the 4x4 Bayer matrix's entries
    (k + 1/2) / 16 (fogvol.render.device.interleaved, which the kernels use); 1/2 is uniform."""
    x, y = np.asarray(x, np.int64), np.asarray(y, np.int64)
    x0, x1, y0, y1 = x & 1, (x >> 1) & 1, y & 1, (y >> 1) & 1
    return (8 * (x0 ^ y0) + 4 * y0 + 2 * (x1 ^ y1) + y1 + 0.5) / 16.0
