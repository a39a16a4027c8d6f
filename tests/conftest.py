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
