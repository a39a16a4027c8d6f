"""Tools around the shader: the render kernels' light model on arbitrary points, and the C++ that
Warp generated for a kernel (to check what a feature set compiles in)."""

from __future__ import annotations

import glob
import os

import numpy as np
import warp as wp

from ..kcache import specialized
from ..light import Uberlight
from ..options import DEFAULT_OPTIONS, RenderOptions
from .features import Features, features_of
from .host import light_constants
from .params import LightParams, to_params
from .shader import light_function


def _eval_kernel(F: Features):
    def build():
        light = light_function(F)

        @wp.kernel(enable_backward=False, module="unique", module_options={"fuse_fp": False})
        def eval_light(points: wp.array(dtype=wp.vec3), lp: LightParams, out: wp.array(dtype=wp.vec3)):
            i = wp.tid()
            out[i] = light(points[i], lp)

        return eval_light

    return specialized("evaluate", F.key(), build)


def evaluate(light: Uberlight, points, precision: str = "fp32", rounding: str = "nearest",
             device: str = "cpu", full: bool = False, options: RenderOptions = DEFAULT_OPTIONS) -> np.ndarray:
    """Light colour x attenuation at (N, 3) light-space points, as the render kernels compute it.

    No shadow map is involved (blockers, cookie and noise are). ``full=True`` runs the kernel with
    every feature compiled in and switched at run time instead of the specialized one.
    """
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3))
    F = features_of(light, precision, rounding, shadow=False, full=full, cpu=wp.get_device(device).is_cpu,
                    options=options)
    params = to_params(light, light_constants(light, F), device)
    params.shadow_on = 0
    pa = wp.array(pts, dtype=wp.vec3, device=device)
    out = wp.empty(len(pts), dtype=wp.vec3, device=device)
    wp.launch(_eval_kernel(F), dim=len(pts), inputs=[pa, params, out], device=device)
    return out.numpy().astype(np.float32)


def evaluate_kernel(light: Uberlight, precision: str = "fp32", full: bool = False):
    """The kernel ``evaluate`` runs for ``light`` on the CPU (for compiled_source)."""
    return _eval_kernel(features_of(light, precision, shadow=False, full=full))


def compiled_source(kernel) -> str:
    """The C++ Warp generated for a kernel that has run on the CPU (to check what a variant contains)."""
    pattern = os.path.join(wp.config.kernel_cache_dir, f"wp_{kernel.module.name}_*", "*.cpp")
    files = sorted(glob.glob(pattern), key=os.path.getmtime)
    if not files:
        raise FileNotFoundError(f"no generated source for {kernel.module.name}; launch it on the CPU first")
    with open(files[-1]) as fh:
        return fh.read()
