"""What ``fogvol cost`` prints: one screen per scene (each light's shader and the frame's totals),
the per-plane table on request."""

from __future__ import annotations

from .model import FrameCost, LightCost, Part

MODEL_NAMES = {"2003": "the 2003 driver", "r300-compiler": "the r300-compiler model"}


def shader_lines(lc: LightCost) -> list:
    """The light's listing: its ps_2_0 counts, whether it fits, its R3x0 cycles and, where it does
    not fit, the multipass split that is costed instead."""
    c = lc.counts
    if not c:
        return [lc.listing]
    model = MODEL_NAMES.get(c.get("r3x0_model", "2003"), c.get("r3x0_model"))
    lines = [lc.listing,
             f"  ps_2_0: {c['ps20_alu_slots']} arithmetic + {c['ps20_tex_slots']} texture slots, "
             f"{c['temporaries']} temporaries, {c['constants']} constants: "
             + ("fits" if c["fits_ps20"] else f"does not fit: {c['reason']}"),
             f"  R3x0 ({model}): {c['r3x0_cycles']} cycles per fragment, {c['r3x0_paired_words']} paired words"
             + ("" if c["fits_ps20"] else " (as one pass, which ps_2_0 cannot run)")]
    sp = lc.split
    if not c["fits_ps20"] and sp is None:
        lines.append("  no multipass split fits either: costed as one pass")
    elif sp is not None:
        alu = " + ".join(str(p.counts["ps20_alu_slots"]) for p in sp.passes)
        cyc = " + ".join(str(p.cycles_per_fragment) for p in sp.passes)
        carried = max(p.targets for p in sp.passes)
        lines.append(f"  costed as {len(sp.passes)} passes, as an R3x0 application would run it: {alu} "
                     f"arithmetic slots, {cyc} = {sp.cycles_per_fragment} cycles per fragment, "
                     f"up to {carried} render targets between passes")
        lines.append("  (moving work to the vertex shader or into lookup textures may cost less: "
                     "docs/cost_model.md)")
    return lines


def plane_table(lc: LightCost) -> list:
    lines = [f"{'plane':>5} {'depth':>9} {'slab':>19} {'area':>10} {'raster':>8} {'rejected':>8} {'shaded':>8} "
             f"{'alu cyc':>10} {'tex':>8} {'blends':>8}"]
    for p in lc.planes:
        lines.append(f"{p.index:5d} {p.depth:9.4f} {p.near:9.4f}-{p.far:<9.4f} {p.area:10.1f} {p.rasterized:8d} "
                     f"{p.rejected:8d} {p.shaded:8d} {p.alu_cycles:10d} {p.tex_fetches:8d} {p.blends:8d}")
    return lines


def pass_line(sp) -> str:
    """A full-screen pass (fogvol.cost.passes.ScreenPass): its listing and fragments."""
    c = sp.counts
    fit = "fits" if c["fits_ps20"] else f"does not fit ({c['reason']}): {len(sp.split.passes)} passes"
    return (f"pass {sp.listing}: {sp.fragments} fragments, {c['ps20_alu_slots']} arithmetic + "
            f"{c['ps20_tex_slots']} texture slots ({fit}), {sp.clocks_per_fragment} clocks per fragment")


def frame_lines(fc: FrameCost, part: Part, per_plane: bool = False) -> list:
    lines = []
    for k, lc in enumerate(fc.lights):
        lines.append(f"light {k}: " + "\n".join(shader_lines(lc)))
        if lc.exact is not None:
            n = sum(p.exact for p in lc.planes)
            lines.append(f"  exact slabs on {n} of {len(lc.planes)} planes (slabs long against their distance "
                         f"from the light), with " + "\n  ".join(shader_lines(lc.exact)))
        if lc.planes:
            lines.append(f"  {len(lc.planes)} planes: {lc.total('rasterized')} fragments rasterized, "
                         f"{lc.total('rejected')} rejected by depth, {lc.total('shaded')} shaded")
        if per_plane and lc.planes:
            lines += plane_table(lc)
    for sp in fc.passes:
        lines.append(pass_line(sp))
    if any(sp.listing.startswith("resolve:") for sp in fc.passes):
        lines.append("  (the passes costed for every pixel, an upper bound: the renderer resolves only the "
                     "pixels aa lists; docs/cost_model.md)")
    t = fc.totals
    lines.append(f"planes: {t['rasterized']} rasterized, {t['rejected']} rejected, {t['shaded']} shaded, "
                 f"{t['alu_cycles']} ALU cycles, {t['tex_fetches']} texture fetches, {t['blends']} blends")
    fps = 1.0 / fc.seconds if fc.seconds > 0 else float("inf")
    name = f", {part.name}" if part.name else ""
    lines.append(f"predicted on {part.pipes} pipes at {part.clock_hz / 1e6:g} MHz{name}: "
                 f"{fc.seconds * 1e3:.3f} ms per frame ({fps:.1f} fps)")
    return lines
