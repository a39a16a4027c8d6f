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


# The omni light beside the view rays (bench/omni_convergence.py): a 10 W/sr point at (0.5, 0.3, 4)
# seen from the origin, its 1/r^2 peak sampled by whichever planes fall near it unless each slab
# integrates the inverse square
def beside_the_rays(far):
    fd = 1e-3
    light = fv.Uberlight(type="omni", position=(0.5, 0.3, 4.0), intensity=10.0 / fd**2, falloff=2.0, falloffdist=fd,
                         maxintensity=10.0 / fd**2, cuton=0.0, shadow=fv.ShadowMap(enabled=False))
    cam = fv.Camera(position=(0, 0, 0), look_at=(0, 0, 1), fov=60, resolution=(128, 128), near=0.001, far=far)
    return fv.Scene(camera=cam, medium=fv.Medium(sigma_s=0.04, sigma_a=0.01), lights=[light])


def light_image_mask(scene):
    # pixels more than 2 px from the light's image: (0.5, 0.3) / 4 over tan(30 deg), at 128 px
    t = math.tan(math.radians(30.0))
    x = (-0.5 / 4.0 / t + 1) * 64  # the camera looks down +z with +y up: world +x is image left
    y = (1 - 0.3 / 4.0 / t) * 64
    yy, xx = np.mgrid[0:128, 0:128] + 0.5
    return np.hypot(xx - x, yy - y) > 2.0


@pytest.mark.parametrize("far, planes", [(100.0, 32), (1000.0, 64)])
def test_omni_beside_the_rays_converges_with_every_doubling(far, planes):
    sc = beside_the_rays(far)
    truth = fv.reference.airlight_image(sc)
    mask = light_image_mask(sc)
    R = Renderer(sc)
    away, every = [], []
    for n in (16, 32, 64, 128, 256):
        fog = R.render(planes=n).fog
        away.append(relative_rmse(fog[mask], truth[mask]))
        every.append(relative_rmse(fog, truth))
    assert all(b < a for a, b in zip(away, away[1:])), away
    assert all(b < a for a, b in zip(every, every[1:])), every  # near the light's image too
    assert away[[16, 32, 64, 128, 256].index(planes)] <= 0.01


def test_midpoint_slabs_miss_the_peak():
    # the point-sampled rule on the same case: the error the exact slabs remove (a test that the
    # switch switches, and that the case is hard)
    sc = beside_the_rays(100.0)
    truth = fv.reference.airlight_image(sc)
    fog = Renderer(sc).render(planes=32, exact_slabs=False).fog
    assert relative_rmse(fog, truth) > 0.1


def test_radial_slab_weight_is_the_integral_of_the_inverse_square():
    import warp as wp

    from fogvol.render.device import radial_slab

    @wp.kernel
    def weights(u: wp.array(dtype=wp.vec4), out: wp.array(dtype=wp.vec2)):
        i = wp.tid()
        out[i] = radial_slab(u[i][0], u[i][1], u[i][2], u[i][3])

    # (u_a, u_b, h, sigma_t): slabs across, before and far past the closest approach
    cases = np.array([[-5.0, 7.0, 0.01, 0.0], [0.2, 0.9, 0.3, 0.0], [-40.0, -39.0, 2.0, 0.0], [-3.0, 2.0, 0.05, 0.4],
                      [1.0, 4.0, 0.5, 0.1]], np.float32)
    out = wp.empty(len(cases), dtype=wp.vec2, device="cpu")
    wp.launch(weights, dim=len(cases), inputs=[wp.array(cases, dtype=wp.vec4, device="cpu"), out], device="cpu")
    for (ua, ub, h, sig), (um, W) in zip(cases.astype(np.float64), out.numpy()):
        assert ua <= um <= ub
        # the estimate of int exp(-sig (u - ua)) / q^2 du is W / q_m^2; with sig = 0 it is exact
        u = np.linspace(ua, ub, 200001)
        f = np.exp(-sig * (u - ua)) / (h * h + u * u)
        exact = np.sum((f[1:] + f[:-1]) * 0.5 * np.diff(u))
        got = W / (h * h + um * um)
        # with sig > 0 the transmittance is taken at the angle's midpoint: second order in the
        # slab's angle, a few percent for a slab that spans the whole peak
        assert got == pytest.approx(exact, rel=1e-5 if sig == 0 else 0.03)
