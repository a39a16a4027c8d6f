"""A split frame: fog shaded at fog_scale of the output's resolution, surfaces at aa x aa samples
per pixel, made by internal Renderers (by part):

* "lit": with the fog at the output's resolution (aa alone), the plain frame;
* "surface" and "fog": with fog_scale below 1, the surfaces at the output's resolution (every
  light surfaces-only, no beauty) and the fog at its own, with black meshes (they cut the planes
  and cast shadows, but no surface is lit), which ``combine`` (fogvol.render.resample) upsamples,
  composites and resolves into the frame;
* "samples": with aa above 1, the surfaces at aa x aa samples per pixel, lit where the frame made
  so far asks (adaptive multisampling, fogvol.render.multisample), whose listed pixels ``resolve``
  then makes from their samples.

The Renderers share their shadow maps.
"""

from __future__ import annotations

from ..errors import FieldError, FogvolError
from .multisample import Guide, Multisample, resolve
from .resample import combine, fog_scene, plain_settings, surfaces_scene
from .setup import FrameSettings


class SplitFrames:
    """The Renderers of a scene's split frames, kept between frames. ``make_renderer(scene,
    composites)`` makes one (fogvol.render.Renderer, with the owner's device and options);
    ``scene_key(scene)``: a key that is the same while nothing the frame is made from changes (in
    place or not)."""

    def __init__(self, make_renderer, scene_key):
        self._make = make_renderer
        self._scene_key = scene_key
        self.renderers: dict = {}  # by part: "lit", "surface", "fog", "samples"
        self._last = None  # (the scene's key, fog_scale, aa, the parts' scenes)

    def close(self):
        for r in self.renderers.values():
            r.close()
        self.renderers.clear()

    @property
    def compile_seconds(self) -> float:
        """Seconds the last frame spent compiling kernels (each Renderer counts its own frame's)."""
        return sum(r.compile_seconds for r in self.renderers.values())

    @property
    def multisampled(self) -> Multisample | None:
        """The last aa frame's listed pixels and state (None before one)."""
        r = self.renderers.get("samples")
        return None if r is None else r.multisampled

    def render(self, scene, fs: FrameSettings, device, bands) -> tuple:
        """(SplitLayers on ``device``, the fog render's LightStats) of one frame of ``scene``."""
        parts = self._parts(scene, fs)
        # all moved to this frame first: a Renderer whose meshes changed drops the shared
        # shadow maps, which the first render then makes once for all
        renderers = {part: self._renderer(part, s) for part, s in parts.items()}
        first = next(iter(renderers.values()))
        made = first.render(**self._settings(fs, fs.stats))
        frame = made
        if fs.fog_scale != 1.0:
            surf = renderers["surface"]
            frame = combine(made, surf.render(**self._settings(fs, False)), surf.view(), scene, device, bands)
        if fs.aa > 1:
            r = renderers["samples"]
            r.multisample = Guide(fs.aa, frame.surface, frame.depth)
            lit = r.render(**self._settings(fs, False))
            frame = resolve(r.multisampled, frame, lit, r.view(), scene, device, bands, fog_lo=made.fog,
                            depth_lo=made.depth)
        return frame, made.lights

    def _parts(self, scene, fs: FrameSettings) -> dict:
        """The parts' scenes (by part), the last frame's while the scene and settings stay: a
        repeated frame's host time is then its launches' (on a GPU, most of a split frame's)."""
        key = (self._scene_key(scene), fs.fog_scale, fs.aa)
        if self._last is not None and self._last[:3] == key:
            return self._last[3]
        if fs.fog_scale == 1.0:
            parts = {"lit": scene.replace(render=plain_settings(scene))}
        else:
            parts = {"fog": fog_scene(scene, fs.fog_scale), "surface": surfaces_scene(scene)}
        if fs.aa > 1:
            try:
                parts["samples"] = surfaces_scene(scene, fs.aa)
            except FieldError as e:  # the samples' resolution is past the limits
                W, H = scene.camera.resolution
                raise FogvolError(f"{W}x{H} pixels x {fs.aa}x{fs.aa} samples: {e.reason}", field="aa",
                                  value=fs.aa) from None
        self._last = (*key, parts)
        return parts

    @staticmethod
    def _settings(fs: FrameSettings, stats: bool) -> dict:
        return dict(planes=fs.planes, precision=fs.precision, rounding=fs.rounding, jitter=fs.jitter,
                    placement=fs.placement, exact_slabs=fs.exact_slabs, shadow_samples=fs.shadow_samples,
                    stats=stats, full=fs.full, to_host=False)

    def _renderer(self, part: str, scene):
        r = self.renderers.get(part)
        if r is None:
            # the surfaces' beauty is made by combine or resolve
            r = self._make(scene, composites=part in ("lit", "fog"))
            if self.renderers:
                # the same meshes' shadow maps (no map sees their albedo): a map any render makes
                # for a moved light serves all
                r.share_shadow_maps(next(iter(self.renderers.values())))
            self.renderers[part] = r
        else:
            r.set_scene(scene)
        return r
