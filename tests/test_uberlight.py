"""evaluate() (the render kernels' light function) against the independent float64 model.

Random parameter sets exercise every control. The tolerance is the error that rounding explains:
with u the unit roundoff of the precision (2**-24 fp32, 2**-17 fp24) the kernel result must lie
within K u (|f| + S) of the float64 value, where S = sum_i |x_i df/dx_i| + I is the first-order
sensitivity of f to relative perturbations of its inputs and constants (measured by central
differences on the float64 model) plus I, the light's unshaped magnitude at the point (the scale of
the intermediate values), and K = 32 bounds the operations along a path through the model.
Where the model is well conditioned (S <= 10 |f|) fp32 must also be within 1e-5 relative.
"""

from __future__ import annotations


import numpy as np
import pytest

import fogvol as fv
from fogvol import reference as RF
from fogvol.uberlight import evaluate, features_of

K = 32
SCALARS = ["intensity", "cuton", "nearedge", "cutoff", "faredge", "falloff", "falloffdist", "maxintensity",
           "shearx", "sheary", "width", "height", "wedge", "hedge", "roundness", "beamdistribution",
           "noiseamp", "noisefreq"]


def random_light(rng: np.random.Generator) -> fv.Uberlight:
    omni = rng.random() < 0.2
    parallel = (not omni) and rng.random() < 0.2
    cuton = float(rng.uniform(0, 2)) if rng.random() < 0.7 else 0.0
    kw = dict(
        type="omni" if omni else "spot",
        parallelrays=parallel,
        intensity=float(rng.uniform(0.1, 10)),
        color=tuple(rng.uniform(0.1, 1, 3)),
        cuton=cuton,
        nearedge=float(rng.uniform(0, cuton)) if cuton > 0 else 0.0,
        cutoff=float(cuton + rng.uniform(1, 30)),
        faredge=float(rng.uniform(0, 5)) if rng.random() < 0.7 else 0.0,
        falloff=float(rng.choice([0.0, 1.0, 2.0, rng.uniform(0.5, 3)])),
        falloffdist=float(rng.uniform(0.5, 3)),
        width=float(rng.uniform(0.2, 2)), height=float(rng.uniform(0.2, 2)),
        wedge=float(rng.uniform(0.05, 0.5)), hedge=float(rng.uniform(0.05, 0.5)),
        roundness=float(rng.choice([0.0, rng.uniform(0.1, 2.0)])),
        shearx=float(rng.uniform(-0.3, 0.3)) if rng.random() < 0.5 else 0.0,
        sheary=float(rng.uniform(-0.3, 0.3)) if rng.random() < 0.5 else 0.0,
        beamdistribution=float(rng.uniform(0.5, 4)) if (rng.random() < 0.4 and not parallel) else 0.0,
        noiseamp=float(rng.uniform(0.2, 1.5)) if rng.random() < 0.4 else 0.0,
        noisefreq=float(rng.uniform(1, 8)),
        noiseoffset=tuple(rng.uniform(-3, 3, 3)),
        shadowcolor=tuple(rng.uniform(0, 0.3, 3)),
    )
    kw["maxintensity"] = float(kw["intensity"] * rng.uniform(1.0, 4.0)) if rng.random() < 0.7 else kw["intensity"]
    if not omni and rng.random() < 0.4:
        kw["cookie"] = rng.uniform(0, 1, (8, 8, 3)).astype(np.float32)
        kw["cookiewrap"] = "wrap" if rng.random() < 0.5 else "clamp"
    blockers = []
    for _ in range(int(rng.integers(0, 3)) if not omni else 0):
        z = float(rng.uniform(1, 6))
        pos = (float(rng.uniform(-0.5, 0.5)) * z, float(rng.uniform(-0.5, 0.5)) * z, z)
        aim = (pos[0] + float(rng.uniform(-0.3, 0.3)), pos[1] + float(rng.uniform(-0.3, 0.3)), z + 1.0)
        blockers.append(fv.Blocker(position=pos, aim=aim, width=float(rng.uniform(0.1, 0.6)),
                                   height=float(rng.uniform(0.1, 0.6)), wedge=float(rng.uniform(0.05, 0.3)),
                                   hedge=float(rng.uniform(0.05, 0.3)),
                                   roundness=float(rng.choice([0.0, rng.uniform(0.2, 2)]))))
    kw["blockers"] = blockers
    return fv.Uberlight(**kw)


