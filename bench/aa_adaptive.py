"""What aa's adaptive multisampling lights and what it changes: for each default scene (and
sun_sweep's frame 239), the share of pixels lit at every sample, and the surface and beauty
layers against the frame at N x N the resolution box-filtered (which lights every sample) and
against the plain frame (one sample per pixel).

    python bench/aa_adaptive.py [--resolution 640x360] [--planes 128] [--aa 2] [--device cpu] [--scenes ...]

Relative RMSE in %; "max" is the largest difference in one pixel over the layer's largest value.
"""

from __future__ import annotations


import numpy as np
from _common import SCENES, Table, frame_arguments, parse_frame_arguments, scene_path

import fogvol as fv
from fogvol.reference import relative_rmse
from fogvol.render import Renderer


def load(name: str, res: tuple):
    sc = fv.load_scene(scene_path(name))
    if name == "sun_sweep":  # the frame where its shaft is seen side on
        sc = sc.frame(239)
    return sc.replace(camera=sc.camera.replace(resolution=res))


def box(a: np.ndarray, n: int) -> np.ndarray:
    H, W = a.shape[0] // n, a.shape[1] // n
    return a.reshape(H, n, W, n, *a.shape[2:]).mean(axis=(1, 3))


def main():
    ap = frame_arguments(__doc__.splitlines()[0], "640x360", 128)
    ap.add_argument("--aa", type=int, default=2)
    ap.add_argument("--scenes", default=",".join(SCENES + ["sun_sweep"]), help="comma-separated scene names")
    args = parse_frame_arguments(ap)
    w, h = args.size
    n = args.aa
    tab = Table(["scene", "listed %", "surface vs all samples", "max", "beauty vs all samples", "plain vs all"],
                widths=[12, 9, 22, 8, 21, 13], title=f"{w}x{h} / {args.planes} planes, aa {n}, on {args.device}")
    for name in args.scenes.split(","):
        sc = load(name, (w, h))
        big = Renderer(sc.replace(camera=sc.camera.replace(resolution=(w * n, h * n))), device=args.device).render(
            planes=args.planes)
        R = Renderer(sc, device=args.device)
        aa = R.render(planes=args.planes, aa=n)
        listed = R._split.multisampled.listed()
        plain = R.render(planes=args.planes)
        surf, beauty = box(big.surface, n), box(big.beauty - big.fog, n)
        worst = np.abs(aa.surface - surf).max() / max(float(surf.max()), 1e-30)
        tab.row(name, f"{100 * listed.mean():.1f}", f"{100 * relative_rmse(aa.surface, surf):.3f}",
                f"{100 * worst:.1f}", f"{100 * relative_rmse(aa.beauty - aa.fog, beauty):.3f}",
                f"{100 * relative_rmse(plain.surface, surf):.1f}")
        R.close()


if __name__ == "__main__":
    main()
