"""A straightforward vectorized numpy implementation of fogvol's sampling-plane algorithm (fp32).

The comparison baseline of bench/perf.py: per light, every plane is evaluated for every pixel of
the light's scissor at once (no per-pixel ray/volume interval, no early exits), the Überlight in
its classic formulas, the shadow map with the same 2x2 filter, Henyey-Greenstein, slab-exact
weights, back-to-front compositing, and the surfaces lit by the same function. It takes the
depth buffer, normals and shadow maps from fogvol (the same inputs for both), so the two images
agree to fp32 rounding.
"""

from __future__ import annotations

import math

import numpy as np

from fogvol import planes as PL
from fogvol.reference import cube_face, shadow_pcf
from fogvol.textures import NOISE_PERIOD, bilinear_numpy, noise_texture

f32 = np.float32
_NOISE = []


def smoothstep(e0, e1, x):
    w = e1 - e0
    if w <= 0:
        return (x > e0).astype(f32)
    t = np.clip((x - e0) / f32(w), 0, 1)
    return t * t * (3 - 2 * t)


def clip_superellipse(x, y, a, b, A, B, roundness):
    if roundness < 1e-6:
        return 1 - (1 - smoothstep(a, A, x)) * (1 - smoothstep(b, B, y))
    n = f32(2.0 / roundness)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        q = f32(a * b) * np.power(np.power(f32(b) * x, n) + np.power(f32(a) * y, n), -1 / n)
        r = f32(A * B) * np.power(np.power(f32(B) * x, n) + np.power(f32(A) * y, n), -1 / n)
        t = np.clip(np.nan_to_num((1 - q) / (r - q), nan=0.0, posinf=1.0, neginf=0.0), 0, 1)
    return t * t * (3 - 2 * t)


def shadow_lookup(light, sm, P, d):
    res = sm.resolution
    depth = sm.depth
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    if light.type == "omni":
        face, sc, tc, ma = cube_face(x, y, z)
        X, Y = (sc / ma) * f32(res / 2) + f32(res / 2 - 0.5), (tc / ma) * f32(res / 2) + f32(res / 2 - 0.5)
    else:
        face = np.zeros(len(P), int)
        mx, my, mz, mw = sm.mapping
        if light.parallelrays:
            qx, qy = x - f32(light.shearx) * z, y - f32(light.sheary) * z
        else:
            zz = np.maximum(z, f32(1e-30))
            qx, qy = x / zz, y / zz
        X, Y = (f32(mx) * qx + f32(my)) * res - f32(0.5), (f32(mz) * qy + f32(mw)) * res - f32(0.5)
    dref = d * f32(1 - sm.slope) - f32(light.shadow.bias + sm.offset)
    # points behind a spot project to +-inf; the taps clamp to the edge anyway
    X, Y = np.clip(X, -res, 2 * res), np.clip(Y, -res, 2 * res)
    return shadow_pcf(depth, face, X, Y, dref)


def light_np(light, P, sm=None, cookie=None):
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    length = np.sqrt(x * x + y * y + z * z)
    spot = light.type == "spot"
    d = z if spot else length
    atten = smoothstep(light.cuton - light.nearedge, light.cuton, d) * (
        1 - smoothstep(light.cutoff, light.cutoff + light.faredge, d))
    if spot:
        atten = np.where(z > 0, atten, 0.0)  # no light behind a spot
    if light.falloff:
        r = np.maximum(z, 0) if light.parallelrays else length
        fd = f32(light.falloffdist)
        with np.errstate(divide="ignore", over="ignore"):
            far = np.power(fd / np.maximum(r, f32(1e-30)), f32(light.falloff))
            M = max(light.maxintensity / light.intensity, 1.0) if light.intensity > 0 else 1.0
            s = math.log(1 / M)
            near = np.ones_like(r) if abs(s) < 1e-6 else f32(M) * np.exp(f32(s) * np.power(r / fd, f32(-light.falloff / s)))
        atten = atten * np.where(r > fd, far, near)
    zz = np.maximum(z, f32(1e-30))
    if spot and not light.parallelrays and light.beamdistribution > 0:
        atten = atten * np.power(np.maximum(z / np.maximum(length, f32(1e-30)), 0), f32(light.beamdistribution))
    if spot:
        if light.parallelrays:
            qx, qy = x - f32(light.shearx) * z, y - f32(light.sheary) * z
        else:
            qx, qy = x / zz - f32(light.shearx), y / zz - f32(light.sheary)
        atten = atten * (1 - clip_superellipse(np.abs(qx), np.abs(qy), light.width, light.height,
                                               light.outer_width, light.outer_height, light.roundness))
    color = np.broadcast_to(np.asarray(light.color, f32) * f32(light.intensity), P.shape)
    if spot and cookie is not None:
        cs, ct = x / f32(light.outer_width), y / f32(light.outer_height)
        if not light.parallelrays:
            cs, ct = cs / zz, ct / zz
        color = color * bilinear_numpy(cookie, 0.5 + 0.5 * cs + light.cookieoffset[0],
                                       0.5 - 0.5 * ct + light.cookieoffset[1], light.cookiewrap == "wrap").astype(f32)
    if light.noiseamp > 0:
        if not _NOISE:
            _NOISE.append(noise_texture())
        k = light.noisefreq / NOISE_PERIOD
        n = bilinear_numpy(_NOISE[0], k * (x + light.noiseoffset[0]), k * (y + light.noiseoffset[1]), True).astype(f32)
        atten = atten * smoothstep(0.0, 1.0, f32(0.5) + f32(light.noiseamp) * (n - f32(0.5)))
    if sm is not None:
        u = shadow_lookup(light, sm, P, d)
        sc = np.asarray(light.shadowcolor, f32) * f32(light.intensity)
        color = sc + (color - sc) * u[:, None]
    return atten[:, None] * color


