"""Deterministic procedural test scenes (validated ``Scene`` objects).

All rooms are axis-aligned, 8 x 6 x 3 m (x in [0, 8], y in [0, 6], z in
[0, 3], Blender Z up), built from triangles whose shading normals equal their
face normals: the room's surfaces face inwards, furniture boxes outwards.
Boxes standing on the floor are sunk 1 cm into it, and boxes that touch are
sized so that no two faces are coplanar (no shadow acne in Cycles
comparisons). Lights are generated vectorised (no loop per light) and always
lie strictly inside the room and outside every box; ``scene_layout(name)``
returns the boxes so tests can check that.

Scenes:
- ``room_with_point_lights``  benchmark room, n omni lights near the ceiling
- ``room_with_area_lights``   same room, 6 ceiling panels as oriented lights
- ``room_with_mixed_lights``  window opening: sun cone + sky (directional),
  omni and oriented lights
- ``partition_room``          two partitions with doorways, lights mostly
  behind them (deep shadows)
- ``tiny_scene``              6 triangles, 3 lights (one of each kind)
- ``cornell_box``             closed Cornell-like room (indirect light)
"""

from __future__ import annotations

import math

import numpy as np

from . import conversions
from .camera import look_at
from .scene import Scene, face_normals

ROOM_LO = np.array([0.0, 0.0, 0.0])
ROOM_HI = np.array([8.0, 6.0, 3.0])
SINK = 0.01                     # boxes on the floor start at z = -SINK

# fixed totals so that images stay similarly bright for any light count
TOTAL_OMNI_INTENSITY = np.array([40.0, 37.0, 32.0])         # W/sr, sum over lights
AREA_PANEL_RADIANCE = np.array([21.0, 20.0, 18.0])          # W/(sr m^2) per panel

# material table shared by the rooms: name -> (diffuse, specular, exponent)
_MATERIALS = {
    "floor": ((0.42, 0.32, 0.22), (0.0, 0.0, 0.0), 0.0),
    "wall": ((0.70, 0.68, 0.62), (0.0, 0.0, 0.0), 0.0),
    "wall_accent": ((0.55, 0.62, 0.70), (0.0, 0.0, 0.0), 0.0),
    "ceiling": ((0.85, 0.85, 0.85), (0.0, 0.0, 0.0), 0.0),
    "table_top": ((0.30, 0.17, 0.08), (0.30, 0.30, 0.30), 50.0),
    "legs": ((0.12, 0.12, 0.12), (0.0, 0.0, 0.0), 0.0),
    "cabinet_blue": ((0.18, 0.28, 0.60), (0.0, 0.0, 0.0), 0.0),
    "cabinet_red": ((0.62, 0.18, 0.14), (0.0, 0.0, 0.0), 0.0),
    "partition": ((0.35, 0.58, 0.35), (0.0, 0.0, 0.0), 0.0),
}
_MAT_NAMES = tuple(_MATERIALS)
_MAT = {name: i for i, name in enumerate(_MAT_NAMES)}


# --------------------------------------------------------------------------
# geometry helpers
# --------------------------------------------------------------------------
def _rects(axis, value, lo2, hi2):
    """Axis-aligned rectangles on the planes x[axis] = value (R,), spanning the
    other two axes (in increasing axis order) from lo2 (R,2) to hi2 (R,2).
    Returns triangles (2R,3,3), unoriented."""
    value = np.atleast_1d(np.asarray(value, np.float64))
    lo2 = np.atleast_2d(np.asarray(lo2, np.float64))
    hi2 = np.atleast_2d(np.asarray(hi2, np.float64))
    axis = np.broadcast_to(np.atleast_1d(axis), value.shape)
    r = value.shape[0]
    corners = np.zeros((r, 4, 3))
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64)
    for k in range(r):                        # a handful of rectangles
        a = int(axis[k])
        others = [i for i in range(3) if i != a]
        corners[k, :, a] = value[k]
        corners[k, :, others[0]] = lo2[k, 0] + uv[:, 0] * (hi2[k, 0] - lo2[k, 0])
        corners[k, :, others[1]] = lo2[k, 1] + uv[:, 1] * (hi2[k, 1] - lo2[k, 1])
    tris = np.concatenate([corners[:, [0, 1, 2]], corners[:, [0, 2, 3]]], axis=0)
    return tris


