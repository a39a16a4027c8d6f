"""Running a sequence: which frames to render, where (in process or on Dask), and in what order
their results are logged and reported. See fogvol.sequence for the whole picture."""

from __future__ import annotations

import os
import time

from .. import io
from ..errors import FogvolError
from .frames import FrameOptions, FrameResult, frame_key, frame_path, sequence_key
from .log import StatsLog
from .output import Readback, Writers, default_writers, needed_fields, write_frame

_CACHE: dict = {}  # per process: (scene path, device, threads, resolution) -> (mtime, scene, renderer)


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def default_workers(device: str, frames: int) -> int:
    """Without --workers: one single-threaded Dask worker process per core on a CPU (Warp runs a
    CPU launch on one thread: processes are where a multi-core machine gets its speed), one
    renderer in this process on a GPU; in process too for a single frame or a single core, and
    in a daemonic process (a multiprocessing pool's worker), which may not start processes."""
    import multiprocessing

    if device.startswith("cuda") or multiprocessing.current_process().daemon:
        return 1
    return max(1, min(cores(), frames))


def _scene_and_renderer(path: str, opts: FrameOptions):
    from ..render import Renderer
    from ..scene import load_scene

    mtime = os.path.getmtime(path)
    key = (os.path.abspath(path), opts.device, opts.threads, opts.resolution)
    hit = _CACHE.get(key)
    if hit is None or hit[0] != mtime:
        if hit is not None:
            hit[2].close()
        scene = load_scene(path)
        if opts.resolution is not None:
            scene = scene.replace(camera=scene.camera.replace(resolution=tuple(opts.resolution)))
        hit = (mtime, scene, Renderer(scene.frame(scene.animation.first) if scene.animation else scene,
                                      device=opts.device, threads=opts.threads))
        _CACHE[key] = hit
    return hit[1], hit[2]


def _render(scene_path: str, n: int, opts: FrameOptions, to_host: bool):
    scene, renderer = _scene_and_renderer(scene_path, opts)
    frame_scene = scene.frame(n)
    if opts.resolution is not None:
        frame_scene = frame_scene.replace(camera=frame_scene.camera.replace(resolution=tuple(opts.resolution)))
    renderer.set_scene(frame_scene)
    # on the device the frame is only queued: its read-back (Readback.start) is queued behind it,
    # and the host goes on to the next frame's set-up while the device renders this one
    return renderer.render(**opts.render_overrides(), full=opts.full, to_host=to_host, wait=to_host)


def _header(scene_path: str, n: int, result, key: str, exposure) -> dict:
    from .. import __version__

    h = {"fogvol_version": __version__, "fogvol_scene": os.path.abspath(scene_path), "fogvol_frame": n,
         "fogvol_planes": result.planes, "fogvol_precision": result.precision, "fogvol_key": key}
    if exposure is not None:
        h["fogvol_exposure"] = repr(float(exposure))  # a string: exact (an EXR float is float32)
    return h


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def render_frame(scene_path: str, n: int, out_path: str, opts: FrameOptions, key: str = "",
                 exposure: float | None = None) -> FrameResult:
    """Render frame n of a scene file and write it (atomically): a Dask worker's task, or the
    in-process path's without a writer pool. ``exposure`` None: the preview's own (returned)."""
    t0 = time.perf_counter()
    result = _render(scene_path, n, opts, to_host=True)
    t1 = time.perf_counter()
    preview = frame_path(opts.preview, n) if opts.preview else None
    host = {f: getattr(result, f) for f in needed_fields(opts)}
    # OpenEXR's threads follow the render's: a single-threaded worker encodes on one thread too
    exposure = write_frame(out_path, host, opts, _header(scene_path, n, result, key, exposure), preview, exposure,
                           threads=opts.threads)
    t2 = time.perf_counter()
    return FrameResult(frame=n, path=out_path, seconds=t2 - t0, fragments=result.fragments_shaded,
                       planes=result.planes, worker=_worker_name(), render_seconds=t1 - t0,
                       write_seconds=t2 - t1, exposure=exposure)


class Plan:
    """Which frames a run renders and which it keeps, and the previews' exposure."""

    def __init__(self, scene_path: str, scene, frames: list, pattern: str, opts: FrameOptions, force: bool):
        self.base = sequence_key(scene_path, scene, opts)
        self.exposure = opts.exposure
        headers = {} if force else {n: io.exr_header(frame_path(pattern, n)) for n in frames}
        valid = [n for n in frames if (headers.get(n) or {}).get("fogvol_key") == frame_key(self.base, n)]
        if self.exposure is None and opts.preview is not None:
            recorded = [headers[n].get("fogvol_exposure") for n in valid if "fogvol_exposure" in headers[n]]
            self.exposure = float(recorded[0]) if recorded else None
        keep = [n for n in valid if self._preview_ok(opts, n)]
        self.skipped = [FrameResult(frame=n, path=frame_path(pattern, n), seconds=0.0, fragments=0,
                                    planes=int(headers[n].get("fogvol_planes", 0)), skipped=True,
                                    exposure=self.exposure) for n in keep]
        kept = set(keep)
        self.todo = [(n, frame_path(pattern, n)) for n in frames if n not in kept]

    def _preview_ok(self, opts: FrameOptions, n: int) -> bool:
        if opts.preview is None:
            return True
        text = io.png_text(frame_path(opts.preview, n))
        return (text.get("fogvol_key") == frame_key(self.base, n) and self.exposure is not None
                and text.get("fogvol_exposure") == repr(float(self.exposure)))

    def key(self, n: int) -> str:
        return frame_key(self.base, n)


