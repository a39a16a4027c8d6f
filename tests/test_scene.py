"""Scene files: loading, and one-line errors that name file, field and value."""

import math

import numpy as np
import pytest

import fogvol as fv
from fogvol.errors import FieldError, FogvolError
from conftest import DEFAULT_SCENES, run_cli, scene_path

BASE = """
[camera]
position = [0.0, 1.0, 5.0]
look_at = [0.0, 1.0, 0.0]
resolution = [32, 18]

[medium]
sigma_s = 0.1
sigma_a = 0.01

[[mesh]]
file = "meshes/stage.obj"

[[light]]
position = [0.0, 4.0, 0.0]
aim = [0.0, 0.0, 0.0]
"""


@pytest.mark.parametrize("name", DEFAULT_SCENES)
def test_default_scenes_load(name):
    sc = fv.load_scene(scene_path(name))
    assert sc.lights and sc.meshes
    v, f, alb = sc.geometry()
    assert len(f) > 0 and np.all(np.isfinite(v))


def test_base_scene_builds_the_same_objects_as_python(write_scene):
    sc = fv.load_scene(write_scene(BASE))
    assert sc.camera.resolution == (32, 18)
    assert math.isclose(sc.medium.sigma_t, 0.11)
    light = fv.Uberlight(position=(0, 4, 0), aim=(0, 0, 0))
    assert np.allclose(sc.lights[0].to_world, light.to_world)
    # the light looks straight down: the automatic up vector must still give an orthonormal frame
    r = light.to_world[:3, :3]
    assert np.allclose(r.T @ r, np.eye(3)) and np.allclose(r[:, 2], [0, -1, 0])


