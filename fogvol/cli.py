"""The ``fogvol`` command."""

from __future__ import annotations

import argparse
import os
import sys

from .errors import FieldError, FogvolError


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
    rs = {}
    for key in ("planes", "precision", "rounding"):
        v = getattr(args, key, None)
        if v is not None:
            rs[key] = v
    if getattr(args, "jitter", False):
        rs["jitter"] = True
    if rs:
        try:
            scene = scene.replace(render=scene.render.replace(**rs))
        except FieldError as e:
            raise FogvolError(e.reason, field=f"--{e.field}", value=e.value) from None
    return scene


def cmd_render(args) -> int:
    from . import io
    from .render import Renderer
    from .scene import load_scene

    scene = _apply_overrides(load_scene(args.scene), args)
    io._check_writable(args.output, "EXR")
    if args.preview:
        io._check_writable(args.preview, "PNG preview")
    device = _device(args.device)
    renderer = Renderer(scene, device=device, threads=args.threads)
    try:
        result = renderer.render(full=args.full_kernel)
    finally:
        renderer.close()
    header = {"fogvol_scene": os.path.abspath(args.scene), "fogvol_planes": result.planes,
              "fogvol_precision": result.precision}
    io.write_exr(args.output, io.layers_of(result), header, half=args.half)
    if args.preview:
        io.write_png(args.preview, result.beauty, args.exposure)
    w, h = scene.camera.resolution
    print(f"{args.scene}: {w}x{h}, {result.planes} planes, {result.precision}, "
          f"{result.fragments_shaded} fragments shaded, {result.seconds:.3f} s -> {args.output}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fogvol", description="Light shafts in participating media "
                                "(Dobashi sampling planes, Überlight, simulated fp24).")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("render", help="render a scene to EXR")
    r.add_argument("scene", help="scene file (TOML)")
    r.add_argument("-o", "--output", required=True, help="output EXR")
    r.add_argument("--planes", type=int, help="number of sampling planes (per light)")
    r.add_argument("--resolution", help="WxH, overrides the scene's camera resolution")
    r.add_argument("--preview", help="also write a tone-mapped sRGB PNG")
    r.add_argument("--exposure", type=float, help="preview exposure (default: automatic)")
    r.add_argument("--device", default="cpu", help="Warp device: cpu or cuda:0 (default cpu)")
    r.add_argument("--precision", choices=("fp32", "fp24", "fp16"), help="shader precision")
    r.add_argument("--rounding", choices=("nearest", "truncate"), help="fp24/fp16 rounding mode")
    r.add_argument("--jitter", action="store_true", help="interleaved per-pixel plane offsets")
    r.add_argument("--threads", type=int, help="CPU threads (default: all cores)")
    r.add_argument("--half", action="store_true", help="store colour layers as half floats")
    r.add_argument("--full-kernel", action="store_true", help="use the kernel with every feature compiled in")
    r.set_defaults(func=cmd_render)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FogvolError as e:
        print(f"fogvol: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fogvol: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
