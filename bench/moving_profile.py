"""Where a moving-light frame's time goes on a device: dusty_room with its sun shifted a
millimetre a frame, against repeats of one frame.

    python bench/moving_profile.py [--device cuda:0] [--resolution 1920x1080] [--planes 256]
                                   [--frames 40] [--profile PATH] [--no-jitter]

Prints the medians of a moving frame (set_scene and the render call's host time, and the time
until the device is idle; the moved scenes are built beforehand) and of a static one, and each
one's time a frame when frames are queued in a row without waiting (as a sequence renders them);
the pieces a moving frame adds, timed alone (its shadow map, with and without its bounds); on a
GPU, whether a set-up's small upload waits for the kernels queued before it; the frame's host
time by stage; on a GPU, the moved frames (queued in a row) against the CPU's and a fresh
Renderer's; and the functions a profiler finds
most time in over the moving frames (host time: a wait for the device shows as time in a
synchronizing call).
"""

from __future__ import annotations

import cProfile
import io
import pstats
import statistics
import time

import numpy as np
from _common import Table, frame_arguments, moved_light, parse_frame_arguments, scene_path

import fogvol as fv
from fogvol.render import Renderer


def timed(fn, sync, n: int) -> tuple:
    host, idle = [], []
    for i in range(n):
        t = time.perf_counter()
        fn(i)
        host.append(time.perf_counter() - t)
        sync()
        idle.append(time.perf_counter() - t)
    return statistics.median(host) * 1e3, statistics.median(idle) * 1e3


# the host stages of a moving frame, timed by wrapping the functions that make them
STAGES = (("fogvol.render.renderer", None, "place_lights"), ("fogvol.render.renderer", None, "make_setup"),
          ("fogvol.render.setup.PL", None, "place_planes"), ("fogvol.render.setup", None, "light_frame"),
          ("fogvol.render.setup", None, "light_params"), ("fogvol.render.setup", None, "chunks_for"),
          ("fogvol.render.setup", None, "planes_in"), ("fogvol.render.renderer", "Renderer", "_shadow_map"),
          ("fogvol.render.renderer", "Renderer", "_record_lights"), ("fogvol.render.renderer", None, "run_ops"),
          ("fogvol.render.renderer", "Renderer", "_result"), ("fogvol.render.renderer", "Renderer", "set_scene"))


def stage_times(frame, n: int) -> dict:
    """Median host ms per frame of each stage over ``n`` calls of ``frame(i)`` (a stage's wait for
    the device shows as its time: place_lights's depth read-back, _result's wait)."""
    import importlib

    spent: dict = {}
    undo = []
    for mod_name, cls, name in STAGES:
        path = mod_name.split(".")
        owner = importlib.import_module(".".join(path[:3]))
        for attr in path[3:]:
            owner = getattr(owner, attr)
        if cls is not None:
            owner = getattr(owner, cls)
        f = getattr(owner, name)

        def timed_call(*a, _f=f, _name=name, **k):
            t = time.perf_counter()
            try:
                return _f(*a, **k)
            finally:
                spent[_name][-1] += time.perf_counter() - t

        spent[name] = []
        undo.append((owner, name, f))
        setattr(owner, name, timed_call)
    try:
        for i in range(n):
            for v in spent.values():
                v.append(0.0)
            frame(i)
    finally:
        for owner, name, f in undo:
            setattr(owner, name, f)
    return {k: statistics.median(v) * 1e3 for k, v in spent.items()}


