"""Coherent block cuts (blockcuts.refine_block_cuts): the split rules keep
Lightcuts' guarantee, whichever way the blocks end up split.

The split rules under test: a block still refining splits in 4 when its
darkest point's estimate is below block_coherence x its mean (uneven) or
when its cut reaches block_split_cut nodes. On a split the quadrants
inherit their parent's block bounds (valid for a subset of its points) and
are bounded exactly only where that does not settle a node.
"""

import numpy as np
import pytest

from cut_bounds import assert_within_cut_bound, exact_and_lazy_runs
from lightcuts_core import testscenes
from lightcuts_core.render import Renderer, RenderSettings


# (block_size, block_split_cut, block_coherence): no split but full cuts,
# splits by cut size (inherited bounds at every level), splits by unevenness
# at every judged block, the defaults.
SPLITS = {
    "never": (8, 10 ** 6, 0.0),
    "by_cut": (8, 8, 0.0),
    "uneven": (8, 10 ** 6, 1.0),
    "default": (RenderSettings.block_size, RenderSettings.block_split_cut, RenderSettings.block_coherence),
}


def _block(split, **kw):
    size, split_cut, coherence = SPLITS[split]
    return RenderSettings(block_cuts=True, block_size=size, block_split_cut=split_cut,
                          block_coherence=coherence, visibility_grid=False, **kw)


@pytest.fixture(scope="module")
def mixed():
    scene = testscenes.room_with_mixed_lights(n_omni=60, n_oriented=60, n_sun=8, n_sky=64, width=40, height=30)
    renderer = Renderer(scene)
    yield renderer, renderer.render(RenderSettings(reference=True))
    renderer.close()


@pytest.mark.parametrize("split", sorted(SPLITS))
def test_error_zero_equals_reference(mixed, split):
    renderer, reference = mixed
    exact = renderer.render(_block(split, error=0.0, max_cut=10 ** 7))
    scale = reference.radiance.max()
    np.testing.assert_allclose(exact.radiance, reference.radiance, rtol=1e-5, atol=1e-6 * scale)


@pytest.mark.parametrize("split", sorted(SPLITS))
def test_pixel_error_within_its_cut_bound(mixed, split):
    """|L - L_exact| <= the sum of the pixel's cut error bounds (inherited
    bounds included), pixel by pixel, at the default error."""
    renderer, reference = mixed
    assert_within_cut_bound(renderer.render(_block(split, max_cut=10 ** 7)), reference, split)


def test_split_rules_split_as_documented(mixed):
    renderer, _ = mixed
    hit = renderer.render(_block("never", max_cut=10 ** 7)).alpha > 0
    sizes = {s: renderer.render(_block(s, max_cut=10 ** 7)).block_size[hit] for s in ("never", "by_cut", "uneven")}
    # No rule on: every point uses its 8x8 block's cut.
    assert np.all(sizes["never"] == 8)
    # split_cut 8 (below any cut of this scene's lights): down to pixels.
    assert np.all(sizes["by_cut"] == 1)
    # coherence 1: blocks split where their points' estimates differ, not everywhere.
    assert (sizes["uneven"] < 8).mean() > 0.5
    assert (sizes["uneven"] > 1).any()


def test_block_coherence_is_validated():
    with pytest.raises(ValueError, match="block_coherence"):
        RenderSettings(block_coherence=1.5).validate()
    with pytest.raises(ValueError, match="block_coherence"):
        RenderSettings(block_coherence=-0.1).validate()


