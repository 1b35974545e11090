"""Light conversions (energy, support, stratification) and the procedural
test scenes."""

import math

import numpy as np
import pytest

from lightcuts_core import conversions, testscenes
from lightcuts_core.scene import face_normals


# --------------------------------------------------------------------------
# stratified square
# --------------------------------------------------------------------------
def _strata_of(u, v, n, n_rows):
    """Stratum id of samples under stratified_square's layout."""
    n_rows = min(n_rows, n)
    base, extra = divmod(n, n_rows)
    counts = np.full(n_rows, base)
    counts[:extra] += 1
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    row = np.searchsorted(starts, v * n, side="right") - 1
    col = np.floor(u * counts[row]).astype(int)
    return starts[row] + col


@pytest.mark.parametrize("n,rows", [(1, 1), (7, 2), (37, 5), (64, 8), (100, 7)])
def test_stratified_square_one_sample_per_stratum(n, rows):
    u, v, row, col, count = conversions.stratified_square(n, rows, np.random.default_rng(3))
    assert u.shape == v.shape == (n,)
    assert np.all((u >= 0) & (u < 1) & (v >= 0) & (v < 1))
    ids = _strata_of(u, v, n, rows)
    assert np.array_equal(np.sort(ids), np.arange(n))
    # equal-area strata: cell area (1/c_r) * (c_r/n) = 1/n, heights sum to 1
    assert np.isclose(np.sum(1.0 / np.bincount(row)[row] * np.bincount(row)[row] / n), 1.0)


def test_concentric_disk_is_area_preserving():
    n = 40_000
    u, v, *_ = conversions.stratified_square(n, 200, np.random.default_rng(1))
    x, y = conversions.concentric_disk(u, v)
    r = np.hypot(x, y)
    assert r.max() <= 1 + 1e-12
    # uniform on the disk: P(r < s) = s^2, and every octant holds 1/8
    for s in (0.3, 0.5, 1 / math.sqrt(2), 0.9):
        assert abs(np.mean(r < s) - s * s) < 0.005
    octant = np.floor((np.arctan2(y, x) % (2 * math.pi)) / (math.pi / 4)).astype(int)
    assert np.all(np.abs(np.bincount(octant, minlength=8) / n - 1 / 8) < 0.003)


# --------------------------------------------------------------------------
# area lights
# --------------------------------------------------------------------------
def _local(pos, center, t, b):
    d = pos.astype(np.float64) - center
    return d @ t, d @ b


def test_rectangle_energy_support_and_strata():
    center = np.array([1.0, -2.0, 2.5])
    normal = np.array([0.0, 0.0, -1.0])
    su, sv, n = 2.0, 1.0, 32
    radiance = np.array([3.0, 2.0, 1.0])
    pos, nrm, inten = conversions.area_light_to_oriented(center, normal, (1, 0, 0), su, sv,
                                                         "RECTANGLE", radiance, n, seed=5)
    assert pos.shape == nrm.shape == inten.shape == (n, 3)
    assert pos.dtype == np.float32
    # intensity along the normal sums to L * A; each sample L A / n
    np.testing.assert_allclose(inten.sum(0), radiance * su * sv, rtol=1e-5)
    np.testing.assert_allclose(inten, np.broadcast_to(radiance * su * sv / n, (n, 3)), rtol=1e-5)
    np.testing.assert_allclose(nrm, np.broadcast_to(normal, (n, 3)), atol=1e-7)
    # on the rectangle's plane, inside it
    assert np.all(np.abs(pos[:, 2] - 2.5) < 1e-6)
    x, y = pos[:, 0] - 1.0, pos[:, 1] + 2.0
    assert np.all(np.abs(x) <= su / 2 + 1e-6) and np.all(np.abs(y) <= sv / 2 + 1e-6)
    # 32 samples on a 2 x 1 rectangle: a regular 8 x 4 grid of 0.25 m cells
    cells = np.floor((x + su / 2) / 0.25).astype(int) * 4 + np.floor((y + sv / 2) / 0.25).astype(int)
    assert np.array_equal(np.sort(cells), np.arange(32))


