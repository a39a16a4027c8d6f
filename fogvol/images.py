"""Slides (cookies) read from files: EXR (linear) or PNG, JPEG and the other formats Pillow reads
(sRGB, decoded to linear), as (H, W, 3) float32, with their size checked before they are decoded
and kept once per file version. No kernels here: the scene loader checks a light's slide with it.
"""

from __future__ import annotations

import os

import numpy as np

from .errors import FieldError

MAX_TEXELS = 1 << 24  # 16 Mtexels (4096 x 4096): a slide is a filter, not a photograph
MAX_TEXEL = 1.0e6  # a slide's largest value: the light's colour times it stays far from fp32's limit

_SLIDES: dict = {}


def load_cookie(path: str) -> np.ndarray:
    """The slide at ``path`` (checked: a readable image of at most MAX_TEXELS, texels finite and in
    [0, MAX_TEXEL]); read once per file version."""
    if not os.path.isfile(path):
        raise FieldError("cookie", path, "no such file")
    st = os.stat(path)
    key = (os.path.abspath(path), st.st_mtime_ns, st.st_size)
    if key not in _SLIDES:
        if len(_SLIDES) > 32:
            _SLIDES.clear()
        _SLIDES[key] = _read(path)
    return _SLIDES[key]


def _check_size(path: str, w: int, h: int):
    if w < 1 or h < 1:
        raise FieldError("cookie", path, "image has no pixels")
    if w * h > MAX_TEXELS:
        raise FieldError("cookie", path, f"image is {w}x{h} pixels: at most {MAX_TEXELS} (4096x4096)")


def _read(path: str) -> np.ndarray:
    try:
        img = _read_exr(path) if os.path.splitext(path)[1].lower() == ".exr" else _read_8bit(path)
    except FieldError:
        raise
    except Exception as exc:  # noqa: BLE001 (any failure of the image libraries is the file's)
        raise FieldError("cookie", path, f"cannot read image: {type(exc).__name__}: {exc}".split("\n")[0][:200])
    img = np.asarray(img, dtype=np.float32)
    if img.ndim != 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise FieldError("cookie", path, "image has no pixels")
    if not np.all(np.isfinite(img)) or np.any(img < 0) or np.any(img > MAX_TEXEL):
        raise FieldError("cookie", path, f"texels must be finite and in [0, {MAX_TEXEL:g}]")
    return np.ascontiguousarray(img[:, :, :3])


def _read_exr(path: str) -> np.ndarray:
    import OpenEXR

    with OpenEXR.File(path, header_only=True) as f:
        (x0, y0), (x1, y1) = f.header()["dataWindow"]
    _check_size(path, int(x1) - int(x0) + 1, int(y1) - int(y0) + 1)
    with OpenEXR.File(path, separate_channels=True) as f:
        ch = f.channels()
        names = [n for n in ("R", "G", "B") if n in ch]
        if len(names) == 3:
            return np.stack([np.array(ch[n].pixels) for n in names], axis=-1)
        if "Y" in ch:
            return np.repeat(np.array(ch["Y"].pixels)[..., None], 3, axis=-1)
    raise FieldError("cookie", path, "needs R, G, B or Y channels")


def _read_8bit(path: str) -> np.ndarray:
    import warnings

    from PIL import Image

    with warnings.catch_warnings():  # (Pillow's own size warning: the size is checked here)
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        with Image.open(path) as im:  # the size is known before any pixel is decoded
            _check_size(path, *im.size)
            img = np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0
    return np.where(img <= 0.04045, img / 12.92, ((img + 0.055) / 1.055) ** 2.4)
