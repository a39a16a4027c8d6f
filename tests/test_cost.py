"""The cost model's parts: assembler, fp24 interpreter, slot counts, R3x0 pairing scheduler, and the
listings against the Warp shader they claim to count."""

import json

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol.cost.asm import AsmError, parse
from fogvol.cost.counts import count, count_ps20
from fogvol.cost.r3x0 import schedule
from fogvol.cost.split import live_temporaries, split
from fogvol.cost.interp import Interpreter, Texture
from fogvol.cost.bindings import ExactSlab, SlabSamples, bind
from fogvol.cost.listings import NAMED, compose, named, named_constants
from fogvol.precision import round_fp24
from fogvol.render import medium_constants, shade_fragments
from fogvol.render.device import radial_slab
from fogvol.render.scattering import unoccluded_fragments
from fogvol.shadow import ShadowMapData, map_geometry
from fogvol.uberlight import evaluate, features_of, light_constants


def prog(body):
    return parse("ps_2_0\n" + body)


# ---------------------------------------------------------------------------------------------- parser

@pytest.mark.parametrize("body,fragment", [
    ("mul r0, r1, c99", "c99 out of range"),
    ("frob r0, r1", "unknown instruction"),
    ("add r0, r1", "takes 3 operands"),
    ("mov r0.yx, r1", "bad write mask"),
    ("mov t0, r1", "read-only"),
    ("rcp r0.x, r1", "replicate swizzle"),
    ("texld r0, t0, c0", "sampler"),
    ("mov oC0.x, r0", "must not be masked"),
    ("mul_foo r0, r1, r2", "unknown modifier"),
    ("def c0, 1, 2, 3", "four values"),
])
def test_parse_errors_name_the_line(body, fragment):
    with pytest.raises(AsmError) as info:
        parse(f"ps_2_0\ndcl t0\n{body}\n", "test.ps")
    msg = str(info.value)
    assert msg.startswith("test.ps:3:") and fragment in msg


def test_parse_header_swizzles_and_modifiers():
    with pytest.raises(AsmError):
        parse("mov r0, r1\n")
    p = prog("dcl t0.xy\ndcl_2d s0\ndef c1, 1, 2, 3, 4\nmad_sat r0.xy, -t0.x, c1.wzyx, r1 ; comment\ntexld r2, t0, s0")
    ins = p.instructions[0]
    assert ins.op == "mad" and ins.saturate and ins.dst.swizzle == "xy"
    assert ins.srcs[0].negate and ins.srcs[0].swizzle == "xxxx" and ins.srcs[1].swizzle == "wzyx"
    assert p.defs[1] == (1.0, 2.0, 3.0, 4.0) and p.decls["s0"] == "2d"


# ---------------------------------------------------------------------------------------------- interpreter

def test_interpreter_rounds_every_instruction_to_fp24():
    p = prog("dcl t0\nmul r0, t0, t0\nadd r1.x, r0.x, c0.x\nmov oC0, r1")
    x = np.array([[1.0 + 2.0**-12, 0, 0, 0]])
    out = Interpreter(p).run({"t0": x}, {0: (2.0**-20, 0, 0, 0)})
    sq = round_fp24(np.float64((1 + 2.0**-12) ** 2))
    assert out["r0"][0, 0] == sq  # rounded after the multiply
    assert out["oC0"][0, 0] == round_fp24(sq + round_fp24(np.float64(2.0**-20)))


def test_interpreter_semantics_by_hand():
    p = prog("dcl t0\ndef c0, 0.5, -1, 2, 0\ncmp r0, t0, c0.x, c0.y\nfrc r1, t0\npow r2.x, c0.z, t0.x\n"
             "lrp r3, c0.x, t0, c0.w\nmax r4.xy, t0, c0.x\nmov oC0, r0")
    t = np.array([[3.25, -0.5, 0.0, 1.0]])
    out = Interpreter(p, "fp32").run({"t0": t})
    assert np.allclose(out["r0"][0], [0.5, -1, 0.5, 0.5])
    assert np.allclose(out["r1"][0], [0.25, 0.5, 0.0, 0.0])
    assert out["r2"][0, 0] == pytest.approx(2 ** 3.25, rel=1e-6)
    assert np.allclose(out["r3"][0], 0.5 * t[0])
    assert np.allclose(out["r4"][0, :2], [3.25, 0.5]) and np.all(out["r4"][0, 2:] == 0)


