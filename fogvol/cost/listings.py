"""ps_2_0 listings: the fog-plane shader of every feature set, assembled from per-feature blocks,
and the seed talk's three named listings.

A listing is plain ps_2_0 text. ``compose(features, hg)`` takes the blocks of
``listings/uberlight_blocks.ps`` a feature set needs (in the order of the Warp shading code),
binds their upper-case symbols to interpolators, constant registers and samplers, allocates the
lower-case ones to temporaries, and emits the listing. fogvol.cost.bindings computes, for given
fragments, the interpolated inputs, constant registers and textures a listing reads.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from importlib import resources

from ..uberlight import Features
from .asm import Program, parse

HERE = os.path.dirname(os.path.abspath(__file__))
LISTING_DIR = os.path.join(HERE, "listings")

# literal constants, emitted as def
LITERALS = {
    "K1": (-2.0, 3.0, 0.0, 0.0),
    "FACEA": (0.0, 2.0, 4.0, 0.0),
    "FACEB": (1.0, 3.0, 5.0, 0.0),
}
SAMPLERS = ("S_COOKIE", "S_NOISE", "S_SHADOW")
INPUT_PREFIXES = ("P", "VIEW", "PC", "PN", "PS", "PSN", "PB")


def _read(name: str) -> str:
    return resources.files("fogvol.cost").joinpath("listings", name).read_text()


def load_blocks(name: str = "uberlight_blocks.ps") -> dict:
    """The ;@block sections of a listings/ file: block name -> its code lines."""
    blocks, current = {}, None
    for line in _read(name).splitlines():
        m = re.match(r"^;@block\s+(\w+)", line)
        if m:
            current = m.group(1)
            blocks[current] = []
            continue
        code = line.split(";")[0].strip()
        if current and code:
            blocks[current].append(code)
    return blocks


_BLOCKS: dict = {}


def blocks() -> dict:
    if not _BLOCKS:
        _BLOCKS.update(load_blocks())
    return _BLOCKS


def _is_input(sym: str) -> bool:
    # D<X>: the change of interpolator X per unit distance along the view ray (exact slabs)
    return sym == "P" or sym == "VIEW" or re.fullmatch(r"D?(PC|PN|PS|PSN|PB\d+|PBSRC\d+P)", sym) is not None


@dataclass
class Listing:
    name: str
    text: str
    program: Program
    inputs: dict = field(default_factory=dict)  # "t0" -> symbol
    constants: dict = field(default_factory=dict)  # c index -> symbol
    samplers: dict = field(default_factory=dict)  # s index -> symbol
    features: Features | None = None
    hg: bool = False

    def bound(self, values: dict, consts: dict, textures: dict | None = None):
        """(inputs, constants[, samplers]) by register, from values by symbol: what the interpreter
        takes. ``textures`` by symbol, where given, gives the samplers too."""
        inputs = {reg: values[sym] for reg, sym in self.inputs.items()}
        constants = {idx: consts[sym] for idx, sym in self.constants.items()}
        if textures is None:
            return inputs, constants
        return inputs, constants, {idx: textures[sym] for idx, sym in self.samplers.items()}


def _emit(name: str, lines: list, features=None, hg=False, is_input=None, samplers_of=SAMPLERS,
          literals=None) -> Listing:
    """Symbolic lines -> a ps_2_0 listing with registers allocated. ``is_input``: which upper-case
    symbols are interpolators (the fog-plane shader's by default), ``samplers_of`` the sampler
    symbols; ``literals``: constants emitted as def (LITERALS by default)."""
    is_input = is_input or _is_input
    literals = LITERALS if literals is None else literals
    syms_in_order = []
    for ln in lines:
        for s in re.findall(r"\{(\w+)\}", ln):
            if s not in syms_in_order:
                syms_in_order.append(s)
    inputs = [s for s in syms_in_order if is_input(s)]
    samplers = [s for s in syms_in_order if s in samplers_of]
    consts = [s for s in syms_in_order if s.isupper() and s not in inputs and s not in samplers]
    temps = [s for s in syms_in_order if not s.isupper()]
    reg = {}
    for i, s in enumerate(inputs):
        reg[s] = f"t{i}"
    for i, s in enumerate(samplers):
        reg[s] = f"s{i}"
    for i, s in enumerate(consts):
        reg[s] = f"c{i}"
    # linear scan over live ranges: a temporary is live from its first to its last mention
    first, last = {}, {}
    for k, ln in enumerate(lines):
        for s in re.findall(r"\{(\w+)\}", ln):
            if s in temps:
                first.setdefault(s, k)
                last[s] = k
    free = list(range(64))  # parse admits 64: beyond 12 is a fit problem the counts report
    active = []
    for s in sorted(temps, key=lambda s: first[s]):
        for a in list(active):
            if last[a] < first[s]:
                active.remove(a)
                free.append(int(reg[a][1:]))
                free.sort()
        reg[s] = f"r{free.pop(0)}"
        active.append(s)
    body = [re.sub(r"\{(\w+)\}", lambda m: reg[m.group(1)], ln) for ln in lines]
    head = ["ps_2_0"]
    for s in inputs:
        head.append(f"dcl {reg[s]}")
    for s in samplers:
        head.append(f"dcl_2d {reg[s]}")
    for s in consts:
        if s in literals:
            head.append(f"def {reg[s]}, " + ", ".join(_fmt(v) for v in literals[s]))
    text = "\n".join([f"; {name}"] + head + body) + "\n"
    # registers beyond the hardware's are a fit problem, reported by the counts, not an error here
    prog = parse(text, name, temps=64)
    return Listing(name=name, text=text, program=prog,
                   inputs={reg[s]: s for s in inputs}, constants={int(reg[s][1:]): s for s in consts},
                   samplers={int(reg[s][1:]): s for s in samplers}, features=features, hg=hg)


def _fmt(v: float) -> str:
    return repr(float(v))


EXACT_SUFFIX = "/exact-slabs"


SAMPLES_SUFFIX = "/shadow-samples-"


def listing_name(F: Features, hg: bool, exact: bool = False, shadow_samples: int = 1) -> str:
    return ("uberlight:" + F.describe() + ("+hg" if hg else "+iso") + (EXACT_SUFFIX if exact else "")
            + (f"{SAMPLES_SUFFIX}{shadow_samples}" if shadow_samples > 1 else ""))


def compose(F: Features, hg: bool = False, exact: bool = False, shadow_samples: int = 1) -> Listing:
    """The fog-plane shader for one feature set, as the render kernel computes it. ``exact``: the
    exact slab of an inverse-square light (the radial_slab block first: the fragment moves to its
    slab's equiangular middle, every interpolator with it, and is weighted by the slab's integral).
    ``shadow_samples`` > 1 (a light with a shadow map or blockers): the unoccluded fraction also at
    the slab's ends and at that many points across it, whose mean replaces the fragment's own
    where the ends differ from it (branch-free: every fragment pays for all of them)."""
    lines = _lines(F, hg)
    if exact:
        lines = _exact_slab(lines)
    samples = shadow_samples if F.occlusion and shadow_samples > 1 else 1
    if samples > 1:
        lines = _shadow_samples(lines, F, samples)
    return _emit(listing_name(F, hg, exact, samples), lines, F, hg)


def _shadow_samples(body: list, F: Features, n: int) -> list:
    """The unoccluded fraction at the slab's start and end and at its n sub-slab middles (each
    point at VS<j> view depth from the fragment's plane, along the ray; the interpolators moved
    with it, D<X>), then the kernel's choice (march): the fragment's own where both ends agree
    with it, else the n points' mean (SSN.x = 1 / n), where the fragment's fraction is used."""
    unocc = _unoccluded_lines(F)
    used = _moved_inputs(unocc)
    out = ["dp3 {vl}.x, {VIEW}, {FWD}", "rcp {vl}.x, {vl}.x"]
    for j in range(n + 2):
        out += [f"mul {{vd}}.x, {{VS{j // 4}}}.{'xyzw'[j % 4]}, {{vl}}.x",
                f"mad {{sp{j}}}.xyz, {{VIEW}}, {{vd}}.x, {{P}}"]
        if F.omni:  # the point's distance from the light, for the shadow's depth compare
            out += [f"dp3 {{sr{j}}}.x, {{sp{j}}}, {{sp{j}}}", f"max {{sr{j}}}.x, {{sr{j}}}.x, {{K0}}.x",
                    f"rsq {{sd{j}}}.x, {{sr{j}}}.x", f"mul {{sd{j}}}.x, {{sr{j}}}.x, {{sd{j}}}.x"]
        out += [f"mad {{s{j}_{x.lower()}}}, {{D{x}}}, {{vd}}.x, {{{x}}}" for x in used]
        # each point's temporaries its own (short live ranges, so the allocator reuses registers
        # from one point to the next, as a compiler would)
        temps = {t: f"{t}_{j}" for ln in unocc for t in re.findall(r"\{(\w+)\}", ln) if not t.isupper()}
        moved = {**temps, "P": f"sp{j}", "d": f"sd{j}", "un": f"su{j}", **{x: f"s{j}_{x.lower()}" for x in used}}
        out += _renamed(unocc, moved)
        # the sub-slab points' sum taken in as it comes (sm.x), so that no point's fraction
        # outlives it
        if j == 3:
            out += ["add {sm}.x, {su2}.x, {su3}.x"]
        elif j > 3:
            out += [f"add {{sm}}.x, {{sm}}.x, {{su{j}}}.x"]
    # where the fragment's own fraction is known: st.x = |u_a - u| + |u_b - u|, then the choice
    choice = ["add {st}.x, {su0}.x, -{un}.x", "abs {st}.x, {st}.x", "add {st}.y, {su1}.x, -{un}.x",
              "abs {st}.y, {st}.y", "add {st}.x, {st}.x, {st}.y", "mul {sm}.x, {sm}.x, {SSN}.x",
              "cmp {un}.x, -{st}.x, {un}.x, {sm}.x"]
    at = next(i for i, ln in enumerate(body) if ln.startswith("lrp {lcol}.xyz, {un}.x"))
    # the points first, from the interpolators alone, while little else is live (a multipass
    # split can then cut between them)
    return out + body[:at] + choice + body[at:]


def _exact_slab(body: list) -> list:
    """The exact-slab form of a composed body: radial_slab first, the interpolators moved with the
    fragment (X + dum D<X>), the weight applied before the output."""
    B = blocks()
    used = _moved_inputs(body)
    moved = {"P": "pm", **{x: "m_" + x.lower() for x in used}}
    head = list(B["radial_slab"]) + [f"mad {{m_{x.lower()}}}, {{D{x}}}, {{dum}}.x, {{{x}}}" for x in used]
    body = _renamed(body, moved)
    out = body.index("mov oC0, {e}")
    return head + body[:out] + list(B["radial_weight"]) + body[out:]


def _renamed(lines: list, rename: dict) -> list:
    """Symbolic lines with some of their {symbols} renamed."""
    return [re.sub(r"\{(\w+)\}", lambda m: "{" + rename.get(m.group(1), m.group(1)) + "}", ln) for ln in lines]


def _moved_inputs(lines: list) -> list:
    """The interpolators the lines read besides P and VIEW, in order: those a fragment moved
    along its ray takes with it."""
    used = []
    for ln in lines:
        for sym in re.findall(r"\{(\w+)\}", ln):
            if _is_input(sym) and sym not in ("P", "VIEW") and sym not in used:
                used.append(sym)
    return used


def _block(name: str, **rename) -> list:
    """A block's lines with some of its symbols renamed."""
    return _renamed(blocks()[name], rename)


