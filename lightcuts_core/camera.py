"""Pixel -> camera ray, stratified samples within a pixel and the pixel
filter that combines them.

Conventions (docs/ARCHITECTURE.md): the camera looks down its local -Z with
+Y up; ``camera_fov`` spans the larger image dimension; ``camera_shift`` is in
units of the larger dimension (Blender's shift_x/shift_y); pixel rows count
from the top.

A scene may instead carry its camera as a pair of matrices in Blender's
convention (``camera_view_matrix`` world -> view, ``camera_window_matrix``
view -> clip, as a 3D viewport's ``RegionView3D`` holds them): the rays are
then those of ``bpy_extras.view3d_utils.region_2d_to_vector_3d`` /
``region_2d_to_origin_3d`` through the pixel (``matrix_rays``). F12 renders
keep the fov/shift form above.

Panoramic cameras (``camera_type == "PANO"``, Cycles' panorama types as
Blender 5.0 names them in ``camera_panorama_type``): the pixel position
maps to film coordinates (u, v) in [0, 1]^2 over the whole image (u to the
right, v up, plus Blender's shift_x/shift_y), and (u, v) to a direction as
Cycles' kernel does (intern/cycles/kernel/camera/projection.h), in Cycles'
panorama frame (x forward, y to the left, z up; the mirror ball's: x right,
y backward, z up), turned into the camera's frame (-Z forward, +Y up):

- EQUIRECTANGULAR: the longitude lon_min + u (lon_max - lon_min) to the
  right of the view axis (Cycles' phi = (lon_min - lon_max) u - lon_min,
  towards the left), the latitude lat_min + v (lat_max - lat_min) above
  it; every pixel has a ray.
- FISHEYE_EQUIDISTANT: (a, b) = 2 (u, v) - 1, r = |(a, b)|, the angle from
  the view axis theta = r fov / 2; no ray where r > 1.
- FISHEYE_EQUISOLID: (a, b) = ((u - 1/2) sensor_w, (v - 1/2) sensor_h) mm,
  theta = 2 asin(r / (2 lens)); no ray where r > 2 lens sin(fov / 4).
- FISHEYE_LENS_POLYNOMIAL: (a, b) as the equisolid's, theta = -(k0 + k1 r
  + k2 r^2 + k3 r^3 + k4 r^4); no ray where |theta| > fov / 2.
- EQUIANGULAR_CUBEMAP_FACE: the direction (1, tan((1 - u) pi/2 - pi/4),
  tan(v pi/2 - pi/4)) (one face of Google's equi-angular cube map).
- CENTRAL_CYLINDRICAL: the direction (cos theta, sin theta, z) towards the
  cylinder of radius 1 about the vertical axis, theta = -(u_min + u (u_max -
  u_min)) (the angle to the right of the view axis), z = v_min + v (v_max -
  v_min) (Blender's height range over its radius).
- MIRRORBALL: the view of a mirror ball from far behind the camera: the
  ball's normal (a, -sqrt(1 - a^2 - b^2), b), (a, b) = 2 (u, v) - 1,
  reflects the incoming (0, -1, 0); no ray where a^2 + b^2 > 1.

Pixels without a ray (outside a fisheye's circle or the ball) get a zero
direction from ``generate_rays``; the renderer traces nothing for them
(Cycles' ray of length 0): black, no background, the data passes' miss
values, and alpha 1 (Cycles 5.0.1 writes nothing there, measured: alpha 1
with the film transparent or not). Rays start at the eye (clip_start along the ray, clip_end
- clip_start long: Cycles' panorama clipping, specular.camera_clip).
"""

from __future__ import annotations

import math

import numpy as np


def _uniform_rows(seed, shape: tuple, rows: tuple, skip: int = 0) -> np.ndarray:
    """Rows [q0, q1) of the uniform doubles np.random.default_rng(seed)
    .random(shape) would give after ``skip`` draws, without drawing the
    others: PCG64 draws one 64-bit word per double, so the row q0 starts at
    draw skip + q0 * prod(shape[1:]) (PCG64.advance jumps there). The same
    bits as the whole array's rows (tests/core/test_tile_order.py)."""
    q0, q1 = rows
    per_row = math.prod(shape[1:])
    bits = np.random.PCG64(seed)
    bits.advance(skip + q0 * per_row)
    return np.random.Generator(bits).random((q1 - q0,) + tuple(shape[1:]))


