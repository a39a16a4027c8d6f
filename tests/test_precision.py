"""fp24 / fp16 rounding: numpy twins and Warp functions against an independent frexp reference."""

import numpy as np
import pytest

from fogvol import precision as P


def reference(x, fmt, mode):
    """float64 reference built on frexp/rint (no bit tricks), for finite x."""
    x = np.asarray(x, dtype=np.float64)
    bits = {"fp24": 17, "fp16": 11}[fmt]
    m, e = np.frexp(x)
    s = m * 2.0**bits
    s = np.rint(s) if mode == "nearest" else np.trunc(s)
    r = np.ldexp(s, e - bits)
    if fmt == "fp16":
        q = x * 2.0**24
        sub = (np.rint(q) if mode == "nearest" else np.trunc(q)) * 2.0**-24
        r = np.where(np.abs(x) < P.MIN16, sub, r)
        r = np.copysign(r, x)
        return np.where(np.abs(r) > P.MAX16, np.copysign(P.MAX16, x), r)
    r = np.where(np.abs(r) < P.MIN24, np.copysign(0.0, x), r)
    return np.where(np.abs(r) > P.MAX24, np.copysign(P.MAX24, x), r)


def random_float32(n, seed):
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2**32, size=n, dtype=np.uint64).astype(np.uint32)
    x = bits.view(np.float32)
    return x[np.isfinite(x)]


def grid(fmt):
    """Representable values of the format around its interesting points, and the midpoints between them."""
    bits = {"fp24": 17, "fp16": 11}[fmt]
    pts = []
    lo = P.MIN24 if fmt == "fp24" else P.MIN16
    hi = P.MAX24 if fmt == "fp24" else P.MAX16
    for base in (lo, 1.0, 1.5, 3.0, hi / 2, 0.75 * lo, 2.0 ** -20):
        m, e = np.frexp(base)
        ulp = 2.0 ** (e - bits)
        k = np.arange(-40, 41)
        v = base + k * ulp
        pts += [v, v + 0.5 * ulp, v + 0.25 * ulp, v - 0.25 * ulp]
    pts = np.concatenate(pts)
    pts = pts[(pts > 0) & (pts < 2 * hi)]
    return np.concatenate([pts, -pts, [0.0, -0.0, hi, -hi, lo, -lo]])


@pytest.mark.parametrize("fmt", ["fp24", "fp16"])
@pytest.mark.parametrize("mode", ["nearest", "truncate"])
def test_numpy_twin_matches_reference_on_random_float32(fmt, mode):
    x = random_float32(4_000_000, 1)
    got = P.round_to(x, fmt, mode).astype(np.float64)
    want = reference(x.astype(np.float64), fmt, mode)
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))


@pytest.mark.parametrize("fmt", ["fp24", "fp16"])
@pytest.mark.parametrize("mode", ["nearest", "truncate"])
def test_numpy_twin_matches_reference_on_float64(fmt, mode):
    rng = np.random.default_rng(2)
    x = rng.standard_normal(1_000_000) * np.exp2(rng.uniform(-80, 80, 1_000_000))
    x = np.concatenate([x, grid(fmt)])
    got = P.round_to(x, fmt, mode)
    assert got.dtype == np.float64
    assert np.array_equal(got.view(np.uint64), reference(x, fmt, mode).view(np.uint64))


@pytest.mark.parametrize("fmt", ["fp24", "fp16"])
@pytest.mark.parametrize("mode", ["nearest", "truncate"])
def test_warp_matches_numpy_twin(fmt, mode):
    x = np.concatenate([random_float32(2_000_000, 3), grid(fmt).astype(np.float32)])
    got = P.warp_round(x, fmt, mode)
    want = P.round_to(x, fmt, mode)
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))


