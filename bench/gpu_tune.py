"""The plane kernel's CUDA code generation and launch against its cost: fp32's hardware rcp/rsq/lg2
or the IEEE operations, a register cap, threads per block, the threads a small light's chunks aim
at and their least planes, and the lights whose shadow filter reads the footprint bounds.

    python bench/gpu_tune.py [--device cuda:0] [--json PATH] [--settings default,ieee,...]

For each setting (fogvol.precision.HARDWARE_FP32, fogvol.render.CUDA_MAX_REGISTERS,
CUDA_BLOCK_DIM, CHUNK_THREADS_PER_SM and MIN_CHUNK_PLANES, fogvol.uberlight.FOOTPRINT_BOUNDS; named
in SETTINGS):
the registers and local memory the compiler gave the plane kernel, the coverage case's lights
(perf.py: a plain spot over ~10%, ~40% and ~100% of the screen) at 640x360/128 and 1920x1080/256
(GPU time of the light's kernel, CUDA events, and the frame with the light minus the frame
without it), the window scene at 1080p/256 with a static light, fp32 and fp24, and the omni and
stage scenes at 1080p/256 fp32 (median frame ms). All on one device in one run, so the settings
are compared side by side.
"""

from __future__ import annotations

import argparse
import ctypes
import json

import warp as wp

from perf import COVERAGE_WIDTHS, coverage_case, coverage_scene, scene_at, time_frames
from _common import SCENES, table

import fogvol.precision as FP
import fogvol.render as FR
import fogvol.uberlight as U
from fogvol.reference import relative_rmse
from fogvol.render import Renderer, render

# name: (hardware fp32 ops, register cap, threads per block, chunk threads per SM, light types whose
# fp32 shadow filter reads the footprint bounds, a chunk's least planes); "default" is the shipped
# settings, and every other differs from it only where its name says.
# On an H100 (this script, commit e424100) a cap of 72 or 80 registers and 128 threads per block
# took the 1080p frames 9-13% below the compiler's 96 registers at 256 threads.
DEFAULT = (FP.HARDWARE_FP32, FR.CUDA_MAX_REGISTERS, FR.CUDA_BLOCK_DIM, FR.CHUNK_THREADS_PER_SM, U.FOOTPRINT_BOUNDS,
           FR.MIN_CHUNK_PLANES)


FIELDS = ("hw", "maxreg", "block", "chunk_threads", "bounds", "min_planes")


def varied(**changes):
    """DEFAULT with the named fields changed (maxreg=None: no cap)."""
    d = dict(zip(FIELDS, DEFAULT))
    d.update(changes)
    return tuple(d[f] for f in FIELDS)


SETTINGS = {
    "default": DEFAULT,
    "ieee": varied(hw=False),
    "regs96-block256": varied(maxreg=None, block=256),
    "regs72": varied(maxreg=72),
    "regs64": varied(maxreg=64),
    **{f"chunks{n}": varied(chunk_threads=n) for n in (896, 1024, 1280, 1792, 2048, 3072, 4096)},
    **{f"min{n}": varied(min_planes=n) for n in (6, 8, 10, 14, 16)},
    "min16-chunks2048": varied(chunk_threads=2048, min_planes=16),
    "bounds-all": varied(bounds=("omni", "spot")),
    "bounds-none": varied(bounds=()),
}


def apply(setting):
    (FP.HARDWARE_FP32, FR.CUDA_MAX_REGISTERS, FR.CUDA_BLOCK_DIM, FR.CHUNK_THREADS_PER_SM, U.FOOTPRINT_BOUNDS,
     FR.MIN_CHUNK_PLANES) = setting


def kernel_resources(device) -> tuple[int, int]:
    """(registers per thread, local bytes per thread) of the coverage spot's plane kernel, from the
    CUDA driver; (-1, -1) where that cannot be read."""
    R = Renderer(coverage_scene((640, 360), 0.23), device=device)
    try:
        R.render(planes=128, to_host=False)
        kernel = next(iter(R._setup_cache.values()))[5]
        # the module is loaded for the block size it was launched with, not its default one
        ex = kernel.module.execs[(R.device.context, FR.CUDA_BLOCK_DIM)]
        hooks = ex.get_kernel_hooks(kernel)
        cuda = ctypes.CDLL("libcuda.so.1")
        out = []
        for attr in (4, 3):  # CU_FUNC_ATTRIBUTE_NUM_REGS, CU_FUNC_ATTRIBUTE_LOCAL_SIZE_BYTES
            v = ctypes.c_int(-1)
            cuda.cuFuncGetAttribute(ctypes.byref(v), attr, ctypes.c_void_p(hooks.forward))
            out.append(v.value)
        return out[0], out[1]
    except Exception as e:  # noqa: BLE001 (a diagnostic only)
        print(f"registers not read: {type(e).__name__}: {e}", flush=True)
        return -1, -1
    finally:
        R.close()


