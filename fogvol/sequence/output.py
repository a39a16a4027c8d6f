"""A frame to disk: its layers read back from the device, encoded and written by a pool of writer
threads while the next frames render.

The frame's EXR channels are made on its device behind its kernels (fogvol.sequence.planar: each
channel a plane in its stored type, checked there) and, on a GPU, copied into pinned host buffers
(queued on the device, not waited for); a writer thread waits for the copy's event, then
compresses and writes. At most ``depth`` frames are in flight:
the render loop waits for a free slot, which bounds the memory the queue holds (one frame's
layers per slot).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .. import io
from .frames import FrameOptions, stored_channels

def needed_fields(opts: FrameOptions) -> tuple:
    """The RenderResult fields a frame's files need (its stats line's count of shaded fragments
    is the result's own, or on the device summed there: Readback)."""
    out = [ch.field for ch in stored_channels(opts.layers)]
    if opts.preview is not None:
        out.append("beauty")
    return tuple(dict.fromkeys(out))


def exr_channels(host: dict, opts: FrameOptions) -> tuple:
    """(channels, names stored as half) of the chosen layers from the host arrays."""
    chans, half = {}, set()
    for ch in stored_channels(opts.layers):
        a = host[ch.field] if ch.lane is None else host[ch.field][..., ch.lane]
        chans[ch.name] = np.ascontiguousarray(a, dtype=np.float32)
        if ch.half:
            half.add(ch.name)
    return chans, half


def write_frame(path: str, host: dict, opts: FrameOptions, header: dict, preview: str | None,
                exposure: float | None, threads: int | None = None, channels: tuple | None = None) -> float | None:
    """The frame's EXR and, with ``preview``, its PNG (exposure None: this frame's own, returned);
    ``channels``: (channels, names stored as half) made and checked already (Readback), else
    from ``host``."""
    chans, half = channels if channels is not None else exr_channels(host, opts)
    if preview is not None and exposure is None:
        exposure = io.auto_exposure(host["beauty"])
        header = dict(header, fogvol_exposure=repr(float(exposure)))  # a string: exact
    io.write_exr(path, chans, header, half=half, compression=opts.compression, threads=threads,
                 stored=channels is not None)
    if preview is not None:
        io.write_png(preview, host["beauty"], exposure, text={"fogvol_key": header.get("fogvol_key", ""),
                                                               "fogvol_exposure": repr(float(exposure))})
    return exposure


@dataclass
class Slot:
    """One slot's buffers: the frame's EXR channels (fogvol.sequence.planar.PlanarFrame) and its
    other fields, by name, as host arrays."""

    planar: object
    extra: dict


class Readback:
    """A ring of buffers the frames' layers are cast and copied into (see the module's docstring):
    the EXR's channels made on the device (fogvol.sequence.planar), and the fields a frame needs
    besides them as they are (the preview's beauty, the stats line's shaded count)."""

    def __init__(self, device, slots: int, opts: FrameOptions):
        import warp as wp

        self.device = wp.get_device(device)
        self.channels = stored_channels(opts.layers)
        # (the stats line's count of shaded fragments is summed on the device: PlanarFrame)
        self.extra = ("beauty",) if opts.preview is not None else ()
        self.ring: list = [None] * slots

    def start(self, result, slot: int):
        """Queue the casts and copies of a to_host=False result; returns a function that waits for
        them and gives (host fields, (channels, names stored as half)) for ``write_frame`` and the
        frame's shaded fragments, taking a path to name in an error."""
        import warp as wp

        from .planar import PlanarFrame, matches

        shape = tuple(result.depth.shape)
        kept = self.ring[slot]
        if kept is None or not matches(kept.planar, self.channels, shape):
            kept = self.ring[slot] = Slot(PlanarFrame(self.channels, shape, self.device), {
                f: wp.empty_like(getattr(result, f), device="cpu", pinned=self.device.is_cuda) for f in self.extra})
        planar, extra = kept.planar, kept.extra
        stream = wp.get_stream(self.device) if self.device.is_cuda else None  # behind the frame's kernels
        planar.launch(result, stream)
        for f, buf in extra.items():
            wp.copy(buf, getattr(result, f), stream=stream)
        event = stream.record_event(wp.Event(self.device)) if stream is not None else None

        def wait(path: str):
            if event is not None:
                wp.synchronize_event(event)
            return {f: b.numpy() for f, b in extra.items()}, planar.stored(path), planar.fragments()

        return wait


class Writers:
    """A pool of writer threads behind ``depth`` slots (see the module's docstring)."""

    def __init__(self, threads: int, depth: int):
        self.pool = ThreadPoolExecutor(max(1, threads), thread_name_prefix="fogvol-writer")
        self.free = list(range(depth))
        self.cond = threading.Condition()
        self.pending: list = []

    def slot(self) -> int:
        """A free slot, waiting for one (and raising a writer's error) when all are in flight."""
        with self.cond:
            while not self.free:
                self.cond.wait(0.5)
                self.raise_errors()
            return self.free.pop()

    def submit(self, slot: int, fn, *args):
        def run():
            try:
                return fn(*args)
            finally:
                with self.cond:
                    self.free.append(slot)
                    self.cond.notify()

        fut = self.pool.submit(run)
        self.pending.append(fut)
        return fut

    def raise_errors(self):
        for fut in [f for f in self.pending if f.done()]:
            fut.result()

    def done(self) -> list:
        """Results of the writes that finished (in submission order), removed from pending."""
        out = [f for f in self.pending if f.done()]
        self.pending = [f for f in self.pending if not f.done()]
        return [f.result() for f in out]

    def close(self, wait: bool = True):
        self.pool.shutdown(wait=wait, cancel_futures=not wait)


def default_writers() -> int:
    """Writer threads behind a GPU: one per core but the render loop's, at most 15. Encoding
    (NumPy's casts, OpenEXR's compression) releases the GIL, so the threads run in parallel: a
    1080p frame takes 0.2-0.7 s of one core to ZIP, and a GPU renders it in a few milliseconds.
    Each of the writers + 2 slots holds one frame's layers in pinned memory (about 100 MB for
    every layer of a 1080p frame in float32), so 15 bounds what the queue holds to about 1.7 GB."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(15, n - 1))

