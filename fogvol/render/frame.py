"""A frame's state: its device layers, the keys it was made for, the replay path's memo of the
last frame, and the Renderer's counters of host work done."""

from __future__ import annotations

from dataclasses import dataclass, field

import warp as wp


@dataclass(eq=False)
class FrameBuffers:
    """A frame's device layers: the two pairs the lights accumulate into (fog and surface,
    fragments rasterized and shaded), the g-buffer and the beauty."""

    layers: wp.array  # (2, H, W) vec3: fog, surface
    counters: wp.array  # (2, H, W) float: fill, shaded
    depth: wp.array
    normal: wp.array
    albedo: wp.array
    beauty: wp.array
    seen_by: tuple | None = None  # (camera key, geometry) its g-buffer was traced for
    fog: wp.array = field(init=False)
    surf: wp.array = field(init=False)
    fill: wp.array = field(init=False)
    shaded: wp.array = field(init=False)

    def __post_init__(self):
        self.fog, self.surf = self.layers[0], self.layers[1]
        self.fill, self.shaded = self.counters[0], self.counters[1]

    @staticmethod
    def new(W: int, H: int, device, gbuffer: tuple | None = None, cleared: bool = True) -> "FrameBuffers":
        """Fresh layers (one allocation and, where ``cleared``, one clear per pair); ``gbuffer``:
        (depth, normal, albedo) to use, else empty ones."""
        if gbuffer is None:
            gbuffer = (wp.empty((H, W), dtype=float, device=device), wp.empty((H, W), dtype=wp.vec3, device=device),
                       wp.empty((H, W), dtype=wp.vec3, device=device))
        make = wp.zeros if cleared else wp.empty
        return FrameBuffers(layers=make((2, H, W), dtype=wp.vec3, device=device),
                            counters=make((2, H, W), dtype=float, device=device), depth=gbuffer[0],
                            normal=gbuffer[1], albedo=gbuffer[2], beauty=wp.empty((H, W), dtype=wp.vec3, device=device))

    def outputs(self) -> tuple:
        return self.beauty, self.fog, self.surf, self.depth, self.fill, self.shaded


@dataclass
class RendererCounters:
    """What a Renderer has done so far (read-only for callers): host work a repeated frame skips."""

    frames: int = 0
    lights_set_up: int = 0  # LightSetups made (a moved or changed light, or new settings)
    primary_rays: int = 0  # g-buffers traced (a moved camera or changed meshes)
    graphs_captured: int = 0  # repeated frames captured as one graph (GPU path)
    shadow_maps: int = 0  # shadow maps rendered (a moved or changed light; meshes changed)
    kept_lights_early: int = 0  # kept lights launched while a new one was set up (GPU path)


@dataclass(frozen=True)
class FrameKeys:
    """A frame's scene objects by key (fogvol.render.keys)."""

    camera: object
    medium: object
    lights: tuple


@dataclass
class FrameMemo:
    """The last replayed frame: repeated while its key holds."""

    key: tuple
    buffers: FrameBuffers
    ops: list  # recorded launches and arrays to clear, in order
    light_stats: list
    setups: list  # kept with the ops: their arrays live while the ops may run
    graph: object = None  # the ops captured, from their first rerun
