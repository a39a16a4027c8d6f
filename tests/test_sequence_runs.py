"""Sequences as users run them: the default workers, which frames a rerun keeps, the stats log,
previews, two runs into one folder, and half floats that never hold Inf."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from fogvol.io import exr_header, exr_is_complete, png_text, read_exr
from fogvol.sequence import FrameOptions, default_workers, frame_path, render_sequence
from conftest import ROOT, SCENES, run_cli, scene_path

SWEEP = scene_path("sun_sweep")
OPTS = FrameOptions(planes=16, resolution=(48, 27))
CLI = ["--resolution", "48x27", "--planes", "16", "--quiet"]


def cores():
    return len(os.sched_getaffinity(0))


def test_default_workers_one_process_per_core_on_a_cpu():
    assert default_workers("cpu", 100) == cores()
    assert default_workers("cpu", 1) == 1  # one frame: no cluster to start
    assert default_workers("cuda:0", 100) == 1  # one GPU: one renderer, in this process


def _workers_in_a_pool(_):
    return default_workers("cpu", 100)


def test_a_pool_worker_renders_in_process():
    # a multiprocessing pool's workers are daemonic and may not start a cluster's processes
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.map(_workers_in_a_pool, [0]) == [1]


@pytest.mark.skipif(cores() < 2, reason="a default cluster needs two cores")
def test_the_default_renders_on_a_local_cluster_without_a_dashboard(tmp_path):
    res = render_sequence(SWEEP, [0, 1, 2], str(tmp_path / "f_####.exr"), OPTS, progress=False)
    assert all(r.worker.startswith("tcp://") for r in res), [r.worker for r in res]
    from fogvol.sequence.cluster import _local_cluster

    cluster, client = _local_cluster(1)
    try:
        ports = [s.getsockname()[1] for s in cluster.scheduler.http_server._sockets.values()]
        assert 8787 not in ports and cluster.scheduler.http_application.applications == []
    finally:
        client.close()
        cluster.close()


def _copy_sweep(tmp_path):
    for d in ("meshes", "textures"):
        if os.path.isdir(os.path.join(SCENES, d)):
            shutil.copytree(os.path.join(SCENES, d), tmp_path / d)
    dst = tmp_path / "sweep.toml"
    shutil.copy(SWEEP, dst)
    return str(dst)


def _corrupt_pixels(path):
    # the pixels are the file's tail: a header-only read still succeeds, a pixel read fails
    size = os.path.getsize(path)
    with open(path, "r+b") as fh:
        fh.seek(size - 64)
        fh.write(b"\xff" * 64)


def test_a_rerun_redoes_frames_made_otherwise_and_keeps_matching_ones_by_their_headers(tmp_path):
    scene = _copy_sweep(tmp_path)
    pattern = str(tmp_path / "out" / "f_####.exr")
    os.mkdir(tmp_path / "out")
    render_sequence(scene, [0, 1, 2], pattern, OPTS, workers=1, progress=False)
    render_sequence(scene, [0], pattern, OPTS.replace(planes=8), workers=1, progress=False)  # frame 0 otherwise
    assert exr_header(frame_path(pattern, 0))["fogvol_planes"] == 8
    _corrupt_pixels(frame_path(pattern, 1))
    res = render_sequence(scene, [0, 1, 2], pattern, OPTS, workers=1, progress=False)
    assert [r.skipped for r in res] == [False, True, True]  # frame 1 kept without reading its pixels
    assert exr_header(frame_path(pattern, 0))["fogvol_planes"] == 16
    # the scene file's bytes are part of every frame's key: an edit redoes them all
    with open(scene, "a") as fh:
        fh.write("\n# an edit\n")
    res = render_sequence(scene, [0, 1, 2], pattern, OPTS, workers=1, progress=False)
    assert not any(r.skipped for r in res)
    # and the slab rule
    res = render_sequence(scene, [0], pattern, OPTS.replace(exact_slabs=False), workers=1, progress=False)
    assert not any(r.skipped for r in res)
    # as do the layers written
    res = render_sequence(scene, [0, 1], pattern, OPTS.replace(layers=OPTS.layers[:2]), workers=1, progress=False)
    assert not any(r.skipped for r in res)
    assert sorted(read_exr(frame_path(pattern, 0))) == ["B", "G", "R", "fog.B", "fog.G", "fog.R"]


def test_one_log_line_per_frame_after_a_kill_and_a_rerun(tmp_path):
    out = tmp_path / "f_####.exr"
    n = 8
    cmd = [sys.executable, "-m", "fogvol", "render", SWEEP, "--frames", f"0-{n - 1}", "-o", str(out), "--workers",
           "1", *CLI]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import time

    deadline = time.time() + 120
    while time.time() < deadline and sum(os.path.exists(frame_path(str(out), i)) for i in range(n)) < 3:
        time.sleep(0.05)
    p.kill()
    p.wait()
    for _ in range(2):  # a rerun, then one with nothing left to do
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    lines = (tmp_path / "f_stats.jsonl").read_text().splitlines()
    frames = [json.loads(line)["frame"] for line in lines]
    assert frames == list(range(n))


def test_two_runs_into_one_folder_both_complete(tmp_path):
    out = tmp_path / "f_####.exr"
    n = 6
    cmd = [sys.executable, "-m", "fogvol", "render", SWEEP, "--frames", f"0-{n - 1}", "-o", str(out), "--workers",
           "1", "--force", *CLI]
    runs = [subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    for p in runs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    clean = tmp_path / "clean"
    clean.mkdir()
    render_sequence(SWEEP, list(range(n)), str(clean / "f_####.exr"), OPTS, workers=1, progress=False)
    for i in range(n):
        assert exr_is_complete(frame_path(str(out), i))
        a, b = read_exr(frame_path(str(out), i)), read_exr(frame_path(str(clean / "f_####.exr"), i))
        assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not [f for f in os.listdir(tmp_path) if ".tmp" in f]
    assert len((tmp_path / "f_stats.jsonl").read_text().splitlines()) == n


def test_previews_one_png_per_frame_with_one_exposure(tmp_path):
    out, prev = tmp_path / "f_####.exr", tmp_path / "p_####.png"
    r = run_cli("render", SWEEP, "--frames", "0-3", "-o", str(out), "--preview", str(prev), "--workers", "1", *CLI)
    assert r.returncode == 0, r.stderr
    texts = [png_text(frame_path(str(prev), i)) for i in range(4)]
    assert all(t.get("fogvol_exposure") for t in texts)
    assert len({t["fogvol_exposure"] for t in texts}) == 1  # the sun sweeps: one exposure, no flicker
    assert {exr_header(frame_path(str(out), i))["fogvol_exposure"] for i in range(4)} == {texts[0]["fogvol_exposure"]}
    os.remove(frame_path(str(prev), 2))  # a missing preview redoes its frame only
    r = run_cli("render", SWEEP, "--frames", "0-3", "-o", str(out), "--preview", str(prev), "--workers", "1", *CLI)
    assert "1 rendered, 3 already complete" in r.stdout
    assert png_text(frame_path(str(prev), 2))["fogvol_exposure"] == texts[0]["fogvol_exposure"]


def test_half_never_writes_inf(tmp_path, write_scene):
    from test_scene import BASE

    bright = write_scene(BASE.replace("intensity = 5.0", "intensity = 1e9") if "intensity = 5.0" in BASE
                         else BASE.replace("[[light]]\n", "[[light]]\nintensity = 1e9\n", 1))
    for extra in (["--half"], ["--layers", "beauty:half"]):
        r = run_cli("render", bright, "-o", str(tmp_path / "b.exr"), "--resolution", "32x18", *extra)
        assert r.returncode == 2 and "beyond half floats' 65504" in r.stderr, r.stderr
        assert not os.path.exists(tmp_path / "b.exr")
    r = run_cli("render", bright, "-o", str(tmp_path / "b.exr"), "--resolution", "32x18", "--layers", "beauty,depth")
    assert r.returncode == 0, r.stderr
    assert sorted(read_exr(str(tmp_path / "b.exr"))) == ["B", "G", "R", "depth.Z"]


def test_layers_and_compression_are_checked():
    r = run_cli("render", SWEEP, "-o", "x.exr", "--layers", "beauty,glow")
    assert r.returncode == 2 and "unknown layer 'glow'" in r.stderr
    r = run_cli("render", SWEEP, "-o", "x.exr", "--compression", "lzw")
    assert r.returncode == 2 and "--compression" in r.stderr
