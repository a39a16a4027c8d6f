"""A sequence end to end: frames per second of scenes/sun_sweep.toml (the sun moves every frame)
written to EXR, and where the time goes.

    python bench/sequence.py [--device cpu|cuda:0] [--frames 48] [--resolution 640x360] [--planes 128]
                             [--layers SPEC] [--compression zip] [--json PATH] [--quick]

1. A moving light against a static one: dusty_room frames whose light moves every frame against
   repeats of one frame, taken in turns (medians, and the median of the per-pair ratios).
2. The sequence: in this process (frames render one after another while writer threads encode and
   write them) and, on a CPU, with the default workers (one Dask process per core), from scratch
   (--force), after every worker has loaded the scene and its kernels. Per frame (medians): render
   (on a GPU the host's time to queue the frame, which the device renders behind it), waiting for
   a free writer slot (queue), read-back wait, encode and write; frames per second end to end.
3. The bound the disk sets: its write bandwidth, measured in the output folder (a 256 MiB file,
   fsync'd), against the bytes a frame writes; and each EXR compression's encode time and size for
   one frame of these layers (written to memory-backed /dev/shm where there is one).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time

from _common import Table, moved_light, scene_path

import fogvol as fv
from fogvol import Renderer
from fogvol.io import encode_channels, write_exr
from fogvol.sequence import COMPRESSIONS, FrameOptions, parse_layers, render_sequence
from fogvol.sequence.output import exr_channels, needed_fields
from fogvol.sequence.run import _render, cores


def device_name(device: str) -> str:
    if device.startswith("cuda"):
        import warp as wp

        return wp.get_device(device).name
    return platform.processor() or platform.machine()


def moving_vs_static(device: str, res, planes: int, pairs: int = 7) -> dict:
    """A dusty_room frame whose light has moved against a repeat of the same frame."""
    sc = fv.load_scene(scene_path("dusty_room"))
    sc = sc.replace(camera=sc.camera.replace(resolution=res))
    R = Renderer(sc, device=device)
    R.render(planes=planes, to_host=False)
    step = [0]

    def moving():
        step[0] += 1
        R.set_scene(moved_light(sc, step[0], 0.002))
        R.render(planes=planes, to_host=False)

    def static():
        R.render(planes=planes, to_host=False)

    moving()
    R2 = Renderer(sc, device=device)
    R2.render(planes=planes, to_host=False)
    a, b = [], []
    for _ in range(pairs):
        for fn, out in ((moving, a), (lambda: R2.render(planes=planes, to_host=False), b)):
            t = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t)
    R.close()
    R2.close()
    return dict(moving_ms=statistics.median(a) * 1e3, static_ms=statistics.median(b) * 1e3,
                ratio=statistics.median(x / y for x, y in zip(a, b)))


def disk_bandwidth(directory: str, mib: int = 256) -> float:
    """Bytes per second written (and fsync'd) to a file in ``directory``."""
    block = os.urandom(1 << 20)
    fd, path = tempfile.mkstemp(dir=directory, prefix=".fogvol-bench-")
    try:
        t = time.perf_counter()
        with os.fdopen(fd, "wb") as fh:
            for _ in range(mib):
                fh.write(block)
            fh.flush()
            os.fsync(fh.fileno())
        return mib * (1 << 20) / (time.perf_counter() - t)
    finally:
        os.remove(path)


def compression_table(host: dict, opts: FrameOptions, directory: str) -> list:
    """Each compression's time for one frame of these layers as the writers get them (the channels
    cast and split already, as fogvol.sequence.planar makes them on the device), after the time
    the same cast and split take on the host."""
    t = time.perf_counter()
    chans, half = exr_channels(host, opts)
    chans = encode_channels("frame", chans, half)
    print(f"the channels cast and split on the host: {(time.perf_counter() - t) * 1e3:.1f} ms")
    out = []
    tab = Table(["compression", "encode ms", "MB"], title="one frame of these layers, each compression "
                                                          f"(written to {directory})")
    for comp in COMPRESSIONS:
        path = os.path.join(directory, f"fogvol-bench-{os.getpid()}.exr")
        times = []
        for _ in range(3):
            t = time.perf_counter()
            write_exr(path, chans, half=half, compression=comp, threads=1, stored=True)
            times.append(time.perf_counter() - t)
        size = os.path.getsize(path)
        os.remove(path)
        out.append(dict(compression=comp, encode_ms=statistics.median(times) * 1e3, bytes=size))
        tab.row(comp, f"{out[-1]['encode_ms']:.1f}", f"{size / 1e6:.1f}")
    return out


def _warm(path, opts, tmp):
    from fogvol.sequence import render_frame

    render_frame(path, 0, os.path.join(tmp, f"warm_{os.getpid()}.exr"), opts)


def run(path, frames, opts, workers, tmp, label) -> dict:
    """The frames from scratch: in this process (workers 1) or on a local cluster; ``steady``
    excludes the cluster's start-up and every worker's first frame (loading the scene and Warp),
    ``seconds`` is what a user waits for."""
    from fogvol.sequence.cluster import _local_cluster

    pattern = os.path.join(tmp, f"{label}_####.exr")
    t = time.perf_counter()
    res = render_sequence(path, frames, pattern, opts, workers=workers, progress=False, force=True)
    total = time.perf_counter() - t
    client = cluster = None
    if workers > 1:
        cluster, client = _local_cluster(workers)
        client.run(_warm, path, opts.replace(threads=1), tmp)
    t = time.perf_counter()
    res = render_sequence(path, frames, pattern, opts.replace(threads=1) if client else opts, workers=workers,
                          progress=False, force=True, client=client)
    steady = time.perf_counter() - t
    if client is not None:
        client.close()
        cluster.close()
    med = lambda key: statistics.median(getattr(r, key) for r in res) * 1e3  # noqa: E731
    size = statistics.median(os.path.getsize(r.path) for r in res)
    return dict(mode=label, workers=workers, frames=len(res), seconds=total, fps=len(res) / total,
                steady_fps=len(res) / steady, render_ms=med("render_seconds"), queue_ms=med("queue_seconds"),
                readback_ms=med("readback_seconds"),
                write_ms=med("write_seconds"), frame_bytes=size)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--resolution", default="640x360")
    ap.add_argument("--planes", type=int, default=128)
    ap.add_argument("--layers", default=None, help="as fogvol render --layers (default: all)")
    ap.add_argument("--half", action="store_true")
    ap.add_argument("--compression", default="zip")
    ap.add_argument("--quick", action="store_true", help="16 frames, no compression table")
    ap.add_argument("--no-compressions", action="store_true", help="no compression table")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--out", help="folder for the frames (default: a temporary one)")
    args = ap.parse_args()
    w, h = (int(x) for x in args.resolution.split("x"))
    n = 16 if args.quick else args.frames
    opts = FrameOptions(planes=args.planes, resolution=(w, h), device=args.device,
                        layers=parse_layers(args.layers, args.half), compression=args.compression)
    label = device_name(args.device)
    out = dict(device=label, resolution=f"{w}x{h}", planes=args.planes, frames=n, layers=args.layers or "all",
               half=args.half, compression=args.compression, cores=cores())
    mv = moving_vs_static(args.device, (w, h), args.planes)
    out["moving_vs_static"] = mv
    t = Table(["scene", "res", "planes", "moving ms", "static ms", "ratio"],
              title=f"{label}: a frame whose light moves vs a repeated frame (medians, taken in turns)")
    t.row("dusty_room", f"{w}x{h}", args.planes, f"{mv['moving_ms']:.2f}", f"{mv['static_ms']:.2f}",
          f"{mv['ratio']:.2f}x")
    path = scene_path("sun_sweep")
    with tempfile.TemporaryDirectory(dir=args.out) as tmp:
        modes = [("in process", 1)]
        if not args.device.startswith("cuda") and cores() > 1:
            modes.append(("default workers", cores()))
        t = Table(["mode", "workers", "frames", "seconds", "frames/s", "steady f/s", "render ms", "queue ms",
                   "readback ms",
                   "write ms", "MB/frame"], title=f"sun_sweep {w}x{h}, {args.planes} planes, layers {out['layers']}"
                                      f"{' (half)' if args.half else ''}, {args.compression}: end to end")
        out["runs"] = []
        for mode, workers in modes:
            r = run(path, list(range(n)), opts, workers, tmp, mode.replace(" ", "_"))
            out["runs"].append(r)
            t.row(mode, workers, r["frames"], f"{r['seconds']:.2f}", f"{r['fps']:.2f}", f"{r['steady_fps']:.2f}",
                  f"{r['render_ms']:.1f}", f"{r['queue_ms']:.1f}",
                  f"{r['readback_ms']:.1f}", f"{r['write_ms']:.1f}", f"{r['frame_bytes'] / 1e6:.1f}")
        if len(out["runs"]) > 1:
            a, b = out["runs"]
            out["default_vs_in_process"] = b["fps"] / a["fps"]
            out["default_vs_in_process_steady"] = b["steady_fps"] / a["steady_fps"]
            print(f"default workers / in process: {out['default_vs_in_process']:.2f}x end to end, "
                  f"{out['default_vs_in_process_steady']:.2f}x steady")
        bw = disk_bandwidth(tmp)
        out["disk_bytes_per_s"] = bw
        per_frame = out["runs"][0]["frame_bytes"]
        print(f"disk: {bw / 1e6:.0f} MB/s written -> at most {bw / per_frame:.0f} frames/s of "
              f"{per_frame / 1e6:.1f} MB")
        if not (args.quick or args.no_compressions):
            host_res = _render(path, 0, opts, to_host=True)
            host = {f: getattr(host_res, f) for f in needed_fields(opts)}
            shm = "/dev/shm" if os.path.isdir("/dev/shm") else tmp
            out["compressions"] = compression_table(host, opts, shm)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