def test_block_uses_the_grid_only_where_every_cell_says_invisible():
    """A node is invisible from a block when it is invisible from every
    visibility-grid cell of the block's points (at most BLOCK_CELLS cells;
    a block over more cells, or with a point outside the grid, culls
    nothing)."""
    from types import SimpleNamespace

    from lightcuts_core import blockcuts as bc

    k = bc.BLOCK_CELLS
    # runs: one cell; two cells; k + 1 cells; a point outside the grid (-1)
    cell = np.array([3, 3, 3] + [1, 2, 1] + list(range(k + 1)) + [0, -1], np.int32)
    run = np.repeat(np.arange(4), [3, 3, k + 1, 2])
    cells = bc._block_cells(cell, run, 4)
    assert cells.shape == (4, k)
    assert set(cells[0]) == {3} and set(cells[1]) == {1, 2} and np.all(cells[2] == -1)
    assert set(cells[3]) == {0, -1}

    marks = np.zeros((k + 1, 2), bool)  # marks[cell, node]: node invisible from cell
    marks[:, 0] = True                  # node 0: invisible from every cell
    marks[1, 1] = True                  # node 1: from cell 1 only

    class Grid:
        def invisible(self, c, n):
            c = np.asarray(c)
            return np.where(c >= 0, marks[np.maximum(c, 0), n], False)

    groups = SimpleNamespace(geom={"cells": cells})
    g = np.array([0, 1, 2, 3, 0, 1])
    nodes = np.array([0, 0, 0, 0, 1, 1])
    err = bc._block_invisibility(np.ones(6, np.float32), Grid(), groups, g, nodes)
    np.testing.assert_array_equal(err, [0, 0, 1, 1, 1, 1])


@pytest.mark.parametrize("grid", [False, True])
def test_lazy_bounds_in_block_cuts(monkeypatch, tmp_path, grid):
    """Lazy bounds (cuts.LAZY_FACTOR, LAZY_DEPTH) in block cuts: fewer
    block bounds, cuts within 1% of exact-bound refinement, every pixel
    within its cut's bound; with the grid, lazy entries are still culled
    (the cut does not grow beyond 1% either)."""
    from lightcuts_core import blockcuts
    scene = testscenes.partition_room(1000, 48, 36)
    renderer = Renderer(scene, threads=1)
    settings = RenderSettings(block_cuts=True, visibility_grid=grid, visibility_cache_dir=str(tmp_path),
                              visibility_grid_adaptive=False, threads=1)
    runs, counted = exact_and_lazy_runs(monkeypatch, renderer, settings, blockcuts, "_group_errors")
    assert counted[1] < 0.85 * counted[0]
    hit = runs["exact"].alpha > 0
    cut_exact, cut_lazy = runs["exact"].cut_size[hit].mean(), runs["lazy"].cut_size[hit].mean()
    assert cut_exact <= cut_lazy * 1.001 and cut_lazy <= 1.01 * cut_exact
    assert_within_cut_bound(runs["lazy"], renderer.render(RenderSettings(reference=True, threads=1)))



def _checker_floor(dark):
    """The mixed-lights room (48 x 36) with every material a Diffuse BSDF
    node of its own colour, times a fine checker on the floor (UV = x, y in
    metres, 64 texels per metre, Closest: neighbouring pixels differ) of
    1 and `dark` (1: one colour)."""
    from lightcuts_core import node_programs as sn
    from lightcuts_core.textures import ImageTexture
    scene = testscenes.room_with_mixed_lights(n_omni=60, n_oriented=60, n_sun=8, n_sky=64, width=48, height=36)
    n = 64
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    px = np.ones((n, n, 4), np.float32)
    px[..., :3] = np.where(((i + j) % 2 == 1)[..., None], np.float32(dark), np.float32(1))
    scene.corner_attributes = {"uv:": scene.tri_vertices[:, :, :2].copy()}
    scene.textures = [ImageTexture("checker", px)]
    programs = []
    for m, colour in enumerate(scene.mat_diffuse):
        rgb = [float(c) for c in colour]
        ops = [sn.Op("attribute", 0, [], {"name": "uv:"}),
               sn.Op("tex_image", 1, [0], {"texture": 0, "interpolation": "Closest", "extension": "REPEAT"}),
               sn.Op("mix", 3, [[1.0], rgb, 1], {"data_type": "RGBA", "blend": "MULTIPLY"}),
               sn.Op("bsdf_diffuse", 4, [3 if m == 0 else rgb, None])]
        programs.append(sn.Program(ops, 5, 4, ["uv:"], [0]).to_json())
    scene.mat_program = tuple(programs)
    return scene.validate()


@pytest.fixture(scope="module")
def checkered():
    renderers = {dark: Renderer(_checker_floor(dark)) for dark in (1.0, 0.4)}
    yield renderers
    for r in renderers.values():
        r.close()


