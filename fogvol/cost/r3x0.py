"""R3x0 cycles of a ps_2_0 listing: its native ops and how a driver fills the instruction words.

An R3x0 ALU instruction word holds one RGB (vec3) op and one alpha (scalar) op. ``MODELS`` are
the ways a driver fills them: ``2003`` (the default) is the driver of the time, from the rules
below; ``r300-compiler`` is the modern open-source compiler (fogvol.cost.r300_compiler).
docs/cost_model.md states both and which rule accounts for each difference between them.

The 2003 driver:

1. Each ps_2_0 instruction is one native op; ``pow`` is three (LG2, MUL, EX2), as its three slots.
2. The write mask names the unit, with no channel renaming: .w is the alpha unit, any of x, y, z
   the RGB unit, both the whole word.
3. rcp, rsq, exp and log run on the alpha unit; one whose destination is a lane of xyz also takes
   the word's RGB unit, which replicates the result into xyz.
4. abs, negate and saturate are free source and result modifiers, so an ``abs`` folds into its
   readers; every other instruction, the final copy into oC0 included, is an op of its own.
5. A source swizzle ps_2_0 cannot express is the ``mov`` its compiler inserted, an op of its own.
6. Ops issue in program order. The op at the head takes into its word one of the next
   two ALU ops, if that one uses the other unit, neither needs the whole word, and it
   depends on no op not yet issued.

In both models texture instructions run on the texture unit alongside; an op that reads a
fetched value issues after the fetch.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import r300_compiler
from .asm import LEGAL_SWIZZLES, TEX_OPS, Program
from .native import TRANSCENDENTAL, Aliases, NativeOp, copy_folds, lanes_of, link, read_lanes, writes_of

MODELS = ("2003", "r300-compiler")


@dataclass(frozen=True)
class DriverRules:
    """The 2003 driver's rules as switches, each set to what that driver did. Turning one on alone
    (bench/r3x0_rules.py) shows what it is worth: docs/cost_model.md's table of the differences
    between the two models."""

    lookahead: int = 2  # rule 6: how far ahead of the head op a partner may be
    rename: bool = False  # rule 2 off: an op writing one lane may use either unit
    replicate: bool = True  # rule 3: a transcendental into a lane of xyz takes the whole word
    fold_copies: bool = False  # rule 4 off: mov copies fold into their readers too
    presubtract: bool = False  # rule 4 off: 1 - x folds into its single reader
    fold_output: bool = False  # rule 4 off: the final copy into oC0 folds into its producer


def _unit(mask: str, rules: DriverRules = DriverRules()) -> str:
    if mask == "w":
        return "alpha"
    if len(mask) == 1 and rules.rename:
        return "either"
    return "full" if "w" in mask else "rgb"


def _swizzle_movs(ins, i: int, aliases: Aliases, rules: DriverRules) -> tuple:
    """(the movs rule 5 inserts, the lanes the instruction reads once they are in)."""
    movs, reads = [], set()
    for k, s in enumerate(ins.srcs):
        if s.file not in ("r", "t", "v", "c"):
            continue
        used = read_lanes(ins, k)
        lanes = aliases.resolve(lanes_of(s, used))
        if s.swizzle in LEGAL_SWIZZLES:
            reads |= lanes
            continue
        tmp = {(f"_swz{i}_{k}", c) for c in used}
        mask = "".join(c for c in "xyzw" if c in used)
        movs.append(NativeOp("MOV", tmp, lanes, _unit(mask, rules), i))
        reads |= tmp
    return movs, reads


def _expand(ins, i: int, reads: set, writes: set, aliases: Aliases, rules: DriverRules) -> list:
    op, mask = ins.op, (ins.dst.swizzle if ins.dst is not None else "")
    # rule 3 (or, without it, any one lane on the alpha unit)
    scalar_out = "alpha" if mask == "w" or (len(mask) == 1 and not rules.replicate) else "full"
    if op in TEX_OPS:
        return [NativeOp("TEX", writes, reads, "tex", i)]
    if op in TRANSCENDENTAL:
        return [NativeOp(TRANSCENDENTAL[op], writes, reads, scalar_out, i)]
    if op == "pow":
        base, expo = (aliases.resolve(lanes_of(s, "x")) for s in ins.srcs)
        t1, t2 = {(f"_pow{i}", "w")}, {(f"_pow{i}", "z")}
        return [NativeOp("LG2", t1, base, "alpha", i), NativeOp("MAD", t2, t1 | expo, _unit(mask, rules), i),
                NativeOp("EX2", writes, t2, scalar_out, i)]
    if op in ("dp4", "m4x4", "m4x3"):
        return [NativeOp("DP4", writes, reads, "full", i)]
    name = {"cmp": "CMP", "min": "MIN", "max": "MAX", "frc": "FRC", "dp3": "DP3"}.get(op, "MAD")
    return [NativeOp(name, writes, reads, _unit(mask, rules), i)]


def _folds(prog: Program, rules: DriverRules) -> set:
    folds = copy_folds(prog, presubtract=rules.presubtract)
    keep = {"abs"} | ({"mov"} if rules.fold_copies else set()) | ({"add", "sub"} if rules.presubtract else set())
    return {i for i in folds if prog.instructions[i].op in keep}


def native_ops_2003(prog: Program, rules: DriverRules = DriverRules()) -> list:
    """Rules 1-5: the native ops of a listing, with their dependencies."""
    folded = _folds(prog, rules)
    aliases = Aliases()
    ops: list = []
    for i, ins in enumerate(prog.instructions):
        if i in folded:
            aliases.fold(ins)
            continue
        movs, reads = _swizzle_movs(ins, i, aliases, rules)
        writes = writes_of(ins)
        aliases.overwrite(writes)
        ops += movs + _expand(ins, i, reads, writes, aliases, rules)
    last = prog.instructions[-1] if prog.instructions else None
    if (rules.fold_output and ops and last.op == "mov" and last.dst is not None and last.dst.file == "oC"
            and ops[-1].source == len(prog.instructions) - 1 and any(o.writes & ops[-1].reads for o in ops[:-1])):
        ops.pop()
    link(ops)
    return ops


def _pairs(head: str, other: str) -> bool:
    """Whether two ops on these units share one word."""
    if "full" in (head, other) or "tex" in (head, other):
        return False
    return head != other or head == "either"


def schedule_2003(prog: Program, rules: DriverRules = DriverRules()) -> dict:
    """Rule 6: in-order issue, the head pairing with one of the next ``rules.lookahead`` ALU ops."""
    ops = native_ops_2003(prog, rules)
    pending = list(range(len(ops)))
    words = []
    while pending:
        k = pending.pop(0)
        if ops[k].unit == "tex":
            continue
        partner = None
        for j in [j for j in pending if ops[j].unit != "tex"][:rules.lookahead]:
            earlier = {p for p in pending if p < j}
            if _pairs(ops[k].unit, ops[j].unit) and not ops[j].deps & (earlier | {k}) and not ops[j].war & earlier:
                partner = j
                break
        if partner is None:
            words.append((ops[k].name if ops[k].unit != "alpha" else "-", ops[k].name if ops[k].unit in ("alpha", "full") else "-"))
            continue
        pending.remove(partner)
        rgb, alpha = (k, partner) if ops[k].unit == "rgb" or ops[partner].unit == "alpha" else (partner, k)
        words.append((ops[rgb].name, ops[alpha].name))
    alu = sum(1 for o in ops if o.unit != "tex")
    paired = sum(1 for r, a in words if r != "-" and a != "-" and r != a)
    return dict(r3x0_cycles=len(words), r3x0_alu_ops=alu, r3x0_paired_words=paired,
                r3x0_tex_instructions=len(ops) - alu, r3x0_words=words)


def schedule(prog: Program, model: str = "2003") -> dict:
    """R3x0 cycles and instruction words of a listing under one of ``MODELS``."""
    if model == "2003":
        return schedule_2003(prog)
    if model == "r300-compiler":
        return r300_compiler.schedule(prog)
    raise ValueError(f"the R3x0 model is one of {', '.join(MODELS)}, not {model!r}")
