"""The Überlight's controls as plain data (no kernels here).

Names and defaults follow the classic shader (docs/model.md has the table). Validation rejects what has no sensible
meaning (NaN, negative widths, ...); values that the classic formulas mishandle but that have a
sensible limit (maxintensity = intensity with falloff, roundness 0, equal smoothstep edges, zero
falloffdist) are accepted and given that limit by the shading code.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from . import fields as F
from .errors import FieldError
from .images import MAX_TEXEL, MAX_TEXELS, load_cookie
from .memo import Memo, read_only

MAX_ROUNDNESS = 10.0  # n = 2/roundness >= 0.2; the star-shaped superellipses beyond are not useful
MAX_EXTENT = 1.0e3  # a cross-section's half-extent at z = 1 (89.94 degrees off the axis)
MIN_EXTENT = 1.0e-6  # an outer superellipse narrower than this has no light to speak of
MAX_INTENSITY = 1.0e9
MAX_SHADOW_RES = 4096  # an omni light's cube map: 6 x 4096^2 texels (400 MB with its bounds)


@dataclass
class ShadowMap:
    """Depth map rendered from the light through the scene's meshes."""

    enabled: bool = True
    resolution: int = 512
    bias: float = 0.0  # constant depth bias, metres
    slopebias: float = 1.5  # depth bias in texel footprints (scales with the map's resolution and depth)
    filter: str = "bilinear"  # "nearest" (one tap) or "bilinear" (2x2 percentage-closer)

    def __post_init__(self):
        self.enabled = F.boolean("enabled", self.enabled)
        self.resolution = F.integer("resolution", self.resolution, 8, MAX_SHADOW_RES)
        self.bias = F.real("bias", self.bias, 0.0, F.LENGTH)
        self.slopebias = F.real("slopebias", self.slopebias, 0.0, 1000.0)
        self.filter = F.choice("filter", self.filter, ("nearest", "bilinear"))


def _check_superellipse(obj):
    """width, height, wedge, hedge and roundness of a light's cross-section or a blocker."""
    for name in ("width", "height", "wedge", "hedge"):
        setattr(obj, name, F.real(name, getattr(obj, name), 0.0, MAX_EXTENT))
    if obj.width + obj.wedge < MIN_EXTENT:
        raise FieldError("width", obj.width, f"width + wedge must be >= {MIN_EXTENT:g}")
    if obj.height + obj.hedge < MIN_EXTENT:
        raise FieldError("height", obj.height, f"height + hedge must be >= {MIN_EXTENT:g}")
    obj.roundness = F.real("roundness", obj.roundness, 0.0, MAX_ROUNDNESS)


def _frame(prefix: str, position, aim, up, matrix) -> np.ndarray:
    if matrix is not None:
        return F.rigid(f"{prefix}matrix", F.matrix4(f"{prefix}matrix", matrix))
    return F.unit_frame(f"{prefix}aim", F.point("position", position), F.point("aim", aim),
                        None if up is None else F.point("up", up))


@dataclass
class Blocker:
    """A superellipse flag in the xy-plane of its own frame; it cuts the light rays that cross it."""

    position: tuple = (0.0, 0.0, 1.0)
    aim: tuple = (0.0, 0.0, 2.0)
    up: tuple | None = None
    matrix: object = None
    width: float = 0.25
    height: float = 0.25
    wedge: float = 0.05
    hedge: float = 0.05
    roundness: float = 1.0

    def __post_init__(self):
        self.to_world = _frame("", self.position, self.aim, self.up, self.matrix)
        _check_superellipse(self)


