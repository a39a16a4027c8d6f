"""The ``fogvol`` command."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time

from .errors import FieldError, FogvolError

MAX_THREADS = 256


class Terminated(KeyboardInterrupt):
    """SIGTERM (timeout, a batch scheduler, docker stop), handled as Ctrl-C is: temporaries removed."""


def _terminate(signum, frame):
    raise Terminated()


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line, as every other error is."""

    def error(self, message):
        print(f"fogvol: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def _check_options(args):
    threads = getattr(args, "threads", None)
    if threads is not None and not 1 <= threads <= MAX_THREADS:
        raise FogvolError(f"must be from 1 to {MAX_THREADS}", field="--threads", value=threads)
    workers = getattr(args, "workers", None)
    if workers is not None and not 1 <= workers <= MAX_THREADS:
        raise FogvolError(f"must be from 1 to {MAX_THREADS}", field="--workers", value=workers)
    exposure = getattr(args, "exposure", None)
    if exposure is not None and not (math.isfinite(exposure) and 0 < exposure <= 1e12):
        raise FogvolError("must be a positive finite number (at most 1e12)", field="--exposure", value=exposure)


def _inputs(scene_path: str, scene) -> set:
    """The files a scene reads: the scene file, its meshes and its slides (real paths)."""
    return {os.path.realpath(scene_path), *scene.files()}


def _distinct(outputs: dict, inputs: set):
    """Outputs (flag -> checked path) must not name each other or one of the scene's inputs."""
    seen = {}
    for flag, path in outputs.items():
        real = os.path.realpath(path)
        if real in inputs:
            raise FogvolError("would overwrite one of the scene's own files", field=flag, value=path)
        if real in seen:
            raise FogvolError(f"names the same file as {seen[real]}", field=flag, value=path)
        seen[real] = flag


def _device(name: str) -> str:
    import warp as wp

    try:
        wp.get_device(name)
    except Exception:
        names = ", ".join(d.alias for d in wp.get_devices())
        raise FogvolError(f"device {name!r} is not available here (devices: {names})") from None
    return name


def _apply_overrides(scene, args):
    from .scene import resolution

    cam_changes = {}
    if args.resolution is not None:
        try:
            cam_changes["resolution"] = resolution("--resolution", args.resolution)
        except FieldError as e:
            raise FogvolError(e.reason, field="--resolution", value=args.resolution) from None
    if cam_changes:
        scene = scene.replace(camera=scene.camera.replace(**cam_changes))
    from .sequence.frames import RENDER_OVERRIDES

    rs = {}
    for key in RENDER_OVERRIDES:
        v = getattr(args, key, None)
        if v is not None:
            rs[key] = v
    if rs:
        try:
            scene = scene.replace(render=scene.render.replace(**rs))
        except FieldError as e:
            raise FogvolError(e.reason, field="--" + e.field.replace("_", "-"), value=e.value) from None
    return scene


def _frame_options(args, scene):
    from .sequence import FrameOptions, parse_layers
    from .sequence.frames import RENDER_OVERRIDES

    return FrameOptions(**{k: getattr(args, k) for k in RENDER_OVERRIDES}, full=args.full_kernel,
                        resolution=scene.camera.resolution if args.resolution else None,
                        device=_device(args.device), threads=args.threads, layers=parse_layers(args.layers, args.half),
                        compression=args.compression, exposure=args.exposure)


def cmd_sequence(args, scene) -> int:
    from . import io
    from .sequence import frame_path, parse_frames, preview_video, render_sequence

    frames = parse_frames(args.frames, scene)
    pattern = args.output
    stem = os.path.splitext(os.path.basename(pattern))[0].replace("#", "").rstrip("_.-") or "frames"
    log = args.stats_log or os.path.join(os.path.dirname(os.path.abspath(pattern)), f"{stem}_stats.jsonl")
    # a preview video without --preview: the previews go beside the frames
    preview = args.preview or (os.path.splitext(pattern)[0] + ".png" if args.preview_video else None)
    outputs = {"-o": io.target(frame_path(pattern, frames[0]), "frames", ".exr"),
               "--stats-log": io.target(log, "stats log")}
    if preview:
        outputs["--preview"] = io.target(frame_path(preview, frames[0]), "PNG previews", ".png")
    if args.preview_video:
        outputs["--preview-video"] = io.target(args.preview_video, "preview video")
    _distinct(outputs, _inputs(args.scene, scene))
    opts = _frame_options(args, scene).replace(preview=preview)
    t0 = time.perf_counter()
    results = render_sequence(args.scene, frames, pattern, opts, force=args.force, workers=args.workers,
                              scheduler=args.scheduler, progress=not args.quiet, stats_log=log)
    seconds = time.perf_counter() - t0
    rendered = [r for r in results if not r.skipped]
    if args.preview_video:
        fps = scene.animation.fps if scene.animation else 24.0
        preview_video([frame_path(preview, n) for n in frames], args.preview_video, fps)
    print(f"{args.scene}: {len(frames)} frames ({len(rendered)} rendered, {len(results) - len(rendered)} already "
          f"complete), {sum(r.fragments for r in rendered)} fragments shaded, {seconds:.2f} s -> {pattern}")
    return 0


def cmd_render(args) -> int:
    from . import io
    from .render import Renderer
    from .scene import load_scene

    _check_options(args)
    scene = _apply_overrides(load_scene(args.scene), args)
    if args.frames is not None or "#" in args.output:
        return cmd_sequence(args, scene)
    outputs = {"-o": io.target(args.output, "EXR", ".exr")}
    if args.preview:
        outputs["--preview"] = io.target(args.preview, "PNG preview", ".png")
    _distinct(outputs, _inputs(args.scene, scene))
    opts = _frame_options(args, scene)
    renderer = Renderer(scene, device=opts.device, threads=args.threads)
    try:
        result = renderer.render(full=args.full_kernel)
    finally:
        renderer.close()
    from . import __version__
    from .sequence.output import write_frame

    header = {"fogvol_version": __version__, "fogvol_scene": os.path.abspath(args.scene),
              "fogvol_planes": result.planes, "fogvol_precision": result.precision}
    host = {f: getattr(result, f) for f in ("beauty", "fog", "surface", "depth", "fill", "shaded")}
    write_frame(args.output, host, opts, header, args.preview, args.exposure)
    w, h = scene.camera.resolution
    kind = "jittered " if scene.render.jitter else ""
    print(f"{args.scene}: {w}x{h}, {result.planes} {kind}planes, {result.precision}, "
          f"{result.fragments_shaded} fragments shaded, {result.seconds:.3f} s -> {args.output}")
    return 0


def _listing_counts(name: str, model: str):
    from .cost.counts import count
    from .cost.listings import EXACT_SUFFIX, NAMED, SAMPLES_SUFFIX, compose, named
    from .cost.passes import PASS_NAMES, pass_listing
    from .uberlight import features_from_name

    if name in NAMED:
        prog = named(name)
    elif name in PASS_NAMES:
        prog = pass_listing(name).program
    else:
        base, _, samples = name.partition(SAMPLES_SUFFIX)
        exact = base.endswith(EXACT_SUFFIX)
        try:
            F, hg = features_from_name(base.removesuffix(EXACT_SUFFIX))
            samples = int(samples or 1)
        except ValueError as e:
            raise FogvolError(f"unknown listing ({e}); fogvol cost --list names them", field="--listing",
                              value=name) from None
        prog = compose(F, hg, exact=exact, shadow_samples=samples).program
    return prog, dict(count(prog, model), r3x0_model=model)


def _cost_list(args) -> int:
    from .cost.listings import NAMED, listing_name
    from .cost.passes import PASS_NAMES
    from .render.setup import inverse_square
    from .scene import load_scene
    from .uberlight import features_of

    names = list(NAMED) + list(PASS_NAMES)
    for path in args.scene:
        sc = _apply_overrides(load_scene(path), args)
        for light in sc.lights:
            F = features_of(light, sc.render.precision, shadow=bool(sc.meshes))
            n = sc.render.shadow_samples if F.occlusion else 1
            names.append(listing_name(F, sc.medium.g != 0.0, shadow_samples=n))
            if sc.render.exact_slabs and inverse_square(light):
                names.append(listing_name(F, sc.medium.g != 0.0, exact=True, shadow_samples=n))
    print("\n".join(dict.fromkeys(names)))
    return 0


def _cost_listing(args) -> int:
    import json

    prog, c = _listing_counts(args.listing, args.r3x0_model)
    if args.json:
        print(json.dumps(dict(listing=args.listing, **c), indent=2))
        return 0
    if args.print:
        print(prog.text.rstrip())
    for k, v in c.items():
        print(f"{k:24s} {v}")
    return 0


def cmd_cost(args) -> int:
    import json

    from .cost.model import Part, scene_cost
    from .cost.report import frame_lines
    from .scene import load_scene

    if args.list:
        return _cost_list(args)
    if args.listing:
        return _cost_listing(args)
    if len(args.scene) != 1:
        raise FogvolError("give one scene (or --listing NAME, or --list)")
    sc = _apply_overrides(load_scene(args.scene[0]), args)
    if not (1 <= args.pipes <= 64):
        raise FogvolError("must be 1 to 64", field="--pipes", value=args.pipes)
    if not (1.0 <= args.clock_mhz <= 1e4):
        raise FogvolError("must be 1 to 10000", field="--clock-mhz", value=args.clock_mhz)
    r300 = args.pipes == 8 and args.clock_mhz == 325.0
    part = Part(name="R300, Radeon 9700 Pro" if r300 else "", pipes=args.pipes, clock_hz=args.clock_mhz * 1e6)
    fc = scene_cost(sc, part=part, device=_device(args.device), model=args.r3x0_model)
    if args.json:
        print(json.dumps(dict(scene=args.scene[0], precision=sc.render.precision, **fc.as_dict()), indent=2))
        return 0
    print(f"{args.scene[0]}: {sc.camera.resolution[0]}x{sc.camera.resolution[1]}, {sc.render.precision}")
    print("\n".join(frame_lines(fc, part, per_plane=args.per_plane)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .sequence.frames import COMPRESSIONS, DEFAULT_COMPRESSION

    p = _Parser(prog="fogvol", description="Light shafts in participating media "
                "(Dobashi sampling planes, Überlight, simulated fp24).")
    p.add_argument("--version", action="version", version=f"fogvol {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("render", help="render a scene to EXR")
    r.add_argument("scene", help="scene file (TOML)")
    r.add_argument("-o", "--output", required=True, help="output EXR")
    r.add_argument("--planes", type=int, help="number of sampling planes (per light)")
    r.add_argument("--resolution", help="WxH, overrides the scene's camera resolution")
    r.add_argument("--preview", help="also write a tone-mapped sRGB PNG (a sequence: a name pattern, #### the "
                   "frame number)")
    r.add_argument("--exposure", type=float, help="preview exposure (default: measured on the frame; a sequence: "
                   "once, on its first frame)")
    r.add_argument("--device", default="cpu", help="Warp device: cpu or cuda:0 (default cpu)")
    r.add_argument("--precision", choices=("fp32", "fp24", "fp16"), help="shader precision")
    r.add_argument("--rounding", choices=("nearest", "truncate"), help="fp24/fp16 rounding mode")
    r.add_argument("--jitter", action=argparse.BooleanOptionalAction, default=None,
                   help="interleaved per-pixel plane offsets, or --no-jitter: every pixel's planes at one "
                   "depth, which shows slab staircases (default: the scene's [render] jitter, on unless set)")
    r.add_argument("--no-exact-slabs", dest="exact_slabs", action="store_false", default=None,
                   help="point-sample every slab (no exact inverse-square falloff of radial lights)")
    r.add_argument("--shadow-samples", type=int, help="N > 1: a slab a shadow edge crosses takes N shadow lookups")
    r.add_argument("--fog-scale", type=float, help="shade the planes at 1, 0.5 or 0.25 of the resolution")
    r.add_argument("--aa", type=int, help="anti-aliasing: N x N samples per pixel (1-4), surfaces lit at every "
                   "sample where the pixel has an edge")
    r.add_argument("--threads", type=int, help="CPU threads (default: all cores)")
    r.add_argument("--half", action="store_true", help="store the colour layers as half floats")
    r.add_argument("--layers", help="layers to write, comma-separated, each NAME, NAME:half or NAME:float: "
                   "beauty, fog, surface, depth, cost (default: all)")
    r.add_argument("--compression", choices=COMPRESSIONS, default=DEFAULT_COMPRESSION,
                   help="EXR compression (default zip: read everywhere; zstd is faster and smaller but needs "
                   "OpenEXR 3.4 to read)")
    r.add_argument("--full-kernel", action="store_true", help="use the kernel with every feature compiled in")
    r.add_argument("--frames", help="render a sequence: N, A-B or a list (default: the scene's [animation] range "
                   "when -o has #s); -o names the frames, #### becoming the frame number")
    r.add_argument("--force", action="store_true", help="re-render frames that are already complete")
    r.add_argument("--workers", type=int, help="local Dask worker processes (default: one per core on a CPU, "
                   "this process on a GPU; 1: this process)")
    r.add_argument("--scheduler", help="send the frames to an existing Dask cluster, tcp://HOST:PORT")
    r.add_argument("--preview-video", help="also encode the previews into a video (needs ffmpeg; without "
                   "--preview the previews go beside the frames)")
    r.add_argument("--stats-log", help="per-frame JSON lines (default: <output stem>_stats.jsonl beside the frames)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_render)

    c = sub.add_parser("cost", help="ps_2_0 / R3x0 cost of a scene's sampling planes, or of a listing",
                       description="Predicts what a scene's sampling planes would cost an R3x0 (Radeon 9700 "
                       "Pro) from the ps_2_0 listing of each light's shader: slots, cycles, fill and frame time "
                       "(docs/cost_model.md).")
    c.add_argument("scene", nargs="*", help="scene file (TOML); with --list, any number")
    c.add_argument("--listing", help="counts of one listing: a named one or uberlight:<features> (--list names them)")
    c.add_argument("--list", action="store_true", help="name the listings (those of the given scenes too)")
    c.add_argument("--print", action="store_true", help="with --listing: print the assembly too")
    c.add_argument("--json", action="store_true", help="machine-readable output")
    c.add_argument("--per-plane", action="store_true", help="also print every plane's fill and cycles")
    c.add_argument("--r3x0-model", choices=("2003", "r300-compiler"), default="2003",
                   help="how the driver fills R3x0 instruction words: 2003 (the driver of the time, default) "
                   "or r300-compiler (the modern open-source compiler)")
    c.add_argument("--planes", type=int, help="number of sampling planes (default: the scene's)")
    c.add_argument("--resolution", help="WxH, overrides the scene's camera resolution")
    c.add_argument("--precision", choices=("fp32", "fp24", "fp16"),
                   help="shader precision (default: the scene's)")
    c.add_argument("--jitter", action=argparse.BooleanOptionalAction, default=None,
                   help="interleaved planes: each plane drawn into 16 sub-images at their offsets, then gathered "
                   "(default: the scene's [render] jitter)")
    c.add_argument("--no-exact-slabs", dest="exact_slabs", action="store_false", default=None,
                   help="cost every plane with the point-sampled listing")
    c.add_argument("--shadow-samples", type=int, help="N > 1: cost the listing with N shadow samples a slab")
    c.add_argument("--fog-scale", type=float, help="cost the planes at 1, 0.5 or 0.25 of the resolution, "
                   "with the upsampling pass")
    c.add_argument("--aa", type=int, help="N x N samples per pixel (1-4): the upsampling at N x N the "
                   "resolution and the resolve pass")
    c.add_argument("--pipes", type=int, default=8, help="pixel pipelines (default 8, R300)")
    c.add_argument("--clock-mhz", type=float, default=325.0, help="core clock (default 325, Radeon 9700 Pro)")
    c.add_argument("--device", default="cpu", help="Warp device that places the planes: cpu or cuda:0 (default cpu)")
    c.set_defaults(func=cmd_cost, rounding=None)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread (an embedding program): its own handlers stand
        previous = None
    try:
        return args.func(args)
    except FogvolError as e:
        print(f"fogvol: error: {e}", file=sys.stderr)
        return 2
    except Terminated:
        print("fogvol: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("fogvol: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head and the like
        sys.stderr.close()
        return 0
    finally:
        if previous is not None:  # (main may be called by a program with handlers of its own)
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
