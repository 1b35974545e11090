"""The omni nodes' cones of spot axes (lighttree.node_spot_cones,
bounds.spot_table / _spot_factor_ub): the bound stays >= every (point,
light) contribution eval_mg computes, per pixel and over a block's box of
points, and Lightcuts at error 0 still equals the exact reference.

Each node is a balanced tree of 8 spot lights (heap layout, 15 nodes) whose
axes lie in a random cone (from a single direction to the whole sphere),
half-angles 1..90 degrees, blends 0..1; a fifth of the trees hold a plain
omni light (no cone). The bound is checked at the roots (merged cones) and
at the leaves' parents.
"""

import math

import numpy as np
import pytest

from bound_cases import lights_in_boxes, unit
from lightcuts_core.bounds import NodeTable, error_bound, spot_factor_ub_box, spot_table, upper_bound_mg
from lightcuts_core.lighttree import node_spot_cones
from lightcuts_core.shading import LUMINANCE, eval_mg, spot_factor
from test_bounds import directions_in_cones, random_boxes, random_points

P = 6000     # trees (= shading points) per round
K = 8        # spot lights per tree
HEAP = 2 * K - 1


def heap_forest(p):
    """shared, other, leaf_light, roots of p balanced trees of K leaves
    (tree t: nodes t*HEAP + j, children 2j+1, 2j+2, leaves j >= K-1 hold
    lights t*K + j - (K-1))."""
    j = np.tile(np.arange(HEAP), p)
    t = np.repeat(np.arange(p), HEAP)
    inner = j < K - 1
    shared = np.where(inner, t * HEAP + 2 * j + 1, -1)
    other = np.where(inner, t * HEAP + 2 * j + 2, -1)
    leaf_light = np.where(inner, -1, t * K + j - (K - 1))
    return shared, other, leaf_light, np.arange(p) * HEAP


def random_spots(rng, p):
    """(p*K,) spots: axes in a random cone per tree, cos_half, blend; a
    fifth of the trees get a plain omni light (cos_half -2)."""
    axis0 = unit(rng, p).astype(np.float32)
    spread = rng.uniform(0, math.pi, p)
    pick = rng.random(p)
    spread[pick < 0.3] = 0                           # every spot of the tree points the same way
    spread[(pick >= 0.3) & (pick < 0.5)] = rng.uniform(0, 0.2, int(np.sum((pick >= 0.3) & (pick < 0.5))))
    axis = directions_in_cones(rng, axis0, spread, K)
    half = rng.uniform(math.radians(1), math.radians(90), p * K)
    half[rng.random(p * K) < 0.2] = math.radians(90)
    cos_half = np.cos(half).astype(np.float32)
    blend = rng.random(p * K).astype(np.float32)
    blend[rng.random(p * K) < 0.3] = 0
    plain = np.flatnonzero(rng.random(p) < 0.2) * K + rng.integers(0, K)
    cos_half[plain] = -2
    return axis, cos_half, blend


def pairs_bound(pts, bmin, bmax, table, nodes):
    return upper_bound_mg("omni", pts, np.arange(len(pts)), bmin, bmax, spot=table[nodes])


@pytest.mark.parametrize("round_", range(2))
def test_spot_cone_bound_is_conservative(round_):
    rng = np.random.default_rng(300 + round_)
    pts = random_points(rng, P, far=round_ == 1)
    bmin, bmax = random_boxes(rng, pts)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    axis, cos_half, blend = random_spots(rng, P)
    shared, other, leaf_light, roots = heap_forest(P)
    table = spot_table(node_spot_cones(shared, other, leaf_light, roots, axis, cos_half, blend))
    lights = dict(omni_position=pos, omni_spot_axis=axis, omni_spot_cos_half=cos_half, omni_spot_blend=blend)
    point_idx = np.repeat(np.arange(P), K)
    mg, _, _ = eval_mg("omni", pts, point_idx, lights, np.arange(P * K))
    plain = upper_bound_mg("omni", pts, np.arange(P), bmin, bmax)
    # the roots (all 8 lights) and the first leaves' parent (lights 0, 1 of each tree)
    for j, sub in ((0, slice(None)), (3, slice(0, 2))):
        bound = pairs_bound(pts, bmin, bmax, table, roots + j)
        assert np.all(bound <= plain)                    # a factor <= 1 of the usual bound
        b = np.repeat(bound, K, 0).reshape(P, K, 3)[:, sub].reshape(-1, 3)
        m = mg.reshape(P, K, 3)[:, sub].reshape(-1, 3)
        bad = m > b
        assert not bad.any(), f"node {j}: {int(bad.sum())} violations, e.g. mg {m[bad][:3]} > {b[bad][:3]}"
        assert np.mean(m > 0) > 0.05
    # the cones bite: of the pairs the usual bound keeps (> 0), a share is
    # bounded by 0 (measured 3.8% at the roots of 8 spread spots, 35% at the
    # nodes of 2 spots, seed 300)
    pos = plain.max(1) > 0
    for j, share in ((0, 0.02), (3, 0.2)):
        zero = np.mean(pairs_bound(pts, bmin, bmax, table, roots + j).max(1)[pos] == 0)
        assert zero > share, (j, zero)


