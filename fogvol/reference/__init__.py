"""Independent float64 reference: the light model and the single-scattering integral, in numpy.

Nothing here calls the Warp kernels. The light model is transcribed from the classic formulas
(docs/model.md) with the limits fogvol documents where they break (:mod:`.light`); ray casting
and shadow maps are a brute-force Möller-Trumbore over the triangles (:mod:`.raycast`); the
integral along each pixel's ray is split at the light volumes and the surface and integrated by
the midpoint rule, with a Richardson estimate of its own error (:mod:`.integrate`); the
closed-form airlight of a point light checks both (:mod:`.airlight`).
"""

from .airlight import airlight, airlight_image, away_from_light, beside_the_rays
from .integrate import ReferenceResult, relative_rmse, render_reference
from .light import Textures, blocker_f64, clip_superellipse, light_f64, smoothstep
from .raycast import ShadowMapF64, cast_grid, cube_face, shadow_pcf

__all__ = ["airlight", "airlight_image", "away_from_light", "beside_the_rays", "ReferenceResult", "relative_rmse", "render_reference", "Textures",
           "blocker_f64", "clip_superellipse", "light_f64", "smoothstep", "ShadowMapF64", "cast_grid", "cube_face", "shadow_pcf"]