def sample_offsets(spp: int, seed: int = 0, pixel_count: int = 1, rows: tuple | None = None) -> np.ndarray:
    """Sub-pixel sample positions in [0,1)^2, (pixel_count, spp, 2) float64.

    spp == 1 samples the pixel centre (the mode used for exact comparisons).
    Otherwise a cols x rows grid of strata (cols = ceil(sqrt(spp))) with one
    jittered sample in each of the first spp strata. rows (q0, q1): only
    those pixels' (q1 - q0, spp, 2), the same values as the whole array's
    rows (a camera batch's, render.py: no array of the whole frame).
    """
    if spp < 1:
        raise ValueError(f"spp must be >= 1, got {spp}")
    rows = (0, pixel_count) if rows is None else rows
    if spp == 1:
        return np.full((rows[1] - rows[0], 1, 2), 0.5)
    cols = math.ceil(math.sqrt(spp))
    n_rows = math.ceil(spp / cols)
    k = np.arange(spp)
    stratum = np.stack([k % cols, k // cols], axis=-1).astype(np.float64)
    jitter = _uniform_rows(seed, (pixel_count, spp, 2), rows)
    return (stratum[None] + jitter) / np.array([cols, n_rows])


def filter_weights(offsets: np.ndarray, kind: str = "box", width: float = 1.0) -> np.ndarray:
    """Pixel filter weight of each sample, (..., spp) from offsets (..., spp, 2).

    box: equal weights; gaussian: exp(-r^2 / (2 sigma^2)) with sigma = width/2
    about the pixel centre (r in pixels)."""
    if kind == "box":
        return np.ones(offsets.shape[:-1])
    if kind == "gaussian":
        r2 = ((offsets - 0.5) ** 2).sum(-1)
        sigma = max(width, 1e-6) / 2
        return np.exp(-r2 / (2 * sigma * sigma))
    raise ValueError(f"unknown pixel filter {kind!r} (expected 'box' or 'gaussian')")


def _rotate(local, rot):
    """local (R,3) @ rot.T (rot (3,3)) as 3 column products: a BLAS gemm
    over R rows would wake OpenBLAS's threads, which then spin on the
    render's cores (~0.2 s of CPU per 640x480 frame)."""
    out = local[:, 0:1] * rot[:, 0]
    out += local[:, 1:2] * rot[:, 1]
    out += local[:, 2:3] * rot[:, 2]
    return out


PANORAMA_TYPES = ("EQUIRECTANGULAR", "FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID", "MIRRORBALL",
                  "FISHEYE_LENS_POLYNOMIAL", "EQUIANGULAR_CUBEMAP_FACE", "CENTRAL_CYLINDRICAL")


def panorama_directions(scene, px: np.ndarray, py: np.ndarray):
    """Directions of a panoramic camera (module docstring) through image
    positions (px, py) in pixels (x from the left edge, y down from the
    top edge), arrays (R,), in the camera's local frame (-Z forward, +Y
    up, +X right). Returns direction (R,3) float64 (unit; zero where the
    pixel has no ray) and valid (R,) bool."""
    w, h = scene.width, scene.height
    # film coordinates: Cycles' raster (y up from the bottom edge) over [0,1]^2, shifted
    u = np.asarray(px, np.float64) / w + float(scene.camera_shift[0])
    v = (h - np.asarray(py, np.float64)) / h + float(scene.camera_shift[1])
    kind = scene.camera_panorama_type
    valid = np.ones(u.shape, bool)
    if kind == "EQUIRECTANGULAR":
        lon0, lon1 = scene.camera_longitude_min, scene.camera_longitude_max
        lat0, lat1 = scene.camera_latitude_min, scene.camera_latitude_max
        phi = (lon0 - lon1) * u - lon0                     # phi = range.x u + range.y
        theta = (lat0 - lat1) * v - lat0 + 0.5 * math.pi   # theta = range.z v + range.w
        s = np.sin(theta)
        pano = (s * np.cos(phi), s * np.sin(phi), np.cos(theta))
    elif kind == "CENTRAL_CYLINDRICAL":
        theta = -(scene.camera_cylinder_u_min + u * (scene.camera_cylinder_u_max - scene.camera_cylinder_u_min))
        z = scene.camera_cylinder_v_min + v * (scene.camera_cylinder_v_max - scene.camera_cylinder_v_min)
        pano = np.stack([np.cos(theta), np.sin(theta), z])          # (cos theta, sin theta, z)
        pano /= np.linalg.norm(pano, axis=0)
    elif kind == "EQUIANGULAR_CUBEMAP_FACE":
        a = np.tan((1.0 - u) * (0.5 * math.pi) - 0.25 * math.pi)   # u' = tan((1 - u) pi/2 - pi/4)
        b = np.tan(v * (0.5 * math.pi) - 0.25 * math.pi)           # v' = tan(v pi/2 - pi/4)
        pano = np.stack([np.ones_like(a), a, b])                   # (1, u', v')
        pano /= np.linalg.norm(pano, axis=0)
    elif kind in ("FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID", "FISHEYE_LENS_POLYNOMIAL"):
        if kind == "FISHEYE_LENS_POLYNOMIAL":
            a, b = (u - 0.5) * scene.camera_sensor_width, (v - 0.5) * scene.camera_sensor_height
            r = np.hypot(a, b)
            k = [scene.camera_fisheye_polynomial_k0, scene.camera_fisheye_polynomial_k1,
                 scene.camera_fisheye_polynomial_k2, scene.camera_fisheye_polynomial_k3,
                 scene.camera_fisheye_polynomial_k4]
            theta = -(k[0] + r * (k[1] + r * (k[2] + r * (k[3] + r * k[4]))))   # -(k0 + k1 r + ... + k4 r^4)
            valid = np.abs(theta) <= 0.5 * scene.camera_fisheye_fov
        elif kind == "FISHEYE_EQUIDISTANT":
            a, b = 2.0 * u - 1.0, 2.0 * v - 1.0
            r = np.hypot(a, b)
            valid = r <= 1.0
            theta = r * (0.5 * scene.camera_fisheye_fov)                # theta = r fov / 2
        else:
            lens = float(scene.camera_fisheye_lens)
            a, b = (u - 0.5) * scene.camera_sensor_width, (v - 0.5) * scene.camera_sensor_height
            r = np.hypot(a, b)
            valid = r <= 2.0 * lens * math.sin(0.25 * scene.camera_fisheye_fov)   # r_max = 2 f sin(fov/4)
            theta = 2.0 * np.arcsin(np.minimum(r / (2.0 * lens), 1.0))      # r = 2 f sin(theta/2)
        phi = np.where(r > 0, np.arctan2(b, a), 0.5 * math.pi)     # (Cycles: acos(0) at r = 0)
        s = np.sin(theta)
        pano = (np.cos(theta), -np.cos(phi) * s, np.sin(phi) * s)
    elif kind == "MIRRORBALL":
        a, b = 2.0 * u - 1.0, 2.0 * v - 1.0
        rr = a * a + b * b
        valid = rr <= 1.0
        ny = -np.sqrt(np.maximum(1.0 - rr, 0.0))           # the ball's normal (a, ny, b)
        k = -2.0 * ny                                      # D = 2 dot(N, I) N - I, I = (0, -1, 0)
        ball = (k * a, k * ny + 1.0, k * b)
        # mirror-ball frame (x right, y backward, z up) -> camera: (x, z, y)
        local = np.stack([ball[0], ball[2], ball[1]], axis=-1)
        local[~valid] = 0.0
        return local, valid
    else:
        raise ValueError(f"camera_panorama_type: unknown {kind!r} (expected one of {PANORAMA_TYPES})")
    # panorama frame (x forward, y left, z up) -> camera (-Z forward, +Y up, +X right)
    local = np.stack([-pano[1], pano[2], -pano[0]], axis=-1)
    local[~valid] = 0.0
    return local, valid


def panorama_pixel_angle(scene) -> float:
    """The angle (radians) a pixel spans near the image centre of a
    panoramic camera, for the textures' footprint (render.pixel_footprint):
    equirectangular max(|lon range| / W, |lat range| / H), equidistant
    fov / min(W, H), equisolid (sensor / pixels) / lens, mirror ball 4 / min(W, H)."""
    w, h = scene.width, scene.height
    kind = scene.camera_panorama_type
    if kind == "EQUIRECTANGULAR":
        return max(abs(scene.camera_longitude_max - scene.camera_longitude_min) / w,
                   abs(scene.camera_latitude_max - scene.camera_latitude_min) / h)
    if kind == "FISHEYE_EQUIDISTANT":
        return scene.camera_fisheye_fov / min(w, h)
    if kind == "FISHEYE_EQUISOLID":
        return max(scene.camera_sensor_width / w, scene.camera_sensor_height / h) / scene.camera_fisheye_lens
    if kind == "FISHEYE_LENS_POLYNOMIAL":   # |dtheta/dr| at the centre = |k1|
        return max(scene.camera_sensor_width / w, scene.camera_sensor_height / h) * max(
            abs(scene.camera_fisheye_polynomial_k1), 1e-6)
    if kind == "EQUIANGULAR_CUBEMAP_FACE":
        return 0.5 * math.pi / min(w, h)
    if kind == "CENTRAL_CYLINDRICAL":
        return max(abs(scene.camera_cylinder_u_max - scene.camera_cylinder_u_min) / w,
                   abs(scene.camera_cylinder_v_max - scene.camera_cylinder_v_min) / h)
    return 4.0 / min(w, h)


def generate_rays(scene, px: np.ndarray, py: np.ndarray):
    """Rays through image positions (px, py) in pixels (x to the right from
    the left edge, y down from the top edge), arrays (R,).

    Returns origin (R,3) float32 and unit direction (R,3) float32 in world
    space; a panoramic camera's pixels without a ray get direction 0."""
    if getattr(scene, "camera_window_matrix", None) is not None:
        return matrix_rays(scene.camera_view_matrix, scene.camera_window_matrix, scene.width,
                           scene.height, px, py)
    if scene.camera_type == "PANO":
        m = np.asarray(scene.camera_to_world, np.float64)
        rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
        local, _ = panorama_directions(scene, px, py)
        direction = _rotate(local, rot)
        origin = np.broadcast_to(m[:3, 3], direction.shape)
        return np.ascontiguousarray(origin, np.float32), np.ascontiguousarray(direction, np.float32)
    w, h = scene.width, scene.height
    d = max(w, h)
    # Image plane coordinates in units of the larger dimension, shifted.
    sx = (px - 0.5 * w) / d + scene.camera_shift[0]
    sy = (0.5 * h - py) / d + scene.camera_shift[1]
    m = np.asarray(scene.camera_to_world, np.float64)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)  # drop scale
    eye = m[:3, 3]
    n = px.shape[0]
    if scene.camera_type == "PERSP":
        half = math.tan(0.5 * scene.camera_fov)
        local = np.stack([sx * 2 * half, sy * 2 * half, -np.ones(n)], axis=-1)
        direction = _rotate(local, rot)
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        origin = np.broadcast_to(eye, (n, 3))
    else:
        local = np.stack([sx * scene.camera_ortho_scale, sy * scene.camera_ortho_scale, np.zeros(n)], axis=-1)
        origin = eye + _rotate(local, rot)
        direction = np.broadcast_to(-rot[:, 2], (n, 3))
    return np.ascontiguousarray(origin, np.float32), np.ascontiguousarray(direction, np.float32)


def world_to_window(scene, position: np.ndarray):
    """Texture Coordinate's Window (Cycles' camera_world_to_ndc, z = 0):
    (P,3) world points -> (P,3) float32 (x, y) in [0, 1] over the frame
    (0, 0) its bottom-left corner, the inverse of ``generate_rays``: with
    (px, py) the point's projection in pixels (y down from the top edge),
    (px / w, 1 - py / h, 0). None for a panoramic camera (not projected
    here). Perspective: with l = R^T (P - eye) in camera axes (R the
    unscaled camera rotation), sx = l.x / (-l.z 2 tan(fov / 2)) and sy
    likewise; orthographic sx = l.x / ortho_scale; then px = (sx - shift.x)
    d + w / 2, py = h / 2 - (sy - shift.y) d, d = max(w, h). A viewport
    camera (view, window matrices): ((clip.x / clip.w + 1) / 2,
    (clip.y / clip.w + 1) / 2) of clip = window view P."""
    pos = np.asarray(position, np.float64)
    out = np.zeros((pos.shape[0], 3), np.float32)
    if getattr(scene, "camera_window_matrix", None) is not None:
        pers = np.asarray(scene.camera_window_matrix, np.float64) @ np.asarray(scene.camera_view_matrix, np.float64)
        clip = pos @ pers[:3, :3].T + pers[:3, 3]
        w = pos @ pers[3, :3] + pers[3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            out[:, :2] = (clip[:, :2] / w[:, None] + 1.0) * 0.5                  # (clip / w + 1) / 2
        return np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
    if scene.camera_type == "PANO":
        return None
    w, h = scene.width, scene.height
    d = max(w, h)
    m = np.asarray(scene.camera_to_world, np.float64)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
    local = (pos - m[:3, 3]) @ rot                                             # R^T (P - eye)
    if scene.camera_type == "PERSP":
        half = math.tan(0.5 * scene.camera_fov)
        depth = -local[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            sxy = local[:, :2] / (depth[:, None] * 2 * half)                     # l.xy / (-l.z 2 tan(fov / 2))
    else:
        sxy = local[:, :2] / scene.camera_ortho_scale
    shift = np.asarray(scene.camera_shift, np.float64)
    out[:, 0] = ((sxy[:, 0] - shift[0]) * d + 0.5 * w) / w                     # px / w
    out[:, 1] = 1.0 - (0.5 * h - (sxy[:, 1] - shift[1]) * d) / h               # 1 - py / h
    return np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)


def region_pixels(x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """The pixels (x, y) of the region [x0, x1) x [y0, y1) (row 0 at the
    top), (Q,2) int64 in row order: the ``pixels`` of a render border."""
    ys, xs = np.mgrid[int(y0):int(y1), int(x0):int(x1)]
    return np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.int64)


def is_perspective(window_matrix) -> bool:
    """A perspective projection has clip w = -z_view (last row 0 0 -1 0); an
    orthographic one keeps w = 1 (last row 0 0 0 1)."""
    return abs(float(np.asarray(window_matrix)[3, 3])) < 0.5


def matrix_clip_range(window_matrix) -> tuple[float, float]:
    """(near, far) distances of a perspective window matrix's clip planes
    along the view axis: z_ndc = (P22 z + P23) / -z is -1 at z = -near and +1
    at z = -far, so near = P23 / (P22 - 1), far = P23 / (P22 + 1)."""
    p = np.asarray(window_matrix, np.float64)
    return float(p[2, 3] / (p[2, 2] - 1.0)), float(p[2, 3] / (p[2, 2] + 1.0))


def matrix_rays(view_matrix, window_matrix, width: int, height: int, px: np.ndarray, py: np.ndarray):
    """Rays of a camera given as Blender's view (world -> view) and window
    (view -> clip) matrices through image positions (px, py) in pixels
    (x from the left edge, y down from the top edge) of a width x height
    image covering clip space [-1, 1]^2.

    As ``bpy_extras.view3d_utils``: with NDC (dx, dy) = (2 px / w - 1,
    1 - 2 py / h) and persinv = (window @ view)^-1,
    - perspective: origin = the eye (view^-1 translation), direction =
      normalize(persinv (dx, dy, -0.5, 1) / w - eye);
    - orthographic: direction = -(view^-1 column 2), origin = persinv
      (dx, dy, -1, 1), the point on the near clip plane (Blender's
      region_2d_to_origin_3d puts it elsewhere on the same line).
    Returns origin (R,3) float32, unit direction (R,3) float32."""
    view = np.asarray(view_matrix, np.float64)
    window = np.asarray(window_matrix, np.float64)
    persinv = np.linalg.inv(window @ view)
    viewinv = np.linalg.inv(view)
    dx = 2.0 * np.asarray(px, np.float64) / width - 1.0
    dy = 1.0 - 2.0 * np.asarray(py, np.float64) / height
    n = dx.shape[0]
    if is_perspective(window):
        z = -0.5
        # homogeneous unprojection of (dx, dy, z, 1): p = persinv @ ndc
        p = (persinv[:3, 0] * dx[:, None] + persinv[:3, 1] * dy[:, None]
             + (persinv[:3, 2] * z + persinv[:3, 3]))
        w = persinv[3, 0] * dx + persinv[3, 1] * dy + persinv[3, 2] * z + persinv[3, 3]
        direction = p / w[:, None] - viewinv[:3, 3]
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        origin = np.broadcast_to(viewinv[:3, 3], (n, 3))
    else:
        axis = -viewinv[:3, 2]
        direction = np.broadcast_to(axis / np.linalg.norm(axis), (n, 3))
        origin = (persinv[:3, 0] * dx[:, None] + persinv[:3, 1] * dy[:, None]
                  + (persinv[:3, 3] - persinv[:3, 2]))  # z_ndc = -1 (w = 1)
    return np.ascontiguousarray(origin, np.float32), np.ascontiguousarray(direction, np.float32)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """camera_to_world (4,4) float64 for a camera at ``eye`` looking at
    ``target`` (the camera looks down its local -Z, local +Y is up)."""
    eye = np.asarray(eye, np.float64)
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, np.float64))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, eye
    return m


