"""The closed-form airlight of a point light in a homogeneous medium (Sun, Ramamoorthi,
Narasimhan, Nayar 2005), an analytic check of the reference and the renderer."""

from __future__ import annotations

import math

import numpy as np

from ..light import ShadowMap, Uberlight
from ..scene import Camera, Medium, Scene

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


def airlight_image(scene) -> np.ndarray:
    """(H, W, 3) fog of ``scene``'s one omni light by the closed form: every ray runs from the
    near to the far plane (no meshes), the light is a point of intensity I0 = intensity x
    falloffdist^2 (falloff 2, seen only beyond falloffdist, no window) and the phase isotropic."""
    cam, med = scene.camera, scene.medium
    light = scene.lights[0]
    I0 = light.intensity * light.falloffdist**2
    dirs = cam.pixel_directions()
    lr = np.linalg.norm(dirs, axis=-1)
    to_light = np.asarray(light.position, np.float64) - np.asarray(cam.position, np.float64)
    D = np.linalg.norm(to_light)
    gamma = np.arccos(np.clip((dirs / lr[..., None]) @ (to_light / D), -1.0, 1.0))
    L = (airlight(I0, med.sigma_s, med.sigma_t, D, gamma, cam.far * lr)
         - airlight(I0, med.sigma_s, med.sigma_t, D, gamma, cam.near * lr))
    return np.repeat(L[..., None], 3, axis=-1) * np.asarray(light.color, np.float64)


def beside_the_rays(far: float, resolution: int = 128):
    """The hard case for plane placement: camera at the origin looking down +z (60 degrees,
    near 1 mm), a medium of sigma_t 0.05/m with albedo 0.8, and a point light of 10 W/sr
    (inverse square beyond 1 mm, no window, no shadow map) at (0.5, 0.3, 4.0), 0.58 m from the
    view axis: the rays near its image pass it closer than a slab is long."""
    fd = 1e-3
    light = Uberlight(type="omni", position=(0.5, 0.3, 4.0), intensity=10.0 / fd**2, falloff=2.0, falloffdist=fd,
                      maxintensity=10.0 / fd**2, cuton=0.0, shadow=ShadowMap(enabled=False))
    cam = Camera(position=(0, 0, 0), look_at=(0, 0, 1), fov=60, resolution=(resolution, resolution), near=0.001,
                 far=far)
    return Scene(camera=cam, medium=Medium(sigma_s=0.04, sigma_a=0.01), lights=[light])


def away_from_light(scene, px: float) -> np.ndarray:
    """(H, W) mask of the pixels whose centre lies more than ``px`` pixels from the image of the
    scene's first light."""
    cam = scene.camera
    W, H = cam.resolution
    p = np.linalg.inv(cam.to_world) @ np.array([*scene.lights[0].position, 1.0])
    t = cam.tan_half_fov
    x = (p[0] / -p[2] / (t * W / H) + 1) * 0.5 * W
    y = (1 - p[1] / -p[2] / t) * 0.5 * H
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    return np.hypot(xx - x, yy - y) > px
