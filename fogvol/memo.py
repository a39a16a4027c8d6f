"""One bounded memo for the host values a moving light needs every frame though they depend only
on what stays: a matrix's inverse, a light shape's half-spaces, the medium's and a light's
rounded constants. Each is kept by the exact values it is made from."""

from __future__ import annotations

from typing import Callable, Hashable


class Memo:
    """``make()``'s value kept by ``key``, at most ``limit`` of them: when full it is emptied, the
    callers' keys repeat frame after frame, so that costs one remaking of each."""

    def __init__(self, limit: int):
        self.limit = limit
        self._kept: dict = {}

    def get(self, key: Hashable, make: Callable):
        hit = self._kept.get(key)
        if hit is None:
            if len(self._kept) >= self.limit:
                self._kept.clear()
            hit = self._kept[key] = make()
        return hit

    def clear(self):
        self._kept.clear()

    def __len__(self) -> int:
        return len(self._kept)


def read_only(a):
    """``a`` (a NumPy array) made read-only: a kept array is shared by every caller."""
    a.flags.writeable = False
    return a
