"""Feature sets: what a light's shading code contains, so that a scene pays only for what it uses.

``features_of(light)`` is the smallest set that renders the light exactly as the all-features
kernel would; the shader (fogvol.uberlight.shader) compiles in only those stages, and the cost
model (fogvol.cost) counts only their instructions.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..constants import PRECISIONS, SQUARE_ROUNDNESS
from ..light import Uberlight
from ..options import DEFAULT_OPTIONS, RenderOptions

MAX_BLOCKERS = 8  # blockers a light may carry (the full kernel loops over a runtime count)


@dataclass(frozen=True)
class Features:
    """What a light's shading code contains. ``full=True`` compiles everything, switched at run time."""

    omni: bool = False
    parallel: bool = False
    rounded: bool = True
    shear: bool = False
    falloff: bool = False
    falloff_power: int = 0  # fp32, falloff 1-4: the far side as a product (see falloff_power)
    beam: bool = False
    cookie: bool = False
    noise: bool = False
    behind: bool = False  # a spot whose near ramp starts below z = 0: z <= 0 is cut on its own
    shadow: str = "none"  # "none", "nearest", "bilinear"
    footprint_bounds: bool = False  # the fp32 filter reads ShadowMapData.bounds (RenderOptions)
    bounds_shift: int = 0  # log2 of the footprints per side of a block of those bounds
    blockers: tuple = ()  # one entry per blocker: True if rounded
    precision: str = "fp32"
    rounding: str = "nearest"
    full: bool = False
    # built for a CPU core, which predicts branches, where a GPU's warps would diverge on them:
    # the same values either way, chosen per device as the precision is
    cpu: bool = True
    hardware_fp32: bool = True  # RenderOptions.hardware_fp32 (a GPU's approximate fp32 operations)

    def key(self) -> tuple:
        return tuple(sorted(self.__dict__.items()))

    @property
    def bounds_block(self) -> int:
        return 1 << self.bounds_shift

    @property
    def blocker_shape(self) -> str:
        if all(self.blockers):
            return "rounded"
        return "square" if not any(self.blockers) else "mixed"

    @property
    def occlusion(self) -> bool:
        return self.full or self.shadow != "none" or len(self.blockers) > 0

    def describe(self) -> str:
        if self.full:
            return f"full/{self.precision}"
        parts = ["omni" if self.omni else ("spot-parallel" if self.parallel else "spot")]
        if not self.omni:
            parts.append("rounded" if self.rounded else "square")
        for name in ("shear", "falloff", "beam", "cookie", "noise", "behind"):
            if getattr(self, name):
                parts.append(name)
        if self.shadow != "none":
            parts.append(f"shadow-{self.shadow}")
        if self.blockers:
            parts.append(f"blockers{len(self.blockers)}")
        parts.append(self.precision + ("" if self.rounding == "nearest" or self.precision == "fp32" else "-trunc"))
        return "+".join(parts)


def features_from_name(name: str) -> tuple[Features, bool]:
    """Invert ``listing_name``: 'uberlight:spot+rounded+...+fp24+hg' -> (Features, hg)."""
    if not name.startswith("uberlight:"):
        raise ValueError(f"{name!r} is not a listing name")
    parts = name[len("uberlight:"):].split("+")
    hg = parts[-1] == "hg"
    if parts[-1] not in ("hg", "iso"):
        raise ValueError(f"{name!r} must end in +hg or +iso")
    parts = parts[:-1]
    prec = parts.pop()
    rounding = "nearest"
    if prec.endswith("-trunc"):
        prec, rounding = prec[:-6], "truncate"
    if prec not in PRECISIONS or not parts:
        raise ValueError(f"bad precision in {name!r}")
    kind = parts.pop(0)
    kw = dict(omni=kind == "omni", parallel=kind == "spot-parallel", precision=prec, rounding=rounding)
    if kind not in ("spot", "omni", "spot-parallel"):
        raise ValueError(f"bad light type {kind!r}")
    kw["rounded"] = not kw["omni"] and "square" not in parts
    for p in parts:
        if p in ("shear", "falloff", "beam", "cookie", "noise", "behind"):
            kw[p] = True
        elif p.startswith("shadow-"):
            kw["shadow"] = p[len("shadow-"):]
        elif p.startswith("blockers"):
            kw["blockers"] = (True,) * int(p[len("blockers"):])
        elif p not in ("rounded", "square"):
            raise ValueError(f"unknown feature {p!r}")
    return Features(**kw), hg


def falloff_power(light: Uberlight, precision: str) -> int:
    """The falloff exponent where the fp32 kernels take its far side, (falloffdist / r)^n, as a
    product of n / 2 quotients (and a square root for odd n) instead of ex2(log2(r^2) x + y): two
    transcendental calls fewer per fragment, and closer to the float64 value. 0 for other
    exponents, for a falloffdist whose square fp32 cannot hold, and for the rounding precisions,
    whose listing takes the log2 form."""
    ok = precision == "fp32" and light.falloff in (1.0, 2.0, 3.0, 4.0) and light.falloffdist < 2.0**60
    return int(light.falloff) if ok else 0


def features_of(light: Uberlight, precision: str = "fp32", rounding: str = "nearest", shadow: bool = True,
                full: bool = False, cpu: bool = True, options: RenderOptions = DEFAULT_OPTIONS) -> Features:
    """The smallest feature set that renders ``light`` exactly as the full kernel would, for a CPU
    (``cpu``) or a GPU, with ``options``' code generation."""
    hw = options.hardware_fp32
    if full:
        return Features(full=True, precision=precision, rounding=rounding,
                        shadow="bilinear", blockers=(True,) * MAX_BLOCKERS, cpu=cpu, hardware_fp32=hw)
    spot = light.type == "spot"
    filt = light.shadow.filter if shadow and light.shadow.enabled else "none"
    bounds = filt == "bilinear" and precision == "fp32" and light.type in options.footprint_bounds(cpu)
    return Features(
        omni=not spot,
        parallel=spot and light.parallelrays,
        rounded=spot and light.roundness >= SQUARE_ROUNDNESS,
        shear=spot and (light.shearx != 0.0 or light.sheary != 0.0),
        falloff=light.falloff != 0.0,
        falloff_power=falloff_power(light, precision),
        beam=spot and not light.parallelrays and light.beamdistribution > 0.0,
        cookie=spot and light.cookie is not None,
        noise=light.noiseamp > 0.0,
        behind=spot and light.cuton - light.nearedge < 0.0,
        shadow=filt,
        footprint_bounds=bounds,
        bounds_shift=options.bounds_shift(cpu) if bounds else 0,
        blockers=tuple(b.roundness >= SQUARE_ROUNDNESS for b in light.blockers),
        precision=precision,
        rounding=rounding if precision != "fp32" else "nearest",
        cpu=cpu,
        hardware_fp32=hw,
    )
