"""Execute a ps_2_0 listing on numpy arrays, rounding every instruction's result.

Each register is an (N, 4) float64 array, one row per fragment. An instruction is evaluated
exactly (float64) and its result rounded once to the shader precision (fogvol.precision's numpy
twins: fp24 by default), then saturated if asked and written through the write mask. The macro
instructions round each of their steps: ``pow`` = log2, mul, exp2; ``nrm`` = dp3, rsq, mul; the
matrix forms one dot product per row. Constant registers are rounded when loaded, as the hardware
converts them to its internal precision; interpolated inputs (t#, v#) are read as given (fp32).

Textures are sampled by the texture unit: coordinates in float64, bilinear or point filtering,
wrap or clamp addressing; the fetched value is rounded like any register write.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..precision import round_to
from ..textures import bilinear_numpy
from .asm import Program

LANES = "xyzw"


@dataclass
class Texture:
    data: np.ndarray  # (H, W) or (H, W, C)
    filter: str = "bilinear"  # or "point"
    address: str = "clamp"  # or "wrap"

    def sample(self, u, v) -> np.ndarray:
        d = self.data
        if self.filter == "point":
            h, w = d.shape[:2]
            i = np.floor(np.clip(u, -1e6, 1e6) * w).astype(np.int64)
            j = np.floor(np.clip(v, -1e6, 1e6) * h).astype(np.int64)
            if self.address == "wrap":
                i, j = np.mod(i, w), np.mod(j, h)
            else:
                i, j = np.clip(i, 0, w - 1), np.clip(j, 0, h - 1)
            val = d[j, i].astype(np.float64)
        else:
            val = bilinear_numpy(d, u, v, self.address == "wrap")
        out = np.ones((len(u), 4))
        if val.ndim == 1:
            out[:, 0] = val
        else:
            out[:, : val.shape[1]] = val
        return out


class Interpreter:
    def __init__(self, program: Program, precision: str = "fp24", rounding: str = "nearest"):
        self.program = program
        self.precision, self.rounding = precision, rounding

    def R(self, x):
        with np.errstate(all="ignore"):
            return round_to(np.asarray(x, dtype=np.float64), self.precision, self.rounding).astype(np.float64)

    def run(self, inputs: dict, constants: dict | None = None, samplers: dict | None = None) -> dict:
        """inputs: {"t0": (N, 4), ...}; constants: {index: (4,)} beside the listing's defs;
        samplers: {index: Texture}. Returns every written register, outputs included."""
        n = len(next(iter(inputs.values()))) if inputs else 1
        regs = {}
        for name, val in inputs.items():
            v = np.zeros((n, 4))
            a = np.asarray(val, dtype=np.float64)
            v[:, : a.shape[1]] = a
            regs[name] = v
        consts = dict(self.program.defs)
        consts.update(constants or {})
        for idx, val in consts.items():
            regs[f"c{idx}"] = np.broadcast_to(self.R(np.asarray(val, dtype=np.float64)), (n, 4))
        samplers = samplers or {}
        with np.errstate(all="ignore"):
            for ins in self.program.instructions:
                self._step(ins, regs, samplers, n)
        return regs

    def _read(self, regs, op, n):
        v = regs.get(op.name)
        if v is None:
            v = np.zeros((n, 4))
        v = v[:, [LANES.index(c) for c in op.swizzle]]
        return -v if op.negate else v

    def _step(self, ins, regs, samplers, n):
        R = self.R
        op = ins.op
        if op == "texkill":
            return
        src = [self._read(regs, s, n) for s in ins.srcs if s.file != "s"]
        a = src[0] if src else None
        if op in ("texld", "texldp", "texldb"):
            tex = samplers[ins.srcs[1].index]
            u, v = a[:, 0], a[:, 1]
            if op == "texldp":
                w = a[:, 3]
                u, v = u / w, v / w
            res = R(tex.sample(u, v))
        elif op == "mov":
            res = a
        elif op == "abs":
            res = np.abs(a)
        elif op == "add":
            res = R(a + src[1])
        elif op == "sub":
            res = R(a - src[1])
        elif op == "mul":
            res = R(a * src[1])
        elif op == "mad":
            res = R(a * src[1] + src[2])
        elif op == "min":
            res = np.minimum(a, src[1])
        elif op == "max":
            res = np.maximum(a, src[1])
        elif op == "cmp":
            res = np.where(a >= 0, src[1], src[2])
        elif op == "frc":
            res = R(a - np.floor(a))
        elif op == "lrp":
            res = R(a * src[1] + (1.0 - a) * src[2])
        elif op in ("rcp", "rsq", "exp", "log"):
            x = a[:, :1]
            f = {"rcp": lambda x: 1.0 / x, "rsq": lambda x: 1.0 / np.sqrt(np.abs(x)),
                 "exp": np.exp2, "log": lambda x: np.log2(np.abs(x))}[op]
            res = np.repeat(R(f(x)), 4, axis=1)
        elif op == "pow":
            l = R(np.log2(np.abs(a[:, :1])))
            res = np.repeat(R(np.exp2(R(l * src[1][:, :1]))), 4, axis=1)
        elif op == "dp3":
            res = np.repeat(R(np.sum(a[:, :3] * src[1][:, :3], axis=1, keepdims=True)), 4, axis=1)
        elif op == "dp4":
            res = np.repeat(R(np.sum(a * src[1], axis=1, keepdims=True)), 4, axis=1)
        elif op == "dp2add":
            res = np.repeat(R(np.sum(a[:, :2] * src[1][:, :2], axis=1, keepdims=True) + src[2][:, :1]), 4, axis=1)
        elif op == "nrm":
            d = R(np.sum(a[:, :3] ** 2, axis=1, keepdims=True))
            res = R(a * R(1.0 / np.sqrt(d)))
        elif op == "crs":
            res = np.zeros_like(a)
            res[:, :3] = R(np.cross(a[:, :3], src[1][:, :3]))
        elif op in ("m3x2", "m3x3", "m3x4", "m4x3", "m4x4"):
            k = int(op[1])
            rows = int(op[3])
            base = ins.srcs[1]
            res = np.zeros((n, 4))
            for r in range(rows):
                row = regs.get(f"{base.file}{base.index + r}", np.zeros((n, 4)))
                res[:, r] = R(np.sum(a[:, :k] * row[:, :k], axis=1))
        elif op == "sincos":
            x = a[:, 0]
            res = np.zeros((n, 4))
            res[:, 0], res[:, 1] = R(np.cos(x)), R(np.sin(x))
        else:  # pragma: no cover - the parser admits nothing else
            raise ValueError(op)
        if ins.saturate:
            res = np.clip(res, 0.0, 1.0)
        dst = ins.dst
        cur = regs.get(dst.name)
        cur = np.zeros((n, 4)) if cur is None else cur.copy()
        for c in dst.swizzle:
            i = LANES.index(c)
            cur[:, i] = res[:, i]
        regs[dst.name] = cur
