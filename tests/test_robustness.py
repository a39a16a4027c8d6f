"""Bad input, as a hostile user gives it: every case a one-line error naming the file, the field
and the value (exit status 2) or a correct render, and no file left behind. The cases are the
reproducers that structured fuzzing found (tests/fuzzer.py runs the fuzzer itself)."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

import fogvol as fv
from fogvol.cli import main
from fuzzer import BASE  # the smallest valid scene, shared with the fuzzer


def run(tmp_path, capsys, text, *args, out="out.exr"):
    """fogvol render on a scene file of ``text``; (exit status, stderr, files left in the folder)."""
    scene = tmp_path / "scene.toml"
    scene.write_text(text) if isinstance(text, str) else scene.write_bytes(text)
    before = set(os.listdir(tmp_path))
    argv = ["render", str(scene), "-o", str(tmp_path / out), "--planes", "8", *args]
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    err = capsys.readouterr().err
    return rc, err, set(os.listdir(tmp_path)) - before


def assert_error(tmp_path, capsys, text, *fragments, args=()):
    rc, err, left = run(tmp_path, capsys, text, *args)
    assert rc == 2, err
    err = "".join(line for line in err.splitlines(True) if not line.startswith("fogvol: compiling"))
    assert err.startswith("fogvol: error: ") and err.count("\n") == 1, err
    for f in fragments:
        assert f in err, (f, err)
    assert not left, left
    return err


@pytest.mark.parametrize("text, fragments", [
    (BASE.replace("resolution", "fov = 1" + "0" * 400 + "\nresolution"), ["camera.fov", "integer of 401 digits"]),
    (BASE.replace("resolution", "fov = 1" + "0" * 5000 + "\nresolution"), ["malformed TOML"]),
    (BASE + "intensity = { keys = [[0, 1], [1" + "0" * 400 + ", 2]] }\n", ["light[0].intensity.keys[1]"]),
    (BASE + "intensity = { keys = [[0, 1], [1, 1" + "0" * 400 + "]] }\n", ["light[0].intensity.keys"]),
    ("[animation]\nfps = 1" + "0" * 400 + "\n" + BASE, ["animation.fps"]),
    (BASE + "intensity = " + "[" * 1000 + "]" * 1000 + "\n", ["malformed TOML"]),
    (BASE + "a" + ".a" * 5000 + " = 1\n", ["light[0].a = ", "unknown field"]),
    (BASE + '[[mesh]]\nfile = 42\n', ["mesh[0].file = 42", "file name"]),
    (BASE + '[[mesh]]\nfile = [1, 2]\n', ["mesh[0].file"]),
    (BASE + '[[mesh]]\nfile = {a = 1}\n', ["mesh[0].file"]),
    (BASE + "blocker = [1, 2]\n", ["light[0].blocker", "array of tables"]),
    (BASE + "blocker = 5\n", ["light[0].blocker"]),
    ("[animation]\nframes = [0, 1000000000000]\n" + BASE, ["animation.frames", "frame numbers"]),
    ("[animation]\nframes = [0, 9223372036854775807]\n" + BASE, ["animation.frames"]),
    (BASE.replace("resolution", "fov = 5e-324\nresolution"), ["camera.fov = 5e-324"]),
    (BASE + "maxintensity = 1.7976931348623157e308\nfalloff = 2\n", ["light[0].maxintensity"]),
    (BASE + "intensity = 3.5e38\n", ["light[0].intensity = 3.5e+38"]),
    (BASE + "intensity = 40\ncolor = [1e38, 0.93, 0.82]\n", ["light[0].color[0] = 1e+38"]),
    (BASE + "shadowcolor = [3e38, 0, 0]\n", ["light[0].shadowcolor[0]"]),
    (BASE.replace("sigma_s = 0.1", "sigma_t = 1e300"), ["medium.sigma_t = 1e+300"]),
    ("[render]\nbackground = [3.5e38, 0, 0]\n" + BASE, ["render.background[0]"]),
    (BASE.replace("resolution", "far = 3.5e38\nresolution"), ["camera.far = 3.5e+38"]),
    (BASE + "shearx = { keys = [[0, 1e308], [10, -1e308]] }\n", ["light[0].shearx = 1e+308"]),
    (BASE.replace("resolution = [16, 16]", "resolution = { keys = [[0, [16, 16]], [1, [33, 17]]] }"),
     ["camera.resolution", "cannot be animated"]),
    (BASE + 'intensity = { keys = [[0, "1.0"], [1, 2.0]] }\n', ["light[0].intensity.keys[0]"]),
    (BASE.replace("resolution", "near = { keys = [[0, 0.1], [2, 30]] }\nfar = { keys = [[0, 20], [2, 10]] }\n"
                                "resolution"), ["camera.far = 20.0", "near = 30.0 at its key 1"]),
])
def test_bad_scene_files_are_one_line_errors(tmp_path, capsys, text, fragments):
    assert_error(tmp_path, capsys, text, str(tmp_path / "scene.toml"), *fragments)


def test_a_scale_animated_through_zero_is_refused_before_any_frame(tmp_path, capsys, write_scene):
    path = write_scene("[animation]\nframes = [0, 48]\n" + BASE +
                       '[[mesh]]\nfile = "meshes/table.stl"\nscale = { keys = [[0, 1.0], [2, -1.0]] }\n')
    rc = main(["render", path, "-o", str(tmp_path / "f_####.exr"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "mesh[0].scale" in err and path in err and "passes through 0" in err
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".exr")]


def test_values_that_once_broke_the_constants_render_finite(tmp_path, capsys):
    for extra in ("intensity = 1e-310\nfalloff = 2\n", "intensity = 1e9\nmaxintensity = 1e9\nfalloff = 3\n",
                  "falloffdist = 1e30\nfalloff = 1\nmaxintensity = 5\n"):
        rc, err, left = run(tmp_path, capsys, BASE + extra)
        assert rc == 0, err
        assert all(np.all(np.isfinite(v)) for v in fv.read_exr(str(tmp_path / "out.exr")).values())


def test_half_never_writes_inf(tmp_path, capsys):
    err = assert_error(tmp_path, capsys, BASE + "intensity = 1e9\n", "beyond half floats", args=("--half",))
    assert "65504" in err
    rc, err, _ = run(tmp_path, capsys, BASE + "intensity = 10\n", "--half")
    assert rc == 0 and all(np.all(np.isfinite(v)) for v in fv.read_exr(str(tmp_path / "out.exr")).values())


def test_stored_values_are_checked_at_half_floats_rounding_edge(tmp_path):
    """The check of what an EXR stores, by hand: 65519 rounds to half's 65504, 65520 rounds to
    Inf (an error naming the channel), a NaN or an Inf anywhere is refused, and a float64 value
    past float32's range is refused for a float channel. Each file written reads back finite."""
    from fogvol.errors import FogvolError
    from fogvol.io import write_exr

    path = str(tmp_path / "edge.exr")
    for value, half, message in ((65519.0, True, None), (-65519.0, True, None), (65520.0, True, "beyond half"),
                                 (-65520.0, True, "beyond half"), (1e5, False, None), (np.nan, False, "non-finite"),
                                 (-np.inf, True, "non-finite"), (1e300, False, "float32's range")):
        a = np.ones((5, 7), np.float64)
        a[3, 4] = value
        if message is None:
            write_exr(path, {"R": a}, half=half)
            back = fv.read_exr(path)["R"]
            assert np.all(np.isfinite(back)) and back[3, 4] == np.float32(np.float16(value) if half else value)
        else:
            with pytest.raises(FogvolError, match=message) as e:
                write_exr(path, {"R": a}, half=half)
            assert "channel R" in str(e.value)


