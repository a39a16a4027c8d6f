"""Light-shaft sequences: keyframed frames rendered to numbered EXRs, resumable, local or on Dask.

Every frame is an independent task. A frame is written to a temporary name and renamed, so an
interrupted run (Ctrl-C, a kill, a worker that dies) leaves only complete frames; the next run
skips the frames already complete and valid (``force`` redoes them) and renders the rest.

Frames run in this process (``workers=1``), on a local Dask cluster of one single-threaded worker
process per core (Warp's CPU kernels use one thread per launch, so processes are where a
multi-core machine gets its speed), or on an existing cluster (``scheduler="tcp://host:port"``),
whose workers render on their own device and must see the scene's files at the same paths.
Results come back as they finish and are logged and reported in frame order; Dask retries the
frames of a worker that dies.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import asdict, dataclass, field

from .errors import FogvolError

_CACHE: dict = {}  # per process: scene path -> (mtime, scene, renderer); workers keep theirs across frames


@dataclass
class FrameOptions:
    planes: int | None = None
    precision: str | None = None
    rounding: str | None = None
    jitter: bool = False
    resolution: tuple | None = None
    device: str = "cpu"
    threads: int | None = None
    preview: bool = False  # also write a PNG next to each frame (for a preview video)
    half: bool = False


@dataclass
class FrameResult:
    frame: int
    path: str
    seconds: float
    fragments: int
    planes: int
    worker: str = ""
    skipped: bool = False
    extra: dict = field(default_factory=dict)


def frame_path(pattern: str, n: int) -> str:
    """'out/shaft_####.exr' -> 'out/shaft_0007.exr'; without #s the number goes before the extension."""
    m = list(re.finditer(r"#+", pattern))
    if m:
        last = m[-1]
        return pattern[:last.start()] + f"{n:0{len(last.group())}d}" + pattern[last.end():]
    root, ext = os.path.splitext(pattern)
    return f"{root}_{n:04d}{ext or '.exr'}"


def parse_frames(spec: str | None, scene) -> list:
    if spec is None:
        if scene.animation is None:
            return [0]
        return list(scene.animation.frames)
    from .animation import MAX_FRAMES, check_frames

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


def _scene_and_renderer(path: str, opts: FrameOptions):
    from .render import Renderer
    from .scene import load_scene

    mtime = os.path.getmtime(path)
    key = (os.path.abspath(path), opts.device, opts.threads, opts.resolution)
    hit = _CACHE.get(key)
    if hit is None or hit[0] != mtime:
        scene = load_scene(path)
        if opts.resolution is not None:
            scene = scene.replace(camera=scene.camera.replace(resolution=tuple(opts.resolution)))
        hit = (mtime, scene, Renderer(scene.frame(scene.animation.first) if scene.animation else scene,
                                      device=opts.device, threads=opts.threads))
        _CACHE[key] = hit
    return hit[1], hit[2]


def render_frame(scene_path: str, n: int, out_path: str, opts: FrameOptions) -> FrameResult:
    """Render frame n of a scene file to out_path (atomically). Runs in a worker or in process."""
    from . import io

    t0 = time.perf_counter()
    scene, renderer = _scene_and_renderer(scene_path, opts)
    frame_scene = scene.frame(n)
    if opts.resolution is not None:
        frame_scene = frame_scene.replace(camera=frame_scene.camera.replace(resolution=tuple(opts.resolution)))
    renderer.set_scene(frame_scene)
    result = renderer.render(planes=opts.planes, precision=opts.precision, rounding=opts.rounding,
                             jitter=opts.jitter or None)
    header = {"fogvol_scene": os.path.abspath(scene_path), "fogvol_frame": n, "fogvol_planes": result.planes,
              "fogvol_precision": result.precision}
    io.write_exr(out_path, io.layers_of(result), header, half=opts.half)
    if opts.preview:
        io.write_png(os.path.splitext(out_path)[0] + ".png", result.beauty)
    worker = ""
    try:
        from distributed import get_worker

        worker = get_worker().address
    except (ImportError, ValueError):
        worker = f"pid {os.getpid()}"
    return FrameResult(frame=n, path=out_path, seconds=time.perf_counter() - t0,
                       fragments=result.fragments_shaded, planes=result.planes, worker=worker)


def _clean_stale_temporaries(pattern: str):
    """Remove the temporaries of earlier runs into this folder whose process is gone (never a
    running one's: two runs may share a folder)."""
    from .io import stale_temporaries

    for p in stale_temporaries(os.path.dirname(os.path.abspath(pattern)) or "."):
        try:
            os.remove(p)
        except OSError:
            pass


