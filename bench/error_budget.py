"""Where the error at few planes comes from: each default scene's fog against the float64
reference at 160x90, with the scene's terms taken away one at a time.

    python bench/error_budget.py [--planes 32,128] [--json PATH]

A term is made exact by removing it from the scene and from its reference alike: the shadow maps
(shadow edges in the shafts), the cookie and the noise (texture detail), the meshes (the depth
buffer's cut, and with it every shadow), all three (what is left is the light's own shape: the
edges of its cross-section and depth window), and the per-slab inverse-square falloff (run with point
samples instead, exact_slabs = false: the error it removes). The drop from the full scene's
error is that term's share; the shares need not add up (a shadow edge and a shaft edge can share
a slab). Two errors, relative RMSE: per pixel, and at display resolution (both images
box-filtered 4x4), for uniform and interleaved (jittered) planes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from _common import Table, box4, scene_path

import fogvol as fv
from fogvol.reference import relative_rmse, render_reference
from fogvol.render import Renderer

SCENES = ["dusty_room", "stage_spot", "lantern_omni", "sun_sweep"]


def load(name: str) -> fv.Scene:
    sc = fv.load_scene(scene_path(name))
    if name == "sun_sweep":
        sc = sc.frame(239)
    return sc.replace(camera=sc.camera.replace(resolution=(160, 90)))


def variants(sc: fv.Scene) -> dict:
    """(scene, render arguments) with one term removed, by name."""
    def lights(**kw):
        return sc.replace(lights=[l.replace(**kw) if l.volumetric else l for l in sc.lights])

    out = {"full scene": (sc, {})}
    if sc.meshes:
        out["no shadows"] = (sc.replace(lights=[l.replace(shadow=dataclasses.replace(l.shadow, enabled=False))
                                                for l in sc.lights]), {})
    if any(l.cookie is not None for l in sc.lights):
        out["no cookie"] = (lights(cookie=None), {})
    if any(l.noiseamp for l in sc.lights):
        out["no noise"] = (lights(noiseamp=0.0), {})
    if sc.meshes:
        out["no meshes"] = (sc.replace(meshes=[]), {})
    if any(l.cookie is not None or l.noiseamp for l in sc.lights):
        out["the light's shape only"] = (sc.replace(meshes=[], lights=[l.replace(cookie=None, noiseamp=0.0)
                                                                      if l.volumetric else l for l in sc.lights]), {})
    out["point-sampled falloff"] = (sc, {"exact_slabs": False})
    if sc.meshes:  # not a term removed: the shadow edges' share that 4 shadow samples take back
        out["(4 shadow samples)"] = (sc, {"shadow_samples": 4})
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--planes", default="32,128")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--json")
    args = ap.parse_args()
    planes = [int(p) for p in args.planes.split(",")]
    cols = [f"{n}{m}" for n in planes for m in ("u", "j")]
    tab = Table(["scene", "term removed"] + [f"{c} pixel/4x4 %" for c in cols],
                title="fog error against the reference at 160x90 (u: uniform planes, j: interleaved)",
                widths=[12, 22] + [16] * len(cols))
    rows = []
    for name in args.scenes.split(","):
        refs = {}
        for label, (sc, kw) in variants(load(name)).items():
            key = id(sc)
            if key not in refs:  # (the point-sampled falloff shares the full scene's)
                refs[key] = render_reference(sc, samples=1024).fog
            ref = refs[key]
            R = Renderer(sc)
            cells, rec = [], dict(scene=name, variant=label)
            for n in planes:
                for jitter in (False, True):
                    fog = R.render(planes=n, jitter=jitter, **kw).fog
                    e, e4 = relative_rmse(fog, ref), relative_rmse(box4(fog), box4(ref))
                    rec[f"{n}{'j' if jitter else 'u'}"] = dict(pixel=e, display=e4)
                    cells.append(f"{100 * e:.2f} / {100 * e4:.2f}")
            R.close()
            rows.append(rec)
            tab.row(name, label, *cells)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