def share(part, whole):
    return f"{part / whole:.0%}" if whole > 0 else "-"  # kernel times are CUDA events: none on a CPU


def coverage(device, res, planes):
    """perf.py's coverage case, both costs in us: (frame with the light minus without, its kernel);
    with a mid-size light (~40% of the screen), whose chunks the chunk settings also change."""
    widths = COVERAGE_WIDTHS + (("40%", 0.45),)
    return {label: (t * 1e6, (kernel_ms or 0.0) * 1e3)
            for label, (t, _, _, kernel_ms) in coverage_case(device, None, res, planes, widths=widths).items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--json")
    ap.add_argument("--settings", default=",".join(SETTINGS), help="names from SETTINGS, in order")
    args = ap.parse_args()
    device = wp.get_device(args.device)
    reps = 20 if device.is_cuda else 1
    rows, results = [], []
    for name in args.settings.split(","):
        hw, maxreg, block, chunk_threads, bounds, min_planes = SETTINGS[name]
        apply(SETTINGS[name])
        regs = kernel_resources(args.device)
        small = coverage(args.device, (640, 360), 128)
        big = coverage(args.device, (1920, 1080), 256)
        R = Renderer(scene_at("dusty_room", (1920, 1080)), device=args.device)
        dusty = time_frames(R, reps, planes=256)[0] * 1e3
        dusty24 = time_frames(R, reps, planes=256, precision="fp24")[0] * 1e3
        R.close()
        R = Renderer(scene_at("lantern_omni", (1920, 1080)), device=args.device)
        lantern = time_frames(R, reps, planes=256)[0] * 1e3
        R.close()
        R = Renderer(scene_at("stage_spot", (1920, 1080)), device=args.device)
        stage = time_frames(R, reps, planes=256)[0] * 1e3
        R.close()
        rec = dict(setting=name, hardware_fp32=hw, max_registers=maxreg, chunk_threads_per_sm=chunk_threads,
                   block_dim=block, footprint_bounds=list(bounds), min_chunk_planes=min_planes, registers=regs[0], local_bytes=regs[1],
                   small=small, big=big, dusty_1080p_fp32_ms=dusty, dusty_1080p_fp24_ms=dusty24,
                   lantern_1080p_fp32_ms=lantern, stage_1080p_fp32_ms=stage)
        results.append(rec)
        s10, s100 = small["10%"], small["100%"]
        b10, b100 = big["10%"], big["100%"]
        s40, b40 = small["40%"], big["40%"]
        rows.append([name, "hw" if hw else "ieee", maxreg or "-", block, chunk_threads, min_planes,
                     f"{regs[0]}/{regs[1]}",
                     f"{s10[1]:.1f} / {s100[1]:.1f} ({share(s10[1], s100[1])})",
                     f"{s10[0]:.1f} / {s100[0]:.1f} ({share(s10[0], s100[0])})",
                     f"{b10[1]:.0f} / {b100[1]:.0f} ({share(b10[1], b100[1])})",
                     f"{s40[1]:.1f} / {b40[1]:.0f}",
                     f"{dusty:.3f}", f"{dusty24:.3f}", f"{lantern:.3f}", f"{stage:.3f}"])
        print(rows[-1], flush=True)
        if args.json:  # after each setting: a run cut short keeps what it measured
            with open(args.json, "w") as fh:
                json.dump(dict(device=device.name, settings=results), fh, indent=2)
    print(f"\n{device.name}: plane kernel settings; light costs in us (kernel = GPU time of its kernel, "
          f"frame = frame with it minus without), 10% / 100% of the screen")
    print(table(rows, ["setting", "fp32 ops", "maxreg", "block", "chunk thr/SM", "min P", "regs/local B", "640x360 kernel", "640x360 frame", "1080p kernel",
                       "40% kernel 640x360 / 1080p",
                       "dusty 1080p ms", "fp24 ms", "lantern 1080p ms", "stage 1080p ms"]))
    # the hardware operations against the CPU's exact ones, on the default scenes
    apply(SETTINGS["default"])
    checks = {}
    for name in SCENES:
        sc = scene_at(name, (640, 360))
        checks[f"{name} fp32"] = relative_rmse(render(sc, device=args.device).beauty, render(sc, device="cpu").beauty)
        print(f"{name} fp32: GPU (hardware fp32 ops) vs CPU relative rmse {checks[f'{name} fp32']:.2e}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(device=device.name, settings=results, gpu_vs_cpu=checks), fh, indent=2)


if __name__ == "__main__":
    main()