@pytest.mark.parametrize("n", [1, 5, 37, 167])
def test_rectangle_strata_irregular_count(n):
    """Any n: one sample per equal-area stratum of the layout (rows along v)."""
    su, sv = 1.156, 0.546
    center = np.array([2.0, 3.0, 2.709])
    pos, _, inten = conversions.area_light_to_oriented(center, (0, 0, -1), (1, 0, 0), su, sv,
                                                       "RECTANGLE", (1.55,) * 3, n, seed=2)
    t, b = conversions.orthonormal_frame(np.array([0.0, 0, -1]), np.array([1.0, 0, 0]))
    x, y = _local(pos, center, t, b)
    u, v = x / su + 0.5, y / sv + 0.5
    rows = conversions._rows_for(n, su / sv)
    ids = _strata_of(np.clip(u, 0, 1 - 1e-9), np.clip(v, 0, 1 - 1e-9), n, rows)
    assert np.array_equal(np.sort(ids), np.arange(n))
    np.testing.assert_allclose(inten.sum(0), 1.55 * su * sv, rtol=1e-5)


def test_tilted_rectangle_uses_orthogonalised_u_axis():
    normal = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    center = np.array([0.5, 0.5, 1.0])
    pos, nrm, _ = conversions.area_light_to_oriented(center, normal * 3, (1, 0, 1), 0.4, 0.2,
                                                     "RECTANGLE", (1, 1, 1), 50, seed=0)
    d = pos - center
    assert np.all(np.abs(d @ normal) < 1e-6)                      # in the plane
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1, atol=1e-6)
    u_axis = np.array([1.0, 0, 1]) - normal * (np.array([1.0, 0, 1]) @ normal)
    u_axis /= np.linalg.norm(u_axis)
    assert np.abs(d @ u_axis).max() <= 0.2 + 1e-6
    assert np.abs(d @ u_axis).max() > 0.15                        # spans size_u
    assert np.abs(d @ np.cross(normal, u_axis)).max() <= 0.1 + 1e-6


@pytest.mark.parametrize("shape,su,sv,area", [
    ("SQUARE", 0.7, 99.0, 0.49),
    ("DISK", 0.8, 99.0, math.pi * 0.16),
    ("ELLIPSE", 1.0, 0.5, math.pi * 0.5 * 0.25),
])
def test_other_shapes_energy_and_support(shape, su, sv, area):
    radiance = np.array([2.0, 2.0, 2.0])
    n = 400
    pos, _, inten = conversions.area_light_to_oriented((0, 0, 3), (0, 0, -1), (1, 0, 0), su, sv,
                                                       shape, radiance, n, seed=1)
    np.testing.assert_allclose(inten.sum(0), radiance * area, rtol=1e-5)
    assert np.isclose(conversions.area_of_shape(shape, su, sv), area)
    half_u = su / 2
    half_v = (su if shape in ("SQUARE", "DISK") else sv) / 2
    x, y = pos[:, 0].astype(np.float64), pos[:, 1].astype(np.float64)
    if shape == "SQUARE":
        assert np.all(np.abs(x) <= half_u + 1e-6) and np.all(np.abs(y) <= half_v + 1e-6)
    else:
        assert np.all((x / half_u) ** 2 + (y / half_v) ** 2 <= 1 + 1e-5)
        # equal-area strata: half of the samples inside the half-area ellipse
        inner = (x / half_u) ** 2 + (y / half_v) ** 2 < 0.5
        assert abs(inner.mean() - 0.5) < 0.03
        quadrant = (x > 0).astype(int) * 2 + (y > 0)
        assert np.all(np.abs(np.bincount(quadrant, minlength=4) - n / 4) <= 4)


def test_area_light_edge_cases():
    pos, nrm, inten = conversions.area_light_to_oriented((0, 0, 0), (0, 0, 1), (1, 0, 0), 1, 1,
                                                         "RECTANGLE", (1, 1, 1), 0)
    assert pos.shape == nrm.shape == inten.shape == (0, 3)
    with pytest.raises(ValueError, match="shape"):
        conversions.area_light_to_oriented((0, 0, 0), (0, 0, 1), (1, 0, 0), 1, 1, "TRIANGLE",
                                           (1, 1, 1), 4)
    with pytest.raises(ValueError, match="normal"):
        conversions.area_light_to_oriented((0, 0, 0), (0, 0, 0), (1, 0, 0), 1, 1, "SQUARE",
                                           (1, 1, 1), 4)
    a = conversions.area_light_to_oriented((0, 0, 0), (0, 0, 1), (1, 0, 0), 1, 1, "DISK", (1, 1, 1),
                                           16, seed=9)
    b = conversions.area_light_to_oriented((0, 0, 0), (0, 0, 1), (1, 0, 0), 1, 1, "DISK", (1, 1, 1),
                                           16, seed=9)
    c = conversions.area_light_to_oriented((0, 0, 0), (0, 0, 1), (1, 0, 0), 1, 1, "DISK", (1, 1, 1),
                                           16, seed=10)
    assert np.array_equal(a[0], b[0]) and not np.array_equal(a[0], c[0])


