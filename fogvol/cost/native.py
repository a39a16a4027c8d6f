"""R3x0 native ops: what a ps_2_0 instruction becomes on the hardware, and the dependencies
between them. Shared by the two scheduling models (fogvol.cost.r3x0)."""

from __future__ import annotations

from dataclasses import dataclass, field

from .asm import TEX_OPS, Instruction, Operand, Program

LANES = "xyzw"
TRANSCENDENTAL = {"rcp": "RCP", "rsq": "RSQ", "exp": "EX2", "log": "LG2"}


@dataclass
class NativeOp:
    name: str  # MAD, CMP, MIN, MAX, FRC, DP3, DP4, EX2, LG2, RCP, RSQ, MOV, TEX, ...
    writes: set  # {(register, lane)}
    reads: set
    unit: str  # "rgb", "alpha", "either" (one lane, either unit), "full" (the whole word), "tex"
    source: int  # index of the ps_2_0 instruction it came from
    deps: set = field(default_factory=set)  # indices of ops that must come in an earlier word
    war: set = field(default_factory=set)  # indices that may share the word but not come later


def lanes_of(op: Operand, lanes_used: str = LANES) -> set:
    """The (register, lane) pairs an operand reads through its swizzle for the lanes used."""
    return {(op.name, op.swizzle[LANES.index(c)]) for c in lanes_used}


def read_lanes(ins: Instruction, k: int) -> str:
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


def is_one(prog: Program, op: Operand) -> bool:
    """The operand reads a def constant whose read lanes are all 1."""
    if op.file != "c" or op.negate or op.index not in prog.defs:
        return False
    vals = prog.defs[op.index]
    return all(vals[LANES.index(c)] == 1.0 for c in op.swizzle)


def _is_presubtract(prog: Program, ins: Instruction) -> bool:
    return (ins.op in ("add", "sub") and len(ins.srcs) == 2 and is_one(prog, ins.srcs[0])
            and ins.srcs[1].negate != (ins.op == "sub"))


def copy_folds(prog: Program, presubtract: bool = True) -> set:
    """Indices of abs/mov copies (and, with ``presubtract``, 1 - x adds) that can fold into their
    readers as free source modifiers.

    A copy folds when every later read of what it wrote comes from operands that read only lanes
    it wrote (one register per operand on the hardware) and no texture instruction reads it, before
    it or its source is overwritten; a presubtract has to have exactly one reader.
    """
    ins_list = prog.instructions
    folded = set()
    for i, ins in enumerate(ins_list):
        if ins.dst is None or ins.dst.file != "r" or ins.saturate:
            continue
        presub = presubtract and _is_presubtract(prog, ins)
        if ins.op not in ("abs", "mov") and not presub:
            continue
        written = set(ins.dst.swizzle)
        src = ins.srcs[-1]
        readers, ok = 0, True
        for j in range(i + 1, len(ins_list)):
            nxt = ins_list[j]
            for k, s in enumerate(nxt.srcs):
                if s.name != ins.dst.name or s.file == "s":
                    continue
                used = {s.swizzle[LANES.index(c)] for c in read_lanes(nxt, k)}
                if used & written:
                    ok &= used <= written and nxt.op not in TEX_OPS
                    readers += 1
            if nxt.dst is not None and nxt.dst.name == ins.dst.name and set(nxt.dst.swizzle) & written:
                break
            if nxt.dst is not None and nxt.dst.name == src.name and src.file == "r":
                # the source changes: a later reader would see the new value
                ok &= not any(s.name == ins.dst.name for later in ins_list[j + 1:] for s in later.srcs)
                break
        if ok and (not presub or readers == 1):
            folded.add(i)
    return folded


class Aliases:
    """Lanes of folded copies, read as the lanes they copy (for dependencies)."""

    def __init__(self):
        self.alias: dict = {}

    def resolve(self, lanes: set) -> set:
        out = set()
        for lane in lanes:
            out |= self.alias.get(lane, {lane})
        return out

    def reads(self, ins: Instruction) -> set:
        out = set()
        for k, s in enumerate(ins.srcs):
            if s.file in ("r", "t", "v", "c"):
                out |= self.resolve(lanes_of(s, read_lanes(ins, k)))
        return out

    def fold(self, ins: Instruction):
        src = ins.srcs[-1]
        for c in ins.dst.swizzle:
            self.alias[(ins.dst.name, c)] = self.resolve({(src.name, src.swizzle[LANES.index(c)])})

    def overwrite(self, writes: set):
        for lane in writes:
            self.alias.pop(lane, None)


def writes_of(ins: Instruction) -> set:
    return {(ins.dst.name, c) for c in ins.dst.swizzle} if ins.dst is not None else set()


def link(ops: list):
    """Fill each op's deps (read after write, write after write) and war (write after read)."""
    last_write: dict = {}
    readers_since: dict = {}
    for k, op in enumerate(ops):
        for lane in op.reads | op.writes:
            if lane in last_write:
                op.deps.add(last_write[lane])
        for lane in op.writes:
            op.war |= readers_since.get(lane, set()) - {k}
        for lane in op.reads:
            readers_since.setdefault(lane, set()).add(k)
        for lane in op.writes:
            last_write[lane] = k
            readers_since[lane] = set()
