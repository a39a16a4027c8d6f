"""Shadow maps by ray queries against the triangles drawn one by one (the CPU's default).

    python bench/shadow_maps.py [--device cpu] [--repeats 5]

For the first light of each default scene: the median time of each method (side by side, in
turns) and how many texels differ (hit against miss, or depths more than 1e-4 apart).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from _common import SCENES, Table, scene_path

import fogvol as fv
from fogvol import Renderer
from fogvol.constants import NO_HIT
from fogvol.shadow import build_shadow_map


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    t = Table(["scene", "map", "rays ms", "raster ms", "speed-up", "texels differ"], widths=[12, 14, 9, 9, 9, 14],
              title=f"{args.device}: shadow map of each scene's first light, medians of {args.repeats} in turns")
    for name in SCENES:
        sc = fv.load_scene(scene_path(name))
        R = Renderer(sc, device=args.device)
        light = sc.lights[0]
        maps, times = {}, {"rays": [], "raster": []}
        for method in times:
            maps[method] = build_shadow_map(light, R.mesh, R.device, keep_host=True, bands=R.bands,
                                            method=method).depth
        for _ in range(args.repeats):
            for method in times:
                t0 = time.perf_counter()
                build_shadow_map(light, R.mesh, R.device, bands=R.bands, method=method)
                times[method].append(time.perf_counter() - t0)
        a, b = maps["rays"], maps["raster"]
        both = (a < NO_HIT) & (b < NO_HIT)
        differ = int(((a < NO_HIT) != (b < NO_HIT)).sum() + (np.abs(a - b)[both] > 1e-4 * np.maximum(1, a[both])).sum())
        ms = {m: statistics.median(v) * 1e3 for m, v in times.items()}
        t.row(name, "x".join(map(str, a.shape)), f"{ms['rays']:.1f}", f"{ms['raster']:.1f}",
              f"{ms['rays'] / ms['raster']:.1f}x", f"{differ} of {a.size}")
        R.close()


if __name__ == "__main__":
    main()
