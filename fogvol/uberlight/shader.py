"""The Überlight as a Warp function, specialized by feature set: ``light(P, lp) -> vec3``, the
light's colour x attenuation x (shadow and blocker mix) at a light-space point P.

Each stage of docs/model.md is one function below, in the order ``light`` runs them; a stage the
feature set leaves out is not compiled. What varies per fragment is written in the ps_2_0
operations of :class:`fogvol.precision.ShaderOps`, so an fp24 kernel rounds after every
instruction, as the pixel shader would. Early exits skip work whose result is known exactly (a
zero attenuation, or a fully occluded point with a black shadow colour gives 0 whatever follows),
so the image is the one the branch-free listing computes; the order of independent stages changes
no value.
"""

from __future__ import annotations

from types import SimpleNamespace

import warp as wp

from ..constants import LIMITS
from ..kcache import specialized
from ..precision import shader_ops
from ..textures import sample_bilinear
from .features import Features
from .occlusion import occlusion_functions
from .params import LightParams
from .shape import shape_functions


def light_function(F: Features):
    """``light(P, lp) -> vec3`` for feature set ``F`` (built once per key)."""
    return light_parts(F).light


def light_parts(F: Features) -> SimpleNamespace:
    """``light``; ``light_seen(P, lp, unocc)``: the light with its unoccluded fraction given
    (unocc >= 0) instead of looked up at P; ``unoccluded_at(P, lp)``: that fraction at P."""
    return specialized("light", F.key(), lambda: _build(F))


