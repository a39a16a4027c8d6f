"""Per-plane, per-frame cost of a scene on a ps_2_0 / R3x0 part.

For every light and sampling plane: the plane's polygon (the camera frustum's slice at its view
depth, clipped to the light's six clip planes), the fragments it rasterizes (pixel centres inside
the polygon, the hardware's coverage rule), those the depth test rejects (the plane lies behind
the depth buffer) and those it shades; each shaded fragment costs the light's listing's R3x0
cycles, its texture fetches and one blend. A listing that does not fit ps_2_0 is costed as the
passes fogvol.cost.split cuts it into: each pass rasterizes (and depth-tests) the plane again.

Predicted frame time on a part with ``pipes`` pixel pipelines at ``clock_hz``:

    t = sum over lights, planes and passes of
            (shaded * max(alu_cycles, tex_fetches, 1) + rejected * z_cost) / (pipes * clock_hz)

ALU words and texture fetches overlap (separate units, latency hidden across the quads in
flight), so a fragment costs the larger of the two, and at least one clock: the pipe's fill rate
(8 x 325 MHz = 2.6 Gpix/s on the Radeon 9700 Pro). A rejected fragment costs ``z_cost`` clocks of
early-z (1 by default, no hierarchical Z); blending is overlapped with shading.

An inverse-square light with exact slabs (the [render] default) costs a plane with the
exact-slab listing (fogvol.cost.listings.compose(exact=True)) where one of its shaded fragments
takes the exact rule in the kernel (its slab longer than RADIAL_SPAN of its distance from the
light: ps_2_0 has no branches, so the whole plane does), with the plain listing elsewhere.

Shadow samples (``shadow_samples`` > 1) are costed branch-free: every shaded fragment of a
light with a shadow map or blockers looks its unoccluded fraction up at the slab's ends and at
the samples across it (compose(shadow_samples=N)), where the kernel does so only in the slabs
where the ends differ.

A frame with fog_scale below 1 or aa above 1 shades its planes at the fog's resolution (against
that resolution's depth buffer) and adds the full-screen upsampling and resolve passes of
fogvol.cost.passes, each fragment at the same max(ALU cycles, texture fetches, 1) clocks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .. import planes as PL
from ..render.plane_kernel import RADIAL_SPAN
from ..render.setup import inverse_square
from ..scene import Scene
from ..uberlight import features_of
from .counts import count
from .listings import compose
from .passes import resample_passes
from .split import Split, split


@dataclass
class Part:
    name: str = "R300 (Radeon 9700 Pro)"
    pipes: int = 8
    clock_hz: float = 325e6
    z_cost: float = 1.0

    @property
    def fill_rate(self) -> float:
        return self.pipes * self.clock_hz


@dataclass
class PlaneCost:
    index: int
    depth: float  # its sample's view depth: the slab's middle (a jittered frame's sub-images
    # each sample the slab at their own offset between near and far)
    area: float  # polygon area, pixels (a jittered frame's: the sum of its sub-images')
    rasterized: int
    rejected: int
    shaded: int
    edge_pixels: int  # pixels the polygon's boundary crosses (the coverage rule decides them)
    alu_cycles: int
    tex_fetches: int
    blends: int
    exact: bool = False  # shaded with the exact-slab listing
    near: float = 0.0  # the slab's view depths
    far: float = 0.0


@dataclass
class LightCost:
    listing: str
    counts: dict
    planes: list = field(default_factory=list)
    split: Split | None = None  # the passes, where the listing does not fit ps_2_0
    exact: "LightCost | None" = None  # the exact-slab listing's, for an inverse-square light

    def total(self, key: str) -> int:
        return int(sum(getattr(p, key) for p in self.planes))

    @property
    def passes(self) -> list:
        """(R3x0 cycles, texture fetches) of each pass a fragment takes."""
        if self.split is not None:
            return [(p.counts["r3x0_cycles"], p.counts["ps20_tex_slots"]) for p in self.split.passes]
        return [(self.counts["r3x0_cycles"], self.counts["ps20_tex_slots"])] if self.counts else []

    @property
    def clocks_per_fragment(self) -> int:
        """Pipe clocks a shaded fragment takes: each pass's max(cycles, fetches, 1)."""
        return sum(max(a, t, 1) for a, t in self.passes)

    def as_dict(self) -> dict:
        return dict(listing=self.listing, counts=self.counts, planes=[asdict(p) for p in self.planes],
                    split=self.split.as_dict() if self.split is not None else None,
                    exact=None if self.exact is None else
                    dict(listing=self.exact.listing, counts=self.exact.counts,
                         split=self.exact.split.as_dict() if self.exact.split is not None else None))


