"""Keyframed scene parameters: time -> value tracks, and the scene at a given time.

In a scene file any numeric (or vector) field of a camera, the medium, a light or a mesh may be
a track instead of a value:

    intensity = { keys = [[0.0, 1.0], [2.5, 8.0]], interp = "smooth" }
    noiseoffset = { keys = [[0, [0, 0, 0]], [10, [3, 0, 0]]] }

``keys`` are [time in seconds, value] pairs in increasing time; ``interp`` is "linear" (default),
"smooth" (ease in and out between keys: C1, no overshoot) or "hold" (each value until the next
key). Before the first and after the last key the end values hold. The ``[animation]`` table
gives the frame rate and the frame range: ``fps = 24``, ``frames = [0, 239]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import FogvolError

INTERPS = ("linear", "smooth", "hold")
MAX_TIME = 1.0e9  # seconds: key times and the frame rate's reach
MAX_FPS = 1.0e4
MAX_FRAMES = 1_000_000  # frames of one sequence
MAX_FRAME = 1_000_000_000  # frame numbers
MAX_KEYS = 10_000


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass
class Track:
    times: np.ndarray
    values: np.ndarray  # (K,) or (K, n)
    interp: str = "linear"
    vector: bool = False

    def at(self, t: float):
        ts, vs = self.times, self.values
        if t <= ts[0]:
            v = vs[0]
        elif t >= ts[-1]:
            v = vs[-1]
        else:
            k = int(np.searchsorted(ts, t, side="right") - 1)
            u = (t - ts[k]) / (ts[k + 1] - ts[k])
            if self.interp == "hold":
                u = 0.0
            elif self.interp == "smooth":
                u = u * u * (3.0 - 2.0 * u)
            v = vs[k] + u * (vs[k + 1] - vs[k])
        return tuple(float(x) for x in v) if self.vector else float(v)


@dataclass
class Animation:
    fps: float = 24.0
    first: int = 0
    last: int = 0
    tracks: dict = field(default_factory=dict)  # (kind, index or None, field name) -> Track

    def time(self, frame: int) -> float:
        return frame / self.fps

    @property
    def frames(self) -> range:
        return range(self.first, self.last + 1)


def is_track(value) -> bool:
    return isinstance(value, dict) and "keys" in value


def parse_track(value, file, where) -> Track:
    for k in value:
        if k not in ("keys", "interp"):
            raise FogvolError("unknown field of a track (keys, interp)", file=file, field=f"{where}.{k}", value=value[k])
    interp = value.get("interp", "linear")
    if interp not in INTERPS:
        raise FogvolError("must be one of " + ", ".join(INTERPS), file=file, field=f"{where}.interp", value=interp)
    keys = value["keys"]
    if not isinstance(keys, list) or not keys or len(keys) > MAX_KEYS:
        raise FogvolError(f"must be a list of 1 to {MAX_KEYS} [time, value] pairs", file=file, field=f"{where}.keys",
                          value=keys)
    times, vals = [], []
    for i, kv in enumerate(keys):
        if not isinstance(kv, list) or len(kv) != 2:
            raise FogvolError("a key is [time, value]", file=file, field=f"{where}.keys[{i}]", value=kv)
        t, v = kv
        if not _is_number(t) or not abs(t) <= MAX_TIME:  # (compared as an int: no float overflow)
            raise FogvolError(f"key time must be a number of magnitude at most {MAX_TIME:g} s", file=file,
                              field=f"{where}.keys[{i}]", value=kv)
        if times and t <= times[-1]:
            raise FogvolError("key times must increase", file=file, field=f"{where}.keys[{i}]", value=kv)
        numbers = v if isinstance(v, list) else [v]
        if not numbers or not all(_is_number(x) for x in numbers) or \
                (isinstance(v, list) != isinstance(vals[0] if vals else v, list)) or \
                (vals and isinstance(v, list) and len(v) != len(vals[0])):
            raise FogvolError("key values must all be numbers, or all lists of numbers of the same length",
                              file=file, field=f"{where}.keys[{i}]", value=kv)
        times.append(float(t))
        vals.append(v)
    try:
        arr = np.array(vals, dtype=np.float64)
    except OverflowError:
        arr = np.array([np.inf])
    if not np.all(np.isfinite(arr)):
        raise FogvolError("key values must be finite numbers", file=file, field=f"{where}.keys", value=keys)
    return Track(np.array(times), arr, interp, isinstance(vals[0], list))


def split_tracks(table: dict, file, where):
    """(static table with each track replaced by its first value, {field: Track})."""
    static, tracks = {}, {}
    for k, v in table.items():
        if is_track(v):
            tr = parse_track(v, file, f"{where}.{k}")
            tracks[k] = tr
            static[k] = tr.at(tr.times[0])
        else:
            static[k] = v
    return static, tracks


def key_values(track: Track):
    return [track.at(t) for t in track.times]


def parse_animation(table, file) -> Animation:
    if not isinstance(table, dict):
        raise FogvolError("must be a table", file=file, field="animation", value=table)
    for k in table:
        if k not in ("fps", "frames"):
            raise FogvolError("unknown field", file=file, field=f"animation.{k}", value=table[k])
    fps = table.get("fps", 24.0)
    if not _is_number(fps) or not 0 < fps <= MAX_FPS:
        raise FogvolError(f"must be a number in (0, {MAX_FPS:g}]", file=file, field="animation.fps", value=fps)
    frames = table.get("frames", [0, 0])
    if (not isinstance(frames, list) or len(frames) != 2 or not all(isinstance(f, int) and not isinstance(f, bool)
                                                                    for f in frames) or frames[1] < frames[0]):
        raise FogvolError("must be [first, last] frame numbers", file=file, field="animation.frames", value=frames)
    check_frames(frames[0], frames[1], file, "animation.frames", frames)
    return Animation(fps=float(fps), first=frames[0], last=frames[1])


def check_frames(first: int, last: int, file, field, value):
    """Frame numbers within +-MAX_FRAME and at most MAX_FRAMES of them (before any list is made)."""
    if abs(first) > MAX_FRAME or abs(last) > MAX_FRAME:
        raise FogvolError(f"frame numbers must be within +-{MAX_FRAME}", file=file, field=field, value=value)
    if last - first + 1 > MAX_FRAMES:
        raise FogvolError(f"{last - first + 1} frames: at most {MAX_FRAMES} in one sequence", file=file, field=field,
                          value=value)
