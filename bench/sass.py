"""The plane kernel's CUDA machine code, counted without a GPU: registers, spills and the
instructions of the plane loop, for fp32 with the IEEE operations and with the hardware ones.

    python bench/sass.py [--arch 90]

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
import dataclasses
import glob
import os
import re
import shutil
import site
import subprocess
import sys
import tempfile

import warp as wp

from _common import SCENES, table
from perf import coverage_scene, scene_at

import fogvol.precision as FP
from fogvol.render import Renderer, render_kernel


def tool(name: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    for root in site.getsitepackages() + [site.getusersitepackages()]:
        hits = glob.glob(os.path.join(root, "nvidia", "*", "bin", name))
        if hits:
            return hits[0]
    return None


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


def kernels(hw: bool):
    """(label, plane kernel) of every case, built with HARDWARE_FP32 = hw."""
    FP.HARDWARE_FP32 = hw
    cases = [(f"{n} fp32", scene_at(n, (160, 90)), None, "fp32") for n in SCENES]
    cases += [("coverage spot (chunked) fp32", coverage_scene((160, 90), 0.23), 4, "fp32")]
    if hw:  # fp24 rounds exact results whatever the setting
        cases += [(f"{n} fp24", scene_at(n, (160, 90)), None, "fp24") for n in SCENES]
    out = []
    for label, sc, chunks, precision in cases:
        R = Renderer(sc, plane_chunks=chunks)
        R.render(planes=16, precision=precision, to_host=False)
        setup = next(s for s in R._setup_cache.values() if s is not None)
        fp, ps, F, n_chunks = setup[0], setup[1], setup[2], setup[7]
        # the kernel a GPU renderer builds for the same light (this one was built for the CPU)
        kernel = render_kernel(dataclasses.replace(F, cpu=False), hg=sc.medium.g != 0.0, stats=False,
                               equi=ps.kind == "equiangular", chunked=n_chunks > 1)
        out.append((label, F.describe(), kernel))
        R.close()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--arch", type=int, default=90, help="SM architecture (90: H100 / H200)")
    args = ap.parse_args()
    ptxas, nvdisasm = tool("ptxas"), tool("nvdisasm")
    if ptxas is None or nvdisasm is None:
        sys.exit("bench/sass.py: needs ptxas and nvdisasm: pip install nvidia-cuda-nvcc nvidia-cuda-nvdisasm")
    res = {}
    for hw in (False, True):
        for label, features, kernel in kernels(hw):
            res[(label, hw)] = (features, sass_of(kernel, args.arch, ptxas, nvdisasm))
    rows = []
    for (label, hw), (features, s) in res.items():
        if not hw and label.endswith("fp32"):
            continue
        ieee = res.get((label, False), (None, None))[1]
        rows.append([label, features, f"{ieee['registers']} / {s['registers']}" if ieee else s["registers"],
                     f"{ieee['spill_bytes']} / {s['spill_bytes']}" if ieee else s["spill_bytes"],
                     f"{ieee['total']} / {s['total']}" if ieee else s["total"],
                     f"{ieee['loop']} / {s['loop']}" if ieee else s["loop"],
                     f"{ieee['mufu']} / {s['mufu']}" if ieee else s["mufu"],
                     f"{ieee['calls']} / {s['calls']}" if ieee else s["calls"],
                     f"{s['loop'] / ieee['loop']:.2f}" if ieee else "-"])
    print(f"sm_{args.arch} plane kernels, IEEE fp32 ops / hardware fp32 ops (fp24: one build): registers, spill "
          f"bytes, instructions, plane-loop instructions, of them MUFU and CALL, and the loop's ratio")
    print(table(rows, ["case", "features", "registers", "spills", "instrs", "loop instrs", "MUFU", "CALL", "hw / ieee"]))


if __name__ == "__main__":
    main()
