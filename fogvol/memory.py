"""What a frame will need, checked before anything is allocated: a scene too large for this
machine is a one-line error that says the limit, not a process that swaps or is killed."""

from __future__ import annotations

import os

from .errors import FogvolError

# bytes per pixel: the device's layers, g-buffer and beauty (72), the host's copies of the six
# layers (48) and an EXR's float32 channels (48), rounded up for the writer's buffers
BYTES_PER_PIXEL = 200
BYTES_PER_TEXEL = 8  # a shadow map's depth and its footprint bounds
BYTES_PER_TRIANGLE = 120  # vertices, faces and the ray queries' BVH
FRACTION = 0.8  # of the memory this process may take


def available(device) -> int | None:
    """Bytes this process may still take on ``device`` (None: unknown); the environment variable
    FOGVOL_MAX_MEMORY (bytes) caps it, for a shared machine."""
    cap = os.environ.get("FOGVOL_MAX_MEMORY")
    limits = [int(float(cap))] if cap and cap.replace(".", "", 1).replace("e", "", 1).isdigit() else []
    if getattr(device, "is_cuda", False):
        free = getattr(device, "free_memory", None)
        return min([int(free)] + limits) if free else (min(limits) if limits else None)
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
    except OSError:
        pass
    try:
        import resource

        for which in (resource.RLIMIT_AS, resource.RLIMIT_DATA):
            soft = resource.getrlimit(which)[0]
            if soft != resource.RLIM_INFINITY:
                limits.append(soft - _used())
    except (ImportError, OSError, ValueError):
        pass
    return min(limits) if limits else None


def _used() -> int:
    """This process's virtual size now (what an address-space limit counts)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return 0


def needed(scene, shadows: bool) -> int:
    cam = scene.camera
    total = cam.width * cam.height * BYTES_PER_PIXEL
    if shadows:
        for light in scene.lights:
            if light.shadow.enabled:
                total += (6 if light.type == "omni" else 1) * light.shadow.resolution ** 2 * BYTES_PER_TEXEL
    return total


def check(scene, device, triangles: int = 0):
    """Raise a FogvolError when the frame needs more than this process may take."""
    want = needed(scene, triangles > 0) + triangles * BYTES_PER_TRIANGLE
    have = available(device)
    if have is not None and want > FRACTION * have:
        cam = scene.camera
        raise FogvolError(f"a {cam.width}x{cam.height} frame of this scene needs about {want / 2**30:.2f} GiB, more "
                          f"than the {FRACTION * have / 2**30:.2f} GiB it may take here: lower the resolution or the "
                          f"shadow maps' resolution", file=scene.path)
