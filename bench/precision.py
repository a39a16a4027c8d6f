"""fp24 (and fp16, truncation) renders of the default scenes next to fp32.

    python bench/precision.py [--quick] [--planes N] [--resolution WxH]

Prints, per scene and precision, the max and RMS difference from the fp32 render, both relative to
the fp32 image (max |d| / max |fp32|, rms(d) / rms(fp32)), and the frame times side by side.
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import SCENES, Table, median_time, scene_path

import fogvol as fv
from fogvol import Renderer
from fogvol.scene import resolution


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="160x90, one repeat")
    ap.add_argument("--planes", type=int, default=128)
    ap.add_argument("--resolution", default="640x360")
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    res = (160, 90) if args.quick else resolution("--resolution", args.resolution)
    repeats = 1 if args.quick else 3
    out_t = Table(["scene", "precision", "max diff", "rms diff", "non-finite", "fp32 ms", "this ms"],
                  title=f"{res[0]}x{res[1]}, {args.planes} planes, device {args.device}; differences relative to "
                        f"the fp32 image", widths=[12, 13, 9, 9, 10, 7, 7])
    for name in SCENES:
        sc = fv.load_scene(scene_path(name))
        sc = sc.replace(camera=sc.camera.replace(resolution=res))
        R = Renderer(sc, device=args.device)
        out = {}
        for prec, mode in (("fp32", "nearest"), ("fp24", "nearest"), ("fp24", "truncate"), ("fp16", "nearest")):
            t, _ = median_time(lambda: out.__setitem__((prec, mode), R.render(planes=args.planes, precision=prec,
                                                                               rounding=mode)), repeats)
            out[("t", prec, mode)] = t
        ref = out[("fp32", "nearest")].beauty.astype(np.float64)
        for prec, mode in (("fp24", "nearest"), ("fp24", "truncate"), ("fp16", "nearest")):
            img = out[(prec, mode)].beauty.astype(np.float64)
            d = img - ref
            out_t.row(name, f"{prec}/{mode}", f"{np.abs(d).max() / ref.max():.2e}",
                      f"{np.sqrt(np.mean(d ** 2)) / np.sqrt(np.mean(ref ** 2)):.2e}",
                      int(np.count_nonzero(~np.isfinite(img))),
                      f"{out[('t', 'fp32', 'nearest')] * 1e3:.0f}", f"{out[('t', prec, mode)] * 1e3:.0f}")
        R.close()


if __name__ == "__main__":
    main()