def test_textured_blocks_keep_the_guarantee(checkered):
    """A block's threshold is error x min over its points of L_p / s_p
    (blockcuts._material_scale): with the floor's albedo varying pixel to
    pixel, every pixel is still within its cut's bound, and error 0 is the
    exact reference."""
    renderer = checkered[0.4]
    reference = renderer.render(RenderSettings(reference=True, processes=False))
    assert_within_cut_bound(renderer.render(_block("default", max_cut=10 ** 7, processes=False)), reference)
    exact = renderer.render(_block("default", error=0.0, max_cut=10 ** 7, processes=False))
    np.testing.assert_allclose(exact.radiance, reference.radiance, rtol=1e-5,
                               atol=1e-6 * reference.radiance.max())


def test_textured_block_threshold_follows_the_irradiance(checkered):
    """The floor's checker (albedo 1 and 0.4 in neighbouring pixels) does
    not change the light the floor receives: its blocks' cuts are those of
    the one-colour floor (the block bound scales with the block's largest
    albedo, the threshold with each point's estimate over its albedo's
    share of it). With the darkest estimate alone as the threshold, the
    checkered floor's blocks were uneven and split: mean block side 1.79
    pixels against the one-colour floor's 2.14 (the cuts 0.99x as large:
    the pixels' own cuts instead, their bounds per pixel)."""
    settings = _block("default", max_cut=10 ** 7, processes=False)
    plain, checker = (checkered[d].render(settings) for d in (1.0, 0.4))
    hit = plain.alpha > 0
    assert checker.cut_size[hit].mean() <= 1.02 * plain.cut_size[hit].mean()
    assert checker.block_size[hit].mean() >= 0.99 * plain.block_size[hit].mean()