def render_numpy(scene, depth, normal, albedo, lights):
    """lights: list of (light, footprint, PlaneSet, ShadowMapData with host depth or None, cookie array)."""
    cam = scene.camera
    W, H = cam.width, cam.height
    med = scene.medium
    ty = cam.tan_half_fov
    tx = ty * W / H
    fog = np.zeros((H, W, 3), f32)
    surf = np.zeros((H, W, 3), f32)
    st, ss, g = f32(med.sigma_t), f32(med.sigma_s), med.g
    for light, fp, ps, sm, cookie in lights:
        x0, y0, x1, y1 = fp.rect
        px, py = np.meshgrid(np.arange(x0, x1), np.arange(y0, y1))
        sx = ((2 * (px + 0.5) / W - 1) * tx).astype(f32).ravel()
        sy = ((1 - 2 * (py + 0.5) / H) * ty).astype(f32).ravel()
        m = PL.light_to_camera(light, cam).astype(f32)
        dl = sx[:, None] * m[:3, 0] + sy[:, None] * m[:3, 1] - m[:3, 2]
        org = m[:3, 3]
        lr = np.sqrt(sx * sx + sy * sy + 1).astype(f32)
        du = dl / lr[:, None]
        s_surf = depth[y0:y1, x0:x1].ravel()
        pdir = np.array([light.shearx, light.sheary, 1.0], f32)
        pdir /= np.linalg.norm(pdir)

        def scatter(E, P):
            if light.parallelrays:
                dist = np.maximum(P[:, 2], 0) * f32(np.sqrt(light.shearx ** 2 + light.sheary ** 2 + 1))
                cos = -(du @ pdir)
            else:
                dist = np.linalg.norm(P, axis=1)
                cos = -np.einsum("ij,ij->i", P, du) / np.maximum(dist, f32(1e-30))
            p = f32((1 - g * g) / (4 * math.pi)) / np.power(f32(1 + g * g) - f32(2 * g) * cos, f32(1.5))
            return E * (ss * p * np.exp(-st * dist))[:, None]

        b = ps.bounds.astype(f32)
        samples = b[:-1] + f32(0.5) * (b[1:] - b[:-1])
        k_last = np.searchsorted(samples, s_surf, side="left") - 1  # last plane in front of the surface
        C = np.zeros((len(sx), 3), f32)
        for k in range(ps.count - 1 if light.volumetric else -1, -1, -1):
            ds = (b[k + 1] - b[k]) * lr
            last = k == k_last
            ds = np.where(last & (s_surf < cam.far), (s_surf - b[k]) * lr, ds)
            T = np.exp(-st * ds)
            w = np.where(st * ds < 1e-4, ds, ds * (1 - T) / np.maximum(st * ds, f32(1e-30)))
            P = org + samples[k] * dl
            S = scatter(light_np(light, P, sm, cookie), P)
            C = C * T[:, None] + S * (w * (k <= k_last))[:, None]
        C *= np.exp(-st * lr * b[0])[:, None]
        fog[y0:y1, x0:x1] += C.reshape(y1 - y0, x1 - x0, 3)
        hit = s_surf < cam.far
        if np.any(hit):
            P = org + s_surf[:, None] * dl
            n = normal[y0:y1, x0:x1].reshape(-1, 3) @ light.to_light[:3, :3].T.astype(f32)
            if sm is not None:
                dist0 = np.maximum(P[:, 2], 0) if light.parallelrays else np.linalg.norm(P, axis=1)
                P = P + n * (light.shadow.slopebias * (f32(sm.footprint[0]) * dist0 + f32(sm.footprint[1])))[:, None]
            if light.parallelrays:
                ndl = -(n @ pdir)
                dist = np.maximum(P[:, 2], 0) * f32(np.sqrt(light.shearx ** 2 + light.sheary ** 2 + 1))
            else:
                dist = np.linalg.norm(P, axis=1)
                ndl = -np.einsum("ij,ij->i", n, P) / np.maximum(dist, f32(1e-30))
            E = light_np(light, P, sm, cookie)
            att = np.exp(-st * (dist + s_surf * lr))
            val = albedo[y0:y1, x0:x1].reshape(-1, 3) * E * (np.maximum(ndl, 0) * att / f32(math.pi) * hit)[:, None]
            surf[y0:y1, x0:x1] += val.reshape(y1 - y0, x1 - x0, 3)
    return fog, surf
