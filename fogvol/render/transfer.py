"""A frame's small transfers between the host and the device, through pinned memory on a GPU.

A copy from pageable host memory is made synchronously through a staging buffer, and behind
queued kernels it took 0.046 ms for 1 KB on an H200 against 0.012 ms from pinned memory (the
upload table of bench/moving_profile.py); a moving light's frame makes several. Both helpers
keep their pinned buffers, so a frame allocates none; on a CPU they are plain arrays.
"""

from __future__ import annotations

import numpy as np
import warp as wp


class Staging:
    """A float array on the host and its twin on the device, kept at the largest size asked for:
    a frame's small upload and read-back with no allocation, through pinned memory on a GPU, so
    that both are queued with the kernels and the host waits only for the read-back's event (on
    a CPU the two are one array)."""

    def __init__(self, device, dtype=float):
        self.device, self.dtype = device, dtype
        self.host = self.dev = None
        self.view = np.zeros(0, np.float32)

    def reserve(self, n: int) -> np.ndarray:
        """The host side's first ``n`` values, to fill (their device twin: ``self.dev``)."""
        if self.host is None or self.host.shape[0] < n:
            cuda = self.device.is_cuda
            self.host = wp.empty(max(n, 64), dtype=self.dtype, device="cpu", pinned=cuda)
            self.dev = wp.empty(self.host.shape[0], dtype=self.dtype, device=self.device) if cuda else self.host
            self.view = self.host.numpy()
            if self.view.ndim > 1:
                self.view = self.view.reshape(self.view.shape[0], -1)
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


class Uploads:
    """Small arrays a light's set-up keeps on the device (its planes' bounds, its chunk table),
    each copied from a kept pinned buffer whose last copy has completed (its event), so that the
    copy is queued behind the kernels rather than waited for."""

    LIMIT = 16  # pinned buffers kept

    def __init__(self, device):
        self.device = device
        self._kept: list = []  # [pinned wp.array, its dtype, the event of its last copy]

    def array(self, values: np.ndarray, dtype) -> wp.array:
        """``values`` (a contiguous array of ``dtype``'s scalars, one row per element) on the device."""
        n = values.shape[0]
        if not self.device.is_cuda:
            return wp.array(values, dtype=dtype, device=self.device)
        entry = self._free(n, dtype)
        host, _, event = entry
        host.numpy()[:n] = values
        out = wp.empty(n, dtype=dtype, device=self.device)
        wp.copy(out, host, count=n)
        wp.get_stream(self.device).record_event(event)
        return out

    def _free(self, n: int, dtype) -> list:
        for entry in self._kept:
            if entry[1] is dtype and entry[0].shape[0] >= n and entry[2].is_complete:
                return entry
        if len(self._kept) >= self.LIMIT:
            self._kept.pop(0)
        entry = [wp.empty(max(n, 256), dtype=dtype, device="cpu", pinned=True), dtype, wp.Event(self.device)]
        self._kept.append(entry)
        return entry
