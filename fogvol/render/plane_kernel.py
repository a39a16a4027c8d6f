"""The plane kernel: one light's sampling planes, seen per pixel.

A pixel's ray is clipped to the light's six clip planes (the clipped plane polygons, seen per
pixel), so the loop visits only the planes whose fragment at this pixel lies inside the light
volume and in front of the depth buffer, back to front:

    C <- S_k w_k + T C,   T = exp(-sigma_t ds),   w = (1 - T) / sigma_t  (slab-exact in-scatter)

with ds the ray length between planes; the last slab in front of a surface ends at the surface.
A light that falls off as the inverse square of its distance samples each slab at its
equiangular middle and weights it by the slab's integral of that falloff (device.radial_slab).
S_k is the fragment shader's output (fogvol.render.scattering). Blending is fp32 (the frame
buffer); the shader runs in the scene's precision. The surface the pixel sees is lit by the same
light function with its normal offset into the shadow map.

The kernel is built from the stage functions below, in the order it runs them: the launch index's
pixel, its ray and clip, the plane range, the fragment counters, an omni light's reach, the chunk
of planes this thread takes, the end slabs, the march, the surface.
"""

from __future__ import annotations

import warp as wp

from ..kcache import specialized
from ..options import RenderOptions
from ..precision import fma, shader_ops
from ..uberlight import LightParams
from ..uberlight.shader import light_parts
from ..uberlight.features import Features
from .device import (LightFrame, Split, View, image_plane, interleaved, light_interval, lower_bound, plane_sample,
                     inside_clips, radial_slab, slab, slab_sample, slab_start, sphere_interval, udiv)
from .scattering import scattering_functions

# A slab longer than this fraction of its least distance q from an inverse-square light takes the
# exact rule (device.radial_slab), a shorter one the midpoint rule, whose relative error for 1 / q^2
# is below (du / q)^2 / 4 = 0.25% there and falls as the planes multiply: lantern_omni's frame
# 1.66x the midpoint rule's with the exact rule everywhere, 1.02x so (640x360, 128 planes, CPU)
RADIAL_SPAN = 0.1


def plane_kernel(F: Features, hg: bool, stats: bool, equi: bool, chunked: bool, options: RenderOptions,
                 radial: bool = False, shadow_samples: int = 1, surfaces_only: bool = False):
    """The plane kernel of a light of feature set ``F``. ``hg``: Henyey-Greenstein phase;
    ``stats``: per-plane fragment counters; ``equi``: the planes' bounds are searched (equiangular
    placement) rather than computed from a uniform spacing; ``chunked``: each launch row is a
    (row, chunk) of the light's scissor (fogvol.render.launch.chunk_rows's table), a chunk being
    some of its pixels' planes, composited alone into ``partial``: for light footprints too small
    to fill a GPU with one thread per pixel; ``radial``: the light falls off with the inverse
    square of its distance, which each slab integrates exactly (see ``radial_slab``);
    ``shadow_samples`` > 1: a slab whose unoccluded fraction differs between its ends and its
    sample takes the mean of that many (see ``march``); ``surfaces_only``: a light that is not
    volumetric, which lights the surfaces and has no planes (not chunked)."""
    vis = shadow_samples if F.occlusion and shadow_samples > 1 else 0
    key = (F.key(), hg, stats, equi, chunked, radial, vis, surfaces_only) + options.kernel_key()
    return specialized("plane", key, lambda: _build(F, hg, stats, equi, chunked, options, radial, vis,
                                                    surfaces_only))


