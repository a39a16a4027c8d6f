"""Scenes: camera, homogeneous medium, diffuse meshes and Überlights, from TOML or from Python.

A scene file is TOML; every table maps onto one dataclass here, unknown keys are errors, and every
error names the file, the field path (``light[1].roundness``) and the value.
"""

from __future__ import annotations

import gc
import math
import os
import stat
import tomllib
from dataclasses import dataclass, field, fields as dc_fields

import numpy as np

from . import fields as F
from .constants import FOG_SCALES, MAX_AA, PLACEMENTS, PRECISIONS, ROUNDINGS
from .animation import Animation, key_values, parse_animation, split_tracks
from .errors import FieldError, FogvolError, show
from .light import Blocker, ShadowMap, Uberlight

MAX_PIXELS = 1 << 25  # 33.5 Mpixels (8K UHD): the frame's buffers then take about 4 GB
MAX_SCENE_BYTES = 1 << 20  # a scene file is text: 1 MiB is far beyond any hand-written one
MAX_SIGMA = 1.0e6  # 1/m: an optical depth of 1e6 in a metre (stiff media included)
MAX_SCALE, MIN_SCALE = 1.0e6, 1.0e-6  # a mesh's scale factors
MAX_TRIANGLES = 1 << 23  # 8.4 M triangles a mesh
MAX_MESH_BYTES = 1 << 29  # 512 MiB


@dataclass
class Camera:
    position: tuple = (0.0, 0.0, 0.0)
    look_at: tuple = (0.0, 0.0, -1.0)
    up: tuple | None = None
    fov: float = 45.0  # vertical, degrees
    resolution: tuple = (640, 360)
    near: float = 0.01
    far: float = 1000.0

    def __post_init__(self):
        self.position = F.point("position", self.position)
        self.look_at = F.point("look_at", self.look_at)
        self.up = None if self.up is None else F.point("up", self.up)
        self.fov = F.real("fov", self.fov, 0.01, 179.0)
        self.resolution = resolution("resolution", self.resolution)
        self.near = F.real("near", self.near, 1.0e-6, 1.0e6)
        self.far = F.real("far", self.far, 0.0, F.LENGTH, lo_open=True)
        if self.far <= self.near:
            raise FieldError("far", self.far, f"must be > near ({self.near:g})")
        # x right, y up, z backwards (the camera looks along -z): a right-handed view frame
        m = F.unit_frame("look_at", self.position, self.look_at, self.up)
        self.to_world = m.copy()
        self.to_world[:3, 2] = -m[:3, 2]

    @property
    def width(self) -> int:
        return self.resolution[0]

    @property
    def height(self) -> int:
        return self.resolution[1]

    @property
    def forward(self) -> np.ndarray:
        return -self.to_world[:3, 2]

    @property
    def tan_half_fov(self) -> float:
        return math.tan(math.radians(self.fov) * 0.5)

    def pixel_directions(self) -> np.ndarray:
        """(H, W, 3) world directions through pixel centres, scaled to unit view depth (float64)."""
        w, h = self.resolution
        t = self.tan_half_fov
        sx = (2.0 * (np.arange(w) + 0.5) / w - 1.0) * t * w / h
        sy = (1.0 - 2.0 * (np.arange(h) + 0.5) / h) * t
        r, u, f = self.to_world[:3, 0], self.to_world[:3, 1], self.forward
        return f[None, None, :] + sx[None, :, None] * r[None, None, :] + sy[:, None, None] * u[None, None, :]

    def replace(self, **changes) -> "Camera":
        return _replace(self, changes)


def resolution(name: str, value) -> tuple[int, int]:
    if isinstance(value, str):
        parts = value.lower().split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise FieldError(name, value, "must be WxH, e.g. 640x360")
        value = (int(parts[0]), int(parts[1]))
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise FieldError(name, value, "must be [width, height]")
    w = F.integer(f"{name}[0]", value[0], 1, 16384)
    h = F.integer(f"{name}[1]", value[1], 1, 16384)
    if w * h > MAX_PIXELS:
        raise FieldError(name, value, f"more than {MAX_PIXELS} pixels")
    return (w, h)