def main():
    import warp as wp

    from fogvol.shadow import build_shadow_map

    ap = frame_arguments(__doc__.splitlines()[0], "1920x1080", 256)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--profile", help="write the full profile (pstats text) here")
    ap.add_argument("--no-jitter", action="store_true", help="uniform planes instead of the default interleaved ones")
    args = parse_frame_arguments(ap)
    w, h = args.size
    sc = fv.load_scene(scene_path("dusty_room"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(w, h)),
                    render=sc.render.replace(jitter=not args.no_jitter))
    R = Renderer(sc, device=args.device)
    dev = R.device
    sync = lambda: wp.synchronize_device(dev)  # noqa: E731
    step = [0]
    # the moved scenes are built before they are timed: building one (Scene.replace, which checks
    # every field) is the caller's work, timed apart below
    moved = [moved_light(sc, i) for i in range(3 * args.frames + 4)]

    def moving(_i, wait=True):
        step[0] += 1
        R.set_scene(moved[step[0] % len(moved)])
        R.render(planes=args.planes, to_host=False, wait=wait)

    def static(_i, wait=True):
        R.render(planes=args.planes, to_host=False, wait=wait)

    def in_a_row(frame, n: int) -> float:
        """ms a frame over n frames queued one after another (wait=False, as a sequence renders
        them), the device waited for once at the end: the rate of a sweep."""
        sync()
        t = time.perf_counter()
        for i in range(n):
            frame(i, wait=False)
        sync()
        return (time.perf_counter() - t) / n * 1e3

    for _ in range(3):
        moving(0)
    sync()
    tab = Table(["frame", "host ms", "until idle ms"], title=f"dusty_room {w}x{h} / {args.planes} planes on "
                                                           f"{dev.name if dev.is_cuda else dev.alias}")
    mv = timed(moving, sync, args.frames)
    R.set_scene(sc)
    static(0)
    sync()
    st = timed(static, sync, args.frames)
    tab.row("moving", f"{mv[0]:.2f}", f"{mv[1]:.2f}")
    tab.row("static", f"{st[0]:.2f}", f"{st[1]:.2f}")
    # the median of 5 runs of frames in a row, each kind in turns
    rows = {"moving": [], "static": []}
    for _ in range(5):
        R.set_scene(sc)
        rows["static"].append(in_a_row(static, args.frames))
        rows["moving"].append(in_a_row(moving, args.frames))
    for name, v in rows.items():
        tab.row(f"{name}, {args.frames} in a row (wait=False)", "", f"{statistics.median(v):.2f} a frame")

    light = sc.lights[0]
    parts = Table(["piece alone", "ms (until idle)"], title="what a moving frame adds, each timed alone")
    sm = lambda i: build_shadow_map(moved_light(sc, i).lights[0], R.mesh, dev, bands=R.bands)  # noqa: E731
    parts.row(f"shadow map {light.shadow.resolution}^2", f"{timed(sm, sync, 10)[1]:.2f}")
    bounds = lambda i: build_shadow_map(moved_light(sc, i).lights[0], R.mesh, dev, bands=R.bands).bounds(1)  # noqa: E731
    parts.row("shadow map and its bounds", f"{timed(bounds, sync, 10)[1]:.2f}")
    parts.row("the moved scene built (host)", f"{timed(lambda i: moved_light(sc, i), sync, 10)[0]:.2f}")

    if dev.is_cuda:  # does a small upload wait for the kernels queued before it?
        up = Table(["1 KB upload", "host ms (median of 10)"], title="a set-up's small upload, device idle or busy")
        small = np.zeros(256, np.float32)
        pinned = wp.array(small, device="cpu", pinned=True)
        dst = wp.empty(256, dtype=float, device=dev)
        for label, busy, how in (("pageable, device idle", False, "array"), ("pageable, behind a shadow map", True,
                                 "array"), ("pinned, behind a shadow map", True, "pinned")):
            ts = []
            for i in range(10):
                sync()
                if busy:
                    build_shadow_map(moved_light(sc, 500 + i).lights[0], R.mesh, dev, bands=R.bands)
                t = time.perf_counter()
                if how == "array":
                    wp.array(small, dtype=float, device=dev)
                else:
                    wp.copy(dst, pinned)
                ts.append(time.perf_counter() - t)
            up.row(label, f"{statistics.median(ts) * 1e3:.3f}")
        sync()

    stages = Table(["stage", "host ms (median)"], title="a moving frame's host time by stage (nested: "
                   "place_planes, planes_in and the shadow map in place_lights; light_frame, light_params and chunks_for in "
                   "make_setup)")
    frame_ms = []

    def whole(i):
        t = time.perf_counter()
        moving(i)
        sync()
        frame_ms.append(time.perf_counter() - t)

    for name, ms in stage_times(whole, args.frames).items():
        stages.row(name, f"{ms:.3f}")
    stages.row("the frame (until idle)", f"{statistics.median(frame_ms) * 1e3:.3f}")

    if dev.is_cuda:  # the moved frames' images against the CPU's, on the path timed above
        from fogvol.reference import relative_rmse

        small = sc.replace(camera=sc.camera.replace(resolution=(320, 180)))
        gpu, cpu = Renderer(small, device=args.device), Renderer(small, device="cpu")
        check = Table(["moved frame", "beauty vs CPU (rel. RMSE)", "fog vs CPU", "beauty vs a fresh GPU Renderer's"],
                      title="320x180 / 64 planes, queued in a row (wait=False), each copied behind its kernels (a "
                            "fresh Renderer sets every light up anew: max abs difference)")
        steps = (0, 1, 2, 3, 0)
        queued = []
        for i in steps:  # no wait between the frames: each copy must see its own frame
            gpu.set_scene(moved_light(small, 40 * i))
            q = gpu.render(planes=64, to_host=False, wait=False)
            queued.append((wp.clone(q.beauty), wp.clone(q.fog)))
        for i, (qb, qf) in zip(steps, queued):
            scene = moved_light(small, 40 * i)
            cpu.set_scene(scene)
            a_beauty, a_fog, b = qb.numpy(), qf.numpy(), cpu.render(planes=64)
            fresh = Renderer(scene, device=args.device).render(planes=64)
            check.row(str(i), f"{relative_rmse(a_beauty, b.beauty):.1e}", f"{relative_rmse(a_fog, b.fog):.1e}",
                      f"{np.max(np.abs(a_beauty - fresh.beauty)):.1e}")
        gpu.close()
        cpu.close()

    prof = cProfile.Profile()
    prof.enable()
    for i in range(args.frames):
        moving(i)
    sync()
    prof.disable()
    s = io.StringIO()
    st = pstats.Stats(prof, stream=s)
    st.sort_stats("tottime").print_stats(25)
    st.sort_stats("cumulative").print_stats(40)
    text = s.getvalue()
    print(f"profile of {args.frames} moving frames")
    print(text)
    if args.profile:
        with open(args.profile, "w") as fh:
            fh.write(text)
    R.close()


if __name__ == "__main__":
    main()
