"""A small light's cost on a GPU, for trees compared side by side (sh bench/tuning/gpu_all.sh ab TREE...):
perf.py's coverage case at 640x360/128 (the ~10% and ~100% plain spot: the frame with the light
minus the frame without it, with repeated frames run as graphs and with their launches submitted
one by one, and the GPU time of the light's kernel, CUDA events) and the ~10%
light's kernel with forced chunk counts.

    python bench/tuning/gpu_ab.py --label NAME [--device cuda:0] [--json PATH]

The tree timed is the one this file lies in (bench/_common.py puts its root first on the path).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import warp as wp

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/
from _common import Table  # noqa: E402
from perf import chunks_used, coverage_case, coverage_scene, light_kernel_ms  # noqa: E402

from fogvol import Renderer, RenderOptions  # noqa: E402

CHUNKS = (None, 6, 9, 12, 16, 24)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--label", required=True)
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--json")
    args = ap.parse_args()
    cov = coverage_case(args.device, None, (640, 360), 128)
    small, full = ([x if x is not None else 0.0 for x in cov[k]] for k in ("10%", "100%"))
    cov1 = coverage_case(args.device, None, (640, 360), 128, graphs=False)  # (a tree without graphs: the same)
    small1, full1 = (cov1[k][0] for k in ("10%", "100%"))
    forced = {}
    for chunks in CHUNKS:
        R = Renderer(coverage_scene((640, 360), 0.23), device=args.device, options=RenderOptions(plane_chunks=chunks))
        R.render(planes=128, to_host=False)  # (and the warm-up)
        used = chunks_used(R)
        forced["auto" if chunks is None else str(chunks)] = (used, light_kernel_ms(R, 128, repeats=15) * 1e3)
        R.close()
    row = [args.label, f"{small[0] * 1e6:.1f} / {full[0] * 1e6:.1f} ({small[0] / full[0]:.0%})",
           f"{small1 * 1e6:.1f} / {full1 * 1e6:.1f} ({small1 / full1:.0%})",
           f"{small[3] * 1e3:.1f} / {full[3] * 1e3:.1f} ({small[3] / max(full[3], 1e-12):.0%})"]
    row += [f"{us:.1f} ({used})" for used, us in forced.values()]
    Table(["tree", "640x360 frame us 10%/100%", "frame, launches one by one", "kernel us 10%/100%"]
          + [f"10% kernel, chunks {k}" for k in forced]).row(*row)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(device=wp.get_device(args.device).name, label=args.label,
                           frame_us={"10%": small[0] * 1e6, "100%": full[0] * 1e6},
                           frame_us_no_graphs={"10%": small1 * 1e6, "100%": full1 * 1e6},
                           kernel_us={"10%": small[3] * 1e3, "100%": full[3] * 1e3},
                           forced_chunks_kernel_us={k: dict(used=u, us=t) for k, (u, t) in forced.items()}),
                      fh, indent=2)


if __name__ == "__main__":
    main()
