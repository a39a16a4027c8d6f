"""The full-screen passes of a split frame (fog_scale below 1 or aa above 1) as ps_2_0 listings,
and what they cost.

fogvol.render.resample makes such a frame from a surfaces frame at aa x aa the output's
resolution and a fog frame at fog_scale of it, then upsamples the fog and resolves the samples
(one Warp kernel, upsample_resolve). An R3x0 would run that as two full-screen passes, each with
a listing here that computes the same pixels:

* the upsampling (``joint_upsample``): one fragment per surfaces pixel, 9 point fetches (four
  neighbours' fog and depth, the pixel's depth) and the depth-guided weights
  (``upsample_listing``: the bilinear form, or with ``nearest`` the form for fog shaded at the
  output's resolution);
* the resolve (where aa > 1): one fragment per output pixel, writing beauty, fog, surface and
  depth to four render targets from its aa x aa samples (``resolve_listing``).

A frame with interleaved planes (jitter) adds, at the fog's resolution and before the others, the
pass that gathers the fog from the 16 sub-images its planes were drawn into (``interleave_listing``:
Keller and Heidrich's interleaved sampling, as fogvol.cost.model costs the planes).

With aa alone (fog at the output's resolution) the renderer resolves only the pixels that
fogvol.render.multisample lists, which an R3x0 would mark in the stencil buffer; the passes are
costed as if every pixel were listed, an upper bound (which pixels are listed depends on the
frame's light, which the cost model does not render).

A listing that does not fit ps_2_0 (the resolve at aa 3 and 4 fetches more than 32 texels) is
costed as fogvol.cost.split's passes, as the fog-plane shaders are. Each fragment of a pass costs
max(ALU cycles, texture fetches, 1) clocks, as a plane's fragment does (fogvol.cost.model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .counts import count
from .interp import Texture
from .listings import Listing, _emit, load_blocks
from .split import Split, split

UPSAMPLE_INPUTS = {"UV", "HI", "HI0"}
PASS_SAMPLERS = ("S_FOG", "S_DLO", "S_DHI", "S_SURF", "S_BEAUTY", "S_DEPTH")
_BLOCKS: dict = {}


def _blocks() -> dict:
    if not _BLOCKS:
        _BLOCKS.update(load_blocks("resample_blocks.ps"))
    return _BLOCKS


def _listing(name: str, lines: list) -> Listing:
    return _emit(name, lines, is_input=lambda s: s in UPSAMPLE_INPUTS, samplers_of=PASS_SAMPLERS, literals={})


def upsample_listing(nearest: bool = False) -> Listing:
    """The joint bilateral upsampling of fogvol.render.resample.joint_upsample."""
    B = _blocks()
    names = ["taps", "weights", "mean"] + (["nearest"] if nearest else []) + ["output"]
    return _listing("upsample" + (":nearest" if nearest else ""), [ln for n in names for ln in B[n]])


def resolve_listing(aa: int) -> Listing:
    """fogvol.render.resample's resolve at aa x aa samples: beauty (oC0), fog (oC1), surface
    (oC2) as the samples' mean, depth (oC3) as their nearest. HI0 is the first sample's texture
    coordinate, OFF<k> the k-th sample's offset from it."""
    lines = []
    for k in range(aa * aa):
        c = "{HI0}"
        if k:
            lines.append(f"add {{c{k}}}.xy, {{HI0}}, {{OFF{k}}}")
            c = f"{{c{k}}}"
        lines += [f"texld {{f{k}}}, {c}, {{S_FOG}}", f"texld {{s{k}}}, {c}, {{S_SURF}}",
                  f"texld {{b{k}}}, {c}, {{S_BEAUTY}}", f"texld {{d{k}}}, {c}, {{S_DEPTH}}"]
        if k == 0:
            lines += ["mov {fsum}, {f0}", "mov {ssum}, {s0}", "add {bsum}, {b0}, {f0}", "mov {dsum}, {d0}"]
        else:
            lines += [f"add {{fsum}}, {{fsum}}, {{f{k}}}", f"add {{ssum}}, {{ssum}}, {{s{k}}}",
                      f"add {{bsum}}, {{bsum}}, {{b{k}}}", f"add {{bsum}}, {{bsum}}, {{f{k}}}",
                      f"min {{dsum}}.x, {{dsum}}.x, {{d{k}}}.x"]
    lines += ["mul {bsum}.xyz, {bsum}, {INV}.x", "mul {fsum}.xyz, {fsum}, {INV}.x", "mul {ssum}.xyz, {ssum}, {INV}.x",
              "mov oC0, {bsum}", "mov oC1, {fsum}", "mov oC2, {ssum}", "mov oC3, {dsum}"]
    return _listing(f"resolve:{aa}x{aa}", lines)


