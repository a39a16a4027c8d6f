"""The single-scattering integral along every pixel's ray, in float64:

    L = integral sigma_s p(theta) E(x(s)) exp(-sigma_t (s + d_light)) ds  +  exp(-sigma_t t_surf) L_surf,

split at the ray's entry into and exit from every light's volume (and at the surface), each piece
integrated with the composite midpoint rule on ``samples`` nodes, and the rule's own error
estimated by Richardson extrapolation against half the nodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..light import Uberlight
from ..planes import camera_halfspaces, light_halfspaces
from ..scene import Scene
from .light import Textures, light_f64
from .raycast import ShadowMapF64, cast_grid


@dataclass
class ReferenceResult:
    beauty: np.ndarray
    fog: np.ndarray
    surface: np.ndarray
    depth: np.ndarray
    error_bound: float  # relative (L2 over the image) Richardson estimate of the quadrature error


@dataclass
class Rays:
    """Every pixel's ray: per unit of view depth in camera space (``dirs_c``) and world space, its
    length per unit depth (``lr``), and what it sees (depth, normal, albedo)."""

    dirs_c: np.ndarray
    dirs_w: np.ndarray
    unit_w: np.ndarray
    lr: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    albedo: np.ndarray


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


def primary_rays(scene: Scene, tris: np.ndarray, alb: np.ndarray) -> Rays:
    """The pixels' rays and the first surface each hits (two-sided, flat face normals)."""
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
    rays = Rays(dirs_c, dirs_w, unit_w, lr, np.full((H, W), cam.far), -unit_w.copy(), np.zeros((H, W, 3)))
    if not len(tris):
        return rays

    def project(p):
        pc = (p - origin) @ R  # camera space
        zz = np.maximum(-pc[:, 2], 1e-300)
        return (pc[:, 0] / zz / tx + 1) * 0.5 * W - 0.5, (1 - pc[:, 1] / zz / ty) * 0.5 * H - 0.5

    frustum = camera_halfspaces(cam) @ np.linalg.inv(cam.to_world)  # world-space half-spaces
    t, face = cast_grid(tris, origin + dirs_w * cam.near, unit_w, project, frustum)
    hit = np.isfinite(t) & (cam.near + t / lr < cam.far)
    rays.depth = np.where(hit, cam.near + t / lr, cam.far)
    fn = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    ln = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = fn / np.where(ln > 0, ln, 1.0)
    n = np.where(hit[..., None], fn[np.maximum(face, 0)], -unit_w)
    rays.normal = np.where((np.einsum("ijk,ijk->ij", n, unit_w) > 0)[..., None], -n, n)
    rays.albedo = np.where(hit[..., None], alb[np.maximum(face, 0)], 0.0)
    return rays


def _distance_and_cos(light: Uberlight, P: np.ndarray, unit_l: np.ndarray, pdir: np.ndarray):
    """The light's path to each point and the cosine of the scattering angle toward the eye."""
    if light.parallelrays:
        dist = np.maximum(P[..., 2], 0.0) * np.linalg.norm([light.shearx, light.sheary, 1.0])
        return dist, np.broadcast_to(-(unit_l @ pdir)[:, None], dist.shape)
    dist = np.linalg.norm(P, axis=-1)
    return dist, -np.einsum("nfk,nk->nf", P, unit_l) / np.maximum(dist, 1e-300)