def _build(F: Features):
    O = shader_ops(F.precision, F.rounding, F.hardware_fp32)
    # The rounded add, sub and mul end in "_": Warp resolves the operators + - * to any function
    # of the enclosing scope named add, sub or mul, which would round fp32 interpolator and
    # frame-buffer arithmetic to the shader's precision.
    sub_, mul_, mad, rcp, rsq, pw = O.sub, O.mul, O.mad, O.rcp, O.rsq, O.pow
    ex2, lg2, mx, sat, cmp, dp3 = O.ex2, O.lg2, O.mx, O.sat, O.cmp, O.dp3
    R, r3, mul3, scl3, lrp3 = O.round, O.r3, O.mul3, O.scl3, O.lrp3
    S = shape_functions(F)
    smooth, clip_rounded, keep_square = S.smooth, S.clip_rounded, S.keep_square
    occ = occlusion_functions(F)
    shadow_lookup, shadow_nearest_lookup, blocker_factor = occ.shadow_lookup, occ.shadow_nearest_lookup, occ.blocker_factor
    full = F.full
    nblk = len(F.blockers)
    blk_rounded = {"rounded": 1, "square": 0, "mixed": -1}[F.blocker_shape]
    # a compile-time constant, so that the render kernel's own r2 = max(P.P, tiny) and its rsq are
    # recognised as this one and computed once
    tiny = LIMITS[F.precision]["tiny"]
    need_r2 = full or F.omni or F.falloff or F.beam

    @wp.func(inline=True)
    def switches(lp: LightParams):
        # (omni, parallel): compile-time constants, or run-time switches in the full kernel
        omni = int(wp.static(1 if F.omni else 0))
        parallel = int(wp.static(1 if F.parallel else 0))
        if wp.static(full):
            omni = lp.omni
            parallel = lp.parallel
        return omni, parallel

    @wp.func(inline=True)
    def depth_window(P: wp.vec3, r2: float, lp: LightParams, omni: int):
        # 1. (d, window): d = P.z for a spot, |P| for an omni light; both smoothsteps at once, and
        # for a spot whose near ramp starts below z = 0, no light at z <= 0 (ps_2_0's cmp)
        d = P[2]
        if wp.static(full or F.omni):
            if omni != 0:
                d = mul_(r2, rsq(r2))
        xn = mad(d, lp.win[0], lp.win[1])
        xf = mad(d, lp.win[2], lp.win[3])
        tn = float(1.0)
        tf = float(0.0)
        if wp.static(F.cpu):
            # smooth(sat(x)) is exactly 1 for x >= 1 and 0 for x <= 0 (in every precision), where
            # most of a light's volume lies: on a CPU those skip the polynomial (a GPU's warps
            # would diverge at the window's ends)
            if xn < 1.0:
                tn = smooth(sat(xn))
            if xf > 0.0:
                tf = smooth(sat(xf))
        else:
            tn = smooth(sat(xn))
            tf = smooth(sat(xf))
        window = mad(-tn, tf, tn)
        if wp.static(full or F.behind):
            if omni == 0:
                window = cmp(-P[2], 0.0, window)
        return d, window

    @wp.func(inline=True)
    def unoccluded(P: wp.vec3, d: float, lp: LightParams, omni: int, parallel: int):
        # 8. the unoccluded fraction: the shadow map's filter times every blocker's (first in the
        # code, so that shadowed points skip the rest)
        unocc = float(1.0)
        if wp.static(full):
            if lp.shadow_on != 0:
                unocc = shadow_lookup(lp, P, d, omni, parallel, lp.shadow_nearest)
            for bi in range(lp.nblockers):
                if unocc != 0.0:
                    b = lp.blockers[bi]
                    unocc = mul_(unocc, blocker_factor(b, P, lp, parallel, b.rounded))
        else:
            if wp.static(F.shadow == "bilinear"):
                unocc = shadow_lookup(lp, P, d, omni, parallel, 0)
            if wp.static(F.shadow == "nearest"):
                unocc = shadow_nearest_lookup(lp, P, d, omni, parallel)
            for bi in range(wp.static(nblk)):
                if unocc != 0.0:
                    b = lp.blockers[bi]
                    shape = int(wp.static(blk_rounded))
                    if wp.static(blk_rounded < 0):
                        shape = b.rounded
                    unocc = mul_(unocc, blocker_factor(b, P, lp, parallel, shape))
        return unocc

    @wp.func(inline=True)
    def cross_section(P: wp.vec3, z: float, lp: LightParams, parallel: int):
        # 4-5. the fraction the superellipse keeps at Q: P projected to z = 1 (or along parallel
        # rays) and sheared
        qx = P[0]
        qy = P[1]
        if parallel != 0:
            if wp.static(full or F.shear):
                qx = mad(P[2], -lp.shear[0], P[0])
                qy = mad(P[2], -lp.shear[1], P[1])
        else:
            iz = rcp(z)
            if wp.static(full or F.shear):
                qx = mad(P[0], iz, -lp.shear[0])
                qy = mad(P[1], iz, -lp.shear[1])
            else:
                qx = mul_(P[0], iz)
                qy = mul_(P[1], iz)
        x = wp.abs(qx)
        y = wp.abs(qy)
        keep = float(0.0)
        if wp.static(full):
            keep_r = float(0.0)
            keep_s = float(0.0)
            if lp.rounded != 0:
                keep_r = sub_(1.0, clip_rounded(x, y, lp.inv_axes, lp.expo, lp.clip_k, lp.tiny, lp.eps))
            else:
                keep_s = keep_square(x, y, lp.sq)
            keep = wp.where(lp.rounded != 0, keep_r, keep_s)
        elif wp.static(F.rounded):
            keep = sub_(1.0, clip_rounded(x, y, lp.inv_axes, lp.expo, lp.clip_k, lp.tiny, lp.eps))
        else:
            keep = keep_square(x, y, lp.sq)
        return keep

    @wp.func(inline=True)
    def distance_falloff(r2: float, z: float, lp: LightParams, parallel: int):
        # 2. in log2 form; the far side of an integer exponent in fp32 as a product
        rr = r2
        if wp.static(full or F.parallel):
            if parallel != 0:
                rr = mul_(z, z)
        power = int(wp.static(F.falloff_power))
        if wp.static(full):
            power = lp.fall_power
        f = float(0.0)
        if power > 0 and rr >= lp.fall_pow[0]:
            q = mul_(lp.fall_pow[0], rcp(rr))
            f = q
            if power == 1:
                f = mul_(lp.fall_pow[1], rsq(rr))
            elif power == 3:
                f = mul_(q, mul_(lp.fall_pow[1], rsq(rr)))
            elif power == 4:
                f = mul_(q, q)
        else:
            l = lg2(rr)
            # the listing computes both branches and selects (cmp); evaluating only the selected
            # one gives the same value
            if sub_(l, lp.fall_split) >= 0.0:
                f = ex2(mad(l, lp.fall_far[0], lp.fall_far[1]))
            else:
                f = ex2(mad(ex2(mad(l, lp.fall_near[0], lp.fall_near[1])), lp.fall_near[2], lp.fall_near[3]))
        return f

    @wp.func(inline=True)
    def slide(P: wp.vec3, lp: LightParams, parallel: int):
        # 6. the cookie's colour: a projective texture (coordinates from the interpolators)
        cs = P[0] * lp.cookie_scale[0]
        ct = P[1] * lp.cookie_scale[1]
        if parallel == 0:
            izt = 1.0 / wp.max(P[2], 1.0e-30)
            cs = cs * izt
            ct = ct * izt
        return r3(sample_bilinear(lp.cookie, 0.5 + cs + lp.cookie_offset[0], 0.5 - ct + lp.cookie_offset[1],
                                  lp.cookie_wrap))

    @wp.func(inline=True)
    def noise(P: wp.vec3, lp: LightParams):
        # 7. the noise factor, projected along the light's axis (z zeroed)
        nu = P[0] * lp.noise_scale + lp.noise_offset[0]
        nv = P[1] * lp.noise_scale + lp.noise_offset[1]
        nval = R(sample_bilinear(lp.noise, nu, nv, 2))
        nf = smooth(sat(mad(nval, lp.noise_mad[0], lp.noise_mad[1])))
        if wp.static(full):
            nf = wp.where(lp.noise_on != 0, nf, 1.0)
        return nf

    @wp.func(inline=True)
    def unoccluded_at(P: wp.vec3, lp: LightParams):
        omni, parallel = switches(lp)
        u = float(1.0)
        if wp.static(F.occlusion):
            d = P[2]
            if wp.static(full or F.omni):
                if omni != 0:
                    r2 = mx(dp3(P, P), wp.static(tiny))
                    d = mul_(r2, rsq(r2))
            u = unoccluded(P, d, lp, omni, parallel)
        return u

    @wp.func(inline=True)
    def light_seen(P: wp.vec3, lp: LightParams, seen: float):
        omni, parallel = switches(lp)
        spot = 1 - omni
        r2 = float(1.0)
        if wp.static(need_r2):
            r2 = mx(dp3(P, P), wp.static(tiny))
        z = mx(P[2], lp.tiny)
        d, atten = depth_window(P, r2, lp, omni)
        if atten == 0.0:
            return wp.vec3(0.0)
        unocc = float(1.0)
        if wp.static(F.occlusion):
            unocc = seen
            if unocc < 0.0:
                unocc = unoccluded(P, d, lp, omni, parallel)
            if unocc == 0.0 and lp.shadow_black != 0:
                return wp.vec3(0.0)
        if wp.static(full or not F.omni):
            if spot != 0:
                atten = mul_(atten, cross_section(P, z, lp, parallel))
                if atten == 0.0:
                    return wp.vec3(0.0)
        if wp.static(full or F.falloff):
            atten = mul_(atten, distance_falloff(r2, z, lp, parallel))
        if wp.static(full or F.beam):
            if spot != 0 and parallel == 0:  # 3. beam distribution
                atten = mul_(atten, pw(mul_(z, rsq(r2)), lp.beam))
        lcol = lp.color
        if wp.static(full or F.cookie):
            if spot != 0:
                lcol = mul3(lcol, slide(P, lp, parallel))
        if wp.static(full or F.noise):
            atten = mul_(atten, noise(P, lp))
        if wp.static(F.occlusion):
            lcol = lrp3(unocc, lcol, lp.shadowcolor)
        # 9. intensity (folded into the colours on the host) x attenuation
        return scl3(lcol, atten)

    @wp.func(inline=True)
    def light(P: wp.vec3, lp: LightParams):
        return light_seen(P, lp, -1.0)

    return SimpleNamespace(light=light, light_seen=light_seen, unoccluded_at=unoccluded_at)