# -- depth of field (thin lens, as Cycles' camera_sample_perspective) ----------

def lens_sample_count(scene, lens_samples: int) -> int:
    """Lens samples per pixel sample: ``lens_samples`` with depth of field
    (scene.camera_aperture_radius > 0), else 1."""
    return int(lens_samples) if getattr(scene, "camera_aperture_radius", 0.0) > 0 else 1


def motion_pixel_samples(spp: int, steps: int) -> int:
    """Pixel samples per shutter time of a motion-blurred render of spp
    pixel samples over ``steps`` times: the spp samples are spread over the
    times, each time getting ceil(spp / steps) of them (so every time has
    one); spp = 1 (the pixel centre) gives one centre sample per time."""
    return 1 if spp <= 1 else -(-int(spp) // int(steps))


def samples_per_pixel(scene, spp: int, lens_samples: int, motion_step=()) -> int:
    """Camera samples per pixel of one render: pixel samples (spp, or a
    shutter time's share, motion_pixel_samples) x lens samples."""
    pixel = motion_pixel_samples(spp, motion_step[1]) if motion_step else int(spp)
    return pixel * lens_sample_count(scene, lens_samples)


def _motion_offsets(spp: int, seed: int, pixel_count: int, motion_step, rows: tuple | None = None) -> np.ndarray:
    """The sub-pixel offsets (Q, m, 2) of shutter time k of K (motion_step):
    the pattern of M = m K stratified samples (sample_offsets, m =
    motion_pixel_samples), dealt to the K times by a per-pixel random
    permutation (the same for every k, so the times share the pattern out
    and no time follows a stratum); time k takes entries k, k + K, ...
    rows (q0, q1): those pixels' only (sample_offsets)."""
    k, n_steps = (int(v) for v in motion_step)
    per = motion_pixel_samples(spp, n_steps)
    rows = (0, pixel_count) if rows is None else rows
    if spp <= 1:
        return sample_offsets(1, seed, pixel_count, rows)
    total = per * n_steps
    pattern = sample_offsets(total, seed, pixel_count, rows)
    deal_key = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x7143])
    deal = np.argsort(_uniform_rows(deal_key, (pixel_count, total), rows), axis=1)[:, k::n_steps]
    return np.take_along_axis(pattern, deal[..., None], axis=1)


