"""A ps_2_0 assembler front end: text -> instructions, with errors that name the line.

Supported: the ``ps_2_0`` header, ``dcl``/``dcl_2d``/``dcl_cube`` declarations, ``def`` constants,
the arithmetic and texture instructions of docs/cost_model.md, destination write masks, ``_sat`` (and
``_pp``, accepted and ignored), source negation and swizzles. Comments start with ``;`` or ``//``.
Registers: r0-r11 temporaries, t0-t7 texture coordinates, v0-v1 colours, c0-c31 constants,
s0-s15 samplers, oC0-oC3 and oDepth outputs.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

# ps_2_0 instruction slots (docs/cost_model.md)
ALU_SLOTS = {
    "abs": 1, "add": 1, "cmp": 1, "dp3": 1, "dp4": 1, "exp": 1, "frc": 1, "log": 1, "mad": 1, "max": 1,
    "min": 1, "mov": 1, "mul": 1, "rcp": 1, "rsq": 1, "sub": 1,
    "crs": 2, "dp2add": 2, "lrp": 2, "m3x2": 2,
    "m3x3": 3, "m4x3": 3, "nrm": 3, "pow": 3,
    "m3x4": 4, "m4x4": 4,
    "sincos": 8,
}
TEX_OPS = {"texld": 1, "texldp": 1, "texldb": 1, "texkill": 1}
N_SOURCES = {
    "abs": 1, "add": 2, "cmp": 3, "dp3": 2, "dp4": 2, "exp": 1, "frc": 1, "log": 1, "mad": 3, "max": 2,
    "min": 2, "mov": 1, "mul": 2, "rcp": 1, "rsq": 1, "sub": 2, "crs": 2, "dp2add": 3, "lrp": 3,
    "m3x2": 2, "m3x3": 2, "m4x3": 2, "nrm": 1, "pow": 2, "m3x4": 2, "m4x4": 2, "sincos": 1,
    "texld": 2, "texldp": 2, "texldb": 2, "texkill": 0,
}
SCALAR_OPS = {"rcp", "rsq", "exp", "log", "pow", "sincos"}
# source swizzles ps_2_0 has: the identity, the three rotations and the replicates
LEGAL_SWIZZLES = {"xyzw", "yzxw", "zxyw", "wzyx", "xxxx", "yyyy", "zzzz", "wwww"}
REG_LIMITS = {"r": 12, "t": 8, "v": 2, "c": 32, "s": 16, "oC": 4}


class AsmError(Exception):
    def __init__(self, line_no: int, line: str, message: str, name: str = "<listing>"):
        self.line_no, self.line, self.message, self.name = line_no, line, message, name
        super().__init__(f"{name}:{line_no}: {message}: {line.strip()}")


@dataclass(frozen=True)
class Operand:
    file: str  # r t v c s oC oDepth
    index: int
    swizzle: str = "xyzw"  # four components for sources; the write mask for destinations
    negate: bool = False

    @property
    def name(self) -> str:
        return f"{self.file}{self.index}" if self.file != "oDepth" else "oDepth"

    def __str__(self) -> str:
        sw = "" if self.swizzle == "xyzw" else "." + _short_swizzle(self.swizzle)
        return ("-" if self.negate else "") + self.name + sw


@dataclass
class Instruction:
    op: str
    dst: Operand | None
    srcs: list
    saturate: bool = False
    line_no: int = 0
    text: str = ""

    @property
    def is_tex(self) -> bool:
        return self.op in TEX_OPS

    def __str__(self) -> str:
        parts = [str(self.dst)] if self.dst is not None else []
        parts += [str(s) for s in self.srcs]
        return f"{self.op}{'_sat' if self.saturate else ''} " + ", ".join(parts)


@dataclass
class Program:
    name: str
    instructions: list
    defs: dict = field(default_factory=dict)  # constant index -> (4,) values
    decls: dict = field(default_factory=dict)  # register name -> declared mask or sampler type
    text: str = ""


_REG = re.compile(r"^(-?)(oDepth|oC|[rtvcs])(\d*)(?:\.([xyzwrgba]{1,4}))?$")
_SWZ = str.maketrans("rgba", "xyzw")


def _short_swizzle(sw: str) -> str:
    # print a replicate swizzle as one letter, else in full
    return sw[0] if len(set(sw)) == 1 else sw


def _expand_swizzle(sw: str) -> str:
    sw = sw.translate(_SWZ)
    return (sw + sw[-1] * 4)[:4]


def parse_operand(tok: str, is_dst: bool, line_no: int, line: str, name: str, limits: dict = REG_LIMITS) -> Operand:
    m = _REG.match(tok.strip())
    if not m:
        raise AsmError(line_no, line, f"bad operand {tok.strip()!r}", name)
    neg, file, idx, sw = m.groups()
    if file == "oDepth":
        if idx:
            raise AsmError(line_no, line, "oDepth takes no index", name)
        index = 0
    else:
        if not idx:
            raise AsmError(line_no, line, f"register {file} needs an index", name)
        index = int(idx)
        if index >= limits[file]:
            raise AsmError(line_no, line, f"{file}{index} out of range (ps_2_0 has {limits[file]})", name)
    if is_dst:
        if neg:
            raise AsmError(line_no, line, "a destination cannot be negated", name)
        if file in ("t", "v", "c", "s"):
            raise AsmError(line_no, line, f"{file}{index} is read-only", name)
        mask = (sw or "xyzw").translate(_SWZ)
        if any(mask.count(c) > 1 for c in mask) or list(mask) != sorted(mask, key="xyzw".index):
            raise AsmError(line_no, line, f"bad write mask .{mask}", name)
        return Operand(file, index, mask)
    if file in ("oC", "oDepth"):
        raise AsmError(line_no, line, f"{file} is write-only", name)
    return Operand(file, index, _expand_swizzle(sw) if sw else "xyzw", bool(neg))


def _split_operands(rest: str):
    return [p for p in (x.strip() for x in rest.split(",")) if p]


def parse(text: str, name: str = "<listing>", temps: int | None = None) -> Program:
    """``temps``: allow that many temporaries instead of ps_2_0's 12 (to count and run a listing that
    does not fit)."""
    limits = REG_LIMITS if temps is None else {**REG_LIMITS, "r": temps}

    instrs, defs, decls = [], {}, {}
    seen_header = False
    for line_no, raw in enumerate(text.splitlines(), 1):
        line = raw.split(";")[0].split("//")[0].strip()
        if not line:
            continue
        if not seen_header:
            if line.lower() != "ps_2_0":
                raise AsmError(line_no, raw, "a listing starts with 'ps_2_0'", name)
            seen_header = True
            continue
        head, _, rest = line.partition(" ")
        head = head.lower()
        if head == "def":
            ops = _split_operands(rest)
            if len(ops) != 5:
                raise AsmError(line_no, raw, "def needs a constant register and four values", name)
            reg = parse_operand(ops[0], False, line_no, raw, name, limits)
            if reg.file != "c":
                raise AsmError(line_no, raw, "def defines c registers only", name)
            try:
                defs[reg.index] = tuple(float(v) for v in ops[1:])
            except ValueError:
                raise AsmError(line_no, raw, "def values must be numbers", name) from None
            continue
        if head.startswith("dcl"):
            kind = head[3:].lstrip("_") or "input"
            ops = _split_operands(rest)
            if len(ops) != 1:
                raise AsmError(line_no, raw, "dcl declares one register", name)
            tok = ops[0]
            m = _REG.match(tok)
            if not m or m.group(2) not in ("t", "v", "s"):
                raise AsmError(line_no, raw, f"cannot declare {tok!r}", name)
            if m.group(2) == "s" and kind not in ("2d", "cube", "volume"):
                raise AsmError(line_no, raw, "samplers are declared dcl_2d, dcl_cube or dcl_volume", name)
            reg = parse_operand(tok.split(".")[0], False, line_no, raw, name, limits)
            decls[reg.name] = kind if m.group(2) == "s" else (m.group(4) or "xyzw")
            continue
        op, *mods = head.split("_")
        sat = False
        for mod in mods:
            if mod == "sat":
                sat = True
            elif mod != "pp":
                raise AsmError(line_no, raw, f"unknown modifier _{mod}", name)
        if op not in ALU_SLOTS and op not in TEX_OPS:
            raise AsmError(line_no, raw, f"unknown instruction {op!r}", name)
        ops = _split_operands(rest)
        n_src = N_SOURCES[op]
        want = n_src + (0 if op == "texkill" else 1)
        if op == "texkill":
            want = 1
        if len(ops) != want:
            raise AsmError(line_no, raw, f"{op} takes {want} operands, got {len(ops)}", name)
        if op == "texkill":
            src = parse_operand(ops[0], False, line_no, raw, name, limits)
            instrs.append(Instruction(op, None, [src], sat, line_no, raw.strip()))
            continue
        dst = parse_operand(ops[0], True, line_no, raw, name, limits)
        srcs = [parse_operand(o, False, line_no, raw, name, limits) for o in ops[1:]]
        if op in SCALAR_OPS and any(len(set(s.swizzle)) != 1 for s in srcs):
            raise AsmError(line_no, raw, f"{op} reads a scalar: give its sources a replicate swizzle", name)
        if op in TEX_OPS:
            if srcs[1].file != "s":
                raise AsmError(line_no, raw, f"{op} needs a sampler as its second source", name)
            if dst.file != "r":
                raise AsmError(line_no, raw, f"{op} writes a temporary register", name)
        elif any(s.file == "s" for s in srcs):
            raise AsmError(line_no, raw, "samplers are only read by texture instructions", name)
        if dst.file == "oC" and dst.swizzle != "xyzw":
            raise AsmError(line_no, raw, "writes to oC must not be masked", name)
        instrs.append(Instruction(op, dst, srcs, sat, line_no, raw.strip()))
    if not seen_header:
        raise AsmError(1, "", "empty listing", name)
    return Program(name=name, instructions=instrs, defs=defs, decls=decls, text=text)
