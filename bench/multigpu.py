"""Sequence rendering on a Dask cluster with one worker process per GPU (and, for comparison, local
CPU workers), all on this host over loopback.

    python bench/multigpu.py [--frames 240] [--resolution 1920x1080] [--planes 256] [--cpu-workers N]
                             [--out DIR]

Each GPU worker is a Dask Nanny whose process sees a single GPU (CUDA_VISIBLE_DEVICES pinned) and
renders on cuda:0. For 1, 2, 4, ... GPUs (as many as the host has) the same frames of
scenes/sun_sweep.toml are rendered to EXR; frames per second are printed side by side, and every
frame is checked against the single-GPU render of it (identical pixels on GPUs; the CPU workers'
frames within 1e-4 relative RMSE, different math libraries). Cluster start-up is excluded: every
worker renders one frame before the clock starts.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

import numpy as np

from _common import Table, scene_path

from fogvol.io import read_exr
from fogvol.reference import relative_rmse
from fogvol.sequence import FrameOptions, frame_path, render_sequence


def _warm(path, opts, tmp):
    from fogvol.sequence import render_frame

    render_frame(path, 0, os.path.join(tmp, f"warm_{os.getpid()}.exr"), opts)


def gpu_count() -> int:
    import warp as wp

    return sum(1 for d in wp.get_devices() if d.is_cuda)


def gpu_cluster(n):
    from distributed import Nanny, Scheduler, SpecCluster

    workers = {f"gpu{i}": {"cls": Nanny, "options": {"nthreads": 1, "env": {"CUDA_VISIBLE_DEVICES": str(i)}}}
               for i in range(n)}
    return SpecCluster(scheduler={"cls": Scheduler, "options": {"dashboard_address": None, "host": "127.0.0.1"}},
                       workers=workers, silence_logs=40)


def cpu_cluster(n):
    from distributed import LocalCluster

    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                        host="127.0.0.1", silence_logs=40)


def run(cluster, path, frames, out, opts, tmp):
    from distributed import Client

    client = Client(cluster)
    try:
        client.run(_warm, path, opts, tmp)
        t = time.perf_counter()
        res = render_sequence(path, frames, out, opts, force=True, client=client, progress=False)
        return time.perf_counter() - t, res, len(client.scheduler_info()["workers"])
    finally:
        client.close()
        cluster.close()


def frame_pixels(p):
    ch = read_exr(p)
    return np.stack([ch[c] for c in sorted(ch)], -1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--resolution", default="1920x1080")
    ap.add_argument("--planes", type=int, default=256)
    ap.add_argument("--cpu-workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--cpu-frames", type=int, help="frames for the CPU run (default: all)")
    ap.add_argument("--out", default=None, help="keep the frames here")
    args = ap.parse_args()
    w, h = (int(x) for x in args.resolution.split("x"))
    path = scene_path("sun_sweep")
    frames = list(range(args.frames))
    work = args.out or tempfile.mkdtemp(prefix="fogvol-multigpu-")
    tmp = tempfile.mkdtemp(prefix="fogvol-warm-")
    n_gpu = gpu_count()
    single = None
    tab = Table(["cluster", "workers", "frames", "seconds", "frames/s", "frames checked"],
                title=f"sun_sweep {w}x{h}, {args.planes} planes, frames written as EXR; {n_gpu} GPU(s) on this host",
                widths=[15, 7, 6, 7, 8, 24])
    counts = [c for c in (1, 2, 4, 8) if c <= n_gpu]
    for n in counts:
        out = os.path.join(work, f"gpu{n}", "shaft_####.exr")
        os.makedirs(os.path.dirname(out), exist_ok=True)
        opts = FrameOptions(planes=args.planes, resolution=(w, h), device="cuda:0", threads=1)
        dt, res, nw = run(gpu_cluster(n), path, frames, out, opts, tmp)
        if n == 1:
            single = out
            check = "reference"
        else:
            same = all(np.array_equal(frame_pixels(frame_path(out, f)), frame_pixels(frame_path(single, f)))
                       for f in frames)
            check = "identical" if same else "DIFFERENT"
        tab.row(f"{n} GPU", nw, len(res), f"{dt:.1f}", f"{len(res) / dt:.2f}", check)
    cpu_frames = frames[: args.cpu_frames] if args.cpu_frames else frames
    out = os.path.join(work, "cpu", "shaft_####.exr")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    opts = FrameOptions(planes=args.planes, resolution=(w, h), device="cpu", threads=1)
    dt, res, nw = run(cpu_cluster(args.cpu_workers), path, cpu_frames, out, opts, tmp)
    if single:
        err = max(relative_rmse(frame_pixels(frame_path(out, f))[..., :3], frame_pixels(frame_path(single, f))[..., :3])
                  for f in cpu_frames)
        check = f"max rmse vs GPU {err:.1e}"
    else:
        check = "no GPU to compare with"
    tab.row(f"{args.cpu_workers} CPU workers", nw, len(res), f"{dt:.1f}", f"{len(res) / dt:.2f}", check)
    if not args.out:
        shutil.rmtree(work, ignore_errors=True)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
