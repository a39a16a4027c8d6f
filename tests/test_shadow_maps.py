"""Shadow maps drawn triangle by triangle (the CPU's) against the same maps by ray queries and by
the float64 reference ray caster, on random triangle soups around spot, parallel and omni lights:
triangles in front, behind, straddling the light's plane, edge-on, degenerate, far outside."""

import zlib

import numpy as np
import pytest
import warp as wp

import fogvol as fv
from fogvol.constants import NO_HIT
from fogvol.reference.raycast import ShadowMapF64
from fogvol.shadow import build_shadow_map

LIGHTS = {
    "spot": dict(),
    "spot-sheared": dict(shearx=0.3, sheary=-0.2, width=0.4, height=0.7),
    "parallel": dict(parallelrays=True, shearx=0.2),
    "omni": dict(type="omni"),
}


def soup(rng, n=300):
    centres = rng.normal(0, 2.5, (n, 1, 3))
    sizes = rng.uniform(0.05, 2.0, (n, 1, 1))
    tris = centres + sizes * rng.normal(size=(n, 3, 3))
    tris[:10, 2] = tris[:10, 1]  # degenerate: two corners alike
    tris[10:20, :, 2] = tris[10:20, :1, 2]  # flat in light z: edge-on to parallel rays
    return tris


def mesh_of(tris):
    dev = wp.get_device("cpu")
    return wp.Mesh(points=wp.array(tris.reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device=dev),
                   indices=wp.array(np.arange(tris.size // 3), dtype=int, device=dev))


@pytest.mark.parametrize("kind", LIGHTS)
def test_rasterized_maps_are_the_ray_cast_maps(kind):
    rng = np.random.default_rng(zlib.crc32(kind.encode()))
    light = fv.Uberlight(position=(0.1, 0.2, -0.3), aim=(0.5, 0.1, 3.0), shadow=fv.ShadowMap(resolution=96),
                         **LIGHTS[kind])
    tris = soup(rng)
    tris_world = tris @ light.to_world[:3, :3].T + light.to_world[:3, 3]  # the soup is around the light
    m = mesh_of(tris_world)
    dev = wp.get_device("cpu")
    raster = build_shadow_map(light, m, dev, keep_host=True, method="raster").depth
    rays = build_shadow_map(light, m, dev, keep_host=True, method="rays").depth
    ref = ShadowMapF64.build(light, tris_world).depth
    hit_ref = ref < NO_HIT
    assert hit_ref.mean() > 0.3  # the soup covers the map well
    for got in (raster, rays):
        hit = got < NO_HIT
        assert np.mean(hit != hit_ref) < 2e-3  # texel centres that graze an edge
        both = hit & hit_ref
        close = np.abs(got[both] - ref[both]) <= 1e-4 * np.maximum(1.0, ref[both])
        assert close.mean() > 0.998
    # and raster against rays, texel for texel
    assert np.mean((raster < NO_HIT) != (rays < NO_HIT)) < 2e-3


def test_raster_maps_are_cpu_only():
    light = fv.Uberlight(shadow=fv.ShadowMap(resolution=8))
    m = mesh_of(np.array([[[0, 0, 2.0], [1, 0, 2], [0, 1, 2]]]))
    with pytest.raises(ValueError, match="method"):
        build_shadow_map(light, m, wp.get_device("cpu"), method="splat")
