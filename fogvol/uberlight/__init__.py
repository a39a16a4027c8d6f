"""The Überlight (Barzel 1997, in the form of Gritz's RenderMan shader and ATI's ps_2_0 port), by
concern:

* :mod:`.features` — feature sets: what a light's shading code contains;
* :mod:`.host` — the per-frame constants, in float64, rounded as constant registers hold them;
* :mod:`.params` — the Warp structs the kernels receive, and the light's uploaded textures;
* :mod:`.shape`, :mod:`.occlusion`, :mod:`.shader` — the device code, stage by stage;
* :mod:`.tools` — ``evaluate`` (the kernels' light model on any points) and generated-source
  inspection.

docs/model.md states the model, the stable forms chosen where the classic formulas break, and the
precision rules. The float64 twin (``fogvol.reference.light_f64``) is written independently.
"""

from .features import MAX_BLOCKERS, Features, falloff_power, features_from_name, features_of
from .host import LightConstants, cookie_texture, light_constants, shader_constants
from .params import BlockerParams, LightParams, to_params
from .shader import light_function
from .tools import compiled_source, evaluate, evaluate_kernel

__all__ = ["MAX_BLOCKERS", "Features", "falloff_power", "features_from_name", "features_of", "LightConstants",
           "cookie_texture", "light_constants", "shader_constants", "BlockerParams", "LightParams", "to_params",
           "light_function", "compiled_source", "evaluate", "evaluate_kernel"]
