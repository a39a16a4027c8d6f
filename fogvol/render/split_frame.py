"""A split frame: fog shaded at fog_scale of the output's resolution, surfaces at aa x aa samples
per pixel, made by two internal Renderers and one kernel (fogvol.render.resample).

The surfaces' Renderer has every light surfaces-only and leaves its beauty uncomposited; the
fog's has black meshes (they cut the planes and cast shadows, but no surface is lit) and shares
the surfaces' shadow maps. ``upsample_resolve`` then upsamples each sample's fog, composites and
resolves.
"""

from __future__ import annotations

from ..errors import FieldError, FogvolError
from .resample import SplitLayers, combine, split_scenes
from .setup import FrameSettings

PARTS = ("surface", "fog")


class SplitFrames:
    """The two Renderers of a scene's split frames, kept between frames. ``make_renderer(scene,
    composites)`` makes one (fogvol.render.Renderer, with the owner's device and options)."""

    def __init__(self, make_renderer):
        self._make = make_renderer
        self.renderers: dict = {}  # by part: "surface", "fog"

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
            scenes = dict(zip(PARTS, split_scenes(scene, fs.fog_scale, fs.aa)))
        except FieldError as e:  # the samples' resolution is past the limits
            W, H = scene.camera.resolution
            raise FogvolError(f"{W}x{H} pixels x {fs.aa}x{fs.aa} samples: {e.reason}", field="aa",
                              value=fs.aa) from None
        # both moved to this frame first: a Renderer whose meshes changed drops the shared
        # shadow maps, which the surfaces render then makes once for both
        renderers = {part: self._renderer(part, scenes[part]) for part in PARTS}
        frames = {}
        for part, r in renderers.items():
            frames[part] = r.render(planes=fs.planes, precision=fs.precision, rounding=fs.rounding, jitter=fs.jitter,
                                    placement=fs.placement, exact_slabs=fs.exact_slabs,
                                    shadow_samples=fs.shadow_samples, stats=fs.stats and part == "fog", full=fs.full,
                                    to_host=False)
        out: SplitLayers = combine(frames["fog"], frames["surface"], self.renderers["surface"].view(), scene,
                                   device, bands)
        return out, frames["fog"].lights

    def _renderer(self, part: str, scene):
        r = self.renderers.get(part)
        if r is None:
            # the surfaces' beauty is composited by combine
            r = self.renderers[part] = self._make(scene, composites=part == "fog")
            if part == "fog":
                # the same meshes' shadow maps (the fog's are black, which no map sees): the
                # surfaces render's, made for a moved light, serve the fog's too
                r.share_shadow_maps(self.renderers["surface"])
        else:
            r.set_scene(scene)
        return r
