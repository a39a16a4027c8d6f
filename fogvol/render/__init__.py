"""One frame: primary rays (the depth buffer), then per light its shadow map and its sampling
planes, then the composite. By concern:

* :mod:`.device` — the structs the kernels share and the plane kernel's small functions;
* :mod:`.kernels` — primary rays, a light's depth extent, the chunks' sums, the composite;
* :mod:`.scattering` — the fog fragment's shader (light x medium);
* :mod:`.plane_kernel` — the plane kernel, built from named stages;
* :mod:`.values` — host values into the kernels' structs;
* :mod:`.setup` — a light's per-frame set-up (placement, constants, kernel, chunks);
* :mod:`.keys` — keys of scene objects, for what a Renderer keeps between frames;
* :mod:`.result`, :mod:`.renderer` — RenderResult and the Renderer.

The launch policy (CPU bands, GPU chunks, replay and graphs) is fogvol.launch. The module itself
is callable: ``fogvol.render(scene, ...)`` renders one frame (see ``render``).
"""

import sys as _sys
import types as _types

from ..launch import Chunks, chunk_rows, planes_in
from .device import LightFrame, Split, View, slab, sphere_interval, udiv
from .plane_kernel import plane_kernel
from .frame import FrameBuffers
from .renderer import Renderer, render
from .result import LightStats, RenderResult
from .scattering import shade_fragments
from .setup import FrameSettings, LightSetup, Placement, place_lights
from .values import divisor, make_split, medium_constants

__all__ = ["Chunks", "chunk_rows", "planes_in", "LightFrame", "Split", "View", "slab", "sphere_interval", "udiv",
           "plane_kernel", "FrameBuffers", "Renderer", "render", "LightStats", "RenderResult", "shade_fragments",
           "FrameSettings", "LightSetup", "Placement", "place_lights", "divisor", "make_split", "medium_constants"]


class _CallableModule(_types.ModuleType):
    """``fogvol.render`` is both this package and the one-frame function: ``fogvol.render(scene)``."""

    def __call__(self, scene, device: str = "cpu", **kwargs):
        return render(scene, device=device, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule
