"""The lower bounds per (surface cell, node) (lowerbounds.cell_lower_bound_g,
cached beside the proofs, and cell_point_lower_bound per point) are
conservative for every point of the cell: bound <= eval_mg of every light
of the node, per channel, for random cells (several scales, far from the
origin), nodes (boxes near and far, above and grazing the surface), shading
normals (tilted from the cell's axis, some past its horizon), tilted
geometric normals (within shaftcells.MAX_TILT), omni lights (plain, and
spots: no bound), oriented lights in cones.

The points are made as a render makes them: apex = geo_normal * offset +
position in float32 (FullVisibility.shaft_groups), the key from the apex."""

import math

import numpy as np
import pytest

from lightcuts_core.lowerbounds import cell_lower_bound_g, cell_point_lower_bound, lower_bound_mg
from lightcuts_core.shaftcells import MAX_TILT, CellLayout
from lightcuts_core.shading import ShadingPoints, eval_mg

from bound_cases import lights_in_boxes, unit
from test_lowerbounds import directions_in_cones, random_cones

K = 8    # lights per node


def cell_points(rng, layout, offset, scale, shift, n_seeds=100, per_seed=200):
    """Points clustered around n_seeds spots (many points per surface cell),
    on axis-aligned surfaces with geometric normals within MAX_TILT of the
    axis and shading normals tilted from it: (ShadingPoints, keys (P,),
    the points' rows with a cell)."""
    p = n_seeds * per_seed
    seed_pos = rng.uniform(-scale, scale, (n_seeds, 3)) + shift
    x = np.repeat(seed_pos, per_seed, 0) + rng.uniform(-0.6, 0.6, (p, 3)) * layout.cell
    seed_axis = rng.integers(0, 3, n_seeds)
    axis = np.repeat(seed_axis, per_seed)
    side = np.repeat(rng.choice([-1.0, 1.0], n_seeds), per_seed)
    rows = np.arange(p)
    # points of one seed on one plane (the surface), a few slabs apart
    plane = np.repeat(seed_pos[np.arange(n_seeds), seed_axis], per_seed)
    x[rows, axis] = plane + rng.integers(0, 3, p) * layout.slab * rng.random(p)
    gn = np.zeros((p, 3))
    gn[rows, axis] = side
    # geometric normals tilted up to the limit (1 - |n_axis| < MAX_TILT)
    tilt = rng.random(p) < 0.5
    ang = math.acos(1 - MAX_TILT) * rng.random(p) * 0.999
    other = unit(rng, p)
    other -= np.sum(other * gn, 1, keepdims=True) * gn
    other /= np.linalg.norm(other, axis=1, keepdims=True)
    gn = np.where(tilt[:, None], np.cos(ang)[:, None] * gn + np.sin(ang)[:, None] * other, gn)
    gn = gn.astype(np.float32)
    # shading normals: the geometric one (a third), tilted up to ~100 degrees
    sa = rng.uniform(0, 1.75, p) * (rng.random(p) < 0.67)
    o2 = unit(rng, p)
    o2 -= np.sum(o2 * gn, 1, keepdims=True) * gn
    o2 /= np.linalg.norm(o2, axis=1, keepdims=True)
    n = (np.cos(sa)[:, None] * gn + np.sin(sa)[:, None] * o2).astype(np.float32)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    wo = n.copy()
    diffuse = rng.random((p, 3))
    diffuse[rng.random(p) < 0.1] = 0
    specular = rng.random((p, 3)) * (rng.random(p) < 0.5)[:, None]
    exponent = np.exp(rng.uniform(0, math.log(1000), p))
    pts = ShadingPoints(x.astype(np.float32), n, gn, wo, diffuse, specular, exponent)
    apex = pts.geo_normal * np.float32(offset) + pts.position      # as FullVisibility.shaft_groups
    key = layout.keys(apex, pts.geo_normal)
    return pts, key, np.flatnonzero(key >= 0)