def camera_samples(scene, spp: int, lens_samples: int, seed: int, pixel_count: int, motion_step=(),
                   rows: tuple | None = None):
    """Sub-pixel offsets (Q, S, 2) and lens positions (Q, S, 2) in [0,1)^2
    (None without depth of field) of the S = spp x L samples of each of Q
    pixels, L = lens_sample_count(scene, lens_samples): each pixel sample
    (sample_offsets) is repeated for L lens samples. The lens positions of
    a pixel are stratified over its S samples (a jittered grid, its strata
    shuffled per pixel so they do not follow the pixel strata).
    motion_step (k, K): the render is shutter time k of K (motion.py): its
    pixel samples are its share of the spread pattern (_motion_offsets)
    and its lens positions are drawn apart from the other times'.
    rows (q0, q1): the pixels q0..q1-1 of the Q only, (q1 - q0, S, 2) each,
    the same values as the whole arrays' rows (render.py draws them per
    camera batch)."""
    rows = (0, pixel_count) if rows is None else (int(rows[0]), int(rows[1]))
    if motion_step:
        offsets = _motion_offsets(spp, seed, pixel_count, motion_step, rows)
    else:
        offsets = sample_offsets(spp, seed, pixel_count, rows)
    n_lens = lens_sample_count(scene, lens_samples)
    if n_lens == 1 and getattr(scene, "camera_aperture_radius", 0.0) <= 0:
        return offsets, None
    offsets = np.repeat(offsets, n_lens, axis=1)
    s = offsets.shape[1]
    cols = math.ceil(math.sqrt(s))
    n_rows = math.ceil(s / cols)
    key = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x1E25]
                                 + ([int(motion_step[0]), int(motion_step[1])] if motion_step else []))
    # a random choice of s of the cols x rows strata per pixel, jittered
    # (the strata's draws, pixel_count x cols x rows, then the jitter's)
    stratum = np.argsort(_uniform_rows(key, (pixel_count, cols * n_rows), rows), axis=1)[:, :s]
    cell = np.stack([stratum % cols, stratum // cols], axis=-1).astype(np.float64)
    jitter = _uniform_rows(key, (pixel_count, s, 2), rows, skip=pixel_count * cols * n_rows)
    lens = (cell + jitter) / np.array([cols, n_rows])
    return offsets, lens


def aperture_positions(lens_uv: np.ndarray, blades: int = 0, rotation: float = 0.0) -> np.ndarray:
    """Points (R,2) on the unit aperture from uniform samples (R,2) in
    [0,1)^2: the unit disk by Shirley & Chiu's (1997) concentric map when
    blades < 3, else the regular polygon of ``blades`` corners inscribed
    in the unit circle, rotated by ``rotation`` (Cycles'
    regular_polygon_sample: a corner's triangle picked by u, then a
    uniform point in it)."""
    u = lens_uv[:, 0].astype(np.float64)
    v = lens_uv[:, 1].astype(np.float64)
    if blades < 3:
        a, b = 2 * u - 1, 2 * v - 1
        first = np.abs(a) > np.abs(b)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(first, a, b)
            phi = np.where(first, (math.pi / 4) * (b / a), math.pi / 2 - (math.pi / 4) * (a / b))
        phi = np.where((a == 0) & (b == 0), 0.0, phi)
        return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
    n = float(blades)
    corner = np.floor(u * n)
    u = u * n - corner
    u = np.sqrt(u)                                  # uniform in the triangle
    v = v * u
    u = 1.0 - u
    angle = math.pi / n
    px, py = (u + v) * math.cos(angle), (u - v) * math.sin(angle)
    rot = rotation + corner * 2 * math.pi / n
    cr, sr = np.cos(rot), np.sin(rot)
    return np.stack([cr * px - sr * py, sr * px + cr * py], axis=1)


def thin_lens_rays(scene, origin: np.ndarray, direction: np.ndarray, lens_uv: np.ndarray):
    """The pinhole rays (origin, direction (R,3)) of generate_rays turned into
    thin-lens rays through lens_uv (R,2) in [0,1)^2 (Cycles' model): the
    ray leaves the aperture point P = eye + r (x right + y up), r =
    scene.camera_aperture_radius, and passes through the pinhole ray's point
    on the plane of focus, at distance scene.camera_focus_distance along the
    view axis: Pfocus = o + d * focus / dot(d, forward). A panoramic camera
    focuses on the sphere of that radius instead (_panorama_lens_rays).
    Returns float32 origin and unit direction."""
    m = np.asarray(scene.camera_to_world, np.float64)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
    right, up, forward = rot[:, 0], rot[:, 1], -rot[:, 2]
    lens = aperture_positions(lens_uv, int(scene.camera_aperture_blades),
                              float(scene.camera_aperture_rotation)) * float(scene.camera_aperture_radius)
    o = origin.astype(np.float64)
    d = direction.astype(np.float64)
    if scene.camera_type == "PANO":
        return _panorama_lens_rays(scene, rot, o, d, lens)
    ft = float(scene.camera_focus_distance) / (d @ forward)          # ft = focus / D.z
    focus = o + d * ft[:, None]                                       # Pfocus = D * ft
    p = o + lens[:, 0:1] * right + lens[:, 1:2] * up                  # P on the aperture
    nd = focus - p
    nd /= np.linalg.norm(nd, axis=1, keepdims=True)                   # D = normalize(Pfocus - P)
    return np.ascontiguousarray(p, np.float32), np.ascontiguousarray(nd, np.float32)


def _panorama_lens_rays(scene, rot, o, d, lens):
    """Thin-lens rays of a panoramic camera (Cycles' camera_sample_panorama):
    the plane of focus is the sphere at the focus distance about the eye,
    Pfocus = o + d focus; the aperture is the disk (or polygon) at the eye
    perpendicular to the ray, with axes U = normalize(X - dot(d, X) d),
    V = cross(d, U), X the panorama frame's x axis (the view axis; the mirror
    ball's: the camera's right, its frame mirrored: V = -cross(d, U)); the ray
    leaves P = o + lens.x U + lens.y V towards Pfocus. Rows without a ray
    (d = 0) stay without one."""
    ball = scene.camera_panorama_type == "MIRRORBALL"
    axis = rot[:, 0] if ball else -rot[:, 2]
    focus = o + d * float(scene.camera_focus_distance)                # Pfocus = D focus
    u = axis - (d @ axis)[:, None] * d                                # U = normalize(X - D.x D)
    n = np.linalg.norm(u, axis=1, keepdims=True)
    u = np.where(n > 1e-12, u / np.maximum(n, 1e-300), np.cross(d, rot[:, 1]))   # (d along X: any normal)
    v = np.cross(d, u) * (-1.0 if ball else 1.0)                      # V = cross(D, U)
    p = o + lens[:, 0:1] * u + lens[:, 1:2] * v                       # P = U lens.x + V lens.y
    nd = focus - p
    length = np.linalg.norm(nd, axis=1, keepdims=True)
    none = ~d.any(axis=1)
    nd = np.where(none[:, None], 0.0, nd / np.maximum(length, 1e-300))  # D = normalize(Pfocus - P)
    p[none] = o[none]
    return np.ascontiguousarray(p, np.float32), np.ascontiguousarray(nd, np.float32)


# -- motion blur: the shutter's time samples (as Cycles' camera.cpp) ------------

MOTION_POSITIONS = ("START", "CENTER", "END")


def shutter_times(steps: int, shutter: float, position: str = "CENTER", curve=None) -> np.ndarray:
    """The frame offsets (K,) float64 (frames after the frame being
    rendered) of the K = ``steps`` shutter times at which a motion-blurred
    scene is evaluated; each stands for an equal share 1/K of the exposure.

    As Cycles 5.0.1: the shutter is open ``shutter`` frames (Blender's
    motion_blur_shutter), starting at the frame (position START), centred on
    it (CENTER) or ending at it (END): frame offset = delta + (2 tau - 1)
    shutter / 2 with delta = +shutter/2, 0, -shutter/2 (blender/sync.cpp,
    sync_motion), tau in [0, 1] the shutter time. Cycles draws tau through
    the inverted CDF of the shutter curve (camera.cpp, shutter_table:
    util_cdf_inverted of the curve over [0, 1]); here tau_k = CDF^-1((k +
    1/2) / K), the midpoints of K equal shares of the exposure.
    curve: the shutter curve's values (M,) at M >= 2 evenly spaced tau in
    [0, 1] (Blender's motion_blur_shutter_curve), None = flat (Blender's
    default). Raises ValueError on bad input."""
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"motion steps must be >= 1, got {steps}")
    shutter = float(shutter)
    if not math.isfinite(shutter) or shutter < 0:
        raise ValueError(f"shutter must be a finite number of frames >= 0, got {shutter}")
    if position not in MOTION_POSITIONS:
        raise ValueError(f"motion blur position: unknown {position!r} (expected one of {MOTION_POSITIONS})")
    u = (np.arange(steps, dtype=np.float64) + 0.5) / steps
    if curve is None:
        tau = u
    else:
        c = np.asarray(curve, np.float64).reshape(-1)
        if c.size < 2 or not np.all(np.isfinite(c)) or np.any(c < 0) or not np.any(c > 0):
            raise ValueError("the shutter curve needs >= 2 finite values >= 0, not all 0")
        x = np.linspace(0.0, 1.0, c.size)
        # CDF(x) = int_0^x c / int_0^1 c (trapezoids over the piecewise-linear curve)
        cdf = np.concatenate([[0.0], np.cumsum(0.5 * (c[1:] + c[:-1]) * np.diff(x))])
        cdf /= cdf[-1]
        tau = _invert_piecewise_quadratic_cdf(x, c, cdf, u)
    delta = {"START": 0.5 * shutter, "CENTER": 0.0, "END": -0.5 * shutter}[position]
    return delta + (2.0 * tau - 1.0) * (0.5 * shutter)       # offset = delta + (2 tau - 1) s / 2


def _invert_piecewise_quadratic_cdf(x, c, cdf, u):
    """tau with CDF(tau) = u (u (K,) in (0, 1)) for the CDF of the
    piecewise-linear density c (M,) at x (M,): within a segment the CDF is
    quadratic, F(t) = F0 + (c0 t + (c1 - c0) t^2 / (2 h)) / total."""
    total = np.sum(0.5 * (c[1:] + c[:-1]) * np.diff(x))
    i = np.clip(np.searchsorted(cdf, u, side="right") - 1, 0, x.size - 2)
    h = x[i + 1] - x[i]
    c0, c1 = c[i], c[i + 1]
    r = (u - cdf[i]) * total                 # area to cover inside the segment
    a = 0.5 * (c1 - c0) / h                  # a t^2 + c0 t - r = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = (-c0 + np.sqrt(np.maximum(c0 * c0 + 4 * a * r, 0.0))) / (2 * a)
        lin = r / c0
    t = np.where(np.abs(a) > 1e-12, quad, lin)
    t = np.where(np.isfinite(t), t, 0.0)
    return np.clip(x[i] + np.clip(t, 0.0, h), 0.0, 1.0)
