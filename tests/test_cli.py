"""`fogvol render` end to end: every default scene renders to a multi-layer EXR and a PNG preview."""

import re

import numpy as np
import pytest

from fogvol.io import read_exr
from conftest import DEFAULT_SCENES, run_cli, scene_path


@pytest.mark.parametrize("name", DEFAULT_SCENES)
def test_render_every_default_scene(name, tmp_path):
    out = tmp_path / f"{name}.exr"
    png = tmp_path / f"{name}.png"
    r = run_cli("render", scene_path(name), "-o", str(out), "--preview", str(png),
                "--resolution", "80x45", "--planes", "24")
    assert r.returncode == 0, r.stderr
    summary = [l for l in r.stdout.splitlines() if l.strip()]
    assert len(summary) == 1
    assert re.search(r"80x45, 24 jittered planes, fp32, \d+ fragments shaded, [0-9.]+ s", summary[0])
    ch = read_exr(str(out))
    for c in ("R", "G", "B", "fog.R", "fog.G", "fog.B", "surface.R", "surface.G", "surface.B", "depth.Z",
              "cost.fill"):
        assert c in ch and ch[c].shape == (45, 80)
    beauty = np.stack([ch["R"], ch["G"], ch["B"]], -1)
    layers = np.stack([ch["fog." + c] + ch["surface." + c] for c in "RGB"], -1)
    assert np.allclose(beauty, layers, rtol=1e-6, atol=1e-7)
    assert beauty.max() > 0 and np.all(np.isfinite(beauty))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary files left behind


def test_unknown_device(tmp_path):
    r = run_cli("render", scene_path("stage_spot"), "-o", str(tmp_path / "a.exr"), "--device", "cuda:7")
    assert r.returncode != 0 and "cuda:7" in r.stderr
    assert not (tmp_path / "a.exr").exists()


def test_no_exact_slabs_reaches_the_renderer(tmp_path):
    # the flag's image is the API's with exact_slabs=False, and differs from the default's
    import fogvol as fv

    out = {}
    for flag in ((), ("--no-exact-slabs",)):
        path = tmp_path / f"l{len(flag)}.exr"
        r = run_cli("render", scene_path("lantern_omni"), "-o", str(path), "--resolution", "80x45", "--planes", "24",
                    *flag)
        assert r.returncode == 0, r.stderr
        ch = read_exr(str(path))
        out[bool(flag)] = np.stack([ch["fog." + c] for c in "RGB"], -1)
    sc = fv.load_scene(scene_path("lantern_omni"))
    sc = sc.replace(camera=sc.camera.replace(resolution=(80, 45)))
    api = fv.render(sc, planes=24, exact_slabs=False).fog
    assert np.allclose(out[True], api, rtol=1e-6, atol=1e-9)
    assert not np.allclose(out[False], out[True], rtol=1e-4)


def test_aa_and_fog_scale_flags(tmp_path):
    out = tmp_path / "a.exr"
    r = run_cli("render", scene_path("stage_spot"), "-o", str(out), "--resolution", "64x36", "--planes", "16",
                "--aa", "2", "--fog-scale", "0.5")
    assert r.returncode == 0, r.stderr
    ch = read_exr(str(out))
    assert ch["R"].shape == (36, 64) and np.all(np.isfinite(ch["R"])) and ch["fog.R"].max() > 0
    for flag, value, field in (("--aa", "5", "--aa"), ("--fog-scale", "0.3", "--fog-scale"),
                               ("--shadow-samples", "0", "--shadow-samples")):
        r = run_cli("render", scene_path("stage_spot"), "-o", str(tmp_path / "b.exr"), flag, value)
        assert r.returncode != 0 and field in r.stderr and value in r.stderr
        assert not (tmp_path / "b.exr").exists()