def render_sequence(scene_path: str, frames: list, pattern: str, opts: FrameOptions, *, force: bool = False,
                    workers: int | None = None, scheduler: str | None = None, progress: bool = True,
                    stats_log: str | None = None, retries: int = 2, use_dask: bool | None = None,
                    client=None) -> list:
    """Render the frames, skipping complete ones; returns FrameResults in frame order.

    In process when ``workers`` is 1 (and no scheduler), else on Dask; ``use_dask`` forces either,
    ``client`` uses a Dask client the caller set up (a cluster of GPU workers, say)."""
    from . import io

    out_dir = os.path.dirname(os.path.abspath(pattern)) or "."
    if not os.path.isdir(out_dir):
        raise FogvolError(f"cannot write frames: directory {out_dir} does not exist", file=pattern)
    if not os.access(out_dir, os.W_OK):
        raise FogvolError(f"cannot write frames: directory {out_dir} is not writable", file=pattern)
    _clean_stale_temporaries(pattern)
    todo, results = [], {}
    for n in frames:
        p = frame_path(pattern, n)
        if not force and io.exr_is_complete(p):
            results[n] = FrameResult(frame=n, path=p, seconds=0.0, fragments=0, planes=0, skipped=True)
        else:
            todo.append((n, p))
    log = open(stats_log, "a") if stats_log else None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(frames), initial=len(frames) - len(todo), unit="frame", dynamic_ncols=True,
                   desc=os.path.basename(scene_path))
    emitted = {"next": 0}
    ordered = list(frames)

    def emit_in_order():
        # report and log in frame order: hold results until every earlier frame is in
        while emitted["next"] < len(ordered) and ordered[emitted["next"]] in results:
            r = results[ordered[emitted["next"]]]
            if log is not None:
                log.write(json.dumps({k: v for k, v in asdict(r).items() if k != "extra"}) + "\n")
                log.flush()
            emitted["next"] += 1

    def done(r: FrameResult):
        results[r.frame] = r
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"frame {r.frame}: {r.seconds:.2f} s")
        emit_in_order()

    try:
        emit_in_order()
        in_process = client is None and not (use_dask if use_dask is not None else (scheduler or (workers or 1) > 1))
        if todo and in_process:
            for n, p in todo:
                done(render_frame(scene_path, n, p, opts))
        elif todo:
            _run_dask(scene_path, todo, opts, workers, scheduler, retries, done, client)
    finally:
        if bar is not None:
            bar.close()
        if log is not None:
            log.close()
    return [results[n] for n in frames if n in results]


def _run_dask(scene_path, todo, opts, workers, scheduler, retries, done, client=None):
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - a declared dependency
        raise FogvolError("Dask distributed is not installed (pip install 'dask[distributed]')") from None
    cluster = None
    own = client is None
    if client is not None:
        worker_opts = opts
    elif scheduler is None:
        n = workers or (os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=40)
        client = Client(cluster)
        worker_opts = FrameOptions(**{**asdict(opts), "threads": 1})  # the processes are the parallelism
    else:
        try:
            client = Client(scheduler, timeout=30)
        except Exception as exc:  # noqa: BLE001 - any failure to connect is the user's to fix
            raise FogvolError(f"cannot reach the Dask scheduler: {exc}".split("\n")[0], field="--scheduler",
                              value=scheduler) from None
        worker_opts = opts
    path = os.path.abspath(scene_path)
    try:
        futures = [client.submit(render_frame, path, n, p, worker_opts, key=f"fogvol-frame-{n}-{p}", pure=False,
                                 retries=retries) for n, p in todo]
        for fut in as_completed(futures):
            done(fut.result())
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()


def preview_video(frames_png: list, out: str, fps: float):
    """Encode PNG previews into a video with ffmpeg (on PATH or from the imageio-ffmpeg package)."""
    import shutil
    import subprocess
    import tempfile

    exe = shutil.which("ffmpeg")
    if exe is None:
        try:
            import imageio_ffmpeg

            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except ImportError:
            raise FogvolError("a preview video needs ffmpeg: install it, or pip install imageio-ffmpeg",
                              field="--preview-video", value=out) from None
    from .io import atomic_write

    with tempfile.TemporaryDirectory() as tmp:
        for i, p in enumerate(frames_png):
            os.symlink(os.path.abspath(p), os.path.join(tmp, f"f{i:06d}.png"))

        def write(tmp_out):
            r = subprocess.run([exe, "-y", "-loglevel", "error", "-framerate", f"{fps:g}", "-i",
                                os.path.join(tmp, "f%06d.png"), "-pix_fmt", "yuv420p", "-vf",
                                "pad=ceil(iw/2)*2:ceil(ih/2)*2", tmp_out], capture_output=True, text=True)
            if r.returncode != 0:
                raise FogvolError(f"ffmpeg failed: {r.stderr.strip().splitlines()[-1] if r.stderr else r.returncode}",
                                  file=out)

        atomic_write(out, "preview video", write)
