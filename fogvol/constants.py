"""Names and numbers that more than one module relies on, defined once (no imports: every layer
may use them, from the scene files' validation to the kernels and the float64 reference)."""

import math

PRECISIONS = ("fp32", "fp24", "fp16")  # the shader's arithmetic (docs/model.md, "Precision")
ROUNDINGS = ("nearest", "truncate")  # how fp24 and fp16 round each operation
PLACEMENTS = ("auto", "uniform", "equiangular")  # how a light's sampling planes are spaced
FOG_SCALES = (1.0, 0.5, 0.25)  # the fog's resolution against the output's (fogvol.render.resample)
MAX_AA = 4  # samples per output pixel along each axis

LOG2E = 1.0 / math.log(2.0)

# A shadow-map texel where no surface was hit: never in shadow, and within every precision's
# range once saturated (fp24 reads it as its largest value, fp16 as 65504)
NO_HIT = 3.0e38

# Below this roundness a superellipse is the classic square case (docs/model.md, "Cross-section")
SQUARE_ROUNDNESS = 1e-6

# Floors and ceilings that keep every intermediate of the light model finite, per precision:
# ``tiny`` floors squared lengths and depths before a reciprocal, ``eps`` a difference before a
# division, ``big`` is the reciprocal width of a smoothstep whose edges are equal (a step), and
# ``max`` the largest constant a register holds
LIMITS = {
    "fp32": dict(tiny=2.0**-60, eps=2.0**-60, big=2.0**60, max=3.4e38),
    "fp24": dict(tiny=2.0**-60, eps=2.0**-60, big=2.0**60, max=1.8e19),
    "fp16": dict(tiny=2.0**-14, eps=2.0**-14, big=2.0**15, max=6.5e4),
}
