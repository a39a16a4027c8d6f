"""The Renderer: owns one scene's device arrays and renders frames of it.

A frame is the primary rays (the depth buffer, normals, albedo), then per light its shadow map
and its plane kernel (fogvol.render.plane_kernel), then the composite. On a CPU the launches run
at once, in row bands; on a GPU they are recorded once and replayed (fogvol.launch.Replay), and a
frame that repeats the last one runs as one captured graph.
"""

from __future__ import annotations

import time

import numpy as np
import warp as wp

from .. import memory
from ..errors import FieldError, FogvolError
from ..fields import boolean, integer
from ..kcache import load
from ..launch import COMPOSITE_NS, PRIMARY_NS, Bands, Replay, chunked_up_to, default_threads, plane_work, run_ops
from ..light import Uberlight
from ..memo import Memo
from ..options import DEFAULT_OPTIONS, RenderOptions
from ..scene import Scene
from ..shadow import build_shadow_map
from .device import View
from .footprint import Footprints
from .frame import FrameBuffers, FrameKeys, FrameMemo, RendererCounters
from .kernels import add_partials, composite, primary_rays
from .keys import SceneKeys
from .multisample import Guide, Multisample, clear_listed, coherence, list_length, select
from .result import LightStats, RenderResult
from .setup import FrameSettings, LightSetup, SetupContext, make_setup, place_lights, prepare_light
from .split_frame import SplitFrames
from .store import Kept
from .transfer import Staging
from .values import make_split, make_view


