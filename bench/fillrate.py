"""Fill-rate sweep: plane count x resolution x light size x features on/off.

    python bench/fillrate.py [--quick] [--device cpu|cuda:0] [--out bench/out]

For every configuration it renders the frame (median of a few, after a warm-up), counts the
fragments shaded, and prints side by side the fragments per second measured on the Warp device
and the frame time the cost model predicts for an R300 (8 pipes, 325 MHz) under both R3x0 models
(the 2003 driver and the r300 compiler; a shader that does not fit ps_2_0 costed as its multipass
split). Writes fillrate.csv and fillrate.png (matplotlib) under --out.
"""

from __future__ import annotations

import argparse
import csv
import os

import numpy as np

from _common import ROOT, Table, median_time

import fogvol as fv
from fogvol.cost.model import scene_cost
from fogvol import Renderer


def sweep_scene(size: float, features: bool, resolution) -> fv.Scene:
    import trimesh

    floor = trimesh.creation.box(extents=(14, 0.1, 14))
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    extra = dict(falloff=2.0, beamdistribution=1.5, noiseamp=0.6, shearx=0.05,
                 cookie=np.random.default_rng(1).uniform(0.3, 1.0, (32, 32, 3)).astype(np.float32)) if features else {}
    light = fv.Uberlight(position=(1.5, 6, -1), aim=(0, 0, 0.5), intensity=30, width=size, height=size,
                         wedge=0.05, hedge=0.05, roundness=0.7, **extra)
    return fv.Scene(
        camera=fv.Camera(position=(-5, 2.5, 6), look_at=(0, 1.2, 0), fov=50, resolution=resolution, near=0.1, far=40),
        medium=fv.Medium(sigma_s=0.08, sigma_a=0.01, g=0.3),
        lights=[light],
        meshes=[fv.Mesh(mesh=floor, translate=(0, -0.05, 0)), fv.Mesh(mesh=ball, translate=(0, 1.5, 0.2))],
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "out"))
    args = ap.parse_args()
    if args.quick:
        planes, resolutions, sizes = [32, 128], [(320, 180)], [0.15, 0.45]
    else:
        planes, resolutions, sizes = [32, 128, 256], [(320, 180), (640, 360), (1280, 720)], [0.15, 0.45]
    rows = []
    out_t = Table(["res", "light", "features", "planes", "shaded", "device ms", "Mfrag/s", "passes", "cyc/frag",
                   "R300 ms", "R300 fps", "r300c ms"],
                  title=f"device {args.device}; measured fp32 frame on the device vs the cost model's R300 "
                        f"prediction (fp24 listing; 2003 driver, and r300c: the r300-compiler model)")
    for res in resolutions:
        for size in sizes:
            for feat in (False, True):
                sc = sweep_scene(size, feat, res)
                R = Renderer(sc, device=args.device)
                for n in planes:
                    out = {}
                    t, _ = median_time(lambda: out.__setitem__("r", R.render(planes=n, precision="fp32")), 3)
                    shaded = out["r"].fragments_shaded
                    fc = scene_cost(sc, precision="fp24", planes=n, device=args.device)
                    modern = scene_cost(sc, precision="fp24", planes=n, device=args.device, model="r300-compiler")
                    lc = fc.lights[0]
                    rows.append(dict(resolution=f"{res[0]}x{res[1]}", light=size, features="on" if feat else "off",
                                     planes=n, shaded=shaded, seconds=t, frag_per_s=shaded / t,
                                     ps20_alu_slots=lc.counts["ps20_alu_slots"], ps20_fits=lc.counts["fits_ps20"],
                                     passes=len(lc.passes), cycles_per_fragment=sum(max(a, x, 1) for a, x in lc.passes),
                                     r300_ms=fc.seconds * 1e3, r300_fps=1.0 / fc.seconds if fc.seconds else 0.0,
                                     r300_compiler_ms=modern.seconds * 1e3))
                    r = rows[-1]
                    out_t.row(r["resolution"], r["light"], r["features"], r["planes"], r["shaded"],
                              f"{r['seconds'] * 1e3:.1f}", f"{r['frag_per_s'] / 1e6:.1f}", r["passes"],
                              r["cycles_per_fragment"], f"{r['r300_ms']:.2f}", f"{r['r300_fps']:.0f}",
                              f"{r['r300_compiler_ms']:.2f}")
                R.close()
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "fillrate.csv")
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed (pip install '.[bench]'): no plot")
        return
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for feat, marker in (("off", "o"), ("on", "s")):
        sel = [r for r in rows if r["features"] == feat]
        ax[0].scatter([r["shaded"] for r in sel], [r["seconds"] * 1e3 for r in sel], marker=marker,
                      label=f"features {feat}")
        ax[1].scatter([r["shaded"] for r in sel], [r["r300_ms"] for r in sel], marker=marker,
                      label=f"features {feat}, 2003 driver")
        ax[1].scatter([r["shaded"] for r in sel], [r["r300_compiler_ms"] for r in sel], marker=marker,
                      facecolors="none", edgecolors="grey", label=f"features {feat}, r300-compiler model")
    for a, title in ((ax[0], f"measured on {args.device}"), (ax[1], "predicted R300 (8 x 325 MHz)")):
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_xlabel("fragments shaded per frame")
        a.set_ylabel("frame time (ms)")
        a.set_title(title)
        a.legend()
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "fillrate.png"), dpi=110)
    print(f"wrote {path} and fillrate.png")


if __name__ == "__main__":
    main()
