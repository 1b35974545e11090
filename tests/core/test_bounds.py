"""Property tests: upper_bound_mg >= eval_mg for every light of a node.

Seeded random shading points (random normals, viewers, materials: pure
diffuse, pure glossy, mixed, exponents 0..10^4 with most in 1..1000), random
boxes (some degenerate, some straddling the tangent plane or centred on the
mirror direction, some far from the origin), lights sampled inside the boxes
(often snapped to faces and corners), normals inside random cones, and
direction boxes built as the bounding box of sampled unit directions.
Every comparison is per colour channel against eval_mg in float32.
"""

import math

import numpy as np
import pytest

from lightcuts_core.bounds import upper_bound_mg
from lightcuts_core.shading import ShadingPoints, eval_mg, orthonormal_basis

from bound_cases import lights_in_boxes, tiny_far_boxes, unit

P = 12000          # shading points (= nodes) per round
K = 8              # lights sampled per node
ROUNDS = 2         # -> 3 kinds x ROUNDS x P x K = 576,000 (point, light) cases
CASES = {"total": 0}



def random_points(rng, p, far=False):
    n = unit(rng, p)
    wo = unit(rng, p)
    wo *= np.where(np.sum(wo * n, 1) < 0, -1, 1)[:, None]          # viewer's side
    # a few grazing viewers and viewers along the normal
    k = p // 20
    wo[:k] = n[:k]
    kind = rng.integers(0, 4, p)              # 0 diffuse, 1 glossy, 2, 3 mixed
    diffuse = rng.random((p, 3)) * (kind != 1)[:, None]
    specular = rng.random((p, 3)) * (kind != 0)[:, None]
    specular[rng.random((p, 3)) < 0.1] = 0    # some black channels
    exponent = np.exp(rng.uniform(0, math.log(1000), p))
    exponent[rng.random(p) < 0.05] = 1000
    exponent[rng.random(p) < 0.05] = 1
    exponent[rng.random(p) < 0.02] = 0
    exponent[rng.random(p) < 0.02] = 10000
    position = rng.normal(size=(p, 3)) * 3
    if far:
        position += rng.choice([-1000, 1000], size=(p, 3)) * rng.random((p, 1))
    return ShadingPoints(position, n, n, wo, diffuse, specular, exponent)


def random_boxes(rng, pts, directional=False):
    """One box per point: (bmin, bmax) float32 (P,3); not containing x
    (the inside case is tested separately)."""
    p = len(pts)
    x = pts.position.astype(np.float64)
    n = pts.normal.astype(np.float64)
    r = pts.mirror.astype(np.float64)
    dist = np.exp(rng.uniform(math.log(0.01), math.log(50), p))
    direction = unit(rng, p)
    mode = rng.integers(0, 5, p)
    # 1: towards the mirror direction (glossy peak), 2: on the tangent plane
    direction[mode == 1] = r[mode == 1]
    tangent = np.cross(n, unit(rng, p))
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    graze = mode == 2
    direction[graze] = tangent[graze]
    centre = x + direction * dist[:, None]
    size = dist[:, None] * np.exp(rng.uniform(math.log(1e-4), math.log(2), (p, 3)))
    size[rng.random((p, 3)) < 0.15] = 0                  # flat / degenerate boxes
    size[mode == 3] = 0                                  # a single light
    half = 0.5 * size
    # keep x outside: shrink boxes that would contain it
    inside = np.all(np.abs(centre - x) <= half, 1)
    half[inside] = np.abs(centre - x)[inside] * 0.5
    bmin = (centre - half).astype(np.float32)
    bmax = (centre + half).astype(np.float32)
    return bmin, bmax


def random_cones(rng, p):
    axis = unit(rng, p).astype(np.float32)
    half = rng.uniform(0, math.pi, p)
    pick = rng.random(p)
    half[pick < 0.1] = 0
    half[(pick >= 0.1) & (pick < 0.2)] = math.pi / 2
    half[(pick >= 0.2) & (pick < 0.25)] = math.pi
    half[(pick >= 0.25) & (pick < 0.35)] = rng.uniform(0, 1e-3, int(np.sum((pick >= 0.25) & (pick < 0.35))))
    # float32 cosines rounded towards -1, as the light tree stores them
    cos64 = np.cos(half)
    cone_cos = cos64.astype(np.float32)
    cone_cos = np.where(cone_cos > cos64, np.nextafter(cone_cos, np.float32(-2)), cone_cos)
    cone_cos = np.maximum(cone_cos, np.float32(-1))
    cone_cos[pick >= 0.97] = -1                 # whole sphere flag
    half[pick >= 0.97] = math.pi
    return axis, half, cone_cos


