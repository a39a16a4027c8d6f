"""Ray casting for the reference: Möller-Trumbore over the triangles, culled by each triangle's
projected bounding rectangle, and the shadow maps built with it (the layout and lookup rule of
fogvol.shadow, in numpy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import NO_HIT
from ..light import Uberlight
from ..planes import clip_polygon, light_halfspaces


def _ray_triangle(o, d, v0, v1, v2):
    """Möller-Trumbore, vectorised over rays d (N, 3) from o (3,) or (N, 3); t (inf where no hit)."""
    e1, e2 = v1 - v0, v2 - v0
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    px = dy * e2[2] - dz * e2[1]
    py = dz * e2[0] - dx * e2[2]
    pz = dx * e2[1] - dy * e2[0]
    det = px * e1[0] + py * e1[1] + pz * e1[2]
    ok = np.abs(det) > 1e-300
    inv = 1.0 / np.where(ok, det, 1.0)
    s = o - v0
    if s.ndim == 1:  # one origin for all rays: q is one vector
        q = np.cross(s, e1)
        u = (s[0] * px + s[1] * py + s[2] * pz) * inv
        v = (dx * q[0] + dy * q[1] + dz * q[2]) * inv
        t = (e2 @ q) * inv
    else:
        sx, sy, sz = s[:, 0], s[:, 1], s[:, 2]
        u = (sx * px + sy * py + sz * pz) * inv
        qx = sy * e1[2] - sz * e1[1]
        qy = sz * e1[0] - sx * e1[2]
        qz = sx * e1[1] - sy * e1[0]
        v = (dx * qx + dy * qy + dz * qz) * inv
        t = (e2[0] * qx + e2[1] * qy + e2[2] * qz) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return np.where(hit, t, np.inf)


def cast_grid(tris, origins, dirs, project, frustum):
    """First hit of rays arranged on a 2-D grid.

    origins: (3,) or (H, W, 3); dirs: (H, W, 3); frustum: half-spaces (rows h . (p, 1) <= 0)
    bounding the grid's rays; project(points (M, 3)) -> (cols, rows) in grid units for points
    inside the frustum. Each triangle is clipped to the frustum and only the rays inside its
    projected bounding rectangle are tested.
    Returns t (H, W) (inf where nothing is hit) and the face index (-1 where nothing is hit).
    """
    H, W = dirs.shape[:2]
    best = np.full((H, W), np.inf)
    face = np.full((H, W), -1)
    for f, tri in enumerate(tris):
        poly = clip_polygon(tri, frustum)
        if len(poly) < 3:
            continue
        cx, cy = project(poly)
        i0 = int(max(np.floor(cx.min()) - 1, 0))
        i1 = int(min(np.ceil(cx.max()) + 2, W))
        j0 = int(max(np.floor(cy.min()) - 1, 0))
        j1 = int(min(np.ceil(cy.max()) + 2, H))
        if i1 <= i0 or j1 <= j0:
            continue
        d = dirs[j0:j1, i0:i1].reshape(-1, 3)
        o = origins if origins.ndim == 1 else origins[j0:j1, i0:i1].reshape(-1, 3)
        t = _ray_triangle(o, d, tri[0], tri[1], tri[2]).reshape(j1 - j0, i1 - i0)
        sub = best[j0:j1, i0:i1]
        better = t < sub
        sub[better] = t[better]
        face[j0:j1, i0:i1][better] = f
    return best, face


@dataclass
class ShadowMapF64:
    """Shadow map of the reference: same layout and lookup rule as fogvol.shadow, built in numpy."""

    depth: np.ndarray  # (faces, res, res)
    light: Uberlight

    @classmethod
    def build(cls, light: Uberlight, tris_world: np.ndarray) -> "ShadowMapF64":
        res = light.shadow.resolution
        m = light.to_light
        tris = tris_world @ m[:3, :3].T + m[:3, 3]  # light space
        c = 2.0 * (np.arange(res) + 0.5) / res - 1.0
        SC, TC = np.meshgrid(c, c)  # SC along columns, TC along rows
        if light.type == "omni":
            faces = []
            for f in range(6):
                dirs = np.stack(_cube_dir(f, SC, TC), axis=-1)
                dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
                t, _ = cast_grid(tris, np.zeros(3), dirs, lambda p, f=f: _cube_project(f, p, res), _cube_frustum(f))
                faces.append(np.where(np.isfinite(t), t, NO_HIT))
            return cls(np.array(faces), light)
        A, B = light.outer_width, light.outer_height
        # the map's box: centred on the shear for radial rays; for parallel rays Q = xy - shear z
        # already takes the shear out
        cx, cy = (0.0, 0.0) if light.parallelrays else (light.shearx, light.sheary)
        qx = cx + SC * A
        qy = cy - TC * B
        if light.parallelrays:
            org = np.stack([qx, qy, np.zeros_like(qx)], axis=-1)
            dl = np.array([light.shearx, light.sheary, 1.0])
            dirs = np.broadcast_to(dl / np.linalg.norm(dl), org.shape).copy()

            def project(p):
                q = p[:, :2] - np.outer(p[:, 2], [light.shearx, light.sheary])
                return (q[:, 0] + A) / (2 * A) * res - 0.5, (B - q[:, 1]) / (2 * B) * res - 0.5
        else:
            dirs = np.stack([qx, qy, np.ones_like(qx)], axis=-1)
            dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
            org = np.zeros(3)

            def project(p):
                zz = np.maximum(p[:, 2], 1e-300)
                return ((p[:, 0] / zz - light.shearx + A) / (2 * A) * res - 0.5,
                        (light.sheary + B - p[:, 1] / zz) / (2 * B) * res - 0.5)
        sides = light_halfspaces(light)[:4]
        if light.parallelrays:
            sides = np.vstack([sides, [0.0, 0.0, -1.0, 0.0]])  # rays start on the light's z = 0 plane
        t, _ = cast_grid(tris, org, dirs, project, sides)
        return cls(np.where(np.isfinite(t), t * dirs[..., 2], NO_HIT)[None], light)

    def bias(self):
        light = self.light
        res = self.depth.shape[1]
        k = light.shadow.slopebias
        if light.type == "omni":
            return k * 2.0 / res, light.shadow.bias
        texel = 2.0 * max(light.outer_width, light.outer_height) / res
        if light.parallelrays:
            return 0.0, light.shadow.bias + k * texel
        return k * texel, light.shadow.bias

    def footprint(self):
        light = self.light
        res = self.depth.shape[1]
        if light.type == "omni":
            return 2.0 / res, 0.0
        texel = 2.0 * max(light.outer_width, light.outer_height) / res
        return (0.0, texel) if light.parallelrays else (texel, 0.0)

    def lookup(self, P, d):
        """Fraction of the 2x2 (or nearest) texel footprint that sees P (N, 3) at depth d."""
        light = self.light
        res = self.depth.shape[1]
        x, y, z = P[:, 0], P[:, 1], P[:, 2]
        if light.type == "omni":
            face, sc, tc, ma = cube_face(x, y, z)
            u, v = 0.5 + 0.5 * sc / ma, 0.5 + 0.5 * tc / ma
        else:
            face = np.zeros(len(P), int)
            A, B = light.outer_width, light.outer_height
            if light.parallelrays:  # (the map's box: see build)
                qx, qy = x - light.shearx * z, y - light.sheary * z
            else:
                zz = np.maximum(z, 1e-30)
                qx, qy = x / zz - light.shearx, y / zz - light.sheary
            u = (qx + A) / (2 * A)
            v = (B - qy) / (2 * B)
        slope, offset = self.bias()
        dref = d * (1.0 - slope) - offset
        X = np.clip(u, -2, 3) * res - 0.5
        Y = np.clip(v, -2, 3) * res - 0.5
        return shadow_pcf(self.depth, face, X, Y, dref, nearest=light.shadow.filter == "nearest")


def cube_face(x, y, z):
    """The cube-map face (0-5: +x -x +y -y +z -z) of directions (x, y, z), its (s, t) coordinates
    and the major axis' magnitude (floored away from 0), in the dtype of the inputs."""
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    face = np.where((ax >= ay) & (ax >= az), np.where(x >= 0, 0, 1),
                    np.where(ay >= az, np.where(y >= 0, 2, 3), np.where(z >= 0, 4, 5)))
    sc = np.select([face == 0, face == 1, face == 2, face == 3, face == 4], [-z, z, x, x, x], -x)
    tc = np.select([face == 2, face == 3], [z, -z], -y)
    ma = np.maximum(np.select([face <= 1, face <= 3], [ax, ay], az), x.dtype.type(1e-30))
    return face, sc, tc, ma


