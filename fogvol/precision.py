"""Simulated shader precisions: fp32, fp24 (R3x0's s16e7) and fp16 (IEEE half).

Definitions (the R3x0 documentation leaves them open, so fogvol fixes them):

* fp24 = s16e7: 1 sign bit, 7 exponent bits with bias 63, 16 stored mantissa bits (17 significant).
  Largest finite value ``MAX24 = (2 - 2**-16) * 2**63``, smallest normal ``MIN24 = 2**-62``.
  The top exponent is treated as reserved (as in IEEE), so these are the limits.
* Rounding is applied to the exact-in-fp32 result of each operation: ``nearest`` rounds to the
  nearest fp24 value, ties to even (default); ``truncate`` rounds toward zero.
* Results whose rounded magnitude is below ``MIN24`` flush to zero, keeping their sign (no denormals).
* Overflow saturates: anything beyond ``MAX24`` (including +-inf) becomes ``+-MAX24``. The hardware
  may produce infinity here; fogvol saturates so that no Inf can reach an image.
* NaN stays NaN (the shader code never produces one; the tests check that).
* fp16 is IEEE binary16 with its subnormals and ties-to-even rounding, except that overflow
  saturates to +-65504 for the same reason.

The Warp functions below round a float32; their numpy twins (``round_fp24``, ``round_fp16``) round
float32 or float64 arrays by bit manipulation and are bit-exact against each other and against an
independent frexp-based reference in the tests.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .constants import PRECISIONS, ROUNDINGS
from .kcache import specialized

MAX24 = (2.0 - 2.0**-16) * 2.0**63
MIN24 = 2.0**-62
MAX16 = 65504.0
MIN16 = 2.0**-14

# significant bits of each format (implied bit included)
BITS = {"fp32": 24, "fp24": 17, "fp16": 11}


# --------------------------------------------------------------------------------------------------
# numpy twins
# --------------------------------------------------------------------------------------------------

def _round_bits(x: np.ndarray, keep: int, mode: str) -> np.ndarray:
    """Round the significand of float32/float64 ``x`` to ``keep`` significant bits (exponent unbounded)."""
    if x.dtype == np.float32:
        utype, mbits = np.uint32, 23
    else:
        utype, mbits = np.uint64, 52
    drop = mbits - (keep - 1)
    b = x.view(utype)
    one = utype(1)
    low = utype((1 << drop) - 1)
    if mode == "nearest":
        half_minus = utype((1 << (drop - 1)) - 1)
        b = b + half_minus + ((b >> utype(drop)) & one)
    b = b & ~low
    out = b.view(x.dtype)
    # rounding must not turn inf/nan patterns into something else; those are handled by the callers
    return out


def _check_mode(mode: str):
    if mode not in ROUNDINGS:
        raise ValueError(f"rounding mode must be one of {ROUNDINGS}, not {mode!r}")


def round_fp24(x, mode: str = "nearest") -> np.ndarray:
    """Round float32/float64 values to fp24 (s16e7); returns the same dtype (float64 for others)."""
    _check_mode(mode)
    x = np.asarray(x)
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float64)
    finite = np.isfinite(x)
    r = _round_bits(np.where(finite, x, 0).astype(x.dtype), 17, mode)
    a = np.abs(r)
    r = np.where(a < MIN24, np.copysign(np.zeros_like(r), x), r)
    r = np.where(a > MAX24, np.copysign(np.full_like(r, MAX24), x), r)
    r = np.where(np.isinf(x), np.copysign(np.full_like(r, MAX24), x), r)
    return np.where(np.isnan(x), x, r)


def round_fp16(x, mode: str = "nearest") -> np.ndarray:
    """Round float32/float64 values to IEEE half (with subnormals), overflow saturating at 65504."""
    _check_mode(mode)
    x = np.asarray(x)
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float64)
    finite = np.isfinite(x)
    xs = np.where(finite, x, 0).astype(x.dtype)
    a = np.abs(xs)
    normal = _round_bits(xs, 11, mode)
    # subnormals are multiples of 2**-24; scaling by a power of two is exact
    q = np.where(a < MIN16, xs, 0.0) * 2.0**24
    sub = (np.rint(q) if mode == "nearest" else np.trunc(q)) * 2.0**-24
    r = np.where(a < MIN16, sub, normal).astype(x.dtype)
    r = np.copysign(r, xs)
    r = np.where(np.abs(r) > MAX16, np.copysign(np.full_like(r, MAX16), x), r)
    r = np.where(np.isinf(x), np.copysign(np.full_like(r, MAX16), x), r)
    return np.where(np.isnan(x), x, r)


def round_fp32(x, mode: str = "nearest") -> np.ndarray:
    _check_mode(mode)
    return np.asarray(x, dtype=np.float32)


def rounding_function(precision: str, mode: str = "nearest"):
    """The numpy twin for a precision name."""
    return {"fp32": round_fp32, "fp24": round_fp24, "fp16": round_fp16}[precision], mode


def round_to(x, precision: str, mode: str = "nearest") -> np.ndarray:
    fn, mode = rounding_function(precision, mode)
    return fn(x, mode)


def unit_roundoff(precision: str, mode: str = "nearest") -> float:
    """Largest relative error of one rounding: 2**-p for nearest, 2**(1-p) for truncation."""
    p = BITS[precision]
    return 2.0 ** (-p if mode == "nearest" else 1 - p)


# --------------------------------------------------------------------------------------------------
# Warp functions (float32 in, float32 out). Kernels pick one through wp.static at build time.
# Modules that use them must compile with fuse_fp=False: an FMA contraction would break the split.
# --------------------------------------------------------------------------------------------------

@wp.func(inline=True)
def _split(x: float, c: float):
    # Veltkamp: rounds x to (24 - log2(c - 1)) significant bits, to nearest, ties to even
    t = x * c
    return t - (t - x)


@wp.func(inline=True)
def _binade(a: float):
    # largest power of two <= a (a > 0 and normal)
    p = _split(a, 8388609.0)
    if p > a:
        p = p * 0.5
    return p


_MAX24 = wp.constant(MAX24)
_MIN24 = wp.constant(MIN24)
_MAX16 = wp.constant(MAX16)
_MIN16 = wp.constant(MIN16)


@wp.func(inline=True)
def rnd_fp32(x: float):
    return x


@wp.func(inline=True)
def rnd_fp24(x: float):
    v = wp.clamp(x, -_MAX24, _MAX24)
    r = _split(v, 129.0)
    if wp.abs(r) < _MIN24:
        r = wp.copysign(0.0, x)
    return r


@wp.func(inline=True)
def rnd_fp24_trunc(x: float):
    v = wp.clamp(x, -_MAX24, _MAX24)
    r = _split(v, 129.0)
    a = wp.abs(v)
    if wp.abs(r) > a:
        r = r - wp.sign(v) * _binade(a) * 1.52587890625e-05
    if wp.abs(r) < _MIN24:
        r = wp.copysign(0.0, x)
    return r


@wp.func(inline=True)
def rnd_fp16(x: float):
    v = wp.clamp(x, -_MAX16, _MAX16)
    r = float(0.0)
    if wp.abs(v) >= _MIN16:
        r = _split(v, 8193.0)
    else:
        # below 2**-14 the grid is 2**-24: adding 0.75 puts the float32 ulp there
        r = wp.copysign((v + 0.75) - 0.75, v)
    return r


@wp.func(inline=True)
def rnd_fp16_trunc(x: float):
    v = wp.clamp(x, -_MAX16, _MAX16)
    a = wp.abs(v)
    r = float(0.0)
    if a >= _MIN16:
        r = _split(v, 8193.0)
        if wp.abs(r) > a:
            r = r - wp.sign(v) * _binade(a) * 0.0009765625
    else:
        r = (v + 0.75) - 0.75
        if wp.abs(r) > a:
            r = r - wp.sign(v) * 5.960464477539063e-08
        r = wp.copysign(r, v)
    return r


_WARP_ROUNDERS = {
    ("fp32", "nearest"): rnd_fp32,
    ("fp32", "truncate"): rnd_fp32,
    ("fp24", "nearest"): rnd_fp24,
    ("fp24", "truncate"): rnd_fp24_trunc,
    ("fp16", "nearest"): rnd_fp16,
    ("fp16", "truncate"): rnd_fp16_trunc,
}


def warp_rounder(precision: str, mode: str = "nearest"):
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, not {precision!r}")
    _check_mode(mode)
    return _WARP_ROUNDERS[(precision, mode)]


@wp.func_native("return ::exp2f(x);")
def exp2(x: float) -> float: ...


# fp32's mad and dp3 as fused multiply-adds, one rounding each: a GPU's compiler fuses them anyway
# (fuse_fp), but a CPU's keeps Warp's separate statements a*b and +c as two instructions. Fused by
# hand, not by -ffp-contract=fast, so that every kernel variant rounds alike (the specialized and
# the all-features kernels give images equal bit for bit). 4% off lantern_omni's CPU frame.
@wp.func_native("return ::fmaf(a, b, c);")
def fma(a: float, b: float, c: float) -> float: ...


# min and max as one instruction on a CPU too: Warp's own return the other operand when one is
# NaN, a compare, a NaN test and two selects on the host (four instructions where minss is one, a
# dozen a fragment). These return b when either is NaN (x86's minss, maxss): the same value
# wherever b is not NaN, as for every operand the light model passes them (its bounds are
# constants). A GPU's fminf and fmaxf are one instruction already.
@wp.func_native("""
#if defined(__CUDA_ARCH__)
return ::fminf(a, b);
#else
return a < b ? a : b;
#endif
""")
def fmin(a: float, b: float) -> float: ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return ::fmaxf(a, b);
#else
return a > b ? a : b;
#endif
""")
def fmax(a: float, b: float) -> float: ...


