"""A light's set-up for one frame: where it is on screen and in depth, its sampling planes, its
feature set and constants, its frame struct, its kernel and how its planes are split over
threads. Made on the host once and kept while the light, the camera and the settings stay."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import planes as PL
from ..launch import Bands, Chunks, chunks_for, planes_in
from ..light import Uberlight
from ..options import RenderOptions
from ..structs import copy_struct
from ..uberlight import Features, LightParams, features_of, light_constants, to_params
from ..uberlight.host import NO_SHADOW
from ..uberlight.params import set_shadow
from .device import LightFrame, View
from .footprint import Footprints
from .kernels import SPAN, rect_extent, rect_max
from .plane_kernel import plane_kernel
from .transfer import Staging
from .values import light_frame


@dataclass(frozen=True)
class FrameSettings:
    """The settings one frame is rendered with (the scene's [render] table, overridden by the
    arguments of Renderer.render and validated as the table is)."""

    planes: int
    precision: str
    rounding: str
    jitter: bool
    placement: str
    exact_slabs: bool = True
    shadow_samples: int = 1
    fog_scale: float = 1.0
    aa: int = 1
    stats: bool = False
    full: bool = False


@dataclass(frozen=True)
class Placement:
    """A light's footprint and planes (None when nothing of it is seen); ``rows``: per row of its
    scissor, an upper bound of a pixel's planes there (for the chunks), or None."""

    footprint: PL.LightFootprint
    planes: PL.PlaneSet | None
    rows: np.ndarray | None = None


@dataclass(eq=False)
class LightSetup:
    """Everything a light's launch needs that does not change while it stays."""

    footprint: PL.LightFootprint
    planes: PL.PlaneSet
    features: Features
    params: LightParams
    frame: LightFrame
    kernel: object
    bounds: wp.array  # the planes' slab bounds, the last one repeated (see slab_start)
    chunks: Chunks | None  # None: one thread per pixel
    partial: wp.array  # (chunks, rows, cols): the chunks' sums, when chunked
    table: wp.array  # Chunks.table on the device
    row_chunks: wp.array  # Chunks.per_row on the device

    @property
    def rect(self) -> tuple:
        return self.footprint.rect

    @property
    def n_chunks(self) -> int:
        return 1 if self.chunks is None else self.chunks.most

    @property
    def launch_rows(self) -> int:
        x0, y0, x1, y1 = self.rect
        return len(self.chunks.table) if self.n_chunks > 1 else y1 - y0