def _ridged_room():
    """The mixed-lights room (48 x 36) with a ridged tangent-space normal
    map on every surface (slope 0.4 cos(2 pi 12 u), +-22 degrees, a ridge
    every 1-3 pixels; UVs = each triangle's plane axes, 5 m per texture), a
    Diffuse BSDF node of the material's colour, and on the materials with
    a glossy lobe a Glossy BSDF (GGX) through the same normal map."""
    from lightcuts_core import node_programs as sn
    from lightcuts_core.textures import ImageTexture
    scene = testscenes.room_with_mixed_lights(n_omni=60, n_oriented=60, n_sun=8, n_sky=64, width=48, height=36)
    v = scene.tri_vertices
    axis = np.argmax(np.abs(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])), axis=1)
    keep = np.array([[1, 2], [0, 2], [0, 1]])[axis]
    uv = np.take_along_axis(v, np.repeat(keep[:, None, :], 3, axis=1), axis=2).astype(np.float32)
    tangent = np.zeros((v.shape[0], 3, 4), np.float32)
    tangent[np.arange(v.shape[0]), :, keep[:, 0]] = 1.0
    tangent[..., 3] = 1.0
    scene.corner_attributes = {"uv:": uv / np.float32(5), "tangent:": tangent}
    n = 256
    u = (np.arange(n) + 0.5) / n
    slope = np.broadcast_to(0.4 * np.cos(2 * np.pi * 12 * u)[None, :], (n, n))
    nrm = np.stack([-slope, np.zeros_like(slope), np.ones_like(slope)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    px = np.ones((n, n, 4), np.float32)
    px[..., :3] = 0.5 + 0.5 * nrm
    scene.textures = [ImageTexture("ridges", px)]
    programs = []
    for colour, specular in zip(scene.mat_diffuse, scene.mat_specular):
        ops = [sn.Op("attribute", 0, [], {"name": "uv:"}),
               sn.Op("tex_image", 1, [0], {"texture": 0, "interpolation": "Linear", "extension": "REPEAT"}),
               sn.Op("normal_map", 2, [[1.0], 1], {"tangent": "tangent:"}),
               sn.Op("bsdf_diffuse", 3, [[float(c) for c in colour], 2])]
        if np.max(specular) > 0:
            ops += [sn.Op("bsdf_glossy", 4, [[float(c) for c in specular], [0.45], 2]),
                    sn.Op("add_shader", 5, [3, 4])]
            programs.append(sn.Program(ops, 6, 5, ["uv:", "tangent:"], [0]).to_json())
        else:
            programs.append(sn.Program(ops, 4, 3, ["uv:", "tangent:"], [0]).to_json())
    scene.mat_program = tuple(programs)
    return scene.validate()


@pytest.fixture(scope="module")
def ridged():
    renderer = Renderer(_ridged_room())
    yield renderer, renderer.render(RenderSettings(reference=True, processes=False))
    renderer.close()


def test_normal_mapped_blocks_keep_the_guarantee(ridged, monkeypatch):
    """Blocks of a ridged surface grouped by normal (blockcuts._normal_groups:
    windows of four blocks cut in four blocks by normal): every pixel within
    its cut's bound, and error 0 is the exact reference."""
    from lightcuts_core import blockcuts as bc
    renderer, reference = ridged
    regrouped = []
    groups = bc._normal_groups

    def spy(morton, normal, top):
        codes, regroup = groups(morton, normal, top)
        regrouped.append(int((regroup != np.arange(regroup.size)).sum()))
        return codes, regroup

    monkeypatch.setattr(bc, "_normal_groups", spy)
    assert_within_cut_bound(renderer.render(_block("default", max_cut=10 ** 7, processes=False)), reference)
    exact = renderer.render(_block("default", error=0.0, max_cut=10 ** 7, processes=False))
    np.testing.assert_allclose(exact.radiance, reference.radiance, rtol=1e-5,
                               atol=1e-6 * reference.radiance.max())
    assert min(regrouped) > 0.5 * 48 * 36  # (most points' blocks are by normal)


def test_ridged_blocks_are_grouped_by_normal():
    """_normal_groups on two 8x8 windows (blocks of 4x4): the flat one
    keeps its Morton codes and order; the ridged one (normals tilted +-22
    degrees, a ridge every 2.7 pixels) is cut in four blocks of 16 points
    by normal (points move between blocks), each in Morton order, whose
    normals spread at most 0.4 times as wide as the Morton blocks' do."""
    from lightcuts_core import blockcuts as bc
    y, x = np.divmod(np.arange(128), 8)
    x = x + 8 * (y >= 8)
    y = y % 8
    morton = bc._morton2(x, y)
    order = np.argsort(morton, kind="stable")
    morton, x, y = morton[order], x[order], y[order]
    tilt = np.radians(22.0) * np.sin(2 * np.pi * (x + 0.37 * y) / 2.7)  # a ridge every 2.7 pixels
    normal = np.stack([np.sin(tilt), np.zeros_like(tilt), np.cos(tilt)], 1).astype(np.float32)
    normal[x < 8] = [0, 0, 1]                            # the first window flat
    codes, regroup = bc._normal_groups(morton, normal, 2)
    assert np.all(np.diff(codes) >= 0)
    assert sorted(regroup) == list(range(128))
    np.testing.assert_array_equal(codes[:64], morton[:64])
    np.testing.assert_array_equal(regroup[:64], np.arange(64))
    np.testing.assert_array_equal(codes >> 6, morton >> 6)  # (each window keeps its points)
    assert np.any((regroup[64:] >> 4) != (np.arange(64, 128) >> 4))  # (points moved between blocks)
    block = codes[64:] >> 4
    assert np.all(np.bincount(block - block[0]) == 16)

    def half_angles(n, codes):
        cell = codes >> 4
        starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
        _, cos = bc._cone_of(n, starts)
        return np.degrees(np.arccos(np.minimum(cos, 1)))

    morton_blocks = half_angles(normal[64:], morton[64:])
    grouped = half_angles(normal[regroup][64:], codes[64:])
    assert grouped.size == morton_blocks.size == 4
    assert np.min(morton_blocks) > 10 and grouped.max() < 0.4 * np.min(morton_blocks)
    # each block in Morton order of its pixels
    for g in range(4):
        rows = regroup[64 + 16 * g: 80 + 16 * g]
        assert np.all(np.diff(morton[rows]) > 0)