def _unoccluded_lines(F: Features) -> list:
    """The lines that leave the fragment's unoccluded fraction in {un}.x: the shadow map's lookup
    and the blockers, in the Warp shading code's order."""
    B = blocks()
    lines: list = []
    omni, parallel = F.omni, F.parallel

    def add(block, **rename):
        lines.extend(_block(block, **rename))

    first = True
    if F.shadow != "none":
        lines.extend(ln.replace("{dsrc}", "{d}.x" if omni else "{P}.z") for ln in B["shadow_dref"])
        if omni:
            add("cube_coords")
        if F.shadow == "bilinear":
            if not omni:
                add("shadow_xy_parallel" if parallel else "shadow_xy_radial")
            add("shadow_pcf")
            if omni:
                add("shadow_clamp_face")
                add("shadow_atlas")
            add("shadow_taps")
        elif omni:
            add("shadow_nearest_cube")
        else:
            add("shadow_nearest_proj")
        first = False
    for k, rounded in enumerate(F.blockers):
        src = f"PBSRC{k}P" if parallel else f"PBSRC{k}"
        add("blocker", PB=f"PB{k}", PBSRC=src)
        if rounded:
            add("clip_rounded", AX=f"BAX{k}", EX=f"BEX{k}")
        else:
            add("keep_square", SQA=f"BSQA{k}", SQB=f"BSQB{k}")
            add("clip_from_keep")
        add("blocker_first" if first else "blocker_apply", PB=f"PB{k}", PBSRC=src)
        first = False
    return lines