@dataclass
class Medium:
    """Homogeneous medium. Give sigma_s and sigma_a, or sigma_t and albedo (1/metre)."""

    sigma_s: float | None = None
    sigma_a: float | None = None
    sigma_t: float | None = None
    albedo: float | None = None
    g: float = 0.0  # Henyey-Greenstein asymmetry

    def __post_init__(self):
        by_parts = self.sigma_s is not None or self.sigma_a is not None
        by_total = self.sigma_t is not None or self.albedo is not None
        if by_parts and by_total:
            raise FieldError("sigma_t", self.sigma_t, "give either sigma_s and sigma_a, or sigma_t and albedo")
        if by_total:
            st = F.real("sigma_t", 0.0 if self.sigma_t is None else self.sigma_t, 0.0, MAX_SIGMA)
            al = F.real("albedo", 1.0 if self.albedo is None else self.albedo, 0.0, 1.0)
            self.sigma_t, self.albedo = st, al
            self.sigma_s, self.sigma_a = st * al, st * (1.0 - al)
        else:
            self.sigma_s = F.real("sigma_s", 0.0 if self.sigma_s is None else self.sigma_s, 0.0, MAX_SIGMA)
            self.sigma_a = F.real("sigma_a", 0.0 if self.sigma_a is None else self.sigma_a, 0.0, MAX_SIGMA)
            self.sigma_t = self.sigma_s + self.sigma_a
            self.albedo = self.sigma_s / self.sigma_t if self.sigma_t > 0 else 1.0
        self.g = F.real("g", self.g, -0.999, 0.999)

    def replace(self, **changes) -> "Medium":
        base = {"sigma_s": self.sigma_s, "sigma_a": self.sigma_a, "g": self.g}
        if "sigma_t" in changes or "albedo" in changes:
            base = {"sigma_t": self.sigma_t, "albedo": self.albedo, "g": self.g}
        base.update(changes)
        return Medium(**base)


def transform_matrix(translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0), scale=1.0) -> np.ndarray:
    """T · Rz · Ry · Rx · S (rotate in degrees about x, then y, then z)."""
    ax, ay, az = (math.radians(a) for a in rotate)
    cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    s = np.diag(np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)))
    m = np.eye(4)
    m[:3, :3] = rz @ ry @ rx @ s
    m[:3, 3] = translate
    return m


@dataclass
class Mesh:
    """A diffuse triangle mesh: a file trimesh reads (OBJ, PLY, STL, GLB, ...) or arrays / a trimesh."""

    file: str | None = None
    albedo: tuple = (0.7, 0.7, 0.7)
    translate: tuple = (0.0, 0.0, 0.0)
    rotate: tuple = (0.0, 0.0, 0.0)
    scale: object = 1.0
    matrix: object = None
    vertices: object = None
    faces: object = None
    mesh: object = None  # a trimesh.Trimesh
    base_dir: str = ""

    def __post_init__(self):
        if self.file is not None and not isinstance(self.file, str):
            raise FieldError("file", self.file, "must be a file name")
        self.albedo = F.color("albedo", self.albedo, 1.0)
        self.translate = F.point("translate", self.translate)
        self.rotate = F.vector("rotate", self.rotate, 3, -1.0e6, 1.0e6)
        if isinstance(self.scale, (list, tuple, np.ndarray)):
            self.scale = F.vector("scale", self.scale, 3, -MAX_SCALE, MAX_SCALE)
        else:
            self.scale = F.real("scale", self.scale, -MAX_SCALE, MAX_SCALE)
        if not np.all(np.abs(np.asarray(self.scale)) >= MIN_SCALE):
            raise FieldError("scale", self.scale, f"must be non-zero (magnitude at least {MIN_SCALE:g})")
        if self.matrix is not None:
            m = F.matrix4("matrix", self.matrix)
            if abs(np.linalg.det(m[:3, :3])) < 1e-12:
                raise FieldError("matrix", self.matrix, "must be invertible")
            self.to_world = m
        else:
            self.to_world = transform_matrix(self.translate, self.rotate, self.scale)
        sources = sum(x is not None for x in (self.file, self.vertices, self.mesh))
        if sources != 1:
            raise FieldError("file", self.file, "give exactly one of file, vertices+faces or mesh")
        self._geometry = None

    def replace(self, **changes) -> "Mesh":
        keep = {f.name: getattr(self, f.name) for f in dc_fields(self)}
        if any(k in changes for k in ("translate", "rotate", "scale")) and "matrix" not in changes:
            keep["matrix"] = None
        keep.update(changes)
        return Mesh(**keep)

    def geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space (V, 3) float64 vertices and (F, 3) int32 faces, loaded once."""
        if self._geometry is None:
            v, f = self._local_geometry()
            vh = np.c_[v, np.ones(len(v))] @ self.to_world.T
            if len(vh) and not np.abs(vh[:, :3]).max() <= F.LENGTH:
                raise FieldError("file" if self.file else "vertices", self.file or "array",
                                 f"placed, its vertices must lie within {F.LENGTH:g} m of the origin")
            self._geometry = (np.ascontiguousarray(vh[:, :3]), np.ascontiguousarray(f, dtype=np.int32))
        return self._geometry

    def _local_geometry(self):
        if self.vertices is not None:
            if self.faces is None:
                raise FieldError("faces", None, "vertices need faces")
            return _checked_arrays(np.asarray(self.vertices, dtype=np.float64), np.asarray(self.faces), "vertices",
                                   "array")
        if self.mesh is not None:
            return _checked_arrays(np.asarray(self.mesh.vertices, dtype=np.float64), np.asarray(self.mesh.faces),
                                   "mesh", "trimesh")
        return load_mesh_file(os.path.join(self.base_dir, self.file), self.file)


def _checked_arrays(v: np.ndarray, f: np.ndarray, name: str, shown):
    """(V, 3) vertices and (F, 3) faces, finite, within +-LENGTH, faces indexing the vertices;
    ``shown``: the value to name in a message (the file as given, or the field)."""
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise FieldError(name, shown, f"needs (V, 3) vertices and (F, 3) faces, not {v.shape} and {f.shape}")
    if len(f) > MAX_TRIANGLES:
        raise FieldError(name, shown, f"{len(f)} triangles: at most {MAX_TRIANGLES}")
    if not np.all(np.isfinite(v)):
        raise FieldError(name, shown, "vertices must be finite")
    if len(v) and np.abs(v).max() > F.LENGTH:
        raise FieldError(name, shown, f"vertices must lie within {F.LENGTH:g} m of the origin")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise FieldError(name, shown, "face indices out of range")
    return v, f


_MESH_FILES: dict = {}


def load_mesh_file(path: str, shown: str):
    """A mesh file's (vertices, faces), read once per file version."""
    if not os.path.isfile(path):
        raise FieldError("file", shown, f"no such mesh file ({path})")
    key = (os.path.abspath(path), os.path.getmtime(path))
    if key not in _MESH_FILES:
        _MESH_FILES[key] = _read_mesh_file(path, shown)
    return _MESH_FILES[key]