def test_interpreter_textures():
    tex = Texture(np.array([[0.0, 1.0], [2.0, 3.0]]), "bilinear", "clamp")
    p = prog("dcl t0\ndcl_2d s0\ntexld r0, t0, s0\ntexldp r1, t0, s0\nmov oC0, r0")
    t = np.array([[0.5, 0.5, 0.0, 2.0], [0.25, 0.75, 0.0, 1.0]])
    out = Interpreter(p, "fp32").run({"t0": t}, samplers={0: tex})
    assert np.allclose(out["r0"][:, 0], [1.5, 2.0])
    assert np.allclose(out["r1"][:, 0], [0.0, 2.0])  # (0.25, 0.25) -> the first texel
    point = Texture(np.array([[0.0, 1.0], [2.0, 3.0]]), "point", "clamp")
    out = Interpreter(p, "fp32").run({"t0": np.array([[0.74, 0.26, 0, 1]])}, samplers={0: point})
    assert out["r0"][0, 0] == 1.0


# ---------------------------------------------------------------------------------------------- counts

def test_ps20_slot_counts_by_hand():
    p = prog("dcl t0\npow r0.x, t0.x, c0.x\nnrm r1.xyz, t0\nlrp r2, t0, c1, c2\nmul r3, t0.xzyw, c0\nmov oC0, r0")
    c = count_ps20(p)
    assert c["ps20_alu_instructions"] == 3 + 3 + 2 + 1 + 1
    assert c["ps20_swizzle_movs"] == 1  # .xzyw is not a ps_2_0 swizzle
    assert c["ps20_alu_slots"] == 11 and c["ps20_tex_slots"] == 0
    assert c["temporaries"] == 4 and c["constants"] == 3 and c["texcoords"] == 1 and c["fits_ps20"]


def test_fits_ps20_reports_the_reason():
    body = "dcl t0\n" + "\n".join(f"add r{i % 12}, t0, c{i % 32}" for i in range(70)) + "\nmov oC0, r0"
    c = count_ps20(prog(body))
    assert not c["fits_ps20"] and "70" in c["reason"] or "71" in c["reason"]
    assert "arithmetic slots" in c["reason"]


def test_dependent_read_levels():
    body = ("dcl t0\ndcl_2d s0\ntexld r0, t0, s0\nadd r1, r0, c0\ntexld r2, r1, s0\n"
            "texld r3, r2, s0\nmov oC0, r3")
    c = count_ps20(prog(body))
    assert c["dependent_read_levels"] == 2 and c["ps20_tex_slots"] == 3


HAND_MADE = "ps_2_0\ndcl t0\ndcl_2d s0\ndef c9, 1, 1, 1, 1\n"


@pytest.mark.parametrize("body,words", [
    ("mul r0.xyz, t0, c0\nrcp r1.w, c1.x", 1),  # an RGB op and an alpha op pair
    ("mul r0.x, t0.x, c0.x\nadd r0.x, r0.x, c1.x", 2),  # dependent: two words
    ("mul r0.x, t0.x, c0.x\nmul r1.x, t0.y, c0.y", 2),  # no renaming: both .x, both the RGB unit
    ("mul r0.x, t0.x, c0.x\nmul r1.w, t0.y, c0.y", 1),  # .w is the alpha unit
    ("rcp r0.x, t0.x\nmul r1.xyz, t0, c0", 2),  # a transcendental into .x takes the whole word
    ("rcp r0.w, t0.x\nmul r1.xyz, t0, c0", 1),
    ("pow r0.w, t0.x, c0.x", 3),  # log2, mul, exp2 in a chain
    ("pow r0.x, t0.x, c0.x\nmul r1.w, t0.w, c1.w", 3),  # the pow's mul (RGB) pairs with the alpha op
    ("abs r1, t0\nadd r2, r1, c0", 1),  # abs folds into the reader as a free modifier
    ("add r1.x, c9.x, -t0.x\nmul r2.x, r1.x, c0.x", 2),  # no presubtract folding
    ("mul r0, t0, c0\nmov oC0, r0", 2),  # the final copy is an op of its own
    ("mul r0.xy, t0.xzzz, c0", 2),  # .xzzz is not ps_2_0: the compiler's mov comes first
    ("dp4 r0.x, t0, c0\nmul r1.w, t0, c1", 2),  # dp4 fills the word
    # in order, two ahead: the first RGB op sees only RGB ops; with unlimited reordering, 3 words
    ("mul r0.xyz, t0, c0\nmul r1.xyz, t0, c1\nmul r2.xyz, t0, c2\n"
     "mul r3.w, t0, c3\nmul r4.w, t0, c4\nmul r5.w, t0, c5", 4),
    ("mul r0.xy, t0, c0\ntexld r1, r0, s0\nmul r2, r1, c1\nmov oC0, r2", 3),  # fetches cost no word
])
def test_2003_model_on_hand_made_programs(body, words):
    s = schedule(parse(HAND_MADE + body), "2003")
    assert s["r3x0_cycles"] == words, s["r3x0_words"]