def _boxes(lo, hi):
    """Closed boxes lo (B,3) .. hi (B,3) as 12 triangles each (12B,3,3), face
    normals pointing outwards."""
    lo = np.atleast_2d(np.asarray(lo, np.float64))
    hi = np.atleast_2d(np.asarray(hi, np.float64))
    # unit cube corners, index = x + 2y + 4z; 6 faces x 2 triangles
    bits = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], np.float64)
    quads = np.array([[0, 2, 6, 4], [1, 3, 7, 5],      # -x, +x
                      [0, 1, 5, 4], [2, 3, 7, 6],      # -y, +y
                      [0, 1, 3, 2], [4, 5, 7, 6]])     # -z, +z
    tri_idx = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])   # (12,3)
    corners = lo[:, None, :] + bits[None] * (hi - lo)[:, None, :]         # (B,8,3)
    tris = corners[:, tri_idx]                                            # (B,12,3,3)
    centre = 0.5 * (lo + hi)[:, None, :]                                  # (B,1,3)
    tris = _orient(tris.reshape(-1, 12, 3, 3), centre, outward=True)
    return tris.reshape(-1, 3, 3)


def _orient(tris, ref, outward):
    """Flip triangles (..., 3,3) so that their face normal points away from
    (outward) or towards (not outward) the reference point(s) ref (...,3)."""
    n = np.cross(tris[..., 1, :] - tris[..., 0, :], tris[..., 2, :] - tris[..., 0, :])
    away = np.einsum("...i,...i->...", n, tris.mean(axis=-2) - ref) > 0
    flip = away != outward
    out = tris.copy()
    out[flip, 1], out[flip, 2] = tris[flip, 2], tris[flip, 1]
    return out


def _room_shell(window=None):
    """Inward-facing room surfaces. ``window`` = (y-wall index 0 for y = 0,
    x0, x1, z0, z1) cuts a rectangular opening into the y = 0 wall.
    Returns (triangles (T,3,3), material (T,) int)."""
    (x0, y0, z0), (x1, y1, z1) = ROOM_LO, ROOM_HI
    parts = []
    parts.append((_rects(2, z0, [[x0, y0]], [[x1, y1]]), "floor"))
    parts.append((_rects(2, z1, [[x0, y0]], [[x1, y1]]), "ceiling"))
    parts.append((_rects(0, x0, [[y0, z0]], [[y1, z1]]), "wall"))
    parts.append((_rects(0, x1, [[y0, z0]], [[y1, z1]]), "wall_accent"))
    parts.append((_rects(1, y1, [[x0, z0]], [[x1, z1]]), "wall"))
    if window is None:
        parts.append((_rects(1, y0, [[x0, z0]], [[x1, z1]]), "wall"))
    else:
        wx0, wx1, wz0, wz1 = window
        lo = [[x0, z0], [x0, wz1], [x0, wz0], [wx1, wz0]]
        hi = [[x1, wz0], [x1, z1], [wx0, wz1], [x1, wz1]]
        parts.append((_rects(np.full(4, 1), np.full(4, y0), lo, hi), "wall"))
    tris = np.concatenate([p[0] for p in parts])
    mat = np.concatenate([np.full(len(p[0]), _MAT[p[1]]) for p in parts])
    centre = 0.5 * (ROOM_LO + ROOM_HI)
    return _orient(tris, centre, outward=False), mat


