"""The plane kernel's CUDA machine code, counted without a GPU: registers, spills and the
instructions of the plane loop, for fp32 with the IEEE operations and with the hardware ones.

    python bench/tuning/sass.py [--arch 90] [--json PATH]

Builds each default scene's plane kernel (and the perf.py coverage spot's chunked one), has
Warp's NVRTC write its PTX for sm_ARCH, and runs ptxas -v and nvdisasm on it. The two tools are
not fogvol dependencies: `pip install nvidia-cuda-nvcc nvidia-cuda-nvdisasm` puts them in
site-packages (found there or on PATH). The plane loop is the largest loop inside the kernel's
grid-stride loop; its size is static (instructions in its body, branches included), so it is an
upper bound on the instructions a fragment issues and a like-for-like comparison of variants.
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import re
import shutil
import site
import subprocess
import sys
import tempfile

import warp as wp

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/
from _common import SCENES, Table  # noqa: E402
from perf import coverage_scene, scene_at  # noqa: E402

from fogvol import Renderer, RenderOptions  # noqa: E402


def tool(name: str) -> str | None:
    """The pip-installed tool (nvidia-cuda-nvcc: as new as Warp's NVRTC), else one on PATH."""
    for root in site.getsitepackages() + [site.getusersitepackages()]:
        hits = glob.glob(os.path.join(root, "nvidia", "*", "bin", name))
        if hits:
            return hits[0]
    return shutil.which(name)


def sass_of(kernel, arch: int, ptxas: str, nvdisasm: str):
    with tempfile.TemporaryDirectory() as d:
        out = wp.compile_aot_module(kernel.module, arch=arch, use_ptx=True, module_dir=d)
        ptx = os.path.join(d, "k.ptx")
        with open(out[0], "rb") as src, open(ptx, "wb") as dst:
            dst.write(src.read().replace(b"\0", b""))  # NVRTC's terminating NUL is not PTX
        cubin = os.path.join(d, "k.cubin")
        info = subprocess.run([ptxas, f"-arch=sm_{arch}", "-v", ptx, "-o", cubin], capture_output=True, text=True,
                              check=True).stderr
        text = subprocess.run([nvdisasm, "-c", cubin], capture_output=True, text=True, check=True).stdout
    regs = int(re.search(r"Used (\d+) registers", info).group(1))
    spill = int(re.search(r"(\d+) bytes spill stores", info).group(1))
    labels, ins = {}, []
    for line in text.splitlines():
        m = re.match(r"^\.(L_x_\d+):", line.strip())
        if m:
            labels[m.group(1)] = len(ins)
            continue
        m = re.match(r"\s*/\*([0-9a-f]+)\*/\s+(.*);", line)
        if m:
            ins.append(m.group(2))
    loops = []
    for i, t in enumerate(ins):
        m = re.search(r"BRA.*`\(\.?(L_x_\d+)\)", t)
        if m and labels.get(m.group(1), i + 1) < i:
            loops.append((i - labels[m.group(1)] + 1, labels[m.group(1)], i))
    loops.sort()
    size, lo, hi = loops[-2] if len(loops) > 1 else loops[-1]  # the largest is the grid-stride loop
    ops = collections.Counter(re.sub(r"^@!?P\w+\s+", "", t).split()[0].split(".")[0] for t in ins[lo:hi + 1])
    return dict(registers=regs, spill_bytes=spill, total=len(ins), loop=size, mufu=ops["MUFU"],
                calls=ops["CALL"])


def kernels(hw: bool, bounds: tuple):
    """(label, features, plane kernel) of every case: the kernel a GPU renderer builds for its light
    (hardware_fp32 = hw), built here on the CPU."""
    cases = [(f"{n} fp32", scene_at(n, (160, 90)), None, "fp32") for n in SCENES]
    cases += [("coverage spot (chunked) fp32", coverage_scene((160, 90), 0.23), 4, "fp32")]
    if hw:  # fp24 rounds exact results whatever the setting
        cases += [(f"{n} fp24", scene_at(n, (160, 90)), None, "fp24") for n in SCENES]
    out = []
    for label, sc, chunks, precision in cases:
        opt = RenderOptions(plane_chunks=chunks, hardware_fp32=hw, variant="gpu", footprint_bounds_gpu=bounds)
        R = Renderer(sc, options=opt)
        R.render(planes=16, precision=precision, to_host=False)
        setup = next(s for s in R.light_setups() if s is not None)
        out.append((label, setup.features.describe(), setup.kernel))
        R.close()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--arch", type=int, default=90, help="SM architecture (90: H100 / H200)")
    ap.add_argument("--json", help="write the counts here")
    ap.add_argument("--footprint-bounds", default=",".join(RenderOptions().footprint_bounds_gpu),
                    help="light types whose filter reads the footprint bounds (RenderOptions.footprint_bounds_gpu)")
    args = ap.parse_args()
    ptxas, nvdisasm = tool("ptxas"), tool("nvdisasm")
    if ptxas is None or nvdisasm is None:
        sys.exit("bench/sass.py: needs ptxas and nvdisasm: pip install nvidia-cuda-nvcc nvidia-cuda-nvdisasm")
    res = {}
    for hw in (False, True):
        for label, features, kernel in kernels(hw, tuple(t for t in args.footprint_bounds.split(",") if t)):
            res[(label, hw)] = (features, sass_of(kernel, args.arch, ptxas, nvdisasm))
    tab = Table(["case", "features", "registers", "spills", "instrs", "loop instrs", "MUFU", "CALL", "hw / ieee"],
                title=f"sm_{args.arch} plane kernels, IEEE fp32 ops / hardware fp32 ops (fp24: one build): "
                      f"registers, spill bytes, instructions, plane-loop instructions, of them MUFU and CALL, and "
                      f"the loop's ratio", widths=[28, 54, 9, 6, 11, 11, 7, 6, 9])
    for (label, hw), (features, s) in res.items():
        if not hw and label.endswith("fp32"):
            continue
        ieee = res.get((label, False), (None, None))[1]
        pair = lambda k: f"{ieee[k]} / {s[k]}" if ieee else s[k]  # noqa: E731
        tab.row(label, features, pair("registers"), pair("spill_bytes"), pair("total"), pair("loop"), pair("mufu"),
                pair("calls"), f"{s['loop'] / ieee['loop']:.2f}" if ieee else "-")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump([dict(case=label, hardware_fp32=hw, features=f, **s) for (label, hw), (f, s) in res.items()], fh,
                      indent=1)


if __name__ == "__main__":
    main()
