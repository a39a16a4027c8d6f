"""What fog at reduced resolution loses, by output resolution: each default scene's fog (and
sun_sweep's frame 239) with fog_scale 0.5 and 0.25 against the full-resolution frame at the same
planes, per pixel and at display resolution (both box-filtered 4x4).

    python bench/fog_scale_bound.py [--planes 256] [--resolutions 160x88,320x176,640x360]

Planes are many, so that the error is the resolution's, not the planes'. What is lost is the
fog's detail finer than the fog's pixels (shadow edges, the cookie, the noise): its size is the
scene's, not the image's, so the loss falls as the output resolution grows.
"""

from __future__ import annotations

import argparse

from _common import Table, box4, scene_path

import fogvol as fv
from fogvol.reference import relative_rmse
from fogvol.render import Renderer

SCENES = ["dusty_room", "stage_spot", "lantern_omni", "sun_sweep"]
SCALES = (0.5, 0.25)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--planes", type=int, default=256)
    ap.add_argument("--resolutions", default="160x88,320x176,640x360")
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args()
    tab = Table(["scene", "resolution"] + [f"fog_scale {s} pixel/4x4 %" for s in SCALES], widths=[14, 11, 24, 24],
                title=f"fog against the full-resolution fog at {args.planes} planes")
    for name in args.scenes.split(","):
        sc = fv.load_scene(scene_path(name))
        sc = sc.frame(239) if name == "sun_sweep" else sc
        for text in args.resolutions.split(","):
            W, H = (int(v) for v in text.split("x"))
            if W % 4 or H % 4:
                raise SystemExit(f"--resolutions: {text} is not a multiple of 4 each way")
            r = Renderer(sc.replace(camera=sc.camera.replace(resolution=(W, H))))
            full = r.render(planes=args.planes).fog
            cells = []
            for s in SCALES:
                fog = r.render(planes=args.planes, fog_scale=s).fog
                cells.append(f"{100 * relative_rmse(fog, full):.2f} / {100 * relative_rmse(box4(fog), box4(full)):.2f}")
            tab.row(name, text, *cells)


if __name__ == "__main__":
    main()
