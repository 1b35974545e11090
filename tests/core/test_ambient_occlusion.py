"""The Ambient Occlusion node (lightcuts_core.ambient_occlusion, the
node_programs op "ambient_occlusion"): its directions are cosine-weighted
unit vectors about N, its estimate against closed forms (a point at the
foot of a wall: half the cosine-weighted hemisphere is blocked; nothing
within the distance: 1; the Inside flag looks through the floor), no
occluder gives AO 1, and the exact reference equals Lightcuts at error 0
with an AO-driven floor."""

import numpy as np
import pytest

from lightcuts_core import ambient_occlusion as ao
from lightcuts_core import node_programs as sn
from lightcuts_core.raytrace import Tracer
from lightcuts_core.render import Renderer, RenderSettings

from test_shader_nodes import _plane_scene


def _quad(corners):
    a, b, c, d = (np.asarray(p, np.float32) for p in corners)
    return [np.stack([a, b, c]), np.stack([a, c, d])]


def _wall_tracer():
    """A floor z = 0 (x, y in [-50, 50]) and a wall y = 1 (x in [-50, 50],
    z in [0, 50])."""
    tris = _quad([(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)])
    tris += _quad([(-50, 1, 0), (50, 1, 0), (50, 1, 50), (-50, 1, 50)])
    return Tracer(np.stack(tris))


def test_directions_are_cosine_weighted_unit_vectors():
    rng = np.random.default_rng(1)
    n = rng.normal(size=(40, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    pos = rng.uniform(-1, 1, (40, 3)).astype(np.float32)
    d = ao.stratified_directions(pos, n, 256)
    assert d.shape == (40, 256, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=2), 1.0, atol=1e-6)
    cos = np.einsum("pkj,pj->pk", d, n)
    assert cos.min() >= -1e-12
    # E[cos] = 2/3 and E[cos^2] = 1/2 under the pdf cos / pi (a uniform
    # hemisphere: 1/2 and 1/3); per point within 0.015 (the strata's
    # jitter), over the 40 x 256 directions within 2e-3
    np.testing.assert_allclose(cos.mean(axis=1), 2 / 3, atol=0.015)
    np.testing.assert_allclose((cos ** 2).mean(axis=1), 1 / 2, atol=0.015)
    assert abs(cos.mean() - 2 / 3) < 2e-3 and abs((cos ** 2).mean() - 1 / 2) < 2e-3
    # the same point gets the same directions in any batch
    np.testing.assert_array_equal(ao.stratified_directions(pos[7:9], n[7:9], 256), d[7:9])


def test_foot_of_a_wall_and_distances():
    tracer = _wall_tracer()
    occ = ao.Occluder(tracer, 1e-4)
    # points on the floor: at the wall's foot (y just below 1), far from it
    pos = np.array([[0.0, 1.0 - 1e-3, 0.0], [3.0, -20.0, 0.0], [0.0, 0.5, 0.0]])
    up = np.tile([[0.0, 0.0, 1.0]], (3, 1))
    value = ao.unoccluded_fraction(occ, pos, up, up, np.array([1e3, 1e3, 0.4]), 256)
    # every direction towards the wall (y > 0) hits it: AO = 1/2 at its foot
    assert abs(value[0] - 0.5) < 0.01, value
    # 21 m from the wall, partly hidden by it; nothing within 0.4 m of the
    # third point: exactly 1
    assert value[2] == 1.0
    assert 0.5 < value[1] < 1.0
    # distance <= 0 or no samples: svm_ao's early out
    assert np.all(ao.unoccluded_fraction(occ, pos, up, up, np.zeros(3), 16) == 1.0)
    assert np.all(ao.unoccluded_fraction(occ, pos, up, up, np.full(3, 5.0), 0) == 1.0)


def _ao_op_ctx(pos, occluder, n=None):
    n = np.tile(np.array([[0, 0, 1.0]], np.float32), (len(pos), 1)) if n is None else n
    inc = n.copy()   # (viewed from above)
    ctx = sn.Context(len(pos), pos.astype(np.float32), n, n, inc, None, lambda name: None)
    ctx.occluder = occluder
    return ctx


@pytest.mark.parametrize("inside", [False, True])
def test_op_outputs_colour_times_ao(inside):
    tracer = _wall_tracer()
    pos = np.array([[0.0, 1.0 - 1e-3, 0.0], [0.0, 0.0, 0.0]])
    ctx = _ao_op_ctx(pos, ao.Occluder(tracer, 1e-4))
    colour, value = sn.OPS["ambient_occlusion"].fn(ctx, [[0.2, 0.4, 0.8], [1e3], None],
                                                    {"samples": 256, "inside": inside})
    if inside:
        # looking down through the floor: the floor's far side hides nothing (rays start
        # below it), the wall only reaches above z = 0: unoccluded
        np.testing.assert_allclose(value, [1.0, 1.0])
    else:
        assert abs(value[0] - 0.5) < 0.01 and 0.5 < value[1] < 1.0, value
    np.testing.assert_allclose(colour, value[:, None] * np.array([[0.2, 0.4, 0.8]]), rtol=1e-6)
    # without an occluder (export emission, shadow coverage, VPLs): AO 1
    colour, value = sn.OPS["ambient_occlusion"].fn(_ao_op_ctx(pos, None), [[0.2, 0.4, 0.8], [1e3], None],
                                                    {"samples": 256, "inside": inside})
    np.testing.assert_array_equal(value, [1.0, 1.0])


def _ao_program():
    ops = [sn.Op("ambient_occlusion", 0, [[0.8, 0.7, 0.6], [1.5], None], {"samples": 16, "inside": False}),
           sn.Op("bsdf_diffuse", 2, [0, None])]
    return sn.Program(ops, 3, 2, [], [])


@pytest.mark.parametrize("block", [False, True])
def test_error_zero_equals_reference_with_ambient_occlusion(block, exact_and_reference):
    scene = _plane_scene(_ao_program())
    plain = _plane_scene(sn.Program([sn.Op("bsdf_diffuse", 0, [[0.8, 0.7, 0.6], None])], 1, 0, [], []))
    exact, ref = exact_and_reference(scene, block)
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    other = Renderer(plain)
    try:
        unoccluded = other.render(RenderSettings(reference=True, processes=False)).radiance
    finally:
        other.close()
    # the floor's AO varies: darker than the plain floor near the walls, equal in the open
    lum = ref.radiance.sum(axis=2)
    lum0 = unoccluded.sum(axis=2)
    ratio = lum[lum0 > 1e-4] / lum0[lum0 > 1e-4]
    assert ratio.min() < 0.8 and ratio.max() > 0.999, (ratio.min(), ratio.max())
    assert np.all(ratio <= 1 + 1e-5)
