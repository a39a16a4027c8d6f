"""The plane kernel's CUDA code generation and launch against its cost: fp32's hardware rcp/rsq/lg2
or the IEEE operations, a register cap, threads per block, the threads a small light's chunks aim
at and their least planes, and the lights whose shadow filter reads the footprint bounds.

    python bench/tuning/gpu_tune.py [--device cuda:0] [--json PATH] [--settings default,ieee,...]

For each setting (a fogvol.RenderOptions, named in SETTINGS):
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
import os
import sys

import warp as wp

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/
from perf import COVERAGE_WIDTHS, coverage_case, coverage_scene, scene_at, time_frames  # noqa: E402
from _common import SCENES, Table  # noqa: E402

from fogvol import Renderer, RenderOptions, render  # noqa: E402
from fogvol.reference import relative_rmse  # noqa: E402

# "default" is the shipped options; every other setting differs from it only where its name says.
DEFAULT = RenderOptions()
SETTINGS = {
    "default": DEFAULT,
    "ieee": DEFAULT.replace(hardware_fp32=False),
    "regs96-block256": DEFAULT.replace(cuda_max_registers=None, cuda_block_dim=256),
    "regs72": DEFAULT.replace(cuda_max_registers=72),
    "regs64": DEFAULT.replace(cuda_max_registers=64),
    **{f"chunks{n}": DEFAULT.replace(chunk_threads_per_sm=n) for n in (896, 1024, 1280, 1792, 2048, 3072, 4096)},
    **{f"min{n}": DEFAULT.replace(min_chunk_planes=n) for n in (6, 8, 10, 14, 16)},
    "min16-chunks2048": DEFAULT.replace(chunk_threads_per_sm=2048, min_chunk_planes=16),
    "bounds-all": DEFAULT.replace(footprint_bounds_gpu=("omni", "spot")),
    "bounds-none": DEFAULT.replace(footprint_bounds_gpu=()),
}


def kernel_resources(device, options: RenderOptions) -> tuple[int, int]:
    """(registers per thread, local bytes per thread) of the coverage spot's plane kernel, from the
    CUDA driver; (-1, -1) where that cannot be read."""
    R = Renderer(coverage_scene((640, 360), 0.23), device=device, options=options)
    try:
        R.render(planes=128, to_host=False)
        kernel = next(s for s in R.light_setups() if s is not None).kernel
        # the module is loaded for the block size it was launched with, not its default one
        ex = kernel.module.execs[(R.device.context, options.cuda_block_dim)]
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


def coverage(device, res, planes, options):
    """perf.py's coverage case, both costs in us: (frame with the light minus without, its kernel);
    with a mid-size light (~40% of the screen), whose chunks the chunk settings also change."""
    widths = COVERAGE_WIDTHS + (("40%", 0.45),)
    return {label: (t * 1e6, (kernel_ms or 0.0) * 1e3) for label, (t, _, _, kernel_ms)
            in coverage_case(device, None, res, planes, widths=widths, options=options).items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--json")
    ap.add_argument("--settings", default=",".join(SETTINGS), help="names from SETTINGS, in order")
    args = ap.parse_args()
    device = wp.get_device(args.device)
    reps = 20 if device.is_cuda else 1
    results = []
    tab = Table(["setting", "fp32 ops", "maxreg", "block", "chunk thr/SM", "min P", "regs/local B", "640x360 kernel",
                 "640x360 frame", "1080p kernel", "40% kernel 640x360 / 1080p", "dusty 1080p ms", "fp24 ms",
                 "lantern 1080p ms", "stage 1080p ms"],
                title=f"{device.name}: plane kernel settings; light costs in us (kernel = GPU time of its kernel, "
                      f"frame = frame with it minus without), 10% / 100% of the screen")
    for name in args.settings.split(","):
        opt = SETTINGS[name]
        regs = kernel_resources(args.device, opt)
        small = coverage(args.device, (640, 360), 128, opt)
        big = coverage(args.device, (1920, 1080), 256, opt)
        times = {}
        for scene, precision in (("dusty_room", "fp32"), ("dusty_room", "fp24"), ("lantern_omni", "fp32"),
                                 ("stage_spot", "fp32")):
            R = Renderer(scene_at(scene, (1920, 1080)), device=args.device, options=opt)
            times[(scene, precision)] = time_frames(R, reps, planes=256, precision=precision)[0] * 1e3
            R.close()
        dusty, dusty24 = times[("dusty_room", "fp32")], times[("dusty_room", "fp24")]
        lantern, stage = times[("lantern_omni", "fp32")], times[("stage_spot", "fp32")]
        rec = dict(setting=name, hardware_fp32=opt.hardware_fp32, max_registers=opt.cuda_max_registers,
                   chunk_threads_per_sm=opt.chunk_threads_per_sm, block_dim=opt.cuda_block_dim,
                   footprint_bounds=list(opt.footprint_bounds_gpu), min_chunk_planes=opt.min_chunk_planes,
                   registers=regs[0], local_bytes=regs[1], small=small, big=big, dusty_1080p_fp32_ms=dusty,
                   dusty_1080p_fp24_ms=dusty24, lantern_1080p_fp32_ms=lantern, stage_1080p_fp32_ms=stage)
        results.append(rec)
        s10, s100 = small["10%"], small["100%"]
        b10, b100 = big["10%"], big["100%"]
        s40, b40 = small["40%"], big["40%"]
        tab.row(name, "hw" if opt.hardware_fp32 else "ieee", opt.cuda_max_registers or "-", opt.cuda_block_dim,
                opt.chunk_threads_per_sm, opt.min_chunk_planes, f"{regs[0]}/{regs[1]}",
                f"{s10[1]:.1f} / {s100[1]:.1f} ({share(s10[1], s100[1])})",
                f"{s10[0]:.1f} / {s100[0]:.1f} ({share(s10[0], s100[0])})",
                f"{b10[1]:.0f} / {b100[1]:.0f} ({share(b10[1], b100[1])})",
                f"{s40[1]:.1f} / {b40[1]:.0f}", f"{dusty:.3f}", f"{dusty24:.3f}", f"{lantern:.3f}", f"{stage:.3f}")
        if args.json:  # after each setting: a run cut short keeps what it measured
            with open(args.json, "w") as fh:
                json.dump(dict(device=device.name, settings=results), fh, indent=2)
    # the hardware operations against the CPU's exact ones, on the default scenes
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