def _read_mesh_file(path: str, shown: str):
    import trimesh  # heavy import, only when a scene has mesh files

    if os.path.getsize(path) > MAX_MESH_BYTES:
        raise FieldError("file", shown, f"mesh file over {MAX_MESH_BYTES >> 20} MiB")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 (trimesh raises many types for unreadable files)
        # what trimesh says of a damaged file is its reason; a missing optional module (its text
        # decoder) or an internal error is not the user's to read
        why = (f" ({exc})".split("\n")[0][:160] if isinstance(exc, (ValueError, KeyError, OSError))
               and not isinstance(exc, ImportError) else "")
        raise FieldError("file", shown, f"cannot read mesh{why}: not an OBJ, PLY, STL, GLB or other file trimesh "
                                        f"reads") from None
    if not hasattr(loaded, "faces") or len(loaded.faces) == 0:
        raise FieldError("file", shown, "mesh has no triangles")
    return _checked_arrays(np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces), "file", shown)


@dataclass
class RenderSettings:
    planes: int = 128
    precision: str = "fp32"  # "fp32", "fp24" (s16e7, the R3x0 pixel pipe) or "fp16"
    rounding: str = "nearest"  # fp24/fp16 rounding: "nearest" (ties to even) or "truncate"
    jitter: bool = True  # per-pixel interleaved plane offsets: slab staircases become a fine dither
    placement: str = "auto"  # "uniform", "equiangular" (planes crowd at the light) or "auto" (per light)
    exact_slabs: bool = True  # slabs integrate a radial light's inverse-square falloff exactly (docs/model.md)
    shadow_samples: int = 1  # N > 1: a slab a shadow edge crosses takes the mean of N unoccluded fractions
    fog_scale: float = 1.0  # the planes shaded at 1, 1/2 or 1/4 of the output resolution, then upsampled
    aa: int = 1  # N: N x N primary rays and depth per pixel, surfaces lit adaptively (anti-aliasing), 1..4
    background: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        self.planes = F.integer("planes", self.planes, 1, 65536)
        self.precision = F.choice("precision", self.precision, PRECISIONS)
        self.rounding = F.choice("rounding", self.rounding, ROUNDINGS)
        self.jitter = F.boolean("jitter", self.jitter)
        self.placement = F.choice("placement", self.placement, PLACEMENTS)
        self.exact_slabs = F.boolean("exact_slabs", self.exact_slabs)
        self.shadow_samples = F.integer("shadow_samples", self.shadow_samples, 1, 16)
        self.fog_scale = F.real("fog_scale", self.fog_scale, 0.0, 1.0)
        if self.fog_scale not in FOG_SCALES:
            raise FieldError("fog_scale", self.fog_scale, "must be 1, 0.5 or 0.25")
        self.aa = F.integer("aa", self.aa, 1, MAX_AA)
        self.background = F.color("background", self.background, F.BIG)

    def replace(self, **changes) -> "RenderSettings":
        return _replace(self, changes)


