"""The light's shapes, device side: smoothstep and the superellipse of a cross-section or a
blocker, in the stable normalized form docs/model.md derives (no power above 1 in magnitude, so a
tiny roundness neither overflows nor underflows)."""

from __future__ import annotations

from types import SimpleNamespace

import warp as wp

from ..kcache import specialized
from ..precision import shader_ops
from .features import Features


def shape_functions(F: Features) -> SimpleNamespace:
    """smooth, clip_rounded and keep_square in F's precision (cached by precision)."""
    key = (F.precision, F.rounding, F.hardware_fp32)
    return specialized("shape", key, lambda: _build(*key))


def _build(precision: str, rounding: str, hardware_fp32: bool) -> SimpleNamespace:
    O = shader_ops(precision, rounding, hardware_fp32)
    add_, sub_, mul_, mad, rcp, pw = O.add, O.sub, O.mul, O.mad, O.rcp, O.pow
    mn, mx, sat = O.mn, O.mx, O.sat

    @wp.func(inline=True)
    def smooth(t: float):
        # t in [0, 1] already saturated: t^2 (3 - 2t)
        return mul_(mul_(t, t), mad(t, -2.0, 3.0))

    @wp.func(inline=True)
    def clip_rounded(x: float, y: float, inv_axes: wp.vec4, expo: wp.vec2, k: wp.vec2, tiny: float, eps: float):
        ui = mul_(x, inv_axes[0])
        vi = mul_(y, inv_axes[1])
        uo = mul_(x, inv_axes[2])
        vo = mul_(y, inv_axes[3])
        mi = mx(mx(ui, vi), tiny)
        mo = mx(mx(uo, vo), tiny)
        # max(u, v) <= rho <= 2^(1/n) max(u, v): clearly inside the inner shape (clip exactly 0) or
        # outside the outer one (exactly 1) needs no powers; k holds the bounds with a margin far
        # above the rounding error, so the skipped path would give the same value
        if mi * k[0] < 1.0:
            return 0.0
        if mo * k[1] > 1.0:
            return 1.0
        wi = mul_(mn(ui, vi), rcp(mi))
        wo = mul_(mn(uo, vo), rcp(mo))
        rho_i = mul_(mi, pw(add_(pw(wi, expo[0]), 1.0), expo[1]))
        rho_o = mul_(mo, pw(add_(pw(wo, expo[0]), 1.0), expo[1]))
        num = mul_(rho_o, sub_(rho_i, 1.0))
        den = mx(sub_(rho_i, rho_o), eps)
        return smooth(sat(mul_(num, rcp(den))))

    @wp.func(inline=True)
    def keep_square(x: float, y: float, sq: wp.vec4):
        # 1 - clip of the square case: (1 - smoothstep(a, A, x)) (1 - smoothstep(b, B, y))
        sx = smooth(sat(mad(x, sq[0], sq[1])))
        sy = smooth(sat(mad(y, sq[2], sq[3])))
        return mul_(sub_(1.0, sx), sub_(1.0, sy))

    return SimpleNamespace(smooth=smooth, clip_rounded=clip_rounded, keep_square=keep_square)
