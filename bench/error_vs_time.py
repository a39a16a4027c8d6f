"""Error against run time: planes x precision x placement x slab rule x render mode, for every
default scene (sun_sweep at frame 239).

    python bench/error_vs_time.py [--quick] [--resolution 128x72] [--out bench/out]

For each scene the float64 reference (fogvol.reference) is computed once; then every combination
of planes (8 ... 1024), precision (fp16, fp24, fp32), placement (uniform planes, or the
interleaved 4x4 offsets) and, for a scene with an inverse-square light, the slab rule (exact
falloff, or point samples: exact_slabs) is rendered, timed (median of 3 after a warm-up) and
compared. The render modes (fog_scale 0.5 and 0.25, aa 2, shadow_samples 4) run over 16 ... 256
planes in fp32 and fp24, both placements, exact slabs. Two errors, relative RMSE against the
reference: per pixel, and at display resolution (both images box-filtered 4x4, the way
interleaved sampling is meant to be seen). aa 2 is compared with the reference at twice the
resolution box-filtered 2x2 (the pixel's mean, which is what aa computes), every other mode with
the pixel-centre reference. Prints the table, the planes each scene needs for 1% error, each
scene's Pareto front, and writes error_vs_time.csv and a log-log plot (error_vs_time.png).
"""

from __future__ import annotations

import argparse
import dataclasses
import csv
import os


from _common import ROOT, box4, median_time, scene_path, table

import fogvol as fv
from fogvol.reference import relative_rmse, render_reference
from fogvol.render import Renderer
from fogvol.render.setup import inverse_square
from fogvol.scene import resolution

SCENES = ["dusty_room", "stage_spot", "lantern_omni", "sun_sweep"]
# render modes beyond the base one: name -> Renderer.render keywords
MODES = {"fog_scale 0.5": dict(fog_scale=0.5), "fog_scale 0.25": dict(fog_scale=0.25), "aa 2": dict(aa=2),
         "shadow_samples 4": dict(shadow_samples=4)}