def directions_in_cones(rng, axis, half, k):
    """(P*K,3) float32 unit directions inside the cones, many on the rim."""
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


def spot_lights(rng, n):
    cos_half = np.cos(rng.uniform(0.01, math.pi, n)).astype(np.float32)
    cos_half[rng.random(n) < 0.3] = -2
    blend = rng.random(n).astype(np.float32)
    blend[rng.random(n) < 0.3] = 0
    return unit(rng, n).astype(np.float32), cos_half, blend


def check(kind, pts, bound, lights, light_idx, k):
    """Every light's mg <= the bound of its node, per channel."""
    point_idx = np.repeat(np.arange(len(pts)), k)
    mg, _, _ = eval_mg(kind, pts, point_idx, lights, light_idx)
    b = np.repeat(bound, k, 0)
    assert np.all(np.isfinite(mg)) and np.all(mg >= 0)
    bad = mg > b
    if bad.any():
        i, c = np.argwhere(bad)[0]
        pytest.fail(f"{kind}: {int(bad.sum())} violations; e.g. pair {i} channel {c}: "
                    f"mg {mg[i, c]!r} > bound {b[i, c]!r} (ratio {mg[i, c] / b[i, c]!r})")
    CASES["total"] += mg.shape[0]
    return mg, b


@pytest.mark.parametrize("round_", range(ROUNDS))
def test_omni_bound_is_conservative(round_):
    rng = np.random.default_rng(100 + round_)
    pts = random_points(rng, P, far=round_ % 2 == 1)
    bmin, bmax = random_boxes(rng, pts)
    bound = upper_bound_mg("omni", pts, np.arange(P), bmin, bmax)
    assert bound.shape == (P, 3) and bound.dtype == np.float32
    assert np.all(np.isfinite(bound)) and np.all(bound >= 0)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    axis, cos_half, blend = spot_lights(rng, P * K)
    lights = dict(omni_position=pos, omni_spot_axis=axis, omni_spot_cos_half=cos_half,
                  omni_spot_blend=blend)
    mg, b = check("omni", pts, bound, lights, np.arange(P * K), K)
    # the bound is 0 only where every light contributes 0 (implied by the
    # check); make sure both zero and positive bounds were exercised
    assert 0.2 < np.mean(bound == 0) < 0.8
    assert np.mean(mg > 0) > 0.1


@pytest.mark.parametrize("round_", range(ROUNDS))
def test_oriented_bound_is_conservative(round_):
    rng = np.random.default_rng(200 + round_)
    pts = random_points(rng, P, far=round_ % 2 == 1)
    bmin, bmax = random_boxes(rng, pts)
    axis, half, cone_cos = random_cones(rng, P)
    bound = upper_bound_mg("oriented", pts, np.arange(P), bmin, bmax, axis, cone_cos)
    assert bound.shape == (P, 3) and np.all(np.isfinite(bound)) and np.all(bound >= 0)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    normal = directions_in_cones(rng, axis, half, K)
    lights = dict(oriented_position=pos, oriented_normal=normal)
    mg, b = check("oriented", pts, bound, lights, np.arange(P * K), K)
    assert 0.2 < np.mean(bound == 0) < 0.9
    assert np.mean(mg > 0) > 0.05
    # without a cone the bound is the omni bound (emitter cos <= 1)
    omni = upper_bound_mg("omni", pts, None, bmin, bmax)
    assert np.all(upper_bound_mg("oriented", pts, None, bmin, bmax) == omni)
    assert np.all(bound <= omni)


@pytest.mark.parametrize("round_", range(ROUNDS))
def test_directional_bound_is_conservative(round_):
    rng = np.random.default_rng(300 + round_)
    pts = random_points(rng, P)
    axis, half, _ = random_cones(rng, P)
    # a third of the nodes are narrow (sun-like) cones
    narrow = rng.random(P) < 0.33
    half[narrow] = rng.uniform(0, 0.05, int(narrow.sum()))
    d = directions_in_cones(rng, axis, half, K)
    box = d.reshape(P, K, 3)
    bmin, bmax = box.min(1), box.max(1)
    bound = upper_bound_mg("directional", pts, np.arange(P), bmin, bmax)
    assert bound.shape == (P, 3) and np.all(np.isfinite(bound)) and np.all(bound >= 0)
    lights = dict(directional_direction=d)
    mg, b = check("directional", pts, bound, lights, np.arange(P * K), K)
    assert 0.1 < np.mean(bound == 0) < 0.9