@wp.func(inline=True)
def fclamp(x: float, lo: float, hi: float):
    return fmin(fmax(x, lo), hi)


# fp32 on a GPU: the hardware's reciprocal, reciprocal square root, log2 and exp2 (one MUFU
# instruction each, within 2 ulp, as a pixel shader's rcp, rsq, log and exp are approximate)
# instead of the IEEE-rounded division and square root, whose refinement and slow-path branches
# were a third of a spot light's plane loop (bench/sass.py). Flushing subnormals (.ftz), as a
# pixel shader does, drops the range scaling that ptxas otherwise wraps around each MUFU (five to
# seven instructions); the light model's operands are kept at or above 2^-60 (LIMITS), so no
# result changes but those that are subnormal. The CPU keeps the exact operations.
def _mufu(op: str, cpu: str) -> str:
    """A native snippet: the GPU's ``op.approx.ftz.f32`` on x, or the C expression ``cpu``."""
    return f"""
#if defined(__CUDA_ARCH__)
float r;
asm("{op}.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(x));
return r;
#else
return {cpu};
#endif
"""


@wp.func_native(_mufu("rcp", "1.0f / x"))
def rcp_hw(x: float) -> float: ...


@wp.func_native(_mufu("rsqrt", "1.0f / ::sqrtf(x)"))
def rsq_hw(x: float) -> float: ...


