"""The Bevel node's normal (lightcuts_core/bevel.py, Cycles' svm_bevel):
the cubic profile's sampling by hand, a flat face's normal unchanged, an
edge's normals blended within Radius only (45 degrees on the edge, the
face's beyond), other objects ignored, the backfacing and Normal-input
rules. (Against Cycles: the converter scene ``bevel``.)"""

import math

import numpy as np
import pytest

from lightcuts_core import ambient_occlusion as ao
from lightcuts_core import bevel
from lightcuts_core import node_programs as sn
from lightcuts_core.raytrace import Tracer

UP = np.array([0.0, 0.0, 1.0])


def _quad(a, b, c, d):
    a, b, c, d = (np.asarray(p, np.float32) for p in (a, b, c, d))
    return [np.stack([a, b, c]), np.stack([a, c, d])]


def _occluder(tris, objects):
    tris = np.stack(tris).astype(np.float32)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return ao.Occluder(Tracer(tris, threads=1), 1e-4, tris, np.repeat(n[:, None], 3, axis=1).astype(np.float32),
                       np.asarray(objects, np.int32))


def _edge(extra=()):
    """A floor z = 0 (x < 0) and a wall x = 0 (z > 0) rising from its edge,
    one object (0), normals +z and -x (both facing the corner's inside);
    extra: triangles of object 1."""
    tris = _quad((-5, -5, 0), (0, -5, 0), (0, 5, 0), (-5, 5, 0))
    tris += _quad((0, -5, 0), (0, -5, 5), (0, 5, 5), (0, 5, 0))[::1]
    objects = [0] * len(tris) + [1] * len(extra)
    return tris + list(extra), objects


def test_cubic_sample_inverts_the_profile_cdf():
    xi = np.linspace(0.02, 0.98, 49)
    r, h = bevel.cubic_sample(np.full(49, 2.0), xi)
    x = r / 2.0
    np.testing.assert_allclose(10 * x**2 - 20 * x**3 + 15 * x**4 - 4 * x**5, xi, atol=1e-5)
    np.testing.assert_allclose(h * h + r * r, 4.0, rtol=1e-6)      # (float32, as Cycles)
    # the pdf integrates to 1 over the disk: int 2 pi r pdf(r) dr
    rr = np.linspace(0, 2.0, 20001)
    assert abs(np.trapz(2 * math.pi * rr * bevel.cubic_pdf(2.0, rr), rr) - 1.0) < 1e-6


def _bevel(occ, tri, pos, n, ng, radius, samples=8, back=None):
    p = len(pos)
    back = np.zeros(p, bool) if back is None else back
    return bevel.bevel_normal(occ, np.asarray(tri), np.asarray(pos, np.float64), np.tile(n, (p, 1)),
                              np.tile(ng, (p, 1)), back, np.full(p, radius), samples)


def test_a_flat_face_keeps_its_normal_and_far_from_the_edge_too():
    tris, objects = _edge()
    occ = _occluder(tris, objects)
    rng = np.random.default_rng(1)
    pos = np.stack([rng.uniform(-4, -0.31, 200), rng.uniform(-4, 4, 200), np.zeros(200)], 1)
    out = _bevel(occ, np.zeros(200, int), pos, UP, UP, 0.3)
    np.testing.assert_allclose(out, np.tile(UP, (200, 1)), atol=1e-6)


def test_on_the_edge_the_normal_turns_half_way():
    """Points on the floor at distance d from the wall: within Radius the
    normal leans towards the wall's (-x), the more the nearer; on the edge
    about 45 degrees (the mean over 400 points: the estimate's noise)."""
    tris, objects = _edge()
    occ = _occluder(tris, objects)
    rng = np.random.default_rng(2)
    lean = []
    for d in (0.0, 0.1, 0.2):
        pos = np.stack([np.full(400, -d), rng.uniform(-4, 4, 400), np.zeros(400)], 1)
        out = _bevel(occ, np.zeros(400, int), pos, UP, UP, 0.3, samples=16)
        lean.append(np.degrees(np.arctan2(-out[:, 0], out[:, 2])).mean())
    assert 40.0 < lean[0] < 50.0, lean
    assert lean[0] > lean[1] > lean[2] > 0.0, lean


def test_other_objects_are_not_beveled():
    """A box of another object on the floor near the points changes nothing."""
    box = _quad((-1.0, -5, 0), (-1.0, 5, 0), (-1.0, 5, 1), (-1.0, -5, 1))
    plain, objects = _edge()
    with_box, objects_box = _edge(box)
    pos = np.stack([np.full(50, -1.1), np.linspace(-3, 3, 50), np.zeros(50)], 1)
    a = _bevel(_occluder(plain, objects), np.zeros(50, int), pos, UP, UP, 0.3)
    b = _bevel(_occluder(with_box, objects_box), np.zeros(50, int), pos, UP, UP, 0.3)
    np.testing.assert_allclose(a, b, atol=1e-6)
    np.testing.assert_allclose(a, np.tile(UP, (50, 1)), atol=1e-6)


