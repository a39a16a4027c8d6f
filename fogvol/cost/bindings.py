"""What a composed listing reads, for the interpreter: the interpolated inputs, constant
registers and textures of given fragments, computed from the same host-side constants the
render kernels use (fogvol.cost.listings composes the listings)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..precision import round_to
from ..uberlight import LightConstants, shader_constants
from .interp import Texture
from .listings import LITERALS, Listing


def constant_values(lc: LightConstants, medium_consts: dict) -> dict:
    """Symbol -> (4,) values of every constant a composed listing may read."""
    v = shader_constants(lc)
    pad = lambda *x: tuple(list(x) + [0.0] * (4 - len(x)))  # noqa: E731
    win, sq = v["win"], v["sq"]
    out = {
        "K0": pad(v["tiny"], v["eps"], 1.0, 0.5),
        "WIN_I": pad(win[0], win[2]), "WIN_C": pad(win[1], win[3]),
        "SHEAR": pad(*v["shear"]),
        "AX": v["inv_axes"], "EX": pad(*v["expo"]),
        "SQA": pad(sq[0], sq[2]), "SQB": pad(sq[1], sq[3]),
        "FALL": pad(v["fall_far"][0], v["fall_far"][1], v["fall_split"]), "NEAR": v["fall_near"],
        "BEAM": pad(v["beam"]), "COLOR": pad(*v["color"]), "SHCOL": pad(*v["shadowcolor"]),
        "NOISE": pad(*v["noise_mad"]), "SREF": pad(*v["shadow_ref"]), "SMK": v["sm_k"], "SMC": pad(v["sm_c"], v["sm_six"]),
        "MED": pad(medium_consts["att_log2"], medium_consts["iso"], medium_consts["par_len"]),
        "PH": pad(*medium_consts["phase"]),
    }
    f = lc.features
    for k, b in enumerate(lc.blockers):
        r = lambda x: tuple(float(t) for t in round_to(np.asarray(x, np.float64), f.precision, f.rounding))  # noqa
        out[f"BAX{k}"] = r(b["inv_axes"])
        out[f"BEX{k}"] = pad(*r(b["expo"]))
        bsq = r(b["sq"])
        out[f"BSQA{k}"], out[f"BSQB{k}"] = pad(bsq[0], bsq[2]), pad(bsq[1], bsq[3])
        out[f"PBSRC{k}"] = pad(*r(b["src"]))
    out.update(LITERALS)
    return out


def interpolated_inputs(lc: LightConstants, P: np.ndarray, view: np.ndarray, par_cos=None) -> dict:
    """Symbol -> (N, 4) interpolator values at light-space points P and light-space view directions,
    computed in fp32 as the vertex stage and interpolators would (and as the render kernel does)."""
    P = np.asarray(P, np.float32)
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    one, zero = np.ones_like(x), np.zeros_like(x)
    it = {k: np.asarray(v, np.float32) for k, v in lc.interp.items() if not isinstance(v, int)}
    f = lc.features
    out = {"P": np.stack([x, y, z, one], 1)}
    vw = np.asarray(view, np.float32)
    w = np.zeros_like(x) if par_cos is None else np.asarray(par_cos, np.float32)
    out["VIEW"] = np.stack([vw[:, 0], vw[:, 1], vw[:, 2], w], 1)
    cs, co = it["cookie_scale"], it["cookie_offset"]
    if f.parallel:
        out["PC"] = np.stack([0.5 + co[0] + x * cs[0], 0.5 + co[1] - y * cs[1], zero, one], 1)
    else:
        out["PC"] = np.stack([(0.5 + co[0]) * z + x * cs[0], (0.5 + co[1]) * z - y * cs[1], zero, z], 1)
    ns, no = it["noise_scale"], it["noise_offset"]
    out["PN"] = np.stack([x * ns + no[0], y * ns + no[1], zero, one], 1)
    st, sp = it["sm_tex"], it["sm_par"]
    tx = st[0] * x + st[1] * z
    ty = st[2] * y + st[3] * z
    res = np.float32(lc.interp["sm_res"])
    if f.parallel:
        X, Y = tx + sp[0], ty + sp[1]
        out["PS"] = np.stack([X, Y, zero, one], 1)
        out["PSN"] = np.stack([(X + 0.5) / res, (Y + 0.5) / res, zero, one], 1)
    else:
        out["PS"] = np.stack([tx, ty, zero, z], 1)
        out["PSN"] = np.stack([(tx + 0.5 * z) / res, (ty + 0.5 * z) / res, zero, z], 1)
    for k, b in enumerate(lc.blockers):
        rot, org = np.asarray(b["rot"], np.float32), np.asarray(b["org"], np.float32)
        pb = P @ rot.T + org
        out[f"PB{k}"] = np.concatenate([pb, one[:, None]], 1)
        flat = np.stack([x, y, zero], 1)
        out[f"PBSRC{k}P"] = np.concatenate([flat @ rot.T + org, one[:, None]], 1)
    return out


def textures_for(lc: LightConstants, listing: Listing) -> dict:
    tex = lc.textures
    out = {}
    for idx, sym in listing.samplers.items():
        if sym == "S_COOKIE":
            wrap = "wrap" if lc.interp["cookie_wrap"] else "clamp"
            out[idx] = Texture(np.asarray(tex["cookie"], np.float64), "bilinear", wrap)
        elif sym == "S_NOISE":
            out[idx] = Texture(np.asarray(tex["noise"], np.float64), "bilinear", "wrap")
        elif sym == "S_SHADOW":
            d = tex["shadow"]
            d = d.numpy() if hasattr(d, "numpy") else np.asarray(d)
            atlas = d.reshape(-1, d.shape[-1])  # omni: the six faces stacked
            out[idx] = Texture(atlas.astype(np.float64), "point", "clamp")
    return out


# arctan(x) / x - 1 on [0, 1] in x^2: Abramowitz & Stegun 4.4.49's a2 ... a16
ATAN = (-0.3333314528, 0.1999355085, -0.1420889944, 0.1065626393, -0.0752896400, 0.0429096138,
        -0.0161657367, 0.0028662257)


@dataclass
class ExactSlab:
    """What an exact-slab listing reads beside the plain one's: the camera's forward axis in light
    space (``forward``), the slab's ends less the plane's view depth (``ends``: a per-slab
    constant) and the light's falloffdist."""

    forward: tuple
    ends: tuple
    falloffdist: float

    def constants(self) -> dict:
        return {"FWD": (*self.forward, 0.0), "SLAB": (*self.ends, 0.0, 0.0),
                "RAD": (self.falloffdist ** 2, np.pi / 2, np.pi, 1e-12), "ATAN0": ATAN[:4], "ATAN1": ATAN[4:]}


