"""Frame times of the default scenes, against a numpy implementation and the device's arithmetic bound.

    python bench/perf.py [--quick] [--device cpu|cuda:0|all] [--json PATH] [--numpy-at-1080p]

Cases: every default scene at 1920x1080 with 256 planes and at 640x360 with 128 planes, fp32 and
fp24, on the CPU and on cuda:0 when there is one (--quick: the small CPU cases only). For each:
median frame time after a warm-up render (which compiles the kernels), with the layers left on
the device (the frame is finished; the host copy is timed apart as "readback"); fragments shaded
per second; and side by side

  (a) vs numpy: bench/numpy_planes.py, the same sampling-plane algorithm vectorized in numpy
      (fp32, CPU, same depth buffer and shadow maps as inputs), on the same frame, against the
      static frames: the median ratio of three numpy frames, each to the static frames after
      it; the images must agree within 1e-3 relative RMSE. Timed at 640x360 (at 1080p it takes
      minutes; pass --numpy-at-1080p to run it there too).
  (b) vs the arithmetic bound: fragments x operations per fragment / the device's FP32 rate.
      Operations are counted on the light's ps_2_0 listing (the fog-plane shader): per written
      lane, mad = 2, dp3 = 5, dp4 = 7, lrp = 3, pow = 3, every other ALU op 1 (transcendentals
      included), texture fetches 0. FP32 rate: H100 SXM / H200 66.9 TFLOP/s; a CPU core
      32 flop per cycle (AVX2 FMA) x its clock x cores.

Also: CPU scaling with 1 thread vs all cores; a light covering ~10% of the screen vs the same
light covering all of it (its pass, shadow map included); and peak memory at 1920x1080 against
what the image buffers, shadow maps and meshes need (measured in a child process).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

from _common import ROOT, SCENES, Table, scene_path

import warp as wp

import fogvol as fv
from fogvol.cost.asm import ALU_SLOTS
from fogvol.cost.listings import compose
from fogvol.reference import relative_rmse
from fogvol import Renderer, RenderOptions
from fogvol.uberlight import features_of

FLOPS_PER_LANE = {"mad": 2, "lrp": 3, "pow": 3}
FLOPS_PER_OP = {"dp3": 5, "dp4": 7, "dp2add": 4, "nrm": 7, "m3x3": 15, "m4x4": 28}


def listing_flops(program) -> int:
    total = 0
    for ins in program.instructions:
        if ins.op not in ALU_SLOTS:
            continue
        if ins.op in FLOPS_PER_OP:
            total += FLOPS_PER_OP[ins.op]
        else:
            total += FLOPS_PER_LANE.get(ins.op, 1) * len(ins.dst.swizzle)
    return total


def fp32_rate(device) -> tuple[float, str]:
    if device.is_cuda:
        name = device.name
        if "H100" in name or "H200" in name:
            return 66.9e12, name
        return device.sm_count * 128 * 2 * 1.7e9, name
    mhz = 0.0
    try:
        with open("/proc/cpuinfo") as fh:
            mhz = max(float(l.split(":")[1]) for l in fh if l.startswith("cpu MHz"))
    except (OSError, ValueError):
        mhz = 2500.0
    cores = os.cpu_count() or 1
    return cores * 32 * mhz * 1e6, f"{platform.processor() or 'cpu'} ({cores} cores, {mhz:.0f} MHz)"


def scene_at(name, res):
    sc = fv.load_scene(scene_path(name))
    return sc.replace(camera=sc.camera.replace(resolution=res))


def time_frames(R, repeats, **kw):
    R.render(to_host=False, **kw)  # warm-up: compiles and loads every kernel variant
    times, res = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        res = R.render(to_host=False, **kw)
        times.append(time.perf_counter() - t)
    t = time.perf_counter()
    res_host = R.render(**kw)
    readback = time.perf_counter() - t - statistics.median(times)
    return statistics.median(times), res, res_host, max(readback, 0.0)


def in_turns(first, second, pairs):
    """Time two calls taken in turns, so that the machine's drift (large on a shared host)
    affects both alike: medians of each and of the per-pair ratios first / second."""
    first()
    second()
    a, b = [], []
    for _ in range(pairs):
        for fn, out in ((first, a), (second, b)):
            t = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t)
    return statistics.median(a), statistics.median(b), statistics.median(x / y for x, y in zip(a, b))


def scaling_pairs(one, many, pairs, **kw):
    """Frames of two Renderers taken in turns (see in_turns)."""
    return in_turns(lambda: one.render(to_host=False, **kw), lambda: many.render(to_host=False, **kw), pairs)


@wp.kernel(enable_backward=False)
def _arithmetic(out: wp.array(dtype=float), n: int):
    i = wp.tid()
    x = float(i) * 1.0e-6
    for _k in range(n):
        x = wp.sqrt(x * x + 1.0) * 0.999 + wp.exp(-x)
    out[i] = x


def core_ceiling(threads, pairs=9, items=8192, n=2000):
    """What the machine's cores give at this moment: a pure-arithmetic kernel (no memory traffic,
    no host work) on one thread and split over ``threads`` threads, taken in turns."""
    from concurrent.futures import ThreadPoolExecutor

    out = wp.zeros(items, dtype=float, device="cpu")
    parts = np.linspace(0, items, threads + 1).astype(int)

    def run(a, b):
        wp.launch(_arithmetic, dim=int(b - a), inputs=[out[int(a):int(b)], n], device="cpu")

    run(0, 64)
    with ThreadPoolExecutor(threads) as pool:
        return in_turns(lambda: run(0, items), lambda: list(pool.map(lambda ab: run(*ab), zip(parts[:-1], parts[1:]))),
                        pairs)[2]


def flops_per_fragment(sc, precision):
    out = {}
    for light in sc.lights:
        F = features_of(light, precision, shadow=bool(sc.meshes))
        out[id(light)] = listing_flops(compose(F, sc.medium.g != 0).program)
    return out


NUMPY_PAIRS = 3  # numpy frames, each followed by static frames of fogvol's (see main)


def run_numpy(sc, R, planes):
    import numpy_planes as NP
    from fogvol.shadow import build_shadow_map
    from fogvol.uberlight import cookie_texture

    gbuffer = R.primary()
    depth, normal, albedo = (a.numpy() for a in gbuffer)
    lights = []
    for light, placed in zip(sc.lights, R.place(gbuffer[0], planes=planes)):
        fp, ps = placed.footprint, placed.planes
        if ps is None:
            continue
        sm = build_shadow_map(light, R.mesh, R.device, keep_host=True) if (R.has_mesh and light.shadow.enabled) else None
        cookie = cookie_texture(light) if light.cookie is not None else None
        lights.append((light, fp, ps, sm, cookie))
    t = time.perf_counter()
    fog, surf = NP.render_numpy(sc, depth, normal, albedo, lights)
    return time.perf_counter() - t, fog + surf  # the plane and surface passes; maps and depth are shared inputs


def coverage_scene(res, width):
    """A plain spot at the camera aimed at a floor; ``width`` sets its footprint (None: no light)."""
    import trimesh

    floor = trimesh.creation.box(extents=(60, 0.1, 60))
    cam = fv.Camera(position=(0, 3, 8), look_at=(0, 1, 0), fov=55, resolution=res, near=0.1, far=60)
    med = fv.Medium(sigma_s=0.08, sigma_a=0.01, g=0.3)
    meshes = [fv.Mesh(mesh=floor, translate=(0, -0.05, 0))]
    lights = []
    if width is not None:
        lights = [fv.Uberlight(position=(0, 3, 8.01), aim=(0, 1, 0), width=width, height=width * 0.5625, wedge=0.02,
                               hedge=0.02, intensity=10, roundness=0.5, cuton=0.2)]
    return fv.Scene(camera=cam, medium=med, lights=lights, meshes=meshes)


COVERAGE_WIDTHS = (("10%", 0.23), ("100%", 0.95))


def coverage_case(device, threads, res=(640, 360), planes=128, plane_chunks=None, widths=COVERAGE_WIDTHS,
                  graphs=None, options=None):
    """The plain spot at two sizes: its footprint ~10% and ~100% of the screen. A light's cost is
    the frame with it minus the frame without it (same meshes: primary rays are not the light's).
    ``plane_chunks=1`` keeps one thread per pixel on a GPU (for comparison); ``widths``: (label,
    spot width) pairs; ``graphs=False``: repeated frames submit their launches one by one;
    ``options``: the RenderOptions the others are applied to."""
    base = options or RenderOptions()
    reps = 20 if wp.get_device(device).is_cuda else 3

    def renderer(width, chunks=None):
        return Renderer(coverage_scene(res, width), device=device, threads=threads,
                        options=base.replace(plane_chunks=chunks, graphs=graphs))

    empty = renderer(None)
    t_empty = time_frames(empty, reps, planes=planes)[0]
    out = {}
    for label, width in widths:
        R = renderer(width, plane_chunks)
        t, r, _, _ = time_frames(R, reps, planes=planes)
        x0, y0, x1, y1 = r.lights[0].rect
        out[label] = (t - t_empty, (x1 - x0) * (y1 - y0) / (res[0] * res[1]), r.fragments_shaded,
                      light_kernel_ms(R, planes) if wp.get_device(device).is_cuda else None)
        R.close()
    return out


def sweep_light_cost(device, res=(640, 360)):
    """On a GPU: the plain spot's plane kernel (CUDA events) over footprint sizes and plane counts,
    with the chunks the renderer picks and with one thread per pixel, and a least-squares line
    time = fixed + per-fragment x fragments through each set: how much of a small light's cost
    does not follow its fragments; then the ~10% light with forced chunk counts."""

    @wp.kernel
    def nothing(a: wp.array(dtype=float)):
        i = wp.tid()
        a[i] = a[i] + 1.0

    buf = wp.zeros(res[0] * res[1], dtype=float, device=device)
    wp.launch(nothing, dim=buf.shape, inputs=[buf], device=device)
    empty = []
    for _ in range(20):
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
        wp.launch(nothing, dim=buf.shape, inputs=[buf], device=device)
        empty.append(sum(t.elapsed for t in wp.timing_end()))
    print(f"an almost empty kernel over {res[0]}x{res[1]} threads: {statistics.median(empty) * 1e3:.1f} us (CUDA events)")
    out = []
    tab = Table(["chunks", "planes", "width", "used", "fragments", "kernel us", "Gfrag/s"])

    def point(chunks, planes, width):
        R = Renderer(coverage_scene(res, width), device=device, options=RenderOptions(plane_chunks=chunks))
        r = R.render(planes=planes, to_host=False)
        frags = r.fragments_shaded  # read before the next frames overwrite the GPU's kept buffers
        used = chunks_used(R)
        ms = light_kernel_ms(R, planes, repeats=9)
        R.close()
        tab.row("auto" if chunks is None else chunks, planes, width, used, frags, f"{ms * 1e3:.1f}",
                f"{frags / ms / 1e6:.1f}")
        out.append(dict(chunks=chunks, planes=planes, width=width, used_chunks=used, fragments=frags, kernel_ms=ms))
        return frags, ms

    for chunks in (None, 1):
        for planes in (16, 128):
            f, t = np.array([point(chunks, planes, width) for width in (0.12, 0.23, 0.45, 0.7, 0.95)], float).T
            b, a = np.polyfit(f, t, 1)
            tab.row("fit", planes, "", "", "", f"{a * 1e3:.1f} fixed", f"{1 / b / 1e6:.1f}" if b > 0 else "-")
    for chunks in (2, 4, 8, 16, 32):  # the ~10% light with its planes split in as many chunks
        point(chunks, 128, 0.23)
    return dict(empty_kernel_ms=statistics.median(empty), points=out)


def chunks_used(R) -> int:
    """The most threads a pixel's planes went to in R's last frame (its first light's)."""
    return next(s for s in R.light_setups() if s is not None).n_chunks


def light_kernel_ms(R, planes, repeats=5):
    """GPU time of the light's plane kernel alone (CUDA events), median of a few frames: the
    device's share of the light's cost, apart from the host's launch overhead. (Its launches
    are submitted one by one for this: the events time launches, not a captured graph's kernels.)"""
    times = []
    one_by_one = Renderer(R.scene, device=R.device, options=R.options.replace(graphs=False))
    try:
        one_by_one.render(planes=planes, to_host=False)
        for _ in range(repeats):
            wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
            one_by_one.render(planes=planes, to_host=False)
            times.append(sum(t.elapsed for t in wp.timing_end() if "shade_light" in t.name))
    finally:
        one_by_one.close()
    return statistics.median(times)


def memory_child(name, device):
    """Run in a child process: peak memory of one 1080p / 256-plane frame against what it needs."""
    code = f"""
import sys, json, numpy as np
sys.path.insert(0, {os.path.join(ROOT, 'bench')!r})
import warp as wp, fogvol as fv
from perf import scene_at
from fogvol import Renderer
sc = scene_at({name!r}, (1920, 1080))
R = Renderer(sc, device={device!r})
dev = wp.get_device({device!r})
v, f, _ = sc.geometry()
def rss(key):
    for l in open('/proc/self/status'):
        if l.startswith(key):
            return int(l.split()[1]) * 1024
    return 0
if dev.is_cuda:
    wp.synchronize()
    base = wp.get_mempool_used_mem_current(dev)
else:
    base = rss('VmRSS:')
    open('/proc/self/clear_refs', 'w').write('5')
r = R.render(planes=256, to_host=not dev.is_cuda)
if dev.is_cuda:
    wp.synchronize()
    peak = wp.get_mempool_used_mem_high(dev) - base
else:
    peak = rss('VmHWM:') - base
maps = 0
for l in sc.lights:
    if l.shadow.enabled and sc.meshes:
        maps += (6 if l.type == 'omni' else 1) * l.shadow.resolution ** 2 * 4
need_images = 1920 * 1080 * (3 * 12 + 3 * 4)
mesh = len(v) * 12 + len(f) * 12
print(json.dumps(dict(peak_extra=peak, images=need_images, shadow_maps=maps, meshes=mesh)))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def gpu_checks(dev_name):
    """On a GPU: fp24 rounding bit-exact against the numpy twin, and the GPU image against the CPU's."""
    from fogvol import precision as P

    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2**32, size=1_000_000, dtype=np.uint64).astype(np.uint32)
    x = bits.view(np.float32)
    x = x[np.isfinite(x)]
    out = {}
    for fmt in ("fp24", "fp16"):
        for mode in ("nearest", "truncate"):
            got = P.warp_round(x, fmt, mode, device=dev_name)
            out[f"{fmt}/{mode} mismatches"] = int(np.count_nonzero(got.view(np.uint32) != P.round_to(x, fmt, mode).view(np.uint32)))
    for name in SCENES:
        sc = scene_at(name, (320, 180))
        for precision in ("fp32", "fp24"):
            a = Renderer(sc, device="cpu").render(planes=64, precision=precision).beauty
            b = Renderer(sc, device=dev_name).render(planes=64, precision=precision).beauty
            out[f"{name} {precision} gpu vs cpu rmse"] = relative_rmse(b, a)
    # the small light's planes split over threads and summed on the GPU: the fog of several
    # repeated frames against the CPU's one thread per pixel
    sc = coverage_scene((640, 360), 0.23)
    a = Renderer(sc, device="cpu").render(planes=128).fog
    R = Renderer(sc, device=dev_name)
    worst = max(relative_rmse(R.render(planes=128).fog, a) for _ in range(5))
    chunks = chunks_used(R)
    out[f"coverage 10% light, {chunks} chunks, fog gpu vs cpu rmse (worst of 5 frames)"] = worst
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="640x360 CPU cases only")
    ap.add_argument("--device", default="all", help="cpu, cuda:0 or all (default)")
    ap.add_argument("--json", help="write the tables here")
    ap.add_argument("--numpy-at-1080p", action="store_true")
    ap.add_argument("--no-numpy", action="store_true")
    ap.add_argument("--sweep", action="store_true",
                    help="GPU only: the small light's kernel over footprint sizes and plane counts, then exit")
    ap.add_argument("--small-light", action="store_true",
                    help="only the coverage case's two lights at 640x360, three frames each (for a profiler)")
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma-separated default scenes (all)")
    args = ap.parse_args()
    scenes = [n for n in args.scenes.split(",") if n]
    unknown = sorted(set(scenes) - set(SCENES))
    if unknown:
        ap.error(f"--scenes: unknown {', '.join(unknown)} (choose from {', '.join(SCENES)})")
    devices = [d.alias for d in wp.get_devices()] if args.device == "all" else [args.device]
    if args.quick:
        devices = ["cpu"]
    if args.small_light:
        for d in devices:
            for width in (0.23, 0.95):  # ~10% and ~100% of the screen
                R = Renderer(coverage_scene((640, 360), width), device=d)
                for _ in range(3):
                    R.render(planes=128, to_host=False)
                wp.synchronize()
                R.close()
        return
    if args.sweep:
        sweeps = [dict(device=wp.get_device(d).name, **sweep_light_cost(d)) for d in devices if wp.get_device(d).is_cuda]
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(sweeps, fh, indent=2)
        return
    sizes = [((640, 360), 128)] if args.quick else [((1920, 1080), 256), ((640, 360), 128)]
    results = []
    for dev_name in devices:
        device = wp.get_device(dev_name)
        rate, dev_label = fp32_rate(device)
        tab = Table(["scene", "res", "planes", "prec", "ms", "static ms", "Mfrag/s", "vs numpy", "numpy rmse",
                     "bound ms", "/bound", "readback"],
                    title=f"{dev_label}: median frame ms (layers left on the device; shadow maps rendered every "
                          f"frame, and reused for a static light), Mfrag/s, speed-up over numpy, image difference, "
                          f"arithmetic bound ms and how far above it, host readback ms",
                    widths=[12, 9, 6, 4, 8, 9, 8, 8, 10, 8, 7, 8])
        for name in scenes:
            for res, planes in sizes:
                sc = scene_at(name, res)
                R = Renderer(sc, device=dev_name, reuse_shadow_maps=False)  # every frame renders its maps
                R_static = Renderer(sc, device=dev_name)  # a static light reuses them
                for precision in ("fp32", "fp24"):
                    repeats = 20 if device.is_cuda else (3 if res[0] <= 640 else 1)
                    t, r, r_host, readback = time_frames(R, repeats, planes=planes, precision=precision)
                    t_static = time_frames(R_static, repeats, planes=planes, precision=precision)[0]
                    fl = flops_per_fragment(sc, precision)
                    counted = R.render(planes=planes, precision=precision, stats=True)  # per-light fragments
                    ops = sum(fl[id(l)] * st.fragments_shaded for l, st in zip(sc.lights, counted.lights))
                    bound = ops / rate
                    rec = dict(device=dev_label, scene=name, resolution=f"{res[0]}x{res[1]}", planes=planes,
                               precision=precision, ms=t * 1e3, static_ms=t_static * 1e3, fragments=r.fragments_shaded,
                               mfrag_per_s=r.fragments_shaded / t / 1e6, readback_ms=readback * 1e3,
                               bound_ms=bound * 1e3, vs_bound=t / bound if bound else float("nan"))
                    do_numpy = (not args.no_numpy and precision == "fp32" and not device.is_cuda
                                and (res[0] <= 640 or args.numpy_at_1080p))
                    if do_numpy:
                        # the numpy version takes fogvol's depth buffer and shadow maps, so it is set
                        # against the frame that reuses them (the same work: planes and surfaces)
                        # in turns with the static frames, so that the host's drift (~20% by the
                        # hour) affects both alike: medians of NUMPY_PAIRS numpy frames and of their
                        # ratios to the median of three static frames after each. The first frame
                        # after numpy is not timed: OpenBLAS's threads spin for a while after its
                        # last call and take one of two cores from it (lantern_omni +25 ms; with
                        # OPENBLAS_NUM_THREADS=1 neither it nor numpy's own time changes)
                        np_times, ratios = [], []
                        for _ in range(NUMPY_PAIRS):
                            t_np, img_np = run_numpy(sc, R, planes)
                            R_static.render(planes=planes, precision=precision, to_host=False)
                            frames = []
                            for _ in range(3):
                                t0 = time.perf_counter()
                                R_static.render(planes=planes, precision=precision, to_host=False)
                                frames.append(time.perf_counter() - t0)
                            np_times.append(t_np)
                            ratios.append(t_np / statistics.median(frames))
                        rec["numpy_ms"] = statistics.median(np_times) * 1e3
                        rec["numpy_rmse"] = relative_rmse(r_host.beauty, img_np)
                        rec["vs_numpy"] = statistics.median(ratios)
                        rec["vs_numpy_pairs"] = ratios
                    results.append(rec)
                    tab.row(name, rec["resolution"], planes, precision, f"{rec['ms']:.2f}", f"{t_static * 1e3:.2f}",
                            f"{rec['mfrag_per_s']:.1f}", f"{rec['vs_numpy']:.1f}x" if "vs_numpy" in rec else "-",
                            f"{rec['numpy_rmse']:.1e}" if "numpy_rmse" in rec else "-",
                            f"{rec['bound_ms']:.3f}", f"{rec['vs_bound']:.1f}x", f"{rec['readback_ms']:.1f}")
                R.close()
                R_static.close()
        extra = {}
        if device.is_cpu:
            sc = scene_at("stage_spot", (640, 360))
            one = Renderer(sc, device="cpu", threads=1)
            allc = Renderer(sc, device="cpu")
            t1, tn, ratio = scaling_pairs(one, allc, 9, planes=128)
            ceiling = core_ceiling(allc.threads)
            extra["threads"] = dict(one_ms=t1 * 1e3, all_ms=tn * 1e3, cores=allc.threads, speedup=ratio,
                                    arithmetic_kernel_speedup=ceiling)
            print(f"\nCPU scaling (stage_spot 640x360, 128 planes; median of 9 frame pairs, one after the other): "
                  f"1 thread {t1 * 1e3:.0f} ms, {allc.threads} threads {tn * 1e3:.0f} ms: {ratio:.2f}x; "
                  f"a pure-arithmetic kernel on the same cores just after: {ceiling:.2f}x")
        if device.is_cuda:
            checks = gpu_checks(dev_name)
            extra["checks"] = checks
            for k, v in checks.items():
                print(f"{k}: {v}")
        extra["coverage"] = {}
        for res, planes in sizes[::-1]:
            cov = coverage_case(dev_name, None, res, planes)
            extra["coverage"][f"{res[0]}x{res[1]}"] = {k: dict(ms=v[0] * 1e3, scissor=v[1], fragments=v[2],
                                                             kernel_ms=v[3]) for k, v in cov.items()}
            print(f"{res[0]}x{res[1]}, {planes} planes: light covering ~10% of the screen (scissor "
                  f"{cov['10%'][1]:.0%}): {cov['10%'][0] * 1e3:.3f} ms; covering all of it (scissor "
                  f"{cov['100%'][1]:.0%}): {cov['100%'][0] * 1e3:.3f} ms: {cov['10%'][0] / cov['100%'][0]:.0%}")
            if cov["10%"][3] is not None:
                print(f"  the light's kernel alone (GPU time): {cov['10%'][3]:.3f} ms vs {cov['100%'][3]:.3f} ms: "
                      f"{cov['10%'][3] / cov['100%'][3]:.0%}")
                one = coverage_case(dev_name, None, res, planes, plane_chunks=1)
                extra["coverage"][f"{res[0]}x{res[1]} one thread per pixel"] = {
                    k: dict(ms=v[0] * 1e3, kernel_ms=v[3]) for k, v in one.items()}
                print(f"  with one thread per pixel (planes not split): {one['10%'][0] * 1e3:.3f} ms vs "
                      f"{one['100%'][0] * 1e3:.3f} ms: {one['10%'][0] / one['100%'][0]:.0%}; kernels "
                      f"{one['10%'][3]:.3f} vs {one['100%'][3]:.3f} ms")
        if not args.quick:
            mem = {}
            for name in scenes:
                m = memory_child(name, dev_name)
                if m:
                    need = m["images"] + m["shadow_maps"] + m["meshes"]
                    m["ratio"] = (m["peak_extra"] + m["meshes"]) / need
                    mem[name] = m
                    print(f"peak memory {name} 1080p: {(m['peak_extra'] + m['meshes']) / 2**20:.0f} MiB for "
                          f"{need / 2**20:.0f} MiB of image buffers, shadow maps and meshes: {m['ratio']:.2f}x")
            extra["memory"] = mem
        results.append(dict(device=dev_label, **extra))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