def test_total_random_cases():
    # runs after the property tests in file order
    assert CASES["total"] >= 100_000, CASES


def test_inside_the_box_is_infinite():
    rng = np.random.default_rng(7)
    p = 2000
    pts = random_points(rng, p)
    pts.diffuse[:] = np.maximum(pts.diffuse, 0.1)           # no black channel
    x = pts.position
    half = rng.random((p, 3)).astype(np.float32) + 0.01
    off = (rng.random((p, 3)) * 2 - 1) * half * 0.99
    off[:100, 0] = half[:100, 0]                             # on a face
    bmin, bmax = x - half + off, x + half + off
    bmin = np.minimum(bmin, x)
    bmax = np.maximum(bmax, x)
    axis, _, cone_cos = random_cones(rng, p)
    for kind in ("omni", "oriented"):
        b = upper_bound_mg(kind, pts, None, bmin, bmax, axis, cone_cos)
        assert np.all(np.isposinf(b)), kind
    # a black channel stays 0 (no inf * 0 = nan)
    pts.diffuse[:, 1] = 0
    pts.specular[:, 1] = 0
    b = upper_bound_mg("omni", pts, None, bmin, bmax)
    assert np.all(b[:, 1] == 0) and np.all(np.isposinf(b[:, [0, 2]]))
    # a directional box containing the origin is finite: the box trick gives 1
    b = upper_bound_mg("directional", pts, None, np.full((p, 3), -1, np.float32),
                       np.ones((p, 3), np.float32))
    assert np.all(np.isfinite(b))


def test_bound_is_tight_for_a_tiny_far_box():
    # a Lambert point x = 0, normal z; tiny boxes (1 mm) 10 m away in random
    # upper-hemisphere directions
    rng = np.random.default_rng(8)
    p = 2000
    pts, d, bmin, bmax, lights = tiny_far_boxes(rng, p)
    for kind, cone in (("omni", None), ("oriented", (-d).astype(np.float32))):
        bound = upper_bound_mg(kind, pts, None, bmin, bmax, cone,
                               None if cone is None else np.full(p, math.cos(0.01), np.float32))
        mg, _, _ = eval_mg(kind, pts, np.repeat(np.arange(p), 4), lights, np.arange(4 * p))
        ratio = bound[:, 0] / mg[:, 0].reshape(p, 4).max(1)
        assert np.all(ratio >= 1) and np.all(ratio < 1.01), (kind, ratio.max())


