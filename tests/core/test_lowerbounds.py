"""Property tests: lower_bound_mg <= eval_mg <= upper_bound_mg for every light
of a node, per colour channel, in float32.

The generators follow tests/core/test_bounds.py (random normals, viewers,
materials from pure diffuse to pure glossy with exponents 0..10^4, boxes of
every size, some degenerate, straddling the tangent plane or centred on the
mirror direction, some far from the origin; lights inside the boxes, often
snapped to faces and corners; normals inside random cones, many on the rim),
with more boxes well above the tangent plane so that positive lower bounds
are common.
"""

import math

import numpy as np
import pytest

from lightcuts_core.bounds import upper_bound_mg
from lightcuts_core.lighttree import build_light_tree
from lightcuts_core.lowerbounds import lower_bound_mg, node_spot_free
from lightcuts_core.shading import ShadingPoints, eval_mg, orthonormal_basis

from bound_cases import lights_in_boxes, tiny_far_boxes, unit

P = 10000          # shading points (= nodes) per round
K = 8              # lights per node
CASES = {"total": 0}



def random_points(rng, p, far=False):
    n = unit(rng, p)
    wo = unit(rng, p)
    wo *= np.where(np.sum(wo * n, 1) < 0, -1, 1)[:, None]
    wo[: p // 20] = n[: p // 20]
    kind = rng.integers(0, 4, p)              # 0 diffuse, 1 glossy, 2, 3 mixed
    diffuse = rng.random((p, 3)) * (kind != 1)[:, None]
    specular = rng.random((p, 3)) * (kind != 0)[:, None]
    specular[rng.random((p, 3)) < 0.1] = 0
    exponent = np.exp(rng.uniform(0, math.log(1000), p))
    exponent[rng.random(p) < 0.05] = 1
    exponent[rng.random(p) < 0.05] = 0
    exponent[rng.random(p) < 0.02] = 10000
    position = rng.normal(size=(p, 3)) * 3
    if far:
        position += rng.choice([-1000, 1000], size=(p, 3)) * rng.random((p, 1))
    return ShadingPoints(position, n, n, wo, diffuse, specular, exponent)


def random_boxes(rng, pts):
    p = len(pts)
    x = pts.position.astype(np.float64)
    n = pts.normal.astype(np.float64)
    r = pts.mirror.astype(np.float64)
    dist = np.exp(rng.uniform(math.log(0.01), math.log(50), p))
    direction = unit(rng, p)
    mode = rng.integers(0, 6, p)
    direction[mode == 1] = r[mode == 1]                      # glossy peak
    tangent = np.cross(n, unit(rng, p))
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    direction[mode == 2] = tangent[mode == 2]                # grazing
    up = mode >= 4                                           # well above the surface
    direction[up] = (n + 0.7 * unit(rng, p))[up]
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    centre = x + direction * dist[:, None]
    size = dist[:, None] * np.exp(rng.uniform(math.log(1e-4), math.log(2), (p, 3)))
    size[rng.random((p, 3)) < 0.15] = 0
    size[mode == 3] = 0
    half = 0.5 * size
    inside = np.all(np.abs(centre - x) <= half, 1)
    half[inside] = np.abs(centre - x)[inside] * 0.5
    return (centre - half).astype(np.float32), (centre + half).astype(np.float32)


def random_cones(rng, p, towards=None):
    """Cones of normals; with towards (p,3), the axes mostly point at it."""
    axis = unit(rng, p)
    if towards is not None:
        pick = rng.random(p) < 0.7
        axis[pick] = towards[pick] + 0.3 * unit(rng, int(pick.sum()))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    half = rng.uniform(0, math.pi, p)
    pick = rng.random(p)
    half[pick < 0.15] = 0
    half[(pick >= 0.15) & (pick < 0.45)] = rng.uniform(0, 0.5, int(np.sum((pick >= 0.15) & (pick < 0.45))))
    half[(pick >= 0.45) & (pick < 0.5)] = math.pi / 2
    cone_cos = np.cos(half).astype(np.float32)
    cone_cos[pick >= 0.97] = -1
    half[pick >= 0.97] = math.pi
    return axis.astype(np.float32), half, cone_cos


def directions_in_cones(rng, axis, half, k):
    p = axis.shape[0]
    a = np.repeat(axis.astype(np.float64), k, 0)
    h = np.repeat(half, k)
    t, b = orthonormal_basis(a.astype(np.float32))
    t, b = t.astype(np.float64), b.astype(np.float64)
    u = rng.random(p * k)
    u[rng.random(p * k) < 0.4] = 1
    theta = h * u
    phi = rng.uniform(0, 2 * math.pi, p * k)
    d = (np.cos(theta)[:, None] * a
         + np.sin(theta)[:, None] * (np.cos(phi)[:, None] * t + np.sin(phi)[:, None] * b))
    d = d.astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d


def check(kind, pts, lb, ub, lights, k):
    """lb <= mg <= ub for every light of its node, per channel."""
    point_idx = np.repeat(np.arange(len(pts)), k)
    mg, _, _ = eval_mg(kind, pts, point_idx, lights, np.arange(len(pts) * k))
    lo = np.repeat(lb, k, 0)
    hi = np.repeat(ub, k, 0)
    assert lb.dtype == np.float32 and lb.shape == (len(pts), 3)
    assert np.all(np.isfinite(lb)) and np.all(lb >= 0)
    bad = mg < lo
    if bad.any():
        i, c = np.argwhere(bad)[0]
        pytest.fail(f"{kind}: {int(bad.sum())} violations; e.g. pair {i} channel {c}: "
                    f"mg {mg[i, c]!r} < lower bound {lo[i, c]!r} (ratio {lo[i, c] / mg[i, c]!r})")
    assert not (mg > hi).any(), kind
    CASES["total"] += mg.shape[0]
    return mg, lo


@pytest.mark.parametrize("far", [False, True])
def test_omni_lower_bound(far):
    rng = np.random.default_rng(400 + far)
    pts = random_points(rng, P, far=far)
    bmin, bmax = random_boxes(rng, pts)
    # half of the nodes hold plain omni lights only, the others some spots
    spot_free = rng.random(P) < 0.5
    pos = lights_in_boxes(rng, bmin, bmax, K)
    cos_half = np.cos(rng.uniform(0.01, math.pi, P * K)).astype(np.float32)
    cos_half[rng.random(P * K) < 0.3] = -2
    cos_half[np.repeat(spot_free, K)] = -2
    lights = dict(omni_position=pos, omni_spot_axis=unit(rng, P * K).astype(np.float32),
                  omni_spot_cos_half=cos_half,
                  omni_spot_blend=rng.random(P * K).astype(np.float32))
    lb = lower_bound_mg("omni", pts, np.arange(P), bmin, bmax, spot_free=spot_free)
    ub = upper_bound_mg("omni", pts, np.arange(P), bmin, bmax)
    check("omni", pts, lb, ub, lights, K)
    assert np.all(lb[~spot_free] == 0)
    assert np.mean(lb[spot_free].max(1) > 0) > 0.3
    # without spot_free nothing is known
    assert np.all(lower_bound_mg("omni", pts, None, bmin, bmax) == 0)


@pytest.mark.parametrize("far", [False, True])
def test_oriented_lower_bound(far):
    rng = np.random.default_rng(500 + far)
    pts = random_points(rng, P, far=far)
    bmin, bmax = random_boxes(rng, pts)
    towards = pts.position - 0.5 * (bmin.astype(np.float64) + bmax)
    towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-30)
    axis, half, cone_cos = random_cones(rng, P, towards)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    normal = directions_in_cones(rng, axis, half, K)
    lights = dict(oriented_position=pos, oriented_normal=normal)
    lb = lower_bound_mg("oriented", pts, np.arange(P), bmin, bmax, axis, cone_cos)
    ub = upper_bound_mg("oriented", pts, np.arange(P), bmin, bmax, axis, cone_cos)
    check("oriented", pts, lb, ub, lights, K)
    assert np.mean(lb.max(1) > 0) > 0.15
    assert np.all(lb[cone_cos <= -1] == 0)


