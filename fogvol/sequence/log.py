"""The stats log of a sequence: one JSON line per frame, in frame order, rewritten atomically.

A run's rendered frames replace their earlier lines; a frame it skips keeps its earlier line (or,
when there is none, gets one that says it was skipped). Each rewrite re-reads the file first, so
two runs that share a log keep each other's frames. The log is rewritten at most once a second
while frames come in, and at the end: a killed run leaves the log as it last wrote it, and the
next run completes it.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict

from .. import io

INTERVAL = 1.0  # seconds between rewrites while frames come in


def read_log(path: str) -> dict:
    """frame -> its line's fields, for the readable lines of a log (the last one of a frame wins)."""
    out = {}
    try:
        with open(path) as fh:
            for line in fh:
                try:
                    rec = json.loads(line)
                    out[int(rec["frame"])] = rec
                except (ValueError, KeyError, TypeError):
                    continue
    except (FileNotFoundError, IsADirectoryError, UnicodeDecodeError):
        pass
    return out


class StatsLog:
    def __init__(self, path: str | None):
        self.path = path
        self.rendered: dict = {}  # frame -> line, frames this run rendered
        self.skipped: dict = {}
        self._written = 0.0

    def record(self, result):
        rec = asdict(result)
        (self.skipped if result.skipped else self.rendered)[result.frame] = rec
        if time.monotonic() - self._written >= INTERVAL:
            self.write()

    def write(self):
        if self.path is None:
            return
        lines = read_log(self.path)
        for n, rec in self.skipped.items():
            lines.setdefault(n, rec)
        lines.update(self.rendered)
        text = "".join(json.dumps(lines[n]) + "\n" for n in sorted(lines))

        def write(tmp):
            with open(tmp, "w") as fh:
                fh.write(text)

        io.atomic_write(self.path, "stats log", write)
        self._written = time.monotonic()

    def close(self):
        self.write()