def _furniture():
    """The benchmark room's boxes: (lo (B,3), hi (B,3), material (B,)).
    Table top 2.0 x 1.4 m at 0.72..0.78 m on 4 legs that end inside it; a tall
    cabinet (2 m) in the far corner; a low sideboard on the far wall; a crate;
    a slim pedestal. Floor boxes start at z = -SINK."""
    s = -SINK
    boxes = [
        ((3.0, 2.2, 0.72), (5.0, 3.6, 0.78), "table_top"),
        ((6.6, 4.6, s), (7.8, 5.8, 2.0), "cabinet_blue"),
        ((3.8, 5.35, s), (5.8, 5.85, 0.9), "cabinet_red"),
        ((5.7, 1.0, s), (6.4, 1.7, 0.7), "cabinet_red"),
        ((6.9, 2.4, s), (7.2, 2.7, 1.6), "cabinet_blue"),
    ]
    lo = [b[0] for b in boxes]
    hi = [b[1] for b in boxes]
    mat = [_MAT[b[2]] for b in boxes]
    # legs 6 cm square, inset 8 cm, from the floor into the top (no shared face)
    for lx in (3.08, 4.86):
        for ly in (2.28, 3.46):
            lo.append((lx, ly, s))
            hi.append((lx + 0.06, ly + 0.06, 0.75))
            mat.append(_MAT["legs"])
    return np.array(lo), np.array(hi), np.array(mat)


def _partitions():
    """Two partitions (12 cm thick, floor to ceiling, into the walls) at
    x = 2.8 and x = 5.4 with doorways (1 m wide, 2.1 m high) at y in
    [3.8, 4.8] and [1.0, 2.0]; the lintels above the doors are 2 cm thinner
    than the partition so their faces are not coplanar with it. Plus a box in
    the middle section. Returns (lo (B,3), hi (B,3), material (B,))."""
    e, t = 0.01, 0.06
    lo, hi = [], []
    for xc, (g0, g1) in ((2.8, (3.8, 4.8)), (5.4, (1.0, 2.0))):
        lo += [(xc - t, -e, -e), (xc - t, g1, -e), (xc - t + e, g0 - 0.05, 2.1)]
        hi += [(xc + t, g0, 3 + e), (xc + t, 6 + e, 3 + e), (xc + t - e, g1 + 0.05, 3 + e)]
    mat = [_MAT["partition"]] * len(lo)
    lo.append((3.6, 2.2, -SINK))
    hi.append((4.4, 3.0, 1.1))
    mat.append(_MAT["cabinet_red"])
    return np.array(lo), np.array(hi), np.array(mat)


def scene_layout(name: str) -> dict:
    """The room bounds and boxes of a procedural scene, for tests:
    {'room_lo' (3,), 'room_hi' (3,), 'box_lo' (B,3), 'box_hi' (B,3)}."""
    if name in ("room_with_point_lights", "room_with_area_lights", "room_with_mixed_lights"):
        lo, hi, _ = _furniture()
    elif name == "partition_room":
        lo, hi, _ = _partitions()
    else:
        raise KeyError(name)
    return {"room_lo": ROOM_LO.copy(), "room_hi": ROOM_HI.copy(), "box_lo": lo, "box_hi": hi}


def _assemble(tris, mat, camera_to_world, width, height, fov=math.radians(60.0), **lights):
    tris = np.ascontiguousarray(tris, np.float32)
    fn = face_normals(tris)
    diffuse = np.array([m[0] for m in _MATERIALS.values()], np.float32)
    specular = np.array([m[1] for m in _MATERIALS.values()], np.float32)
    exponent = np.array([m[2] for m in _MATERIALS.values()], np.float32)
    scene = Scene(
        tri_vertices=tris,
        tri_normals=np.repeat(fn[:, None, :], 3, axis=1),
        tri_material=np.asarray(mat, np.int32),
        mat_diffuse=diffuse, mat_specular=specular, mat_exponent=exponent,
        camera_to_world=camera_to_world, camera_type="PERSP", camera_fov=fov,
        width=int(width), height=int(height), clip_start=0.01, clip_end=100.0,
        mat_names=_MAT_NAMES, **lights)
    return scene.validate()


def _furnished_room(window=None):
    shell, shell_mat = _room_shell(window)
    lo, hi, bmat = _furniture()
    tris = np.concatenate([shell, _boxes(lo, hi)])
    mat = np.concatenate([shell_mat, np.repeat(bmat, 12)])
    return tris, mat


# --------------------------------------------------------------------------
# light helpers
# --------------------------------------------------------------------------
_R2_G = 1.32471795724474602596          # plastic number; R2 low-discrepancy sequence