def pareto(points):
    """Indices of the points no other point beats in both time and error."""
    idx = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in idx:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def reference_pair(sc, samples: int, aa: int):
    """(reference, its 4x4 box) for frames rendered with ``aa`` x ``aa`` samples per pixel: the
    reference at aa times the resolution, box-filtered aa x aa (the pixel's mean)."""
    if aa == 1:
        ref = render_reference(sc, samples=samples)
    else:
        w, h = sc.camera.width, sc.camera.height
        ref = render_reference(sc.replace(camera=sc.camera.replace(resolution=(w * aa, h * aa))), samples=samples)
        beauty = ref.beauty.reshape(h, aa, w, aa, -1).mean(axis=(1, 3))
        ref = dataclasses.replace(ref, beauty=beauty, fog=None, surface=None, depth=None)
    return ref, box4(ref.beauty)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--resolution", default="128x72")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "out"))
    args = ap.parse_args()
    res = resolution("--resolution", "64x36" if args.quick else args.resolution)
    planes = [8, 32, 128] if args.quick else [8, 16, 32, 64, 128, 256, 512, 1024]
    mode_planes = [32] if args.quick else [16, 32, 64, 128, 256]
    precisions = ["fp32", "fp24"] if args.quick else ["fp16", "fp24", "fp32"]
    rows = []
    for name in SCENES:
        sc = fv.load_scene(scene_path(name))
        if name == "sun_sweep":
            sc = sc.frame(239)
        sc = sc.replace(camera=sc.camera.replace(resolution=res))
        samples = 512 if args.quick else 2048
        refs = {"": reference_pair(sc, samples, 1)}
        print(f"{name}: reference error bound {refs[''][0].error_bound:.1e}", flush=True)
        R = Renderer(sc)
        rules = (True, False) if any(inverse_square(l) for l in sc.lights) else (True,)
        cases = [(n, p, jt, ex, "base") for n in planes for p in precisions for jt in (False, True) for ex in rules]
        cases += [(n, p, jt, True, mode) for mode in MODES for n in mode_planes for p in ("fp32", "fp24")
                  for jt in (False, True)]
        for n, precision, jitter, exact, mode in cases:
            kw = MODES.get(mode, {})
            aa = kw.get("aa", 1)
            if aa not in refs:
                refs[aa] = reference_pair(sc, samples, aa)
            ref, ref4 = refs[aa] if aa != 1 else refs[""]
            out = {}

            def frame():
                out["r"] = R.render(planes=n, precision=precision, jitter=jitter, exact_slabs=exact, **kw)

            t, _ = median_time(frame, 1 if args.quick else 3)
            img = out["r"].beauty
            rows.append(dict(scene=name, mode=mode, planes=n, precision=precision,
                             placement="interleaved" if jitter else "uniform",
                             slabs="exact" if exact else "midpoint", seconds=t,
                             rmse=relative_rmse(img, ref.beauty), rmse_display=relative_rmse(box4(img), ref4),
                             reference_bound=ref.error_bound))
        R.close()
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "error_vs_time.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(table([[r["scene"], r["mode"], r["planes"], r["precision"], r["placement"], r["slabs"],
                  f"{r['seconds'] * 1e3:.1f}", f"{r['rmse']:.2e}", f"{r['rmse_display']:.2e}"] for r in rows],
                ["scene", "mode", "planes", "precision", "placement", "slabs", "ms", "rmse", "rmse 4x4"]))
    print()
    base = [r for r in rows if r["mode"] == "base"]
    for name in SCENES:
        for metric in ("rmse", "rmse_display"):
            for placement in ("uniform", "interleaved"):
                sel = [r for r in base if r["scene"] == name and r["precision"] == "fp32" and r["placement"] == placement
                       and r["slabs"] == "exact"]
                ok = [r["planes"] for r in sel if r[metric] <= 0.01]
                need = min(ok) if ok else f"> {max(planes)}"
                print(f"{name}: {placement} planes, fp32, {metric}: 1% error needs {need} planes")
        wins = sum(1 for a in base for b in base if a["scene"] == b["scene"] == name and a["planes"] == b["planes"]
                   and a["precision"] == b["precision"] and a["slabs"] == b["slabs"] and a["placement"] == "interleaved"
                   and b["placement"] == "uniform" and a["rmse_display"] < b["rmse_display"])
        total = sum(1 for a in base if a["scene"] == name and a["placement"] == "interleaved")
        print(f"{name}: interleaved below uniform (4x4) in {wins} of {total} cases")
    for name in SCENES:
        for metric in ("rmse", "rmse_display"):
            sel = [r for r in rows if r["scene"] == name]
            front = sorted((sel[i] for i in pareto([(r["seconds"], r[metric]) for r in sel])), key=lambda r: r["seconds"])
            print(f"\n{name}: Pareto front, {metric}")
            print(table([[r["mode"], r["planes"], r["precision"], r["placement"], r["slabs"], f"{r['seconds'] * 1e3:.1f}",
                          f"{r[metric]:.2e}"] for r in front],
                        ["mode", "planes", "precision", "placement", "slabs", "ms", metric]))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed (pip install '.[bench]'): no plot")
        return
    fig, axes = plt.subplots(1, len(SCENES), figsize=(5 * len(SCENES), 4.3), squeeze=False)
    marks = {"fp16": "^", "fp24": "s", "fp32": "o"}
    styles = [(m, p) for m in ["base", *MODES] for p in ("uniform", "interleaved")]
    colours = {st: f"C{i}" for i, st in enumerate(styles)}
    for ax, name in zip(axes[0], SCENES):
        sel = [r for r in rows if r["scene"] == name]
        for r in sel:
            ax.scatter(r["seconds"] * 1e3, r["rmse_display"], marker=marks[r["precision"]],
                       color=colours[r["mode"], r["placement"]], s=22, alpha=0.8,
                       facecolors="none" if r["slabs"] == "midpoint" else None)
        front = pareto([(r["seconds"], r["rmse_display"]) for r in sel])
        fr = sorted((sel[i] for i in front), key=lambda r: r["seconds"])
        ax.plot([r["seconds"] * 1e3 for r in fr], [r["rmse_display"] for r in fr], "k--", lw=1, label="Pareto front")
        ax.axhline(0.01, color="grey", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(name)
        ax.set_xlabel("median frame time (ms)")
        ax.set_ylabel("relative RMSE vs reference (4x4 display)")
        ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker=m, ls="", color="k", label=p) for p, m in marks.items()]
    handles += [Line2D([], [], marker="o", ls="", color=colours[st], label=f"{st[0]}, {st[1]}") for st in styles]
    handles += [Line2D([], [], marker="o", ls="", color="k", markerfacecolor="none", label="point-sampled falloff"),
                Line2D([], [], ls="--", color="k", label="Pareto front")]
    axes[0][0].legend(handles=handles, fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "error_vs_time.png"), dpi=110)
    print(f"wrote {args.out}/error_vs_time.csv and error_vs_time.png")


if __name__ == "__main__":
    main()