def _build(F: Features, hg: bool, stats: bool, equi: bool, chunked: bool, options: RenderOptions, radial: bool,
           vis: int = 0, surfaces_only: bool = False):
    parts = light_parts(F)
    light, light_seen, unoccluded_at = parts.light, parts.light_seen, parts.unoccluded_at
    O = shader_ops(F.precision, F.rounding, F.hardware_fp32)
    mul_, mad, rsq, ex2, mx, dp3, scl3, mul3 = O.mul, O.mad, O.rsq, O.ex2, O.mx, O.dp3, O.scl3, O.mul3
    sc = scattering_functions(F, hg)
    distance_and_cos, in_scatter = sc.distance_and_cos, sc.in_scatter
    full = F.full
    strip_rows = options.cpu_strip

    @wp.func(inline=True)
    def planes_between(bounds: wp.array(dtype=float), j: float, lo: float, hi: float, start: float, inv: float,
                       nk: int):
        # (first, last): the planes whose samples lie in [lo, hi], none when last < first. Found in
        # the bounds (equiangular) or from the spacing (uniform: an estimate to the rounding; the
        # float is clamped first, so that a far bound keeps the int conversion defined)
        if wp.static(equi):
            return wp.vec2i(lower_bound(bounds, j, lo, nk), lower_bound(bounds, j, hi, nk) - 1)
        lim = float(nk + 1)
        return wp.vec2i(int(wp.ceil(wp.clamp((lo - start) * inv - j, -1.0, lim))),
                        int(wp.floor(wp.clamp((hi - start) * inv - j, -1.0, lim))))

    @wp.func(inline=True)
    def launch_pixel(i: int, split: Split, chunk_rows: wp.array(dtype=wp.vec4i)):
        # (tx, ty, chunk, owner, e): the one-dimensional launch index as the scissor's column and
        # row (a multi-dimensional wp.tid() divides 64-bit indices: on a GPU a test and a branch
        # around a called routine for each); a chunked light's row entry e = (row, chunk, chunks
        # of the row, planes per chunk); the owner is the one thread per pixel that adds its
        # counters and surface
        width = split.width
        rows = split.rows
        ty_ = udiv(i, split.m_width, split.s_width)
        tx_ = i - ty_ * width
        if wp.static(F.cpu and not chunked):
            # Strips of a few rows, taken column by column: a CPU thread runs its pixels one after
            # another, and a pixel's samples touch as many cache lines of a shadow map; the
            # previous column's lines are then still cached, where a whole row's are not
            strip = width * wp.static(strip_rows)
            sb = i / strip
            q = i - sb * strip
            h = wp.min(wp.static(strip_rows), rows - sb * wp.static(strip_rows))
            tx_ = q / h
            ty_ = sb * wp.static(strip_rows) + q - tx_ * h
        c = int(0)
        owner = True
        e = wp.vec4i(0)
        if wp.static(chunked):
            e = chunk_rows[ty_]
            ty_ = e[0]
            c = e[1]
            # the last chunk has the fewest planes (the remainder), so the surface's extra light
            # evaluation lengthens the shortest of the pixel's threads
            owner = c == e[2] - 1
        return tx_, ty_, c, owner, e

    @wp.func(inline=True)
    def plane_range(bounds: wp.array(dtype=float), fr: LightFrame, j: float, s0: float, s1: float, s_surf: float,
                    cut: bool, inv: float):
        # (k_lo, k_ras, k_hi): the planes rasterized at this pixel, inside [s0, s1], and of them
        # those in front of the surface (k_lo to k_hi), which are shaded
        nk = fr.count
        span = planes_between(bounds, j, s0, s1, fr.start, inv, nk)
        k_lo = wp.max(span[0], 0)
        k_ras = wp.min(span[1], nk - 1)
        k_hi = k_ras
        if cut:
            if wp.static(equi):
                k_hi = lower_bound(bounds, j, s_surf, nk) - 1
            else:
                # the depth test compares the sample itself with the depth buffer: settle the
                # estimate's rounding against the actual sample depths
                k_hi = wp.clamp(int(wp.floor((s_surf - fr.start) * inv - j)), -1, k_ras)
                if k_hi + 1 <= k_ras:
                    if plane_sample(bounds, k_hi + 1, j) < s_surf:
                        k_hi = k_hi + 1
                if k_hi >= 0:
                    if plane_sample(bounds, k_hi, j) >= s_surf:
                        k_hi = k_hi - 1
        if fr.fog == 0:  # a surfaces-only light: no planes
            k_ras = k_lo - 1
            k_hi = k_lo - 1
        return k_lo, k_ras, k_hi

    @wp.func(inline=True)
    def count_fragments(fill: wp.array2d(dtype=float), shaded: wp.array2d(dtype=float),
                        counts: wp.array2d(dtype=int), slot: int, nk: int, px: int, py: int, k_lo: int, k_ras: int,
                        k_hi: int, owner: bool):
        # The layers take atomic adds: one thread per pixel (the owner) writes each, so the sum is
        # the plain add's, but a GPU does not wait for the pixel's old value (a reduction, not a
        # load). On a CPU Warp's atomic add is the plain read-modify-write.
        if k_ras >= k_lo and owner:
            wp.atomic_add(fill, py, px, float(k_ras - k_lo + 1))
            if wp.static(stats):
                wp.atomic_add(counts, slot, k_lo, 1)
                wp.atomic_add(counts, slot, k_ras + 1, -1)
        if k_hi >= k_lo and owner:
            wp.atomic_add(shaded, py, px, float(k_hi - k_lo + 1))
            if wp.static(stats):
                wp.atomic_add(counts, slot, nk + 1 + k_lo, 1)
                wp.atomic_add(counts, slot, nk + 1 + k_hi + 1, -1)

    @wp.func(inline=True)
    def within_reach(bounds: wp.array(dtype=float), fr: LightFrame, dl: wp.vec3, j: float, inv: float, k_lo: int,
                     k_hi: int, cut: bool):
        # (k_lo, k_hi, cut): outside an omni light's reach the depth window is exactly 0, so its
        # fragments are not shaded: behind the reach C stays 0, and the slabs in front of it only
        # attenuate, which the closing transmittance does in closed form
        lo = k_lo
        hi = k_hi
        surface_cut = cut
        if fr.reach > 0.0 and hi >= lo:
            rv = sphere_interval(fr.origin, dl, fr.reach)
            if rv[1] < rv[0]:
                hi = lo - 1
            else:
                r = planes_between(bounds, j, rv[0], rv[1], fr.start, inv, fr.count)
                if r[1] < hi:
                    hi = r[1]
                    surface_cut = False  # the slab the surface ends is not shaded
                lo = wp.max(lo, r[0])
        return lo, hi, surface_cut

    @wp.func(inline=True)
    def end_slabs(bounds: wp.array(dtype=float), fr: LightFrame, j: float, lr: float, s_surf: float, cut: bool,
                  k_lo: int, k_hi: int, c_lo: int, c_hi: int):
        # (T, w) of the uniform slabs and of the two that may differ: the first visited may end at
        # the surface, and with interleaved offsets the slabs of planes 0 and count - 1 keep their
        # outer bound (see slab_start). Found here: written in the loop, the compiler evaluates the
        # exponential for every fragment. A chunk finds only the end slabs it holds (chunk threads
        # repeat their set-up). As floats: a vector assigned in a branch costs the GPU's compiler
        # registers.
        Tw = slab(fr.sigma_t, fr.spacing * lr)
        T_u = Tw[0]
        w_u = Tw[1]
        T_first = T_u
        w_first = w_u
        T_last = T_u
        w_last = w_u
        if wp.static(not equi):
            end = fr.count - 1
            if c_hi == k_hi:
                b_first = slab_start(bounds, k_hi, j)
                if cut or (fr.jitter != 0 and (k_hi == 0 or k_hi == end)):
                    ds = (slab_start(bounds, k_hi + 1, j) - b_first) * lr
                    if cut:
                        ds = (s_surf - b_first) * lr
                    Tw = slab(fr.sigma_t, ds)
                    T_first = Tw[0]
                    w_first = Tw[1]
            if c_lo == k_lo:
                b_last = slab_start(bounds, k_lo, j)
                if fr.jitter != 0 and (k_lo == 0 or k_lo == end):
                    ds = (slab_start(bounds, k_lo + 1, j) - b_last) * lr
                    Tw = slab(fr.sigma_t, ds)
                    T_last = Tw[0]
                    w_last = Tw[1]
        return T_u, w_u, T_first, w_first, T_last, w_last

    @wp.func(inline=True)
    def march(bounds: wp.array(dtype=float), fr: LightFrame, lp: LightParams, dl: wp.vec3, dir_u: wp.vec3, lr: float,
              j: float, s_surf: float, cut: bool, k_lo: int, k_hi: int, c_lo: int, c_hi: int, T_u: float,
              w_u: float, T_first: float, w_first: float, T_last: float, w_last: float, parallel: int):
        # planes c_hi down to c_lo composited back to front, then carried to the eye through the
        # slabs in front of them (closed form in a homogeneous medium: chunks are independent)
        C = wp.vec3(0.0)
        b_next = float(0.0)  # equiangular: where the slab behind the current one starts
        if wp.static(equi):
            b_next = slab_start(bounds, c_hi + 1, j)
        # shadow samples: the far end of the current slab, and the unoccluded fraction there
        b_vis = float(0.0)
        seen_b = float(0.0)
        if wp.static(vis > 0):
            b_vis = slab_start(bounds, c_hi + 1, j)
            if c_hi == k_hi and cut:
                b_vis = s_surf
            seen_b = unoccluded_at(fr.origin + b_vis * dl, lp)
        # radial: the ray's closest approach to the light (view depth s_c, distance h, floored
        # at falloffdist), and the far end of the slab behind the current one as u = lr (s - s_c)
        s_c = float(0.0)
        h = float(1.0)
        u_next = float(0.0)
        if wp.static(radial):
            s_c = -wp.dot(fr.origin, dl) / (lr * lr)
            q = fr.origin + s_c * dl
            # (floored at a micron: a ray through a light of tiny falloffdist keeps W finite)
            h = wp.sqrt(wp.max(wp.dot(q, q) + fr.fall_h * fr.fall_h, 1.0e-12))
            b_far = slab_start(bounds, c_hi + 1, j)
            if c_hi == k_hi and cut:
                b_far = s_surf
            u_next = lr * (b_far - s_c)
        for kk in range(c_hi - c_lo + 1):
            k = c_hi - kk
            T = T_u
            w = w_u
            if wp.static(equi):
                b0 = slab_start(bounds, k, j)
                ds = (b_next - b0) * lr
                b_next = b0
                if k == k_hi and cut:
                    ds = (s_surf - b0) * lr
                Tw = slab(fr.sigma_t, ds)
                T = Tw[0]
                w = Tw[1]
            else:
                if k == k_hi:
                    T = T_first
                    w = w_first
                elif k == k_lo:
                    T = T_last
                    w = w_last
            s = plane_sample(bounds, k, j)
            if wp.static(equi):
                s = slab_sample(bounds, k, j)
            if wp.static(radial):
                # (see RADIAL_SPAN)
                u_a = lr * (slab_start(bounds, k, j) - s_c)
                du = u_next - u_a
                u_near = wp.min(u_a * u_a, u_next * u_next)
                if u_a <= 0.0 and u_next >= 0.0:
                    u_near = 0.0
                if du * du > wp.static(RADIAL_SPAN * RADIAL_SPAN) * (h * h + u_near):
                    sw = radial_slab(u_a, u_next, h, fr.sigma_t)
                    s = s_c + sw[0] / lr
                    w = sw[1]
                u_next = u_a
            P = fr.origin + s * dl
            E = wp.vec3(0.0)
            if wp.static(vis > 0):
                # a shadow or blocker edge inside the slab (its ends and its sample not all equally
                # lit: the shadow filter is exactly 0 or 1 away from edges) takes the mean of vis
                # fractions across the slab, the rest of the light at the sample; the light is
                # linear in that fraction (mix(shadowcolor, colour, u)), so this is the slab's
                # mean light where the rest varies little across it
                a_v = slab_start(bounds, k, j)
                seen_a = unoccluded_at(fr.origin + a_v * dl, lp)
                seen = unoccluded_at(P, lp)
                if seen_a != seen or seen_b != seen:
                    dv = (b_vis - a_v) * wp.static(1.0 / max(vis, 1))
                    seen = float(0.0)
                    for m in range(wp.static(max(vis, 1))):
                        seen = seen + unoccluded_at(fr.origin + (a_v + (float(m) + 0.5) * dv) * dl, lp)
                    seen = seen * wp.static(1.0 / max(vis, 1))
                E = light_seen(P, lp, seen)
                b_vis = a_v
                seen_b = seen_a
            else:
                E = light(P, lp)
            C = C * T
            if E[0] != 0.0 or E[1] != 0.0 or E[2] != 0.0:  # in_scatter(0) is exactly 0
                L = in_scatter(E, P, dir_u, fr, parallel)  # C + L w, fused (see precision.fma)
                C = wp.vec3(fma(L[0], w, C[0]), fma(L[1], w, C[1]), fma(L[2], w, C[2]))
        return C * wp.exp(-fr.sigma_t * lr * slab_start(bounds, c_lo, j))

    @wp.func(inline=True)
    def surface(fr: LightFrame, lp: LightParams, normal: wp.array2d(dtype=wp.vec3), albedo: wp.array2d(dtype=wp.vec3),
                surf: wp.array2d(dtype=wp.vec3), px: int, py: int, dl: wp.vec3, dir_u: wp.vec3, lr: float,
                s_surf: float, parallel: int):
        # the diffuse surface at the depth buffer's depth, lit by the light and seen through the
        # fog, added to the surface layer; its point is offset along the normal by the shadow
        # map's texel footprint. A black surface adds nothing and is not lit (a split frame's fog
        # render has black meshes: fogvol.render.resample)
        alb = albedo[py, px]
        if alb[0] == 0.0 and alb[1] == 0.0 and alb[2] == 0.0:
            return
        P = fr.origin + s_surf * dl
        n = fr.to_light * normal[py, px]
        dist = wp.length(P)
        if parallel != 0:
            dist = wp.max(P[2], 0.0)
        P = P + n * (fr.footprint[0] * dist + fr.footprint[1])
        ndl = float(0.0)
        if parallel != 0:
            ndl = -dp3(n, fr.par_dir)
        else:
            ndl = mul_(-dp3(n, P), rsq(mx(dp3(P, P), fr.tiny)))
        if ndl > 0.0:
            E = light(P, lp)
            dc = distance_and_cos(P, dir_u, fr, parallel)
            att = ex2(mul_(mad(lr, s_surf, dc[0]), fr.att_log2))
            k_d = mul_(mul_(ndl, att), 0.31830988618379067)
            wp.atomic_add(surf, py, px, scl3(mul3(alb, E), k_d))

    @wp.kernel(enable_backward=False, module="unique", cuda_max_registers=options.cuda_max_registers,
               module_options={"fuse_fp": F.precision == "fp32"})
    def shade_light(view: View, x0: int, y0: int, slot: int, fr: LightFrame, lp: LightParams,
                    depth: wp.array2d(dtype=float),
                    normal: wp.array2d(dtype=wp.vec3), albedo: wp.array2d(dtype=wp.vec3),
                    fog: wp.array2d(dtype=wp.vec3), surf: wp.array2d(dtype=wp.vec3),
                    fill: wp.array2d(dtype=float), shaded: wp.array2d(dtype=float),
                    counts: wp.array2d(dtype=int), bounds: wp.array(dtype=float),
                    partial: wp.array3d(dtype=wp.vec3), chunk_rows: wp.array(dtype=wp.vec4i), split: Split,
                    samples: int, pixels: wp.array(dtype=wp.vec2i)):
        # samples > 0 (a surfaces-only light): the launch lights the samples of listed pixels
        # (fogvol.render.multisample), samples x samples each, the index's pixel being
        # pixels[1 + x0 + index / samples^2] and pixels[0][0] how many are listed
        tx_, ty_, c, owner, e = launch_pixel(wp.tid(), split, chunk_rows)
        px = tx_ + x0
        py = ty_ + y0
        parallel = int(wp.static(1 if F.parallel else 0))
        if wp.static(full):
            parallel = lp.parallel
        if wp.static(surfaces_only):
            if samples > 0:
                nn = samples * samples
                i = wp.tid()
                slot = x0 + i / nn
                if slot >= pixels[0][0]:
                    return
                k = i - (i / nn) * nn
                pix = pixels[1 + slot]
                px = pix[0] * samples + k % samples
                py = pix[1] * samples + k / samples
            # no planes: the depth buffer and the albedo first (a black surface is not lit: a
            # fog_scale frame's fog render has black meshes), then whether the surface point
            # lies inside the light volume's clip planes (where light_interval's [s0, s1] would
            # hold it), then its light
            s_surf = depth[py, px]
            alb = albedo[py, px]
            if s_surf < view.far and (alb[0] != 0.0 or alb[1] != 0.0 or alb[2] != 0.0):
                sxy = image_plane(view, px, py)
                v = wp.vec3(sxy[0], sxy[1], -1.0)
                if inside_clips(s_surf * v, fr.clip0, fr.clip1, fr.clip2, fr.clip3, fr.clip4, fr.clip5):
                    lr = wp.length(v)
                    dl = fr.dir_f + sxy[0] * fr.dir_x + sxy[1] * fr.dir_y
                    surface(fr, lp, normal, albedo, surf, px, py, dl, dl * (1.0 / lr), lr, s_surf, parallel)
            return
        sxy = image_plane(view, px, py)
        v = wp.vec3(sxy[0], sxy[1], -1.0)
        lr = wp.length(v)
        # read before the clipping that may end the thread, so that the load's latency overlaps
        # the clip planes' arithmetic instead of following it (a GPU issues in order)
        s_surf = depth[py, px]
        iv = light_interval(v, view.near, view.far, fr.clip0, fr.clip1, fr.clip2, fr.clip3, fr.clip4, fr.clip5)
        s0 = iv[0]
        s1 = iv[1]
        if s1 < s0:
            if wp.static(chunked):
                partial[c, ty_, tx_] = wp.vec3(0.0)  # every chunk's sum is written: no clearing launch
            return
        dl = fr.dir_f + sxy[0] * fr.dir_x + sxy[1] * fr.dir_y
        dir_u = dl * (1.0 / lr)

        j = float(0.5)
        if fr.jitter != 0:
            j = interleaved(px, py)
        inv = float(0.0)
        if wp.static(not equi):
            inv = fr.inv_spacing
        cut = s_surf < s1
        k_lo, k_ras, k_hi = plane_range(bounds, fr, j, s0, s1, s_surf, cut, inv)
        count_fragments(fill, shaded, counts, slot, fr.count, px, py, k_lo, k_ras, k_hi, owner)
        if wp.static(full or F.omni):
            k_lo, k_hi, cut = within_reach(bounds, fr, dl, j, inv, k_lo, k_hi, cut)
        # this thread's planes: all of them, or one chunk of them
        c_lo = k_lo
        c_hi = k_hi
        if wp.static(chunked):
            c_lo = k_lo + c * e[3]
            if not owner:
                c_hi = wp.min(c_lo + e[3] - 1, k_hi)
        if c_hi >= c_lo:
            T_u, w_u, T_first, w_first, T_last, w_last = end_slabs(bounds, fr, j, lr, s_surf, cut, k_lo, k_hi, c_lo,
                                                                   c_hi)
            C = march(bounds, fr, lp, dl, dir_u, lr, j, s_surf, cut, k_lo, k_hi, c_lo, c_hi, T_u, w_u, T_first,
                      w_first, T_last, w_last, parallel)
            if wp.static(chunked):
                partial[c, ty_, tx_] = C
            else:
                wp.atomic_add(fog, py, px, C)
        elif wp.static(chunked):
            partial[c, ty_, tx_] = wp.vec3(0.0)

        if s_surf < view.far and s_surf >= s0 and s_surf <= s1 and owner:
            surface(fr, lp, normal, albedo, surf, px, py, dl, dir_u, lr, s_surf, parallel)

    return shade_light
