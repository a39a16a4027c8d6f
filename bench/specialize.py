"""Specialized kernels against the full kernel (every feature compiled in, switched at run time).

    python bench/specialize.py [--quick] [--device cpu]

Renders each scene both ways, side by side in one run, and prints median frame times and their ratio.
The images must agree (the full kernel computes the same light); the max difference is printed too.
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import SCENES, Table, median_time, scene_path

import fogvol as fv
from fogvol import Renderer


def plain_scene() -> fv.Scene:
    """A plain spotlight over a floor: rounded, no shear, falloff, beam, cookie, noise or blockers."""
    import trimesh

    floor = trimesh.creation.box(extents=(12, 0.1, 12))
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    return fv.Scene(
        camera=fv.Camera(position=(-5, 2.5, 6), look_at=(0, 1.2, 0), fov=50, resolution=(640, 360), near=0.1, far=40),
        medium=fv.Medium(sigma_s=0.08, sigma_a=0.01),
        lights=[fv.Uberlight(position=(1.5, 6, -1), aim=(0, 0, 0.5), intensity=30, width=0.3, height=0.3)],
        meshes=[fv.Mesh(mesh=floor, translate=(0, -0.05, 0)), fv.Mesh(mesh=ball, translate=(0, 1.5, 0.2))],
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="plain scene only, fewer repeats")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--planes", type=int, default=128)
    args = ap.parse_args()
    scenes = [("plain", plain_scene())]
    if not args.quick:
        scenes += [(n, fv.load_scene(scene_path(n))) for n in SCENES]
    repeats = 3 if args.quick else 5
    out = Table(["scene", "precision", "specialized", "full", "full/spec", "max diff", "specialized features"],
                title=f"{args.planes} planes, 640x360, device {args.device}: median ms over {repeats} frames",
                widths=[12, 9, 11, 8, 9, 8, 30])
    for name, sc in scenes:
        R = Renderer(sc, device=args.device)
        for precision in ("fp32", "fp24"):
            res = {}
            for full in (False, True):
                t, _ = median_time(lambda: res.__setitem__(full, R.render(planes=args.planes, precision=precision,
                                                                            full=full)), repeats)
                res[("t", full)] = t
            diff = float(np.abs(res[True].beauty - res[False].beauty).max() / max(res[False].beauty.max(), 1e-30))
            out.row(name, precision, f"{res[('t', False)] * 1e3:.1f}", f"{res[('t', True)] * 1e3:.1f}",
                    f"{res[('t', True)] / res[('t', False)]:.2f}x", f"{diff:.1e}",
                    " / ".join(l.features for l in res[False].lights))
        R.close()


if __name__ == "__main__":
    main()