# --------------------------------------------------------------------------
# sun
# --------------------------------------------------------------------------
@pytest.mark.parametrize("angle", [math.radians(0.526), math.radians(10), math.radians(90)])
def test_sun_cone(angle):
    axis = np.array([0.3, -0.5, 0.8])
    axis_u = axis / np.linalg.norm(axis)
    e = np.array([5.0, 4.0, 3.0])
    n = 256
    d, irr = conversions.sun_to_directional(axis * 2, angle, e, n, seed=4)
    assert d.shape == irr.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6)
    cos = d.astype(np.float64) @ axis_u
    # every direction within angle/2 of the axis (float32 rounding allowed)
    assert np.all(np.arccos(np.clip(cos, -1, 1)) <= angle / 2 + 1e-3 * max(angle, 1e-3))
    np.testing.assert_allclose(irr.sum(0), e, rtol=1e-5)
    # uniform in solid angle: E[cos theta] = (1 + cos_max) / 2
    cos_max = math.cos(angle / 2)
    assert abs(cos.mean() - (1 + cos_max) / 2) < 0.01 * (1 - cos_max) + 1e-6
    # perpendicular irradiance is at least E cos(angle/2)
    assert np.all((irr.astype(np.float64) * cos[:, None]).sum(0) >= e * cos_max - 1e-4)


def test_sun_zero_angle_is_one_light():
    d, irr = conversions.sun_to_directional((0, 0, 2), 0.0, (1, 2, 3), 64)
    assert d.shape == (1, 3)
    np.testing.assert_allclose(d[0], (0, 0, 1))
    np.testing.assert_allclose(irr[0], (1, 2, 3))


# --------------------------------------------------------------------------
# sky
# --------------------------------------------------------------------------
@pytest.mark.parametrize("hemisphere", [False, True])
def test_sky_cosine_weighted_irradiance(hemisphere):
    radiance = np.array([0.3, 0.5, 0.9])
    n = 4096
    d, irr = conversions.uniform_sky_to_directional(radiance, n, seed=0, hemisphere=hemisphere)
    assert d.shape == irr.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6)
    omega = 2 * math.pi if hemisphere else 4 * math.pi
    np.testing.assert_allclose(irr.astype(np.float64).sum(0), radiance * omega, rtol=1e-6)
    # horizontal plane: sum_i E_i max(0, cos) = pi L (analytic), within 1 %
    e_up = (irr.astype(np.float64) * np.maximum(0, d[:, 2:3].astype(np.float64))).sum(0)
    np.testing.assert_allclose(e_up, math.pi * radiance, rtol=0.01)
    if hemisphere:
        assert d[:, 2].min() >= 0
    else:
        # any tilted plane too, and a downward plane gets the same
        for nrm in ([1, 1, 1], [0, 0, -1], [0.2, -0.9, 0.1]):
            nrm = np.array(nrm, np.float64) / np.linalg.norm(nrm)
            e = (irr.astype(np.float64) * np.maximum(0, d @ nrm)[:, None]).sum(0)
            np.testing.assert_allclose(e, math.pi * radiance, rtol=0.01)


# --------------------------------------------------------------------------
# procedural scenes
# --------------------------------------------------------------------------
SCENES = ["room_with_point_lights", "room_with_area_lights", "room_with_mixed_lights",
          "partition_room"]


def _build(name, **kw):
    return getattr(testscenes, name)(**kw)


@pytest.mark.parametrize("name", SCENES + ["tiny_scene"])
def test_scene_validates_and_is_deterministic(name):
    scene = _build(name)
    scene.validate()
    again = _build(name)
    for field in ("tri_vertices", "omni_position", "omni_intensity", "oriented_position",
                  "directional_direction"):
        assert np.array_equal(getattr(scene, field), getattr(again, field)), field
    # shading normals = face normals, unit
    fn = face_normals(scene.tri_vertices)
    np.testing.assert_allclose(scene.tri_normals, np.repeat(fn[:, None], 3, 1), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(fn, axis=1), 1, atol=1e-5)
    assert len(scene.mat_names) == scene.mat_diffuse.shape[0]
    assert np.all(scene.mat_diffuse + scene.mat_specular <= 1)