@dataclass
class FrameCost:
    part: Part
    lights: list
    plane_clocks: float  # every light's planes: pipe clocks
    passes: list = field(default_factory=list)  # full-screen passes (fogvol.cost.passes.ScreenPass)

    @property
    def seconds(self) -> float:
        return (self.plane_clocks + sum(p.clocks for p in self.passes)) / self.part.fill_rate

    @property
    def totals(self) -> dict:
        keys = ("rasterized", "rejected", "shaded", "alu_cycles", "tex_fetches", "blends")
        return {k: sum(l.total(k) for l in self.lights) for k in keys}

    def as_dict(self) -> dict:
        return dict(part=asdict(self.part), predicted_seconds=self.seconds, totals=self.totals,
                    lights=[light.as_dict() for light in self.lights], passes=[p.as_dict() for p in self.passes])


@dataclass
class PlaneFill:
    """A plane's polygon against the depth buffer: its area and the fragments it rasterizes and
    shades (``shaded_mask``: which pixels), and the pixels its boundary crosses."""

    area: float
    rasterized: int
    shaded: int
    edge_pixels: int
    shaded_mask: np.ndarray


def plane_fill(fp: PL.LightFootprint, cam, z, depth: np.ndarray, lattice: tuple | None = None,
               mask: np.ndarray | None = None) -> PlaneFill:
    """The fill of the plane at view depth z against a depth buffer; ``lattice`` (a, b): only the
    pixels (x, y) with x = a, y = b mod 4 (one of the 16 sub-images of interleaved planes), its
    area and edge pixels in that sub-image's pixels; ``mask``: the shaded mask to mark (a fresh
    one where None)."""
    poly = PL.plane_polygon(fp, cam, float(z))
    mask = np.zeros(depth.shape, bool) if mask is None else mask
    if len(poly) < 3:
        return PlaneFill(0.0, 0, 0, 0, mask)
    rows, first, last = PL.rasterize_rows(poly, cam.width, cam.height)
    cols = np.arange(cam.width)
    step = 1
    if lattice is not None:
        step = 4
        keep = rows % 4 == lattice[1]
        rows, first, last = rows[keep], first[keep], last[keep]
        cols = cols[lattice[0]::4]
    area = PL.polygon_area(poly) / (step * step)
    if len(rows) == 0:
        return PlaneFill(area, 0, 0, 0, mask)
    cover = (cols[None, :] >= first[:, None]) & (cols[None, :] <= last[:, None])
    in_front = depth[rows][:, cols] > z  # z and the depth buffer both fp32, as in the kernel
    shaded = cover & in_front
    mask[np.ix_(rows, cols)] = shaded
    x0, x1 = poly[:, 0].min(), poly[:, 0].max()
    y0, y1 = poly[:, 1].min(), poly[:, 1].max()
    edge = int(2 * (np.ceil((x1 - x0) / step) + np.ceil((y1 - y0) / step)) + 4)
    return PlaneFill(area, int(cover.sum()), int(shaded.sum()), edge, mask)


# the 16 sub-images of interleaved planes: (x mod 4, y mod 4) and their plane offset
LATTICES = [((a, b), float(PL.interleaved_offset(a, b))) for b in range(4) for a in range(4)]


def jittered_fill(fp: PL.LightFootprint, cam, b0: float, b1: float, depth: np.ndarray) -> PlaneFill:
    """The fill of the plane between slab bounds b0, b1 with interleaved offsets: its 16 copies,
    each at its sub-image's sample depth b0 + j (b1 - b0) (fp32, as the kernel's plane_sample)."""
    f32 = np.float32
    mask = np.zeros(depth.shape, bool)  # the sub-images' pixels are disjoint: each marks its own
    fills = [plane_fill(fp, cam, f32(b0) + f32(j) * (f32(b1) - f32(b0)), depth, lat, mask) for lat, j in LATTICES]
    return PlaneFill(sum(f.area for f in fills), sum(f.rasterized for f in fills), sum(f.shaded for f in fills),
                     sum(f.edge_pixels for f in fills), mask)


def light_cost(light, precision: str, hg: bool, shadows: bool, model: str, exact: bool = False,
               shadow_samples: int = 1) -> LightCost:
    """The light's listing, its counts under the R3x0 ``model`` and, where it does not fit ps_2_0,
    its multipass split; ``exact``: the exact-slab listing; ``shadow_samples``: the listing with
    that many shadow samples (a light with a shadow map or blockers)."""
    lst = compose(features_of(light, precision, shadow=shadows), hg, exact=exact, shadow_samples=shadow_samples)
    c = dict(count(lst.program, model), r3x0_model=model)
    return LightCost(listing=lst.name, counts=c, split=None if c["fits_ps20"] else split(lst.program, model))


