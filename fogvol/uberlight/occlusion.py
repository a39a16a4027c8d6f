"""Occlusion, device side: shadow-map lookups (2x2 percentage-closer or nearest, a cube map for
an omni light) and blockers (superellipse flags), written in the ps_2_0 operations of the light's
precision. ``occlusion_functions(F)`` builds them for one feature set."""

from __future__ import annotations

from types import SimpleNamespace

import warp as wp

from ..kcache import specialized
from ..precision import fclamp, shader_ops
from ..shadow import unpack_bounds
from ..textures import fetch
from .features import Features
from .params import BlockerParams, LightParams
from .shape import shape_functions


def occlusion_functions(F: Features) -> SimpleNamespace:
    """shadow_lookup, shadow_nearest_lookup and blocker_factor for ``F`` (cached by its key)."""
    return specialized("occlusion", F.key(), lambda: _build(F))


def _build(F: Features) -> SimpleNamespace:
    O = shader_ops(F.precision, F.rounding, F.hardware_fp32)
    add_, sub_, mul_, mad, rcp = O.add, O.sub, O.mul, O.mad, O.rcp
    mn, mx, cmp, lrp, frc = O.mn, O.mx, O.cmp, O.lrp, O.frc
    R = O.round
    S = shape_functions(F)
    clip_rounded, keep_square = S.clip_rounded, S.keep_square
    exact_addressing = F.precision == "fp32" and not F.full

    @wp.func(inline=True)
    def shadow_tap(lp: LightParams, face: int, u: float, v: float, dref: float):
        # one point-sampled texld (clamp addressing) and the depth compare; an omni light's faces
        # are one atlas of six stacked faces, addressed by v' = (v + face) / 6 as the shader does
        n = lp.sm_res
        i = wp.clamp(int(wp.floor(fclamp(u, -1.0, 2.0) * float(n))), 0, n - 1)
        rows = n
        vv = v
        if face >= 0:
            rows = 6 * n
            vv = mul_(add_(v, float(face)), lp.sm_six)
        j = wp.clamp(int(wp.floor(fclamp(vv, -1.0, 2.0) * float(rows))), 0, rows - 1)
        st = R(fetch(lp.shadow, j, i))
        return cmp(sub_(st, dref), 1.0, 0.0)

    @wp.func(inline=True)
    def shadow_texel(lp: LightParams, face: int, i: int, j: int, dref: float):
        # shadow_tap's texel by its integer index: clamp addressing, an omni face's rows
        n = lp.sm_res
        row = wp.clamp(j, 0, n - 1)
        if face >= 0:
            row = row + face * n
        return cmp(sub_(fetch(lp.shadow, row, wp.clamp(i, 0, n - 1)), dref), 1.0, 0.0)

    @wp.func(inline=True)
    def shadow_pcf(lp: LightParams, face: int, X: float, Y: float, dref: float, omni: int, nearest: int):
        # 2x2 percentage-closer filter at texel-space (X, Y) (texel centres on integers)
        fx = frc(X)
        fy = frc(Y)
        if wp.static(exact_addressing):
            # unrounded, the texture coordinates the shader forms, (floor(X) + 1/2) / res, address
            # texel floor(X) exactly (a margin of half a texel against an error of ~res ulps), so
            # the texel indices are taken directly; clamping X first keeps the int conversion
            # defined and gives the taps that clamp addressing gives
            lim = float(3 * lp.sm_res)
            ix = int(wp.floor(fclamp(X, -lim, lim)))
            iy = int(wp.floor(fclamp(Y, -lim, lim)))
            n = lp.sm_res
            if wp.static(F.footprint_bounds) and ix >= 0 and iy >= 0 and ix < n and iy < n:
                # Away from a shadow's edge the four taps agree: the reference depth on one side
                # of their min and max decides all four compares (subtraction is monotonic), and
                # the filter of four equal values is that value, exactly
                shift = int(wp.static(F.bounds_shift))
                row = iy >> shift
                if face >= 0:
                    row = row + face * ((n + wp.static(F.bounds_block - 1)) >> shift)
                b = unpack_bounds(fetch(lp.shadow_bounds, row, ix >> shift))
                if sub_(b[0], dref) >= 0.0:
                    return 1.0
                if sub_(b[1], dref) < 0.0:
                    return 0.0
            if nearest != 0:
                fx = cmp(sub_(fx, 0.5), 1.0, 0.0)
                fy = cmp(sub_(fy, 0.5), 1.0, 0.0)
            e00 = shadow_texel(lp, face, ix, iy, dref)
            e10 = shadow_texel(lp, face, ix + 1, iy, dref)
            e01 = shadow_texel(lp, face, ix, iy + 1, dref)
            e11 = shadow_texel(lp, face, ix + 1, iy + 1, dref)
            return lrp(fy, lrp(fx, e11, e01), lrp(fx, e10, e00))
        u0 = mad(sub_(X, fx), lp.sm_k[0], lp.sm_k[1])
        v0 = mad(sub_(Y, fy), lp.sm_k[0], lp.sm_k[1])
        u1 = add_(u0, lp.sm_k[0])
        v1 = add_(v0, lp.sm_k[0])
        if omni != 0:  # keep the taps inside the cube face (the faces share one atlas)
            u0 = mn(mx(u0, lp.sm_k[1]), lp.sm_k[2])
            v0 = mn(mx(v0, lp.sm_k[1]), lp.sm_k[2])
            u1 = mn(mx(u1, lp.sm_k[1]), lp.sm_k[2])
            v1 = mn(mx(v1, lp.sm_k[1]), lp.sm_k[2])
        if nearest != 0:  # the nearest texel is the bilinear footprint with snapped weights
            fx = cmp(sub_(fx, 0.5), 1.0, 0.0)
            fy = cmp(sub_(fy, 0.5), 1.0, 0.0)
        l00 = shadow_tap(lp, face, u0, v0, dref)
        l10 = shadow_tap(lp, face, u1, v0, dref)
        l01 = shadow_tap(lp, face, u0, v1, dref)
        l11 = shadow_tap(lp, face, u1, v1, dref)
        top = lrp(fx, l10, l00)
        bot = lrp(fx, l11, l01)
        return lrp(fy, bot, top)

    @wp.func(inline=True)
    def cube_coords(lp: LightParams, P: wp.vec3):
        # the cube face and its texel-space coordinates, chosen with cmp as a ps_2_0 shader must
        # (a CPU kernel branches on the same conditions)
        ax = wp.abs(P[0])
        ay = wp.abs(P[1])
        az = wp.abs(P[2])
        sc = float(0.0)
        tc = -P[1]
        ma = float(0.0)
        face = float(0.0)
        if wp.static(not F.cpu):
            kx = mn(sub_(ax, ay), sub_(ax, az))  # >= 0: x is the major axis
            kyz = sub_(ay, az)  # >= 0: y rather than z
            sc = cmp(kyz, P[0], cmp(P[2], P[0], -P[0]))
            tc = cmp(kyz, cmp(P[1], P[2], -P[2]), -P[1])
            ma = cmp(kyz, ay, az)
            face = cmp(kyz, cmp(P[1], 2.0, 3.0), cmp(P[2], 4.0, 5.0))
            sc = cmp(kx, cmp(P[0], -P[2], P[2]), sc)
            tc = cmp(kx, -P[1], tc)
            ma = cmp(kx, ax, ma)
            face = cmp(kx, cmp(P[0], 0.0, 1.0), face)
        else:
            # on a CPU the same cmp conditions, min(ax - ay, ax - az) >= 0 for x and ay - az >= 0
            # for y, taken as branches: one case's selects instead of all three's (9% off
            # lantern_omni; a GPU's warps would diverge at the faces' edges)
            if sub_(ax, ay) >= 0.0 and sub_(ax, az) >= 0.0:
                sc = cmp(P[0], -P[2], P[2])
                ma = ax
                face = cmp(P[0], 0.0, 1.0)
            elif sub_(ay, az) >= 0.0:
                sc = P[0]
                tc = cmp(P[1], P[2], -P[2])
                ma = ay
                face = cmp(P[1], 2.0, 3.0)
            else:
                sc = cmp(P[2], P[0], -P[0])
                ma = az
                face = cmp(P[2], 4.0, 5.0)
        ima = rcp(mx(ma, lp.tiny))
        X = mad(mul_(sc, ima), lp.sm_k[3], lp.sm_c)
        Y = mad(mul_(tc, ima), lp.sm_k[3], lp.sm_c)
        return wp.vec3(X, Y, face)

    @wp.func(inline=True)
    def shadow_coords(lp: LightParams, P: wp.vec3, omni: int, parallel: int, shader_divide: int):
        # (X, Y, face) in texel space: from the cube face selection (omni, face 0-5), else from the
        # interpolator (face -1), a radial spot's projective divide done by the shader (rounded,
        # as the filtering shader must) or by the texture unit (texldp: fp32)
        if omni != 0:
            return cube_coords(lp, P)
        tx = lp.sm_tex[0] * P[0] + lp.sm_tex[1] * P[2]
        ty = lp.sm_tex[2] * P[1] + lp.sm_tex[3] * P[2]
        if parallel != 0:
            return wp.vec3(tx + lp.sm_par[0], ty + lp.sm_par[1], -1.0)
        if shader_divide != 0:
            w = rcp(mx(P[2], lp.tiny))
            return wp.vec3(mul_(tx, w), mul_(ty, w), -1.0)
        iz = 1.0 / wp.max(P[2], 1.0e-30)
        return wp.vec3(tx * iz, ty * iz, -1.0)

    @wp.func(inline=True)
    def shadow_lookup(lp: LightParams, P: wp.vec3, d: float, omni: int, parallel: int, nearest: int):
        dref = mad(d, lp.shadow_ref[0], lp.shadow_ref[1])
        c = shadow_coords(lp, P, omni, parallel, 1)
        return shadow_pcf(lp, int(c[2]), c[0], c[1], dref, omni, nearest)

    @wp.func(inline=True)
    def shadow_nearest_lookup(lp: LightParams, P: wp.vec3, d: float, omni: int, parallel: int):
        # one texld at the nearest texel
        dref = mad(d, lp.shadow_ref[0], lp.shadow_ref[1])
        c = shadow_coords(lp, P, omni, parallel, 0)
        if omni != 0:  # the shader computes the face's texture coordinates
            return shadow_tap(lp, int(c[2]), mad(c[0], lp.sm_k[0], lp.sm_k[1]), mad(c[1], lp.sm_k[0], lp.sm_k[1]),
                              dref)
        inv = 1.0 / float(lp.sm_res)
        return shadow_tap(lp, -1, (wp.floor(c[0] + 0.5) + 0.5) * inv, (wp.floor(c[1] + 0.5) + 0.5) * inv, dref)

    @wp.func(inline=True)
    def blocker_factor(b: BlockerParams, P: wp.vec3, lp: LightParams, parallel: int, rounded: int):
        pb1 = b.rot * P + b.org
        pb2 = b.src
        if parallel != 0:
            pb2 = b.rot * wp.vec3(P[0], P[1], 0.0) + b.org
        z1 = pb1[2]
        z2 = pb2[2]
        vx = sub_(pb1[0], pb2[0])
        vy = sub_(pb1[1], pb2[1])
        vz = sub_(z1, z2)
        vz = cmp(sub_(wp.abs(vz), lp.tiny), vz, lp.tiny)
        k = mul_(z1, rcp(vz))
        px = wp.abs(mad(-vx, k, pb1[0]))
        py = wp.abs(mad(-vy, k, pb1[1]))
        c = float(0.0)
        if rounded != 0:
            c = clip_rounded(px, py, b.inv_axes, b.expo, b.clip_k, lp.tiny, lp.eps)
        else:
            c = sub_(1.0, keep_square(px, py, b.sq))
        return cmp(mul_(z1, z2), 1.0, c)


    return SimpleNamespace(shadow_lookup=shadow_lookup, shadow_nearest_lookup=shadow_nearest_lookup,
                           blocker_factor=blocker_factor)