def test_edge_cases_by_hand():
    r = P.round_fp24
    one_ulp = 2.0**-16
    # ties go to even: 1 + half an ulp -> 1, 1 + 3 half ulps -> 1 + 2 ulps
    assert r(np.float64(1 + 0.5 * one_ulp)) == 1.0
    assert r(np.float64(1 + 1.5 * one_ulp)) == 1 + 2 * one_ulp
    assert r(np.float64(1 + 1.5 * one_ulp), "truncate") == 1 + one_ulp
    # the flush boundary: the smallest normal survives, anything that rounds below it is a signed zero
    assert r(np.float64(P.MIN24)) == P.MIN24
    assert r(np.float64(P.MIN24 * (1 - 2.0**-18))) == P.MIN24  # rounds up onto the boundary
    z = r(np.float64(-P.MIN24 * 0.75))
    assert z == 0.0 and np.signbit(z)
    assert np.signbit(r(np.float64(-0.0)))
    # the largest finite value and saturation beyond it
    assert r(np.float64(P.MAX24)) == P.MAX24
    assert r(np.float64(2.0**64)) == P.MAX24
    assert r(np.float32(np.inf)) == P.MAX24 and r(np.float32(-np.inf)) == -P.MAX24
    assert np.isnan(r(np.float32(np.nan)))
    assert P.round_fp16(np.float64(65520.0)) == 65504.0
    assert P.round_fp16(np.float64(2.0**-25)) == 0.0  # tie between 0 and the smallest subnormal
    assert P.round_fp16(np.float64(3 * 2.0**-25)) == 2 * 2.0**-24  # tie -> even subnormal
    assert P.MAX24 == float(np.float32(P.MAX24))  # representable in fp32: kernels can use it exactly


def test_hardware_fp32_ops_leave_the_cpu_exact():
    # fp32's rcp / rsq / lg2 are the GPU's approximate instructions only where a GPU compiles
    # them: on the CPU a light evaluated with them is bit for bit the one with the IEEE operations
    import fogvol as fv
    from fogvol import RenderOptions
    from fogvol.uberlight import evaluate

    light = fv.Uberlight(roundness=0.6, falloff=2.0, falloffdist=0.5, beamdistribution=1.5, width=0.6, height=0.4,
                         wedge=0.1, hedge=0.1, shearx=0.05)
    rng = np.random.default_rng(3)
    P_ = np.stack([rng.uniform(-2, 2, 5000), rng.uniform(-2, 2, 5000), rng.uniform(-0.5, 6, 5000)], -1)
    hw = evaluate(light, P_, options=RenderOptions(hardware_fp32=True))
    ieee = evaluate(light, P_, options=RenderOptions(hardware_fp32=False))
    assert np.any(hw != 0.0)
    assert np.array_equal(hw, ieee)


def test_only_the_shader_rounds_its_operations():
    """In the fp24 kernels the rounded add, sub and mul (ShaderOps) are called only where the code
    names them: the operators + - * between floats stay fp32 (texture coordinates from the
    interpolators, texel addressing, the frame buffer's slab arithmetic). Warp resolves an operator
    to any function of the enclosing scope named add, sub or mul, which once rounded those too; the
    check reads the C++ Warp generated, each call against the source line it comes from."""
    import re

    import fogvol as fv
    from fogvol.uberlight import compiled_source, evaluate, evaluate_kernel
    from conftest import scene_path, small

    kernels = []
    for name in ("stage_spot", "lantern_omni", "dusty_room"):
        R = fv.Renderer(small(fv.load_scene(scene_path(name)), 16, 9), threads=1)
        for full in (False, True):
            R.render(planes=4, precision="fp24", full=full)
            kernels += [s.kernel for s in R.light_setups() if s is not None]
    light = fv.Uberlight(cookie=np.ones((4, 4, 3), np.float32), noiseamp=0.5, shearx=0.1)
    evaluate(light, [[0.0, 0.0, 1.0]], precision="fp24", full=True)
    kernels.append(evaluate_kernel(light, "fp24", full=True))
    call = re.compile(r"ShaderOps____init____locals__(add|sub|mul)__\d+\(")
    checked = 0
    for k in kernels:
        line = ""
        for text in compiled_source(k).splitlines():
            m = re.match(r"\s*// (.*?)\s+<L \d+>", text)
            if m:
                line = m.group(1)
                continue
            if text.startswith("static") or "adj_" in text:
                continue  # a definition, or the (unused) adjoint code
            for op in call.findall(text):
                checked += 1
                assert f"{op}_(" in line, (op, line)
    assert checked > 50