def _check_directory(pattern: str, what: str):
    out_dir = os.path.dirname(os.path.abspath(pattern)) or "."
    if not os.path.isdir(out_dir):
        raise FogvolError(f"cannot write {what}: directory {out_dir} does not exist", file=pattern)
    if not os.access(out_dir, os.W_OK):
        raise FogvolError(f"cannot write {what}: directory {out_dir} is not writable", file=pattern)
    for p in io.stale_temporaries(out_dir):  # a killed run's: never a live run's (see fogvol.io)
        try:
            os.remove(p)
        except OSError:
            pass


def render_sequence(scene_path: str, frames: list, pattern: str, opts: FrameOptions, *, force: bool = False,
                    workers: int | None = None, scheduler: str | None = None, progress: bool = True,
                    stats_log: str | None = None, retries: int = 2, client=None, scene=None) -> list:
    """Render the frames whose files are missing or were rendered otherwise (``force``: all);
    returns FrameResults in frame order.

    ``workers``: local Dask worker processes (None: default_workers; 1: in this process);
    ``scheduler``: an existing Dask cluster's address; ``client``: a Dask client the caller set up."""
    from ..scene import load_scene

    _check_directory(pattern, "frames")
    if opts.preview is not None:
        _check_directory(opts.preview, "previews")
    scene = load_scene(scene_path) if scene is None else scene
    plan = Plan(scene_path, scene, frames, pattern, opts, force)
    results = {r.frame: r for r in plan.skipped}
    log = StatsLog(stats_log)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(frames), initial=len(plan.skipped), unit="frame", dynamic_ncols=True,
                   desc=os.path.basename(scene_path))

    def done(r: FrameResult):
        results[r.frame] = r
        log.record(r)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"frame {r.frame}: {r.seconds:.2f} s")

    try:
        for r in plan.skipped:
            log.record(r)
        n_workers = default_workers(opts.device, len(plan.todo)) if workers is None else workers
        if plan.todo and client is None and scheduler is None and n_workers <= 1:
            _run_here(scene_path, plan, opts, done)
        elif plan.todo:
            from .cluster import run_dask

            run_dask(scene_path, plan, opts, n_workers, scheduler, retries, done, client)
    finally:
        if bar is not None:
            bar.close()
        log.close()
    return [results[n] for n in frames if n in results]


def _run_here(scene_path: str, plan: Plan, opts: FrameOptions, done):
    """In this process: the frames render one after another while a pool of writer threads reads
    back, encodes and writes the ones before (fogvol.sequence.output)."""
    todo = list(plan.todo)
    if opts.preview is not None and plan.exposure is None:  # the first frame sets the exposure
        n, path = todo.pop(0)
        r = render_frame(scene_path, n, path, opts, plan.key(n), None)
        plan.exposure = r.exposure
        done(r)
    gpu = opts.device.startswith("cuda")
    n_writers = default_writers() if gpu else 1
    depth = n_writers + 2  # every writer busy and the next frames' copies queued behind them
    writers = Writers(n_writers, depth)
    readback = Readback(opts.device, depth, opts)
    try:
        for n, path in todo:
            t0 = time.perf_counter()
            result = _render(scene_path, n, opts, to_host=False)
            t1 = time.perf_counter()
            slot = writers.slot()
            wait = readback.start(result, slot)
            header = _header(scene_path, n, result, plan.key(n), plan.exposure)
            writers.submit(slot, _finish, n, path, wait, opts, header, plan.exposure, t0, t1 - t0,
                           time.perf_counter() - t1, result.planes)
            for r in writers.done():
                done(r)
        writers.close()
        for r in writers.done():
            done(r)
    except BaseException:
        writers.close(wait=False)
        raise


def _finish(n, path, wait, opts, header, exposure, t0, render_seconds, queue_seconds, planes) -> FrameResult:
    t1 = time.perf_counter()
    host, channels, fragments = wait(path)
    t2 = time.perf_counter()
    preview = frame_path(opts.preview, n) if opts.preview else None
    write_frame(path, host, opts, header, preview, exposure, threads=1, channels=channels)
    now = time.perf_counter()
    return FrameResult(frame=n, path=path, seconds=now - t0, fragments=fragments, planes=planes,
                       worker=f"pid {os.getpid()}", render_seconds=render_seconds, queue_seconds=queue_seconds,
                       readback_seconds=t2 - t1, write_seconds=now - t2, exposure=exposure)