def random_points(light: fv.Uberlight, rng, n: int) -> np.ndarray:
    z = rng.uniform(-0.5, light.cutoff + light.faredge + 1.0, n)
    if light.type == "omni":
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d * z[:, None]
    spread = np.abs(z) if not light.parallelrays else 1.0
    x = (light.shearx + rng.uniform(-1.3, 1.3, n) * light.outer_width) * spread
    y = (light.sheary + rng.uniform(-1.3, 1.3, n) * light.outer_height) * spread
    return np.stack([x, y, z], axis=1)


def f64(light, P):
    return RF.light_f64(light, P, RF.Textures(light))


def unshaped(light, P):
    """The light's magnitude at P before any shaping (window, cross-section, beam, textures,
    occlusion): the scale of the intermediate values, whose rounding can show even where the
    shaped result is flat (a smoothstep's zero slope at its ends)."""
    r = np.maximum(P[:, 2], 0.0) if light.parallelrays else np.linalg.norm(P, axis=1)
    open_light = fv.Uberlight(type="omni", intensity=light.intensity, color=light.color, cuton=0.0,
                              falloff=light.falloff, falloffdist=light.falloffdist,
                              maxintensity=light.maxintensity)
    return RF.light_f64(open_light, np.stack([r, 0 * r, 0 * r], axis=1)).max(axis=1)[:, None]


def sensitivity(light, P, f):
    """sum over inputs x_i of |x_i df/dx_i| by central differences (float64)."""
    h = 1e-6
    S = np.zeros_like(f)
    for name in SCALARS:
        v = getattr(light, name)
        if v == 0.0:
            continue
        try:
            lp, lm = light.replace(**{name: v * (1 + h)}), light.replace(**{name: v * (1 - h)})
        except fv.FogvolError:
            continue
        S += np.abs(f64(lp, P) - f64(lm, P)) / (2 * h)
    for k in range(3):
        dp = np.zeros_like(P)
        dp[:, k] = np.maximum(np.abs(P[:, k]), 1e-3) * h
        S += np.abs(f64(light, P + dp) - f64(light, P - dp)) / (2 * h)
    return S


def _cases(n_sets, n_points, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n_sets):
        light = random_light(rng)
        P = random_points(light, rng, n_points)
        f = f64(light, P)
        yield light, P, f, sensitivity(light, P, f) + unshaped(light, P)


@pytest.fixture(scope="module")
def cases():
    return list(_cases(1200, 48, 7))


def test_random_parameter_sets_cover_the_features(cases):
    feats = [features_of(c[0], shadow=False) for c in cases]
    for name in ("omni", "parallel", "shear", "falloff", "beam", "cookie", "noise"):
        assert sum(getattr(f, name) for f in feats) >= 40, name
    assert sum(not f.rounded and not f.omni for f in feats) >= 40
    assert sum(len(f.blockers) > 0 for f in feats) >= 40
    assert sum(np.count_nonzero(c[2]) for c in cases) > 0.3 * sum(c[2].size for c in cases)


@pytest.mark.parametrize("precision,u", [("fp32", 2.0**-24), ("fp24", 2.0**-17)])
def test_evaluate_matches_float64_within_rounding(cases, precision, u):
    worst = 0.0
    for light, P, f, S in cases:
        got = evaluate(light, P, precision=precision, full=True).astype(np.float64)
        assert np.all(np.isfinite(got))
        tol = K * u * (np.abs(f) + S) + 1e-30
        ratio = np.abs(got - f) / tol
        worst = max(worst, float(ratio.max()))
        bad = ratio > 1
        assert not bad.any(), (light, P[bad.any(axis=1)][:3], got[bad][:3], f[bad][:3], S[bad][:3])
        if precision == "fp32":
            well = S <= 10 * np.abs(f)
            assert np.all(np.abs(got - f)[well] <= 1e-5 * np.abs(f)[well] + 1e-12)
    assert worst > 1e-3  # the test would notice an error: the kernel is not trivially exact


def _relative_errors(cases, **kw):
    """Relative errors at well-conditioned, non-negligible points."""
    out = []
    for light, P, f, S in cases:
        ok = (np.abs(f) > 1e-3 * max(np.abs(f).max(), 1e-30)) & (S <= 10 * np.abs(f))
        got = evaluate(light, P, full=True, **kw)
        out.append((got - f)[ok] / f[ok])
    return np.concatenate(out)