def place_lights(lights: list, cam, view: View, depth: wp.array, planes: int, placement: str, device,
                 rows_up_to: int | None = None, footprints: Footprints | None = None, staging: tuple | None = None,
                 between=None) -> list:
    """A Placement per light: its planes through its volume inside the camera frustum and in front
    of the farthest surface seen inside its scissor; for a light whose scissor has at most
    ``rows_up_to`` pixels, each row's plane bound from the span of its pixels' clipped rays (the
    split of its planes over threads is made from them). One depth pass per light, one read-back
    for all. ``footprints``: the caller's kept Footprints (fogvol.render.footprint); ``staging``:
    its kept (extents, clips) Staging; ``between(footprints)``: called once the depth passes and
    their read-back are queued, before the host waits for them (the Renderer launches the lights
    it keeps there and queues the new lights' shadow maps: the read-back waits for none of them,
    and they do not wait for the placement)."""
    fps = (footprints or Footprints())(lights, cam)
    ext_st, clip_st = staging or (Staging(wp.get_device(device)), Staging(wp.get_device(device), wp.vec4))
    rows = [rows_up_to is not None and fp.visible and fp.pixels <= rows_up_to for fp in fps]
    n = max(len(lights), 1)
    at = [n] * (len(lights) + 1)  # where each light's rows begin in ext
    for i, fp in enumerate(fps):
        at[i + 1] = at[i] + (2 * (fp.rect[3] - fp.rect[1]) if rows[i] else 0)
    ext = ext_st.reserve(at[-1])
    ext[:n] = 0.0
    for i, fp in enumerate(fps):
        h = (at[i + 1] - at[i]) // 2
        ext[at[i]:at[i] + h], ext[at[i] + h:at[i + 1]] = np.inf, -np.inf
    ext_st.upload(at[-1])
    clips = None
    if any(rows):
        clip_st.reserve(6 * len(fps))[:] = np.concatenate([fp.halfspaces for fp in fps])
        clip_st.upload(6 * len(fps))
        clips = clip_st.dev
    for i, fp in enumerate(fps):
        if fp.visible:
            x0, y0, x1, y1 = fp.rect
            dim = (y1 - y0, -(-(x1 - x0) // SPAN))
            if rows[i]:
                wp.launch(rect_extent, dim=dim, inputs=[view, depth, x0, y0, x1, i, clips, at[i], y1 - y0,
                                                        ext_st.dev], device=device)
            else:
                wp.launch(rect_max, dim=dim, inputs=[depth, x0, y0, x1, i, ext_st.dev], device=device)
    ext_st.download(at[-1])
    if between is not None:
        between(fps)
    ext_st.wait()
    out = []
    for i, (light, fp) in enumerate(zip(lights, fps)):
        if not fp.visible:
            out.append(Placement(fp, None))
            continue
        kind = PL.placement_for(light, placement)
        focus = PL.view_depth(light.to_world[:3, 3], cam) if kind == "equiangular" else 0.0
        ps = PL.place_planes(fp, planes, float(ext[i]), kind, focus)
        est = None
        if rows[i] and ps is not None:
            h = (at[i + 1] - at[i]) // 2
            # (a light that lights surfaces only has no planes to split)
            est = (planes_in(ps.bounds, ext[at[i]:at[i] + h], ext[at[i] + h:at[i + 1]]) if light.volumetric
                   else np.zeros(h, int))
        out.append(Placement(fp, ps, est))
    return out


@dataclass
class SetupContext:
    """What a light's set-up takes from its Renderer."""

    cam: object
    medium: object
    device: object
    options: RenderOptions
    has_mesh: bool
    bands: Bands  # a CPU's row bands (the shadow map's bounds are made in them)
    uploads: dict  # textures already on the device
    unused: dict  # the kept 1-element arrays of an unchunked light (partial, table, row_chunks)
    keys: object = None  # the Renderer's SceneKeys (with params: see light_params)
    params: object = None  # a Memo of LightParams by what they are made of but the shadow map


def inverse_square(light: Uberlight) -> bool:
    """Whether the light's fog falls off as the inverse square of the distance to a point: an
    omni light or a spot, not parallel rays, with falloff 2 beyond a falloffdist > 0."""
    return (light.volumetric and not light.parallelrays and light.falloff == 2.0 and light.falloffdist > 0.0)


def light_params(light: Uberlight, F: Features, sm, ctx: SetupContext) -> LightParams:
    """to_params of the light's constants. A light that only moved has the same ones but for its
    shadow map's texels (and a blocker's place in its space, so a light with blockers is made
    anew): its params are then a copy of those kept for its shape, with the new map set
    (fogvol.structs)."""
    if ctx.params is None or light.blockers:
        return to_params(light, light_constants(light, F, sm), ctx.device, ctx.uploads)
    geometry = None if sm is None else (sm.mapping, sm.slope, sm.offset, sm.resolution, sm.device_depth.shape,
                                        sm.depth is None)
    # (the cookie is in the light's key by its path or array, as in the set-up's own key)
    key = (ctx.keys.unplaced(light), F, geometry, str(ctx.device))

    def without_map():  # kept params hold no shadow map: the maps' store alone bounds them
        p = to_params(light, light_constants(light, F, sm), ctx.device, ctx.uploads)
        set_shadow(p, NO_SHADOW, None, ctx.device, ctx.uploads)
        return p

    lp = copy_struct(ctx.params.get(key, without_map))
    if sm is not None:
        bounds = sm.bounds(F.bounds_block) if F.footprint_bounds else None
        set_shadow(lp, sm.device_depth if sm.depth is None else sm.depth, bounds, ctx.device, ctx.uploads)
    return lp


@dataclass(frozen=True)
class Prepared:
    """What a light's set-up takes besides its placement (prepare_light)."""

    features: Features
    params: LightParams
    shadow_map: object  # fogvol.shadow.ShadowMapData or None


def prepare_light(light: Uberlight, ctx: SetupContext, fs: FrameSettings, shadow_map) -> Prepared:
    """A light's feature set and params, and its shadow map's bounds queued: none of them
    depends on where its planes go, so a GPU frame makes them while it waits for the placement's
    depth read-back. ``shadow_map``: the light's, or None."""
    options = ctx.options
    F = features_of(light, fs.precision, fs.rounding, shadow=ctx.has_mesh, full=fs.full,
                    cpu=options.cpu_variant(ctx.device), options=options)
    if shadow_map is not None and F.footprint_bounds:
        shadow_map.bounds(F.bounds_block, ctx.bands)  # kept with the map; light_constants reads it
    return Prepared(features=F, params=light_params(light, F, shadow_map, ctx), shadow_map=shadow_map)


def make_setup(light: Uberlight, placed: Placement, ctx: SetupContext, fs: FrameSettings,
               prepared: Prepared) -> LightSetup:
    """The set-up of a seen light (``placed.planes`` is not None), from prepare_light's part."""
    dev, options = ctx.device, ctx.options
    F, lp, shadow_map = prepared.features, prepared.params, prepared.shadow_map
    fp, ps = placed.footprint, placed.planes
    fr = light_frame(light, ctx.cam, fp, ps, ctx.medium, fs.precision, fs.rounding, shadow_map, fs.jitter,
                     options.reach_margin)
    x0, y0, x1, y1 = fp.rect
    chunks = chunks_for(options, dev, x1 - x0, placed.rows, fs.planes) if placed.rows is not None and \
        light.volumetric else None
    n_chunks = 1 if chunks is None else chunks.most
    kernel = plane_kernel(F, hg=(ctx.medium.g != 0.0) or fs.full, stats=fs.stats, equi=ps.kind == "equiangular",
                          chunked=n_chunks > 1, options=options, radial=fs.exact_slabs and inverse_square(light),
                          shadow_samples=fs.shadow_samples, surfaces_only=not light.volumetric)
    b = ps.bounds
    b = np.append(b, b[-1])  # the last slab ends at the last bound for any offset (see slab_start)
    bounds = wp.array(b.astype(np.float32), dtype=float, device=dev)
    partial, table, row_chunks = ctx.unused["partial"], ctx.unused["table"], ctx.unused["rows"]
    if n_chunks > 1:
        partial = wp.empty((n_chunks, y1 - y0, x1 - x0), dtype=wp.vec3, device=dev)
        table = wp.array(chunks.table, dtype=wp.vec4i, device=dev)
        row_chunks = wp.array(chunks.per_row, dtype=int, device=dev)
    return LightSetup(footprint=fp, planes=ps, features=F, params=lp, frame=fr, kernel=kernel, bounds=bounds,
                      chunks=chunks if n_chunks > 1 else None, partial=partial, table=table, row_chunks=row_chunks)
