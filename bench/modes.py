"""What fog_scale, aa and shadow_samples cost and change: each default scene (and sun_sweep's
frame 239) at 640x360 / 128 planes, plain and with fog_scale 0.5 and 0.25, aa 2, fog_scale 0.5
with aa 2, 4 shadow samples, and 4 shadow samples at half the planes, on this machine's CPU (or
--device).

    python bench/modes.py [--device cpu] [--resolution 640x360] [--planes 128] [--repeats 3]
                          [--scenes dusty_room,...]

Frame time: the median of ``repeats`` frames after a warm-up, the modes taken in turns, each by
a Renderer of its own (as a sequence renders one mode throughout), with the layers left on the
device (to_host=False, the frame finished: on a GPU the copy to the host would be most of a
640x360 frame's time). Error:
the fog's relative RMSE (per pixel / after a 4x4 box filter) against the plain frame at 4x the
planes; for aa it is the resolved image against the point-sampled one, so it measures what the
anti-aliasing changes, not an error.
"""

from __future__ import annotations

import statistics
import time

from _common import SCENES, Table, box4, frame_arguments, parse_frame_arguments, scene_path

import fogvol as fv
from fogvol.reference import relative_rmse
from fogvol.render import Renderer

MODES = {"plain": {}, "fog_scale 0.5": dict(fog_scale=0.5), "fog_scale 0.25": dict(fog_scale=0.25), "aa 2": dict(aa=2),
         "fog_scale 0.5, aa 2": dict(fog_scale=0.5, aa=2), "shadow_samples 4": dict(shadow_samples=4),
         "shadow_samples 4, planes / 2": dict(shadow_samples=4, halve=True)}


def settings(kw: dict, planes: int) -> dict:
    """Renderer.render's keywords for a mode at ``planes``."""
    kw = dict(kw)
    return dict(kw, planes=planes // 2 if kw.pop("halve", False) else planes)


def load(name: str):
    if name == "sun_sweep":  # the frame where its shaft is seen side on
        return fv.load_scene(scene_path(name)).frame(239)
    return fv.load_scene(scene_path(name))


def main():
    ap = frame_arguments(__doc__.splitlines()[0], "640x360", 128)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(SCENES + ["sun_sweep"]), help="comma-separated scene names")
    args = parse_frame_arguments(ap)
    res = args.size
    tab = Table(["scene", "mode", "ms", "x plain", "fog vs 4x planes %"], widths=[12, 28, 8, 8, 18],
                title=f"{args.resolution} / {args.planes} planes on {args.device}")
    for name in args.scenes.split(","):
        sc = load(name)
        sc = sc.replace(camera=sc.camera.replace(resolution=res))
        Rs = {m: Renderer(sc, device=args.device) for m in MODES}
        truth = Rs["plain"].render(planes=4 * args.planes).fog
        times = {m: [] for m in MODES}
        fogs = {}
        for m, kw in MODES.items():
            fogs[m] = Rs[m].render(**settings(kw, args.planes)).fog  # warm-up: kernels, shadow maps
        for _ in range(args.repeats):
            for m, kw in MODES.items():
                t = time.perf_counter()
                Rs[m].render(**settings(kw, args.planes), to_host=False)
                times[m].append(time.perf_counter() - t)
        base = statistics.median(times["plain"])
        for m in MODES:
            t = statistics.median(times[m])
            e, e4 = relative_rmse(fogs[m], truth), relative_rmse(box4(fogs[m]), box4(truth))
            tab.row(name, m, f"{t * 1e3:.3g}", f"{t / base:.2f}", f"{100 * e:.2f} / {100 * e4:.2f}")
        for R in Rs.values():
            R.close()


if __name__ == "__main__":
    main()
