"""Regenerate the meshes and slides the default scenes use (the outputs are committed).

    python scenes/make_assets.py

Each scene's meshes come in a different format trimesh reads (OBJ, PLY, STL, GLB) so the default
scenes exercise the loaders too.
"""

from __future__ import annotations

import os

import numpy as np
import trimesh
from trimesh.creation import box, cylinder, icosphere, torus

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "meshes")


def at(mesh, x=0.0, y=0.0, z=0.0):
    mesh.apply_translation((x, y, z))
    return mesh


def upright(mesh):
    """trimesh builds cylinders along z; the scenes want them standing along y."""
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    return mesh


def slab(x0, x1, y0, y1, z0, z1):
    """Axis-aligned box between the given bounds."""
    return at(box(extents=(x1 - x0, y1 - y0, z1 - z0)), (x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2)


def dusty_room():
    # inner room x in [-3, 3], y in [0, 3], z in [-3, 3]; window in the back wall (z = -3)
    t = 0.15
    wx0, wx1, wy0, wy1 = -1.6, 0.4, 0.9, 2.5
    walls = [
        slab(-3 - t, 3 + t, -t, 0, -3 - t, 3 + t),  # floor
        slab(-3 - t, 3 + t, 3, 3 + t, -3 - t, 3 + t),  # ceiling
        slab(-3 - t, -3, 0, 3, -3, 3),  # left
        slab(3, 3 + t, 0, 3, -3, 3),  # right
        slab(-3, 3, 0, 3, 3, 3 + t),  # front
        # back wall around the window opening
        slab(-3, wx0, 0, 3, -3 - t, -3),
        slab(wx1, 3, 0, 3, -3 - t, -3),
        slab(wx0, wx1, 0, wy0, -3 - t, -3),
        slab(wx0, wx1, wy1, 3, -3 - t, -3),
    ]
    room = trimesh.util.concatenate(walls)
    room.export(os.path.join(OUT, "room.obj"))
    b = 0.05  # mullions: two vertical, one horizontal
    cx = [wx0 + (wx1 - wx0) / 3, wx0 + 2 * (wx1 - wx0) / 3]
    cy = (wy0 + wy1) / 2
    bars = [slab(x - b / 2, x + b / 2, wy0, wy1, -3 - t, -3) for x in cx]
    bars.append(slab(wx0, wx1, cy - b / 2, cy + b / 2, -3 - t, -3))
    trimesh.util.concatenate(bars).export(os.path.join(OUT, "window_mullions.ply"))
    table = [slab(-0.6, 0.6, 0.72, 0.78, -0.4, 0.4)]
    for x in (-0.55, 0.55):
        for z in (-0.35, 0.35):
            table.append(slab(x - 0.03, x + 0.03, 0, 0.72, z - 0.03, z + 0.03))
    trimesh.util.concatenate(table).export(os.path.join(OUT, "table.stl"))
    vase = at(icosphere(subdivisions=3, radius=0.14), 0.1, 0.92, 0.0)
    vase.export(os.path.join(OUT, "vase.glb"))


def stage():
    floor = slab(-8, 8, -0.1, 0, -6, 6)
    wall = slab(-8, 8, 0, 6, -4.1, -4)
    trimesh.util.concatenate([floor, wall]).export(os.path.join(OUT, "stage.obj"))
    props = [
        at(icosphere(subdivisions=3, radius=0.45), 1.0, 3.2, -0.9),  # hung in the beam
        at(box(extents=(0.7, 0.7, 0.7)), -0.7, 0.35, 0.9),
        at(upright(cylinder(radius=0.1, height=2.2, sections=24)), 0.9, 1.1, -0.9),
    ]
    ring = torus(major_radius=0.42, minor_radius=0.07, major_sections=48, minor_sections=12)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 3, (0, 1, 0)))
    props.append(at(ring, 0.1, 1.9, 0.0))
    trimesh.util.concatenate(props).export(os.path.join(OUT, "stage_props.ply"))


def lantern():
    floor = slab(-10, 10, -0.1, 0, -10, 10)
    floor.export(os.path.join(OUT, "ground.stl"))
    parts = []
    r = 0.34
    for k in range(6):  # cage bars around the flame at y = 2
        a = 2 * np.pi * (k + 0.5) / 6
        parts.append(at(upright(cylinder(radius=0.05, height=0.9, sections=16)), r * np.cos(a), 2.0, r * np.sin(a)))
    for y in (1.55, 2.45):
        ring = torus(major_radius=r, minor_radius=0.03, major_sections=40, minor_sections=8)
        ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
        parts.append(at(ring, 0, y, 0))
    parts.append(at(upright(cylinder(radius=0.05, height=1.5, sections=16)), 0, 0.78, 0))  # post
    parts.append(slab(-0.36, 0.36, 2.45, 2.52, -0.36, 0.36))  # cap
    for x, z, h in ((2.2, -1.0, 1.2), (-1.8, -1.6, 0.8), (-1.2, 2.0, 1.0)):
        parts.append(at(box(extents=(0.5, h, 0.5)), x, h / 2, z))
    trimesh.util.concatenate(parts).export(os.path.join(OUT, "lantern.glb"))


def foliage_slide(size=256, seed=7):
    """A cookie of leaves against a bright sky: dark elliptical leaves on a few branches, slightly
    blurred (the tree is out of focus from inside the room). Written as sRGB PNG."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    shade = np.zeros((size, size))
    for _ in range(5):  # branches
        x0, y0, ang = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, np.pi)
        d = np.abs((x - x0) * np.sin(ang) - (y - y0) * np.cos(ang))
        shade = np.maximum(shade, (d < 0.008 + 0.006 * rng.random()) * 1.0)
        for _ in range(60):  # leaves along it
            t = rng.uniform(-0.7, 0.7)
            cx, cy = x0 + t * np.cos(ang) + rng.normal(0, 0.05), y0 + t * np.sin(ang) + rng.normal(0, 0.05)
            a, b, th = rng.uniform(0.02, 0.045), rng.uniform(0.008, 0.018), rng.uniform(0, np.pi)
            u = (x - cx) * np.cos(th) + (y - cy) * np.sin(th)
            v = -(x - cx) * np.sin(th) + (y - cy) * np.cos(th)
            shade = np.maximum(shade, ((u / a) ** 2 + (v / b) ** 2 < 1) * rng.uniform(0.75, 1.0))
    k = np.exp(-0.5 * (np.arange(-4, 5) / 1.6) ** 2)
    k /= k.sum()
    for axis in (0, 1):
        shade = np.apply_along_axis(lambda r: np.convolve(np.pad(r, 4, mode="wrap"), k, "valid"), axis, shade)
    sky = np.stack([np.full_like(x, 1.0), 0.95 + 0.05 * y, 0.85 + 0.1 * y], -1)
    leaf = np.array([0.05, 0.07, 0.03])
    img = sky * (1 - shade[..., None]) + leaf * shade[..., None]
    srgb = np.where(img <= 0.0031308, 12.92 * img, 1.055 * img ** (1 / 2.4) - 0.055)
    from PIL import Image

    os.makedirs(os.path.join(HERE, "textures"), exist_ok=True)
    Image.fromarray(np.round(np.clip(srgb, 0, 1) * 255).astype(np.uint8)).save(
        os.path.join(HERE, "textures", "foliage.png"))


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    foliage_slide()
    dusty_room()
    stage()
    lantern()
    print("wrote", sorted(os.listdir(OUT)))
