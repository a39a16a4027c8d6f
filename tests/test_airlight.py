"""The closed-form airlight of an omni light with inverse-square falloff in a homogeneous medium
(Sun et al. 2005): the reference and the plane renderer against it."""

import math

import numpy as np
import pytest

import fogvol as fv
from fogvol.reference import airlight, render_reference, relative_rmse
from fogvol.render import Renderer

CONFIGS = [  # (sigma_s, sigma_a, light position, intensity)
    (0.1, 0.0, (0.0, 0.0, -4.0), 2.0),
    (0.3, 0.1, (1.0, 0.5, -3.0), 5.0),
    (0.05, 0.02, (-2.0, 1.0, -8.0), 20.0),
    (0.8, 0.2, (0.5, -0.5, -2.5), 1.0),
]


def analytic_image(scene, I0):
    cam = scene.camera
    light = scene.lights[0]
    dirs = cam.pixel_directions()
    lr = np.linalg.norm(dirs, axis=-1)
    unit = dirs / lr[..., None]
    to_light = np.asarray(light.position) - np.asarray(cam.position)
    D = np.linalg.norm(to_light)
    gamma = np.arccos(np.clip(unit @ (to_light / D), -1, 1))
    med = scene.medium
    # no surfaces: every ray runs from the near plane to the far plane
    L = (airlight(I0, med.sigma_s, med.sigma_t, D, gamma, cam.far * lr)
         - airlight(I0, med.sigma_s, med.sigma_t, D, gamma, cam.near * lr))
    return np.repeat(L[..., None], 3, axis=-1)


def omni_scene(sigma_s, sigma_a, pos, I0, res=(48, 27)):
    fd = 1e-3  # inverse square everywhere a ray gets to: (fd / r)^2 I = I0 / r^2
    light = fv.Uberlight(type="omni", position=pos, intensity=I0 / fd**2, falloff=2.0, falloffdist=fd,
                         cuton=0.0, cutoff=1e6, shadow=fv.ShadowMap(enabled=False))
    return fv.Scene(camera=fv.Camera(position=(0, 0, 0), look_at=(0, 0, -1), fov=60, resolution=res, near=0.01,
                                     far=20.0),
                    medium=fv.Medium(sigma_s=sigma_s, sigma_a=sigma_a, g=0.0), lights=[light])


def test_special_function_by_hand():
    from fogvol.reference import _F

    assert float(_F(0.0, 0.7)) == pytest.approx(0.7, rel=1e-12)  # A = 0: the integrand is 1
    # A small: exp(-A tan x) ~ 1 - A tan x, integral of tan is -ln cos
    A, v = 1e-6, 1.0
    assert float(_F(A, v)) == pytest.approx(v + A * math.log(math.cos(v)), rel=1e-10)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_reference_matches_the_closed_form(cfg):
    sc = omni_scene(*cfg, res=(32, 18))
    ref = render_reference(sc, samples=1024)
    assert relative_rmse(ref.fog, analytic_image(sc, cfg[3])) < 1e-4


@pytest.mark.parametrize("cfg", CONFIGS)
def test_renderer_within_one_percent_at_256_planes(cfg):
    sc = omni_scene(*cfg)
    r = Renderer(sc).render(planes=256)
    assert relative_rmse(r.fog, analytic_image(sc, cfg[3])) < 0.01
