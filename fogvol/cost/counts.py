"""What a listing costs: ps_2_0 slot counts and limits, and R3x0 cycles under two models.

ps_2_0 (docs/cost_model.md): 64 arithmetic and 32 texture instruction slots, 12 temporaries, 32 constants,
8 texture coordinates, 16 samplers, 4 levels of texture dependency. Source swizzles other than the
identity, the three rotations and the replicates are not ps_2_0 (they are ps_2_x's arbitrary
swizzle), so each such operand is counted as the ``mov`` a ps_2_0 compiler has to insert.

R3x0 cycles come from fogvol.cost.r3x0, under one of its models.
"""

from __future__ import annotations

from .asm import ALU_SLOTS, LEGAL_SWIZZLES, TEX_OPS, Program
from .native import LANES, read_lanes
from .r3x0 import schedule

LIMITS = dict(alu=64, tex=32, temps=12, constants=32, texcoords=8, samplers=16, dependency=4)


def _dependent_levels(prog: Program) -> dict:
    """Level of texture dependency of each fetch (its R3x0 texture phase).

    0: the coordinate is an interpolator, unmodified. Otherwise 1 + the deepest fetch whose
    result feeds the coordinate through arithmetic (0 when none does).
    """
    fed: dict = {}  # (register, lane) -> deepest fetch level feeding it (-1: none)
    levels = {}
    for i, ins in enumerate(prog.instructions):
        # only the lanes the instruction reads (by its op and write mask): a register whose other
        # lanes hold an earlier fetch's result does not make this one depend on it
        feed = max((fed.get((s.name, s.swizzle[LANES.index(c)]), -1) for k, s in enumerate(ins.srcs)
                    if s.file == "r" for c in read_lanes(ins, k)), default=-1)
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


def count(prog: Program, model: str = "2003") -> dict:
    """ps_2_0 counts and R3x0 cycles under ``model`` (fogvol.cost.r3x0.MODELS)."""
    out = count_ps20(prog)
    sched = schedule(prog, model)
    out.update({k: v for k, v in sched.items() if k != "r3x0_words"})
    out["r3x0_indirections"] = out["dependent_read_levels"] + (1 if out["ps20_tex_slots"] else 0)
    return out
