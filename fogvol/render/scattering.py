"""What a fog fragment adds: the light it receives, scattered toward the eye by the medium.

    S = E(P) x sigma_s x phase(cos theta) x exp(-sigma_t d_light)

with E the Überlight's colour x attenuation at the light-space point P, d_light the distance the
light travels to P and theta the scattering angle (Henyey-Greenstein, or isotropic for g = 0).
``shade_fragments`` runs this shader alone on given points, for tests and the cost model.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import warp as wp

from ..constants import LIMITS
from ..kcache import specialized
from ..light import Uberlight
from ..precision import shader_ops
from ..uberlight import LightParams, features_of, light_constants, to_params
from ..uberlight.shader import light_parts
from ..uberlight.features import Features
from .device import LightFrame
from .values import medium_constants, set_medium


def scattering_functions(F: Features, hg: bool) -> SimpleNamespace:
    """distance_and_cos and in_scatter for a light of feature set F (hg: Henyey-Greenstein)."""
    return specialized("scattering", (F.key(), hg), lambda: _build(F, hg))


def _build(F: Features, hg: bool) -> SimpleNamespace:
    O = shader_ops(F.precision, F.rounding, F.hardware_fp32)
    mul_, mad, rsq, ex2, mx, dp3, scl3 = O.mul, O.mad, O.rsq, O.ex2, O.mx, O.dp3, O.scl3
    tiny = LIMITS[F.precision]["tiny"]  # as the light function's: its r2 and rsq are shared

    @wp.func(inline=True)
    def distance_and_cos(P: wp.vec3, dir_u: wp.vec3, fr: LightFrame, parallel: int):
        # distance from the light along its ray, and cos of the scattering angle
        if parallel != 0:
            return wp.vec2(mul_(mx(P[2], 0.0), fr.par_len), -wp.dot(fr.par_dir, dir_u))
        r2 = mx(dp3(P, P), wp.static(tiny))
        rs = rsq(r2)
        return wp.vec2(mul_(r2, rs), mul_(-dp3(P, dir_u), rs))

    @wp.func(inline=True)
    def in_scatter(E: wp.vec3, P: wp.vec3, dir_u: wp.vec3, fr: LightFrame, parallel: int):
        dc = distance_and_cos(P, dir_u, fr, parallel)
        att = ex2(mul_(dc[0], fr.att_log2))
        p = fr.iso
        if wp.static(hg):
            y = rsq(mad(dc[1], -fr.phase[2], fr.phase[1]))
            p = mul_(fr.phase[0], mul_(y, mul_(y, y)))
        return scl3(E, mul_(att, p))

    return SimpleNamespace(distance_and_cos=distance_and_cos, in_scatter=in_scatter)


def fragment_kernel(F: Features, hg: bool, seen: bool = False):
    """The fog-plane shader alone, on given light-space points and view directions; ``seen``:
    with each fragment's unoccluded fraction given (light_seen) instead of looked up."""
    def build():
        parts = light_parts(F)
        light, light_seen = parts.light, parts.light_seen
        in_scatter = scattering_functions(F, hg).in_scatter
        full = F.full

        @wp.kernel(enable_backward=False, module="unique", module_options={"fuse_fp": F.precision == "fp32"})
        def shade_fragments(fr: LightFrame, lp: LightParams, points: wp.array(dtype=wp.vec3),
                            dirs: wp.array(dtype=wp.vec3), unocc: wp.array(dtype=float), out: wp.array(dtype=wp.vec3)):
            i = wp.tid()
            parallel = int(wp.static(1 if F.parallel else 0))
            if wp.static(full):
                parallel = lp.parallel
            P = points[i]
            E = wp.vec3(0.0)
            if wp.static(seen):
                E = light_seen(P, lp, unocc[i])
            else:
                E = light(P, lp)
            out[i] = in_scatter(E, P, dirs[i], fr, parallel)

        return shade_fragments

    return specialized("fragments", (F.key(), hg, seen), build)


def unoccluded_kernel(F: Features):
    """The unoccluded fraction (shadow map and blockers) alone, at given light-space points."""
    def build():
        unoccluded_at = light_parts(F).unoccluded_at

        @wp.kernel(enable_backward=False, module="unique", module_options={"fuse_fp": F.precision == "fp32"})
        def unoccluded(lp: LightParams, points: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
            i = wp.tid()
            out[i] = unoccluded_at(points[i], lp)

        return unoccluded

    return specialized("unoccluded", F.key(), build)


def _fragments(light: Uberlight, points, precision, rounding, shadow_map, device):
    F = features_of(light, precision, rounding, shadow=shadow_map is not None, cpu=wp.get_device(device).is_cpu)
    lp = to_params(light, light_constants(light, F, shadow_map), device)
    pts = wp.array(np.asarray(points, np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
    return F, lp, pts


def shade_fragments(light: Uberlight, medium, points, dirs, precision="fp32", rounding="nearest",
                    shadow_map=None, device="cpu", unoccluded=None):
    """The fog-plane shader's output (light x sigma_s x phase x light-to-sample transmittance) at
    light-space points seen along light-space unit directions ``dirs`` (both (N, 3));
    ``unoccluded`` (N,): each fragment's unoccluded fraction, given instead of looked up."""
    F, lp, pts = _fragments(light, points, precision, rounding, shadow_map, device)
    kernel = fragment_kernel(F, medium.g != 0.0, seen=unoccluded is not None)
    fr = LightFrame()
    set_medium(fr, medium_constants(medium, light, precision, rounding))
    drs = wp.array(np.asarray(dirs, np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
    unocc = wp.array(np.zeros(1) if unoccluded is None else np.asarray(unoccluded), dtype=float, device=device)
    out = wp.empty(len(pts), dtype=wp.vec3, device=device)
    wp.launch(kernel, dim=len(pts), inputs=[fr, lp, pts, drs, unocc, out], device=device)
    return out.numpy()


def unoccluded_fragments(light: Uberlight, points, precision="fp32", rounding="nearest", shadow_map=None,
                         device="cpu"):
    """The unoccluded fraction at light-space points (N, 3), as the shader looks it up."""
    F, lp, pts = _fragments(light, points, precision, rounding, shadow_map, device)
    out = wp.empty(len(pts), dtype=float, device=device)
    wp.launch(unoccluded_kernel(F), dim=len(pts), inputs=[lp, pts, out], device=device)
    return out.numpy()
