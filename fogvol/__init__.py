"""fogvol: light shafts in participating media, rendered with Dobashi sampling planes."""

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

from .errors import FogvolError
from .light import Blocker, ShadowMap, Uberlight
from .scene import Camera, Medium, Mesh, RenderSettings, Scene, load_scene

__all__ = ["FogvolError", "Blocker", "ShadowMap", "Uberlight", "Camera", "Medium", "Mesh",
           "RenderSettings", "Scene", "load_scene"]
__version__ = "0.1.0"