def test_fp24_error_is_rounding_sized_not_fp32_sized(cases):
    """fp24 really rounds: its typical error is orders above fp32's, and of the size 2**-17 predicts."""
    m32 = np.median(np.abs(_relative_errors(cases[:300], precision="fp32")))
    m24 = np.median(np.abs(_relative_errors(cases[:300], precision="fp24")))
    assert m24 > 30 * m32
    assert 2.0**-20 < m24 < 2.0**-12


def test_truncation_is_biased_and_nearest_is_not(cases):
    near = _relative_errors(cases[:300], precision="fp24", rounding="nearest")
    trunc = _relative_errors(cases[:300], precision="fp24", rounding="truncate")
    assert trunc.mean() < -0.25 * 2.0**-17  # rounding toward zero, op after op, loses magnitude
    assert abs(near.mean()) < abs(trunc.mean()) / 4
    assert np.abs(trunc).mean() > 1.5 * np.abs(near).mean()


SPECIALIZED = [
    dict(),
    dict(roundness=0.0),
    dict(type="omni", falloff=2.0, maxintensity=3.0),
    dict(shearx=0.2, sheary=-0.1, beamdistribution=2.0),
    dict(parallelrays=True, roundness=0.3, shearx=0.1),
    dict(falloff=1.5, falloffdist=2.0, noiseamp=0.8, noisefreq=3.0),
    dict(falloff=1.0, falloffdist=0.7, maxintensity=2.0),
    dict(parallelrays=True, falloff=3.0, falloffdist=1.5, maxintensity=4.0, shearx=0.05),
    dict(type="omni", falloff=4.0, falloffdist=0.0),
    dict(cookie=np.random.default_rng(1).uniform(0, 1, (6, 9, 3)).astype(np.float32), cookiewrap="wrap"),
    dict(blockers=[fv.Blocker(position=(0.1, 0.0, 2.0), aim=(0.1, 0.2, 3.0), roundness=0.0)]),
    dict(blockers=[fv.Blocker(position=(0.1, 0.0, 2.0), aim=(0.1, 0.2, 3.0)),
                   fv.Blocker(position=(-0.3, 0.2, 3.0), aim=(-0.3, 0.2, 4.0), roundness=0.0)]),
]


@pytest.mark.parametrize("changes", SPECIALIZED, ids=[",".join(c) or "plain" for c in SPECIALIZED])
def test_specialized_kernel_equals_full_kernel(changes):
    light = fv.Uberlight(width=0.6, height=0.4, wedge=0.2, hedge=0.1, cuton=0.5, nearedge=0.3, **changes)
    P = random_points(light, np.random.default_rng(3), 4000)
    for precision in ("fp32", "fp24"):
        a = evaluate(light, P, precision)
        b = evaluate(light, P, precision, full=True)
        if precision == "fp32":
            assert np.array_equal(a, b)
        else:  # the full kernel may round an input the specialized one reads directly
            assert np.allclose(a, b, rtol=2.0**-14, atol=1e-30)


def test_omni_has_no_cross_section_and_cookie_is_not_mirrored():
    omni = fv.Uberlight(type="omni", cuton=0.0)
    P = np.array([[0, 0, -3.0], [5.0, 0, 0], [0, 2.0, 0.1]])
    assert np.allclose(evaluate(omni, P), 1.0)
    # a slide that is bright only on its left half: seen from the light (x to the right), left is -x
    slide = np.zeros((4, 8, 3), np.float32)
    slide[:, :4] = 1.0
    spot = fv.Uberlight(cookie=slide, width=1.0, height=1.0, wedge=0.0, hedge=0.0, roundness=0.0, cuton=0.0)
    out = evaluate(spot, [[-0.5, 0.0, 1.0], [0.5, 0.0, 1.0]])[:, 0]
    assert out[0] > 0.99 and out[1] < 0.01


FEATURE_FUNCS = {"cookie": "sample_bilinear", "noise": "sample_bilinear", "shadow": "shadow_lookup",
                 "blockers": "blocker_factor", "square": "keep_square", "rounded": "clip_rounded"}


def test_unused_features_are_not_compiled():
    from fogvol.uberlight import compiled_source, evaluate_kernel

    plain = fv.Uberlight()  # spot, rounded, nothing else
    for noop in (dict(noiseamp=0.0, shearx=0.0, falloff=0.0, beamdistribution=0.0, blockers=[]), {}):
        evaluate(plain.replace(**noop), [[0, 0, 1.0]])
    src = compiled_source(evaluate_kernel(plain))
    for name in ("cookie", "noise", "blockers", "square"):
        assert FEATURE_FUNCS[name] not in src, name
    assert FEATURE_FUNCS["rounded"] in src
    reads = lambda s, field: f"(var_lp).{field})" in s  # noqa: E731 - how generated code reads a field
    for field in ("fall_far", "fall_near", "noise_mad", "cookie_scale", "beam", "shear"):
        assert not reads(src, field), field
    assert reads(src, "inv_axes")
    full = fv.Uberlight(noiseamp=0.5)
    evaluate(full, [[0, 0, 1.0]], full=True)
    src_full = compiled_source(evaluate_kernel(full, full=True))
    for name in FEATURE_FUNCS.values():
        assert name in src_full, name
    for field in ("fall_far", "fall_near", "noise_mad", "cookie_scale", "beam", "shear"):
        assert reads(src_full, field), field
    assert len(src_full) > 1.5 * len(src)


def test_integer_falloff_takes_the_product_form_in_fp32_only():
    for n, want in ((1.0, 1), (2.0, 2), (3.0, 3), (4.0, 4), (2.5, 0), (5.0, 0), (0.0, 0)):
        light = fv.Uberlight(falloff=n)
        assert features_of(light, "fp32").falloff_power == want, n
        assert features_of(light, "fp24").falloff_power == 0


@pytest.mark.parametrize("n", [1.0, 2.0, 3.0, 4.0])
def test_integer_falloff_far_side_is_within_a_few_ulps(n):
    """Out to a thousand falloff distances the product form stays within a few fp32 ulps of the
    float64 falloff, where ex2(log2(r^2) x + y) loses ~|y| ulps (|y| = n log2(r / fd), up to 40)."""
    light = fv.Uberlight(type="omni", falloff=n, falloffdist=0.8, intensity=3.0, maxintensity=6.0,
                         cuton=0.0, cutoff=5000.0, faredge=0.0)
    rng = np.random.default_rng(5)
    d = rng.normal(size=(4000, 3))
    P = d / np.linalg.norm(d, axis=1, keepdims=True) * np.geomspace(0.9, 800.0, 4000)[:, None]
    want = f64(light, P.astype(np.float32).astype(np.float64))
    got = evaluate(light, P, "fp32").astype(np.float64)
    assert np.all(want > 0)
    assert np.max(np.abs(got / want - 1.0)) < 8 * 2.0**-24


def test_light_params_kept_by_their_constants_equal_params_made_anew():
    """to_params keeps the struct fields made from a light's constants by their exact values (a
    light that only moves has the same ones every frame). For every default light, moved, in each
    precision, the struct equals one made with nothing kept; a constant that differs only in the
    sign of a zero is not taken from the other's."""
    import fogvol.uberlight.params as P
    from fogvol.uberlight import light_constants, to_params
    from conftest import DEFAULT_SCENES, scene_path

    def fields(p):
        return {k: str(getattr(p, k)) for k in P.LightParams.vars if not k.startswith(("cookie", "noise", "shadow",
                                                                                         "blockers"))}

    lights = [L for n in DEFAULT_SCENES for L in fv.load_scene(scene_path(n)).lights]
    for light in lights:
        for precision in ("fp32", "fp24", "fp16"):
            F = features_of(light, precision, "nearest")
            for step in range(3):
                moved = light.replace(position=tuple(np.add(light.position, (0.1 * step, 0.0, 0.0))))
                lc = light_constants(moved, F)
                kept = to_params(moved, lc, "cpu")
                P._FIELDS.clear()
                assert fields(kept) == fields(to_params(moved, lc, "cpu")), (light.type, precision)
    spot = next(L for L in lights if L.type == "spot")
    F = features_of(spot, "fp32", "nearest")
    pos, neg = (to_params(spot.replace(shearx=z), light_constants(spot.replace(shearx=z), F), "cpu")
                for z in (0.0, -0.0))
    assert not np.signbit(pos.shear[0]) and np.signbit(neg.shear[0])