@dataclass
class Scene:
    camera: Camera = field(default_factory=Camera)
    medium: Medium = field(default_factory=lambda: Medium(sigma_s=0.1, sigma_a=0.0))
    lights: list = field(default_factory=list)
    meshes: list = field(default_factory=list)
    render: RenderSettings = field(default_factory=RenderSettings)
    path: str | None = None  # the file it came from, for messages
    animation: Animation | None = None  # keyframed parameters, frame rate and range

    def __post_init__(self):
        for name, cls in (("camera", Camera), ("medium", Medium), ("render", RenderSettings)):
            if not isinstance(getattr(self, name), cls):
                raise FieldError(name, getattr(self, name), f"must be a {cls.__name__}")
        for name, cls in (("lights", Uberlight), ("meshes", Mesh)):
            items = getattr(self, name)
            if not isinstance(items, (list, tuple)) or not all(isinstance(x, cls) for x in items):
                raise FieldError(name, items, f"must be a list of {cls.__name__}")
            setattr(self, name, list(items))

    def replace(self, **changes) -> "Scene":
        return _replace(self, changes)

    @property
    def animated(self) -> bool:
        return self.animation is not None and bool(self.animation.tracks)

    def at(self, time: float) -> "Scene":
        """The scene with every track evaluated at ``time`` (seconds); a value the tracks make
        invalid there is a one-line error naming the file, the field and the time."""
        if not self.animated:
            return self
        groups: dict = {}
        for (kind, index, name), track in self.animation.tracks.items():
            groups.setdefault((kind, index), {})[name] = track.at(time)
        cam, med = self.camera, self.medium
        lights, meshes = list(self.lights), list(self.meshes)
        for (kind, index), changes in groups.items():
            where = kind if index is None else f"{kind}[{index}]"
            try:
                if kind == "camera":
                    cam = cam.replace(**changes)
                elif kind == "medium":
                    med = med.replace(**changes)
                elif kind == "light":
                    lights[index] = lights[index].replace(**changes)
                elif kind == "mesh":
                    meshes[index] = meshes[index].replace(**changes)
            except FieldError as e:
                err = e.located(self.path, where)
                err.reason = f"{err.reason} (the animation at t = {time:g} s)"
                raise err from None
        return _replace(self, dict(camera=cam, medium=med, lights=lights, meshes=meshes))

    def frame(self, n: int) -> "Scene":
        return self.at(self.animation.time(n)) if self.animation else self

    def files(self) -> list:
        """The files the scene reads besides its scene file: meshes and slides (real paths)."""
        out = [os.path.realpath(os.path.join(m.base_dir, m.file)) for m in self.meshes if m.file]
        out += [os.path.realpath(light.cookie) for light in self.lights if isinstance(light.cookie, str)]
        return list(dict.fromkeys(out))

    def geometry(self):
        """All meshes in world space: vertices (V, 3), faces (F, 3), per-face albedo (F, 3)."""
        vs, fs, albs, base = [], [], [], 0
        for i, m in enumerate(self.meshes):
            try:
                v, f = m.geometry()
            except FieldError as e:
                raise e.located(self.path, f"mesh[{i}]") from None
            vs.append(v)
            fs.append(f + base)
            albs.append(np.broadcast_to(np.asarray(m.albedo, dtype=np.float32), (len(f), 3)))
            base += len(v)
        if not vs:
            return np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 3), np.float32)
        return np.concatenate(vs), np.concatenate(fs).astype(np.int32), np.concatenate(albs)


