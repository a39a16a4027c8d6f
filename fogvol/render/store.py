"""What a Renderer keeps between frames, bounded: a light that moves every frame adds a set-up
and a shadow map a frame, and an unbounded store would hold every one of them (a 1024^2 map is
8 MB, a 4096^2 one 128 MB, on the device)."""

from __future__ import annotations

from collections import OrderedDict


class Kept(OrderedDict):
    """A dict that keeps its ``limit`` most recently used entries: ``get`` and ``put`` make an
    entry the newest; ``trim`` drops the oldest past the limit (called once a frame has looked up
    all it needs, so no entry a frame uses is dropped while it runs)."""

    def __init__(self, limit: int):
        super().__init__()
        self.limit = limit

    def get(self, key, default=None):
        if key not in self:
            return default
        self.move_to_end(key)
        return self[key]

    def put(self, key, value):
        self[key] = value
        self.move_to_end(key)

    def trim(self, keep: int = 0):
        """Drop the oldest entries past max(limit, keep)."""
        while len(self) > max(self.limit, keep):
            self.popitem(last=False)