def node_boxes(rng, pts, idx, scale, cell):
    """A box of lights per pair, placed from the pair's point: above its
    surface mostly, some grazing, near (inside a few cells) and far; a
    quarter small and just above the cell (less than two cells up), where
    the points' spread and the shadow offset decide the bound."""
    r = idx.size
    x = pts.position[idx].astype(np.float64)
    gn = pts.geo_normal[idx].astype(np.float64)
    d = unit(rng, r)
    d *= np.where(np.sum(d * gn, 1) < 0, -1, 1)[:, None]
    up = rng.random(r) < 0.5
    d[up] = (gn + 0.5 * unit(rng, r))[up]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    dist = scale * np.exp(rng.uniform(math.log(0.02), math.log(5), r))
    c = x + d * dist[:, None]
    size = dist[:, None] * np.exp(rng.uniform(math.log(1e-3), math.log(1.0), (r, 3)))
    size[rng.random((r, 3)) < 0.15] = 0
    low = rng.random(r) < 0.25
    c[low] = (x + gn * cell * rng.uniform(0.2, 2, (r, 1)))[low]
    size[low] = cell * rng.uniform(0, 0.01, (int(low.sum()), 3))
    return (c - 0.5 * size).astype(np.float32), (c + 0.5 * size).astype(np.float32)


@pytest.mark.parametrize("scale,shift", [(1.0, 0.0), (20.0, 500.0), (0.05, -0.1)])
@pytest.mark.parametrize("kind", ["omni", "oriented", "spot"])
def test_cell_bound_below_every_point_and_light(scale, shift, kind):
    rng = np.random.default_rng(int(scale * 100) + {"omni": 0, "oriented": 1, "spot": 2}[kind])
    diag = 2 * math.sqrt(3) * scale
    offset = 1e-4 * diag
    layout = CellLayout.of(np.full(3, shift - 2 * scale), 2 * diag, offset)
    pts, key, idx = cell_points(rng, layout, offset, scale, shift)
    assert idx.size > 0.75 * key.size
    # every pair of a cell with one of a few nodes per cell (many points share a (cell, node))
    bmin, bmax = node_boxes(rng, pts, idx, scale, layout.cell)
    cells, first = np.unique(key[idx], return_index=True)
    per_cell = np.searchsorted(cells, key[idx])
    bmin, bmax = bmin[first][per_cell], bmax[first][per_cell]
    r = idx.size
    x_lo, x_hi, axis = layout.point_boxes(key[idx], offset)
    lk = "omni" if kind == "spot" else kind
    lights_pos = lights_in_boxes(rng, bmin, bmax, K)
    lights = dict(omni_position=lights_pos, omni_spot_cos_half=np.full(r * K, -2, np.float32),
                  omni_spot_blend=np.zeros(r * K, np.float32), omni_spot_axis=np.tile(np.float32([0, 0, -1]), (r * K, 1)))
    cone_axis = cone_cos = spot_free = None
    if kind == "oriented":
        towards = pts.position[idx].astype(np.float64) - 0.5 * (bmin + bmax)
        towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-30)
        cone_axis, half, cone_cos = random_cones(rng, r, towards)
        lights.update(oriented_position=lights_pos, oriented_normal=directions_in_cones(rng, cone_axis, half, K))
    else:
        spot_free = np.ones(r, bool)
        if kind == "spot":
            # half the nodes hold spots (spot_free False): no bound there
            spot = rng.random(r) < 0.5
            spot_free = ~spot
            cos_half = np.where(np.repeat(spot, K), np.float32(0.3), np.float32(-2))
            lights.update(omni_spot_cos_half=cos_half.astype(np.float32),
                          omni_spot_axis=unit(rng, r * K).astype(np.float32),
                          omni_spot_blend=np.full(r * K, 0.2, np.float32))
    g = cell_lower_bound_g(lk, x_lo, x_hi, axis, bmin, bmax, cone_axis, cone_cos, spot_free=spot_free)
    lb = cell_point_lower_bound(pts, idx, axis, g)
    assert lb.dtype == np.float32 and lb.shape == (r, 3) and np.all(np.isfinite(lb)) and np.all(lb >= 0)
    mg, _, _ = eval_mg(lk, pts, np.repeat(idx, K), lights, np.arange(r * K))
    lo = np.repeat(lb, K, 0)
    bad = mg < lo
    if bad.any():
        i, c = np.argwhere(bad)[0]
        pytest.fail(f"{kind}: {int(bad.sum())} violations; e.g. pair {i // K} channel {c}: "
                    f"mg {mg[i, c]!r} < cell bound {lo[i, c]!r}")
    # not vacuous: many pairs get a positive bound, and it is not far below
    # the per-point bound (lower_bound_mg) where both are positive
    pos = (lb > 0).any(1)
    if kind == "spot":
        assert not lb[~spot_free].any()
        pos &= spot_free
    assert pos.mean() > (0.1 if kind == "oriented" else 0.2), pos.mean()   # (random cones: often 0)
    per_point = lower_bound_mg(lk, pts, idx, bmin, bmax, cone_axis, cone_cos, spot_free=spot_free)
    both = (lb[:, 1] > 0) & (per_point[:, 1] > 0)
    assert np.median(lb[both, 1] / per_point[both, 1]) > 0.2