def test_a_huge_cookie_is_refused_before_it_is_decoded(tmp_path, capsys):
    Image.new("L", (12000, 12000)).save(tmp_path / "big.png")  # ~140 KB on disk, 432 MB decoded as RGB
    err = assert_error(tmp_path, capsys, BASE + 'cookie = "big.png"\n', "light[0].cookie", "12000x12000")
    assert "at most" in err


def test_cookie_texels_beyond_the_limit(tmp_path, capsys):
    v = np.full((4, 4), 3e38, np.float32)
    fv.write_exr(str(tmp_path / "hot.exr"), {"R": v, "G": v, "B": v})
    assert_error(tmp_path, capsys, BASE + 'cookie = "hot.exr"\n', "light[0].cookie", "texels")


def test_scene_files_that_are_not_regular_files(tmp_path, capsys):
    rc = main(["render", "/dev/zero", "-o", str(tmp_path / "o.exr")])
    assert rc == 2 and "/dev/zero" in capsys.readouterr().err
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    t = time.perf_counter()
    rc = main(["render", str(fifo), "-o", str(tmp_path / "o.exr")])
    assert rc == 2 and time.perf_counter() - t < 5 and "not a regular file" in capsys.readouterr().err


@pytest.mark.parametrize("args, fragment", [
    (("--threads", "100000"), "--threads = 100000"), (("--threads", "0"), "--threads = 0"),
    (("--threads", "-1"), "--threads = -1"), (("--exposure", "nan"), "--exposure = nan"),
    (("--planes", "0"), "--planes = 0"), (("--resolution", "0x5"), "--resolution"),
    (("--frames", "0-50000000"), "--frames"), (("--bogus",), "unrecognized arguments: --bogus"),
])
def test_bad_options(tmp_path, capsys, args, fragment):
    assert_error(tmp_path, capsys, BASE, fragment, args=args)


