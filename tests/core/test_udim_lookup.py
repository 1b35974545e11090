"""UDIM lookups (lightcuts_core.node_programs.ops_texture_image._udim_lookup): the tile of
each UV as Cycles' svm_node_tex_image picks it, the lookup in that tile's
texture at the UV less the tile's offset, and magenta outside every tile."""

import numpy as np

from lightcuts_core import textures
from lightcuts_core.node_programs.ops_texture_image import TEX_IMAGE_MISSING, _udim_lookup


def _tile(colour, n=4):
    px = np.ones((n, n, 4), np.float32)
    px[..., :3] = colour
    px[0, 0, :3] = 0.0          # texel (0, 0) black: the offset is checked
    return textures.ImageTexture("t", px)


def test_tiles_by_uv():
    texs = [_tile((1, 0, 0)), _tile((0, 1, 0)), _tile((0, 0, 1))]
    tiles = [[1001, 0], [1002, 1], [1011, 2]]
    uv = np.float32([[0.5, 0.5], [1.5, 0.5], [0.5, 1.5], [1.5, 1.5],   # 1001, 1002, 1011, 1012 (missing)
                     [1.1, 0.1], [0.1, 1.1],                          # texel (0, 0) of 1002, 1011
                     [-0.5, 0.5],                                     # int(-0.5) = 0: tile 1001, repeated
                     [10.5, 0.5], [0.5, -1.5]])                       # no tile (tx >= 10, ty < 0)
    got = _udim_lookup(texs, tiles, uv, None, "Closest", "REPEAT")
    want = np.float32([[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1], TEX_IMAGE_MISSING,
                       [0, 0, 0, 1], [0, 0, 0, 1], [1, 0, 0, 1], TEX_IMAGE_MISSING, TEX_IMAGE_MISSING])
    np.testing.assert_array_equal(got, want)
    # each tile's lookup equals a plain lookup at the offset UV
    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 2, (500, 2)).astype(np.float32)
    got = _udim_lookup(texs, tiles, uv, None, "Linear", "EXTEND")
    t = np.trunc(uv).astype(int)
    for number, k in tiles:
        rows = np.flatnonzero(1001 + t[:, 0] + 10 * t[:, 1] == number)
        assert rows.size > 50
        np.testing.assert_array_equal(got[rows], textures.lookup(texs[k], uv[rows] - t[rows], None, "Linear", "EXTEND"))