def test_cell_bound_is_tight_for_a_far_light_over_a_flat_cell():
    """A cell on the floor (normal z, no tilt) under one light far above:
    the bound is within a few percent of the exact contribution (so the
    test above can fail: its boxes are not inflated beyond need)."""
    layout = CellLayout.of(np.full(3, -1.0), 2 * math.sqrt(3), 1e-4 * 2 * math.sqrt(3))
    offset = 1e-4 * 2 * math.sqrt(3)
    p = 200
    rng = np.random.default_rng(5)
    x = np.zeros((p, 3), np.float32)
    x[:, :2] = rng.uniform(0.1, 0.1 + 0.5 * layout.cell, (p, 2))
    n = np.tile(np.float32([0, 0, 1]), (p, 1))
    pts = ShadingPoints(x, n, n, n, np.full((p, 3), 0.5), np.zeros((p, 3)), np.ones(p))
    key = layout.keys(pts.geo_normal * np.float32(offset) + pts.position, pts.geo_normal)
    assert np.all(key >= 0)
    x_lo, x_hi, axis = layout.point_boxes(key, offset)
    b = np.tile(np.float32([0.1, 0.1, 100.0]), (p, 1))
    g = cell_lower_bound_g("omni", x_lo, x_hi, axis, b, b, spot_free=np.ones(p, bool))
    lb = cell_point_lower_bound(pts, np.arange(p), axis, g)
    lights = dict(omni_position=b, omni_spot_cos_half=np.full(p, -2, np.float32),
                  omni_spot_blend=np.zeros(p, np.float32), omni_spot_axis=-n)
    mg, _, _ = eval_mg("omni", pts, np.arange(p), lights, np.arange(p))
    assert np.all(lb <= mg)
    assert np.all(lb >= 0.97 * mg)


@pytest.mark.parametrize("name", ["partitions", "point_room", "mixed"])
def test_renders_with_cell_bounds_stay_within_every_pixels_bound(name):
    """Renders with the proofs' bounds per (surface cell, node)
    (FullVisibility.cell_bounds) against the exact reference: every pixel
    within the sum of its cut's (upper - lower) bounds, the cuts smaller
    than without lower bounds, the cells' bounds really used."""
    import sys
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from cut_bounds import assert_within_cut_bound
    from lightcuts_core import testscenes
    from lightcuts_core.render import Renderer, RenderSettings
    scene = {"partitions": lambda: testscenes.partition_room(2000, 48, 36),
             "point_room": lambda: testscenes.room_with_point_lights(1000, 48, 36),
             "mixed": lambda: testscenes.room_with_mixed_lights(width=48, height=36)}[name]()
    renderer = Renderer(scene)
    reference = renderer.render(RenderSettings(reference=True))
    kw = dict(block_cuts=False, visibility_grid=False, max_cut=100000, threads=1, processes=False)
    plain = renderer.render(RenderSettings(**kw))
    fv = renderer.lower_bounds()
    fv.cell_bounds = True
    result = renderer.render(RenderSettings(lower_bounds=True, **kw))
    assert fv.cells.proven.sum() > 0 and fv.cells.bound_keys.size > 0
    assert result.stats.cut_mean < plain.stats.cut_mean
    assert_within_cut_bound(result, reference, name)
    renderer.close()
