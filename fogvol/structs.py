"""Warp structs filled faster than field by field: a copy of a kept struct, and a NumPy view of a
run of its float fields.

Setting a struct's field from Python costs a few microseconds (a conversion to its ctypes
field), and a light's frame and parameters have about eighty of them: for a light that moves
every frame that was a good part of the host's frame time on a GPU. Most of those fields are
the same every frame, so a moved light's structs are copies of kept ones with the fields that
changed set. Both helpers rest on Warp's struct instances holding one ctypes structure
(``_ctype``) whose vector and matrix fields the instance's attributes are views of, and whose
other fields it also keeps as attributes; tests/test_replay.py holds the structs they make to
ones set field by field, byte for byte.
"""

from __future__ import annotations

import ctypes

import numpy as np


def copy_struct(inst):
    """A copy of the struct instance ``inst``: its bytes, and the arrays and numbers its fields
    hold (a vector field's attribute is a view of the copy's own bytes)."""
    out = type(inst)()
    ctypes.memmove(ctypes.addressof(out._ctype), ctypes.addressof(inst._ctype), ctypes.sizeof(inst._ctype))
    for k, v in inst.__dict__.items():
        if k != "_ctype" and not isinstance(v, ctypes.Array):
            out.__dict__[k] = v
    return out


def float_run(struct, first: str, last: str) -> tuple[int, int]:
    """(byte offset, count) of the float32 values of ``struct``'s fields ``first`` to ``last``
    (a Warp struct type), which must be float vectors, matrices or scalars laid out one after
    another with no gap."""
    ct = struct.ctype
    names = list(struct.vars)
    run = names[names.index(first):names.index(last) + 1]
    start = end = getattr(ct, first).offset
    for name in run:
        field = getattr(ct, name)
        if field.offset != end:
            raise ValueError(f"{struct.key}: field {name} does not follow the one before it")
        if _element(_field_type(ct, name)) is not ctypes.c_float:
            raise ValueError(f"{struct.key}: field {name} is not made of float32 values")
        end += field.size
    return start, (end - start) // 4


def _field_type(ct, name: str):
    return dict(ct._fields_)[name]


def _element(t):
    # the scalar type of a ctypes scalar, vector or matrix type
    while isinstance(t, type) and issubclass(t, ctypes.Array):
        t = t._type_
    return t


def floats_of(inst, run: tuple[int, int]) -> np.ndarray:
    """A writable float32 view of ``inst``'s bytes over ``run`` (from float_run)."""
    offset, count = run
    return np.frombuffer(inst._ctype, dtype=np.float32, count=count, offset=offset)
