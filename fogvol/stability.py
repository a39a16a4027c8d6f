"""The stability suite: stiff media, the classic formulas' traps, extreme scales and odd geometry.

Every case is a small scene that must render without NaN or Inf in every precision. ``run_case``
renders it in fp32, fp24 and fp16 and, where the float64 reference can follow, compares against
it. Used by tests/test_stability.py and bench/stability.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .light import Uberlight
from .reference import relative_rmse, render_reference
from .render import Renderer
from .scene import Camera, Medium, Mesh, RenderSettings, Scene


def _box(cx=0.0, cy=0.0, cz=0.0, sx=1.0, sy=1.0, sz=1.0):
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    v = v * [sx, sy, sz] + [cx, cy, cz]
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def base_scene(scale: float = 1.0, light: Uberlight | None = None, medium: Medium | None = None,
               camera: Camera | None = None, meshes=None, res=(32, 18)) -> Scene:
    """A spot over a floor with a box in the beam, all lengths times ``scale``."""
    s = scale
    cam = camera or Camera(position=(-4 * s, 2.5 * s, 5 * s), look_at=(0, 1 * s, 0), fov=50, resolution=res,
                           near=0.05 * s, far=40 * s)
    if light is None:
        light = Uberlight(position=(1 * s, 5 * s, 0.5 * s), aim=(0, 0, 0), width=0.4, height=0.3, intensity=20,
                          roundness=0.6, cuton=0.2 * s)
    if meshes is None:
        fv_, ff = _box(0, -0.05 * s, 0, 12 * s, 0.1 * s, 12 * s)
        bv, bf = _box(0.2 * s, 1.2 * s, 0, 0.6 * s, 0.6 * s, 0.6 * s)
        meshes = [Mesh(vertices=fv_, faces=ff), Mesh(vertices=bv, faces=bf, albedo=(0.6, 0.5, 0.4))]
    med = medium or Medium(sigma_s=0.08 / s, sigma_a=0.01 / s, g=0.3)
    return Scene(camera=cam, medium=med, lights=[light], meshes=meshes, render=RenderSettings(planes=64))


@dataclass
class Case:
    name: str
    scene: Scene
    reference: bool = True  # whether the float64 reference can follow this case
    planes: int = 64


def cases() -> list:
    out = []
    L = dict(position=(1, 5, 0.5), aim=(0, 0, 0), width=0.4, height=0.3, intensity=20, roundness=0.6, cuton=0.2)
    # stiff media: optical thickness per plane from 1e-6 to 1e4, and exactly zero extinction
    # from inside the beam, just below the light (in thick fog only light near its source survives)
    inside = Camera(position=(0.96, 4.8, 0.48), look_at=(0, 0, 0), fov=70, resolution=(32, 18), near=0.01, far=40)
    for tau in (1e-6, 1e-3, 1.0, 1e2, 1e4):
        # a plane spans about 5 m / 64 here
        st = tau * 64 / 5.0
        out.append(Case(f"optical thickness per plane {tau:g}", base_scene(medium=Medium(sigma_t=st, albedo=0.9),
                                                                           camera=inside)))
    out.append(Case("sigma_t exactly 0", base_scene(medium=Medium(sigma_s=0.0, sigma_a=0.0))))
    # the traps of the classic formulas (docs/model.md, "Stable forms")
    for r in (0.0, 1e-7, 1e-5, 1.0, 2.0, 5.0):
        out.append(Case(f"roundness {r:g}", base_scene(light=Uberlight(**{**L, "roundness": r}))))
    out.append(Case("equal smoothstep edges", base_scene(light=Uberlight(**{**L, "cuton": 2.0, "nearedge": 0.0,
                                                                           "cutoff": 6.0, "faredge": 0.0,
                                                                           "wedge": 0.0, "hedge": 0.0}))))
    out.append(Case("falloff with default maxintensity", base_scene(light=Uberlight(**{**L, "falloff": 2.0}))))
    out.append(Case("falloffdist 0", base_scene(light=Uberlight(**{**L, "falloff": 2.0, "falloffdist": 0.0}))))
    out.append(Case("falloffdist 1e30", base_scene(light=Uberlight(**{**L, "falloff": 1.0, "falloffdist": 1e30,
                                                                     "maxintensity": 4.0}))))
    out.append(Case("intensity 0", base_scene(light=Uberlight(**{**L, "intensity": 0.0, "falloff": 2.0,
                                                                "maxintensity": 3.0}))))
    out.append(Case("beam with points behind the light", base_scene(
        light=Uberlight(**{**L, "beamdistribution": 3.0, "cuton": 0.0, "nearedge": 0.0}),
        camera=Camera(position=(1, 6, 0.7), look_at=(0, 0, 0), fov=120, resolution=(32, 18), near=0.01, far=40))))
    out.append(Case("camera on the centre line", base_scene(
        camera=Camera(position=(1.2, 6, 0.6), look_at=(0, 0, 0), fov=40, resolution=(32, 18), near=0.01, far=40))))
    out.append(Case("camera at the light, z <= 0 around it", base_scene(
        camera=Camera(position=(1, 5, 0.5), look_at=(-1, 3, 0), fov=100, resolution=(32, 18), near=1e-3, far=40))))
    # extreme scales
    for s in (1e-4, 1e5):
        out.append(Case(f"scene scale {s:g} m", base_scene(scale=s, light=Uberlight(
            position=(1 * s, 5 * s, 0.5 * s), aim=(0, 0, 0), width=0.4, height=0.3, intensity=20, roundness=0.6,
            cuton=0.2 * s, shadow=_bias_for(s)))))
    out.append(Case("cutoff 1e6 (default), near plane 1e-6", base_scene(
        light=Uberlight(**{**L, "cutoff": 1e6}),
        camera=Camera(position=(-4, 2.5, 5), look_at=(0, 1, 0), fov=50, resolution=(32, 18), near=1e-6, far=1e4))))
    out.append(Case("camera inside the light volume", base_scene(
        camera=Camera(position=(0.6, 3.0, 0.3), look_at=(0, 0, 0), fov=70, resolution=(32, 18), near=0.01, far=40))))
    bv, bf = _box(1, 5, 0.5, 0.5, 0.5, 0.5)
    fv_, ff = _box(0, -0.05, 0, 12, 0.1, 12)
    out.append(Case("light inside a mesh", base_scene(meshes=[Mesh(vertices=fv_, faces=ff),
                                                              Mesh(vertices=bv, faces=bf)])))
    out.append(Case("one plane", base_scene(), planes=1))
    out.append(Case("a 1x1 image", base_scene(res=(1, 1))))
    # degenerate triangles (repeated vertices, zero area) and an inside-out mesh (reversed winding)
    dv = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [0, 1, 0]], float)
    df = np.array([[0, 1, 2], [3, 4, 3], [0, 0, 0]])
    rv, rf = _box(0.2, 1.2, 0, 0.6, 0.6, 0.6)
    out.append(Case("degenerate and inside-out meshes", base_scene(meshes=[
        Mesh(vertices=fv_, faces=ff), Mesh(vertices=dv, faces=df), Mesh(vertices=rv, faces=rf[:, ::-1])])))
    out.append(Case("omni in fog, inverse square", base_scene(light=Uberlight(
        type="omni", position=(0, 2, 0), intensity=4, falloff=2, falloffdist=0.5, maxintensity=8, cuton=0.0,
        cutoff=30))))
    out.append(Case("parallel rays, sheared", base_scene(light=Uberlight(**{**L, "parallelrays": True, "width": 1.0,
                                                                            "height": 0.8, "shearx": 0.3}))))
    return out


def _bias_for(scale: float):
    from .light import ShadowMap

    return ShadowMap(bias=0.0, slopebias=1.5)


@dataclass
class CaseResult:
    name: str
    max_value: float
    non_finite: int
    error_vs_reference: float | None
    fp24_vs_fp32: float
    fp16_vs_fp32: float


def run_case(case: Case, device: str = "cpu", reference: bool = True) -> CaseResult:
    R = Renderer(case.scene, device=device)
    try:
        imgs = {p: R.render(planes=case.planes, precision=p).beauty for p in ("fp32", "fp24", "fp16")}
    finally:
        R.close()
    bad = sum(int(np.count_nonzero(~np.isfinite(v))) for v in imgs.values())
    ref_err = None
    if reference and case.reference:
        ref = render_reference(case.scene, samples=512)
        ref_err = (relative_rmse(imgs["fp32"], ref.beauty) if np.abs(ref.beauty).max() > 1e-30
                   else float(np.abs(imgs["fp32"]).max()))
    finite = {p: np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0) for p, v in imgs.items()}

    def diff(p):  # relative, unless the fp32 image is black (then absolute)
        if np.abs(finite["fp32"]).max() < 1e-30:
            return float(np.abs(finite[p]).max())
        return relative_rmse(finite[p], finite["fp32"])

    return CaseResult(case.name, float(max(np.abs(v).max() for v in finite.values())), bad, ref_err,
                      diff("fp24"), diff("fp16"))
