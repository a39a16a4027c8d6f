"""Keyframes, resumable sequences, and frames rendered through a local Dask cluster."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import fogvol as fv
from fogvol.animation import Track
from fogvol.errors import FogvolError
from fogvol.io import exr_is_complete, read_exr
from fogvol.sequence import FrameOptions, frame_path, parse_frames, render_sequence
from conftest import ROOT, scene_path
from test_scene import BASE

SWEEP = scene_path("sun_sweep")
OPTS = FrameOptions(planes=16, resolution=(48, 27))


def test_tracks_by_hand():
    lin = Track(np.array([0.0, 2.0]), np.array([1.0, 5.0]), "linear")
    assert lin.at(-1) == 1.0 and lin.at(0.5) == 2.0 and lin.at(3) == 5.0
    smooth = Track(np.array([0.0, 2.0]), np.array([1.0, 5.0]), "smooth")
    assert smooth.at(1.0) == 3.0 and smooth.at(0.5) == pytest.approx(1.0 + 4 * 0.15625)
    hold = Track(np.array([0.0, 1.0, 2.0]), np.array([1.0, 2.0, 3.0]), "hold")
    assert hold.at(0.99) == 1.0 and hold.at(1.5) == 2.0
    vec = Track(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [2.0, 4.0]]), "linear", vector=True)
    assert vec.at(0.25) == (0.5, 1.0)


def test_animated_scene_file(write_scene):
    text = BASE.replace('aim = [0.0, 0.0, 0.0]\n', 'aim = [0.0, 0.0, 0.0]\n'
                        'intensity = { keys = [[0, 1.0], [1, 3.0]] }\n'
                        'noiseoffset = { keys = [[0, [0, 0, 0]], [2, [1, 2, 3]]], interp = "smooth" }\n')
    text = text.replace("[medium]\nsigma_s = 0.1", "[medium]\nsigma_s = { keys = [[0, 0.1], [1, 0.3]], interp = \"hold\" }")
    text += "\n[animation]\nfps = 10\nframes = [0, 20]\n"
    sc = fv.load_scene(write_scene(text))
    assert sc.animated and list(sc.animation.frames) == list(range(21))
    s5 = sc.frame(5)  # t = 0.5 s
    assert s5.lights[0].intensity == pytest.approx(2.0)
    assert s5.lights[0].noiseoffset == pytest.approx((0.15625, 0.3125, 0.46875))  # smooth: u = 0.25
    assert s5.medium.sigma_s == pytest.approx(0.1) and sc.frame(10).medium.sigma_s == pytest.approx(0.3)
    assert sc.frame(20).lights[0].intensity == pytest.approx(3.0)


@pytest.mark.parametrize("snippet,fragment", [
    ("intensity = { keys = [[0, 1.0], [0, 2.0]] }", "key times must increase"),
    ("intensity = { keys = [[0, 1.0], [1, -2.0]] }", "light[0].intensity.keys[1] = -2.0"),
    ("intensity = { keys = [[0, 1.0]], interp = 'cubic' }", "light[0].intensity.interp = 'cubic'"),
    ("intensity = { keys = [[0, 1.0], [1, nan]] }", "finite"),
])
def test_bad_tracks(write_scene, snippet, fragment):
    with pytest.raises(FogvolError) as info:
        fv.load_scene(write_scene(BASE + snippet + "\n"))
    assert fragment in str(info.value)


def test_frame_names_and_ranges():
    assert frame_path("out/shaft_####.exr", 7) == "out/shaft_0007.exr"
    assert frame_path("out/a.exr", 12) == "out/a_0012.exr"
    sc = fv.load_scene(SWEEP)
    assert parse_frames(None, sc) == list(range(240))
    assert parse_frames("3-5,9", sc) == [3, 4, 5, 9]
    with pytest.raises(FogvolError):
        parse_frames("5-2", sc)


def frames_of(directory, n):
    out = []
    for i in range(n):
        ch = read_exr(os.path.join(directory, f"f_{i:04d}.exr"))
        out.append(np.stack([ch["R"], ch["G"], ch["B"], ch["fog.R"], ch["depth.Z"]], -1))
    return out


def test_local_cluster_frames_equal_single_process_frames(tmp_path):
    a, b = tmp_path / "single", tmp_path / "cluster"
    a.mkdir()
    b.mkdir()
    frames = list(range(4))
    here = render_sequence(SWEEP, frames, str(a / "f_####.exr"), OPTS, workers=1, progress=False)
    res = render_sequence(SWEEP, frames, str(b / "f_####.exr"), OPTS, workers=2, progress=False,
                          stats_log=str(b / "stats.jsonl"))
    assert [r.frame for r in res] == frames and len({r.worker for r in res}) >= 1
    # the stats line's fragments: summed on the device in this process, from the host's layer there
    assert [r.fragments for r in here] == [r.fragments for r in res] and min(r.fragments for r in res) > 0
    for x, y in zip(frames_of(a, 4), frames_of(b, 4)):
        assert np.array_equal(x, y)
    lines = (b / "stats.jsonl").read_text().splitlines()
    assert [int(__import__("json").loads(l)["frame"]) for l in lines] == frames  # logged in frame order
    # the frames differ: the sun moves
    fa = frames_of(a, 4)
    assert not np.array_equal(fa[0], fa[3])


def test_killed_run_resumes_without_corrupt_or_missing_frames(tmp_path):
    out = tmp_path / "f_####.exr"
    n = 8
    cmd = [sys.executable, "-m", "fogvol", "render", SWEEP, "--frames", f"0-{n - 1}", "-o", str(out),
           "--resolution", "48x27", "--planes", "16", "--workers", "1", "--quiet"]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        done = [i for i in range(n) if os.path.exists(frame_path(str(out), i))]
        if len(done) >= 3:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    done = [i for i in range(n) if os.path.exists(frame_path(str(out), i))]
    assert 0 < len(done) < n, done
    for i in done:  # whatever has the final name is complete
        assert exr_is_complete(frame_path(str(out), i))
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"{n - len(done)} rendered, {len(done)} already complete" in r.stdout
    for i in range(n):
        assert exr_is_complete(frame_path(str(out), i))
    assert not [f for f in os.listdir(tmp_path) if ".tmp" in f]
    # the resumed frames are the frames a clean run makes
    clean = tmp_path / "clean"
    clean.mkdir()
    render_sequence(SWEEP, list(range(n)), str(clean / "f_####.exr"), OPTS, workers=1, progress=False)
    for x, y in zip(frames_of(tmp_path, n), frames_of(clean, n)):
        assert np.array_equal(x, y)


def test_preview_video_and_file_modes(tmp_path):
    import stat

    from conftest import run_cli

    out = tmp_path / "v_##.exr"
    r = run_cli("render", SWEEP, "--frames", "0-3", "-o", str(out), "--resolution", "32x18", "--planes", "8",
                "--workers", "1", "--quiet", "--preview-video", str(tmp_path / "v.mp4"))
    assert r.returncode == 0, r.stderr
    video = (tmp_path / "v.mp4").read_bytes()
    assert len(video) > 100 and video[4:8] == b"ftyp"  # an MP4 container
    mask = os.umask(0)
    os.umask(mask)
    for f in (frame_path(str(out), 0), tmp_path / "v.mp4"):  # the usual mode, not mkstemp's private one
        assert stat.S_IMODE(os.stat(f).st_mode) == 0o666 & ~mask
