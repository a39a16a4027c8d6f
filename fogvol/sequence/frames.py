"""What a sequence's frames are: their numbers and file names, the settings and layers they are
rendered with, and the key that says whether a frame on disk was rendered with them."""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass, field

from ..errors import FogvolError

# EXR layers: name -> channels
LAYERS = {
    "beauty": ("R", "G", "B"),
    "fog": ("fog.R", "fog.G", "fog.B"),
    "surface": ("surface.R", "surface.G", "surface.B"),
    "depth": ("depth.Z",),
    "cost": ("cost.fill", "cost.shaded"),
}
DEFAULT_LAYERS = tuple(LAYERS)  # every layer, as a single frame's EXR has
COLOUR = ("beauty", "fog", "surface")
# EXR compressions offered (docs/performance.md measures them); zip reads everywhere
COMPRESSIONS = ("none", "zip", "zips", "piz", "dwaa", "zstd")
DEFAULT_COMPRESSION = "zip"


@dataclass(frozen=True)
class Layer:
    name: str
    half: bool = False


def parse_layers(spec: str | None = None, half: bool = False) -> tuple:
    """``--layers``: comma-separated layer names, each optionally ``:half`` or ``:float``
    (default: every layer); ``half`` (``--half``): colour layers half unless given ``:float``."""
    if spec is None:
        return tuple(Layer(n, half and n in COLOUR) for n in DEFAULT_LAYERS)
    out = {}
    for item in spec.split(","):
        name, _, kind = item.strip().partition(":")
        if name not in LAYERS:
            raise FogvolError(f"unknown layer {name!r} (layers: {', '.join(LAYERS)})", field="--layers", value=spec)
        if kind not in ("", "half", "float"):
            raise FogvolError(f"a layer is NAME, NAME:half or NAME:float, not {item!r}", field="--layers", value=spec)
        if name in out:
            raise FogvolError(f"layer {name!r} is given twice", field="--layers", value=spec)
        out[name] = Layer(name, kind == "half" or (kind == "" and half and name in COLOUR))
    return tuple(out.values())


@dataclass(frozen=True)
class Channel:
    """One EXR channel of a frame: its name, the RenderResult field it comes from (a "cost"
    layer's two: fill, shaded), the field's lane (a colour layer's R, G, B; None for a scalar
    field) and whether it is stored as half."""

    name: str
    field: str
    lane: int | None
    half: bool


def stored_channels(layers: tuple) -> list:
    """The EXR channels of the chosen layers, in order."""
    out = []
    for layer in layers:
        names = LAYERS[layer.name]
        if layer.name == "cost":
            out += [Channel(n, f, None, layer.half) for n, f in zip(names, ("fill", "shaded"))]
        elif len(names) == 1:
            out.append(Channel(names[0], layer.name, None, layer.half))
        else:
            out += [Channel(n, layer.name, i, layer.half) for i, n in enumerate(names)]
    return out


# the [render] fields a run may override (FrameOptions, the command line)
RENDER_OVERRIDES = ("planes", "precision", "rounding", "jitter", "exact_slabs", "shadow_samples", "fog_scale", "aa")


@dataclass(frozen=True)
class FrameOptions:
    """How every frame of a sequence is rendered and written (None: the scene's own)."""

    planes: int | None = None
    precision: str | None = None
    rounding: str | None = None
    jitter: bool | None = None
    exact_slabs: bool | None = None
    shadow_samples: int | None = None
    fog_scale: float | None = None
    aa: int | None = None
    full: bool = False  # the kernel with every feature compiled in
    resolution: tuple | None = None
    device: str = "cpu"
    threads: int | None = None
    layers: tuple = field(default_factory=parse_layers)
    compression: str = DEFAULT_COMPRESSION
    preview: str | None = None  # a PNG name pattern (#s: the frame number), or None
    exposure: float | None = None  # the previews' exposure (None: measured once for the sequence)

    def render_overrides(self) -> dict:
        """The [render] fields these options set (Renderer.render's arguments)."""
        return {k: getattr(self, k) for k in RENDER_OVERRIDES if getattr(self, k) is not None}

    def replace(self, **changes) -> "FrameOptions":
        import dataclasses

        return dataclasses.replace(self, **changes)


@dataclass
class FrameResult:
    frame: int
    path: str
    seconds: float  # the frame, end to end (render, read-back, encoding and writing)
    fragments: int
    planes: int
    worker: str = ""
    skipped: bool = False
    render_seconds: float = 0.0  # the render call (on a GPU: its host work; the kernels run behind it)
    queue_seconds: float = 0.0  # waiting for a free writer slot (the writers are behind)
    readback_seconds: float = 0.0  # waiting for the layers' copy to the host (a writer thread's)
    write_seconds: float = 0.0  # encoding and writing the files
    exposure: float | None = None  # the preview's exposure


def frame_path(pattern: str, n: int) -> str:
    """'out/shaft_####.exr' -> 'out/shaft_0007.exr'; without #s the number goes before the extension."""
    m = list(re.finditer(r"#+", pattern))
    if m:
        last = m[-1]
        return pattern[:last.start()] + f"{n:0{len(last.group())}d}" + pattern[last.end():]
    root, ext = os.path.splitext(pattern)
    return f"{root}_{n:04d}{ext or '.exr'}"


def parse_frames(spec: str | None, scene) -> list:
    """``--frames``: N, A-B or a comma-separated list of those (default: the scene's range)."""
    if spec is None:
        if scene.animation is None:
            return [0]
        return list(scene.animation.frames)
    from ..animation import MAX_FRAMES, check_frames

    frames = []
    for part in spec.split(",")[:MAX_FRAMES]:
        part = part.strip()
        m = re.fullmatch(r"(-?\d{1,12})(?:-(-?\d{1,12}))?", part)
        if not m:
            raise FogvolError("frames are N, A-B or a comma-separated list of those", field="--frames", value=spec)
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise FogvolError("a frame range must not run backwards", field="--frames", value=spec)
        check_frames(a, b, None, "--frames", spec)
        if len(frames) + b - a + 1 > MAX_FRAMES:
            raise FogvolError(f"at most {MAX_FRAMES} frames in one sequence", field="--frames", value=spec)
        frames.extend(range(a, b + 1))
    return sorted(dict.fromkeys(frames))


def _file_digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sequence_key(scene_path: str, scene, opts: FrameOptions) -> str:
    """What determines every frame of the run but its number: the bytes of the scene file and of
    every file it reads, the settings the frames render with, the layers written, fogvol's
    version. A frame's key (``frame_key``) adds its number; its EXR header records it."""
    from .. import __version__

    rs = scene.render.replace(**opts.render_overrides())
    res = tuple(opts.resolution) if opts.resolution is not None else scene.camera.resolution
    h = hashlib.sha256()
    for path in [scene_path] + scene.files():
        h.update(f"{os.path.basename(path)}:{_file_digest(path)};".encode())
    settings = {k: getattr(rs, k) for k in RENDER_OVERRIDES + ("placement",)}
    settings.update(resolution=res, full=opts.full, layers=[(layer.name, layer.half) for layer in opts.layers],
                    version=__version__)
    h.update(repr(sorted(settings.items())).encode())
    return h.hexdigest()


def frame_key(base: str, n: int) -> str:
    return hashlib.sha256(f"{base}:{n}".encode()).hexdigest()[:32]
