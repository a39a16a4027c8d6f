"""The golden images: every default scene's layers at 160x90 on the CPU, fp32 and fp24, one
thread per pixel and with each pixel's planes split over three threads, with uniform planes and
with interleaved offsets (jitter, the default). Their SHA-256 hashes
(and coarse block means, for a CPU whose compiled kernels round differently) are recorded in
tests/data/golden_160x90.json by ``python tests/golden.py --record``; test_golden_images.py
renders them again and compares. A change that is meant to leave images alone (a refactor)
must keep every hash."""

from __future__ import annotations

import hashlib
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(HERE, "data", "golden_160x90.json")
SCENES = ["dusty_room", "stage_spot", "lantern_omni", "sun_sweep"]
LAYERS = ["beauty", "fog", "surface", "depth", "fill", "shaded"]
PLANES = 64
BLOCK = 10  # block means over BLOCK x BLOCK pixels: a 16x9 grid


def cases():
    for name in SCENES:
        for precision in ("fp32", "fp24"):
            for chunks in (None, 3):
                for jitter in (False, True):
                    yield name, precision, chunks, jitter


def case_id(name, precision, chunks, jitter) -> str:
    return f"{name}-{precision}-{'chunked' if chunks else 'plain'}" + ("-jittered" if jitter else "")


def scene_for(name: str):
    import fogvol as fv

    sc = fv.load_scene(os.path.join(ROOT, "scenes", name + ".toml"))
    if sc.animated:
        sc = sc.frame(sc.animation.frames[-1])  # sun_sweep's last frame
    return sc.replace(camera=sc.camera.replace(resolution=(160, 90)))


def render_case(name, precision, chunks, jitter) -> dict:
    from fogvol import Renderer, RenderOptions

    R = Renderer(scene_for(name), device="cpu", threads=1, options=RenderOptions(plane_chunks=chunks))
    try:
        res = R.render(planes=PLANES, precision=precision, jitter=jitter)
    finally:
        R.close()
    return {k: np.ascontiguousarray(getattr(res, k), dtype=np.float32) for k in LAYERS}


def fingerprint(layers: dict) -> dict:
    out = {}
    for k, a in layers.items():
        h, w = a.shape[:2]
        blocks = a.reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, -1).astype(np.float64).mean(axis=(1, 3))
        out[k] = dict(sha256=hashlib.sha256(a.tobytes()).hexdigest(), blocks=np.round(blocks, 9).ravel().tolist())
    return out


def host_cpu() -> str:
    import warp as wp

    wp.init()
    from warp._src.context import _get_host_cpu_name

    return _get_host_cpu_name()


def record():
    import warp as wp

    out = dict(warp=wp.__version__, cpu=host_cpu(), planes=PLANES, cases={})
    for c in cases():
        out["cases"][case_id(*c)] = fingerprint(render_case(*c))
        print(case_id(*c), out["cases"][case_id(*c)]["beauty"]["sha256"][:16], flush=True)
    with open(DATA, "w") as fh:
        json.dump(out, fh, indent=0)


if __name__ == "__main__":
    sys.path.insert(0, ROOT)
    if "--record" in sys.argv:
        record()
    else:
        sys.exit("python tests/golden.py --record")