@pytest.mark.parametrize("body,words", [
    ("mul r0.xyz, t0, c0\nrcp r1.w, c1.x", 1),
    ("mul r0.x, t0.x, c0.x\nadd r0.x, r0.x, c1.x", 2),
    ("mul r0.x, t0.x, c0.x\nmul r1.x, t0.y, c0.y", 1),  # two scalars: one goes to the alpha unit
    ("mul r0.xyz, t0, c0\nmul r1.xyz, t0, c1\nmul r2.xyz, t0, c2", 3),  # RGB only: no pairing
    ("pow r0.x, t0.x, c0.x", 3),
    ("dp4 r0, t0, c0\nmul r1.xyz, t0, c1", 2),  # dp4 takes both units
    ("rcp r0.x, t0.x\nrsq r1.x, t0.y", 2),  # two transcendentals: both need the alpha unit
    ("abs r1, t0\nadd r2, r1, c0", 1),
    ("add r1.x, c9.x, -t0.x\nmul r2.x, r1.x, c0.x", 1),  # 1 - x folds as the presubtract
    ("dp3 r0.x, t0, c0\nrsq r0.y, r0.x\nmul r1.xyz, t0, r0.y", 3),
    ("mul r0.xy, t0, c0\ntexld r1, r0, s0\nmul r2, r1, c1\nmov oC0, r2", 2),
])
def test_r300_compiler_model_on_hand_made_programs(body, words):
    s = schedule(parse(HAND_MADE + body), "r300-compiler")
    assert s["r3x0_cycles"] == words, s["r3x0_words"]


def test_unknown_model_is_an_error():
    with pytest.raises(ValueError, match="r300-compiler"):
        schedule(parse(HAND_MADE + "mov oC0, t0"), "r420")


# ---------------------------------------------------------------------------------------------- named listings

@pytest.mark.parametrize("name,slots,cycles", [("clip_superellipse_straight", 42, 40),
                                                ("clip_superellipse_vectorized", 33, 28)])
