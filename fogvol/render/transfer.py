"""A frame's small transfers between the host and the device, through pinned memory on a GPU.

A copy from pageable host memory is made synchronously through a staging buffer, and behind
queued kernels it took 0.046 ms for 1 KB on an H200 against 0.012 ms from pinned memory (the
upload table of bench/moving_profile.py), and a read-back into a new array waits for everything
queued before it. The placement's upload and read-back (fogvol.render.setup.place_lights) go
through kept pinned buffers instead, so a frame allocates none; on a CPU they are one array.
"""

from __future__ import annotations

import numpy as np
import warp as wp


class Staging:
    """An array (of floats or float vectors) on the host and its twin on the device, kept at the
    largest size asked for: a frame's small upload and read-back with no allocation, through
    pinned memory on a GPU, so that both are queued with the kernels and the host waits only for
    the read-back's event (on a CPU the two are one array)."""

    def __init__(self, device, dtype=float):
        self.device, self.dtype = device, dtype
        self.host = self.dev = self.view = None  # view: the host array's NumPy view
        self._event = None  # recorded after the last download

    def reserve(self, n: int) -> np.ndarray:
        """The host side's first ``n`` values, to fill (their device twin: ``self.dev``)."""
        if self.host is None or self.host.shape[0] < n:
            cuda = self.device.is_cuda
            self.host = wp.empty(max(n, 64), dtype=self.dtype, device="cpu", pinned=cuda)
            self.dev = wp.empty(self.host.shape[0], dtype=self.dtype, device=self.device) if cuda else self.host
            self.view = self.host.numpy()  # (n,) or, of vectors, (n, length)
        return self.view[:n]

    def upload(self, n: int):
        if self.dev is not self.host:
            wp.copy(self.dev, self.host, count=n)

    def download(self, n: int):
        """Queue the device's first ``n`` values back to the host (see wait)."""
        if self.dev is not self.host:
            wp.copy(self.host, self.dev, count=n)
            self._event = wp.get_stream(self.device).record_event()

    def wait(self):
        """Wait for what download queued (and the work before it), not for what was queued since."""
        if self.dev is not self.host:
            wp.synchronize_event(self._event)
