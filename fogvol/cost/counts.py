"""What a listing costs: ps_2_0 slot counts and limits, and R3x0 cycles from a pairing list scheduler.

ps_2_0 (docs/cost_model.md): 64 arithmetic and 32 texture instruction slots, 12 temporaries, 32 constants,
8 texture coordinates, 16 samplers, 4 levels of texture dependency. Source swizzles other than the
identity, the three rotations and the replicates are not ps_2_0 (they are ps_2_x's arbitrary
swizzle), so each such operand is counted as the ``mov`` a ps_2_0 compiler has to insert.

R3x0 (as the open-source r300 compiler models it): each instruction word holds one RGB (vec3) op
and one alpha (scalar) op. add/sub/mul/mov/mad/lrp are all MAD (lrp through the free b - a
presubtract); abs, negate and saturate are free operand/result modifiers, so ``abs``/``mov``
copies fold into their readers; a ``1 - x`` add folds into its single reader as the 1 - a
presubtract; exp2/log2/rcp/rsq run only on the alpha unit (pow = log2, mul, exp2); dp3 uses the
RGB unit and dp4 both. An op writing one component can use either unit (the register allocator
moves scalars to .w, as r300's rgb-to-alpha conversion does); two or three components need the
RGB unit, all four need both. Ops are list-scheduled in dependency order (read after write in an
earlier word; write after read in the same word or later), critical path first, pairing an RGB op
with an alpha op whenever both are ready. Texture instructions run on the texture unit; an ALU op
that reads a fetched value waits for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .asm import ALU_SLOTS, TEX_OPS, Instruction, Operand, Program

LEGAL_SWIZZLES = {"xyzw", "yzxw", "zxyw", "wzyx", "xxxx", "yyyy", "zzzz", "wwww"}
LIMITS = dict(alu=64, tex=32, temps=12, constants=32, texcoords=8, samplers=16, dependency=4)
LANES = "xyzw"


def _dependent_levels(prog: Program) -> dict:
    """Level of texture dependency of each fetch (its R3x0 texture phase).

    0: the coordinate is an interpolator, unmodified. Otherwise 1 + the deepest fetch whose
    result feeds the coordinate through arithmetic (0 when none does).
    """
    fed: dict = {}  # (register, lane) -> deepest fetch level feeding it (-1: none)
    levels = {}
    for i, ins in enumerate(prog.instructions):
        feed = max((fed.get((s.name, c), -1) for s in ins.srcs if s.file == "r" for c in set(s.swizzle)),
                   default=-1)
        if ins.op in ("texld", "texldp", "texldb"):
            lvl = 0 if ins.srcs[0].file in ("t", "v") else 1 + max(feed, 0)
            levels[i] = lvl
            for c in ins.dst.swizzle:
                fed[(ins.dst.name, c)] = lvl
        elif ins.dst is not None:
            for c in ins.dst.swizzle:
                fed[(ins.dst.name, c)] = feed
    return levels


def count_ps20(prog: Program) -> dict:
    alu = sum(ALU_SLOTS[i.op] for i in prog.instructions if i.op in ALU_SLOTS)
    swizzle_movs = sum(1 for i in prog.instructions if i.op in ALU_SLOTS
                       for s in i.srcs if s.file != "s" and s.swizzle not in LEGAL_SWIZZLES)
    tex = sum(TEX_OPS[i.op] for i in prog.instructions if i.op in TEX_OPS)
    regs = {s.name for i in prog.instructions for s in ([i.dst] if i.dst else []) + list(i.srcs)}
    temps = sorted(r for r in regs if r.startswith("r"))
    consts = sorted({r for r in regs if r.startswith("c")} | {f"c{k}" for k in prog.defs})
    texcoords = sorted(r for r in regs if r.startswith("t"))
    samplers = sorted(r for r in regs if r.startswith("s"))
    levels = _dependent_levels(prog)
    dependency = max(levels.values(), default=0)
    out = dict(ps20_alu_slots=alu + swizzle_movs, ps20_alu_instructions=alu, ps20_swizzle_movs=swizzle_movs,
               ps20_tex_slots=tex, temporaries=len(temps), constants=len(consts), texcoords=len(texcoords),
               samplers=len(samplers), dependent_read_levels=dependency)
    reasons = []
    for key, lim, label in (("ps20_alu_slots", "alu", "arithmetic slots"), ("ps20_tex_slots", "tex", "texture slots"),
                            ("temporaries", "temps", "temporaries"), ("constants", "constants", "constants"),
                            ("texcoords", "texcoords", "texture coordinates"), ("samplers", "samplers", "samplers"),
                            ("dependent_read_levels", "dependency", "levels of texture dependency")):
        if out[key] > LIMITS[lim]:
            reasons.append(f"{out[key]} {label} (ps_2_0 allows {LIMITS[lim]})")
    out["fits_ps20"] = not reasons
    out["reason"] = "; ".join(reasons)
    return out


# --------------------------------------------------------------------------------------------------
# R3x0: native ops and the pairing scheduler
# --------------------------------------------------------------------------------------------------

@dataclass
class NativeOp:
    name: str  # MAD, CMP, MIN, MAX, FRC, DP3, DP4, EX2, LG2, RCP, RSQ, TEX, ...
    writes: set  # {(register, lane)}
    reads: set
    unit: str  # "rgb", "alpha", "either" (one lane), "full", "tex"
    source: int  # index of the ps_2_0 instruction it came from
    deps: set = field(default_factory=set)  # indices of ops that must come in an earlier word
    war: set = field(default_factory=set)  # indices that may share the word but not come later


TRANSCENDENTAL = {"rcp": "RCP", "rsq": "RSQ", "exp": "EX2", "log": "LG2"}


def _unit_for(mask: str) -> str:
    if len(mask) == 1:
        return "alpha" if mask == "w" else "either"
    if "w" in mask:
        return "full"
    return "rgb"


def _lanes(op: Operand, lanes_used: str = LANES) -> set:
    return {(op.name, op.swizzle[LANES.index(c)]) for c in lanes_used}


def _read_lanes(ins: Instruction, k: int) -> str:
    """Which lanes of source k the instruction really reads (by its op and write mask)."""
    op = ins.op
    if op in ("rcp", "rsq", "exp", "log", "pow", "sincos"):
        return "x"
    if op in ("dp3", "nrm", "crs", "m3x3", "m3x2", "m3x4"):
        return "xyz"
    if op in ("dp4", "m4x4", "m4x3"):
        return "xyzw"
    if op == "dp2add":
        return "xy" if k < 2 else "x"
    if op in ("texld", "texldp", "texldb"):
        return "xyzw" if op == "texldp" else "xy"
    return ins.dst.swizzle if ins.dst is not None else "xyzw"


def _copy_fold(prog: Program):
    """Indices of abs/mov copies (and 1 - x adds) that fold into their readers as free modifiers.

    A copy folds when every later read of what it wrote comes from operands that read only lanes
    it wrote (one register per operand on the hardware), before it or its source is overwritten.
    """
    ins_list = prog.instructions
    folded = set()
    for i, ins in enumerate(ins_list):
        if ins.dst is None or ins.dst.file != "r" or ins.saturate:
            continue
        presub = (ins.op in ("add", "sub") and len(ins.srcs) == 2 and _is_one(prog, ins.srcs[0])
                  and (ins.srcs[1].negate != (ins.op == "sub")))
        if ins.op not in ("abs", "mov") and not presub:
            continue
        written = set(ins.dst.swizzle)
        src = ins.srcs[-1]
        readers = 0
        ok = True
        for j in range(i + 1, len(ins_list)):
            nxt = ins_list[j]
            for k, s in enumerate(nxt.srcs):
                if s.name != ins.dst.name or s.file == "s":
                    continue
                used = {s.swizzle[LANES.index(c)] for c in _read_lanes(nxt, k)}
                if used & written:
                    if not used <= written or nxt.op in TEX_OPS:
                        ok = False
                    readers += 1
            if nxt.dst is not None and (nxt.dst.name == ins.dst.name and set(nxt.dst.swizzle) & written):
                break
            if nxt.dst is not None and nxt.dst.name == src.name and src.file == "r":
                # the source changes: later readers would see the new value
                for jj in range(j + 1, len(ins_list)):
                    if any(s.name == ins.dst.name for s in ins_list[jj].srcs):
                        ok = False
                        break
                break
        if ok and (not presub or readers == 1):
            folded.add(i)
    return folded


def _is_one(prog: Program, op: Operand) -> bool:
    if op.file != "c" or op.negate or op.index not in prog.defs:
        return False
    vals = prog.defs[op.index]
    return all(vals[LANES.index(c)] == 1.0 for c in op.swizzle)


def native_ops(prog: Program) -> list:
    folded = _copy_fold(prog)
    # a folded copy is an alias: readers of its lanes read its source instead (for dependencies)
    alias: dict = {}
    ops: list = []

    def resolve(lanes: set) -> set:
        out = set()
        for lane in lanes:
            out |= alias.get(lane, {lane})
        return out

    for i, ins in enumerate(prog.instructions):
        reads = set()
        for k, s in enumerate(ins.srcs):
            if s.file in ("r", "t", "v", "c"):
                reads |= resolve(_lanes(s, _read_lanes(ins, k)))
        if i in folded:
            src = ins.srcs[-1]
            for c in ins.dst.swizzle:
                alias[(ins.dst.name, c)] = resolve({(src.name, src.swizzle[LANES.index(c)])})
            if ins.op in ("add", "sub"):  # a presubtract still reads its operand
                for c in ins.dst.swizzle:
                    alias[(ins.dst.name, c)] = resolve({(src.name, src.swizzle[LANES.index(c)])})
            continue
        writes = {(ins.dst.name, c) for c in ins.dst.swizzle} if ins.dst is not None else set()
        for lane in writes:
            alias.pop(lane, None)
        op = ins.op
        mask = ins.dst.swizzle if ins.dst is not None else ""
        if op in TEX_OPS:
            ops.append(NativeOp("TEX", writes, reads, "tex", i))
        elif op in TRANSCENDENTAL:
            ops.append(NativeOp(TRANSCENDENTAL[op], writes, reads, "alpha" if len(mask) == 1 else "full", i))
        elif op == "pow":
            tmp = {(f"_pow{i}", "w")}
            tmp2 = {(f"_pow{i}", "z")}
            ops.append(NativeOp("LG2", tmp, reads, "alpha", i))
            b = resolve(_lanes(ins.srcs[1], "x"))
            ops.append(NativeOp("MAD", tmp2, tmp | b, "either", i))
            ops.append(NativeOp("EX2", writes, tmp2, "alpha" if len(mask) == 1 else "full", i))
        elif op == "dp3":
            ops.append(NativeOp("DP3", writes, reads, "full" if "w" in mask else "rgb", i))
        elif op in ("dp4", "dp2add"):
            ops.append(NativeOp("DP4" if op == "dp4" else "DP3", writes, reads, "full" if op == "dp4" else "rgb", i))
        elif op == "nrm":
            t1, t2 = {(f"_nrm{i}", "w")}, {(f"_nrm{i}", "z")}
            ops.append(NativeOp("DP3", t1, reads, "rgb", i))
            ops.append(NativeOp("RSQ", t2, t1, "alpha", i))
            ops.append(NativeOp("MAD", writes, reads | t2, _unit_for(mask), i))
        elif op == "crs":
            t1 = {(f"_crs{i}", c) for c in "xyz"}
            ops.append(NativeOp("MAD", t1, reads, "rgb", i))
            ops.append(NativeOp("MAD", writes, reads | t1, _unit_for(mask), i))
        elif op in ("m3x2", "m3x3", "m3x4", "m4x3", "m4x4"):
            rows = int(op[3])
            for r in range(rows):
                row_reads = reads | {(f"{ins.srcs[1].file}{ins.srcs[1].index + r}", c) for c in "xyzw"}
                ops.append(NativeOp("DP4" if op[1] == "4" else "DP3", {(ins.dst.name, LANES[r])}, row_reads,
                                    "full" if op[1] == "4" else "rgb", i))
        elif op == "sincos":
            t1 = {(f"_sc{i}", "w")}
            ops.append(NativeOp("MAD", t1, reads, "either", i))  # range reduction
            ops.append(NativeOp("COS", {(ins.dst.name, "x")}, t1, "alpha", i))
            ops.append(NativeOp("SIN", {(ins.dst.name, "y")}, t1, "alpha", i))
        else:
            name = {"cmp": "CMP", "min": "MIN", "max": "MAX", "frc": "FRC"}.get(op, "MAD")
            ops.append(NativeOp(name, writes, reads, _unit_for(mask), i))
    # a final copy into the output folds into the op that produced its value
    if ops and prog.instructions:
        last = prog.instructions[-1]
        if last.op == "mov" and last.dst is not None and last.dst.file == "oC" and ops[-1].source == len(prog.instructions) - 1:
            producers = [o for o in ops[:-1] if o.writes & ops[-1].reads]
            if producers and ops[-1].name == "MAD":
                ops.pop()
    _link(ops)
    return ops


def _link(ops: list):
    last_write: dict = {}
    readers_since: dict = {}
    for k, op in enumerate(ops):
        for lane in op.reads:
            if lane in last_write:
                op.deps.add(last_write[lane])
        for lane in op.writes:
            if lane in last_write:
                op.deps.add(last_write[lane])
            for r in readers_since.get(lane, ()):
                if r != k:
                    op.war.add(r)
        for lane in op.reads:
            readers_since.setdefault(lane, set()).add(k)
        for lane in op.writes:
            last_write[lane] = k
            readers_since[lane] = set()


def schedule_r3x0(prog: Program) -> dict:
    """List-schedule the native ops into R3x0 instruction words; returns cycles and the words."""
    ops = native_ops(prog)
    alu = [k for k, o in enumerate(ops) if o.unit != "tex"]
    tex = [k for k, o in enumerate(ops) if o.unit == "tex"]
    # critical-path heights (ALU words to the end)
    height = [0] * len(ops)
    succ = {k: [] for k in range(len(ops))}
    for k, o in enumerate(ops):
        for d in o.deps:
            succ[d].append(k)
    for k in reversed(range(len(ops))):
        h = max((height[s] for s in succ[k]), default=0)
        height[k] = h + (0 if ops[k].unit == "tex" else 1)
    done_word: dict = {}  # op -> word index it was placed in (tex ops: the word before which they complete)
    words = []
    word = 0
    remaining = set(range(len(ops)))

    def ready(k, w):
        o = ops[k]
        return all(d in done_word and done_word[d] < w for d in o.deps) and \
            all(d in done_word and done_word[d] <= w for d in o.war)

    guard = 0
    while remaining:
        guard += 1
        if guard > 10 * len(ops) + 10:
            raise RuntimeError("scheduler made no progress")
        # texture fetches complete as soon as their inputs exist (the texture unit runs alongside)
        progressed = True
        while progressed:
            progressed = False
            for k in sorted(remaining):
                if ops[k].unit == "tex" and all(d in done_word and done_word[d] < word + 1 for d in ops[k].deps) \
                        and all(d in done_word for d in ops[k].war):
                    done_word[k] = max([done_word[d] for d in ops[k].deps], default=-1)
                    remaining.discard(k)
                    progressed = True
        cand = [k for k in remaining if ops[k].unit != "tex" and ready(k, word)]
        if not cand:
            if not remaining:
                break
            words.append(("-", "-"))  # waiting on a fetch
            word += 1
            continue
        cand.sort(key=lambda k: (-height[k], k))
        full = [k for k in cand if ops[k].unit == "full"]
        rgb_slot = alpha_slot = None
        if full:
            rgb_slot = alpha_slot = full[0]
        else:
            for k in cand:
                u = ops[k].unit
                if rgb_slot is None and u in ("rgb", "either"):
                    rgb_slot = k
                elif alpha_slot is None and u in ("alpha", "either") and k != rgb_slot:
                    alpha_slot = k
            if rgb_slot is not None and alpha_slot is None:
                pass
        placed = {rgb_slot, alpha_slot} - {None}
        for k in placed:
            done_word[k] = word
            remaining.discard(k)
        words.append((ops[rgb_slot].name if rgb_slot is not None else "-",
                      ops[alpha_slot].name if alpha_slot is not None else "-"))
        word += 1
    n_alu_ops = len(alu)
    paired = sum(1 for r, a in words if r != "-" and a != "-" and r != a)
    return dict(r3x0_cycles=len(words), r3x0_alu_ops=n_alu_ops, r3x0_paired_words=paired,
                r3x0_tex_instructions=len(tex), r3x0_words=words)


def count(prog: Program) -> dict:
    out = count_ps20(prog)
    sched = schedule_r3x0(prog)
    out.update({k: v for k, v in sched.items() if k != "r3x0_words"})
    out["r3x0_indirections"] = out["dependent_read_levels"] + (1 if out["ps20_tex_slots"] else 0)
    return out