def interleave_listing() -> Listing:
    """The fog of interleaved planes gathered from its 16 sub-images (the interleave block)."""
    return _listing("interleave", list(_blocks()["interleave"]))


PASS_NAMES = ("interleave", "upsample", "upsample:nearest", "resolve:2x2", "resolve:3x3", "resolve:4x4")


def pass_listing(name: str) -> Listing:
    """A full-screen pass's listing by its name (PASS_NAMES)."""
    if name == "interleave":
        return interleave_listing()
    if name.startswith("upsample"):
        return upsample_listing(nearest=name.endswith(":nearest"))
    return resolve_listing(int(name.split(":")[1][0]))


# ------------------------------------------------------------------------------------------------
# values for the interpreter (the tests run the listings against the Warp kernels)
# ------------------------------------------------------------------------------------------------

def _grid(w: int, h: int):
    y, x = np.mgrid[0:h, 0:w]
    return x.ravel().astype(np.float32), y.ravel().astype(np.float32)


def _texture(a) -> Texture:
    a = np.asarray(a, np.float64)
    return Texture(a, "point", "clamp")


def upsample_values(listing: Listing, fog: np.ndarray, depth_lo: np.ndarray, depth_hi: np.ndarray, sigma: float):
    """(inputs, constants, samplers) of ``upsample_listing`` for every pixel of ``depth_hi``, row
    by row; the inputs computed in fp32 as the kernel computes the pixel's position."""
    hl, wl = depth_lo.shape
    H, W = depth_hi.shape
    x, y = _grid(W, H)
    f32 = np.float32
    u = (x + f32(0.5)) * f32(wl) / f32(W) - f32(0.5)
    v = (y + f32(0.5)) * f32(hl) / f32(H) - f32(0.5)
    zero = np.zeros_like(u)
    values = {"UV": np.stack([u, v, zero, zero], 1),
              "HI": np.stack([(x + 0.5) / W, (y + 0.5) / H, zero, zero], 1)}
    consts = {"INV": (1.0 / wl, 1.0 / hl, 0.0, 0.0), "HALF": (0.5 / wl, 0.5 / hl, 0.0, 0.0),
              "OFFX": (1.0 / wl, 0.0, 0.0, 0.0), "OFFY": (0.0, 1.0 / hl, 0.0, 0.0), "K": (1.0, 1e-4, sigma, 1e-30)}
    textures = {"S_FOG": _texture(fog), "S_DLO": _texture(depth_lo), "S_DHI": _texture(depth_hi)}
    return listing.bound(values, consts, textures)


def tiled(image: np.ndarray) -> np.ndarray:
    """An (H, W, ...) image as the 4x4-tiled target of its 16 sub-images: tile (a, b) holds the
    pixels x = a, y = b mod 4, each tile ceil(W / 4) x ceil(H / 4) texels."""
    H, W = image.shape[:2]
    tw, th = -(-W // 4), -(-H // 4)
    out = np.zeros((4 * th, 4 * tw) + image.shape[2:], image.dtype)
    for b in range(4):
        for a in range(4):
            sub = image[b::4, a::4]
            out[b * th:b * th + sub.shape[0], a * tw:a * tw + sub.shape[1]] = sub
    return out


def interleave_values(listing: Listing, target: np.ndarray, resolution: tuple):
    """(inputs, constants, samplers) of ``interleave_listing`` for every pixel of an output of
    ``resolution`` (w, h), row by row, gathering from the tiled ``target``."""
    W, H = resolution
    x, y = _grid(W, H)
    zero = np.zeros_like(x)
    values = {"UV": np.stack([(x + 0.5) / 4, (y + 0.5) / 4, zero, zero], 1)}
    inv = (1.0 / target.shape[1], 1.0 / target.shape[0])
    consts = {"INV": (*inv, 0.0, 0.0), "HALF": (inv[0] / 2 - 0.125, inv[1] / 2 - 0.125, 0.0, 0.0)}
    return listing.bound(values, consts, {"S_FOG": _texture(target)})


def resolve_values(listing: Listing, aa: int, fog_hi, surf_hi, beauty_hi, depth_hi):
    """(inputs, constants, samplers) of ``resolve_listing(aa)`` for every output pixel, row by row."""
    H, W = depth_hi.shape
    x, y = _grid(W // aa, H // aa)
    zero = np.zeros_like(x)
    values = {"HI0": np.stack([(x * aa + 0.5) / W, (y * aa + 0.5) / H, zero, zero], 1)}
    consts = {"INV": (1.0 / (aa * aa), 0.0, 0.0, 0.0)}
    for k in range(1, aa * aa):
        consts[f"OFF{k}"] = ((k % aa) / W, (k // aa) / H, 0.0, 0.0)
    textures = {"S_FOG": fog_hi, "S_SURF": surf_hi, "S_BEAUTY": beauty_hi, "S_DEPTH": depth_hi}
    return listing.bound(values, consts, {sym: _texture(a) for sym, a in textures.items()})


# ------------------------------------------------------------------------------------------------
# cost
# ------------------------------------------------------------------------------------------------

@dataclass
class ScreenPass:
    """A full-screen pass: its listing's counts, the fragments it shades (one per pixel of its
    target) and, where the listing does not fit ps_2_0, its multipass split."""

    listing: str
    fragments: int
    counts: dict
    split: Split | None = None

    @property
    def clocks_per_fragment(self) -> int:
        if self.split is not None:
            return self.split.cycles_per_fragment
        return max(self.counts["r3x0_cycles"], self.counts["ps20_tex_slots"], 1)

    @property
    def clocks(self) -> int:
        return self.fragments * self.clocks_per_fragment

    def as_dict(self) -> dict:
        return dict(listing=self.listing, fragments=self.fragments, counts=self.counts,
                    clocks_per_fragment=self.clocks_per_fragment,
                    split=self.split.as_dict() if self.split is not None else None)


def screen_pass(listing: Listing, fragments: int, model: str = "2003") -> ScreenPass:
    c = dict(count(listing.program, model), r3x0_model=model)
    return ScreenPass(listing.name, int(fragments), c, None if c["fits_ps20"] else split(listing.program, model))


def resample_passes(resolution: tuple, fog_scale: float, aa: int, model: str = "2003", jitter: bool = False) -> list:
    """The full-screen passes of a frame at output ``resolution`` (w, h): with ``jitter`` the
    interleave at the fog's resolution; the upsampling and resolve of a split frame."""
    W, H = resolution
    passes = []
    if jitter:
        from ..render.resample import fog_resolution

        fw, fh = fog_resolution(resolution, fog_scale)
        passes.append(screen_pass(interleave_listing(), fw * fh, model))
    if fog_scale == 1.0 and aa == 1:
        return passes
    passes.append(screen_pass(upsample_listing(nearest=fog_scale == 1.0), W * aa * H * aa, model))
    if aa > 1:
        passes.append(screen_pass(resolve_listing(aa), W * H, model))
    return passes
