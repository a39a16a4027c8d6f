"""Light-shaft sequences: keyframed frames rendered to numbered EXRs, resumable, local or on Dask.

Every frame is an independent task, written to a temporary name and renamed, so an interrupted
run (Ctrl-C, a kill, a worker that dies) leaves only complete frames. Each EXR's header records
a key of what determines the frame (fogvol.sequence.frames.sequence_key: the scene's and its
files' bytes, the settings, the layers, fogvol's version, the frame number); a rerun reads the
headers only and renders the frames that are missing or whose key differs (``force``: all).

Frames render in this process (one frame after another, with a pool of writer threads encoding
and writing behind them: fogvol.sequence.output), on a local Dask cluster of single-threaded
worker processes, or on an existing cluster whose workers see the scene's files at the same
paths (fogvol.sequence.cluster). The stats log (fogvol.sequence.log) keeps one line per frame.
Previews share one exposure: ``FrameOptions.exposure``, the one recorded in the frames already
made, or the first rendered frame's.
"""

from .frames import (COMPRESSIONS, DEFAULT_COMPRESSION, DEFAULT_LAYERS, LAYERS, FrameOptions, FrameResult, Layer,
                     frame_key, frame_path, parse_frames, parse_layers, sequence_key)
from .run import default_workers, render_frame, render_sequence
from .video import preview_video

__all__ = ["COMPRESSIONS", "DEFAULT_COMPRESSION", "DEFAULT_LAYERS", "LAYERS", "FrameOptions", "FrameResult",
           "Layer", "default_workers", "frame_key", "frame_path", "parse_frames", "parse_layers", "preview_video",
           "render_frame", "render_sequence", "sequence_key"]