def _replace(obj, changes):
    keep = {f.name: getattr(obj, f.name) for f in dc_fields(obj)}
    keep.update(changes)
    return type(obj)(**keep)


# --------------------------------------------------------------------------------------------------
# TOML
# --------------------------------------------------------------------------------------------------

_TOP = {"camera", "medium", "render", "light", "mesh", "animation"}
NOT_ANIMATED = {"resolution"}  # integer fields: a track would interpolate them between integers


def _allowed(cls, exclude=()):
    return {f.name for f in dc_fields(cls)} - set(exclude)


def _build(cls, table, file, where, allowed, required=(), extra=None, tracks=None, track_key=None):
    """Build ``cls`` from a TOML table; fields given as tracks (animation keys) go to ``tracks``
    under (track_key..., field) after every key value has been checked."""
    if not isinstance(table, dict):
        raise FogvolError("must be a table", file=file, field=where, value=table)
    for key in table:
        if key not in allowed:
            raise FogvolError("unknown field", file=file, field=f"{where}.{key}", value=table[key])
    for key in required:
        if key not in table:
            raise FogvolError("missing required field", file=file, field=f"{where}.{key}", value=None)
    static, found = split_tracks(table, file, where)
    fixed = [name for name in found if tracks is None or name in NOT_ANIMATED]
    if fixed:
        raise FogvolError("cannot be animated", file=file, field=f"{where}.{fixed[0]}", value=table[fixed[0]])
    kwargs = dict(static)
    kwargs.update(extra or {})
    try:
        obj = cls(**kwargs)
    except FieldError as e:
        raise e.located(file, where) from None
    for name, track in found.items():
        for i, value in enumerate(key_values(track)):
            try:
                cls(**{**kwargs, name: value})
            except FieldError as e:
                if e.field == name or e.field.startswith(name + "["):
                    raise FogvolError(e.reason, file=file, field=f"{where}.{name}.keys[{i}]", value=value) from None
                raise FogvolError(f"{e.reason} (with {name} = {show(value)} at its key {i})", file=file,
                                  field=f"{where}.{e.field}", value=e.value) from None
        tracks[track_key + (name,)] = track
    return obj


def _frame_keys(table, file, where):
    if "matrix" in table and any(k in table for k in ("position", "aim", "up")):
        raise FogvolError("give either matrix or position/aim/up", file=file, field=f"{where}.matrix",
                          value=table["matrix"])


def _list_of_tables(items, file, field):
    """``items`` (a table or an array of tables, [[field]]) as a list of tables."""
    if isinstance(items, dict):
        items = [items]
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise FogvolError(f"must be an array of tables ([[{field}]])", file=file, field=field, value=items)
    return items


def scene_from_dict(doc: dict, file: str = "<scene>", base_dir: str = "") -> Scene:
    for key in doc:
        if key not in _TOP:
            raise FogvolError("unknown table", file=file, field=key, value=doc[key])
    if "camera" not in doc:
        raise FogvolError("missing required table [camera]", file=file, field="camera", value=None)
    if "medium" not in doc:
        raise FogvolError("missing required table [medium]", file=file, field="medium", value=None)
    anim = parse_animation(doc.get("animation", {}), file)
    tracks = anim.tracks
    camera = _build(Camera, doc["camera"], file, "camera", _allowed(Camera), required=("position", "look_at"),
                    tracks=tracks, track_key=("camera", None))
    medium = _build(Medium, doc["medium"], file, "medium", _allowed(Medium), tracks=tracks,
                    track_key=("medium", None))
    render = _build(RenderSettings, doc.get("render", {}), file, "render", _allowed(RenderSettings))

    lights = []
    for i, t in enumerate(_list_of_tables(doc.get("light", []), file, "light")):
        where = f"light[{i}]"
        _frame_keys(t, file, where)
        t = dict(t)
        shadow_t = t.pop("shadow", {})
        blockers_t = _list_of_tables(t.pop("blocker", []), file, f"{where}.blocker")
        shadow = _build(ShadowMap, shadow_t, file, f"{where}.shadow", _allowed(ShadowMap))
        blockers = []
        for j, bt in enumerate(blockers_t):
            _frame_keys(bt, file, f"{where}.blocker[{j}]")
            blockers.append(_build(Blocker, bt, file, f"{where}.blocker[{j}]", _allowed(Blocker)))
        if isinstance(t.get("cookie"), str):
            given = t["cookie"]
            t["cookie"] = os.path.join(base_dir, given)
            if not os.path.isfile(t["cookie"]):
                raise FogvolError(f"no such cookie file ({t['cookie']})", file=file, field=f"{where}.cookie",
                                  value=given)
        lights.append(_build(Uberlight, t, file, where, _allowed(Uberlight, {"blockers", "shadow"}),
                             required=("position",), extra={"shadow": shadow, "blockers": blockers},
                             tracks=tracks, track_key=("light", i)))

    meshes = []
    for i, t in enumerate(_list_of_tables(doc.get("mesh", []), file, "mesh")):
        where = f"mesh[{i}]"
        allowed = _allowed(Mesh, {"base_dir", "vertices", "faces", "mesh"})
        m = _build(Mesh, t, file, where, allowed, required=("file",), extra={"base_dir": base_dir},
                   tracks=tracks, track_key=("mesh", i))
        meshes.append(m)

    scene = Scene(camera=camera, medium=medium, lights=lights, meshes=meshes, render=render, path=file,
                  animation=anim if ("animation" in doc or tracks) else None)
    if tracks:
        check_animation(scene)
    return scene