def _cluster_points(n, centres, half_size, z_range, rng):
    """n points spread over clusters: light i goes to cluster i % C as that
    cluster's j = i // C-th point of an R2 sequence (randomly rotated per
    cluster) over the rectangle centre +- half_size (2,); z uniform in
    z_range. centres (C,2). Returns positions (n,3) float64, cluster (n,)."""
    c = centres.shape[0]
    i = np.arange(n)
    cluster = i % c
    j = i // c
    shift = rng.random((c, 2))
    a = np.array([1.0 / _R2_G, 1.0 / _R2_G ** 2])
    uv = np.mod(shift[cluster] + (j[:, None] + 0.5) * a, 1.0)          # (n,2) in [0,1)
    xy = centres[cluster] + (2.0 * uv - 1.0) * half_size
    z = z_range[0] + rng.random(n) * (z_range[1] - z_range[0])
    return np.column_stack([xy, z]), cluster


def _split_total(weights_rgb, total_rgb):
    """Scale per-light weights (n,3) so that each channel sums to total (3,)."""
    w = np.asarray(weights_rgb, np.float64)
    return w * (np.asarray(total_rgb, np.float64) / w.sum(axis=0))


def _omni_lights(n, centres, half_size, z_range, total, rng):
    """Omni lights in ceiling clusters: per-cluster colour temperature
    variation and a per-light factor in [0.5, 1.5], normalised so the
    intensities sum to ``total`` (3,). Returns a dict of omni_* fields."""
    pos, cluster = _cluster_points(n, centres, half_size, z_range, rng)
    tint = 1.0 + 0.15 * (rng.random((centres.shape[0], 3)) - 0.5)
    weight = tint[cluster] * (0.5 + rng.random(n))[:, None]
    intensity = _split_total(weight, total)
    return {
        "omni_position": pos.astype(np.float32),
        "omni_intensity": intensity.astype(np.float32),
        "omni_spot_axis": np.tile(np.float32([0, 0, -1]), (n, 1)),
        "omni_spot_cos_half": np.full(n, -2.0, np.float32),
        "omni_spot_blend": np.zeros(n, np.float32),
    }


def _fixture_grid(nx, ny, x_range, y_range, jitter, rng):
    """Jittered nx x ny grid of cluster centres (nx*ny, 2)."""
    gx = x_range[0] + (np.arange(nx) + 0.5) * (x_range[1] - x_range[0]) / nx
    gy = y_range[0] + (np.arange(ny) + 0.5) * (y_range[1] - y_range[0]) / ny
    c = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
    return c + (2.0 * rng.random(c.shape) - 1.0) * jitter


