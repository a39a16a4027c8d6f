"""RenderOptions: how a Renderer builds and launches its kernels.

None of these changes what is rendered beyond the rounding of fp32's approximate GPU operations;
they trade speed on one device against another. Every option that the generated code depends on
is part of the kernel cache's key (``codegen_key``), so two Renderers with different options in one
process each get their own kernels. docs/performance.md says how the defaults were measured.

    from fogvol import Renderer, RenderOptions
    Renderer(scene, device="cuda:0", options=RenderOptions(cuda_max_registers=72))
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from . import fields as F
from .errors import FieldError


@dataclass(frozen=True)
class RenderOptions:
    # -- code generation -----------------------------------------------------------------------
    hardware_fp32: bool = True
    """fp32 on a GPU uses the hardware's rcp, rsq, lg2 and ex2 (one MUFU instruction each, within
    2 ulp, subnormals flushed), as a pixel shader's are approximate; False: the IEEE operations.
    The CPU is exact either way."""
    cuda_max_registers: int | None = 80
    """The plane kernel's register cap on a GPU (None: the compiler's choice)."""
    cpu_strip: int = 8
    """Rows of the strips a CPU plane launch walks column by column (cache reuse of shadow maps)."""
    footprint_bounds_gpu: tuple = ("omni",)
    footprint_bounds_cpu: tuple = ("omni", "spot")
    """Light types whose fp32 bilinear shadow filter first reads the bounds of its four texels and,
    away from a shadow's edge, skips the taps (GPU kernels, CPU kernels)."""
    bounds_block_shift_cpu: int = 2
    """On a CPU the bounds are kept per block of 2^shift x 2^shift footprints (0 on a GPU)."""
    variant: str | None = None
    """The kernels' branch policy: "cpu" (branches a CPU core predicts) or "gpu" (selects, as a
    GPU's warps need); the same values either way. None: the device's own."""

    # -- launches ------------------------------------------------------------------------------
    min_band_ns: float = 750_000.0
    """The least work (ns on one core, as fogvol.launch estimates it) a CPU launch's row band is
    given: each band's launch costs 0.15-0.2 ms of Python, so a small frame runs in fewer bands
    (0: always threads x 8 bands)."""
    cuda_block_dim: int = 128
    """Threads per block of a GPU plane launch."""
    chunk_threads_per_sm: int = 1536
    """A small light's planes are split over threads until the launch has about this many threads
    per SM (GPU only; see Renderer and fogvol.render.launch.chunk_rows)."""
    min_chunk_planes: int = 12
    """The least planes a chunk thread takes (its pixel's set-up is repeated by every chunk)."""
    max_chunks: int = 32
    """The most chunks one row of a light's scissor is split into."""
    plane_chunks: int | None = None
    """Force every pixel's planes to be split over this many threads (None: the device decides:
    one thread per pixel on a CPU, as the footprint needs on a GPU)."""
    chunk_threads: int | None = None
    """The threads a small light's chunks aim at (None: a GPU's SMs x chunk_threads_per_sm); set
    on a CPU it splits planes as a GPU would."""
    reach_margin: float = 0.02
    """An omni light's fragments beyond (1 + margin) x its range are not shaded (exactly zero
    there); -1 shades them all."""
    replay: bool | None = None
    """Record every launch once and replay it while its inputs stay (None: on a GPU)."""
    graphs: bool | None = None
    """Run a frame that repeats the last one as one captured graph (None: on a GPU)."""

    def __post_init__(self):
        for name in ("hardware_fp32",):
            F.boolean(name, getattr(self, name))
        for name, lo, hi in (("cpu_strip", 1, 1024), ("bounds_block_shift_cpu", 0, 8), ("cuda_block_dim", 32, 1024),
                             ("chunk_threads_per_sm", 1, 1 << 16), ("min_chunk_planes", 1, 1 << 16),
                             ("max_chunks", 1, 1024)):
            F.integer(name, getattr(self, name), lo, hi)
        for name, lo, hi in (("cuda_max_registers", 16, 255), ("plane_chunks", 1, 1024), ("chunk_threads", 1, 1 << 30)):
            if getattr(self, name) is not None:
                F.integer(name, getattr(self, name), lo, hi)
        F.real("reach_margin", self.reach_margin, -1.0, 1.0)
        F.real("min_band_ns", self.min_band_ns, 0.0, 1e12)
        for name in ("footprint_bounds_gpu", "footprint_bounds_cpu"):
            v = getattr(self, name)
            if not isinstance(v, tuple) or not all(t in ("spot", "omni") for t in v):
                raise FieldError(name, v, "must be a tuple of light types ('spot', 'omni')")
        if self.variant is not None:
            F.choice("variant", self.variant, ("cpu", "gpu"))
        for name in ("replay", "graphs"):
            if getattr(self, name) is not None:
                F.boolean(name, getattr(self, name))

    def replace(self, **changes) -> "RenderOptions":
        return dataclasses.replace(self, **changes)

    def cpu_variant(self, device) -> bool:
        """Whether kernels for ``device`` are built as the CPU variant."""
        return device.is_cpu if self.variant is None else self.variant == "cpu"

    def footprint_bounds(self, cpu: bool) -> tuple:
        return self.footprint_bounds_cpu if cpu else self.footprint_bounds_gpu

    def bounds_shift(self, cpu: bool) -> int:
        return self.bounds_block_shift_cpu if cpu else 0

    def kernel_key(self) -> tuple:
        """The options the plane kernel's code depends on beyond its light's features (which carry
        hardware_fp32, the footprint bounds and their block)."""
        return (self.cuda_max_registers, self.cpu_strip)


DEFAULT_OPTIONS = RenderOptions()
