"""An omni light beside the view rays: does the fog converge as planes double?

    python bench/omni_convergence.py [--planes 16,32,...] [--far 100,1000] [--json PATH]

The case (issue: light shafts without staircases): camera at the origin looking down +z, 60 degree
field of view, 128x128, near 1 mm; a medium of sigma_t 0.05/m, albedo 0.8, isotropic; one omni
light at (0.5, 0.3, 4.0) of 10 W/sr with an inverse-square falloff (falloffdist 1 mm), cuton 0, no
meshes. The truth is the closed-form airlight (fogvol.reference.airlight_image). Two errors,
relative RMSE: over the pixels more than 2 px from the light's image, and over all of them; for
each far plane and plane count, with the per-slab exact falloff on and off.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from _common import Table

import fogvol as fv
from fogvol.reference import airlight_image, relative_rmse
from fogvol.render import Renderer

LIGHT = (0.5, 0.3, 4.0)


def omni_case(far: float, res: int = 128) -> fv.Scene:
    fd = 1e-3
    light = fv.Uberlight(type="omni", position=LIGHT, intensity=10.0 / fd**2, falloff=2.0, falloffdist=fd,
                         maxintensity=10.0 / fd**2, cuton=0.0, shadow=fv.ShadowMap(enabled=False))
    cam = fv.Camera(position=(0, 0, 0), look_at=(0, 0, 1), up=(0, 1, 0), fov=60, resolution=(res, res), near=0.001,
                    far=far)
    return fv.Scene(camera=cam, medium=fv.Medium(sigma_s=0.04, sigma_a=0.01, g=0.0), lights=[light])


def away_from_light(scene: fv.Scene, px: float = 2.0) -> np.ndarray:
    """(H, W) mask of the pixels whose centre lies more than ``px`` pixels from the light's image."""
    cam = scene.camera
    W, H = cam.resolution
    p = np.linalg.inv(cam.to_world) @ np.array([*LIGHT, 1.0])
    t = cam.tan_half_fov
    x = (p[0] / -p[2] / (t * W / H) + 1) * 0.5 * W
    y = (1 - p[1] / -p[2] / t) * 0.5 * H
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    return np.hypot(xx - x, yy - y) > px


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--planes", default="16,32,64,128,256,512")
    ap.add_argument("--far", default="100,1000")
    ap.add_argument("--json")
    args = ap.parse_args()
    rows = []
    tab = Table(["far m", "planes", "slab forms", "error away %", "error all %"],
                title="omni light beside the view rays: fog against the closed-form airlight")
    for far in map(float, args.far.split(",")):
        sc = omni_case(far)
        truth = airlight_image(sc)
        mask = away_from_light(sc)
        R = Renderer(sc)
        for exact in (True, False):
            for n in map(int, args.planes.split(",")):
                fog = R.render(planes=n, exact_slabs=exact).fog
                e_away = relative_rmse(fog[mask], truth[mask])
                e_all = relative_rmse(fog, truth)
                rows.append(dict(far=far, planes=n, exact_slabs=exact, error_away=e_away, error_all=e_all))
                tab.row(f"{far:g}", n, "exact" if exact else "midpoint", f"{100 * e_away:.2f}", f"{100 * e_all:.2f}")
        R.close()
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