class Renderer:
    """Renders frames of one scene (``set_scene`` moves to another state of it).

    ``device``: "cpu" or "cuda:N". ``threads``: CPU threads (default: every core).
    ``reuse_shadow_maps=False`` renders every frame from scratch (shadow maps included), as for a
    light that moves every frame; otherwise a light's shadow map is kept while the light stays
    where it is, and the primary rays' depth, normal and albedo while the camera and meshes do.
    ``options``: how kernels are built and launched (fogvol.RenderOptions).
    """

    def __init__(self, scene: Scene, device: str = "cpu", threads: int | None = None, reuse_shadow_maps: bool = True,
                 options: RenderOptions | None = None):
        self.options = DEFAULT_OPTIONS if options is None else options
        if not isinstance(self.options, RenderOptions):
            raise FogvolError("must be a RenderOptions", field="options", value=options)
        if not isinstance(scene, Scene):
            raise FogvolError("must be a fogvol.Scene", field="scene", value=scene)
        self.scene = scene
        self.reuse_shadow_maps = reuse_shadow_maps
        try:
            self.device = wp.get_device(device)
        except Exception:  # noqa: BLE001 (Warp's own error names no alternatives)
            names = ", ".join(d.alias for d in wp.get_devices())
            raise FogvolError(f"is not a device here ({names})", field="device", value=device) from None
        self.threads = default_threads() if threads is None else integer("threads", threads, 1, 256)
        self.bands = Bands(self.device, self.threads, self.options.min_band_ns)
        self.keys = SceneKeys()
        opt = self.options
        self.replay = self.device.is_cuda if opt.replay is None else opt.replay
        self._replay = Replay(self.device, self.device.is_cuda if opt.graphs is None else opt.graphs)
        self._maps = Kept(8)  # shadow maps by the light placement and shape they were made for
        self._uploads: dict = {}  # textures already on the device
        self._setup_cache = Kept(8)
        self._params = Memo(8)  # LightParams by what they are made of but the shadow map (light_params)
        self._view_cache = None
        self._footprints = Footprints()  # lights' footprints, one CPU launch a frame
        self._staging = (Staging(self.device), Staging(self.device, wp.vec4))  # the placement's (extents, clips)
        self._settings_kept = None  # (key, FrameSettings) of the last frame (see _settings)
        dev = self.device
        self._unused = dict(partial=wp.zeros((1, 1, 1), dtype=wp.vec3, device=dev),
                            table=wp.zeros(1, dtype=wp.vec4i, device=dev), rows=wp.zeros(1, dtype=int, device=dev),
                            pixels=wp.zeros(1, dtype=wp.vec2i, device=dev))
        self._no_counts = wp.zeros((1, 1), dtype=int, device=dev)
        self._buffers: FrameBuffers | None = None  # kept on the replay path, with its recorded launches
        self._memo: FrameMemo | None = None
        self._gbuffer: tuple | None = None  # ((camera key, geometry), (depth, normal, albedo)): the CPU's last
        self._last_setups: list = []
        self._compile_seconds = 0.0
        self.counters = RendererCounters()
        self._split = SplitFrames(self._split_renderer, self._scene_key)  # the Renderers of split frames (aa, fog_scale)
        # False: no composite where no chunked light needs one (its beauty layer is left
        # unwritten): a split frame's surfaces and samples renders, whose beauty combine or
        # resolve makes
        self._composites = True
        self._part = False  # a split frame's part: its owner waits for the device, once per frame
        # a Guide: this Renderer's frames are the samples of an aa frame, lit where the guide
        # asks (fogvol.render.multisample); set by a split frame for its samples render
        self.multisample: Guide | None = None
        self._multisample: Multisample | None = None
        self._build_meshes(scene)

    # -- scene ---------------------------------------------------------------------------------
    @staticmethod
    def _geometry_key(scene: Scene):
        return tuple((m.file, id(m.vertices), id(m.mesh), m.to_world.tobytes(), m.albedo) for m in scene.meshes)

    def _scene_key(self, scene: Scene) -> tuple:
        """What a frame of ``scene`` is made from (see fogvol.render.keys): equal while nothing
        changed, in place or not."""
        return (self.keys(scene.camera), self.keys(scene.render), self.keys(scene.medium),
                tuple(map(self.keys, scene.lights)), self._geometry_key(scene))

    def _build_meshes(self, scene: Scene):
        v, f, alb = scene.geometry()
        memory.check(scene, self.device, len(f))
        self._faces = len(f)
        # uploaded (and the BVH built) when a frame first needs them: a Renderer that makes only
        # split frames hands its meshes to its two internal Renderers and never does
        self._triangles = (v, f, alb)
        self._mesh = self._face_albedo = None
        self._geometry = self._geometry_key(scene)
        self._maps.clear()
        self._gbuffer = None
        self._setup_cache.clear()
        self._params.clear()
        self._replay.clear()

    def _upload_meshes(self):
        v, f, alb = self._triangles
        if self.has_mesh:
            self._mesh = wp.Mesh(points=wp.array(v.astype(np.float32), dtype=wp.vec3, device=self.device),
                                 indices=wp.array(f.ravel(), dtype=int, device=self.device))
            self._face_albedo = wp.array(alb, dtype=wp.vec3, device=self.device)
        else:
            self._face_albedo = wp.zeros(1, dtype=wp.vec3, device=self.device)
        self._triangles = None

    @property
    def has_mesh(self) -> bool:
        return self._faces > 0

    @property
    def mesh(self):
        """The scene's meshes as one Warp mesh on the device (None without meshes)."""
        if self._triangles is not None:
            self._upload_meshes()
        return self._mesh

    @property
    def face_albedo(self):
        """Each triangle's albedo on the device (one unused entry without meshes)."""
        if self._triangles is not None:
            self._upload_meshes()
        return self._face_albedo

    def set_scene(self, scene: Scene):
        """Render another state of the scene (a frame of its animation): the meshes are rebuilt only
        when they changed."""
        if self._geometry_key(scene) != self._geometry:
            self._build_meshes(scene)
        elif scene.camera.resolution != self.scene.camera.resolution:
            memory.check(scene, self.device, self._faces)
        self.scene = scene

    def close(self):
        self._memo = None
        self.bands.close()
        self._split.close()

    @property
    def compile_seconds(self) -> float:
        """Seconds the last frame spent compiling and loading kernels (left out of its seconds)."""
        return self._compile_seconds

    def share_shadow_maps(self, other: "Renderer"):
        """Keep shadow maps in ``other``'s store (a Renderer of the same meshes): a map either
        makes serves both."""
        self._maps = other._maps

    def light_setups(self) -> list:
        """The LightSetup of each of the scene's lights in the last frame (None where not seen)."""
        return list(self._last_setups)

    @property
    def graphs(self) -> bool:
        """Whether repeated frames run as captured graphs (off for good once a capture fails)."""
        return self._replay.graphs

    @property
    def captured_graph(self):
        """The graph the last repeated frame ran as (None: none captured yet for this frame)."""
        return None if self._memo is None else self._memo.graph

    # -- pieces of a frame ---------------------------------------------------------------------
    def _shadow_map(self, light: Uberlight):
        """The light's shadow map, re-rendered only when the light's placement or shape changed
        (the meshes are fixed for a Renderer)."""
        key = (light.to_world.tobytes(), light.type, light.parallelrays, light.shearx, light.sheary,
               light.outer_width, light.outer_height, light.shadow.resolution, light.shadow.slopebias)
        if self.reuse_shadow_maps:
            hit = self._maps.get(key)
            if hit is not None:
                return hit
        sm = build_shadow_map(light, self.mesh, self.device, bands=self.bands)
        self.counters.shadow_maps += 1
        if self.reuse_shadow_maps:
            self._maps.put(key, sm)
            self._maps.trim(keep=len(self.scene.lights))
        return sm

    def view(self, cam_key=None) -> View:
        """The camera's view constants (kept while the camera stays)."""
        cam = self.scene.camera
        cam_key = self.keys(cam) if cam_key is None else cam_key
        if self._view_cache is None or self._view_cache[0] != cam_key:
            self._view_cache = (cam_key, make_view(cam))
        return self._view_cache[1]

    def _launch_rows(self, kernel, rect, make_inputs, block_dim=None, flat=False, bands=None, work=None):
        """``kernel`` over the rows of ``rect`` in the CPU's bands; ``make_inputs(x0, y0, band,
        rows)``: one band's inputs; ``flat``: a one-dimensional launch of the band's pixels;
        ``work``: the launch's estimated ns on one core (Bands.run)."""
        x0, y0, x1, y1 = rect
        w = x1 - x0

        def launch(a, b, band):
            wp.launch(kernel, dim=(b - a) * w if flat else (b - a, w), inputs=make_inputs(x0, y0 + a, band, b - a),
                      device=self.device, block_dim=block_dim)

        self.bands.run(kernel, y1 - y0, launch, bands, work)

    def primary(self, view: View | None = None):
        """Primary rays: the depth buffer, normals and albedo as device arrays."""
        cam = self.scene.camera
        W, H = cam.width, cam.height
        view = self.view() if view is None else view
        depth = wp.empty((H, W), dtype=float, device=self.device)
        normal = wp.empty((H, W), dtype=wp.vec3, device=self.device)
        albedo = wp.empty((H, W), dtype=wp.vec3, device=self.device)
        mesh_id = self.mesh.id if self.has_mesh else wp.uint64(0)
        self.counters.primary_rays += 1
        self._launch_rows(primary_rays, (0, 0, W, H), lambda ox, oy, band, rows: [
            view, ox, oy, mesh_id, int(self.has_mesh), self.face_albedo, depth, normal, albedo], work=W * H * PRIMARY_NS)
        return depth, normal, albedo

    def place(self, depth=None, planes: int | None = None, placement: str | None = None, rows: bool = False) -> list:
        """A Placement (footprint, planes, and with ``rows`` each row's plane bound) of each of the
        scene's lights, against ``depth`` (a device depth buffer; default: the primary rays')."""
        fs = self._settings(planes=planes, placement=placement)
        depth = self.primary()[0] if depth is None else depth
        return place_lights(self.scene.lights, self.scene.camera, self.view(), depth, fs.planes, fs.placement,
                            self.device, rows_up_to=1 << 62 if rows else None, footprints=self._footprints,
                            staging=self._staging)

    def _settings(self, stats=False, full=False, **given) -> FrameSettings:
        """The frame's settings: the scene's [render] table overridden by render()'s arguments
        ``given`` (None: the table's), which are validated exactly as the table is; kept for the
        last table and arguments (by key, type and value), so a sequence's frames validate once."""
        given = {k: v for k, v in given.items() if v is not None}
        try:
            key = (self.keys(self.scene.render), tuple((k, type(v), v) for k, v in given.items()),
                   type(stats), stats, type(full), full)
            if self._settings_kept is not None and self._settings_kept[0] == key:
                return self._settings_kept[1]
        except TypeError:  # an argument that does not hash: validated, and refused, below
            key = None
        fs = self._validated_settings(stats, full, given)
        self._settings_kept = (key, fs) if key is not None else None
        return fs

    def _validated_settings(self, stats, full, given: dict) -> FrameSettings:
        try:
            rs = self.scene.render.replace(**given)
            stats, full = boolean("stats", stats), boolean("full", full)
        except FieldError as e:
            raise FogvolError(e.reason, field=f"Renderer.render({e.field})", value=e.value) from None
        return FrameSettings(planes=rs.planes, precision=rs.precision, rounding=rs.rounding, jitter=rs.jitter,
                             placement=rs.placement, exact_slabs=rs.exact_slabs, shadow_samples=rs.shadow_samples,
                             fog_scale=rs.fog_scale, aa=rs.aa, stats=stats, full=full)

    def _setups(self, depth, fs: FrameSettings, keys: FrameKeys, before_place=None, after_place=None) -> list:
        """A LightSetup per light (None where it is not seen), kept while the light, camera, medium
        and settings stay the same, so a repeated frame spends its host time on launches only.
        Where some are made anew: ``before_place()`` before the depth buffer is read for their
        planes, and ``after_place(kept, new)`` with the kept lights' setups by index and new lights'
        indices: once the placement's read-back is queued (the new lights whose volume is in view)
        and once they are placed (those that are seen)."""
        sc = self.scene
        full_keys = [(lk, keys.camera, keys.medium, self._geometry, fs) for lk in keys.lights]
        if not self.reuse_shadow_maps:  # nothing carries over between frames
            self._setup_cache.clear()
        missing = [i for i, k in enumerate(full_keys) if k not in self._setup_cache]
        if missing:
            if before_place is not None:
                before_place()  # the depth buffer is read for the planes' far end
            kept = {i: self._setup_cache.get(k) for i, k in enumerate(full_keys) if i not in missing}
            ctx = SetupContext(cam=sc.camera, medium=sc.medium, device=self.device, options=self.options,
                               has_mesh=self.has_mesh, bands=self.bands, uploads=self._uploads,
                               unused=self._unused, keys=self.keys, params=self._params)
            prepared = {}

            def before_wait(fps):  # while the placement's depth read-back is on its way
                visible = {i for i, fp in zip(missing, fps) if fp.visible}
                if after_place is not None:
                    after_place(kept, visible)
                for i in sorted(visible):
                    light = sc.lights[i]
                    sm = self._shadow_map(light) if self.has_mesh and light.shadow.enabled else None
                    prepared[i] = prepare_light(light, ctx, fs, sm)

            placed = place_lights([sc.lights[i] for i in missing], sc.camera, self.view(keys.camera), depth,
                                  fs.planes, fs.placement, self.device,
                                  rows_up_to=chunked_up_to(self.options, self.device), footprints=self._footprints,
                                  staging=self._staging, between=before_wait)
            self._compile_seconds += self._footprints.compile_seconds
            if after_place is not None:
                after_place(kept, {i for i, p in zip(missing, placed) if p.planes is not None})
            for i, p in zip(missing, placed):
                setup = None
                if p.planes is not None:
                    setup = make_setup(sc.lights[i], p, ctx, fs, prepared[i])
                    self.counters.lights_set_up += 1
                    bd = self.options.cuda_block_dim if self.device.is_cuda else None
                    self._compile_seconds += load(setup.kernel, self.device, bd, setup.features.describe())
                self._setup_cache.put(full_keys[i], setup)
        setups = [self._setup_cache.get(k) for k in full_keys]
        self._setup_cache.trim(keep=len(full_keys))
        return setups

    def _light_inputs(self, setup: LightSetup, view: View, buf: FrameBuffers, counts, listed: Multisample = None):
        """make_inputs for a light's plane launch (see _launch_rows); ``listed``: a surfaces-only
        light's launch over the listed pixels' samples (ox: the first listed pixel)."""
        x0, y0, x1, y1 = setup.rect
        samples, pixels = (0, self._unused["pixels"]) if listed is None else (listed.n, listed.pixels)

        def inputs(ox=x0, oy=y0, band=0, rows=y1 - y0):
            return [view, ox, oy, band, setup.frame, setup.params, buf.depth, buf.normal, buf.albedo, buf.fog,
                    buf.surf, buf.fill, buf.shaded, counts, setup.bounds, setup.partial, setup.table,
                    make_split(x1 - x0, rows), samples, pixels]

        return inputs

    def _sums_inputs(self, setup: LightSetup, buf: FrameBuffers):
        x0, y0 = setup.rect[:2]
        return lambda: [setup.partial, setup.row_chunks, x0, y0, buf.fog]

    def _composite_inputs(self, view: View, buf: FrameBuffers, folded: LightSetup | None):
        """make_inputs of the composite; ``folded``: the frame's last light when it is chunked,
        whose chunks the composite sums (a small light's cost on a GPU is mostly fixed: this saves
        it a launch)."""
        rs, sigma_t = self.scene.render, float(self.scene.medium.sigma_t)

        def inputs(ox=0, oy=0, band=0, rows=0):  # (made when a launch is recorded, not every frame)
            fold = [self._unused["partial"], self._unused["rows"], wp.vec4i(0)]
            if folded is not None:
                fx0, fy0, fx1, fy1 = folded.rect
                fold = [folded.partial, folded.row_chunks, wp.vec4i(fx0, fy0, fx1 - fx0, fy1 - fy0)]
            return [view, ox, oy, wp.vec3(*rs.background), sigma_t, buf.fog, buf.surf, buf.depth, buf.beauty] + fold

        return inputs

    @staticmethod
    def _folded(setups: list) -> int | None:
        # the last light's chunks are summed by the composite launch (the fog's sums keep their
        # order); by index: two equal lights share one setup, and its partial sums' buffer
        seen = [i for i, s in enumerate(setups) if s is not None]
        return seen[-1] if seen and setups[seen[-1]].n_chunks > 1 else None

    def _counts(self, fs: FrameSettings):
        # the per-plane counters are written only by the stats variant, one row per CPU band
        if fs.stats:
            return wp.zeros((self.bands.count, 2 * fs.planes + 2), dtype=int, device=self.device)
        return self._no_counts

    @staticmethod
    def _light_stats(setup: LightSetup, fs: FrameSettings) -> LightStats:
        ps = setup.planes
        return LightStats(features=setup.features.describe(), planes=fs.planes, placement=ps.kind,
                          plane_bounds=ps.bounds, rect=setup.rect)

    @staticmethod
    def _read_counts(pending: list, planes: int):
        for st, counts in pending:  # read once every light has been launched
            c = counts.numpy().sum(axis=0)
            st.per_plane_rasterized = np.cumsum(c[:planes + 1])[:planes]
            st.per_plane_shaded = np.cumsum(c[planes + 1:])[:planes]
            st.fragments_rasterized = int(st.per_plane_rasterized.sum())
            st.fragments_shaded = int(st.per_plane_shaded.sum())

    # -- one frame -----------------------------------------------------------------------------
    def render(self, planes: int | None = None, precision: str | None = None, rounding: str | None = None,
               jitter: bool | None = None, placement: str | None = None, exact_slabs: bool | None = None,
               shadow_samples: int | None = None, fog_scale: float | None = None, aa: int | None = None,
               stats: bool = False, full: bool = False, to_host: bool = True, wait: bool = True) -> RenderResult:
        """Render one frame. The arguments override the scene's [render] table (None: the table's)
        and are checked as it is; ``fog_scale`` below 1 or ``aa`` above 1 make the frame from two
        Renderers kept by this one (fogvol.render.resample). ``stats`` adds per-plane fragment
        counters (a kernel variant); ``full`` forces every light through the kernel with all
        features compiled in; ``to_host=False`` leaves the layers on the device (as wp arrays), the
        frame finished; on a GPU they are the Renderer's own buffers, overwritten by its next frame,
        and on either device the depth layer is the one the next frames reuse while the camera and
        meshes stay (a split frame's layers are its own). ``wait=False`` (with ``to_host=False``)
        returns once the frame's work is queued on a GPU, without waiting for it: work queued
        after it on the device's stream (a copy of its layers) sees the finished frame, and the
        host sets up the next frame while the device renders this one; ``seconds`` is then the
        host's time. (A CPU's kernels run as they are launched: there it changes nothing.)"""
        t0 = time.perf_counter()
        try:
            to_host, wait = boolean("to_host", to_host), boolean("wait", wait)
            if to_host and not wait:
                raise FieldError("wait", wait, "needs to_host=False (the host's arrays wait for the frame)")
        except FieldError as e:
            raise FogvolError(e.reason, field=f"Renderer.render({e.field})", value=e.value) from None
        self._compile_seconds = 0.0
        result = self._render_frame(t0, to_host, stats=stats, full=full, planes=planes, precision=precision,
                                    rounding=rounding, jitter=jitter, placement=placement, exact_slabs=exact_slabs,
                                    shadow_samples=shadow_samples, fog_scale=fog_scale, aa=aa)
        if not to_host and wait and not self._part:
            wp.synchronize_device(self.device)
            result.seconds = time.perf_counter() - t0 - self._compile_seconds
        return result

    def _render_frame(self, t0, to_host: bool, stats: bool, full: bool, **overrides) -> RenderResult:
        fs = self._settings(stats, full, **overrides)
        if fs.fog_scale != 1.0 or fs.aa != 1:
            return self._render_split(t0, fs, to_host)
        sc = self.scene
        keys = FrameKeys(camera=self.keys(sc.camera), medium=self.keys(sc.medium),
                         lights=tuple(map(self.keys, sc.lights)))
        view = self.view(keys.camera)
        self.counters.frames += 1
        if self.replay and self.bands.pool is None and not fs.stats:
            return self._render_replayed(t0, fs, keys, view, to_host)
        return self._render_direct(t0, fs, keys, view, to_host)

    def _render_direct(self, t0, fs: FrameSettings, keys: FrameKeys, view: View, to_host: bool) -> RenderResult:
        """Every launch at once, planes and composite in row bands (the CPU's path)."""
        cam = self.scene.camera
        seen_by = (keys.camera, self._geometry)
        g = self._gbuffer
        if not (self.reuse_shadow_maps and g is not None and g[0] == seen_by):
            g = (seen_by, self.primary(view))
            self._gbuffer = g if self.reuse_shadow_maps else None
        # a frame of samples lit adaptively writes only its listed samples, which it clears
        guided = self.multisample is not None
        buf = FrameBuffers.new(cam.width, cam.height, self.device, gbuffer=g[1], cleared=not guided)
        setups = self._last_setups = self._setups(buf.depth, fs, keys)
        last = self._folded(setups)
        ms = self._multisample_for(setups)
        if ms is None and guided:
            buf.layers.zero_()
            buf.counters.zero_()
        if ms is None:
            light_stats, pending = self._launch_lights(setups, view, buf, fs, last)
        else:
            light_stats, pending = self._launch_listed(ms, setups, view, buf, fs, g), []
        if fs.stats:
            self._read_counts(pending, fs.planes)
        # one band per thread: every pixel costs alike, and each launch's Python side (~0.15 ms,
        # under the GIL) would otherwise be a good part of the work
        folded = setups[last] if last is not None else None
        if self._composites or folded is not None:
            self._launch_rows(composite, (0, 0, cam.width, cam.height), self._composite_inputs(view, buf, folded),
                              bands=self.threads, work=cam.width * cam.height * COMPOSITE_NS)
        depth_kept = self._gbuffer is not None  # the depth buffer is kept for the next frame
        return self._result(t0, buf.outputs(), to_host, fs, light_stats,
                            kept=(False, False, False, depth_kept, False, False))

    def _launch_lights(self, setups: list, view: View, buf: FrameBuffers, fs: FrameSettings, last) -> tuple:
        """Each seen light's launches into ``buf`` (the direct path); (LightStats, pending counts)."""
        light_stats, pending = [], []
        bd = self.options.cuda_block_dim if self.device.is_cuda else None
        for i, setup in enumerate(setups):
            if setup is None:
                continue
            counts = self._counts(fs)
            inputs = self._light_inputs(setup, view, buf, counts)
            x0, y0, x1, y1 = setup.rect
            if setup.n_chunks > 1:
                wp.launch(setup.kernel, dim=setup.launch_rows * (x1 - x0), inputs=inputs(), device=self.device,
                          block_dim=bd)
                if i != last:
                    wp.launch(add_partials, dim=(y1 - y0, x1 - x0), inputs=self._sums_inputs(setup, buf)(),
                              device=self.device)
            else:
                self._launch_rows(setup.kernel, setup.rect, inputs, block_dim=bd, flat=True,
                                  work=plane_work((x1 - x0) * (y1 - y0), setup.planes.count))
            light_stats.append(self._light_stats(setup, fs))
            pending.append((light_stats[-1], counts))
        return light_stats, pending

    def _launch_listed(self, ms: Multisample, setups: list, view: View, buf: FrameBuffers, fs: FrameSettings,
                       gbuffer) -> list:
        """The surfaces-only lights of an adaptively lit frame on the samples of the pixels the
        guide lists (fogvol.render.multisample; the direct path); their LightStats."""
        guide = self.multisample
        h, w = ms.base.shape
        if ms.stale(gbuffer, guide.depth):
            self._launch_rows(coherence, (0, 0, w, h), lambda ox, oy, band, rows: [oy] + ms.coherence_inputs(
                view, buf.depth, buf.normal, buf.albedo, guide))
        ms.counters.zero_()
        ran = []

        def listing(a, b, band):
            ran.append((a, band))
            wp.launch(select, dim=(b - a, w), inputs=[a] + ms.select_inputs(band, guide), device=self.device)

        # (few bands: a launch's Python side is much of so little work)
        self.bands.run(select, h, listing, self.threads)
        ms.join(ran)
        self.bands.run(clear_listed, ms.length, lambda a, b, band: wp.launch(
            clear_listed, dim=b - a, inputs=[a, ms.n, ms.pixels, buf.surf], device=self.device), self.threads)
        nn = ms.n * ms.n
        light_stats = []
        for setup in setups:
            if setup is None:
                continue
            inputs = self._light_inputs(setup, view, buf, self._no_counts, listed=ms)
            self.bands.run(setup.kernel, ms.length, lambda a, b, band, inputs=inputs, kernel=setup.kernel: wp.launch(
                kernel, dim=(b - a) * nn, inputs=inputs(a, 0, band), device=self.device), 2 * self.threads)
            light_stats.append(self._light_stats(setup, fs))
        return light_stats

    def _multisample_for(self, setups: list) -> Multisample | None:
        """The state of this frame's samples where it is lit adaptively (fogvol.render.multisample),
        or None where every sample is lit: no guide, or a frame with fog (only surfaces are
        refined)."""
        guide = self.multisample
        if guide is None or any(s is not None and s.frame.fog != 0 for s in setups):
            return None
        W, H = self.scene.camera.resolution
        if self._multisample is None or not self._multisample.fits(guide.n, W, H):
            self._multisample = Multisample.new(guide.n, W, H, self.bands.count, self.device)
        return self._multisample

    @property
    def multisampled(self) -> Multisample | None:
        """The last adaptively lit frame's state (None before one)."""
        return self._multisample

    def _render_replayed(self, t0, fs: FrameSettings, keys: FrameKeys, view: View, to_host: bool) -> RenderResult:
        """Recorded launches, replayed (the GPU's path); a frame that repeats the last one reruns
        them as a captured graph, with no per-light host work."""
        sc = self.scene
        memo_key = None
        if self.reuse_shadow_maps:
            memo_key = (keys, self.keys(sc.render), self._geometry, fs)
            m = self._memo
            if m is not None and m.key == memo_key and m.buffers is self._buffers:
                graph = self._replay.rerun(m.ops, m.graph)
                self.counters.graphs_captured += graph is not None and m.graph is None
                m.graph = graph
                return self._result(t0, m.buffers.outputs(), to_host, fs, [st.copy() for st in m.light_stats])
        self._memo = None  # its launches may be updated in place for this frame (Replay.record)
        b = self._frame_buffers(sc.camera.width, sc.camera.height)
        ops = [b.layers, b.counters]
        # The primary rays depend on the camera and the meshes only: a frame that changes neither
        # (a light's animation, a static scene) keeps the last frame's depth, normal and albedo.
        seen_by = (keys.camera, self._geometry)
        traced = not (self.reuse_shadow_maps and b.seen_by == seen_by)
        if traced:  # ops[0]
            self.counters.primary_rays += 1
            mesh_id = self.mesh.id if self.has_mesh else wp.uint64(0)
            ops.insert(0, self._replay.record("primary", (view, self.mesh), primary_rays, b.depth.shape, lambda: [
                view, 0, 0, mesh_id, int(self.has_mesh), self.face_albedo, b.depth, b.normal, b.albedo]))
            b.seen_by = seen_by if self.reuse_shadow_maps else None
        flushed = []

        def flush():  # a light's new setup reads the depth buffer: the ops so far run first
            run_ops(ops)
            ops.clear()
            flushed.append(True)  # the ops are no longer the whole frame's

        early: set = set()
        summed: set = set()  # the early lights whose chunks' sums ran (the composite must not fold them)

        def launch_kept(kept: dict, seen_new: set):
            # the kept lights' planes run while the new lights are set up, where that keeps the
            # order in which the lights add to the fog (two terms add the same either way). Before
            # the placement ``seen_new`` holds every new light whose volume is in view, of which
            # those seen are a part: a light launched then keeps the order for any of them, and
            # one that may prove the last has its sums run (see summed)
            if self.multisample is not None:
                return
            seen = sorted({i for i, st in kept.items() if st is not None} | seen_new)
            first_new = min(seen_new, default=len(self.scene.lights))
            for i in seen:
                if i in kept and i not in early and (len(seen) <= 2 or i < first_new):
                    run_ops(self._light_ops(i, kept[i], view, b, seen[-1]))
                    early.add(i)
                    if kept[i].n_chunks > 1 and i != seen[-1]:
                        summed.add(i)
                    self.counters.kept_lights_early += 1

        setups = self._last_setups = self._setups(b.depth, fs, keys, before_place=flush, after_place=launch_kept)
        last = self._folded(setups)
        if last in summed:
            last = None
        ms = self._multisample_for(setups)
        if ms is None:
            light_stats = self._record_lights(setups, view, b, fs, last, ops, early)
        else:
            light_stats = self._record_listed(ms, setups, view, b, fs, traced, ops)
        folded = setups[last] if last is not None else None
        if self._composites or folded is not None:
            name = ("composite", tuple(sc.render.background), float(sc.medium.sigma_t))
            ops.append(self._replay.record(name, (view, b, folded), composite, b.depth.shape,
                                           self._composite_inputs(view, b, folded)))
        run_ops(ops)
        # (a replay needs no primary rays: the same camera and meshes; without a flush the ops are
        # the whole frame's, so a traced frame's first op is its primary launch)
        if memo_key is not None and not flushed:
            self._memo = FrameMemo(memo_key, b, ops[1:] if traced else ops, light_stats, setups)
        else:
            self._memo = None
        return self._result(t0, b.outputs(), to_host, fs, light_stats)

    def _record_lights(self, setups: list, view: View, b: FrameBuffers, fs: FrameSettings, last, ops: list,
                       launched: set = frozenset()) -> list:
        """Each seen light's launches into ``b`` appended to ``ops`` (the replay path), but for the
        lights already ``launched`` this frame; their LightStats."""
        light_stats = []
        for i, setup in enumerate(setups):
            if setup is None:
                continue
            if i not in launched:
                ops += self._light_ops(i, setup, view, b, last)
            light_stats.append(self._light_stats(setup, fs))
        return light_stats

    def _light_ops(self, i: int, setup: LightSetup, view: View, b: FrameBuffers, last) -> list:
        """Light ``i``'s recorded launches into ``b``: its planes, and the sum of its chunks unless
        it is the frame's ``last`` light, whose chunks the composite sums (see _folded)."""
        x0, y0, x1, y1 = setup.rect
        ops = [self._replay.record(("light", i), (view, setup, b), setup.kernel, setup.launch_rows * (x1 - x0),
                                   self._light_inputs(setup, view, b, self._no_counts),
                                   block_dim=self.options.cuda_block_dim if self.device.is_cuda else None)]
        if setup.n_chunks > 1 and i != last:
            ops.append(self._replay.record(("sums", i), (setup, b), add_partials, (y1 - y0, x1 - x0),
                                           self._sums_inputs(setup, b)))
        return ops

    def _record_listed(self, ms: Multisample, setups: list, view: View, b: FrameBuffers, fs: FrameSettings,
                       traced: bool, ops: list) -> list:
        """_launch_listed on the replay path: the list made in one launch, and each light launched
        over every pixel's samples, those past the list's end returning at once."""
        rec, guide = self._replay.record, self.multisample
        shape = ms.base.shape
        ms.length = None
        if ms.stale(b, guide.depth) or traced:
            ops.append(rec("coherence", (view, b, ms, guide.depth), coherence, shape,
                           lambda: [0] + ms.coherence_inputs(view, b.depth, b.normal, b.albedo, guide)))
        ops.append(ms.counters)
        ops.append(rec("select", (ms, guide.surface), select, shape, lambda: [0] + ms.select_inputs(0, guide)))
        ops.append(rec("list length", (ms,), list_length, 1, lambda: [ms.counters, ms.pixels]))
        light_stats = []
        for i, setup in enumerate(setups):
            if setup is None:
                continue
            inputs = self._light_inputs(setup, view, b, self._no_counts, listed=ms)
            ops.append(rec(("listed light", i), (view, setup, b, ms), setup.kernel, ms.capacity * ms.n * ms.n,
                           lambda inputs=inputs: inputs(0, 0, 0)))
            light_stats.append(self._light_stats(setup, fs))
        return light_stats

    def _render_split(self, t0, fs: FrameSettings, to_host: bool) -> RenderResult:
        """A frame whose fog is shaded at fs.fog_scale of the output resolution and whose surfaces
        at fs.aa x fs.aa samples per pixel (fogvol.render.split_frame)."""
        out, light_stats = self._split.render(self.scene, fs, self.device, self.bands)
        self._compile_seconds += self._split.compile_seconds
        layers = (out.beauty, out.fog, out.surface, out.depth, out.fill, out.shaded)
        return self._result(t0, layers, to_host, fs, light_stats, kept=False)

    def _split_renderer(self, scene: Scene, composites: bool) -> "Renderer":
        r = Renderer(scene, device=self.device.alias, threads=self.threads, reuse_shadow_maps=self.reuse_shadow_maps,
                     options=self.options)
        r._composites = composites
        r._part = True
        return r

    def _frame_buffers(self, W: int, H: int) -> FrameBuffers:
        """The replay path's frame buffers, kept between frames (and the launches that write them)."""
        b = self._buffers
        if b is None or b.depth.shape != (H, W):
            b = self._buffers = FrameBuffers.new(W, H, self.device)
            self._replay.clear()
        return b

    def _result(self, t0, layers: tuple, to_host: bool, fs: FrameSettings, light_stats, kept=True) -> RenderResult:
        """The frame's result from its layers (beauty, fog, surface, depth, fill, shaded); ``kept``
        (for all layers, or a tuple of one per layer): they are the Renderer's own buffers, which
        its later frames overwrite or reuse. Compiling kernels is not counted in ``seconds``."""
        if to_host:
            # a CPU array's numpy() is a view: kept buffers are copied out
            keep = kept if isinstance(kept, tuple) else (kept,) * len(layers)
            arrays = [a.numpy().copy() if k and self.device.is_cpu else a.numpy() for a, k in zip(layers, keep)]
        else:
            arrays = list(layers)  # render() waits for them unless asked not to
        seconds = time.perf_counter() - t0 - self._compile_seconds
        return RenderResult(*arrays, seconds=seconds, planes=fs.planes, precision=fs.precision, lights=light_stats)


def render(scene: Scene, device: str = "cpu", options: RenderOptions | None = None, **kwargs) -> RenderResult:
    """One frame of ``scene`` (a Renderer made for it and closed); ``kwargs``: Renderer.render's."""
    r = Renderer(scene, device=device, options=options)
    try:
        return r.render(**kwargs)
    finally:
        r.close()