def check_animation(scene: Scene, samples: int = 8):
    """Every value the tracks take, not only at their keys: the scene between every pair of
    successive key times (of all tracks together) at ``samples`` points, a mesh's scale for a
    sign change within a segment, and every key time itself. Before any frame is rendered."""
    tracks = scene.animation.tracks
    for (kind, index, name), tr in tracks.items():
        if name == "scale" and len(tr.values) > 1:
            v = tr.values.reshape(len(tr.values), -1)
            for k in range(len(v) - 1):  # (each key is non-zero already: a sign change crosses 0)
                if np.any(v[k] * v[k + 1] < 0.0):
                    raise FogvolError(f"passes through 0 between keys {k} and {k + 1}: a scale must stay non-zero",
                                      file=scene.path, field=f"{kind}[{index}].scale", value=tr.values[k:k + 2].tolist())
    times = np.unique(np.concatenate([tr.times for tr in tracks.values()]))
    for a, b in zip(times[:-1], times[1:]):
        for u in np.arange(1, samples) / samples:
            scene.at(float(a + u * (b - a)))
    for t in times:
        scene.at(float(t))


def _read_text(path: str) -> str:
    """The scene file's text: a regular file (not a FIFO or a device) of at most MAX_SCENE_BYTES."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FogvolError("no such scene file", file=path) from None
    except OSError as exc:
        raise FogvolError(f"cannot read scene file: {exc.strerror or exc}", file=path) from None
    if stat.S_ISDIR(st.st_mode):
        raise FogvolError("is a directory, not a scene file", file=path)
    if not stat.S_ISREG(st.st_mode):
        raise FogvolError("is not a regular file (a FIFO, a socket or a device)", file=path)
    if st.st_size > MAX_SCENE_BYTES:
        raise FogvolError(f"scene file of {st.st_size} bytes: at most {MAX_SCENE_BYTES}", file=path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_SCENE_BYTES + 1)
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise FogvolError("is not UTF-8 text", file=path) from None
    except OSError as exc:
        raise FogvolError(f"cannot read scene file: {exc.strerror or exc}", file=path) from None


def _parse_toml(text: str, path: str) -> dict:
    # Nesting too deep for the stack ends in a RecursionError inside tomllib. The collector is
    # off meanwhile: run at that depth, any object's __del__ (a Warp array's, a mesh's) would
    # fail too, and Python would print each failure to stderr beside the one-line error.
    collecting = gc.isenabled()
    gc.disable()
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise FogvolError("malformed TOML: nested too deeply", file=path) from None
    except Exception as exc:  # noqa: BLE001 (TOMLDecodeError, and ValueError for integers of over 4300 digits)
        raise FogvolError(f"malformed TOML: {exc}".split("\n")[0][:200], file=path) from None
    finally:
        if collecting:
            gc.enable()


def load_scene(path: str) -> Scene:
    """Read and validate a scene file; meshes load lazily but are checked for existence here."""
    doc = _parse_toml(_read_text(path), path)
    scene = scene_from_dict(doc, file=path, base_dir=os.path.dirname(os.path.abspath(path)))
    for i, m in enumerate(scene.meshes):
        full = os.path.join(m.base_dir, m.file)
        if not os.path.isfile(full):
            raise FogvolError(f"no such mesh file ({full})", file=path, field=f"mesh[{i}].file", value=m.file)
    return scene
