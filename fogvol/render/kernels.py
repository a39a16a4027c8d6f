"""The frame's small kernels, one thread per pixel: primary rays (the depth buffer, normals and
albedo), a light's extent in depth (its planes' far end and each row's span, for the launch
policy), the sums of a chunked light and the final composite."""

from __future__ import annotations

import warp as wp

from .device import View, image_plane, light_interval


@wp.kernel(enable_backward=False, module="unique")
def add_partials(partial: wp.array3d(dtype=wp.vec3), row_chunks: wp.array(dtype=int), x0: int, y0: int,
                 fog: wp.array2d(dtype=wp.vec3)):
    # the chunks of a chunked light, summed in a fixed order (the image does not depend on timing)
    ty, tx = wp.tid()
    C = wp.vec3(0.0)
    for c in range(row_chunks[ty]):
        C = C + partial[c, ty, tx]
    fog[ty + y0, tx + x0] = fog[ty + y0, tx + x0] + C


@wp.kernel(enable_backward=False, module="unique")
def primary_rays(view: View, x0: int, y0: int, mesh: wp.uint64, has_mesh: int, face_albedo: wp.array(dtype=wp.vec3),
                 depth: wp.array2d(dtype=float), normal: wp.array2d(dtype=wp.vec3),
                 albedo: wp.array2d(dtype=wp.vec3)):
    ty_, tx_ = wp.tid()
    px = tx_ + x0
    py = ty_ + y0
    sxy = image_plane(view, px, py)
    sx = sxy[0]
    sy = sxy[1]
    d = view.fwd + sx * view.right + sy * view.up
    lr = wp.length(d)
    dn = d / lr
    s = view.far
    n = -dn
    alb = wp.vec3(0.0)
    if has_mesh != 0:
        o = view.cam_pos + d * view.near
        q = wp.mesh_query_ray(mesh, o, dn, (view.far - view.near) * lr)
        if q.result:
            s = view.near + q.t / lr
            n = q.normal
            if wp.length(n) < 0.5:
                n = -dn
            n = wp.normalize(n)
            if wp.dot(n, dn) > 0.0:
                n = -n  # two-sided: inside-out and open meshes shade from the side we see
            alb = face_albedo[q.face]
    depth[py, px] = s
    normal[py, px] = n
    albedo[py, px] = alb


@wp.func
def background_seen(view: View, px: int, py: int, d: float, background: wp.vec3, sigma_t: float):
    # the background lies beyond the far plane, seen through the fog where the depth buffer holds
    # the far plane; a black one adds nothing (skipping its exponential takes lantern_omni's
    # one-core composite from 5.8 to 3.7 ms)
    lit = background[0] != 0.0 or background[1] != 0.0 or background[2] != 0.0
    if lit and d >= view.far:
        sxy = image_plane(view, px, py)
        lr = wp.sqrt(sxy[0] * sxy[0] + sxy[1] * sxy[1] + 1.0)
        return background * wp.exp(-sigma_t * view.far * lr)
    return wp.vec3(0.0)


@wp.kernel(enable_backward=False, module="unique")
def composite(view: View, x0: int, y0: int, background: wp.vec3, sigma_t: float, fog: wp.array2d(dtype=wp.vec3),
              surf: wp.array2d(dtype=wp.vec3), depth: wp.array2d(dtype=float), beauty: wp.array2d(dtype=wp.vec3),
              partial: wp.array3d(dtype=wp.vec3), row_chunks: wp.array(dtype=int), rect: wp.vec4i):
    # ``partial``: the chunks of the frame's last light when it is chunked (else rect is empty),
    # summed here as add_partials would sum them, which saves that light a launch (a small light's
    # cost on a GPU is mostly fixed); rect = (x0, y0, width, height) of its footprint
    ty_, tx_ = wp.tid()
    px = tx_ + x0
    py = ty_ + y0
    f = fog[py, px]
    qx = px - rect[0]
    qy = py - rect[1]
    if qx >= 0 and qy >= 0 and qx < rect[2] and qy < rect[3]:
        C = wp.vec3(0.0)
        for k in range(row_chunks[qy]):
            C = C + partial[k, qy, qx]
        f = f + C
        fog[py, px] = f
    beauty[py, px] = f + surf[py, px] + background_seen(view, px, py, depth[py, px], background, sigma_t)


# The depth-range kernels: one thread per run of SPAN pixels of a row, reduced in the thread
# and added with one atomic each. One atomic per pixel onto one address would serialize in a
# GPU's L2, and a moving light's placement reads the result back inside its frame.
SPAN = wp.constant(32)


@wp.kernel(enable_backward=False, module="unique")
def rect_max(depth: wp.array2d(dtype=float), x0: int, y0: int, x1: int, slot: int, out: wp.array(dtype=float)):
    j, c = wp.tid()
    py = j + y0
    s = float(-1.0e30)
    for px in range(x0 + c * SPAN, wp.min(x0 + (c + 1) * SPAN, x1)):
        s = wp.max(s, depth[py, px])
    wp.atomic_max(out, slot, s)


@wp.kernel(enable_backward=False, module="unique")
def rect_extent(view: View, depth: wp.array2d(dtype=float), x0: int, y0: int, x1: int, slot: int,
                clips: wp.array(dtype=wp.vec4), at: int, rows: int, out: wp.array(dtype=float)):
    # rect_max, and per row of the scissor the view depths its pixels' planes can span: the
    # least near end out[at + row] and the greatest far end out[at + rows + row] of their rays
    # clipped to the light volume and to the surface (as the plane kernel clips them)
    j, c = wp.tid()
    py = j + y0
    b = 6 * slot
    s_max = float(-1.0e30)
    near = float(1.0e30)
    far = float(-1.0e30)
    for px in range(x0 + c * SPAN, wp.min(x0 + (c + 1) * SPAN, x1)):
        s = depth[py, px]
        s_max = wp.max(s_max, s)
        sxy = image_plane(view, px, py)
        v = wp.vec3(sxy[0], sxy[1], -1.0)
        iv = light_interval(v, view.near, view.far, clips[b], clips[b + 1], clips[b + 2], clips[b + 3],
                            clips[b + 4], clips[b + 5])
        hi = wp.min(iv[1], s)
        if iv[0] <= hi:
            near = wp.min(near, iv[0])
            far = wp.max(far, hi)
    wp.atomic_max(out, slot, s_max)
    if near <= far:
        wp.atomic_min(out, at + j, near)
        wp.atomic_max(out, at + rows + j, far)
