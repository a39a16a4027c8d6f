"""Keys of scene objects, so that a Renderer reuses a light's set-up, its shadow map, the depth
buffer and whole recorded frames while what they were made from stays the same, and makes them
anew as soon as one field of a light, the camera or the medium changes (in place or not)."""

from __future__ import annotations

import operator

import numpy as np

_SCALARS = (float, int, str, bool, type(None))
PLACEMENT = frozenset(("position", "aim", "up", "matrix", "to_world"))  # a light's (see unplaced)
_UNPLACED: dict = {}  # SceneKeys.unplaced's key positions by an object's field names


def _key(obj):
    """A hashable snapshot of a scene object's fields (identity for large arrays), so that an object
    changed in place is not mistaken for the one cached. Taken every frame for every light, so the
    common field types are handled without recursion."""
    out = [type(obj)]
    for k, v in vars(obj).items():
        if k[0] == "_":
            continue
        t = type(v)
        if t in _SCALARS:
            out.append(v)
        elif t is tuple and all(type(x) in _SCALARS for x in v):
            out.append(v)
        else:
            out.append(_freeze(v))
    return tuple(out)


def _freeze(v):
    if isinstance(v, np.ndarray):
        return (v.shape, v.dtype.str, v.tobytes() if v.size <= 64 else id(v))
    if isinstance(v, (list, tuple)):
        return tuple(_freeze(x) for x in v)
    if hasattr(v, "__dataclass_fields__"):
        return _key(v)
    return v


class _Token:
    """A scene object's key with its hash kept: a frame's setup keys hash it once per frame."""
    __slots__ = ("key", "hash")

    def __init__(self, key):
        self.key = key
        self.hash = hash(key)

    def __hash__(self):
        return self.hash

    def __eq__(self, other):
        return self is other or (type(other) is _Token and self.hash == other.hash and self.key == other.key)


class SceneKeys:
    """The keys of scene objects (see _key), taken again only when one of an object's fields is not
    the object it was, or a mutable one (a small array, a list, a nested scene object) was changed
    in place: an unchanged light costs a comparison of its fields, not a snapshot of them."""

    def __init__(self):
        self._memo: dict = {}

    def _probe(self, v):
        # what shows an in-place change of a field whose object is the same (None: nothing can)
        t = type(v)
        if t is np.ndarray:
            return v.tobytes() if v.size <= 64 else None  # large arrays are keyed by identity
        if t is list:
            return (tuple(v), tuple(self._probe(x) for x in v))
        if t is tuple:
            probes = tuple(self._probe(x) for x in v)
            return None if all(p is None for p in probes) else probes
        if hasattr(v, "__dataclass_fields__"):
            return self(v)
        return None

    def _unchanged(self, v, p) -> bool:
        t = type(v)
        if t is np.ndarray:
            return v.tobytes() == p
        if t is list:
            return (len(v) == len(p[0]) and all(map(operator.is_, v, p[0]))
                    and all(q is None or self._unchanged(x, q) for x, q in zip(v, p[1])))
        if t is tuple:
            return all(q is None or self._unchanged(x, q) for x, q in zip(v, p))
        return self(v) is p

    def __call__(self, obj) -> _Token:
        fields = vars(obj)
        m = self._memo.get(id(obj))
        if m is not None and m[0] is obj:
            try:
                same = fields == m[1]  # values compared by identity first: no array is compared
            except ValueError:  # elementwise: an array field was replaced by another
                same = False
            if same and all(self._unchanged(fields[k], p) for k, p in m[2]):
                return m[3]
        if len(self._memo) > 1024:
            self._memo.clear()
        probes = tuple((k, p) for k, p in ((k, self._probe(v)) for k, v in fields.items()
                                          if type(v) not in _SCALARS) if p is not None)
        token = _Token(_key(obj))
        self._memo[id(obj)] = (obj, dict(fields), probes, token)  # obj is kept, so its id stays its own
        return token

    def unplaced(self, light) -> tuple:
        """The light's key without the fields that place it (position, aim, up, matrix and the
        to_world made of them): equal for a light that only moved."""
        names = tuple(vars(light))
        kept = _UNPLACED.get(names)
        if kept is None:  # the key's positions of the other fields (see _key), by the field names
            public = [k for k in names if k[0] != "_"]
            kept = _UNPLACED[names] = tuple(i + 1 for i, k in enumerate(public) if k not in PLACEMENT)
        key = self(light).key
        return tuple(key[i] for i in kept)