@wp.func_native(_mufu("lg2", "::log2f(x)"))
def lg2_hw(x: float) -> float: ...


@wp.func_native(_mufu("ex2", "::exp2f(x)"))
def ex2_hw(x: float) -> float: ...


class ShaderOps:
    """The ps_2_0 instruction vocabulary as Warp functions, each rounding its result once.

    The light model is written in these operations, so the fp24 variant rounds exactly where the
    pixel shader would (after every instruction) and the fp32 variant runs the same sequence
    unrounded. ``pow`` is the ps_2_0 macro: log, mul, exp, each rounded. The Warp functions of
    add, sub, mul and pow are named with a trailing "_" (the attributes without it): Warp resolves
    the operators + - * ** to a function of the enclosing scope with the operator's name. ``hardware_fp32``: on a
    GPU, fp32's rcp, rsq, ex2 and lg2 are the hardware's approximations (see rcp_hw), else the
    IEEE operations (RenderOptions.hardware_fp32).
    """

    def __init__(self, precision: str, mode: str, hardware_fp32: bool = True):
        R = warp_rounder(precision, mode)
        self.precision, self.mode, self.round = precision, mode, R

        @wp.func(inline=True)
        def add_(a: float, b: float):
            return R(a + b)

        @wp.func(inline=True)
        def sub_(a: float, b: float):
            return R(a - b)

        @wp.func(inline=True)
        def mul_(a: float, b: float):
            return R(a * b)

        fused = precision == "fp32"

        @wp.func(inline=True)
        def mad(a: float, b: float, c: float):
            if wp.static(fused):
                return fma(a, b, c)
            return R(a * b + c)

        # the rounded precisions round exact results (see rcp_hw)
        hw = precision == "fp32" and hardware_fp32

        @wp.func(inline=True)
        def rcp(a: float):
            if wp.static(hw):
                return rcp_hw(a)
            return R(1.0 / a)

        @wp.func(inline=True)
        def rsq(a: float):
            if wp.static(hw):
                return rsq_hw(wp.abs(a))
            return R(1.0 / wp.sqrt(wp.abs(a)))

        @wp.func(inline=True)
        def ex2(a: float):
            if wp.static(hw):
                return ex2_hw(a)
            return R(exp2(a))

        @wp.func(inline=True)
        def lg2(a: float):
            if wp.static(hw):
                return lg2_hw(wp.abs(a))
            return R(wp.log2(wp.abs(a)))

        @wp.func(inline=True)
        def pow_(a: float, b: float):
            return ex2(mul_(lg2(a), b))

        @wp.func(inline=True)
        def mn(a: float, b: float):
            return fmin(a, b)

        @wp.func(inline=True)
        def mx(a: float, b: float):
            return fmax(a, b)

        @wp.func(inline=True)
        def sat(a: float):
            return fclamp(a, 0.0, 1.0)

        @wp.func(inline=True)
        def cmp(a: float, b: float, c: float):
            # ps_2_0 cmp: a >= 0 ? b : c
            return wp.where(a >= 0.0, b, c)

        @wp.func(inline=True)
        def lrp(t: float, a: float, b: float):
            # ps_2_0 lrp: t * a + (1 - t) * b, one instruction
            return R(t * a + (1.0 - t) * b)

        @wp.func(inline=True)
        def frc(a: float):
            return R(a - wp.floor(a))

        @wp.func(inline=True)
        def dp3(a: wp.vec3, b: wp.vec3):
            if wp.static(fused):
                return fma(a[0], b[0], fma(a[1], b[1], a[2] * b[2]))
            return R(wp.dot(a, b))

        @wp.func(inline=True)
        def r3(a: wp.vec3):
            return wp.vec3(R(a[0]), R(a[1]), R(a[2]))

        @wp.func(inline=True)
        def mul3(a: wp.vec3, b: wp.vec3):
            return r3(wp.cw_mul(a, b))

        @wp.func(inline=True)
        def scl3(a: wp.vec3, s: float):
            return r3(a * s)

        @wp.func(inline=True)
        def add3(a: wp.vec3, b: wp.vec3):
            return r3(a + b)

        @wp.func(inline=True)
        def sub3(a: wp.vec3, b: wp.vec3):
            return r3(a - b)

        @wp.func(inline=True)
        def lrp3(t: float, a: wp.vec3, b: wp.vec3):
            return r3(t * a + (1.0 - t) * b)

        for name, fn in list(locals().items()):
            if isinstance(fn, wp.Function):
                setattr(self, name.rstrip("_"), fn)


def shader_ops(precision: str, mode: str = "nearest", hardware_fp32: bool = True) -> ShaderOps:
    key = (precision, mode if precision != "fp32" else "nearest", bool(hardware_fp32))
    return specialized("shader ops", key, lambda: ShaderOps(*key))


def _round_kernel(precision: str, mode: str):
    def build():
        rnd = warp_rounder(precision, mode)

        @wp.kernel(enable_backward=False, module="unique", module_options={"fuse_fp": False})
        def round_array(x: wp.array(dtype=float), y: wp.array(dtype=float)):
            i = wp.tid()
            y[i] = wp.static(rnd)(x[i])

        return round_array

    return specialized("round", (precision, mode), build)


def warp_round(x, precision: str, mode: str = "nearest", device: str = "cpu") -> np.ndarray:
    """Round a float32 array with the Warp functions the kernels use (for tests and tools)."""
    x = np.ascontiguousarray(x, dtype=np.float32).ravel()
    xa = wp.array(x, dtype=float, device=device)
    ya = wp.empty_like(xa)
    wp.launch(_round_kernel(precision, mode), dim=len(x), inputs=[xa, ya], device=device)
    return ya.numpy()