def test_directional_lower_bound():
    rng = np.random.default_rng(600)
    pts = random_points(rng, P)
    towards = pts.normal.astype(np.float64)
    axis, half, _ = random_cones(rng, P, towards)
    narrow = rng.random(P) < 0.5
    half[narrow] = rng.uniform(0, 0.05, int(narrow.sum()))
    d = directions_in_cones(rng, axis, half, K)
    box = d.reshape(P, K, 3)
    bmin, bmax = box.min(1), box.max(1)
    lights = dict(directional_direction=d)
    lb = lower_bound_mg("directional", pts, np.arange(P), bmin, bmax)
    ub = upper_bound_mg("directional", pts, np.arange(P), bmin, bmax)
    check("directional", pts, lb, ub, lights, K)
    assert np.mean(lb.max(1) > 0) > 0.3


def test_single_lights_and_glossy_peak():
    # degenerate boxes (one light), half of them on the glossy peak: the
    # lower bound must still hold for exponents up to 10^4
    rng = np.random.default_rng(9)
    p = 20000
    pts = random_points(rng, p)
    d = unit(rng, p)
    d[: p // 2] = pts.mirror[: p // 2]
    dist = np.exp(rng.uniform(math.log(0.01), math.log(100), p))
    pos = (pts.position + d * dist[:, None]).astype(np.float32)
    nl = unit(rng, p).astype(np.float32)
    nl[: p // 2] = -d[: p // 2]
    lights = dict(oriented_position=pos, oriented_normal=nl, directional_direction=d.astype(np.float32),
                  omni_position=pos, omni_spot_axis=nl, omni_spot_cos_half=np.full(p, -2, np.float32),
                  omni_spot_blend=np.zeros(p, np.float32))
    for kind in ("omni", "oriented", "directional"):
        box = lights["directional_direction"] if kind == "directional" else pos
        lb = lower_bound_mg(kind, pts, None, box, box, nl, np.ones(p, np.float32),
                            spot_free=np.ones(p, bool))
        mg, _, _ = eval_mg(kind, pts, None, lights, np.arange(p))
        assert np.all(lb <= mg), kind
        CASES["total"] += p
        # tight: the light is known exactly
        ok = mg > 1e-3 * mg.max()
        assert np.median(lb[ok] / mg[ok]) > 0.99, kind


def test_total_random_cases():
    assert CASES["total"] >= 300_000, CASES


def test_lower_bound_is_tight_for_a_tiny_far_box():
    # Lambert x = 0, normal z; 1 mm boxes 10 m away in upper-hemisphere
    # directions; oriented lights facing x within a cone of 0.01 rad
    rng = np.random.default_rng(8)
    p = 2000
    pts, d, bmin, bmax, lights = tiny_far_boxes(rng, p)
    for kind in ("omni", "oriented"):
        lb = lower_bound_mg(kind, pts, None, bmin, bmax, (-d).astype(np.float32),
                            np.full(p, math.cos(0.01), np.float32), spot_free=np.ones(p, bool))
        mg, _, _ = eval_mg(kind, pts, np.repeat(np.arange(p), 4), lights, np.arange(4 * p))
        ratio = lb[:, 0] / mg[:, 0].reshape(p, 4).min(1)
        assert np.all(ratio <= 1) and np.all(ratio > 0.99), (kind, ratio.min())
    # directional: a cone of 1e-4 rad around d
    dd = directions_in_cones(rng, d.astype(np.float32), np.full(p, 1e-4), 4)
    box = dd.reshape(p, 4, 3)
    lb = lower_bound_mg("directional", pts, None, box.min(1), box.max(1))
    mg, _, _ = eval_mg("directional", pts, np.repeat(np.arange(p), 4),
                       dict(directional_direction=dd), np.arange(4 * p))
    ratio = lb[:, 0] / mg[:, 0].reshape(p, 4).min(1)
    assert np.all(ratio <= 1) and np.all(ratio > 0.99), ratio.min()


def test_inside_box_and_empty():
    rng = np.random.default_rng(7)
    p = 500
    pts = random_points(rng, p)
    x = pts.position
    bmin, bmax = x - 0.5, x + 0.5
    for kind in ("omni", "oriented"):
        lb = lower_bound_mg(kind, pts, None, bmin, bmax, unit(rng, p).astype(np.float32),
                            np.ones(p, np.float32), spot_free=np.ones(p, bool))
        assert np.all(lb == 0)
    z = np.zeros((0, 3), np.float32)
    for kind in ("omni", "oriented", "directional"):
        assert lower_bound_mg(kind, pts, np.zeros(0, int), z, z, z, np.zeros(0, np.float32),
                              spot_free=np.zeros(0, bool)).shape == (0, 3)


def test_node_spot_free():
    rng = np.random.default_rng(11)
    n = 300
    pos = rng.random((n, 3))
    tree = build_light_tree("omni", pos, rng.random((n, 3)) + 0.1)
    cos_half = np.where(rng.random(n) < 0.02, 0.5, -2).astype(np.float32)
    flag = node_spot_free(tree, cos_half)
    # brute force: the lights under every node
    k = tree.node_left.shape[0]
    under = [None] * k
    for i in range(k - 1, -1, -1):          # children have larger indices
        under[i] = ([tree.node_light[i]] if tree.node_light[i] >= 0
                    else under[tree.node_left[i]] + under[tree.node_right[i]])
    expect = np.array([np.all(cos_half[u] < -1) for u in under])
    np.testing.assert_array_equal(flag, expect)
    assert 0 < flag.mean() < 1
