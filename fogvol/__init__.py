"""fogvol: light shafts in participating media, rendered with Dobashi sampling planes."""

from .errors import FogvolError
from .light import Blocker, ShadowMap, Uberlight
from .scene import Camera, Medium, Mesh, RenderSettings, Scene, load_scene

__all__ = ["FogvolError", "Blocker", "ShadowMap", "Uberlight", "Camera", "Medium", "Mesh",
           "RenderSettings", "Scene", "load_scene"]
__version__ = "0.1.0"