@dataclass
class RadialRays:
    """Each pixel's ray against an inverse-square light, in light space: its length per unit view
    depth, the view depth of its closest approach to the light and that approach squared plus
    falloffdist^2 (as the plane kernel computes them)."""

    lr: np.ndarray
    s_c: np.ndarray
    h2: np.ndarray

    @classmethod
    def of(cls, light, cam) -> "RadialRays":
        M = light.to_light
        dl = cam.pixel_directions() @ M[:3, :3].T
        origin = M[:3, :3] @ cam.to_world[:3, 3] + M[:3, 3]
        lr2 = np.sum(dl * dl, axis=-1)
        s_c = -(dl @ origin) / lr2
        q = origin + s_c[..., None] * dl
        return cls(np.sqrt(lr2), s_c, np.sum(q * q, axis=-1) + light.falloffdist ** 2)

    def exact(self, a: float, b: float) -> np.ndarray:
        """The pixels whose slab [a, b] (view depths) takes the exact rule (RADIAL_SPAN)."""
        u_a, u_b = self.lr * (a - self.s_c), self.lr * (b - self.s_c)
        u_near = np.where((u_a <= 0) & (u_b >= 0), 0.0, np.minimum(u_a * u_a, u_b * u_b))
        return (u_b - u_a) ** 2 > RADIAL_SPAN ** 2 * (self.h2 + u_near)


def frame_cost(scene: Scene, depth: np.ndarray, placements: list, precision: str = "fp24",
               part: Part | None = None, shadows: bool = True, model: str = "2003") -> FrameCost:
    """Cost of one frame. ``placements``: each light's Placement (footprint, planes) as the renderer
    placed it (Renderer.place); ``depth`` is the frame's depth buffer (view depth per pixel);
    ``model``: the R3x0 scheduling model (fogvol.cost.r3x0.MODELS)."""
    part = part or Part()
    cam = scene.camera
    hg = scene.medium.g != 0.0
    lights, clocks = [], 0.0
    for light, placed in zip(scene.lights, placements):
        fp, ps = placed.footprint, placed.planes
        if ps is None:
            continue
        if not light.volumetric:
            lights.append(LightCost(listing="(surfaces only: no planes)", counts={}))
            continue
        n = scene.render.shadow_samples
        lc = light_cost(light, precision, hg, shadows, model, shadow_samples=n)
        radial = RadialRays.of(light, cam) if scene.render.exact_slabs and inverse_square(light) else None
        if radial is not None:
            lc.exact = light_cost(light, precision, hg, shadows, model, exact=True, shadow_samples=n)
        # the kernel's plane depths: fp32 slab bounds, sample halfway (see fogvol.render), or at
        # each sub-image's offset
        b = ps.bounds.astype(np.float32)
        depths = b[:-1] + np.float32(0.5) * (b[1:] - b[:-1])
        for k, z in enumerate(depths):
            f = jittered_fill(fp, cam, b[k], b[k + 1], depth) if scene.render.jitter else plane_fill(fp, cam, z, depth)
            exact = radial is not None and bool(np.any(radial.exact(b[k], b[k + 1])[f.shaded_mask]))
            use = lc.exact if exact else lc
            passes, shd, rej = use.passes, f.shaded, f.rasterized - f.shaded
            lc.planes.append(PlaneCost(k, float(z), f.area, f.rasterized, rej, shd, f.edge_pixels,
                                       shd * sum(p[0] for p in passes), shd * sum(p[1] for p in passes), shd, exact,
                                       float(b[k]), float(b[k + 1])))
            clocks += shd * use.clocks_per_fragment + rej * part.z_cost * len(passes)
        lights.append(lc)
    return FrameCost(part=part, lights=lights, plane_clocks=clocks)


def scene_cost(scene: Scene, precision: str | None = None, planes: int | None = None, part: Part | None = None,
               device: str = "cpu", model: str = "2003") -> FrameCost:
    """Place the planes as the renderer does (its primary rays give the depth buffer) and cost them;
    ``precision`` defaults to the one the scene renders in. A scene whose [render] table has
    fog_scale below 1 or aa above 1 is costed as the renderer makes it: planes at the fog's
    resolution, then the full-screen passes."""
    from ..render import Renderer
    from ..render.resample import split_scenes

    rs = scene.render
    fog_scene = split_scenes(scene, rs.fog_scale, rs.aa)[1] if (rs.fog_scale != 1.0 or rs.aa != 1) else scene
    R = Renderer(fog_scene, device=device)
    try:
        depth, _, _ = R.primary()
        placed = R.place(depth, planes=planes)
        fc = frame_cost(fog_scene, depth.numpy(), placed, precision or rs.precision, part, shadows=R.has_mesh,
                        model=model)
    finally:
        R.close()
    fc.passes = resample_passes(scene.camera.resolution, rs.fog_scale, rs.aa, model, jitter=rs.jitter)
    return fc
