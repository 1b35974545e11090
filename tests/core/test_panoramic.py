"""Panoramic cameras (camera.py): for each type the rays through pixel
centres are those of Cycles' formulas (intern/cycles/kernel/camera/
projection.h, written out here per pixel from the formulas, with Cycles'
panorama-to-camera matrices of blender/camera.cpp), pixels outside a
fisheye's circle or the mirror ball have no ray (black, alpha 1 as Cycles
leaves them, no cut, the passes' miss values), the Depth pass is the
distance, and the fields are validated and saved."""

import dataclasses
import math

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.camera import aperture_positions, generate_rays, look_at, thin_lens_rays
from lightcuts_core.render import RenderSettings, render
from lightcuts_core.scene import SceneError, load_scene, save_scene

W, H = 24, 16
CAMERA = look_at((0.3, -1.2, 1.1), (0.0, 0.5, 0.6))
TYPES = {
    "EQUIRECTANGULAR": dict(camera_latitude_min=math.radians(-70), camera_latitude_max=math.radians(50),
                            camera_longitude_min=math.radians(-150), camera_longitude_max=math.radians(100),
                            camera_shift=np.array([0.04, -0.03])),
    "FISHEYE_EQUIDISTANT": dict(camera_fisheye_fov=math.radians(170)),
    "FISHEYE_EQUISOLID": dict(camera_fisheye_fov=math.radians(180), camera_fisheye_lens=9.0,
                              camera_sensor_width=36.0, camera_sensor_height=24.0),
    "MIRRORBALL": dict(),
    "FISHEYE_LENS_POLYNOMIAL": dict(camera_fisheye_fov=math.radians(150), camera_sensor_width=30.0,
                                    camera_sensor_height=20.0, camera_fisheye_polynomial_k0=0.001,
                                    camera_fisheye_polynomial_k1=-0.1, camera_fisheye_polynomial_k2=0.0005,
                                    camera_fisheye_polynomial_k3=-2e-5, camera_fisheye_polynomial_k4=1e-7),
    "EQUIANGULAR_CUBEMAP_FACE": dict(camera_shift=np.array([-0.05, 0.02])),
    "CENTRAL_CYLINDRICAL": dict(camera_cylinder_u_min=-2.0, camera_cylinder_u_max=1.5, camera_cylinder_v_min=-1.2,
                                camera_cylinder_v_max=0.4),
}
# Cycles' panorama frame -> Blender's camera frame (blender_camera_matrix's
# rows: camera = M @ pano)
PANO_TO_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
BALL_TO_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def _scene(kind, width=W, height=H, **extra):
    base = testscenes.tiny_scene(width, height)
    return dataclasses.replace(base, camera_to_world=CAMERA, camera_type="PANO", camera_panorama_type=kind,
                               **{**TYPES[kind], **extra}).validate()


def _cycles_direction(scene, x, y):
    """Cycles' camera ray direction of raster position (x, y) (y up from the
    bottom edge) in world space, or None (zero: no ray), one pixel at a time."""
    pano = _cycles_panorama(scene, x, y)
    if pano is None:
        return None
    d, m = pano
    world = np.asarray(scene.camera_to_world)[:3, :3] @ (m @ np.asarray(d))
    return world / np.linalg.norm(world)


