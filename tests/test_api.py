"""The public API: what a user imports, how arguments are checked, saving a result, the version,
and the first compile of a kernel announced on stderr."""

import os
import subprocess
import sys

import numpy as np
import pytest

import fogvol as fv
from fogvol import Renderer, RenderOptions, RenderResult
from conftest import run_cli, scene_path, small


def test_public_names_and_the_callable_render_module():
    sc = small(fv.load_scene(scene_path("stage_spot")), 32, 18)
    res = fv.render(sc, planes=8)  # the package module is callable
    assert isinstance(res, RenderResult) and res.beauty.shape == (18, 32, 3)
    assert np.array_equal(res.beauty, Renderer(sc).render(planes=8).beauty)
    assert fv.render.Renderer is Renderer  # and still the package


@pytest.mark.parametrize("kwargs, field", [
    (dict(planes=0), "planes"), (dict(planes=-1), "planes"), (dict(planes=10**9), "planes"),
    (dict(planes=2.5), "planes"), (dict(precision="fp8"), "precision"), (dict(jitter="yes"), "jitter"),
    (dict(placement="random"), "placement"), (dict(rounding="up"), "rounding"), (dict(stats=1), "stats")])
def test_render_arguments_are_checked_as_the_scene_file_is(kwargs, field):
    """Every frame's arguments are checked, though a Renderer keeps the last frame's settings: a
    frame before, with arguments of equal value (stats=True for stats=1), changes nothing."""
    R = Renderer(small(fv.load_scene(scene_path("stage_spot")), 16, 9))
    good = dict(planes=8, precision="fp32", jitter=True, placement="auto", rounding="nearest", stats=True)
    R.render(**{k: good[k] for k in kwargs})
    with pytest.raises(fv.FogvolError) as e:
        R.render(**kwargs)
    assert e.value.field == f"Renderer.render({field})"
    assert "\n" not in str(e.value)


def test_a_render_table_changed_in_place_takes_effect():
    sc = small(fv.load_scene(scene_path("stage_spot")), 16, 9)
    R = Renderer(sc)
    assert R.render().lights[0].planes == sc.render.planes
    sc.render.planes = 12
    assert R.render().lights[0].planes == 12


def test_options_are_checked():
    for bad in (dict(min_chunk_planes=0), dict(variant="tpu"), dict(footprint_bounds_cpu=("spot", "area")),
                dict(reach_margin=float("nan")), dict(cuda_max_registers=3)):
        with pytest.raises(fv.FogvolError):
            RenderOptions(**bad)
    with pytest.raises(fv.FogvolError):
        Renderer(fv.Scene(), options={"plane_chunks": 2})


def test_result_save_writes_the_layers_and_a_preview(tmp_path):
    res = fv.render(small(fv.load_scene(scene_path("lantern_omni")), 32, 18), planes=8)
    res.save(str(tmp_path / "a.exr"), preview=str(tmp_path / "a.png"))
    ch = fv.read_exr(str(tmp_path / "a.exr"))
    assert np.array_equal(ch["fog.G"], res.fog[..., 1]) and np.array_equal(ch["depth.Z"], res.depth)
    from PIL import Image

    with Image.open(tmp_path / "a.png") as im:
        assert im.size == (32, 18) and im.mode == "RGB"
    fv.write_exr(str(tmp_path / "b.exr"), res)
    assert np.array_equal(fv.read_exr(str(tmp_path / "b.exr"))["R"], res.beauty[..., 0])


def test_version():
    r = run_cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"fogvol {fv.__version__}"


def test_a_first_compile_is_announced_and_not_counted(tmp_path):
    """A kernel whose module is in no cache says on stderr that it is being compiled (a fresh
    constant in its source gives a module nobody has built)."""
    code = r"""
import sys, time, uuid
import fogvol, warp as wp
from fogvol.kcache import load
c = float(int(uuid.uuid4().int % 100000))
@wp.kernel(module="unique")
def k(a: wp.array(dtype=float)):
    a[wp.tid()] = wp.static(c)
t = time.perf_counter()
spent = load(k, wp.get_device("cpu"), None, "a test kernel")
print(spent > 0.0, spent <= time.perf_counter() - t)
print(load(k, wp.get_device("cpu"), None, "a test kernel"))
"""
    script = tmp_path / "fresh_kernel.py"  # (Warp reads a kernel's source from its file)
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("compiling the kernel for a test kernel on cpu") == 1
    assert r.stdout.split() == ["True", "True", "0.0"]
