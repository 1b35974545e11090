"""Cycles' compact ray differentials (lightcuts_core/ray_differentials.py)
and the Wireframe's Pixel Size (svm/wireframe.h): the camera rays' dD by
hand at the image centre, dP at the camera hits = dP_0 + dD * distance
from the camera (specular.trace_camera_paths), the pixel width's
projection on the plane normal to the view by hand, and the wire of a
Pixel Size (Against Cycles: the converter scene ``wireframe_pixel``.)"""

import math

import numpy as np

from lightcuts_core import ray_differentials as rd
from lightcuts_core import node_programs as sn
from lightcuts_core import testscenes


def test_camera_dD_at_the_centre_by_hand():
    """A perspective camera's ray through the image centre: the step of one
    pixel on the z = 1 image plane is p = 2 tan(fov / 2) / max(W, H), so
    |normalize(c + p x) - c| = sqrt(2 - 2 / sqrt(1 + p^2)) for both axes;
    dP_0 = 0 (a pinhole)."""
    scene = testscenes.tiny_scene(64, 48)
    dp0, dd = rd.camera_differentials(scene, np.array([32.0]), np.array([24.0]))
    p = 2 * math.tan(0.5 * scene.camera_fov) / 64
    assert abs(float(dd[0]) - math.sqrt(2 - 2 / math.sqrt(1 + p * p))) < 1e-6 * p + 1e-7
    assert float(dp0[0]) == 0.0
    # off-centre the step shrinks (the same raster step spans a smaller angle)
    _, dd_edge = rd.camera_differentials(scene, np.array([0.0]), np.array([0.0]))
    assert float(dd_edge[0]) < float(dd[0]) * 0.95


def test_orthographic_camera_has_dP_the_pixel_width():
    scene = testscenes.tiny_scene(64, 48)
    scene.camera_type, scene.camera_ortho_scale = "ORTHO", 6.4
    dp0, dd = rd.camera_differentials(scene, np.array([10.0, 40.0]), np.array([5.0, 30.0]))
    np.testing.assert_allclose(dp0, [0.1, 0.1], rtol=1e-5)    # ortho_scale / max(W, H)
    np.testing.assert_allclose(dd, [0.0, 0.0], atol=1e-7)


def test_camera_hits_get_dP_of_their_distance():
    """trace_camera_paths hands surface_points dP = dP_0 + dD |hit - camera|
    at the camera hits (Cycles: nearclip dD, then + t dD)."""
    from lightcuts_core.raytrace import Tracer
    from lightcuts_core.render import surface_points
    from lightcuts_core.specular import trace_camera_paths
    from lightcuts_core.camera import generate_rays
    from lightcuts_core.scene import face_normals
    scene = testscenes.tiny_scene(16, 12)
    px, py = np.meshgrid(np.arange(16) + 0.5, np.arange(12) + 0.5)
    px, py = px.ravel(), py.ravel()
    origin, direction = generate_rays(scene, px, py)
    diffs = rd.camera_differentials(scene, px, py)
    seen = []

    def recording(scene_, geo, org, dirn, hits, **kw):
        if not seen:
            seen.append((np.asarray(org, np.float64) + dirn * hits.t[:, None], hits.tri >= 0, kw.get("dP"),
                         kw.get("min_ray_pdf")))
        return surface_points(scene_, geo, org, dirn, hits, **kw)

    tracer = Tracer(scene.tri_vertices)
    trace_camera_paths(scene, tracer, face_normals(scene.tri_vertices), origin, direction, recording,
                       differentials=diffs)
    position, hit, dp, min_pdf = seen[0]
    assert np.all(min_pdf == np.inf)      # (Cycles' min_ray_pdf from the camera: the Bevel's rule)
    assert hit.sum() > 100 and dp is not None
    distance = np.linalg.norm(position[hit] - origin[hit], axis=1)
    np.testing.assert_allclose(dp[hit], diffs[0][hit] + diffs[1][hit] * distance, rtol=1e-5)


def test_pixel_width_by_hand():
    """Ng = z: make_orthonormals gives a = (1, -1, 0) / sqrt 2, b = (1, 1, 0) /
    sqrt 2; seen along z both steps lie in the view plane (w = dP); seen
    along x each loses its x part: w = dP sqrt(1 - 1/2)."""
    ng = np.array([[0, 0, 1.0]] * 3)
    wi = np.array([[0, 0, 1.0], [1.0, 0, 0], [math.sin(0.3), 0, math.cos(0.3)]])
    w = rd.pixel_width(np.array([0.1, 0.1, 0.2]), ng, wi)
    np.testing.assert_allclose(w, [0.1, 0.1 * math.sqrt(0.5), 0.2 * math.sqrt(1 - math.sin(0.3) ** 2 / 2)],
                               rtol=1e-6)
    np.testing.assert_allclose(rd.pixel_width(np.array([0.1]), -ng[:1], wi[1:2]), [0.1 * math.sqrt(0.5)],
                               rtol=1e-6)   # (either side of the face)


def _pixel_fac(points, size, dp):
    points = np.asarray(points, np.float32)
    tri = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]], np.float32)
    up = np.tile(np.array([[0, 0, 1.0]], np.float32), (len(points), 1))
    ctx = sn.Context(len(points), points, up, up, up, None, lambda name: None,
                     triangles_fn=lambda: np.repeat(tri[None], len(points), axis=0), dP=dp)
    return sn.OPS["wireframe"].fn(ctx, [size], {"pixel_size": True})[0]


def test_pixel_size_wire():
    """Seen head-on with dP = 0.05 m, Size 4 px is 0.2 m: 1 within 0.1 of an
    edge; twice the dP, twice as wide; no differential: no wire."""
    points = [(0.5, 0.09, 0), (0.5, 0.11, 0), (0.5, 0.19, 0), (0.5, 0.21, 0)]
    np.testing.assert_array_equal(_pixel_fac(points, [4.0], np.full(4, 0.05, np.float32)), [1, 0, 0, 0])
    np.testing.assert_array_equal(_pixel_fac(points, [4.0], np.full(4, 0.1, np.float32)), [1, 1, 1, 0])
    np.testing.assert_array_equal(_pixel_fac(points, [4.0], None), [0, 0, 0, 0])
