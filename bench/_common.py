"""Shared helpers for the benchmark scripts (run them from the repository root)."""

from __future__ import annotations

import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

SCENES = ["dusty_room", "stage_spot", "lantern_omni"]


def scene_path(name: str) -> str:
    return os.path.join(ROOT, "scenes", name + ".toml")


def frame_arguments(description: str | None, resolution: str, planes: int):
    """An argument parser with the frame's --device, --resolution (WxH) and --planes; parse with
    parse_frame_arguments, which adds ``size`` (width, height)."""
    import argparse

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--resolution", default=resolution, help="WxH")
    ap.add_argument("--planes", type=int, default=planes)
    return ap


def parse_frame_arguments(ap):
    args = ap.parse_args()
    try:
        args.size = tuple(int(x) for x in args.resolution.split("x"))
        if len(args.size) != 2 or min(args.size) < 1:
            raise ValueError
    except ValueError:
        ap.error(f"--resolution must be WxH, not {args.resolution!r}")
    return args


def moved_light(sc, i: int, step: float = 0.001):
    """The scene with its first light moved i x ``step`` metres along x (a light that moves every
    frame: its shadow map and set-up are made anew)."""
    light = sc.lights[0]
    x, y, z = light.position
    return sc.replace(lights=[light.replace(position=(x + step * i, y, z))] + list(sc.lights[1:]))


def box4(img):
    """The image box-filtered 4x4 (as a viewer averages interleaved planes), rows and columns past
    a multiple of 4 dropped."""
    h, w = img.shape[0] // 4 * 4, img.shape[1] // 4 * 4
    return img[:h, :w].reshape(h // 4, 4, w // 4, 4, -1).mean(axis=(1, 3))


def median_time(fn, repeats: int = 5, warmup: int = 1):
    """Median wall time of fn() over ``repeats`` runs after ``warmup`` runs (which compile kernels)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), times


def table(rows, headers):
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(str(h).ljust(w) for h, w in zip(headers, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    for r in rows:
        out.append("  ".join(str(c).ljust(w) for c, w in zip(r, widths)))
    return "\n".join(out)


class Table:
    """A table printed as it is measured: a title and the header first, then each row as it comes
    (a run cut short keeps what it printed). Columns widen for a longer cell."""

    def __init__(self, headers, title: str | None = None, widths=None):
        self.headers = list(headers)
        self.widths = list(widths) if widths else [max(len(str(h)), 8) for h in self.headers]
        self.rows = []
        if title:
            print(title, flush=True)
        print("  ".join(str(h).ljust(w) for h, w in zip(self.headers, self.widths)), flush=True)
        print("  ".join("-" * w for w in self.widths), flush=True)

    def row(self, *cells):
        cells = [str(c) for c in cells]
        self.rows.append(cells)
        print("  ".join(c.ljust(w) for c, w in zip(cells, self.widths)), flush=True)