def _lines(F: Features, hg: bool = False) -> list:
    """The symbolic lines of the fog-plane shader for one feature set."""
    if F.full:
        raise ValueError("the full kernel switches features at run time: ps_2_0 has no dynamic branches")
    B = blocks()
    lines: list = []

    def add(block, **rename):
        lines.extend(_block(block, **rename))

    omni, parallel = F.omni, F.parallel
    need_r2 = omni or F.beam or not parallel
    need_z = (not omni) and (not parallel or F.falloff) or F.beam
    if need_r2:
        add("r2")
    if need_z:
        add("z")
    if omni:
        add("depth_omni")
    window = [ln.replace("{dsrc}", "{d}.x" if omni else "{P}.z") for ln in B["window"]]
    lines.extend(window)
    if F.behind:
        add("window_behind")
    if F.falloff:
        if parallel:
            add("falloff_zz")
        lines.extend(ln.replace("{lsrc}", "{zz}.x" if parallel else "{r2}.x") for ln in B["falloff"])
    if F.beam:
        add("beam")
    if not omni:
        q = ("q_parallel" if parallel else "q_radial") + ("_shear" if F.shear else "")
        add(q)
        if F.rounded:
            add("clip_rounded", AX="AX", EX="EX")
            add("keep_from_clip")
        else:
            add("keep_square", SQA="SQA", SQB="SQB")
        add("apply_keep")
    color = "COLOR"
    if F.cookie and not omni:
        add("cookie_parallel" if parallel else "cookie_radial")
        color = "lcol"
    if F.noise:
        add("noise")
    if F.occlusion:
        lines += _unoccluded_lines(F)
        lines.extend(ln.replace("{lcol_in}", "{" + color + "}") for ln in B["occlusion"])
        color = "lcol"
    lines.extend(ln.replace("{lcol_in}", "{" + color + "}") for ln in B["light_out"])
    if parallel:
        add("medium_parallel")
    else:
        if not need_r2:
            add("r2")
        add("medium_radial")
    add("attenuation")
    add("phase_hg" if hg else "phase_iso")
    add("output")
    return lines


# --------------------------------------------------------------------------------------------------
# the seed talk's named listings
# --------------------------------------------------------------------------------------------------

NAMED = ("clip_superellipse_straight", "clip_superellipse_vectorized", "spotlight_volume")


def named(name: str) -> Program:
    if name not in NAMED:
        raise KeyError(name)
    return parse(_read(name + ".ps"), name)


def named_constants(name: str, light) -> dict:
    """Constant registers of a named listing for a light's controls (host-side precompute)."""
    a, b, A, B, rnd = light.width, light.height, light.outer_width, light.outer_height, light.roundness
    n = 2.0 / rnd
    if name == "clip_superellipse_straight":
        return {0: (a, 0, 0, 0), 1: (b, 0, 0, 0), 2: (A, 0, 0, 0), 3: (B, 0, 0, 0), 4: (rnd, 0.0, 0.0, 0.0)}
    if name == "clip_superellipse_vectorized":
        return {0: (a, A, B, b), 1: (n, -1.0 / n, 0.0, 0.0)}
    if name == "spotlight_volume":
        e0n, e1n = light.cuton - light.nearedge, light.cuton
        inv_n = 1.0 / (e1n - e0n)
        inv_f = 1.0 / light.faredge
        return {0: (a, A, B, b), 1: (n, -1.0 / n, 0.0, 0.0), 2: (inv_n, inv_f, 0.0, 0.0),
                3: (-e0n * inv_n, -light.cutoff * inv_f, 0.0, 0.0)}
    raise KeyError(name)


def list_names(extra: list | None = None) -> list:
    return list(NAMED) + list(extra or [])


__all__ = ["compose", "named", "named_constants", "NAMED", "Listing", "list_names", "listing_name"]
