"""Texture Coordinate's Window (camera.world_to_window) is the inverse of
the camera's own rays (camera.generate_rays): a point anywhere along the
ray through image position (px, py) maps to (px / w, 1 - py / h, 0), for a
perspective camera with shift, an orthographic one and a viewport
(view / window matrices) camera."""

import types

import numpy as np
import pytest

from lightcuts_core import camera


def _scene(kind):
    m = camera.look_at((0.4, -5.0, 2.5), (0.0, 0.0, 0.5))
    s = types.SimpleNamespace(width=64, height=48, camera_shift=np.array([0.07, -0.04]), camera_to_world=m,
                              camera_type=kind, camera_fov=0.8, camera_ortho_scale=4.5, camera_window_matrix=None,
                              camera_view_matrix=None)
    if kind == "MATRIX":
        s.camera_type = "PERSP"
        near, far, t = 0.1, 100.0, np.tan(0.4)
        a = 48 / 64
        s.camera_window_matrix = np.array([[1 / t, 0, 0.05, 0], [0, 1 / (t * a), -0.03, 0],
                                           [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
                                           [0, 0, -1, 0]])
        s.camera_view_matrix = np.linalg.inv(m)
    return s


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO", "MATRIX"])
def test_window_inverts_the_camera_rays(kind):
    scene = _scene(kind)
    rng = np.random.default_rng(3)
    px, py = rng.uniform(0, 64, 200), rng.uniform(0, 48, 200)
    origin, direction = camera.generate_rays(scene, px, py)
    t = rng.uniform(0.5, 20.0, 200)[:, None]
    points = origin.astype(np.float64) + t * direction.astype(np.float64)
    window = camera.world_to_window(scene, points)
    np.testing.assert_allclose(window[:, 0], px / 64, atol=2e-5)
    np.testing.assert_allclose(window[:, 1], 1 - py / 48, atol=2e-5)
    assert np.all(window[:, 2] == 0)


def test_panorama_has_no_window():
    scene = _scene("PERSP")
    scene.camera_type = "PANO"
    assert camera.world_to_window(scene, np.zeros((3, 3))) is None
