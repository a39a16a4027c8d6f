"""An omni light beside the view rays: does the fog converge as planes double?

    python bench/omni_convergence.py [--planes 16,32,...] [--far 100,1000] [--json PATH]

The case (fogvol.reference.beside_the_rays): camera at the origin looking down +z, 60 degree field
of view, 128x128, near 1 mm; a medium of sigma_t 0.05/m, albedo 0.8, isotropic; one omni light at
(0.5, 0.3, 4.0) of 10 W/sr with an inverse-square falloff (falloffdist 1 mm), cuton 0, no meshes. The truth is the closed-form airlight (fogvol.reference.airlight_image). Two errors,
relative RMSE: over the pixels more than 2 px from the light's image, and over all of them; for
each far plane and plane count, with the per-slab exact falloff on uniform and on jittered (the
default) planes, and off (midpoint samples, uniform planes).
"""

from __future__ import annotations

import argparse
import json

from _common import Table

from fogvol.reference import airlight_image, away_from_light, beside_the_rays, relative_rmse
from fogvol.render import Renderer


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--planes", default="16,32,64,128,256,512")
    ap.add_argument("--far", default="100,1000")
    ap.add_argument("--json")
    args = ap.parse_args()
    rows = []
    tab = Table(["far m", "planes", "slab forms", "planes placed", "error away %", "error all %"],
                title="omni light beside the view rays: fog against the closed-form airlight")
    for far in map(float, args.far.split(",")):
        sc = beside_the_rays(far)
        truth = airlight_image(sc)
        mask = away_from_light(sc, 2.0)
        R = Renderer(sc)
        for exact, jitter in ((True, False), (True, True), (False, False)):
            for n in map(int, args.planes.split(",")):
                fog = R.render(planes=n, exact_slabs=exact, jitter=jitter).fog
                e_away = relative_rmse(fog[mask], truth[mask])
                e_all = relative_rmse(fog, truth)
                rows.append(dict(far=far, planes=n, exact_slabs=exact, jitter=jitter, error_away=e_away,
                                 error_all=e_all))
                tab.row(f"{far:g}", n, "exact" if exact else "midpoint", "jittered" if jitter else "uniform",
                        f"{100 * e_away:.2f}", f"{100 * e_all:.2f}")
        R.close()
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
