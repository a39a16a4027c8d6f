"""Frames per second of a sequence with 1 and with 2 (... all cores) local Dask workers.

    python bench/sequence.py [--frames 48] [--resolution 320x180] [--planes 64]

Each configuration renders the same frames of scenes/sun_sweep.toml from scratch (--force) through a
local cluster of single-threaded worker processes. Cluster start-up is excluded: every worker first
renders one frame (loading the scene, Warp and its kernels), then the clock runs over the frames.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from _common import Table, scene_path

from fogvol.sequence import FrameOptions, render_sequence


def _warm(path, opts, tmp):
    from fogvol.sequence import render_frame

    render_frame(path, 0, os.path.join(tmp, f"warm_{os.getpid()}.exr"), opts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--resolution", default="320x180")
    ap.add_argument("--planes", type=int, default=64)
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    w, h = (int(x) for x in args.resolution.split("x"))
    opts = FrameOptions(planes=args.planes, resolution=(w, h), device=args.device)
    path = scene_path("sun_sweep")
    frames = list(range(args.frames))
    from distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        render_sequence(path, frames[:2], os.path.join(tmp, "warm_####.exr"), opts, workers=1, progress=False)
        fps = {}
        out = Table(["workers", "frames", "seconds", "frames/s", "vs 1 worker"],
                    title=f"sun_sweep, {args.frames} frames at {w}x{h}, {args.planes} planes, device {args.device}")
        for n in sorted({1, 2, os.cpu_count() or 1}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=40)
            client = Client(cluster)
            # every worker loads the scene and its kernels before the clock starts
            client.run(_warm, path, FrameOptions(**{**opts.__dict__, "threads": 1}), tmp)
            t = time.perf_counter()
            res = render_sequence(path, frames, os.path.join(tmp, f"w{n}_####.exr"), FrameOptions(
                **{**opts.__dict__, "threads": 1}), force=True, client=client, progress=False)
            dt = time.perf_counter() - t
            client.close()
            cluster.close()
            fps[n] = len(res) / dt
            out.row(n, len(res), f"{dt:.2f}", f"{fps[n]:.2f}", f"{fps[n] / fps[1]:.2f}x")


if __name__ == "__main__":
    main()
