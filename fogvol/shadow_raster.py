"""Shadow maps by rasterizing the triangles instead of casting a ray per texel (the CPU's way).

A ray query per texel costs a BVH walk; a room of a few thousand triangles seen by a 1024² map
is cheaper drawn triangle by triangle, and the map comes out the same: each texel's ray is the
one fogvol.shadow casts, its coverage by a triangle is decided exactly as a ray-triangle test
decides it (the sign of the three edge functions), and its depth is the ray's intersection with
the triangle's plane. Only texels whose centre lies within rounding of an edge may differ.

Texel (i, j) has the ray O(i, j) + s D(i, j), with O and D affine in (i, j) and at most one of
them varying: spot and omni faces cast from the light (O = 0) through D = (Qx, Qy, 1) or a cube
face's direction, parallel rays from O = (Qx, Qy, 0) along the fixed D = (shearx, sheary, 1).
For a triangle v0 v1 v2 the edge function of the edge a -> b is e = D . ((va - O) x (vb - O)),
affine in (i, j) in both cases; a ray passes through the triangle where the three agree in sign,
so a row's texels inside it form one span found by solving three linear inequalities. The hit's
parameter s = (n . v0 - n . O) / (n . D), n the triangle's normal, gives the stored depth: s
itself (the light-space z: D.z = 1) or, for an omni face, the distance s |D|.

One launch per band of map rows, each thread a triangle: on a CPU a launch runs its threads one
after another, so the triangles' read-compare-write of a texel needs no atomics, and bands own
disjoint rows.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .constants import NO_HIT

_NO_HIT = wp.constant(NO_HIT)


@wp.func
def edge_coefficients(va: wp.vec3, vb: wp.vec3, o0: wp.vec3, oi: wp.vec3, oj: wp.vec3, d0: wp.vec3,
                      di: wp.vec3, dj: wp.vec3):
    """(constant, per i, per j) of the edge function D . ((va - O) x (vb - O)); exact for O = 0
    (D affine) and for a constant D (O affine): e = D . (va x vb) - O . ((vb - va) x D)."""
    c = wp.cross(va, vb)
    g = wp.cross(vb - va, d0)
    return wp.vec3(wp.dot(d0, c) - wp.dot(o0, g), wp.dot(di, c) - wp.dot(oi, g), wp.dot(dj, c) - wp.dot(oj, g))


@wp.func
def crossing_row(ea: wp.vec3, eb: wp.vec3):
    """Row j where the lines ea = 0 and eb = 0 meet (their i solved away); x of the result: the
    row, y: 1 if they meet, 0 if parallel."""
    det = ea[1] * eb[2] - eb[1] * ea[2]
    if det == 0.0:
        return wp.vec2(0.0, 0.0)
    return wp.vec2((eb[1] * ea[0] - ea[1] * eb[0]) / det, 1.0)


@wp.func
def span_bound(e: wp.vec3, j: float, lo: float, hi: float):
    """Narrow [lo, hi] to the i where e(i, j) = e[0] + e[1] i + e[2] j >= 0."""
    b = e[0] + e[2] * j
    if e[1] > 0.0:
        lo = wp.max(lo, wp.ceil(-b / e[1]))
    elif e[1] < 0.0:
        hi = wp.min(hi, wp.floor(-b / e[1]))
    elif b < 0.0:
        hi = -1.0
    return wp.vec2(lo, hi)


@wp.kernel(enable_backward=False, module="unique")
def _raster_map(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=int), to_light: wp.mat44,
                rays: wp.array2d(dtype=wp.vec3), axes: wp.array(dtype=wp.vec3), distance: int, j0: int, j1: int,
                depth: wp.array3d(dtype=float)):
    # rays[f]: o0, oi, oj, d0, di, dj of face f; axes[f]: the direction a vertex must lie along
    # (positive dot) for the triangle to project to a bounded region (zero: always, parallel rays)
    f, t = wp.tid()
    res = depth.shape[1]
    v0 = wp.transform_point(to_light, points[indices[3 * t]])
    v1 = wp.transform_point(to_light, points[indices[3 * t + 1]])
    v2 = wp.transform_point(to_light, points[indices[3 * t + 2]])
    o0, oi, oj = rays[f, 0], rays[f, 1], rays[f, 2]
    d0, di, dj = rays[f, 3], rays[f, 4], rays[f, 5]
    n = wp.cross(v1 - v0, v2 - v0)
    e0 = edge_coefficients(v1, v2, o0, oi, oj, d0, di, dj)
    e1 = edge_coefficients(v2, v0, o0, oi, oj, d0, di, dj)
    e2 = edge_coefficients(v0, v1, o0, oi, oj, d0, di, dj)
    # rays from the light: the three agree in sign with n . D, and the hit s = n . v0 / n . D is
    # in front where that is the sign of n . v0; parallel rays: they sum to n . D, constant
    ax = axes[f]
    from_light = wp.length_sq(ax) > 0.0
    nd = wp.where(from_light, wp.dot(n, v0), wp.dot(n, d0))
    if nd == 0.0:
        return  # seen edge-on
    sign = wp.sign(nd)
    e0 = e0 * sign
    e1 = e1 * sign
    e2 = e2 * sign
    # rows: between the corners of the region where all three agree, when it is bounded
    r0 = float(j0)
    r1 = float(j1 - 1)
    bounded = (not from_light) or (wp.dot(v0, ax) > 0.0 and wp.dot(v1, ax) > 0.0 and wp.dot(v2, ax) > 0.0)
    if bounded:
        a = crossing_row(e0, e1)
        b = crossing_row(e1, e2)
        c = crossing_row(e2, e0)
        if a[1] == 0.0 or b[1] == 0.0 or c[1] == 0.0:
            return  # seen edge-on
        r0 = wp.max(r0, wp.floor(wp.min(a[0], wp.min(b[0], c[0]))) - 1.0)
        r1 = wp.min(r1, wp.ceil(wp.max(a[0], wp.max(b[0], c[0]))) + 1.0)
    nv = wp.dot(n, v0)
    no0, noi, noj = wp.dot(n, o0), wp.dot(n, oi), wp.dot(n, oj)
    nd0, ndi, ndj = wp.dot(n, d0), wp.dot(n, di), wp.dot(n, dj)
    # (clamped before int(): a corner far outside the map would overflow it)
    j = int(wp.min(r0, float(j1)))
    while j <= int(wp.max(r1, float(j0 - 1))):
        fj = float(j)
        s = wp.vec2(0.0, float(res - 1))
        s = span_bound(e0, fj, s[0], s[1])
        s = span_bound(e1, fj, s[0], s[1])
        s = span_bound(e2, fj, s[0], s[1])
        i = int(wp.min(s[0], float(res)))
        i1 = int(wp.min(wp.max(s[1], -1.0), float(res - 1)))
        while i <= i1:
            fi = float(i)
            den = nd0 + ndi * fi + ndj * fj
            hit = (nv - (no0 + noi * fi + noj * fj)) / den
            if den != 0.0 and hit > 0.0:
                value = hit
                if distance != 0:
                    value = hit * wp.length(d0 + di * fi + dj * fj)
                if value < depth[f, j, i]:
                    depth[f, j, i] = value
            i += 1
        j += 1


def face_rays(light) -> tuple:
    """(rays, axes, distance) of a light's map: per face the affine ray model o0, oi, oj, d0, di,
    dj over texel indices (as fogvol.shadow's _render_map casts them), the axis along which a
    vertex must lie for the face's projection to be bounded, and whether the map stores distance."""
    from .shadow import map_box

    res = light.shadow.resolution
    k = 2.0 / res  # sc = k (i + 0.5) - 1
    zero = np.zeros(3)
    if light.type == "omni":
        rays, axes = [], []
        for f in range(6):
            d0, di, dj = (np.array(_cube_direction(f, *st)) for st in ((k * 0.5 - 1, k * 0.5 - 1), (1, 0), (0, 1)))
            di, dj = (di - np.array(_cube_direction(f, 0, 0))) * k, (dj - np.array(_cube_direction(f, 0, 0))) * k
            rays.append([zero, zero, zero, d0, di, dj])
            axes.append(np.array(_cube_direction(f, 0, 0)))
        return np.array(rays), np.array(axes), 1
    box = map_box(light)
    q0 = np.array([box[0] + (k * 0.5 - 1) * box[1], box[2] - (k * 0.5 - 1) * box[3], 0.0])
    qi, qj = np.array([k * box[1], 0.0, 0.0]), np.array([0.0, -k * box[3], 0.0])
    if light.parallelrays:
        d = np.array([light.shearx, light.sheary, 1.0])
        return np.array([[q0, qi, qj, d, zero, zero]]), np.zeros((1, 3)), 0
    return np.array([[zero, zero, zero, q0 + [0, 0, 1], qi, qj]]), np.array([[0.0, 0.0, 1.0]]), 0


def _cube_direction(face: int, sc: float, tc: float):
    # fogvol.shadow.cube_direction, on the host
    return [(1.0, -tc, -sc), (-1.0, -tc, sc), (sc, 1.0, tc), (sc, -1.0, -tc), (sc, -tc, 1.0), (-sc, -tc, -1.0)][face]


def raster_map(light, mesh, depth, bands=None):
    """Fill ``depth`` ((faces, res, res), on a CPU device) with the light's map of ``mesh``."""
    rays, axes, distance = face_rays(light)
    dev = depth.device
    to_light = np.linalg.inv(np.asarray(light.to_world, dtype=np.float64)).astype(np.float32)
    args = [mesh.points, mesh.indices, wp.mat44(*to_light.ravel()), wp.array(rays.astype(np.float32), dtype=wp.vec3,
            device=dev), wp.array(axes.astype(np.float32), dtype=wp.vec3, device=dev), int(distance)]
    depth.fill_(float(NO_HIT))
    faces, res = depth.shape[0], depth.shape[1]
    n_tris = mesh.indices.shape[0] // 3

    def launch(a, b, band=0):
        wp.launch(_raster_map, dim=(faces, n_tris), inputs=args + [int(a), int(b), depth], device=dev)

    if bands is None:
        launch(0, res)
    else:
        bands.run(_raster_map, res, launch, bands=bands.threads * 4)