def _cycles_panorama(scene, x, y):
    """(direction in Cycles' panorama frame, its matrix to the camera frame)
    of raster position (x, y), or None."""
    u = x / scene.width + scene.camera_shift[0]            # the viewplane [0,1]^2 + shift
    v = y / scene.height + scene.camera_shift[1]
    kind = scene.camera_panorama_type
    m = PANO_TO_CAMERA
    if kind == "EQUIRECTANGULAR":
        rng = (scene.camera_longitude_min - scene.camera_longitude_max, -scene.camera_longitude_min,
               scene.camera_latitude_min - scene.camera_latitude_max, -scene.camera_latitude_min + math.pi / 2)
        phi, theta = rng[0] * u + rng[1], rng[2] * v + rng[3]
        d = (math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta))
    elif kind == "CENTRAL_CYLINDRICAL":
        # (Cycles' range: (-u_min, -u_max, v_min, v_max); theta = mix(range.x, range.y, u))
        rng = (-scene.camera_cylinder_u_min, -scene.camera_cylinder_u_max, scene.camera_cylinder_v_min,
               scene.camera_cylinder_v_max)
        theta = rng[0] + (rng[1] - rng[0]) * u
        d = (math.cos(theta), math.sin(theta), rng[2] + (rng[3] - rng[2]) * v)
    elif kind == "EQUIANGULAR_CUBEMAP_FACE":
        u = 1.0 - u
        d = (1.0, math.tan(u * math.pi / 2 - math.pi / 4), math.tan(v * math.pi / 2 - math.pi / 4))
    elif kind in ("FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID", "FISHEYE_LENS_POLYNOMIAL"):
        if kind == "FISHEYE_LENS_POLYNOMIAL":
            u, v = (u - 0.5) * scene.camera_sensor_width, (v - 0.5) * scene.camera_sensor_height
            r = math.sqrt(u * u + v * v)
            k = [getattr(scene, f"camera_fisheye_polynomial_k{i}") for i in range(5)]
            theta = -(k[0] + k[1] * r + k[2] * r ** 2 + k[3] * r ** 3 + k[4] * r ** 4)
            if abs(theta) > 0.5 * scene.camera_fisheye_fov:
                return None
        elif kind == "FISHEYE_EQUIDISTANT":
            u, v = (u - 0.5) * 2, (v - 0.5) * 2
            r = math.sqrt(u * u + v * v)
            if r > 1:
                return None
            theta = r * scene.camera_fisheye_fov * 0.5
        else:
            u, v = (u - 0.5) * scene.camera_sensor_width, (v - 0.5) * scene.camera_sensor_height
            r = math.sqrt(u * u + v * v)
            if r > 2 * scene.camera_fisheye_lens * math.sin(scene.camera_fisheye_fov * 0.25):
                return None
            theta = 2 * math.asin(r / (2 * scene.camera_fisheye_lens))
        phi = math.acos(u / r) if r != 0 else math.acos(0.0)
        if v < 0:
            phi = -phi
        d = (math.cos(theta), -math.cos(phi) * math.sin(theta), math.sin(phi) * math.sin(theta))
    else:
        n = np.array([2 * u - 1, 0.0, 2 * v - 1])
        if n[0] ** 2 + n[2] ** 2 > 1:
            return None
        n[1] = -math.sqrt(max(1 - n[0] ** 2 - n[2] ** 2, 0.0))
        i = np.array([0.0, -1.0, 0.0])
        d = 2 * n.dot(i) * n - i
        m = BALL_TO_CAMERA
    return np.asarray(d, np.float64), m


@pytest.mark.parametrize("kind", sorted(TYPES))
def test_pixel_centre_rays_are_cycles(kind):
    scene = _scene(kind)
    ys, xs = np.mgrid[0:H, 0:W]
    px, py = xs.ravel() + 0.5, ys.ravel() + 0.5
    origin, direction = generate_rays(scene, px, py)
    np.testing.assert_allclose(origin, np.broadcast_to(CAMERA[:3, 3], origin.shape), atol=1e-6)
    missing = 0
    for k in range(px.size):
        want = _cycles_direction(scene, px[k], H - py[k])   # (Cycles' raster y counts from the bottom)
        if want is None:
            missing += 1
            assert not direction[k].any(), (kind, px[k], py[k], direction[k])
        else:
            np.testing.assert_allclose(direction[k], want, atol=2e-6, err_msg=f"{kind} pixel {k}")
    if kind in ("EQUIRECTANGULAR", "EQUIANGULAR_CUBEMAP_FACE", "CENTRAL_CYLINDRICAL"):
        assert missing == 0
    else:
        assert 0 < missing < px.size // 2, missing   # the corners outside the circle


def test_fisheye_view_axis_is_the_camera_axis():
    # the centre of an equidistant fisheye looks down the camera's -Z; a
    # pixel at the circle's right edge 85 degrees off it, to the right
    scene = _scene("FISHEYE_EQUIDISTANT", 24, 24)
    _, d = generate_rays(scene, np.array([12.0, 24.0]), np.array([12.0, 12.0]))
    np.testing.assert_allclose(d[0], -CAMERA[:3, 2], atol=1e-6)
    assert abs(math.degrees(math.acos(d[1] @ -CAMERA[:3, 2])) - 85.0) < 1e-4
    assert d[1] @ CAMERA[:3, 0] > 0.99


def test_pixels_outside_the_circle_are_black_with_no_cut():
    scene = _scene("FISHEYE_EQUIDISTANT", world_color=np.array([0.3, 0.4, 0.5], np.float32))
    res = render(scene, RenderSettings(spp=1, error=0.02, aovs=("depth", "position")))
    ys, xs = np.mgrid[0:H, 0:W]
    _, d = generate_rays(scene, xs.ravel() + 0.5, ys.ravel() + 0.5)
    outside = ~d.any(axis=1).reshape(H, W)
    assert outside.sum() > 20
    assert np.all(res.radiance[outside] == 0)                 # no background either
    assert np.all(res.alpha[outside] == 1.0)                  # (Cycles 5.0.1: alpha 1)
    assert np.all(res.cut_size[outside] == 0) and np.all(res.shadow_rays[outside] == 0)
    assert np.all(res.aovs.depth[outside] == 1e10) and np.all(res.aovs.position[outside] == 0)
    inside = ~outside
    lit = res.radiance[inside].max(axis=-1) > 0
    assert lit.mean() > 0.5                                   # the room inside the circle
    assert np.all(res.radiance[inside][~lit] >= 0)