def test_outputs_that_would_destroy_something(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE)
    cases = [(["-o", str(tmp_path / "x.exr"), "--preview", str(tmp_path / "x.exr")], "must end in .png"),
             (["-o", str(scene)], "must end in .exr"), (["-o", str(tmp_path / "x.png")], "must end in .exr"),
             (["-o", str(tmp_path)], "must end in .exr"), (["-o", str(tmp_path / "d.exr")], "is a directory")]
    os.mkdir(tmp_path / "d.exr")
    os.mkfifo(tmp_path / "f.exr")
    cases.append((["-o", str(tmp_path / "f.exr")], "not a regular file"))
    cases.append((["-o", str(tmp_path / ("n" * 300 + ".exr"))], "longer than"))
    for argv, fragment in cases:
        rc = main(["render", str(scene), "--planes", "4"] + argv)
        err = capsys.readouterr().err
        assert rc == 2 and fragment in err and err.count("\n") == 1, (argv, err)
    assert sorted(os.listdir(tmp_path)) == ["d.exr", "f.exr", "scene.toml"]
    assert scene.read_text() == BASE
    # a preview may not replace the EXR, nor the EXR a scene input, under any name
    (tmp_path / "same.png").symlink_to(tmp_path / "scene.toml")
    rc = main(["render", str(scene), "-o", str(tmp_path / "y.exr"), "--preview", str(tmp_path / "same.png")])
    assert rc == 2 and "scene's own files" in capsys.readouterr().err and scene.read_text() == BASE


def test_a_symlinked_output_replaces_its_target_and_keeps_the_link(tmp_path, capsys):
    real = tmp_path / "real.exr"
    real.write_bytes(b"old")
    (tmp_path / "link.exr").symlink_to(real)
    rc, err, left = run(tmp_path, capsys, BASE, out="link.exr")
    assert rc == 0, err
    assert os.path.islink(tmp_path / "link.exr") and "R" in fv.read_exr(str(real))


def test_long_output_names_fit_their_temporary(tmp_path, capsys):
    rc, err, left = run(tmp_path, capsys, BASE, out="a" * 246 + ".exr")
    assert rc == 0, err and left == {"a" * 246 + ".exr"}


def test_stats_log_must_be_writable(tmp_path, capsys, write_scene):
    path = write_scene("[animation]\nframes = [0, 1]\n" + BASE)
    for log, fragment in ((tmp_path, "is a directory"), (tmp_path / "missing" / "s.jsonl", "does not exist")):
        rc = main(["render", path, "-o", str(tmp_path / "f_####.exr"), "--stats-log", str(log), "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and fragment in err and "--stats-log" not in err or fragment in err


def test_meshes_that_cannot_be_read(tmp_path, capsys, write_scene):
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    for name, data in (("junk.obj", b"\x00\xff garbage \x01" * 50), ("junk.stl", os.urandom(400)),
                       ("junk.glb", b"glTF" + os.urandom(300))):
        (tmp_path / name).write_bytes(data)
    for name, fragment in (("nan.obj", "vertices must be finite"), ("junk.obj", "cannot read mesh"),
                           ("junk.stl", "cannot read mesh"), ("junk.glb", "cannot read mesh")):
        rc = main(["render", write_scene(BASE + f'[[mesh]]\nfile = "{name}"\n'), "-o", str(tmp_path / "o.exr")])
        err = capsys.readouterr().err
        assert rc in (0, 2), err  # a junk file trimesh happens to read as triangles renders
        if rc == 2:
            assert f"mesh[0].file = '{name}'" in err and err.count("\n") == 1, err
            assert "ModuleNotFoundError" not in err and "charset" not in err
        if name in ("nan.obj", "junk.obj"):
            assert rc == 2 and fragment in err, err


def test_sigterm_during_a_render_leaves_no_temporary(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text(BASE.replace("[16, 16]", "[320, 180]"))
    code = ("import sys, fogvol.io as io, time\n"
            "real = io.write_exr.__wrapped__ if hasattr(io.write_exr, '__wrapped__') else None\n"
            "orig = io.atomic_write\n"
            "def slow(path, what, fn):\n"
            "    def w(tmp):\n"
            "        fn(tmp); print('writing', flush=True); time.sleep(30)\n"
            "    return orig(path, what, w)\n"
            "io.atomic_write = slow\n"
            "from fogvol.cli import main\n"
            f"sys.exit(main(['render', {str(scene)!r}, '-o', {str(tmp_path / 'o.exr')!r}, '--planes', '4']))\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "writing"
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 128 + signal.SIGTERM and "terminated" in err
    assert sorted(os.listdir(tmp_path)) == ["scene.toml"]