def test_bound_is_tight_for_a_single_light():
    # degenerate box (one light): bound / mg -> 1 up to the float32 inflation,
    # including glossy lobes up to n = 1000 and the emitter cosine
    rng = np.random.default_rng(9)
    p = 5000
    pts = random_points(rng, p)
    pts.exponent[:] = np.minimum(pts.exponent, 1000)
    d = unit(rng, p)
    d[: p // 2] = pts.mirror[: p // 2]                     # on the glossy peak
    dist = np.exp(rng.uniform(math.log(0.1), math.log(100), p))
    pos = (pts.position + d * dist[:, None]).astype(np.float32)
    nl = unit(rng, p).astype(np.float32)
    lights = dict(oriented_position=pos, oriented_normal=nl,
                  directional_direction=d.astype(np.float32))
    for kind in ("oriented", "directional"):
        box = pos if kind == "oriented" else lights["directional_direction"]
        bound = upper_bound_mg(kind, pts, None, box, box, nl, np.ones(p, np.float32))
        mg, wi, _ = eval_mg(kind, pts, None, lights, np.arange(p))
        cos_r = np.sum(pts.normal * wi, 1)
        cos_e = -np.sum(nl * wi, 1) if kind == "oriented" else np.ones(p)
        total = mg @ np.float32([1, 1, 1])
        ok = (cos_r > 0.1) & (cos_e > 0.1) & (total > 0)
        assert ok.sum() > p // 10
        ratio = (bound[ok] @ np.float32([1, 1, 1])) / total[ok]
        assert np.all(ratio >= 1) and np.all(ratio < 1.01), (kind, ratio.max())


def test_empty_and_none_index():
    rng = np.random.default_rng(10)
    pts = random_points(rng, 10)
    z = np.zeros((0, 3), np.float32)
    for kind in ("omni", "oriented", "directional"):
        b = upper_bound_mg(kind, pts, np.zeros(0, int), z, z, z, np.zeros(0, np.float32))
        assert b.shape == (0, 3)
    bmin = (pts.position + 1).astype(np.float32)
    a = upper_bound_mg("omni", pts, None, bmin, bmin + 1)
    b = upper_bound_mg("omni", pts, np.arange(10), bmin, bmin + 1)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kind", ["omni", "oriented", "directional"])
def test_error_bound_is_luminance_of_upper_bound(kind):
    # bounds.error_bound (the refinement's fused path through a NodeTable)
    # equals luminance(upper_bound_mg * node_intensity) up to float32
    # rounding, with the same infinite entries (x inside the box, nan -> inf)
    from lightcuts_core.bounds import NodeTable, error_bound
    from lightcuts_core.shading import LUMINANCE
    rng = np.random.default_rng(11)
    p, k = 6000, 3000
    pts = random_points(rng, p, far=True)
    node_pt = rng.integers(0, p, k)
    sub = pts.take(node_pt)
    bmin, bmax = random_boxes(rng, sub, directional=kind == "directional")
    if kind == "directional":
        bmin, bmax = np.clip(bmin / 10, -1, 1), np.clip(bmax / 10, -1, 1)
    else:
        # a tenth of the boxes contain their point
        inside = rng.random(k) < 0.1
        bmin[inside] = np.minimum(bmin[inside], sub.position[inside])
        bmax[inside] = np.maximum(bmax[inside], sub.position[inside])
    axis, _, cone_cos = random_cones(rng, k)
    intensity = rng.random((k, 3)).astype(np.float32)
    intensity[rng.random((k, 3)) < 0.05] = 0
    table = NodeTable(bmin, bmax, intensity, axis, cone_cos)
    # pairs: each node with its own point and with random other points, in
    # point order as in the refinement wavefront (several chunks)
    nodes = np.concatenate([np.arange(k), rng.integers(0, k, 40000)])
    pt = np.concatenate([node_pt, rng.integers(0, p, 40000)])
    order = np.argsort(pt, kind="stable")
    pt, nodes = pt[order], nodes[order]
    err = error_bound(kind, pts, pt, table, nodes)
    ub = upper_bound_mg(kind, pts, pt, bmin[nodes], bmax[nodes], axis[nodes], cone_cos[nodes])
    with np.errstate(invalid="ignore"):
        ref = (ub * intensity[nodes]) @ LUMINANCE
    ref[np.isnan(ref)] = np.inf
    assert err.dtype == np.float32 and err.shape == pt.shape
    np.testing.assert_array_equal(np.isinf(err), np.isinf(ref))
    if kind != "directional":
        assert np.sum(np.isinf(ref)) > 100
    fin = np.isfinite(ref)
    np.testing.assert_allclose(err[fin], ref[fin], rtol=2e-6, atol=1e-37)
    assert np.mean(ref == 0) > 0.05 and np.mean(ref[fin] > 0) > 0.2


def test_single_normal_cones_seen_edge_on_from_behind_bound_to_zero():
    """Downward emitters (one normal: cos_b = 1) in a horizontal box, seen
    from points just above their plane (a ceiling 4 mm above its fixtures)
    and far to the side: every light is behind its emitter, so the bound is
    0 (it was > 0 when the cone was widened in cosine, and such points
    refined to max_cut); points just below the plane are lit and bounded."""
    rng = np.random.default_rng(7)
    p = 4000
    down = np.tile(np.float32([0, 0, -1]), (p, 1))
    centre = rng.uniform(-5, 5, (p, 3)) * np.array([1, 1, 0])
    half = np.stack([rng.uniform(0.01, 0.6, p), rng.uniform(0.01, 0.6, p), np.zeros(p)], 1)
    bmin = (centre - half).astype(np.float32)
    bmax = (centre + half).astype(np.float32)
    # points 4 mm above or below the plane z = 0, up to 20 m to the side
    side = rng.uniform(-20, 20, (p, 3)) * np.array([1, 1, 0])
    for dz, expect_zero in ((0.004, True), (-0.004, False)):
        normal = np.tile(np.float32([0, 0, -np.sign(dz)]), (p, 1))  # facing the plane
        pts = ShadingPoints((side + [0, 0, dz]).astype(np.float32), normal, normal, normal,
                            np.full((p, 3), 0.7), np.zeros((p, 3)), np.ones(p))
        cone_cos = np.ones(p, np.float32)
        bound = upper_bound_mg("oriented", pts, None, bmin, bmax, down, cone_cos)
        if expect_zero:
            assert np.all(bound == 0)
        else:
            pos = lights_in_boxes(rng, bmin, bmax, K)
            lights = dict(oriented_position=pos, oriented_normal=np.repeat(down, K, 0))
            mg, _ = check("oriented", pts, bound, lights, np.arange(p * K), K)
            assert np.mean(mg > 0) > 0.9
