"""The closed-form airlight of an omni light with inverse-square falloff in a homogeneous medium
(Sun et al. 2005): the reference and the plane renderer against it."""

import math

import numpy as np
import pytest

import fogvol as fv
from fogvol.reference import airlight_image, away_from_light, beside_the_rays, render_reference, relative_rmse
from fogvol.render import Renderer

CONFIGS = [  # (sigma_s, sigma_a, light position, intensity)
    (0.1, 0.0, (0.0, 0.0, -4.0), 2.0),
    (0.3, 0.1, (1.0, 0.5, -3.0), 5.0),
    (0.05, 0.02, (-2.0, 1.0, -8.0), 20.0),
    (0.8, 0.2, (0.5, -0.5, -2.5), 1.0),
]


def omni_scene(sigma_s, sigma_a, pos, I0, res=(48, 27)):
    fd = 1e-3  # inverse square everywhere a ray gets to: (fd / r)^2 I = I0 / r^2
    light = fv.Uberlight(type="omni", position=pos, intensity=I0 / fd**2, falloff=2.0, falloffdist=fd,
                         cuton=0.0, cutoff=1e6, shadow=fv.ShadowMap(enabled=False))
    return fv.Scene(camera=fv.Camera(position=(0, 0, 0), look_at=(0, 0, -1), fov=60, resolution=res, near=0.01,
                                     far=20.0),
                    medium=fv.Medium(sigma_s=sigma_s, sigma_a=sigma_a, g=0.0), lights=[light])


def test_special_function_by_hand():
    from fogvol.reference.airlight import _F

    assert float(_F(0.0, 0.7)) == pytest.approx(0.7, rel=1e-12)  # A = 0: the integrand is 1
    # A small: exp(-A tan x) ~ 1 - A tan x, integral of tan is -ln cos
    A, v = 1e-6, 1.0
    assert float(_F(A, v)) == pytest.approx(v + A * math.log(math.cos(v)), rel=1e-10)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_reference_matches_the_closed_form(cfg):
    sc = omni_scene(*cfg, res=(32, 18))
    ref = render_reference(sc, samples=1024)
    assert relative_rmse(ref.fog, airlight_image(sc)) < 1e-4


@pytest.mark.parametrize("cfg", CONFIGS)
def test_renderer_within_one_percent_at_256_planes(cfg):
    sc = omni_scene(*cfg)
    r = Renderer(sc).render(planes=256)
    assert relative_rmse(r.fog, airlight_image(sc)) < 0.01


# The omni light beside the view rays (fogvol.reference.beside_the_rays): its 1/r^2 peak sampled by
# whichever planes fall near it unless each slab integrates the inverse square


@pytest.mark.parametrize("far, planes", [(100.0, 32), (1000.0, 64)])
@pytest.mark.parametrize("jitter", [False, True], ids=["uniform", "jittered"])
def test_omni_beside_the_rays_converges_with_every_doubling(far, planes, jitter):
    sc = beside_the_rays(far)
    truth = airlight_image(sc)
    mask = away_from_light(sc, 2.0)
    R = Renderer(sc)
    away, every = [], []
    counts = (16, 32, 64, 128, 256)
    for n in counts:
        fog = R.render(planes=n, jitter=jitter).fog
        away.append(relative_rmse(fog[mask], truth[mask]))
        every.append(relative_rmse(fog, truth))
    assert all(b < a for a, b in zip(away, away[1:])), away
    # near the light's image too; a jittered frame's pixel there keeps its own offset at every
    # count (one quadrature point, not a mean over offsets), so its error falls over every
    # quadrupling but not always over a doubling (0.05% to 0.07% at 128 to 256 planes)
    step = 2 if jitter else 1
    assert all(b < a for a, b in zip(every, every[step:])), every
    assert away[counts.index(planes)] <= 0.01


def test_midpoint_slabs_miss_the_peak():
    # the point-sampled rule on the same case: the error the exact slabs remove (a test that the
    # switch switches, and that the case is hard)
    sc = beside_the_rays(100.0)
    truth = airlight_image(sc)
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
