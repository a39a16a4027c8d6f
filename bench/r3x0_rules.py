"""What each rule of the 2003 R3x0 model is worth: cycles of the seed talk's listings and of the
default scenes' shaders with one rule of the 2003 driver changed to the r300 compiler's at a time.

    python bench/r3x0_rules.py

Columns: the published count where there is one, the 2003 model, each rule changed alone, all
of them changed, and the r300-compiler model (which also list-schedules the whole program).
docs/cost_model.md quotes the table.
"""

from __future__ import annotations

from dataclasses import replace

from _common import SCENES, Table, scene_path

from fogvol.cost.listings import NAMED, compose, named
from fogvol.cost.r3x0 import DriverRules, schedule, schedule_2003
from fogvol.scene import load_scene
from fogvol.uberlight import features_of

PUBLISHED = {"clip_superellipse_straight": 40, "clip_superellipse_vectorized": 28}
CHANGES = {
    "reorder": dict(lookahead=64),
    "rename": dict(rename=True),
    "no-repl": dict(replicate=False),
    "fold-mov": dict(fold_copies=True),
    "presub": dict(presubtract=True),
    "fold-out": dict(fold_output=True),
}


def programs():
    for n in NAMED:
        yield n, named(n)
    for s in SCENES:
        sc = load_scene(scene_path(s))
        for light in sc.lights:
            if light.volumetric:
                yield s, compose(features_of(light, sc.render.precision, shadow=bool(sc.meshes)),
                                 sc.medium.g != 0.0).program


def main():
    t = Table(["listing", "published", "2003", *CHANGES, "all", "r300-compiler"], widths=[28] + [9] * 10,
              title="R3x0 cycles: the 2003 model with one rule changed at a time")
    everything = replace(DriverRules(), **{k: v for c in CHANGES.values() for k, v in c.items()})
    for name, prog in programs():
        base = schedule_2003(prog)["r3x0_cycles"]
        cells = [schedule_2003(prog, replace(DriverRules(), **c))["r3x0_cycles"] - base for c in CHANGES.values()]
        t.row(name, PUBLISHED.get(name, "-"), base, *[f"{c:+d}" for c in cells],
              f"{schedule_2003(prog, everything)['r3x0_cycles'] - base:+d}",
              schedule(prog, "r300-compiler")["r3x0_cycles"])


if __name__ == "__main__":
    main()
