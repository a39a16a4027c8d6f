"""A split frame: fog shaded at fog_scale of the output's resolution, surfaces at aa x aa samples
per pixel, made by two internal Renderers.

With the fog at the output's resolution (aa alone) the frame is a plain one refined by adaptive
multisampling (fogvol.render.multisample): a "lit" Renderer makes the plain frame, whose surface
layer guides which of the "surface" Renderer's aa x aa samples are lit, and the pixels that are
not coherent are resolved from their samples.

With fog_scale below 1 the "surface" Renderer lights every sample and leaves its beauty
uncomposited; the "fog" Renderer has black meshes (they cut the planes and cast shadows, but no
surface is lit); ``upsample_resolve`` (fogvol.render.resample) then upsamples each sample's fog,
composites and resolves. The Renderers share their shadow maps.
"""

from __future__ import annotations

from ..errors import FieldError, FogvolError
from .multisample import Guide, resolve
from .resample import SplitLayers, combine, split_scenes
from .setup import FrameSettings


class SplitFrames:
    """The Renderers of a scene's split frames, kept between frames. ``make_renderer(scene,
    composites)`` makes one (fogvol.render.Renderer, with the owner's device and options)."""

    def __init__(self, make_renderer):
        self._make = make_renderer
        self.renderers: dict = {}  # by part: "surface", "fog", "lit"

    def close(self):
        for r in self.renderers.values():
            r.close()
        self.renderers.clear()

    @property
    def compile_seconds(self) -> float:
        """Seconds the last frame spent compiling kernels (each Renderer counts its own frame's)."""
        return sum(r.compile_seconds for r in self.renderers.values())

    def render(self, scene, fs: FrameSettings, device, bands) -> tuple:
        """(SplitLayers on ``device``, the fog render's LightStats) of one frame of ``scene``."""
        try:
            surf, fog = split_scenes(scene, fs.fog_scale, fs.aa)
        except FieldError as e:  # the samples' resolution is past the limits
            W, H = scene.camera.resolution
            raise FogvolError(f"{W}x{H} pixels x {fs.aa}x{fs.aa} samples: {e.reason}", field="aa",
                              value=fs.aa) from None
        multisampled = fs.fog_scale == 1.0
        if multisampled:
            fog = scene.replace(render=scene.render.replace(fog_scale=1.0, aa=1))
        parts = {"surface": surf, "lit" if multisampled else "fog": fog}
        # both moved to this frame first: a Renderer whose meshes changed drops the shared
        # shadow maps, which the first render then makes once for both
        renderers = {part: self._renderer(part, s) for part, s in parts.items()}
        samples = renderers["surface"]
        frame = renderers["lit" if multisampled else "fog"].render(**self._settings(fs, fs.stats))
        if multisampled:
            samples.multisample = Guide(fs.aa, frame.surface, frame.depth)
            lit = samples.render(**self._settings(fs, False))
            out = resolve(samples.multisampled, frame, lit, samples.view(), scene, device, bands)
        else:
            samples.multisample = None
            lit = samples.render(**self._settings(fs, False))
            out: SplitLayers = combine(frame, lit, samples.view(), scene, device, bands)
        return out, frame.lights

    @staticmethod
    def _settings(fs: FrameSettings, stats: bool) -> dict:
        return dict(planes=fs.planes, precision=fs.precision, rounding=fs.rounding, jitter=fs.jitter,
                    placement=fs.placement, exact_slabs=fs.exact_slabs, shadow_samples=fs.shadow_samples,
                    stats=stats, full=fs.full, to_host=False)

    def _renderer(self, part: str, scene):
        r = self.renderers.get(part)
        if r is None:
            # the surfaces' beauty is made by the resolve
            r = self.renderers[part] = self._make(scene, composites=part != "surface")
            if part != "surface":
                # the same meshes' shadow maps (no map sees their albedo): a map either render
                # makes for a moved light serves both
                r.share_shadow_maps(self.renderers["surface"])
        else:
            r.set_scene(scene)
        return r
