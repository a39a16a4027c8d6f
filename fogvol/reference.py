"""Independent float64 reference: the light model and the single-scattering integral, in numpy.

Nothing here calls the Warp kernels. The light model is transcribed from the classic formulas
(docs/model.md) and evaluated in float64, with the limits fogvol documents where they break
(see fogvol.uberlight); ray casting (primary rays and the shadow map) is a brute-force
Möller-Trumbore over the triangles, culled by each triangle's projected bounding rectangle.

The integral along each pixel's ray,

    L = integral sigma_s p(theta) E(x(s)) exp(-sigma_t (s + d_light)) ds  +  exp(-sigma_t t_surf) L_surf,

is split at the ray's entry into and exit from every light's volume (and at the surface) and each
piece is integrated with the composite midpoint rule on ``samples`` points. The rule's own error is
estimated by Richardson extrapolation against half the samples: ``ReferenceResult.error_bound``
(relative, over the image) is |I_n - I_{n/2}| / 3, the midpoint rule's leading error term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import NO_HIT, SQUARE_ROUNDNESS
from .light import Uberlight
from .planes import camera_halfspaces, clip_polygon, light_halfspaces
from .scene import Scene
from .textures import NOISE_PERIOD, bilinear_numpy, load_cookie, noise_texture



# --------------------------------------------------------------------------------------------------
# the light model in float64
# --------------------------------------------------------------------------------------------------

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
    e0n = max(light.cuton - light.nearedge, 0.0)
    atten = smoothstep(e0n, max(light.cuton, e0n), d) * (1.0 - smoothstep(light.cutoff, light.cutoff + light.faredge, d))
    if spot:
        atten = np.where(z > 0, atten, 0.0)
    if light.falloff != 0:
        r = np.maximum(z, 0.0) if light.parallelrays else length
        fd = light.falloffdist
        with np.errstate(divide="ignore"):
            far = np.where(r > 0, (fd / np.where(r > 0, r, 1.0)) ** light.falloff, 1.0)
        M = light.maxintensity / light.intensity if light.intensity > 0 else 1.0
        M = max(M, 1.0)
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


# --------------------------------------------------------------------------------------------------
# ray casting
# --------------------------------------------------------------------------------------------------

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
        qx = light.shearx + SC * A
        qy = light.sheary - TC * B
        if light.parallelrays:
            org = np.stack([qx, qy, np.zeros_like(qx)], axis=-1)
            dl = np.array([light.shearx, light.sheary, 1.0])
            dirs = np.broadcast_to(dl / np.linalg.norm(dl), org.shape).copy()

            def project(p):
                q = p[:, :2] - np.outer(p[:, 2], [light.shearx, light.sheary])
                return ((q[:, 0] - light.shearx + A) / (2 * A) * res - 0.5,
                        (light.sheary + B - q[:, 1]) / (2 * B) * res - 0.5)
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
            if light.parallelrays:
                qx, qy = x - light.shearx * z, y - light.sheary * z
            else:
                zz = np.maximum(z, 1e-30)
                qx, qy = x / zz, y / zz
            u = (qx - light.shearx + A) / (2 * A)
            v = (light.sheary + B - qy) / (2 * B)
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


# --------------------------------------------------------------------------------------------------
# the image
# --------------------------------------------------------------------------------------------------

@dataclass
class ReferenceResult:
    beauty: np.ndarray
    fog: np.ndarray
    surface: np.ndarray
    depth: np.ndarray
    error_bound: float  # relative (L2 over the image) Richardson estimate of the quadrature error


def _light_interval(light: Uberlight, cam_to_light: np.ndarray, dirs_c: np.ndarray):
    """View-depth interval [s0, s1] of each pixel ray inside the light's clip volume."""
    h = light_halfspaces(light) @ cam_to_light
    s0 = np.zeros(dirs_c.shape[:2])
    s1 = np.full(dirs_c.shape[:2], np.inf)
    for row in h:
        a = dirs_c @ row[:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = -row[3] / a
        s1 = np.where(a > 0, np.minimum(s1, lim), s1)
        s0 = np.where(a < 0, np.maximum(s0, lim), s0)
        s1 = np.where((a == 0) & (row[3] > 0), -1.0, s1)
    return s0, s1


def _samples(a, b, org_l, dl, n, light, h_floor, stiff=None):
    """Midpoint-rule nodes and weights on [a, b] (view depth) for each ray.

    Radial lights peak at their origin (distance falloff, the 1/r^2 of the medium weighting
    geometry), so nodes are equiangular about the ray's closest approach to the light: the
    substitution s = s_c + h tan(theta) makes the integrand smooth in theta (Kulla & Fajardo 2012).
    In a stiff medium (``stiff`` = extinction per unit view depth, where the interval is many
    optical depths long) the nodes follow the transmittance instead: s = a - ln(1 - u (1 - e^-L)) / k.
    """
    u = (np.arange(n) + 0.5) / n
    if stiff is not None:
        k = stiff
        L = np.minimum(k * (b - a), 700.0)
        span = -np.expm1(-L)
        q = 1.0 - u[None, :] * span[:, None]
        s = a[:, None] - np.log(q) / k[:, None]
        ds = (span[:, None] / n) / (k[:, None] * q)
        return s, ds
    if light.parallelrays:
        s = a[:, None] + (b - a)[:, None] * u[None, :]
        return s, np.broadcast_to(((b - a) / n)[:, None], s.shape)
    dd = np.einsum("ij,ij->i", dl, dl)
    sc = -(org_l @ dl.T) / dd  # view depth of the closest approach to the light's origin
    closest = org_l + sc[:, None] * dl
    h = np.maximum(np.linalg.norm(closest, axis=1) / np.sqrt(dd), h_floor)
    t0 = np.arctan((a - sc) / h)
    t1 = np.arctan((b - sc) / h)
    th = t0[:, None] + (t1 - t0)[:, None] * u[None, :]
    s = sc[:, None] + h[:, None] * np.tan(th)
    ds = h[:, None] / np.cos(th) ** 2 * ((t1 - t0) / n)[:, None]
    return s, ds


def render_reference(scene: Scene, samples: int = 2048) -> ReferenceResult:
    cam = scene.camera
    W, H = cam.width, cam.height
    ty = cam.tan_half_fov
    tx = ty * W / H
    sx = (2.0 * (np.arange(W) + 0.5) / W - 1.0) * tx
    sy = (1.0 - 2.0 * (np.arange(H) + 0.5) / H) * ty
    SX, SY = np.meshgrid(sx, sy)
    dirs_c = np.stack([SX, SY, -np.ones_like(SX)], axis=-1)  # per unit view depth, camera space
    lr = np.linalg.norm(dirs_c, axis=-1)
    R = cam.to_world[:3, :3]
    origin = cam.to_world[:3, 3]
    dirs_w = dirs_c @ R.T
    unit_w = dirs_w / lr[..., None]

    v, f, alb = scene.geometry()
    tris = v[f] if len(f) else np.zeros((0, 3, 3))
    depth = np.full((H, W), cam.far)
    normal = -unit_w.copy()
    albedo = np.zeros((H, W, 3))
    if len(tris):
        start = origin + dirs_w * cam.near

        def project(p):
            pc = (p - origin) @ R  # camera space
            zz = np.maximum(-pc[:, 2], 1e-300)
            return (pc[:, 0] / zz / tx + 1) * 0.5 * W - 0.5, (1 - pc[:, 1] / zz / ty) * 0.5 * H - 0.5

        frustum = camera_halfspaces(cam) @ np.linalg.inv(cam.to_world)  # world-space half-spaces
        t, face = cast_grid(tris, start, unit_w, project, frustum)
        hit = np.isfinite(t) & (cam.near + t / lr < cam.far)
        depth = np.where(hit, cam.near + t / lr, cam.far)
        e1 = tris[:, 1] - tris[:, 0]
        e2 = tris[:, 2] - tris[:, 0]
        fn = np.cross(e1, e2)
        ln = np.linalg.norm(fn, axis=1, keepdims=True)
        fn = fn / np.where(ln > 0, ln, 1.0)
        n = np.where(hit[..., None], fn[np.maximum(face, 0)], -unit_w)
        n = np.where((np.einsum("ijk,ijk->ij", n, unit_w) > 0)[..., None], -n, n)
        normal = n
        albedo = np.where(hit[..., None], alb[np.maximum(face, 0)], 0.0)

    med = scene.medium
    sig_s, sig_t, g = med.sigma_s, med.sigma_t, med.g

    def phase(c):
        return (1 - g * g) / (4 * math.pi * np.power(1 + g * g - 2 * g * c, 1.5))

    fog = np.zeros((H, W, 3))
    fog_half = np.zeros((H, W, 3))
    surf = np.zeros((H, W, 3))
    for light in scene.lights:
        sm = ShadowMapF64.build(light, tris) if (len(tris) and light.shadow.enabled) else None
        tex = Textures(light, sm)
        c2l = light.to_light @ cam.to_world
        s0, s1 = _light_interval(light, c2l, dirs_c)
        s0 = np.maximum(s0, cam.near)
        s1 = np.minimum(np.minimum(s1, cam.far), depth)
        dirs_l = dirs_c @ c2l[:3, :3].T
        org_l = c2l[:3, 3]
        unit_l = dirs_l / lr[..., None]
        pdir = np.array([light.shearx, light.sheary, 1.0])
        pdir = pdir / np.linalg.norm(pdir)
        active = np.nonzero((s1 > s0).ravel())[0] if light.volumetric else np.zeros(0, int)
        h_floor = 0.05 * max(light.falloffdist, 1e-3 * (cam.far - cam.near))
        for fine, out in ((samples, fog), (samples // 2, fog_half)):
            for chunk in np.array_split(active, max(1, len(active) * fine // 400_000 + 1)):
                if len(chunk) == 0:
                    continue
                a = s0.ravel()[chunk]
                b = s1.ravel()[chunk]
                dl = dirs_l.reshape(-1, 3)[chunk]
                k = sig_t * lr.ravel()[chunk]  # extinction per unit view depth along each ray
                stiff = k if np.median(k * (b - a)) > 20.0 else None
                s, ds = _samples(a, b, org_l, dl, fine, light, h_floor, stiff)
                P = org_l + s[..., None] * dl[:, None, :]
                E = light_f64(light, P.reshape(-1, 3), tex).reshape(len(chunk), fine, 3)
                ul = unit_l.reshape(-1, 3)[chunk]
                if light.parallelrays:
                    dist = np.maximum(P[..., 2], 0.0) * np.linalg.norm([light.shearx, light.sheary, 1.0])
                    cos = np.broadcast_to(-(ul @ pdir)[:, None], dist.shape)
                else:
                    dist = np.linalg.norm(P, axis=-1)
                    cos = -np.einsum("nfk,nk->nf", P, ul) / np.maximum(dist, 1e-300)
                lrr = lr.ravel()[chunk][:, None]
                wgt = sig_s * phase(cos) * np.exp(-sig_t * (dist + s * lrr)) * (ds * lrr)
                out.reshape(-1, 3)[chunk] += np.einsum("nf,nfk->nk", wgt, E)
        # the surface this pixel sees
        hit = depth < cam.far
        if np.any(hit):
            idx = np.nonzero(hit.ravel())[0]
            ps = org_l + depth.ravel()[idx, None] * dirs_l.reshape(-1, 3)[idx]
            nl = normal.reshape(-1, 3)[idx] @ light.to_light[:3, :3].T
            if sm is not None:
                fp = sm.footprint()
                dist0 = np.maximum(ps[:, 2], 0.0) if light.parallelrays else np.linalg.norm(ps, axis=1)
                ps = ps + nl * (light.shadow.slopebias * (fp[0] * dist0 + fp[1]))[:, None]
            if light.parallelrays:
                ndl = -(nl @ pdir)
                dist = np.maximum(ps[:, 2], 0.0) * np.linalg.norm([light.shearx, light.sheary, 1.0])
            else:
                dist = np.linalg.norm(ps, axis=1)
                ndl = -np.einsum("ij,ij->i", nl, ps) / np.maximum(dist, 1e-300)
            E = light_f64(light, ps, tex)
            att = np.exp(-sig_t * (dist + depth.ravel()[idx] * lr.ravel()[idx]))
            val = albedo.reshape(-1, 3)[idx] * E * (np.maximum(ndl, 0.0) * att / math.pi)[:, None]
            surf.reshape(-1, 3)[idx] += val
    beauty = fog + surf
    bg = np.asarray(scene.render.background, dtype=np.float64)
    if np.any(bg > 0):
        miss = depth >= cam.far
        beauty = beauty + np.where(miss[..., None], bg * np.exp(-sig_t * cam.far * lr)[..., None], 0.0)
    norm = np.sqrt(np.mean(beauty**2)) or 1.0
    bound = float(np.sqrt(np.mean((fog - fog_half) ** 2)) / 3.0 / norm)
    return ReferenceResult(beauty=beauty, fog=fog, surface=surf, depth=depth, error_bound=bound)


def relative_rmse(a: np.ndarray, b: np.ndarray) -> float:
    """||a - b|| / ||b|| over all pixels and channels."""
    b = np.asarray(b, dtype=np.float64)
    nb = np.sqrt(np.mean(b**2))
    return float(np.sqrt(np.mean((np.asarray(a, dtype=np.float64) - b) ** 2)) / nb) if nb > 0 else 0.0


# --------------------------------------------------------------------------------------------------
# closed-form airlight (Sun, Ramamoorthi, Narasimhan, Nayar 2005)
# --------------------------------------------------------------------------------------------------

_GL_X, _GL_W = np.polynomial.legendre.leggauss(96)


def _F(A, v):
    """F(A, v) = integral_0^v exp(-A tan xi) d xi (Sun et al.'s special function), by 96-point
    Gauss-Legendre on [0, v] (smooth for v < pi/2; accurate to ~1e-12 here)."""
    A = np.asarray(A, dtype=np.float64)[..., None]
    v = np.asarray(v, dtype=np.float64)[..., None]
    xi = 0.5 * v * (_GL_X + 1.0)
    return 0.5 * v[..., 0] * np.sum(_GL_W * np.exp(-A * np.tan(xi)), axis=-1)


def airlight(I0, sigma_s, sigma_t, D, gamma, x):
    """Single-scattered radiance along a ray of length x from a point light of intensity I0
    (irradiance I0 / d^2 at distance d) in a homogeneous medium with an isotropic phase function.

    D: distance from the eye to the light; gamma: angle between the ray and the direction to the
    light. With the substitution t - D cos(gamma) = D sin(gamma) tan(xi) the integral
    sigma_s / (4 pi) * int_0^x I0 / d(t)^2 exp(-sigma_t (d(t) + t)) dt becomes
    sigma_s I0 exp(-T cos g) / (2 pi D sin g) * [F(A, pi/4 + xi_x / 2) - F(A, g / 2)],
    T = sigma_t D, A = T sin g, tan(xi_x) = (x - D cos g) / (D sin g) -- Sun et al.'s formula, with
    their beta^2 split into scattering and extinction.
    """
    D = np.asarray(D, dtype=np.float64)
    g = np.asarray(gamma, dtype=np.float64)
    T = sigma_t * D
    sg, cg = np.sin(g), np.cos(g)
    A = T * sg
    xi = np.arctan((x - D * cg) / (D * sg))
    return sigma_s * I0 * np.exp(-T * cg) / (2 * math.pi * D * sg) * (_F(A, math.pi / 4 + xi / 2) - _F(A, g / 2))