def _area_panels(centres_xy, z, size, radiance, n_total, seed):
    """Down-facing rectangular panels -> oriented lights, n_total split evenly
    (the first n_total % P panels get one more). Returns oriented_* fields."""
    p = centres_xy.shape[0]
    counts = np.full(p, n_total // p)
    counts[: n_total % p] += 1
    out = [conversions.area_light_to_oriented(
        (cx, cy, z), (0, 0, -1), (1, 0, 0), size[0], size[1], "RECTANGLE", radiance,
        int(k), seed + 1000 * i) for i, ((cx, cy), k) in enumerate(zip(centres_xy, counts))]
    return {
        "oriented_position": np.concatenate([o[0] for o in out]),
        "oriented_normal": np.concatenate([o[1] for o in out]),
        "oriented_intensity": np.concatenate([o[2] for o in out]),
    }


_ROOM_CAMERA = look_at((0.45, 2.3, 1.65), (6.0, 3.4, 0.55))


# --------------------------------------------------------------------------
# scenes
# --------------------------------------------------------------------------
def room_with_point_lights(n_lights=1000, width=320, height=240, seed=0) -> Scene:
    """The benchmark room: 8 x 6 x 3 m closed room (floor, ceiling, walls, one
    blue-grey accent wall; diffuse) with a glossy table (top rho_s 0.3,
    exponent 50) on four legs, a 2 m cabinet, a sideboard, a crate and a
    pedestal (9 boxes, 12 + 108 = 120 triangles). ``n_lights`` omni point
    lights in 12 fixture clusters (jittered 4 x 3 grid, each 0.8 x 0.5 m,
    z in [2.82, 2.90], ceiling at 3.0, no box higher than 2.0 m), spread by an
    R2 sequence per cluster; intensities vary per light (x0.5..1.5) and per
    cluster (tint) and always sum to TOTAL_OMNI_INTENSITY. Perspective camera
    (fov 60 deg) near the x = 0 wall looking along the room at the table."""
    rng = np.random.default_rng(seed)
    tris, mat = _furnished_room()
    centres = _fixture_grid(4, 3, (1.0, 7.0), (1.0, 5.0), 0.15, rng)
    lights = _omni_lights(int(n_lights), centres, np.array([0.4, 0.25]), (2.82, 2.90),
                          TOTAL_OMNI_INTENSITY, rng)
    return _assemble(tris, mat, _ROOM_CAMERA, width, height, **lights)


def room_with_area_lights(n_lights=2000, width=320, height=240, seed=0) -> Scene:
    """The benchmark room (120 triangles) lit by 6 rectangular ceiling panels
    (3 x 2 grid, 1.2 x 0.6 m, facing down at z = 2.99) of radiance
    AREA_PANEL_RADIANCE, converted with conversions.area_light_to_oriented
    into ``n_lights`` oriented lights (split evenly over the panels; total
    intensity along the normal = L * 6 * 0.72 m^2). Same camera."""
    tris, mat = _furnished_room()
    gx = np.array([1.6, 4.0, 6.4])
    gy = np.array([1.8, 4.2])
    centres = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
    lights = _area_panels(centres, 2.99, (1.2, 0.6), AREA_PANEL_RADIANCE, int(n_lights), seed)
    return _assemble(tris, mat, _ROOM_CAMERA, width, height, **lights)


SUN_DIRECTION = np.array([0.3, -0.62, 0.72])      # towards the sun, through the window
WINDOW = (2.4, 5.2, 1.0, 2.4)                      # opening in the y = 0 wall: x0, x1, z0, z1


def room_with_mixed_lights(n_omni=400, n_oriented=400, n_sun=64, n_sky=512, width=320,
                           height=240, seed=0, sun_angle=math.radians(2.0),
                           sun_irradiance=(9.0, 8.5, 7.5), sky_radiance=(0.25, 0.32, 0.45)) -> Scene:
    """The furnished room with a 2.8 x 1.4 m window opening in the y = 0 wall
    (126 triangles). Directional lights: a sun (``n_sun`` directions in a cone
    of full angle ``sun_angle`` around SUN_DIRECTION, irradiance
    ``sun_irradiance``) whose patch falls on the floor and table, plus a
    uniform upper-hemisphere sky of radiance ``sky_radiance`` (``n_sky``
    directions; world_color = sky_radiance), both entering only through the
    window. Plus ``n_omni`` omni lights in 4 ceiling clusters at the far end
    (1/4 of TOTAL_OMNI_INTENSITY) and ``n_oriented`` oriented lights from one
    1.2 x 0.6 m ceiling panel over the table."""
    rng = np.random.default_rng(seed)
    tris, mat = _furnished_room(window=WINDOW)
    centres = _fixture_grid(2, 2, (5.5, 7.5), (1.5, 4.5), 0.1, rng)
    lights = _omni_lights(int(n_omni), centres, np.array([0.3, 0.3]), (2.82, 2.90),
                          0.25 * TOTAL_OMNI_INTENSITY, rng)
    lights.update(_area_panels(np.array([[4.0, 2.9]]), 2.99, (1.2, 0.6), AREA_PANEL_RADIANCE,
                               int(n_oriented), seed + 7))
    sun_d, sun_e = conversions.sun_to_directional(SUN_DIRECTION, sun_angle, sun_irradiance,
                                                  int(n_sun), seed + 11)
    sky_d, sky_e = conversions.uniform_sky_to_directional(sky_radiance, int(n_sky), seed + 13,
                                                          hemisphere=True)
    lights["directional_direction"] = np.concatenate([sun_d, sky_d])
    lights["directional_irradiance"] = np.concatenate([sun_e, sky_e])
    lights["world_color"] = np.asarray(sky_radiance, np.float32)
    return _assemble(tris, mat, _ROOM_CAMERA, width, height, **lights)


def partition_room(n_lights=2000, width=320, height=240, seed=0) -> Scene:
    """Deep shadows: the 8 x 6 x 3 m room split into three sections by two
    floor-to-ceiling partitions (x = 2.8 with a doorway at y 3.8..4.8, and
    x = 5.4 with a doorway at y 1.0..2.0, doors 2.1 m high) plus a box in the
    middle section (12 + 7 * 12 = 96 triangles). The camera stands in the
    first section (x < 2.74) looking at the first partition and its doorway.
    Lights: ``n_lights`` omni lights near the ceiling, 45 % of them (and
    47.5 % of the power) in each section behind the partitions and 10 % (5 %
    of the power) in the camera's section, so most of what is visible is lit
    only through the doorways or not at all."""
    rng = np.random.default_rng(seed)
    shell, shell_mat = _room_shell()
    lo, hi, bmat = _partitions()
    tris = np.concatenate([shell, _boxes(lo, hi)])
    mat = np.concatenate([shell_mat, np.repeat(bmat, 12)])
    n = int(n_lights)
    n_a = n // 10
    n_b = (n - n_a) // 2
    n_c = n - n_a - n_b
    groups = [
        (n_a, np.array([[0.7, 0.7]]), np.array([0.3, 0.3]), 0.05),     # camera section corner
        (n_b, np.array([[4.1, 1.6], [4.1, 4.6]]), np.array([0.6, 0.5]), 0.475),
        (n_c, np.array([[6.7, 2.0], [6.7, 4.5]]), np.array([0.6, 0.6]), 0.475),
    ]
    parts = [_omni_lights(k, c, h, (2.75, 2.90), share * TOTAL_OMNI_INTENSITY, rng)
             for k, c, h, share in groups if k > 0]
    lights = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    camera = look_at((0.5, 0.8, 1.6), (2.8, 4.0, 1.2))
    return _assemble(tris, mat, camera, width, height, **lights)


def tiny_scene(width=64, height=48) -> Scene:
    """A 4 x 4 m floor (2 triangles, diffuse grey), a back wall at y = 2
    (2 triangles, glossy: rho_s 0.3, exponent 50) and a 1 x 1 m horizontal
    occluder at z = 1 (2 triangles, green, facing up): 6 triangles, 3 materials and 3 lights:
    one omni at (0.5, -0.5, 2.5), one down-facing oriented light at
    (-1, 0.5, 2.5) and one directional light from (0.3, -0.4, 1) normalised.
    Camera at (0, -5, 2.5) looking at (0, 0, 0.5), fov 60 deg."""
    floor = _rects(2, 0.0, [[-2, -2]], [[2, 2]])
    wall = _rects(1, 2.0, [[-2, 0]], [[2, 3]])
    occl = _rects(2, 1.0, [[-0.5, -0.5]], [[0.5, 0.5]])
    floor = _orient(floor, np.array([0, 0, 1.0]), outward=False)
    wall = _orient(wall, np.array([0, 0, 1.0]), outward=False)
    occl = _orient(occl, np.array([0, 0, 2.0]), outward=False)      # facing up
    tris = np.ascontiguousarray(np.concatenate([floor, wall, occl]), np.float32)
    fn = face_normals(tris)
    d = np.array([0.3, -0.4, 1.0])
    d /= np.linalg.norm(d)
    scene = Scene(
        tri_vertices=tris,
        tri_normals=np.repeat(fn[:, None, :], 3, axis=1),
        tri_material=np.array([0, 0, 1, 1, 2, 2], np.int32),
        mat_diffuse=np.float32([[0.6, 0.6, 0.6], [0.4, 0.3, 0.2], [0.2, 0.5, 0.2]]),
        mat_specular=np.float32([[0, 0, 0], [0.3, 0.3, 0.3], [0, 0, 0]]),
        mat_exponent=np.float32([0, 50, 0]),
        mat_names=("floor", "wall_glossy", "occluder"),
        camera_to_world=look_at((0.0, -5.0, 2.5), (0.0, 0.0, 0.5)),
        camera_type="PERSP", camera_fov=math.radians(60.0),
        width=int(width), height=int(height), clip_start=0.01, clip_end=100.0,
        omni_position=np.float32([[0.5, -0.5, 2.5]]),
        omni_intensity=np.float32([[3.0, 3.0, 3.0]]),
        omni_spot_axis=np.float32([[0, 0, -1]]),
        omni_spot_cos_half=np.float32([-2.0]),
        omni_spot_blend=np.float32([0.0]),
        oriented_position=np.float32([[-1.0, 0.5, 2.5]]),
        oriented_normal=np.float32([[0, 0, -1]]),
        oriented_intensity=np.float32([[2.0, 1.8, 1.5]]),
        directional_direction=d[None].astype(np.float32),
        directional_irradiance=np.float32([[0.8, 0.8, 0.8]]),
    )
    return scene.validate()


# Cornell-like closed room (indirect light tests): albedos of Cornell's
# measured box (red, green, white), x in [0, 2], y in [0, 2], z in [0, 2].
CORNELL_MATERIALS = {
    "white": (0.725, 0.71, 0.68),
    "red": (0.63, 0.065, 0.05),
    "green": (0.14, 0.45, 0.091),
}
CORNELL_LIGHT = dict(center=(1.0, 1.0, 1.99), size=0.5, radiance=(12.0, 12.0, 12.0))
CORNELL_BOXES = (((0.35, 0.45, -SINK), (0.95, 1.05, 0.6)),     # short box
                 ((1.05, 0.90, -SINK), (1.65, 1.50, 1.2)))     # tall box


def cornell_box(n_lights=256, width=160, height=120, seed=0) -> Scene:
    """A closed 2 x 2 x 2 m room: red wall x = 0, green wall x = 2, white
    floor, ceiling, back (y = 2) and front (y = 0, behind the camera) walls,
    two white boxes (CORNELL_BOXES, sunk SINK into the floor), all Lambert.
    A 0.5 x 0.5 m square area light facing down just below the ceiling
    (CORNELL_LIGHT) as ``n_lights`` oriented lights. Camera at (1, 0.1, 1)
    looking at (1, 2, 1), fov 60 deg. 12 wall + 24 box triangles."""
    names = tuple(CORNELL_MATERIALS)
    idx = {n: i for i, n in enumerate(names)}
    lo, hi = np.zeros(3), np.full(3, 2.0)
    parts = [(_rects(2, 0.0, [[0, 0]], [[2, 2]]), "white"), (_rects(2, 2.0, [[0, 0]], [[2, 2]]), "white"),
             (_rects(1, 2.0, [[0, 0]], [[2, 2]]), "white"), (_rects(1, 0.0, [[0, 0]], [[2, 2]]), "white"),
             (_rects(0, 0.0, [[0, 0]], [[2, 2]]), "red"), (_rects(0, 2.0, [[0, 0]], [[2, 2]]), "green")]
    shell = _orient(np.concatenate([p[0] for p in parts]), 0.5 * (lo + hi), outward=False)
    boxes = _boxes([b[0] for b in CORNELL_BOXES], [b[1] for b in CORNELL_BOXES])
    tris = np.ascontiguousarray(np.concatenate([shell, boxes]), np.float32)
    mat = np.concatenate([np.full(len(p[0]), idx[p[1]]) for p in parts] + [np.full(len(boxes), idx["white"])])
    fn = face_normals(tris)
    c = CORNELL_LIGHT
    pos, nrm, inten = conversions.area_light_to_oriented(
        c["center"], (0, 0, -1), (1, 0, 0), c["size"], c["size"], "SQUARE", c["radiance"], int(n_lights), seed)
    scene = Scene(
        tri_vertices=tris, tri_normals=np.repeat(fn[:, None, :], 3, axis=1),
        tri_material=mat.astype(np.int32),
        mat_diffuse=np.float32([CORNELL_MATERIALS[n] for n in names]),
        mat_specular=np.zeros((len(names), 3), np.float32), mat_exponent=np.zeros(len(names), np.float32),
        mat_names=names, camera_to_world=look_at((1.0, 0.1, 1.0), (1.0, 2.0, 1.0)),
        camera_type="PERSP", camera_fov=math.radians(60.0), width=int(width), height=int(height),
        clip_start=0.01, clip_end=100.0,
        oriented_position=pos, oriented_normal=nrm, oriented_intensity=inten)
    return scene.validate()
