"""A preview video of a sequence's PNG previews, encoded by ffmpeg."""

from __future__ import annotations

import os

from ..errors import FogvolError


def _ffmpeg() -> str:
    import shutil

    exe = shutil.which("ffmpeg")
    if exe is None:
        try:
            import imageio_ffmpeg

            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except ImportError:
            raise FogvolError("a preview video needs ffmpeg: install it, or pip install imageio-ffmpeg",
                              field="--preview-video") from None
    return exe


def preview_video(frames_png: list, out: str, fps: float):
    """Encode PNG previews into a video with ffmpeg (on PATH or from the imageio-ffmpeg package)."""
    import subprocess
    import tempfile

    from ..io import atomic_write

    exe = _ffmpeg()
    with tempfile.TemporaryDirectory() as tmp:
        for i, p in enumerate(frames_png):
            os.symlink(os.path.abspath(p), os.path.join(tmp, f"f{i:06d}.png"))

        def write(tmp_out):
            r = subprocess.run([exe, "-y", "-loglevel", "error", "-framerate", f"{fps:g}", "-i",
                                os.path.join(tmp, "f%06d.png"), "-pix_fmt", "yuv420p", "-vf",
                                "pad=ceil(iw/2)*2:ceil(ih/2)*2", tmp_out], capture_output=True, text=True)
            if r.returncode != 0:
                raise FogvolError(f"ffmpeg failed: {r.stderr.strip().splitlines()[-1] if r.stderr else r.returncode}",
                                  file=out)

        atomic_write(out, "preview video", write)
