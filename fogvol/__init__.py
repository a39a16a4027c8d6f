"""fogvol: light shafts in participating media, rendered with Dobashi sampling planes.

    import fogvol as fv
    scene = fv.load_scene("scenes/stage_spot.toml")
    result = fv.render(scene, planes=128)            # or fv.Renderer(scene, device="cuda:0")
    result.save("stage.exr", preview="stage.png")
"""

import os as _os

import warp as _wp


def _init_warp():
    """Initialise Warp without its banner, module-load lines or the native "no CUDA driver" warning
    (printed on every machine without a GPU); the CLI's stdout is one summary line."""
    _wp.config.log_level = _wp.LOG_WARNING
    try:
        saved = _os.dup(2)
    except OSError:
        _wp.init()
        return
    try:
        with open(_os.devnull, "w") as null:
            _os.dup2(null.fileno(), 2)
            _wp.init()
    finally:
        _os.dup2(saved, 2)
        _os.close(saved)


_init_warp()

__version__ = "0.2.0"

from .errors import FogvolError  # noqa: E402 (Warp is initialised first)
from .io import read_exr, write_exr  # noqa: E402
from .light import Blocker, ShadowMap, Uberlight  # noqa: E402
from .options import RenderOptions  # noqa: E402
from .render import Renderer, RenderResult  # noqa: E402
from .scene import Camera, Medium, Mesh, RenderSettings, Scene, load_scene  # noqa: E402
from . import render  # noqa: E402 (callable: fogvol.render(scene, ...) renders one frame)

__all__ = ["FogvolError", "Blocker", "ShadowMap", "Uberlight", "Camera", "Medium", "Mesh", "RenderSettings",
           "Scene", "load_scene", "RenderOptions", "Renderer", "RenderResult", "render", "read_exr", "write_exr",
           "__version__"]
