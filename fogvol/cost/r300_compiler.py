"""The ``r300-compiler`` R3x0 model: how the modern open-source r300 compiler (Mesa) would fill
the instruction words. Kept as the alternative to the 2003 driver (fogvol.cost.r3x0);
docs/cost_model.md says which rule accounts for each difference between them.

Rules: add/sub/mul/mov/mad/lrp are all MAD (lrp through the free b - a presubtract); abs and mov
copies fold into their readers; a ``1 - x`` add folds into its single reader as the 1 - a
presubtract; exp2/log2/rcp/rsq run on the alpha unit (a transcendental writing more than one
lane takes the whole word); dp3 uses the RGB unit, dp4 both. An op writing one component may run
on either unit (channel renaming: the register allocator moves scalars to .w, as r300's
rgb-to-alpha conversion does); two or three components need the RGB unit, four need both. The
final copy into oC0 folds into the op that produced its value. Ops are list-scheduled over the
whole program in dependency order, critical path first, an RGB op paired with an alpha op
whenever both are ready.
"""

from __future__ import annotations

from .asm import TEX_OPS, Program
from .native import LANES, TRANSCENDENTAL, Aliases, NativeOp, copy_folds, lanes_of, link, writes_of


def _unit(mask: str) -> str:
    if len(mask) == 1:
        return "alpha" if mask == "w" else "either"
    return "full" if "w" in mask else "rgb"


def _expand(ins, i: int, reads: set, writes: set, aliases: Aliases) -> list:
    """The native ops of one ps_2_0 instruction."""
    op, mask = ins.op, (ins.dst.swizzle if ins.dst is not None else "")
    scalar = "alpha" if len(mask) == 1 else "full"
    if op in TEX_OPS:
        return [NativeOp("TEX", writes, reads, "tex", i)]
    if op in TRANSCENDENTAL:
        return [NativeOp(TRANSCENDENTAL[op], writes, reads, scalar, i)]
    if op == "pow":
        t1, t2 = {(f"_pow{i}", "w")}, {(f"_pow{i}", "z")}
        b = aliases.resolve(lanes_of(ins.srcs[1], "x"))
        return [NativeOp("LG2", t1, reads, "alpha", i), NativeOp("MAD", t2, t1 | b, "either", i),
                NativeOp("EX2", writes, t2, scalar, i)]
    if op in ("dp3", "dp2add"):
        return [NativeOp("DP3", writes, reads, "full" if "w" in mask else "rgb", i)]
    if op == "dp4":
        return [NativeOp("DP4", writes, reads, "full", i)]
    if op == "nrm":
        t1, t2 = {(f"_nrm{i}", "w")}, {(f"_nrm{i}", "z")}
        return [NativeOp("DP3", t1, reads, "rgb", i), NativeOp("RSQ", t2, t1, "alpha", i),
                NativeOp("MAD", writes, reads | t2, _unit(mask), i)]
    if op == "crs":
        t1 = {(f"_crs{i}", c) for c in "xyz"}
        return [NativeOp("MAD", t1, reads, "rgb", i), NativeOp("MAD", writes, reads | t1, _unit(mask), i)]
    if op in ("m3x2", "m3x3", "m3x4", "m4x3", "m4x4"):
        m = ins.srcs[1]
        return [NativeOp("DP4" if op[1] == "4" else "DP3", {(ins.dst.name, LANES[r])},
                         reads | {(f"{m.file}{m.index + r}", c) for c in "xyzw"}, "full" if op[1] == "4" else "rgb", i)
                for r in range(int(op[3]))]
    if op == "sincos":
        t1 = {(f"_sc{i}", "w")}
        return [NativeOp("MAD", t1, reads, "either", i),  # range reduction
                NativeOp("COS", {(ins.dst.name, "x")}, t1, "alpha", i),
                NativeOp("SIN", {(ins.dst.name, "y")}, t1, "alpha", i)]
    name = {"cmp": "CMP", "min": "MIN", "max": "MAX", "frc": "FRC"}.get(op, "MAD")
    return [NativeOp(name, writes, reads, _unit(mask), i)]


def native_ops(prog: Program) -> list:
    folded = copy_folds(prog)
    aliases = Aliases()
    ops: list = []
    for i, ins in enumerate(prog.instructions):
        reads = aliases.reads(ins)
        if i in folded:
            aliases.fold(ins)
            continue
        writes = writes_of(ins)
        aliases.overwrite(writes)
        ops += _expand(ins, i, reads, writes, aliases)
    # a final copy into the output folds into the op that produced its value
    last = prog.instructions[-1] if prog.instructions else None
    if (ops and last.op == "mov" and last.dst is not None and last.dst.file == "oC"
            and ops[-1].source == len(prog.instructions) - 1 and ops[-1].name == "MAD"
            and any(o.writes & ops[-1].reads for o in ops[:-1])):
        ops.pop()
    link(ops)
    return ops


def _heights(ops: list) -> list:
    """Critical-path height of each op: ALU words from it to the end."""
    succ = {k: [] for k in range(len(ops))}
    for k, o in enumerate(ops):
        for d in o.deps:
            succ[d].append(k)
    height = [0] * len(ops)
    for k in reversed(range(len(ops))):
        height[k] = max((height[s] for s in succ[k]), default=0) + (ops[k].unit != "tex")
    return height


def _pick(ops: list, cand: list):
    """(rgb op, alpha op) for the word from the ready ops, best first."""
    full = [k for k in cand if ops[k].unit == "full"]
    if full:
        return full[0], full[0]
    rgb = alpha = None
    for k in cand:
        u = ops[k].unit
        if rgb is None and u in ("rgb", "either"):
            rgb = k
        elif alpha is None and u in ("alpha", "either"):
            alpha = k
    return rgb, alpha


def schedule(prog: Program) -> dict:
    """List-schedule the native ops into instruction words; returns cycles and the words."""
    ops = native_ops(prog)
    height = _heights(ops)
    done: dict = {}  # op -> the word it was placed in (a fetch: the word after which it completes)
    words: list = []
    remaining = set(range(len(ops)))
    while remaining:
        if len(words) > 10 * len(ops) + 10:
            raise RuntimeError("scheduler made no progress")
        w = len(words)
        # texture fetches complete as soon as their inputs exist (the texture unit runs alongside)
        progressed = True
        while progressed:
            progressed = False
            for k in sorted(remaining):
                o = ops[k]
                if o.unit == "tex" and all(d in done and done[d] <= w for d in o.deps) and all(d in done for d in o.war):
                    done[k] = max([done[d] for d in o.deps], default=-1)
                    remaining.discard(k)
                    progressed = True
        cand = [k for k in remaining if ops[k].unit != "tex"
                and all(d in done and done[d] < w for d in ops[k].deps)
                and all(d in done and done[d] <= w for d in ops[k].war)]
        if not cand:
            if remaining:
                words.append(("-", "-"))  # waiting on a fetch
            continue
        cand.sort(key=lambda k: (-height[k], k))
        rgb, alpha = _pick(ops, cand)
        for k in {rgb, alpha} - {None}:
            done[k] = w
            remaining.discard(k)
        words.append((ops[rgb].name if rgb is not None else "-", ops[alpha].name if alpha is not None else "-"))
    alu = sum(1 for o in ops if o.unit != "tex")
    paired = sum(1 for r, a in words if r != "-" and a != "-" and r != a)
    return dict(r3x0_cycles=len(words), r3x0_alu_ops=alu, r3x0_paired_words=paired,
                r3x0_tex_instructions=len(ops) - alu, r3x0_words=words)
