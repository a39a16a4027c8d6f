"""The README's pictures, rendered on this machine's CPU.

    python bench/figures.py [--out docs/img]

* dusty_room.png, stage_spot.png, lantern_omni.png: the default scenes at their own settings;
* planes.png: sun_sweep's last frame at 320x180, the shaft on the right, side by side at
  32 uniform planes, 32 jittered planes and 512 planes (the slab staircase and its dither);
* modes.png: the same frame's shaft at its own 640x360: 128 uniform planes, 128 planes as the
  defaults have them (jittered, about the same time), 128 planes with aa 2, and the float64
  reference (fogvol.reference, 512 samples a ray).
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from PIL import Image, ImageDraw

from _common import ROOT, SCENES, scene_path

import fogvol as fv
from fogvol.io import tonemap


def strip(images, labels, exposure, crop, scale=2):
    """The images' crops (x0, y0, x1, y1) side by side, scaled up, each labelled."""
    tiles = []
    for img, label in zip(images, labels):
        x0, y0, x1, y1 = crop
        t = Image.fromarray(tonemap(img[y0:y1, x0:x1], exposure))
        t = t.resize((t.width * scale, t.height * scale), Image.NEAREST)
        ImageDraw.Draw(t).text((6, 4), label, fill=(255, 255, 160))
        tiles.append(t)
    out = Image.new("RGB", (sum(t.width for t in tiles) + 4 * (len(tiles) - 1), tiles[0].height), (40, 40, 40))
    x = 0
    for t in tiles:
        out.paste(t, (x, 0))
        x += t.width + 4
    return out


def planes_strip(path: str):
    sc = fv.load_scene(scene_path("sun_sweep"))
    sc = sc.frame(sc.animation.frames[-1])
    sc = sc.replace(camera=sc.camera.replace(resolution=(320, 180)))
    R = fv.Renderer(sc)
    cases = [(32, False, "32 uniform planes"), (32, True, "32 planes (jittered)"), (512, True, "512 planes")]
    images = [R.render(planes=n, jitter=j).beauty for n, j, _ in cases]
    R.close()
    lum = images[-1] @ np.array([0.2126, 0.7152, 0.0722])
    exposure = 1.0 / float(np.percentile(lum, 99.5))
    strip(images, [c[2] for c in cases], exposure, crop=(150, 20, 290, 170)).save(path)


def modes_strip(path: str):
    from fogvol.reference import render_reference

    sc = fv.load_scene(scene_path("sun_sweep"))
    sc = sc.frame(sc.animation.frames[-1])
    R = fv.Renderer(sc)
    cases = [(dict(planes=128, jitter=False), "128 uniform planes"), (dict(planes=128), "128 planes (default)"),
             (dict(planes=128, aa=2), "128 planes, aa 2")]
    images = [R.render(**kw).beauty for kw, _ in cases]
    R.close()
    images.append(render_reference(sc, samples=512).beauty)
    lum = images[-1] @ np.array([0.2126, 0.7152, 0.0722])
    exposure = 1.0 / float(np.percentile(lum, 99.5))
    strip(images, [c[1] for c in cases] + ["float64 reference"], exposure, crop=(330, 40, 570, 340),
          scale=1).save(path)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "img"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for name in SCENES:
        fv.render(fv.load_scene(scene_path(name))).save(os.path.join(args.out, name + ".exr"),
                                                        preview=os.path.join(args.out, name + ".png"))
        os.remove(os.path.join(args.out, name + ".exr"))
        print(f"wrote {args.out}/{name}.png", flush=True)
    planes_strip(os.path.join(args.out, "planes.png"))
    print(f"wrote {args.out}/planes.png", flush=True)
    modes_strip(os.path.join(args.out, "modes.png"))
    print(f"wrote {args.out}/modes.png")


if __name__ == "__main__":
    main()
