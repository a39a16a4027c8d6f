"""A fog-plane shader too big for ps_2_0, split into passes as an R3x0 application would have.

The listing is cut, in program order, into passes that each fit ps_2_0. A pass ends by writing
the temporaries the rest of the listing still reads to render targets (``mov oC#``, at most
four: the R3x0's multiple render targets, fp32 so fp24 values survive exactly) and the next pass
begins by reading them back (``texld`` at the fragment's own pixel, through one more texture
coordinate and one sampler per target). Where more than four temporaries are live, their live
lanes are packed four to a target: the pass assembles each target in a spare temporary with one
``mov`` a lane, and the next unpacks it the same way. Every pass rasterizes the plane again; only the last
blends. Each cut is placed as late as the limits allow (greedy), which minimises the number of
passes for a listing in program order.

Moving work to the vertex shader (quantities linear across a plane) or to lookup textures (the
clip profile, the falloff curve) are the other two things an application of the time did;
docs/cost_model.md discusses them. fogvol costs the multipass split because it is mechanical and
its listings still compute the same light.
"""

from __future__ import annotations

from dataclasses import dataclass

from .asm import Instruction, Operand, Program
from .counts import count, count_ps20
from .native import LANES, read_lanes

MAX_TARGETS = 4


@dataclass
class Pass:
    program: Program
    counts: dict
    reads_back: list  # temporaries restored from the previous pass's render targets
    writes_out: list  # temporaries written to render targets for the next pass
    targets: int = 0  # render targets written for the next pass

    @property
    def cycles_per_fragment(self) -> int:
        c = self.counts
        return max(c["r3x0_cycles"], c["ps20_tex_slots"], 1)


@dataclass
class Split:
    name: str
    passes: list

    @property
    def cycles_per_fragment(self) -> int:
        return sum(p.cycles_per_fragment for p in self.passes)

    def as_dict(self) -> dict:
        keys = ("ps20_alu_slots", "ps20_tex_slots", "r3x0_cycles", "temporaries")
        return dict(passes=len(self.passes), cycles_per_fragment=self.cycles_per_fragment,
                    per_pass=[dict({k: p.counts[k] for k in keys}, reads_back=p.reads_back, writes_out=p.writes_out)
                              for p in self.passes])


def live_temporaries(prog: Program) -> list:
    """For each boundary b (before instruction b; b = len is the end): the temporaries with a lane
    written before b that an instruction at or after b reads before writing it again."""
    return [sorted({reg for reg, _ in lanes}, key=lambda r: int(r[1:])) for lanes in live_lanes(prog)]


def live_lanes(prog: Program) -> list:
    """live_temporaries' lanes: for each boundary, the (temporary, lane) pairs live across it."""
    live: set = set()
    after = [set()]
    for ins in reversed(prog.instructions):
        if ins.dst is not None and ins.dst.file == "r":
            live -= {(ins.dst.name, c) for c in ins.dst.swizzle}
        for k, s in enumerate(ins.srcs):
            if s.file == "r":
                live |= {(s.name, s.swizzle[LANES.index(c)]) for c in read_lanes(ins, k)}
        after.append(set(live))
    after.reverse()
    written: set = set()
    out = []
    for b, lanes in enumerate(after):
        out.append(sorted(lanes & written, key=lambda rl: (int(rl[0][1:]), LANES.index(rl[1]))))
        if b < len(prog.instructions) and prog.instructions[b].dst is not None:
            ins = prog.instructions[b]
            written |= {(ins.dst.name, c) for c in ins.dst.swizzle}
    return out


def carried(lanes: list) -> list | None:
    """The render targets that carry the live ``lanes`` across a cut: each a whole temporary
    (a name) where at most four are live, else lists of four (temporary, lane) pairs; None
    where even packed they need more than four targets."""
    regs = sorted({reg for reg, _ in lanes}, key=lambda r: int(r[1:]))
    if len(regs) <= MAX_TARGETS:
        return regs
    packed = [lanes[i:i + 4] for i in range(0, len(lanes), 4)]
    return packed if len(packed) <= MAX_TARGETS else None


def _registers(targets: list) -> set:
    """The temporaries (indices) a list of carried targets holds."""
    return {int(reg[1:]) for t in targets for reg in ([t] if isinstance(t, str) else [r for r, _ in t])}


def _pass_program(prog: Program, lo: int, hi: int, back: list, out: list) -> Program:
    used_t = [int(k[1:]) for k in prog.decls if k.startswith("t")]
    used_s = [int(k[1:]) for k in prog.decls if k.startswith("s")]
    screen = Operand("t", max(used_t, default=-1) + 1)
    first_s = max(used_s, default=-1) + 1
    # a spare temporary to assemble and take apart packed targets: the lowest this pass's own
    # instructions and the temporaries it carries leave free
    used = {o.index for ins in prog.instructions[lo:hi]
            for o in ([ins.dst] if ins.dst is not None else []) + list(ins.srcs) if o.file == "r"}
    used |= _registers(back) | _registers(out)
    spare = Operand("r", min(set(range(len(used) + 1)) - used))
    head, tail = [], []
    for j, t in enumerate(back):
        if isinstance(t, str):
            head.append(Instruction("texld", Operand("r", int(t[1:])), [screen, Operand("s", first_s + j)]))
            continue
        head.append(Instruction("texld", spare, [screen, Operand("s", first_s + j)]))
        head += [Instruction("mov", Operand("r", int(reg[1:]), lane), [Operand("r", spare.index, LANES[k] * 4)])
                 for k, (reg, lane) in enumerate(t)]
    for j, t in enumerate(out):
        if not isinstance(t, str):
            tail += [Instruction("mov", Operand("r", spare.index, LANES[k]), [Operand("r", int(reg[1:]), lane * 4)])
                     for k, (reg, lane) in enumerate(t)]
        tail.append(Instruction("mov", Operand("oC", j), [Operand("r", int(t[1:])) if isinstance(t, str) else spare]))
    decls = dict(prog.decls)
    if back:
        decls[screen.name] = "xyzw"
        decls.update({f"s{first_s + j}": "2d" for j in range(len(back))})
    return Program(name=f"{prog.name} [{lo}:{hi}]", instructions=head + prog.instructions[lo:hi] + tail,
                   defs=dict(prog.defs), decls=decls)


def split(prog: Program, model: str = "2003") -> Split | None:
    """The passes, or None where no cut fits (one instruction's worth already does not). Each
    pass ends as late as the limits allow, carrying whole temporaries; only where that finds no
    split are cuts with more than four temporaries live allowed, their lanes packed."""
    for packing in (False, True):
        passes = _greedy(prog, model, packing)
        if passes is not None:
            return Split(prog.name, passes)
    return None


def _greedy(prog: Program, model: str, packing: bool) -> list | None:
    n = len(prog.instructions)
    live, lanes = live_temporaries(prog), live_lanes(prog)
    plans = [(carried(lanes[b]) if packing else (live[b] if len(live[b]) <= MAX_TARGETS else None)) if b < n else []
             for b in range(n + 1)]
    passes, lo = [], 0
    while lo < n:
        best = None
        for hi in range(lo + 1, n + 1):
            if plans[hi] is None:
                continue
            p = _pass_program(prog, lo, hi, plans[lo], plans[hi])
            if count_ps20(p)["fits_ps20"]:
                best = (hi, p)
            elif hi - lo > 64:  # more instructions than ps_2_0 has slots: no later cut fits
                break
        if best is None:
            return None
        hi, p = best
        passes.append(Pass(p, count(p, model), live[lo], live[hi] if hi < n else [], len(plans[hi])))
        lo = hi
    return passes
