"""Shadow maps: depth seen from the light through the scene's meshes, by wp.Mesh ray queries.

Layout (``depth`` is (faces, res, res), row 0 at the top):

* spot: one perspective map over the light's box Q in [shearx -+ A] x [sheary -+ B] (Q = xy / z),
  storing the light-space z of the first hit;
* parallel rays: the box [-A, A] x [-B, B] in Q = xy - shear * z (where the sheared beam lies),
  orthographic, storing z;
* omni: a cube map (faces +x, -x, +y, -y, +z, -z, OpenGL orientation) storing the distance |P|.

A texel with no hit stores NO_HIT (fogvol.constants: never in shadow).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .constants import NO_HIT
from .launch import Bands
from .light import Uberlight

_NO_HIT = wp.constant(NO_HIT)


@dataclass
class ShadowMapData:
    depth: np.ndarray | None  # (faces, res, res) float32 on the host, or None when kept on the device
    device_depth: object  # wp.array3d on the render device
    mapping: tuple  # (x, y, z, w): u = x Qx + y, v = z Qy + w (spot / parallel)
    resolution: int
    slope: float  # depth bias per unit depth (footprint of a texel, radial maps)
    offset: float  # depth bias independent of depth (parallel maps)
    footprint: tuple  # texel footprint (per unit depth, constant) for the surfaces' normal offset
    device_bounds: dict = field(default_factory=dict)  # block -> its bounds (see bounds())

    def bounds(self, block: int = 1, bands: Bands | None = None):
        """Bounds of the 2x2 filter footprints, per block of ``block`` x ``block`` footprints: those
        whose first texel lies in block (i, j) of a face read texels block i .. block i + block
        (clamped to the face) across and as many down. (faces * m, m) words, m = ceil(res / block),
        the faces stacked as the filter addresses them, each packed by pack_bounds (unpack_bounds
        gives (lo, hi), lo <= the texels' min and hi >= their max). Built on first use and kept with
        the map (only fp32's integer texel addressing reads it). On the CPU, ``bands`` runs row
        bands concurrently."""
        if block not in self.device_bounds:
            d = self.device_depth
            m = -(-d.shape[1] // block)
            out = wp.empty((d.shape[0] * m, m), dtype=wp.uint32, device=d.device)
            _in_bands(_footprint_bounds, (d.shape[0], m, m), [d, out], d.device, bands, tail=[block])
            self.device_bounds[block] = out
        return self.device_bounds[block]


def map_box(light: Uberlight) -> tuple:
    """(centre x, half-width, centre y, half-height) of a spot's map in its Q coordinates: a radial
    light's cross-section is centred on its shear, a parallel light's Q already takes it out."""
    A, B = light.outer_width, light.outer_height
    if light.parallelrays:
        return 0.0, A, 0.0, B
    return light.shearx, A, light.sheary, B


def map_geometry(light: Uberlight):
    """Mapping coefficients and bias terms of a light's shadow map (host side, float64)."""
    res = light.shadow.resolution
    k = light.shadow.slopebias
    if light.type == "omni":
        per_depth = 2.0 / res
        return (0.0, 0.0, 0.0, 0.0), k * per_depth, 0.0, (per_depth, 0.0)
    shx, A, shy, B = map_box(light)
    mapping = (1.0 / (2 * A), (A - shx) / (2 * A), -1.0 / (2 * B), (shy + B) / (2 * B))
    texel = 2.0 * max(A, B) / res
    if light.parallelrays:
        return mapping, 0.0, k * texel, (0.0, texel)
    return mapping, k * texel, 0.0, (texel, 0.0)


@wp.func
def cube_direction(face: int, sc: float, tc: float):
    if face == 0:
        return wp.vec3(1.0, -tc, -sc)
    if face == 1:
        return wp.vec3(-1.0, -tc, sc)
    if face == 2:
        return wp.vec3(sc, 1.0, tc)
    if face == 3:
        return wp.vec3(sc, -1.0, -tc)
    if face == 4:
        return wp.vec3(sc, -tc, 1.0)
    return wp.vec3(-sc, -tc, -1.0)


@wp.kernel(enable_backward=False, module="unique")
def _render_map(mesh: wp.uint64, to_world: wp.mat44, mode: int, box: wp.vec4, shear: wp.vec2, j0: int,
                depth: wp.array3d(dtype=float)):
    # mode 0: spot (radial), 1: parallel rays, 2: omni cube map; j0: first row of this launch
    f, jj, i = wp.tid()
    j = jj + j0
    res = depth.shape[1]
    sc = 2.0 * (float(i) + 0.5) / float(res) - 1.0
    tc = 2.0 * (float(j) + 0.5) / float(res) - 1.0
    origin_l = wp.vec3(0.0)
    dir_l = wp.vec3(0.0)
    if mode == 2:
        dir_l = cube_direction(f, sc, tc)
    else:
        qx = box[0] + sc * box[1]
        qy = box[2] - tc * box[3]
        if mode == 1:
            origin_l = wp.vec3(qx, qy, 0.0)
            dir_l = wp.vec3(shear[0], shear[1], 1.0)
        else:
            dir_l = wp.vec3(qx, qy, 1.0)
    dir_l = wp.normalize(dir_l)
    o = wp.transform_point(to_world, origin_l)
    d = wp.transform_vector(to_world, dir_l)
    q = wp.mesh_query_ray(mesh, o, d, 1.0e30)
    value = float(_NO_HIT)
    if q.result:
        if mode == 2:
            value = q.t
        else:
            value = q.t * dir_l[2]
    depth[f, j, i] = value


# A footprint's bounds in one 32-bit word: its min rounded down and its max rounded up to bfloat16
# (a float's upper 16 bits), so that they still bound it; the shadow filter's early outs stay exact
# and merely fall through to the four taps where the reference depth lies within the rounding
# (2^-8 relative) of a bound. Half the bytes of two floats: a cube map's bounds were 12 MiB, more
# than this CPU's last-level cache, and their load a fifth of lantern_omni's plane loop.
@wp.func_native("""
uint32_t a, b;
memcpy(&a, &lo, 4);
memcpy(&b, &hi, 4);
a = (a & 0x80000000u) ? (((a & 0x7fffffffu) + 0xffffu) | 0x80000000u) : a;
b = (b & 0x80000000u) ? b : b + 0xffffu;
return (a >> 16) | (b & 0xffff0000u);
""")
def pack_bounds(lo: float, hi: float) -> wp.uint32: ...


@wp.func_native("""
const uint32_t a = bits << 16, b = bits & 0xffff0000u;
float lo, hi;
memcpy(&lo, &a, 4);
memcpy(&hi, &b, 4);
return wp::vec2(lo, hi);
""")
def unpack_bounds(bits: wp.uint32) -> wp.vec2: ...


@wp.kernel(enable_backward=False, module="unique")
def _footprint_bounds(depth: wp.array3d(dtype=float), out: wp.array2d(dtype=wp.uint32), j0: int, block: int):
    # the texels the bilinear filters of one block read, clamped to the face as their taps are:
    # where the reference depth lies below their min or above their max, all four compares of
    # each of those filters agree
    f, jj, i = wp.tid()
    j = jj + j0
    n = depth.shape[1]
    m = (n + block - 1) / block
    lo = depth[f, j * block, i * block]
    hi = lo
    for dj in range(block + 1):
        for di in range(block + 1):
            v = depth[f, wp.min(j * block + dj, n - 1), wp.min(i * block + di, n - 1)]
            lo = wp.min(lo, v)
            hi = wp.max(hi, v)
    out[f * m + j, i] = pack_bounds(lo, hi)


def _in_bands(kernel, dim, inputs, device, bands: Bands | None, tail=()):
    """Launch a (faces, rows, res) kernel whose row index is offset by an int argument j0 (last,
    or just before ``tail``), in row bands (one launch without ``bands``)."""
    faces, rows, res = dim

    def run(j0, j1, band=0):
        args = list(inputs) + [int(j0)] + list(tail)
        wp.launch(kernel, dim=(faces, int(j1 - j0), res), inputs=args, device=device)

    if bands is None:
        run(0, rows)
    else:
        bands.run(kernel, rows, run)


def build_shadow_map(light: Uberlight, mesh, device, keep_host: bool = False,
                     bands: Bands | None = None, method: str = "auto") -> ShadowMapData:
    """Render ``light``'s shadow map against ``mesh`` (a wp.Mesh in world space) on ``device``.

    ``method``: "rays" (a ray query per texel), "raster" (the triangles drawn one by one,
    fogvol.shadow_raster: CPU only) or "auto" (raster on a CPU, rays on a GPU). On the CPU,
    ``bands`` runs row bands of the map concurrently."""
    res = light.shadow.resolution
    mapping, slope, offset, footprint = map_geometry(light)
    if light.type == "omni":
        faces, mode = 6, 2
        box = wp.vec4(0.0)
    else:
        faces, mode = 1, (1 if light.parallelrays else 0)
        box = wp.vec4(*map_box(light))
    depth = wp.empty((faces, res, res), dtype=float, device=device)
    if method not in ("auto", "rays", "raster"):
        raise ValueError(f"method must be auto, rays or raster, not {method!r}")
    if method == "raster" or (method == "auto" and depth.device.is_cpu):
        if not depth.device.is_cpu:
            raise ValueError("rasterized shadow maps are built on a CPU")
        from .shadow_raster import raster_map

        raster_map(light, mesh, depth, bands)
    else:
        m = np.asarray(light.to_world, dtype=np.float32)
        args = [mesh.id, wp.mat44(*m.ravel().tolist()), mode, box, wp.vec2(light.shearx, light.sheary)]
        _in_bands(_render_map, (faces, res, res), args, device, bands, tail=[depth])
    host = depth.numpy() if keep_host else None
    return ShadowMapData(depth=host, device_depth=depth, mapping=mapping, resolution=res,
                         slope=slope, offset=offset, footprint=footprint)
