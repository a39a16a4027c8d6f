"""Interleaved (jittered) against uniform planes at the scenes' own settings: what the default
``jitter = true`` costs and gains. Each default scene (and sun_sweep's frame 239) at its own
640x360, at each plane count of --planes-list, with uniform planes and with the 4x4 interleaved
offsets, on this machine's CPU (or --device).

    python bench/jitter.py [--device cpu] [--resolution 640x360] [--planes-list 32,64,128]
                           [--repeats 5] [--scenes dusty_room,...]

Frame time: the median of ``repeats`` frames after a warm-up, the two placements taken in turns
by one Renderer, with the layers left on the device (to_host=False). Error: the fog's relative
RMSE per pixel / after a 2x2 and a 4x4 box filter (a viewer's or a downsample's averaging) against
the same frame at 1024 jittered planes.
"""

from __future__ import annotations

import statistics

import numpy as np
from _common import SCENES, Table, box4, frame_arguments, parse_frame_arguments, scene_path

import fogvol as fv
from fogvol.reference import relative_rmse
from fogvol.render import Renderer

TRUTH_PLANES = 1024


def load(name: str):
    if name == "sun_sweep":  # the frame where its shaft is seen side on
        return fv.load_scene(scene_path(name)).frame(239)
    return fv.load_scene(scene_path(name))


def box2(img):
    h, w = img.shape[0] // 2 * 2, img.shape[1] // 2 * 2
    return img[:h, :w].reshape(h // 2, 2, w // 2, 2, -1).mean(axis=(1, 3))


def errors(fog, truth) -> str:
    return " / ".join(f"{100 * relative_rmse(f(fog), f(truth)):.2f}" for f in (np.asarray, box2, box4))


def main():
    ap = frame_arguments(__doc__.splitlines()[0], "640x360", 128)
    ap.add_argument("--planes-list", default="32,64,128", help="comma-separated plane counts")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenes", default=",".join(SCENES + ["sun_sweep"]), help="comma-separated scene names")
    args = parse_frame_arguments(ap)
    tab = Table(["scene", "planes", "uniform ms", "jittered ms", "ratio", "uniform err %", "jittered err %"],
                widths=[12, 6, 10, 11, 6, 20, 20],
                title=f"{args.resolution} on {args.device}; error per pixel / 2x2 / 4x4 against "
                      f"{TRUTH_PLANES} jittered planes")
    for name in args.scenes.split(","):
        sc = load(name)
        R = Renderer(sc.replace(camera=sc.camera.replace(resolution=args.size)), device=args.device)
        truth = R.render(planes=TRUTH_PLANES, jitter=True).fog
        for n in (int(p) for p in args.planes_list.split(",")):
            times = {False: [], True: []}
            fogs = {j: R.render(planes=n, jitter=j).fog for j in times}  # also the warm-up
            for _ in range(args.repeats):
                for j in times:
                    times[j].append(R.render(planes=n, jitter=j, to_host=False).seconds)
            t = {j: statistics.median(v) * 1e3 for j, v in times.items()}
            tab.row(name, n, f"{t[False]:.2f}", f"{t[True]:.2f}", f"{t[True] / t[False]:.2f}",
                    errors(fogs[False], truth), errors(fogs[True], truth))
        R.close()


if __name__ == "__main__":
    main()