def test_panoramic_depth_is_the_distance():
    scene = _scene("EQUIRECTANGULAR")
    res = render(scene, RenderSettings(spp=1, error=0.02, aovs=("depth", "position")))
    hit = res.aovs.depth[..., 0] < 1e9
    assert hit.mean() > 0.3
    dist = np.linalg.norm(res.aovs.position[hit].astype(np.float64) - CAMERA[:3, 3], axis=-1)
    np.testing.assert_allclose(res.aovs.depth[hit][:, 0], dist, rtol=1e-5)


def test_panoramic_render_equals_the_exact_reference_at_error_zero():
    scene = _scene("FISHEYE_EQUISOLID")
    ref = render(scene, RenderSettings(spp=1, reference=True))
    lc = render(scene, RenderSettings(spp=1, error=0.0, block_cuts=False, visibility_grid=False))
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=1e-4, atol=1e-6)


def test_panoramic_fields_are_saved(tmp_path):
    scene = _scene("EQUIRECTANGULAR")
    save_scene(tmp_path / "s.npz", scene)
    back = load_scene(tmp_path / "s.npz")
    for name in ("camera_type", "camera_panorama_type", "camera_latitude_min", "camera_latitude_max",
                 "camera_longitude_min", "camera_longitude_max", "camera_fisheye_fov", "camera_fisheye_lens",
                 "camera_sensor_width", "camera_sensor_height"):
        assert getattr(back, name) == getattr(scene, name), name
    px, py = np.array([3.5, 20.5]), np.array([2.5, 9.5])
    np.testing.assert_array_equal(generate_rays(back, px, py)[1], generate_rays(scene, px, py)[1])


@pytest.mark.parametrize("kind,fields,what", [
    ("CUBEMAP", {}, "camera_panorama_type"),
    ("FISHEYE_EQUIDISTANT", {"camera_fisheye_fov": 0.0}, "camera_fisheye_fov"),
    ("FISHEYE_EQUISOLID", {"camera_fisheye_lens": -1.0}, "camera_fisheye_lens"),
    ("EQUIRECTANGULAR", {"camera_latitude_max": -70 * math.pi / 180}, "camera_latitude"),
    ("MIRRORBALL", {"camera_window_matrix": np.eye(4), "camera_view_matrix": np.eye(4)},
     "camera_window_matrix"),
])
def test_bad_panoramic_fields_are_refused(kind, fields, what):
    base = testscenes.tiny_scene(W, H)
    extra = TYPES.get(kind, {})
    with pytest.raises(SceneError, match=what):
        dataclasses.replace(base, camera_type="PANO", camera_panorama_type=kind,
                            **{**extra, **fields}).validate()


@pytest.mark.parametrize("kind", ["EQUIRECTANGULAR", "FISHEYE_EQUISOLID", "MIRRORBALL"])
def test_depth_of_field_rays_are_cycles(kind):
    """Cycles' camera_sample_panorama with an aperture, in its panorama
    frame: Pfocus = D focus, U = normalize((1,0,0) - D.x D), V =
    normalize(cross(D, U)), P = U lens.x + V lens.y, D' = normalize(Pfocus - P);
    then to the world by the camera's matrix (a 5-bladed rotated aperture:
    a mirrored V would show)."""
    scene = _scene(kind, camera_aperture_radius=0.2, camera_focus_distance=2.5, camera_aperture_blades=5,
                   camera_aperture_rotation=0.4)
    ys, xs = np.mgrid[0:H, 0:W]
    px, py = xs.ravel() + 0.5, ys.ravel() + 0.5
    o, d = generate_rays(scene, px, py)
    rng = np.random.default_rng(3)
    lens_uv = rng.random((px.size, 2))
    lo, ld = thin_lens_rays(scene, o, d, lens_uv)
    lens = aperture_positions(lens_uv, 5, 0.4) * 0.2
    rot = np.asarray(scene.camera_to_world)[:3, :3]
    eye = np.asarray(scene.camera_to_world)[:3, 3]
    checked = 0
    for k in range(px.size):
        pano = _cycles_panorama(scene, px[k], H - py[k])
        if pano is None:
            assert not ld[k].any()
            continue
        dd, m = pano
        dd = dd / np.linalg.norm(dd)
        pfocus = dd * 2.5
        u = np.array([1.0, 0.0, 0.0]) - dd[0] * dd
        u /= np.linalg.norm(u)
        v = np.cross(dd, u)
        v /= np.linalg.norm(v)
        p = u * lens[k, 0] + v * lens[k, 1]
        dn = (pfocus - p) / np.linalg.norm(pfocus - p)
        np.testing.assert_allclose(lo[k], eye + rot @ (m @ p), atol=2e-6)
        np.testing.assert_allclose(ld[k], rot @ (m @ dn), atol=2e-6)
        checked += 1
    assert checked > px.size // 4
