"""Checks for the scalar, vector and choice fields of scene objects.

Every check returns the normalised value or raises :class:`FieldError` naming the field, so the
dataclasses, the TOML loader, the command line and the Python API share one definition of what is
valid. Every number is finite and bounded: a real field without a range of its own lies within
+-BIG, lengths within +-LENGTH, so that every quantity derived from them (products, squares,
ratios, the fp32 shader's constants) stays finite.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

from .errors import FieldError

BIG = 1.0e9  # the largest magnitude of a real field that has no range of its own
LENGTH = 1.0e7  # metres: positions, distances, depths (cutoff's default 1e6 included)
COUNT = 1 << 31  # integers


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise FieldError(name, value, "must be a number")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond any float
        raise FieldError(name, value, f"must be a finite number of magnitude at most {BIG:g}") from None
    if not math.isfinite(v):
        raise FieldError(name, value, "must be finite")
    return v


def real(name: str, value, lo: float | None = None, hi: float | None = None, *,
         lo_open: bool = False, hi_open: bool = False) -> float:
    v = _number(name, value)
    lo = -BIG if lo is None else lo
    hi = BIG if hi is None else hi
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise FieldError(name, value, f"must be {'>' if lo_open else '>='} {lo:g}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise FieldError(name, value, f"must be {'<' if hi_open else '<='} {hi:g}")
    return v


def integer(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (Integral, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise FieldError(name, value, "must be an integer")
    v = int(value)
    lo = -COUNT if lo is None else lo
    hi = COUNT if hi is None else hi
    if lo is not None and v < lo:
        raise FieldError(name, value, f"must be >= {lo}")
    if hi is not None and v > hi:
        raise FieldError(name, value, f"must be <= {hi}")
    return v


def boolean(name: str, value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise FieldError(name, value, "must be true or false")


def choice(name: str, value, options) -> str:
    if not isinstance(value, str) or value not in options:
        raise FieldError(name, value, "must be one of " + ", ".join(repr(o) for o in options))
    return value


def vector(name: str, value, n: int, lo: float | None = None, hi: float | None = None) -> tuple[float, ...]:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise FieldError(name, value, f"must be a list of {n} numbers")
    return tuple(real(f"{name}[{i}]", c, lo, hi) for i, c in enumerate(value))


def point(name: str, value) -> tuple[float, float, float]:
    """A position in metres (within +-LENGTH)."""
    return vector(name, value, 3, -LENGTH, LENGTH)


COLOR_MAX = 1.0e6


def color(name: str, value, hi: float = COLOR_MAX) -> tuple[float, float, float]:
    if isinstance(value, (Real, np.floating)) and not isinstance(value, bool):
        v = real(name, value, 0.0, hi)
        return (v, v, v)
    return vector(name, value, 3, 0.0, hi)


def matrix4(name: str, value) -> np.ndarray:
    arr = value
    if isinstance(arr, np.ndarray):
        arr = arr.tolist()
    if not isinstance(arr, (list, tuple)) or len(arr) != 4:
        raise FieldError(name, value, "must be a 4x4 matrix (a list of 4 rows of 4 numbers)")
    rows = [vector(f"{name}[{i}]", r, 4, -LENGTH, LENGTH) for i, r in enumerate(arr)]
    m = np.array(rows, dtype=np.float64)
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise FieldError(name, value, "last row must be [0, 0, 0, 1]")
    return m


def unit_frame(name: str, position, aim, up) -> np.ndarray:
    """Frame at ``position`` looking at ``aim``: columns x (right as seen along the aim), y (up), z (aim).

    The frame is left-handed on purpose, like RenderMan's shader space the Überlight formulas were
    written in: a slide projected through the light then reads the right way round.
    """
    p = np.asarray(position, dtype=np.float64)
    z = np.asarray(aim, dtype=np.float64) - p
    nz = np.linalg.norm(z)
    if not nz > 0.0:
        raise FieldError(name, tuple(aim), "aim point must differ from the position")
    z /= nz
    if up is None:  # y up, unless the frame looks straight up or down
        up = (0.0, 1.0, 0.0) if abs(z[1]) < 0.999 else (0.0, 0.0, -1.0)
    u = np.asarray(up, dtype=np.float64)
    x = np.cross(z, u)
    nx = np.linalg.norm(x)
    if not nx > 1e-9 * max(np.linalg.norm(u), 1e-300):
        raise FieldError("up", tuple(up), "must not be parallel to the aim direction")
    x /= nx
    y = np.cross(x, z)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, p
    return m


def rigid(name: str, m: np.ndarray) -> np.ndarray:
    r = m[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6):
        raise FieldError(name, m.tolist(), "must be rigid (orthonormal axes): shape a light with width/height")
    return m