def fog_of(scene: Scene, light: Uberlight, rays: Rays, tex: Textures, samples: int, out: np.ndarray):
    """Add the light's single scattering along every ray to ``out`` (H, W, 3), on ``samples`` nodes."""
    cam, med = scene.camera, scene.medium
    g = med.g
    c2l = light.to_light @ cam.to_world
    s0, s1 = _light_interval(light, c2l, rays.dirs_c)
    s0 = np.maximum(s0, cam.near)
    s1 = np.minimum(np.minimum(s1, cam.far), rays.depth)
    dirs_l = (rays.dirs_c @ c2l[:3, :3].T).reshape(-1, 3)
    org_l = c2l[:3, 3]
    lr = rays.lr.ravel()
    unit_l = dirs_l / lr[:, None]
    pdir = np.array([light.shearx, light.sheary, 1.0])
    pdir = pdir / np.linalg.norm(pdir)
    active = np.nonzero((s1 > s0).ravel())[0] if light.volumetric else np.zeros(0, int)
    h_floor = 0.05 * max(light.falloffdist, 1e-3 * (cam.far - cam.near))
    for chunk in np.array_split(active, max(1, len(active) * samples // 400_000 + 1)):
        if len(chunk) == 0:
            continue
        a, b, dl = s0.ravel()[chunk], s1.ravel()[chunk], dirs_l[chunk]
        k = med.sigma_t * lr[chunk]  # extinction per unit view depth along each ray
        stiff = k if np.median(k * (b - a)) > 20.0 else None
        s, ds = _samples(a, b, org_l, dl, samples, light, h_floor, stiff)
        P = org_l + s[..., None] * dl[:, None, :]
        E = light_f64(light, P.reshape(-1, 3), tex).reshape(len(chunk), samples, 3)
        dist, cos = _distance_and_cos(light, P, unit_l[chunk], pdir)
        phase = (1 - g * g) / (4 * math.pi * np.power(1 + g * g - 2 * g * cos, 1.5))
        lrr = lr[chunk][:, None]
        wgt = med.sigma_s * phase * np.exp(-med.sigma_t * (dist + s * lrr)) * (ds * lrr)
        out.reshape(-1, 3)[chunk] += np.einsum("nf,nfk->nk", wgt, E)


def surface_of(scene: Scene, light: Uberlight, rays: Rays, tex: Textures, sm, out: np.ndarray):
    """Add the light's diffuse reflection off the surface each ray sees, seen through the fog."""
    cam, sig_t = scene.camera, scene.medium.sigma_t
    hit = rays.depth < cam.far
    if not np.any(hit):
        return
    c2l = light.to_light @ cam.to_world
    idx = np.nonzero(hit.ravel())[0]
    depth = rays.depth.ravel()[idx]
    ps = c2l[:3, 3] + depth[:, None] * (rays.dirs_c.reshape(-1, 3)[idx] @ c2l[:3, :3].T)
    nl = rays.normal.reshape(-1, 3)[idx] @ light.to_light[:3, :3].T
    if sm is not None:  # offset along the normal by the shadow map's texel footprint
        fp = sm.footprint()
        dist0 = np.maximum(ps[:, 2], 0.0) if light.parallelrays else np.linalg.norm(ps, axis=1)
        ps = ps + nl * (light.shadow.slopebias * (fp[0] * dist0 + fp[1]))[:, None]
    if light.parallelrays:
        pdir = np.array([light.shearx, light.sheary, 1.0])
        ndl = -(nl @ (pdir / np.linalg.norm(pdir)))
        dist = np.maximum(ps[:, 2], 0.0) * np.linalg.norm(pdir)
    else:
        dist = np.linalg.norm(ps, axis=1)
        ndl = -np.einsum("ij,ij->i", nl, ps) / np.maximum(dist, 1e-300)
    att = np.exp(-sig_t * (dist + depth * rays.lr.ravel()[idx]))
    E = light_f64(light, ps, tex)
    out.reshape(-1, 3)[idx] += rays.albedo.reshape(-1, 3)[idx] * E * (np.maximum(ndl, 0.0) * att / math.pi)[:, None]


def render_reference(scene: Scene, samples: int = 2048) -> ReferenceResult:
    """The frame in float64: fog, surfaces and the background, with the quadrature's error bound."""
    cam = scene.camera
    v, f, alb = scene.geometry()
    tris = v[f] if len(f) else np.zeros((0, 3, 3))
    rays = primary_rays(scene, tris, alb)
    H, W = rays.depth.shape
    fog, fog_half, surf = np.zeros((H, W, 3)), np.zeros((H, W, 3)), np.zeros((H, W, 3))
    for light in scene.lights:
        sm = ShadowMapF64.build(light, tris) if (len(tris) and light.shadow.enabled) else None
        tex = Textures(light, sm)
        fog_of(scene, light, rays, tex, samples, fog)
        fog_of(scene, light, rays, tex, samples // 2, fog_half)
        surface_of(scene, light, rays, tex, sm, surf)
    beauty = fog + surf
    bg = np.asarray(scene.render.background, dtype=np.float64)
    if np.any(bg > 0):
        miss = rays.depth >= cam.far
        seen = bg * np.exp(-scene.medium.sigma_t * cam.far * rays.lr)[..., None]
        beauty = beauty + np.where(miss[..., None], seen, 0.0)
    norm = np.sqrt(np.mean(beauty**2)) or 1.0
    bound = float(np.sqrt(np.mean((fog - fog_half) ** 2)) / 3.0 / norm)
    return ReferenceResult(beauty=beauty, fog=fog, surface=surf, depth=rays.depth, error_bound=bound)


def relative_rmse(a: np.ndarray, b: np.ndarray) -> float:
    """||a - b|| / ||b|| over all pixels and channels."""
    b = np.asarray(b, dtype=np.float64)
    nb = np.sqrt(np.mean(b**2))
    return float(np.sqrt(np.mean((np.asarray(a, dtype=np.float64) - b) ** 2)) / nb) if nb > 0 else 0.0
