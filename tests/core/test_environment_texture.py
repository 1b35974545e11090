"""The Environment Texture on a surface (lightcuts_core.environment_texture,
Cycles' svm_node_tex_environment): the projections by hand and against
Cycles' forward mirror-ball map (mirrorball_to_direction, written out here),
and the node_programs op looking up the texel a direction names. (Against
Cycles: the converter scene ``environment_texture``.)"""

import math

import numpy as np

from lightcuts_core import environment_texture as et
from lightcuts_core import node_programs as sn
from lightcuts_core.textures import ImageTexture


def test_equirectangular_by_hand():
    # +X at u = 0.5, +Y at u = 0.25, -Y at 0.75, the zenith at v = 1, nadir 0; the length is ignored
    uv = et.environment_uv(np.array([[3.0, 0, 0], [0, 1, 0], [0, -2, 0], [0, 0, 5], [0, 0, -1],
                                     [1, 1, math.sqrt(2)]]), "EQUIRECTANGULAR")
    np.testing.assert_allclose(uv, [[0.5, 0.5], [0.25, 0.5], [0.75, 0.5], [0.5, 1.0], [0.5, 0.0],
                                    [0.375, 0.75]], atol=1e-12)


def _mirrorball_to_direction(u, v):
    """Cycles' mirrorball_to_direction (kernel/camera/projection.h): the ball's
    point (2u - 1, -sqrt(1 - x^2 - z^2), 2v - 1) reflecting I = (0, -1, 0)."""
    x, z = 2 * u - 1, 2 * v - 1
    n = np.stack([x, -np.sqrt(np.maximum(1 - x * x - z * z, 0)), z], axis=1)
    i = np.array([0.0, -1.0, 0.0])
    return 2 * (n @ i)[:, None] * n - i


def test_mirror_ball_inverts_cycles_forward_map():
    rng = np.random.default_rng(3)
    r, a = np.sqrt(rng.uniform(0, 0.99, 500)), rng.uniform(0, 2 * math.pi, 500)
    u, v = 0.5 + 0.5 * r * np.cos(a), 0.5 + 0.5 * r * np.sin(a)
    d = _mirrorball_to_direction(u, v)
    np.testing.assert_allclose(et.environment_uv(2.5 * d, "MIRROR_BALL"), np.stack([u, v], 1), atol=1e-9)
    # the view direction's opposite (-Y, straight back at the viewer) is the ball's centre
    np.testing.assert_allclose(et.environment_uv(np.array([[0.0, -1.0, 0.0]]), "MIRROR_BALL"), [[0.5, 0.5]])


def test_zero_vector_stays_zero():
    np.testing.assert_array_equal(et.safe_normalize(np.zeros((2, 3))), np.zeros((2, 3)))


def test_op_looks_up_the_named_texel():
    # a 4 x 2 image, each texel its own colour; Closest lookups at the texel centres' directions
    px = np.zeros((2, 4, 4), np.float32)
    px[..., 0] = np.arange(4)[None, :]
    px[..., 1] = np.arange(2)[:, None]
    px[..., 3] = 1.0
    tex = ImageTexture("env", px)
    centres = [(0.125 + 0.25 * c, 0.25 + 0.5 * r) for r in range(2) for c in range(4)]
    phi = [math.pi - 2 * math.pi * u for u, _ in centres]          # u = 0.5 - phi / (2 pi)
    elev = [math.pi * (v - 0.5) for _, v in centres]                # v = 0.5 + elev / pi
    dirs = np.array([[math.cos(e) * math.cos(p), math.cos(e) * math.sin(p), math.sin(e)]
                     for p, e in zip(phi, elev)], np.float32)
    up = np.tile(np.array([[0, 0, 1.0]], np.float32), (len(dirs), 1))
    ctx = sn.Context(len(dirs), dirs, up, up, up, None, lambda name: None, textures=[tex])
    colour, alpha = sn.OPS["tex_environment"].fn(ctx, [dirs], {"texture": 0, "interpolation": "Closest"})
    np.testing.assert_array_equal(colour[:, 0], [0, 1, 2, 3, 0, 1, 2, 3])
    np.testing.assert_array_equal(colour[:, 1], [0, 0, 0, 0, 1, 1, 1, 1])
    np.testing.assert_array_equal(alpha, np.ones(8))
