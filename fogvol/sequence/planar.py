"""A frame's layers as its EXR stores them, made on the frame's device before they are read back:
each channel one contiguous plane in the type it is stored in (half floats or float32), and per
channel the count of non-finite values, the count of values half floats cannot hold and the
largest of those (the finite check of fogvol.io.encode_channels, on what is stored).

On a GPU this takes the cast and the channel split off the writer threads: at 1080p they were
most of a frame's encoding without compression (about 110 of 150 ms of one host core) and a
fifth of it with ZIP, and a half layer copies back half the bytes.
"""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

from .. import io
from ..errors import FogvolError

BAD, OVER, PEAK = 0, 1, 2  # the columns of a frame's checks, one row per channel


@wp.func
def _checked(v: float, stored: float, c: int, checks: wp.array2d(dtype=float)):
    # (only whether a count is 0 is read: float counts serve)
    if not wp.isfinite(v):
        wp.atomic_add(checks, c, BAD, 1.0)
    elif not wp.isfinite(stored):
        wp.atomic_add(checks, c, OVER, 1.0)
        wp.atomic_max(checks, c, PEAK, wp.abs(v))


@wp.kernel
def colour_half(src: wp.array2d(dtype=wp.vec3), c0: int, out: wp.array3d(dtype=wp.float16),
                checks: wp.array2d(dtype=float)):
    y, x = wp.tid()
    v = src[y, x]
    for i in range(3):
        h = wp.float16(v[i])
        out[i, y, x] = h
        _checked(v[i], float(h), c0 + i, checks)


@wp.kernel
def colour_float(src: wp.array2d(dtype=wp.vec3), c0: int, out: wp.array3d(dtype=float),
                 checks: wp.array2d(dtype=float)):
    y, x = wp.tid()
    v = src[y, x]
    for i in range(3):
        out[i, y, x] = v[i]
        _checked(v[i], v[i], c0 + i, checks)


@wp.kernel
def scalar_half(src: wp.array2d(dtype=float), c0: int, out: wp.array3d(dtype=wp.float16),
                checks: wp.array2d(dtype=float)):
    y, x = wp.tid()
    h = wp.float16(src[y, x])
    out[0, y, x] = h
    _checked(src[y, x], float(h), c0, checks)


@wp.kernel
def scalar_float(src: wp.array2d(dtype=float), c0: int, out: wp.array3d(dtype=float),
                 checks: wp.array2d(dtype=float)):
    y, x = wp.tid()
    out[0, y, x] = src[y, x]
    _checked(src[y, x], src[y, x], c0, checks)


@wp.kernel
def row_sums(src: wp.array2d(dtype=float), total: wp.array(dtype=wp.float64)):
    # a frame's shaded fragments for its stats line: whole counts, so float64 sums them exactly
    # in any order of the rows' atomic adds
    y = wp.tid()
    s = wp.float64(0.0)
    for x in range(src.shape[1]):
        s += wp.float64(src[y, x])
    wp.atomic_add(total, 0, s)


@dataclass
class Launch:
    """One kernel's share of a frame's channels: those of one field and type."""

    field: str
    first: int  # its first channel's index
    half: bool
    count: int  # 3: a colour field's channels, 1: a scalar field's


class PlanarFrame:
    """One slot's planes for ``channels`` (fogvol.sequence.frames.stored_channels): where the
    kernels write them (on the frame's device) and, on a GPU, the pinned host buffers they are
    copied into."""

    def __init__(self, channels: list, shape: tuple, device):
        self.channels = channels
        self.shape = shape
        self.device = wp.get_device(device)
        H, W = shape
        self.launches: list = []
        for i, ch in enumerate(channels):
            if ch.lane:  # a colour field's G or B: in its R's launch
                self.launches[-1].count += 1
            else:
                self.launches.append(Launch(ch.field, i, ch.half, 1))
        self.dev = [wp.empty((g.count, H, W), dtype=wp.float16 if g.half else float, device=self.device)
                    for g in self.launches]
        self.checks = wp.zeros((len(channels), 3), dtype=float, device=self.device)
        self.shaded = wp.zeros(1, dtype=wp.float64, device=self.device)  # the frame's shaded fragments
        if self.device.is_cuda:
            self.host = [wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=True) for a in self.dev]
            self.host_checks = wp.empty(self.checks.shape, dtype=float, device="cpu", pinned=True)
            self.host_shaded = wp.empty(1, dtype=wp.float64, device="cpu", pinned=True)
        else:
            self.host, self.host_checks, self.host_shaded = self.dev, self.checks, self.shaded

    def launch(self, result, stream=None):
        """Queue the kernels (and on a GPU the copies) for a to_host=False result's layers and its
        count of shaded fragments."""
        self.checks.zero_()
        self.shaded.zero_()
        wp.launch(row_sums, dim=self.shape[0], inputs=[result.shaded, self.shaded], device=self.device)
        for g, out in zip(self.launches, self.dev):
            if g.count == 3:
                kernel = colour_half if g.half else colour_float
            else:
                kernel = scalar_half if g.half else scalar_float
            wp.launch(kernel, dim=self.shape, inputs=[getattr(result, g.field), g.first, out, self.checks],
                      device=self.device)
        if self.device.is_cuda:
            for h, d in zip(self.host, self.dev):
                wp.copy(h, d, stream=stream)
            wp.copy(self.host_checks, self.checks, stream=stream)
            wp.copy(self.host_shaded, self.shaded, stream=stream)

    def fragments(self) -> int:
        """The frame's shaded fragments, once the copies are done."""
        return int(round(float(self.host_shaded.numpy()[0])))

    def stored(self, path: str) -> tuple:
        """(channels by name, names stored as half) once the copies are done: host views, checked
        (FogvolError naming the channel, as fogvol.io.encode_channels words it)."""
        checks = self.host_checks.numpy()
        for ch, (bad, over, peak) in zip(self.channels, checks):
            if bad:
                raise FogvolError(io.non_finite(ch.name), file=path)
            if over:
                raise FogvolError(io.beyond_half(ch.name, float(peak)), file=path)
        planes = {}
        for g, h in zip(self.launches, self.host):
            a = h.numpy()
            for k in range(g.count):
                planes[self.channels[g.first + k].name] = a[k]
        return planes, {ch.name for ch in self.channels if ch.half}


def matches(frame: PlanarFrame | None, channels: list, shape: tuple) -> bool:
    return frame is not None and frame.channels == channels and frame.shape == shape


__all__ = ["PlanarFrame", "matches"]