@dataclass
class Uberlight:
    """Barzel's cinematographic light with Gritz's controls (docs/model.md)."""

    type: str = "spot"
    intensity: float = 1.0
    color: tuple = (1.0, 1.0, 1.0)
    cuton: float = 0.01
    cutoff: float = 1.0e6
    nearedge: float = 0.0
    faredge: float = 0.0
    falloff: float = 0.0
    falloffdist: float = 1.0
    maxintensity: float = 1.0
    parallelrays: bool = False
    shearx: float = 0.0
    sheary: float = 0.0
    width: float = 1.0
    height: float = 1.0
    wedge: float = 0.1
    hedge: float = 0.1
    roundness: float = 1.0
    beamdistribution: float = 0.0
    shadowcolor: tuple = (0.0, 0.0, 0.0)
    volumetric: bool = True  # false: the light lights surfaces only and scatters nothing (a cheap fill)
    cookie: object = None  # path to an EXR/PNG slide, or an (H, W, 3) float array
    cookiewrap: str = "clamp"  # "clamp" or "wrap"
    cookieoffset: tuple = (0.0, 0.0)  # shifts the slide (s, t): animate it for moving foliage
    noiseamp: float = 0.0
    noisefreq: float = 4.0
    noiseoffset: tuple = (0.0, 0.0, 0.0)
    blockers: list = field(default_factory=list)
    shadow: ShadowMap = field(default_factory=ShadowMap)
    position: tuple = (0.0, 0.0, 0.0)
    aim: tuple = (0.0, 0.0, 1.0)
    up: tuple | None = None
    matrix: object = None

    def __post_init__(self):
        self.type = F.choice("type", self.type, ("spot", "omni"))
        self.intensity = F.real("intensity", self.intensity, 0.0, MAX_INTENSITY)
        self.color = F.color("color", self.color)
        self.cuton = F.real("cuton", self.cuton, 0.0, F.LENGTH)
        self.cutoff = F.real("cutoff", self.cutoff, 0.0, F.LENGTH)
        if self.cutoff < self.cuton:
            raise FieldError("cutoff", self.cutoff, f"must be >= cuton ({self.cuton:g})")
        self.nearedge = F.real("nearedge", self.nearedge, 0.0, F.LENGTH)
        self.faredge = F.real("faredge", self.faredge, 0.0, F.LENGTH)
        self.falloff = F.real("falloff", self.falloff, 0.0, 16.0)
        self.falloffdist = F.real("falloffdist", self.falloffdist, 0.0, 1.0e30)
        self.maxintensity = F.real("maxintensity", self.maxintensity, 0.0, MAX_INTENSITY)
        self.parallelrays = F.boolean("parallelrays", self.parallelrays)
        if self.parallelrays and self.type != "spot":
            raise FieldError("parallelrays", True, "needs type = 'spot' (an omni light has no direction)")
        self.shearx = F.real("shearx", self.shearx, -MAX_EXTENT, MAX_EXTENT)
        self.sheary = F.real("sheary", self.sheary, -MAX_EXTENT, MAX_EXTENT)
        _check_superellipse(self)
        self.beamdistribution = F.real("beamdistribution", self.beamdistribution, 0.0, 1.0e4)
        self.shadowcolor = F.color("shadowcolor", self.shadowcolor)
        self.volumetric = F.boolean("volumetric", self.volumetric)
        if self.cookie is not None and not isinstance(self.cookie, (str, np.ndarray)):
            raise FieldError("cookie", self.cookie, "must be a file path or an (H, W, 3) array")
        if isinstance(self.cookie, np.ndarray):
            self.cookie = _cookie_array(self.cookie)
        elif isinstance(self.cookie, str):
            load_cookie(self.cookie)  # read (and checked) now, once per file version
        self.cookiewrap = F.choice("cookiewrap", self.cookiewrap, ("clamp", "wrap"))
        self.cookieoffset = F.vector("cookieoffset", self.cookieoffset, 2, -F.LENGTH, F.LENGTH)
        self.noiseamp = F.real("noiseamp", self.noiseamp, 0.0, 1.0e3)
        self.noisefreq = F.real("noisefreq", self.noisefreq, 0.0, 1.0e4, lo_open=True)
        self.noiseoffset = F.point("noiseoffset", self.noiseoffset)
        if not isinstance(self.blockers, (list, tuple)) or not all(isinstance(b, Blocker) for b in self.blockers):
            raise FieldError("blockers", self.blockers, "must be a list of Blocker")
        self.blockers = list(self.blockers)
        if not isinstance(self.shadow, ShadowMap):
            raise FieldError("shadow", self.shadow, "must be a ShadowMap")
        self.to_world = _frame("", self.position, self.aim, self.up, self.matrix)

    # -- derived quantities the renderer and the cost model share ---------------------------------
    @property
    def outer_width(self) -> float:
        return self.width + self.wedge

    @property
    def outer_height(self) -> float:
        return self.height + self.hedge

    @property
    def depth_range(self) -> tuple[float, float]:
        """Depth interval (light z, or distance for omni) outside which the light is exactly zero:
        the light volume's. Its start is clamped at 0 (nothing shines behind a spot, and a
        distance is not negative); the window's ramp itself starts at cuton - nearedge."""
        return max(self.cuton - self.nearedge, 0.0), self.cutoff + self.faredge

    @property
    def to_light(self) -> np.ndarray:
        return _inverse(self.to_world)

    def replace(self, **changes) -> "Uberlight":
        keep = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        keep.update(changes)
        return Uberlight(**keep)


_INVERSES = Memo(64)  # by the matrix's bytes: a moving light's frame inverts its matrix more than once


def _inverse(m: np.ndarray) -> np.ndarray:
    return _INVERSES.get(m.tobytes(), lambda: read_only(np.linalg.inv(m)))


def _cookie_array(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float32)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise FieldError("cookie", a.shape, "array must be (H, W, 3)")
    if a.shape[0] * a.shape[1] > MAX_TEXELS:
        raise FieldError("cookie", a.shape, f"at most {MAX_TEXELS} texels (4096x4096)")
    a = np.ascontiguousarray(a[:, :, :3])
    if not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a > MAX_TEXEL):
        raise FieldError("cookie", "array", f"texels must be finite and in [0, {MAX_TEXEL:g}]")
    return a
