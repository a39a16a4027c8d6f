"""The host's share of a moving-light frame: what a GPU frame waits on besides its kernels.

    python bench/host_setup.py [--scenes sun_sweep,dusty_room] [--frames 60]

Each scene renders frames whose light moves every frame (an animated scene's own frames; for the
other scenes the first light shifted a millimetre a frame) on the replay path a GPU takes
(RenderOptions(replay=True)), at 16x9 pixels with 16x16 shadow maps and one thread, so that the
kernels take almost nothing and the frame time is the host's: the light's footprint and planes,
its constants and frame struct, the recorded launches. The median over the frames is printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np
from _common import Table, moved_light, scene_path

import fogvol as fv
from fogvol.options import DEFAULT_OPTIONS
from fogvol.render import Renderer


def tiny(sc: fv.Scene) -> fv.Scene:
    sc = sc.replace(camera=sc.camera.replace(resolution=(16, 9)))
    return sc.replace(lights=[l.replace(shadow=dataclasses.replace(l.shadow, resolution=16)) for l in sc.lights])


def moving_frames(name: str, n: int) -> list:
    sc = fv.load_scene(scene_path(name))
    if sc.animated:  # its own frames, spread over its range
        span = sc.animation.frames
        return [tiny(sc.frame(int(f))) for f in np.linspace(span[0], span[-1], n)]
    return [tiny(moved_light(sc, i)) for i in range(n)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default="sun_sweep,dusty_room,stage_spot,lantern_omni")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--planes", type=int, default=256)
    args = ap.parse_args()
    tab = Table(["scene", "lights", "host ms per moving frame (median)"], widths=[14, 6, 34],
                title=f"host time of a moving-light frame, replay path, {args.planes} planes")
    opt = dataclasses.replace(DEFAULT_OPTIONS, replay=True)
    for name in args.scenes.split(","):
        frames = moving_frames(name, args.frames + 3)
        r = Renderer(frames[0], options=opt, threads=1)
        for f in frames[:3]:  # kernels compiled and loaded
            r.set_scene(f)
            r.render(planes=args.planes)
        times = []
        for f in frames[3:]:
            t = time.perf_counter()
            r.set_scene(f)
            r.render(planes=args.planes)
            times.append(time.perf_counter() - t)
        tab.row(name, len(frames[0].lights), f"{1e3 * statistics.median(times):.2f}")
        r.close()


if __name__ == "__main__":
    main()