def test_block_box_factor_is_conservative():
    # spot_factor_ub_box over a box of points (blockcuts' group bound) >= the
    # spot factor of every (point in the box, light of the node) pair, at the
    # nodes of two spots (the merged cones at the roots: the first test)
    rng = np.random.default_rng(7)
    p = 4000
    axis, cos_half, blend = random_spots(rng, p)
    shared, other, leaf_light, roots = heap_forest(p)
    table = spot_table(node_spot_cones(shared, other, leaf_light, roots, axis, cos_half, blend))
    centre = rng.normal(size=(p, 3)) * 3
    lmin = (centre - rng.random((p, 3)) * 0.5).astype(np.float32)
    lmax = (centre + rng.random((p, 3)) * 0.5).astype(np.float32)
    pc = centre + unit(rng, p) * np.exp(rng.uniform(math.log(0.5), math.log(20), p))[:, None]
    pmin = (pc - rng.random((p, 3)) * 0.3).astype(np.float32)
    pmax = (pc + rng.random((p, 3)) * 0.3).astype(np.float32)
    lo, hi = lmin - pmax, lmax - pmin
    c, h = (lo + hi) * np.float32(0.5), (hi - lo) * np.float32(0.5)
    margin = (np.abs(c) + h).sum(1) * np.float32(4e-6)
    f = spot_factor_ub_box(c, h, margin, table[roots + 3])          # the nodes of lights t*K, t*K + 1
    assert f.dtype == np.float32 and np.all((f >= 0) & (f <= 1))
    n = 16
    x = (pmin[:, None] + (pmax - pmin)[:, None] * rng.random((p, n, 1)).astype(np.float32)).reshape(-1, 3)
    li = np.repeat(np.arange(p) * K, n) + rng.integers(0, 2, p * n)
    y = lights_in_boxes(rng, lmin, lmax, n)
    wi = y - x                                          # float32, as eval_mg
    wi /= np.sqrt((wi * wi).sum(1))[:, None]
    cos_axis = -(wi * axis[li]).sum(1)
    exact = spot_factor(cos_axis, cos_half[li], blend[li])
    fb = np.repeat(f, n)
    assert np.all(exact <= fb), np.max(exact - fb)
    assert np.mean(f == 0) > 0.1 and np.mean(exact > 0) > 0.05


def test_error_bound_takes_the_spot_cones():
    # error_bound through a NodeTable with spot rows == luminance(upper_bound_mg(spot=...) * I)
    rng = np.random.default_rng(5)
    p = 3000
    pts = random_points(rng, p)
    bmin, bmax = random_boxes(rng, pts)
    axis, cos_half, blend = random_spots(rng, p)
    shared, other, leaf_light, roots = heap_forest(p)
    table = spot_table(node_spot_cones(shared, other, leaf_light, roots, axis, cos_half, blend))
    intensity = rng.random((p, 3)).astype(np.float32)
    nt = NodeTable(bmin, bmax, intensity, spot=table[roots])
    err = error_bound("omni", pts, np.arange(p), nt, np.arange(p))
    ub = pairs_bound(pts, bmin, bmax, table, roots)
    ref = (ub * intensity) @ LUMINANCE
    np.testing.assert_allclose(err, ref, rtol=2e-6, atol=1e-37)
    assert np.mean(err == 0) > 0.1


def spot_room(n=300, width=40, height=30, seed=0):
    """The benchmark room (testscenes.room_with_point_lights) with every
    light a downlight spot of 30..60 degrees (axes within 20 degrees of
    straight down), blend 0.15."""
    from lightcuts_core import testscenes
    scene = testscenes.room_with_point_lights(n, width, height, seed=seed)
    rng = np.random.default_rng(seed + 1)
    tilt = rng.uniform(0, math.radians(20), n)
    phi = rng.uniform(0, 2 * math.pi, n)
    scene.omni_spot_axis = np.stack([np.sin(tilt) * np.cos(phi), np.sin(tilt) * np.sin(phi),
                                     -np.cos(tilt)], 1).astype(np.float32)
    scene.omni_spot_cos_half = np.cos(rng.uniform(math.radians(15), math.radians(30), n)).astype(np.float32)
    scene.omni_spot_blend = np.full(n, 0.15, np.float32)
    return scene


@pytest.mark.parametrize("block", [False, True])
def test_error_zero_equals_the_exact_reference_with_spots(block):
    from lightcuts_core.render import Renderer, RenderSettings
    renderer = Renderer(spot_room())
    try:
        ref = renderer.render(RenderSettings(reference=True, processes=False))
        out = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, block_cuts=block,
                                             visibility_grid=False, processes=False))
    finally:
        renderer.close()
    lum, lum_ref = out.radiance @ LUMINANCE, ref.radiance @ LUMINANCE
    assert np.mean(lum_ref > 0) > 0.3
    np.testing.assert_allclose(lum, lum_ref, rtol=1e-4, atol=1e-6 * lum_ref.max())