def _light_points(scene):
    return np.concatenate([scene.omni_position, scene.oriented_position]).astype(np.float64)


@pytest.mark.parametrize("name", SCENES)
def test_lights_inside_room_outside_boxes(name):
    scene = _build(name, n_lights=3000) if name != "room_with_mixed_lights" else _build(name)
    layout = testscenes.scene_layout(name)
    p = _light_points(scene)
    assert len(p) > 0
    margin = 5e-3
    assert np.all(p > layout["room_lo"] + margin) and np.all(p < layout["room_hi"] - margin)
    lo, hi = layout["box_lo"], layout["box_hi"]
    inside = np.all((p[:, None] > lo[None] - margin) & (p[:, None] < hi[None] + margin), axis=2)
    assert not inside.any()
    # the scene's triangles stay within the room (boxes may poke 1 cm into floor/walls)
    vmin, vmax = scene.bounds()
    assert np.all(vmin >= layout["room_lo"] - 0.011) and np.all(vmax <= layout["room_hi"] + 0.011)


@pytest.mark.parametrize("name", SCENES)
def test_no_coplanar_touching_faces(name):
    """No two boxes (nor a box and a room surface inside the room) have
    overlapping coplanar faces."""
    layout = testscenes.scene_layout(name)
    lo, hi = layout["box_lo"], layout["box_hi"]
    planes_lo = np.concatenate([lo, layout["room_lo"][None]])
    planes_hi = np.concatenate([hi, layout["room_hi"][None]])
    b = lo.shape[0]
    for axis in range(3):
        others = [k for k in range(3) if k != axis]
        faces = np.concatenate([planes_lo[:, axis], planes_hi[:, axis]])
        owner = np.concatenate([np.arange(b + 1)] * 2)
        same = np.abs(faces[:, None] - faces[None]) < 1e-6
        diff_owner = owner[:, None] != owner[None]
        # rectangles overlap (with positive area) in the other two axes
        olo = np.maximum(planes_lo[owner][:, None, others], planes_lo[owner][None, :, others])
        ohi = np.minimum(planes_hi[owner][:, None, others], planes_hi[owner][None, :, others])
        overlap = np.all(ohi - olo > 1e-6, axis=2)
        # a box face on a room plane counts only if it lies inside the room
        inside_room = (faces > layout["room_lo"][axis] - 1e-6) & (faces < layout["room_hi"][axis] + 1e-6)
        bad = same & diff_owner & overlap & inside_room[:, None] & inside_room[None]
        assert not bad.any(), (axis, np.argwhere(bad)[:4])


@pytest.mark.parametrize("name", SCENES)
def test_boxes_are_closed_and_face_outwards(name):
    """Triangles inside the room's interior belong to boxes: their normals
    point away from the centre of the box whose surface they lie on."""
    scene = _build(name) if name == "room_with_mixed_lights" else _build(name, n_lights=10)
    layout = testscenes.scene_layout(name)
    c = scene.tri_vertices.mean(1).astype(np.float64)
    n = scene.tri_normals[:, 0].astype(np.float64)
    lo, hi = layout["box_lo"], layout["box_hi"]
    within = np.all((c[:, None] >= lo[None] - 1e-5) & (c[:, None] <= hi[None] + 1e-5), axis=2)
    gap = np.minimum(np.abs(c[:, None] - lo[None]), np.abs(hi[None] - c[:, None])).min(axis=2)
    on_box = within & (gap < 1e-5)                  # on the surface of box k (T, B)
    assert np.all(on_box.sum(1) <= 1)
    box_tris = on_box.any(1)
    assert box_tris.sum() == 12 * lo.shape[0]
    k = np.argmax(on_box, axis=1)[box_tris]
    centre = 0.5 * (lo + hi)[k]
    assert np.all(np.einsum("ij,ij->i", n[box_tris], c[box_tris] - centre) > 0)
    # the other (room) triangles face the room's centre
    room_c = 0.5 * (layout["room_lo"] + layout["room_hi"])
    assert np.all(np.einsum("ij,ij->i", n[~box_tris], room_c - c[~box_tris]) > 0)