def test_backfacing_and_the_normal_input():
    tris, objects = _edge()
    occ = _occluder(tris, objects)
    pos = np.array([[-0.02, 0.0, 0.0]])
    front = _bevel(occ, [0], pos, UP, UP, 0.3, samples=64)
    assert front[0, 0] < -0.3      # (it leans towards the wall: 45 degrees in expectation)
    # seen from behind (sd->N = sd->Ng = -z: the disk's frame of -Ng) the
    # sum of the hits' normals is negated
    behind = _bevel(occ, [0], pos, -UP, -UP, 0.3, samples=64, back=np.array([True]))
    unflipped = _bevel(occ, [0], pos, -UP, -UP, 0.3, samples=64, back=np.array([False]))
    np.testing.assert_allclose(behind, -unflipped, atol=1e-6)
    assert behind[0, 2] < 0

    # the op: N_in + (N_bevel - sd->N), normalised; no occluder: sd->N
    def ctx(occluder):
        c = sn.Context(1, pos.astype(np.float32), UP[None].astype(np.float32), UP[None].astype(np.float32),
                       UP[None].astype(np.float32), None, lambda name: None)
        c.occluder, c.tri = occluder, np.array([0])
        return c
    n_in = np.array([[0.0, 0.6, 0.8]], np.float32)
    out = sn.OPS["bevel"].fn(ctx(occ), [[0.3], n_in], {"samples": 64})[0]
    want = n_in + (front - UP)
    np.testing.assert_allclose(out, want / np.linalg.norm(want), atol=1e-6)
    np.testing.assert_allclose(sn.OPS["bevel"].fn(ctx(None), [[0.3], None], {"samples": 8})[0], UP[None], atol=0)
    # radius 0: sd->N
    np.testing.assert_allclose(sn.OPS["bevel"].fn(ctx(occ), [[0.0], None], {"samples": 8})[0], UP[None], atol=0)
    # after a blurry glossy bounce (the path's min_ray_pdf < 8): sd->N; from a mirror or the camera: bevelled
    c = ctx(occ)
    c.min_ray_pdf = np.array([7.9])
    np.testing.assert_allclose(sn.OPS["bevel"].fn(c, [[0.3], None], {"samples": 64})[0], UP[None], atol=0)
    c.min_ray_pdf = np.array([np.inf])
    np.testing.assert_allclose(sn.OPS["bevel"].fn(c, [[0.3], None], {"samples": 64})[0], front, atol=1e-6)


@pytest.mark.parametrize("block", [False, True])
def test_error_zero_equals_reference_with_bevel_and_pixel_wires(block):
    """The Bevel's rays and a Pixel Size Wireframe (the camera paths'
    differentials) share the shading of the exact reference and of
    Lightcuts: at error 0 both images agree to float precision."""
    from lightcuts_core import testscenes
    from lightcuts_core.render import Renderer
    from lightcuts_core.settings import RenderSettings
    scene = testscenes.room_with_mixed_lights(width=48, height=36)
    ops = [sn.Op("bevel", 0, [[0.4], None], {"samples": 4}),
           sn.Op("wireframe", 1, [[3.0]], {"pixel_size": True}),
           sn.Op("math", 2, [1, [0.5], [0.3]], {"operation": "MULTIPLY_ADD"}),
           sn.Op("bsdf_diffuse", 3, [2, 0])]
    progs = [sn.Program(ops, 4, 3, [], []).check().to_json()] * scene.mat_diffuse.shape[0]
    scene.mat_program = tuple(progs)
    scene.textures = []
    scene = scene.validate()
    renderer = Renderer(scene)
    try:
        ref = renderer.render(RenderSettings(reference=True, processes=False))
        exact = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, block_cuts=block,
                                               visibility_grid=False, processes=False))
        # without the Bevel and the differentials the image differs (they are read)
        plain = [sn.Op("bsdf_diffuse", 0, [[0.3, 0.3, 0.3], None])]
        scene.mat_program = tuple([sn.Program(plain, 1, 0, [], []).check().to_json()] * scene.mat_diffuse.shape[0])
        scene = scene.validate()
    finally:
        renderer.close()
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    renderer = Renderer(scene)
    try:
        flat = renderer.render(RenderSettings(reference=True, processes=False))
    finally:
        renderer.close()
    assert np.abs(flat.radiance - ref.radiance).mean() > 1e-3 * ref.radiance.mean()
