"""A frame to disk: its layers read back from the device, encoded and written by a pool of writer
threads while the next frames render.

On a GPU the frame's layers are copied into pinned host buffers behind its kernels (the copy is
queued on the device, not waited for) and a writer thread waits for the copy's event, then encodes
and writes; on a CPU the layers are already host arrays. At most ``depth`` frames are in flight:
the render loop waits for a free slot, which bounds the memory the queue holds (one frame's
layers per slot).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .. import io
from .frames import LAYERS, FrameOptions

# layer -> the RenderResult fields it is made of
FIELDS = {"beauty": ("beauty",), "fog": ("fog",), "surface": ("surface",), "depth": ("depth",),
          "cost": ("fill", "shaded")}


def needed_fields(opts: FrameOptions) -> tuple:
    """The RenderResult fields a frame's files need (shaded always: the stats line counts it)."""
    out = [f for layer in opts.layers for f in FIELDS[layer.name]]
    if opts.preview is not None:
        out.append("beauty")
    out.append("shaded")
    return tuple(dict.fromkeys(out))


def exr_channels(host: dict, opts: FrameOptions) -> tuple:
    """(channels, names stored as half) of the chosen layers from the host arrays."""
    chans, half = {}, set()
    for layer in opts.layers:
        names = LAYERS[layer.name]
        if layer.name == "cost":
            arrays = [host["fill"], host["shaded"]]
        elif len(names) == 1:
            arrays = [host[layer.name]]
        else:
            arrays = [host[layer.name][..., i] for i in range(3)]
        for name, a in zip(names, arrays):
            chans[name] = np.ascontiguousarray(a, dtype=np.float32)
            if layer.half:
                half.add(name)
    return chans, half


def write_frame(path: str, host: dict, opts: FrameOptions, header: dict, preview: str | None,
                exposure: float | None, threads: int | None = None) -> float | None:
    """The frame's EXR and, with ``preview``, its PNG (exposure None: this frame's own, returned)."""
    chans, half = exr_channels(host, opts)
    if preview is not None and exposure is None:
        exposure = io.auto_exposure(host["beauty"])
        header = dict(header, fogvol_exposure=repr(float(exposure)))  # a string: exact
    io.write_exr(path, chans, header, half=half, compression=opts.compression, threads=threads)
    if preview is not None:
        io.write_png(preview, host["beauty"], exposure, text={"fogvol_key": header.get("fogvol_key", ""),
                                                               "fogvol_exposure": repr(float(exposure))})
    return exposure


class Readback:
    """A ring of host buffers the frames' layers are copied into (see the module's docstring)."""

    def __init__(self, device, slots: int):
        import warp as wp

        self.device = wp.get_device(device)
        self.ring: list = [None] * slots

    def start(self, result, slot: int, fields: tuple):
        """Queue the copy of ``fields`` of a to_host=False result; returns a function that waits for
        it and gives the host arrays."""
        import warp as wp

        if not self.device.is_cuda:
            host = {f: getattr(result, f).numpy().copy() for f in fields}
            return lambda: host
        bufs = self.ring[slot]
        if bufs is None or any(bufs[f].shape != getattr(result, f).shape for f in fields if f in bufs) \
                or set(bufs) != set(fields):
            bufs = self.ring[slot] = {f: wp.empty_like(getattr(result, f), device="cpu", pinned=True)
                                      for f in fields}
        stream = wp.get_stream(self.device)  # the frame's kernels ran on it: the copies queue behind
        for f in fields:
            wp.copy(bufs[f], getattr(result, f), stream=stream)
        event = stream.record_event(wp.Event(self.device))

        def wait():
            wp.synchronize_event(event)
            return {f: bufs[f].numpy() for f in fields}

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