def expect_error(write_scene, text, *fragments):
    path = write_scene(text)
    with pytest.raises(FogvolError) as info:
        fv.load_scene(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert path in msg
    for frag in fragments:
        assert frag in msg, (frag, msg)
    return msg


def test_malformed_toml(write_scene):
    expect_error(write_scene, BASE + "\n[camera\n", "malformed TOML")


def test_too_deep_nesting_is_one_error_with_the_collector_off(write_scene, monkeypatch):
    # a nesting too deep for the stack: one error, and the collector does not run inside the
    # parse (at that depth every __del__ it ran, a Warp array's, would fail and be printed beside
    # the error, as the fuzzer saw); afterwards it is as it was
    import gc
    import tomllib

    import fogvol.scene as scene_module

    seen = []
    real_loads = tomllib.loads

    def loads(text):
        seen.append(gc.isenabled())
        return real_loads(text)

    monkeypatch.setattr(scene_module.tomllib, "loads", loads)
    deep = BASE + "\ndeep = " + "[" * 100_000 + "]" * 100_000 + "\n"
    expect_error(write_scene, deep, "nested too deeply")
    assert seen == [False] and gc.isenabled()
    gc.disable()
    try:
        fv.load_scene(write_scene(BASE))
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_unknown_field(write_scene):
    expect_error(write_scene, BASE + "bogus = 3\n", "light[0].bogus = 3", "unknown field")


def test_unknown_table(write_scene):
    expect_error(write_scene, BASE + "[fog]\ndensity = 1\n", "fog", "unknown table")


def test_missing_field(write_scene):
    text = BASE.replace('position = [0.0, 1.0, 5.0]\n', '')
    expect_error(write_scene, text, "camera.position", "missing required field")


def test_nan_value(write_scene):
    expect_error(write_scene, BASE.replace("sigma_s = 0.1", "sigma_s = nan"), "medium.sigma_s = nan", "finite")


def test_inf_value(write_scene):
    expect_error(write_scene, BASE + "intensity = inf\n", "light[0].intensity = inf", "finite")


def test_negative_coefficient(write_scene):
    expect_error(write_scene, BASE.replace("sigma_a = 0.01", "sigma_a = -0.5"), "medium.sigma_a = -0.5", ">= 0")


@pytest.mark.parametrize("fov", ["0.0", "180.0", "-10.0", "200.0"])
def test_fov_out_of_range(write_scene, fov):
    text = BASE.replace("resolution = [32, 18]", f"resolution = [32, 18]\nfov = {fov}")
    expect_error(write_scene, text, f"camera.fov = {fov}")


def test_zero_resolution(write_scene):
    expect_error(write_scene, BASE.replace("[32, 18]", "[0, 18]"), "camera.resolution[0] = 0", ">= 1")


def test_missing_mesh_file(write_scene):
    expect_error(write_scene, BASE.replace("meshes/stage.obj", "meshes/nope.obj"), "mesh[0].file = 'meshes/nope.obj'",
                 "no such mesh file")


def test_unreadable_mesh_file(write_scene, tmp_path):
    (tmp_path / "meshes" / "broken.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\nend_header\n\x00")
    sc = fv.load_scene(write_scene(BASE.replace("meshes/stage.obj", "meshes/broken.ply")))
    with pytest.raises(FogvolError) as info:
        sc.geometry()
    assert "mesh[0].file = 'meshes/broken.ply'" in str(info.value)


def test_out_of_range_light_values(write_scene):
    expect_error(write_scene, BASE + "roundness = -1.0\n", "light[0].roundness = -1.0")
    expect_error(write_scene, BASE + "width = 0.0\nwedge = 0.0\n", "light[0].width", ">= 1e-06")
    expect_error(write_scene, BASE + 'type = "area"\n', "light[0].type = 'area'")
    expect_error(write_scene, BASE + "cutoff = 0.001\ncuton = 1.0\n", "light[0].cutoff = 0.001", "cuton")


def test_matrix_and_position_conflict(write_scene):
    text = BASE + "matrix = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n"
    expect_error(write_scene, text, "light[0].matrix", "either matrix or position")


def test_python_api_validates():
    with pytest.raises(FieldError) as info:
        fv.Uberlight(falloffdist=float("nan"))
    assert "falloffdist = nan" in str(info.value)
    with pytest.raises(FieldError):
        fv.Medium(sigma_s=1.0, sigma_t=2.0)
    with pytest.raises(FieldError):
        fv.Camera(near=1.0, far=0.5)
    with pytest.raises(FieldError):
        fv.Uberlight(matrix=np.diag([2.0, 1.0, 1.0, 1.0]))  # not rigid


def test_extinction_and_albedo_form():
    m = fv.Medium(sigma_t=0.5, albedo=0.8, g=0.3)
    assert math.isclose(m.sigma_s, 0.4) and math.isclose(m.sigma_a, 0.1)


def test_cli_errors_are_one_line_and_write_nothing(write_scene, tmp_path):
    path = write_scene(BASE.replace("sigma_s = 0.1", "sigma_s = -1.0"))
    out = tmp_path / "out.exr"
    r = run_cli("render", path, "-o", str(out))
    assert r.returncode != 0
    lines = [l for l in r.stderr.strip().splitlines() if not l.startswith(("Warp", "   ", "Module"))]
    assert len(lines) == 1 and "medium.sigma_s = -1.0" in lines[0]
    assert not out.exists()


def test_cli_unwritable_output(write_scene, tmp_path):
    path = write_scene(BASE)
    target = tmp_path / "no_such_dir" / "out.exr"
    r = run_cli("render", path, "-o", str(target))
    assert r.returncode != 0 and "does not exist" in r.stderr and str(target) in r.stderr
    assert not target.exists()


def test_cli_bad_resolution_and_planes(write_scene, tmp_path):
    path = write_scene(BASE)
    r = run_cli("render", path, "-o", str(tmp_path / "o.exr"), "--resolution", "0x10")
    assert r.returncode != 0 and "--resolution" in r.stderr
    r = run_cli("render", path, "-o", str(tmp_path / "o.exr"), "--planes", "0")
    assert r.returncode != 0 and "--planes = 0" in r.stderr
    assert not (tmp_path / "o.exr").exists()