def test_the_published_counts_through_the_cli(name, slots, cycles, capsys):
    # the seed talk's measured counts (docs/cost_model.md): the listings are what its compiler
    # emitted, and the 2003 model's rules give what its driver ran
    from fogvol.cli import main

    assert main(["cost", "--listing", name, "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["ps20_alu_slots"] + c["ps20_tex_slots"] == slots and c["r3x0_cycles"] == cycles
    assert c["r3x0_model"] == "2003"


def test_named_listings_fit_and_the_models_order():
    for n in NAMED:
        c = count(named(n))
        assert c["fits_ps20"], c["reason"]
        assert c["r3x0_cycles"] <= c["ps20_alu_slots"]
        assert count(named(n), "r300-compiler")["r3x0_cycles"] < c["r3x0_cycles"]
    c = {n: count(named(n)) for n in NAMED}
    assert c["clip_superellipse_vectorized"]["r3x0_cycles"] < c["clip_superellipse_straight"]["r3x0_cycles"]


@pytest.mark.parametrize("name", ["clip_superellipse_straight", "clip_superellipse_vectorized"])
@pytest.mark.parametrize("precision,tol", [("fp32", 1e-5), ("fp24", 5e-3)])
def test_named_clip_listings_agree_with_the_warp_shader(name, precision, tol):
    rng = np.random.default_rng(5)
    for _ in range(6):
        light = fv.Uberlight(width=float(rng.uniform(0.3, 1)), height=float(rng.uniform(0.3, 1)),
                             wedge=float(rng.uniform(0.1, 0.4)), hedge=float(rng.uniform(0.1, 0.4)),
                             roundness=float(rng.uniform(0.3, 1.5)), cuton=0.0)
        Q = rng.uniform(-1.6, 1.6, (2000, 2))
        Q = Q[np.abs(Q).max(1) > 0.05]  # the classic formula's pow(0, -1/n) at the centre is its own trap
        out = Interpreter(named(name), precision).run({"t0": np.c_[Q, np.zeros((len(Q), 2))]},
                                                      named_constants(name, light))["oC0"][:, 0]
        warp = evaluate(light, np.c_[Q, np.ones(len(Q))], precision)[:, 0]
        assert np.abs((1.0 - out) - warp).max() < tol


@pytest.mark.parametrize("precision,tol", [("fp32", 1e-5), ("fp24", 5e-3)])
def test_spotlight_volume_agrees_with_the_warp_shader(precision, tol):
    rng = np.random.default_rng(6)
    light = fv.Uberlight(width=0.5, height=0.4, wedge=0.2, hedge=0.15, roundness=0.8, cuton=1.0, nearedge=0.8,
                         cutoff=8.0, faredge=3.0)
    z = rng.uniform(0.1, 12, 4000)
    P = np.stack([rng.uniform(-0.9, 0.9, len(z)) * z, rng.uniform(-0.7, 0.7, len(z)) * z, z], 1)
    P = P[np.abs(P[:, :2] / P[:, 2:]).max(1) > 0.05]
    out = Interpreter(named("spotlight_volume"), precision).run(
        {"t0": np.c_[P, np.ones(len(P))]}, named_constants("spotlight_volume", light))["oC0"][:, 0]
    assert np.abs(out - evaluate(light, P, precision)[:, 0]).max() < tol


# ---------------------------------------------------------------------------------------------- composed listings

def synthetic_shadow(light, res=64, seed=0):
    rng = np.random.default_rng(seed)
    mapping, slope, offset, foot = map_geometry(light.replace(shadow=fv.ShadowMap(resolution=res)))
    faces = 6 if light.type == "omni" else 1
    d = rng.uniform(1.0, 8.0, (faces, res, res)).astype(np.float32)
    return ShadowMapData(depth=d, device_depth=wp.array(d, dtype=float), mapping=mapping, resolution=res,
                         slope=slope, offset=offset, footprint=foot)


VARIANTS = [
    dict(),
    dict(roundness=0.0),
    dict(type="omni", falloff=2.0, maxintensity=3.0),
    dict(type="omni", shadow=fv.ShadowMap(filter="nearest")),
    dict(shadow=fv.ShadowMap(filter="nearest"), beamdistribution=1.5),
    dict(parallelrays=True, roundness=0.0, shearx=0.2, noiseamp=0.5,
         cookie=np.random.default_rng(2).uniform(0, 1, (16, 16, 3)).astype(np.float32)),
    dict(falloff=1.0, beamdistribution=2.0, shearx=0.1, sheary=-0.05, cookiewrap="wrap",
         cookie=np.random.default_rng(3).uniform(0, 1, (8, 12, 3)).astype(np.float32),
         blockers=[fv.Blocker(position=(0.1, 0, 2), aim=(0.1, 0.2, 3)),
                   fv.Blocker(position=(-0.2, 0.1, 3), aim=(-0.2, 0.1, 4), roundness=0.0)]),
    dict(parallelrays=True, falloff=1.0, blockers=[fv.Blocker(position=(0.0, 0.1, 2), aim=(0.0, 0.1, 3))]),
    dict(nearedge=0.9),  # the near ramp starts below z = 0: cut behind the spot on its own
    dict(parallelrays=True, nearedge=0.9, roundness=0.0),
    dict(type="omni", nearedge=0.9),
]


def fragments(light, n, rng):
    z = rng.uniform(-0.5, 11, n)
    if light.type == "omni":
        d = rng.normal(size=(n, 3))
        P = d / np.linalg.norm(d, axis=1, keepdims=True) * z[:, None]
    else:
        s = 1.0 if light.parallelrays else np.abs(z)
        P = np.stack([rng.uniform(-1, 1, n) * s, rng.uniform(-1, 1, n) * s, z], 1)
    V = rng.normal(size=(n, 3))
    return P, V / np.linalg.norm(V, axis=1, keepdims=True)


@pytest.mark.parametrize("kw", VARIANTS, ids=[",".join(v) or "plain" for v in VARIANTS])
@pytest.mark.parametrize("shadow", [True, False])
def test_every_listing_parses_runs_and_agrees_with_the_warp_shader(kw, shadow):
    rng = np.random.default_rng(11)
    med = fv.Medium(sigma_s=0.1, sigma_a=0.02, g=0.4 if shadow else 0.0)
    light = fv.Uberlight(**{**dict(width=0.6, height=0.5, cuton=0.5, nearedge=0.3, cutoff=9, faredge=2), **kw})
    sm = synthetic_shadow(light) if shadow else None
    for precision in ("fp32", "fp24"):
        F = features_of(light, precision, shadow=shadow)
        lst = compose(F, hg=med.g != 0)
        c = count(lst.program)
        assert c["r3x0_cycles"] > 0 and c["ps20_alu_slots"] >= c["r3x0_cycles"]
        P, V = fragments(light, 3000, rng)
        lc = light_constants(light, F, sm)
        mc = medium_constants(med, light, precision, "nearest")
        inputs, consts, samplers = bind(lst, lc, mc, P, V, -(V @ np.asarray(mc["par_dir"])))
        out = Interpreter(lst.program, precision).run(inputs, consts, samplers)["oC0"][:, :3]
        want = shade_fragments(light, med, P, V, precision, shadow_map=sm)
        assert np.all(np.isfinite(out))
        rel = np.abs(out - want).max(axis=1) / max(np.abs(want).max(), 1e-30)
        if precision == "fp32":
            assert rel.max() < 1e-5
        else:
            # identical op sequences; the interpreter rounds exact results once, the kernel rounds
            # fp32 results, so a fragment within an fp24 ulp of a texel edge may fetch its neighbour
            assert np.mean(rel > 1e-3) <= 0.005 and np.median(rel) < 1e-5


def test_leaving_a_feature_out_lowers_the_counted_cycles():
    full = dict(falloff=2.0, beamdistribution=2.0, shearx=0.1, noiseamp=0.5, cookie=np.ones((2, 2, 3), np.float32))
    base = fv.Uberlight(**full)
    cycles = count(compose(features_of(base, "fp24", shadow=False), True).program)["r3x0_cycles"]
    for off in (dict(falloff=0.0), dict(beamdistribution=0.0), dict(noiseamp=0.0), dict(cookie=None),
                dict(roundness=0.0)):
        c = count(compose(features_of(base.replace(**off), "fp24", shadow=False), True).program)["r3x0_cycles"]
        assert c < cycles, off
    # shear turns the projection's mul into a mad: no cycle, one constant register
    no_shear = count(compose(features_of(base.replace(shearx=0.0), "fp24", shadow=False), True).program)
    with_shear = count(compose(features_of(base, "fp24", shadow=False), True).program)
    assert no_shear["r3x0_cycles"] == cycles and no_shear["constants"] == with_shear["constants"] - 1
    assert count(compose(features_of(base, "fp24", shadow=False), False).program)["r3x0_cycles"] < cycles  # isotropic phase
    with_shadow = count(compose(features_of(base, "fp24", shadow=True), True).program)
    assert with_shadow["r3x0_cycles"] > cycles and with_shadow["ps20_tex_slots"] == 6


# ---------------------------------------------------------------------------------------------- multipass split

def test_live_temporaries_by_hand():
    p = prog("dcl t0\nmul r0.x, t0.x, c0.x\nmul r1.xy, t0, c1\nadd r0.x, r0.x, r1.y\nmov r1.x, c2.x\n"
             "add r2, r0.x, r1.x\nmov oC0, r2")
    assert live_temporaries(p) == [[], ["r0"], ["r0", "r1"], ["r0"], ["r0", "r1"], ["r2"], []]


def _run_passes(lst, sp, inputs, consts, samplers, n):
    """The split's passes in the interpreter, each reading the previous one's targets at the
    fragment's own pixel: the last pass's registers."""
    screen = np.stack([(np.arange(n) + 0.5) / n, np.full(n, 0.5), np.zeros(n), np.ones(n)], 1)
    targets, out = [], {}
    # the screen coordinate and the targets' samplers come after the listing's own
    t_screen = max((int(k[1:]) for k in lst.program.decls if k.startswith("t")), default=-1) + 1
    s_first = max((int(k[1:]) for k in lst.program.decls if k.startswith("s")), default=-1) + 1
    for p in sp.passes:
        tex = {s_first + j: Texture(t[None], "point", "clamp") for j, t in enumerate(targets)}
        out = Interpreter(p.program).run({**inputs, f"t{t_screen}": screen}, consts, {**samplers, **tex})
        targets = [out[f"oC{j}"] for j in range(p.targets)]
    return out


@pytest.mark.parametrize("exact", [False, True], ids=["whole temporaries", "packed lanes"])
def test_a_split_shader_fits_in_every_pass_and_computes_the_same_light(exact):
    # the exact-slab listing has more than four temporaries live at every cut: its passes carry
    # their lanes packed four to a target
    rng = np.random.default_rng(12)
    light = fv.Uberlight(width=0.6, height=0.5, cuton=0.5, nearedge=0.3, cutoff=9, faredge=2, roundness=0.7,
                         shearx=0.1, falloff=2.0, beamdistribution=1.5, falloffdist=0.05)
    med = fv.Medium(sigma_s=0.1, sigma_a=0.02, g=0.4)
    sm = synthetic_shadow(light)
    F = features_of(light, "fp24", shadow=True)
    lst = compose(F, hg=True, exact=exact)
    assert not count(lst.program)["fits_ps20"]
    sp = split(lst.program)
    assert len(sp.passes) >= 2
    assert all(count_ps20(p.program)["fits_ps20"] for p in sp.passes)
    packed = any(len(p.writes_out) > 4 for p in sp.passes)
    assert packed == exact and all(p.targets <= 4 for p in sp.passes)
    P, V = fragments(light, 2000, rng)
    fwd = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    P, V = P[V @ fwd > 0.3], V[V @ fwd > 0.3]
    mc = medium_constants(med, light, "fp24", "nearest")
    ex = ExactSlab(tuple(fwd), (-0.2, 0.25), light.falloffdist) if exact else None
    inputs, consts, samplers = bind(lst, light_constants(light, F, sm), mc, P, V, -(V @ np.asarray(mc["par_dir"])),
                                    exact=ex)
    want = Interpreter(lst.program).run(inputs, consts, samplers)["oC0"]
    out = _run_passes(lst, sp, inputs, consts, samplers, len(P))
    assert np.array_equal(out["oC0"], want)


def test_fogvol_cost_reads_as_one_screen(capsys):
    from fogvol.cli import main

    assert main(["cost", "scenes/stage_spot.toml"]) == 0
    text = capsys.readouterr().out
    assert "fp32" in text.splitlines()[0]  # the precision the scene renders in
    assert "does not fit: 105 arithmetic slots (ps_2_0 allows 64)" in text and "2 passes" in text
    assert "ms per frame" in text and "plane " not in text and len(text.splitlines()) <= 16
    assert main(["cost", "scenes/stage_spot.toml", "--per-plane", "--planes", "16"]) == 0
    table = capsys.readouterr().out
    assert sum(1 for ln in table.splitlines() if len(ln.split()) == 10 and ln.split()[0].isdigit()) == 16
    assert main(["cost", "scenes/dusty_room.toml", "--json", "--precision", "fp24"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["precision"] == "fp24" and c["lights"][0]["counts"]["fits_ps20"] and c["lights"][0]["split"] is None


# ---------------------------------------------------------------------------------------------- exact slabs

def _radial_mirror(P, V, fwd, ends, falloffdist, sigma_t):
    """The exact slab in float64, from the fragment's point and ray: (the point moved to the slab's
    equiangular middle, the slab's weight), device.radial_slab's formula."""
    u = np.sum(P * V, 1)
    h2 = np.maximum(np.sum(P * P, 1) - u * u + falloffdist ** 2, 1e-12)
    lr = 1.0 / (V @ fwd)
    u_a, u_b = u + lr * ends[0], u + lr * ends[1]
    q_a, q_b = np.sqrt(h2 + u_a * u_a), np.sqrt(h2 + u_b * u_b)
    u_m = (u_a * q_b + u_b * q_a) / (q_a + q_b)
    h = np.sqrt(h2)
    W = np.arctan2(h * (u_b - u_a), h2 + u_a * u_b) / h * (h2 + u_m * u_m) * np.exp(-sigma_t * (u_m - u_a))
    return P + (u_m - u)[:, None] * V, W, (u_a, u_b, h)


@wp.kernel
def _radial_slab_kernel(u: wp.array(dtype=wp.vec3), sigma_t: float, out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    out[i] = radial_slab(u[i][0], u[i][1], u[i][2], sigma_t)


def test_the_float64_exact_slab_is_the_kernels():
    rng = np.random.default_rng(4)
    P = rng.uniform(-3, 3, (500, 3))
    V = rng.normal(size=(500, 3))
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    fwd = np.array([0.0, 0.0, 1.0])
    keep = V @ fwd > 0.3
    P, V = P[keep], V[keep]
    _, W, (u_a, u_b, h) = _radial_mirror(P, V, fwd, (-0.2, 0.3), 0.01, 0.12)
    u_m = (u_a * np.sqrt(h * h + u_b * u_b) + u_b * np.sqrt(h * h + u_a * u_a)) / (
        np.sqrt(h * h + u_a * u_a) + np.sqrt(h * h + u_b * u_b))
    out = wp.empty(len(P), dtype=wp.vec2, device="cpu")
    wp.launch(_radial_slab_kernel, dim=len(P), inputs=[wp.array(np.stack([u_a, u_b, h], 1), dtype=wp.vec3), 0.12, out],
              device="cpu")
    got = out.numpy()
    assert np.allclose(got[:, 0], u_m, rtol=1e-5, atol=1e-5) and np.allclose(got[:, 1], W, rtol=1e-4)


@pytest.mark.parametrize("kw", [dict(type="omni"), dict(noiseamp=0.5, cookie=np.random.default_rng(2).uniform(
    0, 1, (16, 16, 3)).astype(np.float32))], ids=["omni", "spot+cookie+noise"])
def test_the_exact_slab_listing_moves_the_fragment_and_weights_it(kw):
    # the listing against the float64 exact slab and the Warp shader at the moved point: the
    # interpolators (cookie, noise, shadow coordinates) move with the fragment
    rng = np.random.default_rng(3)
    med = fv.Medium(sigma_s=0.1, sigma_a=0.02, g=0.4)
    light = fv.Uberlight(**{**dict(width=0.6, height=0.5, cuton=0.5, nearedge=0.3, cutoff=9, faredge=2,
                                   falloff=2.0, falloffdist=0.05), **kw})
    sm = synthetic_shadow(light)
    fwd = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    for precision, tol, most in (("fp32", 2e-6, 5e-7), ("fp24", 2e-4, 5e-5)):
        F = features_of(light, precision, shadow=True)
        lst = compose(F, hg=True, exact=True)
        assert count(lst.program)["ps20_alu_slots"] > count(compose(F, hg=True).program)["ps20_alu_slots"]
        P, V = fragments(light, 3000, rng)
        P, V = P[V @ fwd > 0.3], V[V @ fwd > 0.3]
        mc = medium_constants(med, light, precision, "nearest")
        ex = ExactSlab(tuple(fwd), (-0.2, 0.25), light.falloffdist)
        inputs, consts, samplers = bind(lst, light_constants(light, F, sm), mc, P, V, -(V @ np.asarray(mc["par_dir"])),
                                        exact=ex)
        out = Interpreter(lst.program, precision).run(inputs, consts, samplers)["oC0"][:, :3]
        Pm, W, _ = _radial_mirror(P, V, fwd, ex.ends, light.falloffdist, med.sigma_t)
        want = shade_fragments(light, med, Pm, V, precision, shadow_map=sm) * W[:, None]
        rel = np.abs(out - want).max(axis=1) / np.abs(want).max()
        assert np.all(np.isfinite(out)) and np.quantile(rel, 0.995) < most and rel.max() < tol


# ---------------------------------------------------------------------------------------------- shadow samples

@pytest.mark.parametrize("kw", [dict(type="omni"), dict(), dict(parallelrays=True, roundness=0.0),
                                dict(blockers=[fv.Blocker(position=(0.1, 0, 2), aim=(0.1, 0.2, 3))])],
                         ids=["omni", "spot", "parallel", "spot+blocker"])
def test_the_shadow_samples_listing_takes_the_kernels_fraction(kw):
    # the unoccluded fraction at the slab's ends and 4 points across it (the Warp lookup at each),
    # the kernel's choice between the fragment's own and their mean, the Warp shader with that
    # fraction given: the listing computes the same light; a random shadow map puts edges in
    # about half of the slabs, so both choices are taken
    rng = np.random.default_rng(3)
    med = fv.Medium(sigma_s=0.1, sigma_a=0.02, g=0.4)
    light = fv.Uberlight(**{**dict(width=0.6, height=0.5, cuton=0.5, nearedge=0.3, cutoff=9, faredge=2), **kw})
    sm = synthetic_shadow(light)
    fwd = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    for precision, tol, most in (("fp32", 3e-6, 1.5e-6), ("fp24", 2e-4, 1e-4)):
        F = features_of(light, precision, shadow=True)
        lst = compose(F, hg=True, shadow_samples=4)
        P, V = fragments(light, 2000, rng)
        P, V = P[V @ fwd > 0.3], V[V @ fwd > 0.3]
        ss = SlabSamples(tuple(fwd), (-0.3, 0.35), 4)
        mc = medium_constants(med, light, precision, "nearest")
        inputs, consts, samplers = bind(lst, light_constants(light, F, sm), mc, P, V, -(V @ np.asarray(mc["par_dir"])),
                                        samples=ss)
        out = Interpreter(lst.program, precision).run(inputs, consts, samplers)["oC0"][:, :3]
        lr = 1.0 / (V @ fwd)
        u = [unoccluded_fragments(light, (P + (o * lr)[:, None] * V).astype(np.float32), precision, shadow_map=sm)
             for o in [0.0] + ss.offsets()]
        edge = (u[1] != u[0]) | (u[2] != u[0])
        assert 0.2 < edge.mean() < 0.8
        want = shade_fragments(light, med, P, V, precision, shadow_map=sm,
                               unoccluded=np.where(edge, np.mean(u[3:], axis=0), u[0]))
        rel = np.abs(out - want).max(axis=1) / np.abs(want).max()
        assert np.all(np.isfinite(out)) and np.quantile(rel, 0.995) < most and rel.max() < tol


def test_a_fetch_in_other_lanes_is_no_dependency():
    # r0 is a dependent fetch (its coordinate computed: level 1) and sits in r1.zw; the second
    # fetch reads only r1.xy, computed from an interpolator: level 1 too, not 2
    head = "ps_2_0\ndcl t0\ndcl_2d s0\nadd r3, t0, t0\ntexld r0, r3, s0\n"
    prog = parse(head + "mov r1.zw, r0\nmov r1.xy, t0\ntexld r2, r1, s0\nmov oC0, r2\n", "lanes")
    assert count_ps20(prog)["dependent_read_levels"] == 1
    chained = parse(head + "mov r1.xy, r0\ntexld r2, r1, s0\nmov oC0, r2\n", "chained")
    assert count_ps20(chained)["dependent_read_levels"] == 2