@pytest.mark.parametrize("name", SCENES)
def test_camera_sees_the_room(name):
    scene = _build(name) if name == "room_with_mixed_lights" else _build(name, n_lights=10)
    layout = testscenes.scene_layout(name)
    eye = scene.camera_to_world[:3, 3]
    assert np.all(eye > layout["room_lo"]) and np.all(eye < layout["room_hi"])
    assert not np.any(np.all((eye > layout["box_lo"]) & (eye < layout["box_hi"]), axis=1))
    assert abs(scene.camera_fov - math.radians(60)) < 1e-6
    # centres of the boxes project into the image (at least half of them)
    world_to_cam = np.linalg.inv(scene.camera_to_world)
    centres = 0.5 * (layout["box_lo"] + layout["box_hi"])
    pc = centres @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    t = math.tan(scene.camera_fov / 2)
    aspect = scene.width / scene.height
    visible = (pc[:, 2] < 0) & (np.abs(pc[:, 0] / -pc[:, 2]) < t) & (np.abs(pc[:, 1] / -pc[:, 2]) < t / aspect)
    assert visible.mean() >= 0.5


@pytest.mark.parametrize("n", [1, 1000, 12345, 64000])
def test_point_room_total_intensity_fixed(n):
    scene = testscenes.room_with_point_lights(n_lights=n)
    assert scene.n_omni == n and scene.n_oriented == 0 and scene.n_directional == 0
    assert scene.n_triangles == 120
    np.testing.assert_allclose(scene.omni_intensity.astype(np.float64).sum(0),
                               testscenes.TOTAL_OMNI_INTENSITY, rtol=1e-4)
    assert np.all(scene.omni_intensity > 0)
    assert np.all(scene.omni_spot_cos_half < -1)
    # near the ceiling, well above every box
    z = scene.omni_position[:, 2]
    layout = testscenes.scene_layout("room_with_point_lights")
    assert z.min() > layout["box_hi"][:, 2].max() + 0.5 and z.max() < 2.95


def test_point_room_glossy_table():
    scene = testscenes.room_with_point_lights(n_lights=10)
    glossy = np.flatnonzero(scene.mat_specular.max(1) > 0)
    assert len(glossy) == 1 and 30 <= scene.mat_exponent[glossy[0]] <= 100
    assert np.any(scene.tri_material == glossy[0])


def test_area_room_energy():
    scene = testscenes.room_with_area_lights(n_lights=2001)
    assert scene.n_oriented == 2001 and scene.n_omni == 0
    np.testing.assert_allclose(scene.oriented_intensity.astype(np.float64).sum(0),
                               testscenes.AREA_PANEL_RADIANCE * 6 * 1.2 * 0.6, rtol=1e-4)
    np.testing.assert_allclose(scene.oriented_normal, np.broadcast_to([0, 0, -1], (2001, 3)))


def test_mixed_room_has_every_kind_and_window():
    scene = testscenes.room_with_mixed_lights()
    assert scene.n_omni > 0 and scene.n_oriented > 0 and scene.n_directional > 0
    assert np.all(scene.directional_direction[:, 2] >= 0)
    assert np.all(scene.world_color > 0)
    # the sun's directions enter through the window: a ray from the window's
    # centre towards the sun leaves the room through the opening plane y = 0
    x0, x1, z0, z1 = testscenes.WINDOW
    sun = testscenes.SUN_DIRECTION / np.linalg.norm(testscenes.SUN_DIRECTION)
    assert sun[1] < 0 and sun[2] > 0
    # the sun patch: a ray from the window's centre into the room hits the floor inside
    s = 0.5 * (z0 + z1) / sun[2]
    hit = np.array([0.5 * (x0 + x1), 0.0, 0.5 * (z0 + z1)]) - s * sun
    assert 0 < hit[0] < 8 and 0 < hit[1] < 6


def test_partition_room_lights_mostly_behind_partitions():
    scene = testscenes.partition_room(n_lights=2000)
    x = scene.omni_position[:, 0]
    behind = x > 2.86
    assert behind.mean() >= 0.85
    power = scene.omni_intensity.astype(np.float64).sum(1)
    assert power[behind].sum() / power.sum() >= 0.9
    eye = scene.camera_to_world[:3, 3]
    assert eye[0] < 2.74


def test_tiny_scene():
    scene = testscenes.tiny_scene()
    assert scene.n_triangles == 6
    assert scene.n_omni == scene.n_oriented == scene.n_directional == 1
