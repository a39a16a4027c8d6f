import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes")
DEFAULT_SCENES = ["dusty_room", "stage_spot", "lantern_omni"]


def scene_path(name):
    return os.path.join(SCENES, name + ".toml")


def small(scene, w=64, h=36):
    return scene.replace(camera=scene.camera.replace(resolution=(w, h)))


def run_cli(*args, cwd=None):
    import subprocess

    return subprocess.run([sys.executable, "-m", "fogvol", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture
def write_scene(tmp_path):
    """Write a scene file (text) next to copies of the default meshes; returns its path."""
    import shutil

    shutil.copytree(os.path.join(SCENES, "meshes"), tmp_path / "meshes")

    def write(text, name="scene.toml"):
        p = tmp_path / name
        p.write_text(text)
        return str(p)

    return write


def resolve_samples(n, fog_hi, surf_hi, depth_hi):
    """fogvol.render.resample's resolve alone: upsample_resolve of fog given at the samples'
    resolution (each sample then takes its own fog), a black background. (fog, surface, beauty,
    depth) of the n x n smaller image, as numpy arrays."""
    import warp as wp

    from fogvol.render.device import View
    from fogvol.render.resample import DEPTH_SIGMA, upsample_resolve

    H, W = depth_hi.shape[0] // n, depth_hi.shape[1] // n
    out = [wp.empty((H, W), dtype=t, device="cpu") for t in (wp.vec3, wp.vec3, wp.vec3, float)]
    counts = wp.zeros((1, 1), dtype=float, device="cpu")
    fog = wp.array(fog_hi, dtype=wp.vec3, device="cpu")
    depth = wp.array(depth_hi, dtype=float, device="cpu")
    no_counts = [wp.zeros((H, W), dtype=float, device="cpu") for _ in range(2)]
    wp.launch(upsample_resolve, dim=(H, W), inputs=[0, n, fog, depth, DEPTH_SIGMA, 1, View(), wp.vec3(0.0), 0.0,
                                                    wp.array(surf_hi, dtype=wp.vec3, device="cpu"), depth, counts,
                                                    counts] + out + no_counts, device="cpu")
    return [o.numpy() for o in out]
