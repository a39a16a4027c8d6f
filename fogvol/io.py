"""Files: multi-layer EXR (linear radiance) and tone-mapped sRGB PNG previews.

Every file is written to a temporary name in the target directory and renamed into place, so an
interrupted or failed write never leaves a partial file under the final name. An output must be
a regular file or not exist yet; a symlink is followed (the file it points to is replaced, the
link stays). Temporary names are short (``.fogvol-PID-XXXX.tmp.EXT``) and name the process that
writes them, so that a sequence can tell its own from another run's.
"""

from __future__ import annotations

import os
import stat
import tempfile

import numpy as np

from .errors import FogvolError

HALF_MAX = 65504.0


def target(path: str, what: str, ext: str | None = None) -> str:
    """Check an output path before anything is rendered, and return the path that will be
    replaced (``path``, or the file a symlink at it points to). ``ext``: the extension it must
    have (".exr", ".png")."""
    if ext is not None and os.path.splitext(path)[1].lower() != ext:
        raise FogvolError(f"cannot write {what}: the name must end in {ext}", file=path)
    d = os.path.dirname(os.path.abspath(path)) or "."
    try:
        limit = os.pathconf(d if os.path.isdir(d) else ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(os.path.basename(path).encode()) > limit:
        raise FogvolError(f"cannot write {what}: the file name is longer than the {limit} bytes this file system "
                          f"allows", file=path)
    real = os.path.realpath(path) if os.path.islink(path) else path
    d = os.path.dirname(os.path.abspath(real)) or "."
    if not os.path.isdir(d):
        raise FogvolError(f"cannot write {what}: directory {d} does not exist", file=path)
    if not os.access(d, os.W_OK):
        raise FogvolError(f"cannot write {what}: directory {d} is not writable", file=path)
    try:
        mode = os.stat(real).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise FogvolError(f"cannot write {what}: {exc.strerror or exc}", file=path) from None
    if mode is not None and stat.S_ISDIR(mode):
        raise FogvolError(f"cannot write {what}: is a directory", file=path)
    if mode is not None and not stat.S_ISREG(mode):
        raise FogvolError(f"cannot write {what}: is not a regular file (a FIFO, a socket or a device)", file=path)
    return real


def _host() -> str:
    import hashlib
    import socket

    return hashlib.sha1(socket.gethostname().encode()).hexdigest()[:6]


HOST = _host()


def temporary_prefix(pid: int | None = None) -> str:
    """The start of this process's temporary names: this host and this process (see the module's
    docstring)."""
    return f".fogvol-{HOST}-{os.getpid() if pid is None else pid}-"


def stale_temporaries(directory: str) -> list:
    """Temporaries in ``directory`` left by processes of this host that are gone (a killed run's):
    never another live run's, nor another host's."""
    import glob

    out = []
    for p in glob.glob(os.path.join(directory, f".fogvol-{HOST}-*-*.tmp*")):
        try:
            pid = int(os.path.basename(p).split("-")[2])
        except (IndexError, ValueError):
            continue
        if pid != os.getpid() and not _alive(pid):
            out.append(p)
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def atomic_write(path: str, what: str, write_fn):
    """Call write_fn(tmp_path) and rename the result onto path (see ``target``)."""
    real = target(path, what)
    d = os.path.dirname(os.path.abspath(real))
    ext = os.path.splitext(real)[1]
    fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(), suffix=f".tmp{ext}", dir=d)
    os.close(fd)
    try:
        write_fn(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes it private; the output gets the usual mode
        os.replace(tmp, real)
    except FogvolError:
        _remove(tmp)
        raise
    except BaseException as exc:
        _remove(tmp)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise FogvolError(f"cannot write {what}: {type(exc).__name__}: {exc}".split("\n")[0], file=path) from None


def _read_umask() -> int:
    # os.umask can only be read by setting it; done once, at import, not while other threads
    # (Dask's, the render pool's) may be creating files under the temporary mask
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def _remove(p):
    try:
        os.remove(p)
    except OSError:
        pass


def layers_of(result) -> dict[str, np.ndarray]:
    """EXR channels of a render: beauty RGB, fog.*, surface.*, depth.Z, cost.fill, cost.shaded."""
    ch = {}
    for prefix, img in (("", result.beauty), ("fog.", result.fog), ("surface.", result.surface)):
        for i, c in enumerate("RGB"):
            ch[prefix + c] = np.ascontiguousarray(img[..., i], dtype=np.float32)
    ch["depth.Z"] = np.ascontiguousarray(result.depth, dtype=np.float32)
    ch["cost.fill"] = np.ascontiguousarray(result.fill, dtype=np.float32)
    ch["cost.shaded"] = np.ascontiguousarray(result.shaded, dtype=np.float32)
    return ch


def _exr_threads(OpenEXR):
    # OpenEXR compresses single-threaded unless told otherwise; ZIP at 1080p with a dozen float
    # channels is over a second on one core, longer than a GPU takes to render the frame
    if OpenEXR.global_thread_count() == 0:
        try:
            n = len(os.sched_getaffinity(0))
        except AttributeError:  # not Linux
            n = os.cpu_count() or 1
        OpenEXR.set_global_thread_count(n)


COMPRESSION_NAMES = {"none": "NO", "zip": "ZIP", "zips": "ZIPS", "piz": "PIZ", "dwaa": "DWAA", "zstd": "ZSTD"}


def non_finite(name: str) -> str:
    """The error of a channel holding NaN or Inf."""
    return f"refusing to write non-finite values in channel {name}"


def beyond_half(name: str, peak: float) -> str:
    """The error of a half channel holding ``peak``, which half floats cannot."""
    return f"channel {name} holds values up to {peak:.3g}, beyond half floats' {HALF_MAX:g}: write it as float"


def encode_channels(path: str, channels: dict, half) -> dict:
    """The channels as the EXR stores them; ``half``: True (colour layers as half floats: depth and
    the cost counters stay float32), False, or the set of channel names to store as half. What is
    checked is the stored values: NaN, Inf, or a value that rounds to Inf in half floats (above
    65504) is an error naming the channel."""
    chans = {}
    for name, arr in channels.items():
        a = np.asarray(arr)
        small = name in half if isinstance(half, (set, frozenset, dict)) else (
            half and not name.startswith(("depth", "cost")))
        dtype = np.float16 if small else np.float32
        with np.errstate(over="ignore"):  # (an overflow is found below, and named)
            out = np.ascontiguousarray(a.astype(dtype, copy=False))
        # the cast is monotonic and min/max carry a NaN: the source's extremes, cast, tell whether
        # any stored value is NaN or infinite, for a fraction of a per-element check of the output
        lo, hi = (a.min(), a.max()) if a.size else (0.0, 0.0)
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise FogvolError(non_finite(name), file=path)
        with np.errstate(over="ignore"):
            stored = (dtype(lo), dtype(hi))
        if not (np.isfinite(stored[0]) and np.isfinite(stored[1])):
            peak = float(max(-lo, hi))
            raise FogvolError(beyond_half(name, peak) if small else
                              f"channel {name} holds values up to {peak:.3g}, beyond float32's range: it cannot "
                              f"be stored", file=path)
        chans[name] = out
    return chans


def write_exr(path: str, channels, header: dict | None = None, half=False, compression: str = "zip",
              threads: int | None = None, stored: bool = False):
    """Write an EXR of named float channels (a dict), or of a RenderResult's layers (layers_of);
    ``half``: see encode_channels; ``compression``: one of COMPRESSION_NAMES; ``threads``: OpenEXR's
    threads for this file (None: one per core); ``stored``: the channels are contiguous arrays of
    their stored types, checked already (fogvol.sequence.planar; NumPy's min and max of half
    floats take 10 ms a 1080p channel)."""
    import OpenEXR

    _exr_threads(OpenEXR)
    if not isinstance(channels, dict):
        channels = layers_of(channels)
    chans = channels if stored else encode_channels(path, channels, half)
    hdr = {"compression": getattr(OpenEXR, COMPRESSION_NAMES[compression] + "_COMPRESSION"),
           "type": OpenEXR.scanlineimage}
    for k, v in (header or {}).items():
        hdr[k] = v

    def write(tmp):
        kw = {} if threads is None else {"num_threads": threads}
        with OpenEXR.File(hdr, chans, **kw) as f:
            f.write(tmp)

    atomic_write(path, "EXR", write)


def exr_header(path: str) -> dict | None:
    """An EXR's header, read without its pixels (None: not a readable EXR)."""
    import OpenEXR

    if not os.path.isfile(path):
        return None
    try:
        with OpenEXR.File(path, header_only=True) as f:
            return dict(f.header())
    except Exception:  # noqa: BLE001 - any unreadable file is not a complete frame
        return None


def read_exr(path: str) -> dict[str, np.ndarray]:
    import OpenEXR

    with OpenEXR.File(path, separate_channels=True) as f:
        return {name: np.array(c.pixels) for name, c in f.channels().items()}


def exr_is_complete(path: str, required=("R", "G", "B")) -> bool:
    """True when path is a readable EXR that holds the required channels."""
    if not os.path.isfile(path):
        return False
    try:
        ch = read_exr(path)
    except Exception:
        return False
    return all(r in ch for r in required)


def tonemap(rgb: np.ndarray, exposure: float | None = None) -> np.ndarray:
    """Linear radiance to 8-bit sRGB: exposure (None: auto_exposure),
    a smooth shoulder (x / (1 + x) on a stretched scale) and the sRGB transfer curve."""
    rgb = np.nan_to_num(np.asarray(rgb, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    rgb = np.maximum(rgb, 0.0)
    if exposure is None:
        exposure = auto_exposure(rgb)
    x = rgb * exposure
    y = x * (1.0 + x / 4.0) / (1.0 + x)  # Reinhard with white point 2
    y = np.clip(y, 0.0, 1.0)
    srgb = np.where(y <= 0.0031308, 12.92 * y, 1.055 * np.power(y, 1.0 / 2.4) - 0.055)
    return np.clip(np.round(srgb * 255.0), 0, 255).astype(np.uint8)


def auto_exposure(rgb: np.ndarray) -> float:
    """The exposure tonemap chooses by itself: the 99.5th percentile of luminance -> 1."""
    rgb = np.maximum(np.nan_to_num(np.asarray(rgb, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    lum = rgb @ np.array([0.2126, 0.7152, 0.0722])
    p = float(np.percentile(lum, 99.5)) if lum.size else 0.0
    return 1.0 / p if p > 0 else 1.0


def write_png(path: str, rgb: np.ndarray, exposure: float | None = None, text: dict | None = None):
    """A tone-mapped sRGB preview of linear ``rgb`` (see tonemap); ``text``: PNG text fields."""
    from PIL import Image, PngImagePlugin

    img = Image.fromarray(tonemap(rgb, exposure))
    info = PngImagePlugin.PngInfo()
    for k, v in (text or {}).items():
        info.add_text(k, str(v))
    atomic_write(path, "PNG preview", lambda tmp: img.save(tmp, format="PNG", pnginfo=info))


def png_text(path: str) -> dict:
    """A PNG's text fields, read without its pixels ({}: none, or not a readable PNG)."""
    from PIL import Image

    try:
        with Image.open(path) as img:
            return dict(getattr(img, "text", {}) or {})
    except Exception:  # noqa: BLE001
        return {}


def save_result(result, path: str, preview: str | None = None, exposure: float | None = None, half: bool = False,
                header: dict | None = None):
    """A RenderResult's layers to an EXR (with fogvol's header fields) and, with ``preview``, a PNG."""
    from . import __version__

    hdr = {"fogvol_version": __version__, "fogvol_planes": result.planes, "fogvol_precision": result.precision}
    hdr.update(header or {})
    write_exr(path, layers_of(result), hdr, half=half)
    if preview:
        write_png(preview, result.beauty, exposure)
