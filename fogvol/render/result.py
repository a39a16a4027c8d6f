"""A rendered frame: its layers, what it cost, and how to save it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp


@dataclass
class LightStats:
    """One light's share of a frame."""

    features: str  # the feature set its kernel was built for (Features.describe)
    planes: int
    placement: str  # "uniform" or "equiangular"
    plane_bounds: np.ndarray  # the view depths of its planes' slab bounds
    rect: tuple  # its scissor (x0, y0, x1, y1)
    fragments_rasterized: int | None = None  # counted with stats=True
    fragments_shaded: int | None = None
    per_plane_rasterized: np.ndarray | None = None
    per_plane_shaded: np.ndarray | None = None

    def copy(self) -> "LightStats":
        # a shallow copy, so that a frame's stats are its own (copy.copy costs a few microseconds)
        out = object.__new__(LightStats)
        out.__dict__.update(self.__dict__)
        return out


@dataclass
class RenderResult:
    """A frame's layers (numpy arrays, or device arrays with ``to_host=False``), linear radiance."""

    beauty: np.ndarray  # (H, W, 3) float32: fog + surface (+ the background seen through the fog)
    fog: np.ndarray  # (H, W, 3): single-scattered light from the sampling planes
    surface: np.ndarray  # (H, W, 3): diffuse surfaces as seen through the fog
    depth: np.ndarray  # (H, W) view depth; camera far where nothing was hit
    fill: np.ndarray  # (H, W) fragments rasterized per pixel (all lights)
    shaded: np.ndarray  # (H, W) fragments shaded per pixel
    seconds: float
    planes: int
    precision: str
    lights: list = field(default_factory=list)  # LightStats of each light seen

    @property
    def fragments_shaded(self) -> int:
        return int(round(float(np.sum(_host(self.shaded), dtype=np.float64))))

    @property
    def fragments_rasterized(self) -> int:
        return int(round(float(np.sum(_host(self.fill), dtype=np.float64))))

    def save(self, path: str, preview: str | None = None, exposure: float | None = None, half: bool = False,
             header: dict | None = None):
        """Write the layers to an EXR (see fogvol.io.write_exr) and, with ``preview``, a tone-mapped
        PNG; both are written under a temporary name and renamed."""
        from ..io import save_result  # files sit above the renderer: imported when used

        save_result(self, path, preview=preview, exposure=exposure, half=half, header=header)


def _host(a):
    return a.numpy() if isinstance(a, wp.array) else a