def shadow_pcf(depth, face, X, Y, dref, nearest=False):
    """2x2 percentage-closer filter of (faces, res, res) depth maps at texel-space (X, Y) (texel
    centres on integers, taps clamped to the face), in the dtype of X; ``nearest`` snaps the
    weights to the nearest texel."""
    res = depth.shape[1]
    x0, y0 = np.floor(X), np.floor(Y)
    fx, fy = X - x0, Y - y0
    if nearest:
        fx, fy = (fx >= 0.5).astype(X.dtype), (fy >= 0.5).astype(X.dtype)
    i0, j0 = x0.astype(np.int64), y0.astype(np.int64)

    def tap(i, j):
        return (depth[face, np.clip(j, 0, res - 1), np.clip(i, 0, res - 1)] >= dref).astype(X.dtype)

    top = tap(i0, j0) + fx * (tap(i0 + 1, j0) - tap(i0, j0))
    bot = tap(i0, j0 + 1) + fx * (tap(i0 + 1, j0 + 1) - tap(i0, j0 + 1))
    return top + fy * (bot - top)


def _cube_dir(f, sc, tc):
    one = np.ones_like(sc)
    return [(one, -tc, -sc), (-one, -tc, sc), (sc, one, tc), (sc, -one, -tc), (sc, -tc, one), (-sc, -tc, -one)][f]


def _cube_axes(f, p):
    """(major axis, s, t) of cube face f for points p (M, 3), OpenGL orientation."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    return [(x, -z, -y), (-x, z, -y), (y, x, z), (-y, x, -z), (z, x, -y), (-z, -x, -y)][f]


def _cube_project(f, p, res):
    ma, sc, tc = _cube_axes(f, p)
    mm = np.maximum(ma, 1e-300)
    return (0.5 + 0.5 * sc / mm) * res - 0.5, (0.5 + 0.5 * tc / mm) * res - 0.5


def _cube_frustum(f):
    """|s| <= ma and |t| <= ma as half-spaces (the rays of face f)."""
    ma, sc, tc = (np.array(c) for c in _cube_axes(f, np.eye(3)))
    return np.array([np.r_[sc - ma, 0.0], np.r_[-sc - ma, 0.0], np.r_[tc - ma, 0.0], np.r_[-tc - ma, 0.0]])
