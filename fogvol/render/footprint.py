"""Lights' footprints (fogvol.planes.footprint) made by one float64 kernel on the host's CPU.

fogvol.planes.footprint is the reference: it finds the vertices of the light's volume clipped
by the view frustum with NumPy, about 20 calls on arrays of 220 triples of planes, which is most
of a moving light's placement (0.3 ms a frame). The kernel walks the same triples in one thread
per light with the same formulas (Cramer's rule, the same tolerances), so a frame's placement
costs one launch; tests/test_reference.py holds it to the reference's rectangles and depths."""

from __future__ import annotations

import warp as wp

from .. import planes as PL
from ..kcache import load

_F = wp.float64


@wp.func
def _row(h: wp.array3d(dtype=wp.float64), light: int, i: int):
    return wp.vec3d(h[light, i, 0], h[light, i, 1], h[light, i, 2])


@wp.kernel
def _footprints(h: wp.array3d(dtype=wp.float64), tx: wp.float64, ty: wp.float64, width: wp.float64,
                height: wp.float64, out: wp.array2d(dtype=wp.float64)):
    # out[light] = (vertices, depth min, depth max, px min, px max, py min, py max)
    light = wp.tid()
    n = h.shape[1]
    big = _F(1.0e308)
    count = _F(0.0)
    zmin = big
    zmax = -big
    xmin = big
    xmax = -big
    ymin = big
    ymax = -big
    for i in range(n):
        ni = _row(h, light, i)
        for j in range(i + 1, n):
            nj = _row(h, light, j)
            for k in range(j + 1, n):
                nk = _row(h, light, k)
                cjk = wp.cross(nj, nk)
                det = wp.dot(ni, cjk)
                if wp.abs(det) > _F(1.0e-12):
                    p = -(h[light, i, 3] * cjk + h[light, j, 3] * wp.cross(nk, ni)
                          + h[light, k, 3] * wp.cross(ni, nj)) / det
                    tol = _F(1.0e-9) * (_F(1.0) + wp.max(wp.max(wp.abs(p[0]), wp.abs(p[1])), wp.abs(p[2])))
                    inside = bool(True)
                    for m in range(n):
                        if wp.dot(_row(h, light, m), p) + h[light, m, 3] > tol:
                            inside = False
                    if inside:
                        depth = -p[2]
                        d = wp.max(depth, _F(1.0e-300))
                        px = (p[0] / d / tx + _F(1.0)) * _F(0.5) * width
                        py = (_F(1.0) - p[1] / d / ty) * _F(0.5) * height
                        count += _F(1.0)
                        zmin = wp.min(zmin, depth)
                        zmax = wp.max(zmax, depth)
                        xmin = wp.min(xmin, px)
                        xmax = wp.max(xmax, px)
                        ymin = wp.min(ymin, py)
                        ymax = wp.max(ymax, py)
    out[light, 0] = count
    out[light, 1] = zmin
    out[light, 2] = zmax
    out[light, 3] = xmin
    out[light, 4] = xmax
    out[light, 5] = ymin
    out[light, 6] = ymax


class Footprints:
    """PL.footprint of each of a frame's lights from one launch on the CPU, its buffers and
    recorded launch kept for the light count and camera of the last call (a Renderer owns one:
    the buffers are not shared between threads)."""

    def __init__(self):
        self._kept = None  # (key, h, the numpy view of h, out's numpy view, the recorded launch)
        self.compile_seconds = 0.0  # spent compiling the kernel in the last call (once per machine)

    def _launch(self, n: int, cam):
        ty = cam.tan_half_fov
        tx = ty * cam.width / cam.height
        key = (n, tx, ty, cam.width, cam.height)
        if self._kept is None or self._kept[0] != key:
            self.compile_seconds = load(_footprints, wp.get_device("cpu"), None, "the lights' footprints")
            h = wp.empty((n, 12, 4), dtype=wp.float64, device="cpu")
            out = wp.empty((n, 7), dtype=wp.float64, device="cpu")
            cmd = wp.launch(_footprints, dim=n, inputs=[h, tx, ty, float(cam.width), float(cam.height), out],
                            device="cpu", record_cmd=True)
            self._kept = (key, h, h.numpy(), out.numpy(), cmd)  # (a CPU array's numpy() is a view)
        return self._kept[2:]

    def __call__(self, lights: list, cam) -> list:
        self.compile_seconds = 0.0
        if not lights:
            return []
        h, out, cmd = self._launch(len(lights), cam)
        hs = [PL.halfspaces_in_camera(light, cam) for light in lights]
        h[:, :6] = hs
        h[:, 6:] = PL.camera_halfspaces(cam)
        cmd.launch()
        return [PL.footprint_of(x, cam, *row[1:]) if row[0] else PL.LightFootprint(x, 0.0, 0.0, (0, 0, 0, 0), False)
                for x, row in zip(hs, out.tolist())]