@dataclass
class SlabSamples:
    """What a shadow-samples listing reads beside the plain one's: the camera's forward axis in
    light space and the slab's ends less the plane's view depth (as ExactSlab's), and how many
    points across the slab (``n``)."""

    forward: tuple
    ends: tuple
    n: int

    def offsets(self) -> list:
        """View depths from the plane of the slab's start, its end and its n sub-slab middles."""
        a, b = self.ends
        return [a, b] + [a + (m + 0.5) * (b - a) / self.n for m in range(self.n)]

    def constants(self) -> dict:
        off = self.offsets() + [0.0] * (-len(self.offsets()) % 4)
        out = {f"VS{k}": tuple(off[4 * k:4 * k + 4]) for k in range(len(off) // 4)}
        return {**out, "FWD": (*self.forward, 0.0), "SSN": (1.0 / self.n, 0.0, 0.0, 0.0)}


def bind(listing: Listing, lc: LightConstants, medium_consts: dict, P, view, par_cos=None,
         exact: ExactSlab | None = None, samples: SlabSamples | None = None):
    """(inputs, constants, samplers) for the interpreter; ``exact`` for an exact-slab listing,
    ``samples`` for a shadow-samples one."""
    vals = interpolated_inputs(lc, P, view, par_cos)
    consts = constant_values(lc, medium_consts)
    for extra in (exact, samples):
        if extra is not None:
            consts.update(extra.constants())
    if exact is not None or samples is not None:
        ahead = interpolated_inputs(lc, np.asarray(P, np.float64) + np.asarray(view, np.float64), view, par_cos)
        vals.update({"D" + k: ahead[k] - v for k, v in vals.items() if k not in ("P", "VIEW")})
    return (*listing.bound(vals, consts), textures_for(lc, listing))
