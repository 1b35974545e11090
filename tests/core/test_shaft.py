"""Property tests of the conservative shaft test (lightcuts_core.shaft).

The reference decides whether a triangle meets the shaft H = conv(apex, box)
exactly (float64) by the separating-axis theorem for two convex polytopes,
over a superset of the candidate axes: H is given by its 9 vertices (apex +
8 box corners) and its faces / edges are not enumerated; instead

    - the normals of every plane through 3 of the 9 vertices (84; they
      include the normals of all faces of H),
    - the triangle's normal,
    - triangle edge x (difference of two hull vertices) (3 x 36; these
      include all edge-edge cross products),
    - in-plane axes for coplanar configurations: triangle normal x triangle
      edge, triangle normal x hull difference, triple normal x triangle
      edge.

Two convex polytopes are disjoint iff some candidate axis separates their
projections; extra axes are harmless (each tested axis is a genuine
projection). Intersecting = no axis with a positive gap.
"""

import itertools

import numpy as np
import pytest

from lightcuts_core import shaft
from lightcuts_core.shaft import TriangleBVH, shaft_triangle_separated, shafts_empty

CASES = {"pairs": 0, "box_pairs": 0}


def _corners(lo, hi):
    return [np.where([(c >> 0) & 1, (c >> 1) & 1, (c >> 2) & 1], hi, lo) for c in range(8)]


def hull_vertices(apex, bmin, bmax, apex_max=None):
    """(R,9,3) float64: apex + 8 corners; with apex_max (a box apex)
    (R,16,3): the 8 corners of each box."""
    a = apex.astype(np.float64)
    lo, hi = bmin.astype(np.float64), bmax.astype(np.float64)
    first = [a] if apex_max is None else _corners(a, apex_max.astype(np.float64))
    return np.stack(first + _corners(lo, hi), axis=1)


def exact_gap(apex, bmin, bmax, tri, chunk=2000, apex_max=None):
    """(R,) float64: the largest separating gap over the candidate axes
    (unit axes); <= 0 means the triangle meets the hull."""
    out = np.empty(apex.shape[0])
    n_v = 9 if apex_max is None else 16
    triples = np.array(list(itertools.combinations(range(n_v), 3)))
    pairs = np.array(list(itertools.combinations(range(n_v), 2)))
    if apex_max is not None:
        chunk = min(chunk, 150)
    for s in range(0, apex.shape[0], chunk):
        e = slice(s, s + chunk)
        h = hull_vertices(apex[e], bmin[e], bmax[e],
                          None if apex_max is None else apex_max[e])  # (r,V,3)
        t = tri[e].astype(np.float64)                                 # (r,3,3)
        te = t[:, [1, 2, 0]] - t                                      # (r,3,3) edges
        tn = np.cross(te[:, 0], te[:, 1])[:, None]                    # (r,1,3)
        hd = h[:, pairs[:, 1]] - h[:, pairs[:, 0]]                    # (r,36,3)
        p0, p1, p2 = (h[:, triples[:, i]] for i in range(3))
        hn = np.cross(p1 - p0, p2 - p0)                               # (r,84,3)
        axes = [hn, tn,
                np.cross(te[:, :, None], hd[:, None]).reshape(-1, 3 * len(pairs), 3),
                np.cross(tn, te),
                np.cross(tn, hd),
                np.cross(hn[:, :, None], te[:, None]).reshape(-1, 3 * len(triples), 3)]
        ax = np.concatenate(axes, axis=1)                             # (r,A,3)
        length = np.linalg.norm(ax, axis=2)
        scale = np.abs(h).max(axis=(1, 2)) + np.abs(t).max(axis=(1, 2))
        valid = length > 1e-9 * scale[:, None] ** 2
        ax = ax / np.where(valid, length, 1)[:, :, None]
        ph = np.einsum("rak,rvk->rav", ax, h)
        pt = np.einsum("rak,rvk->rav", ax, t)
        gap = np.maximum(pt.min(2) - ph.max(2), ph.min(2) - pt.max(2))
        gap[~valid] = -np.inf
        out[e] = gap.max(1)
    return out


def random_shafts(rng, n):
    """apex, bmin, bmax (n,3) float32: boxes of random size (some flat, some
    points), apexes mostly outside, some inside or on a face plane."""
    centre = rng.normal(size=(n, 3)) * 3
    size = np.exp(rng.uniform(np.log(0.01), np.log(3), (n, 3)))
    size[rng.random((n, 3)) < 0.1] = 0                       # flat boxes
    size[rng.random(n) < 0.05] = 0                           # a single point
    bmin = centre - 0.5 * size
    bmax = centre + 0.5 * size
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    apex = centre + d * np.exp(rng.uniform(np.log(0.1), np.log(20), n))[:, None]
    mode = rng.random(n)
    inside = mode < 0.05
    apex[inside] = bmin[inside] + rng.random((int(inside.sum()), 3)) * size[inside]
    on_face = (mode >= 0.05) & (mode < 0.1)                  # apex in a face's plane
    k = rng.integers(0, 3, n)
    rows = np.flatnonzero(on_face)
    apex[rows, k[rows]] = bmin[rows, k[rows]]
    return apex.astype(np.float32), bmin.astype(np.float32), bmax.astype(np.float32)


def random_triangles(rng, apex, bmin, bmax, mode, apex_max=None):
    """(n,3,3) float32 triangles of one category relative to the shafts."""
    n = apex.shape[0]
    h = hull_vertices(apex, bmin, bmax, apex_max)
    n_v = h.shape[1]
    scale = np.linalg.norm(bmax.astype(np.float64) - apex, axis=1)[:, None] + 0.1

    def hull_point(k=1):
        w = rng.exponential(size=(n, k, n_v)) ** 3           # spread towards vertices
        w /= w.sum(2, keepdims=True)
        return np.einsum("nkv,nvc->nkc", w, h)

    def rand_dir(k):
        d = rng.normal(size=(n, k, 3))
        return d / np.linalg.norm(d, axis=2, keepdims=True)

    if mode == "inside":
        t = hull_point(3)
    elif mode == "crossing":
        t = hull_point(3)
        t[:, 1:] += rand_dir(2) * scale[:, None] * rng.uniform(0.2, 3, (n, 2, 1))
    elif mode == "touching":
        # a vertex (or an edge's midpoint) at a hull vertex or on a box face
        v = h[np.arange(n), rng.integers(0, n_v, n)]
        on_face = rng.random(n) < 0.4
        lo, hi = bmin.astype(np.float64), bmax.astype(np.float64)
        f = lo + rng.random((n, 3)) * (hi - lo)
        k = rng.integers(0, 3, n)
        f[np.arange(n), k] = np.where(rng.random(n)[:, None] < 0.5, lo, hi)[np.arange(n), k]
        v[on_face] = f[on_face]
        d = rand_dir(2) * scale[:, None] * rng.uniform(0.05, 2, (n, 2, 1))
        t = np.stack([v, v + d[:, 0], v + d[:, 1]], axis=1)
        edge = rng.random(n) < 0.3                           # v is the midpoint of an edge
        t[edge, 0] = v[edge] - d[edge, 0]
    elif mode == "far":
        c = apex + rand_dir(1)[:, 0] * scale * rng.uniform(1.5, 10, (n, 1))
        t = c[:, None] + rand_dir(3) * scale[:, None] * rng.uniform(0.01, 1, (n, 3, 1))
    elif mode == "near":
        c = hull_point(1)[:, 0] + rand_dir(1)[:, 0] * scale * rng.uniform(0.05, 1, (n, 1))
        t = c[:, None] + rand_dir(3) * scale[:, None] * rng.uniform(0.01, 0.5, (n, 3, 1))
    elif mode == "enclosing":
        # a large triangle whose plane passes through the hull
        c = hull_point(1)[:, 0]
        nrm = rand_dir(1)[:, 0]
        u = np.cross(nrm, rand_dir(1)[:, 0])
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        w = np.cross(nrm, u)
        r = scale * 50
        ang = np.array([0, 2 * np.pi / 3, 4 * np.pi / 3]) + rng.uniform(0, 1, (n, 1))
        t = c[:, None] + r[:, None] * (np.cos(ang)[:, :, None] * u[:, None]
                                       + np.sin(ang)[:, :, None] * w[:, None])
    else:
        raise ValueError(mode)
    return t.astype(np.float32)


MODES = ("inside", "crossing", "touching", "far", "near", "enclosing")


@pytest.mark.parametrize("mode", MODES)
def test_never_empty_when_a_triangle_meets_the_hull(mode):
    rng = np.random.default_rng(10 + MODES.index(mode))
    n = 3600
    apex, bmin, bmax = random_shafts(rng, n)
    tri = random_triangles(rng, apex, bmin, bmax, mode)
    gap = exact_gap(apex, bmin, bmax, tri)
    meets = gap <= 0
    for eps in (0.0, 1e-4):
        sep = shaft_triangle_separated(apex, bmin, bmax, tri, eps=eps)
        bad = sep & meets
        assert not bad.any(), (mode, eps, np.flatnonzero(bad)[:5], gap[bad][:5])
    CASES["pairs"] += n
    if mode in ("inside", "crossing", "enclosing"):
        assert meets.mean() > 0.95, (mode, meets.mean())
    if mode == "touching":
        assert 0.2 < meets.mean(), meets.mean()
    if mode in ("far", "near"):
        # not trivially conservative: clearly separated triangles are culled
        clear = gap > 0.02 * np.linalg.norm(bmax - apex, axis=1)
        sep = shaft_triangle_separated(apex, bmin, bmax, tri)
        assert clear.sum() > n // 4
        assert sep[clear].mean() > 0.9, (mode, sep[clear].mean())


def random_box_apexes(rng, apex, bmin, bmax):
    """Box apexes [lo, hi] (n,3) float32 around the point apexes: blocks of
    shading points (some flat like points on a wall, some points, some
    reaching into or around the node box)."""
    n = apex.shape[0]
    size = np.exp(rng.uniform(np.log(0.001), np.log(2), (n, 3)))
    size[rng.random((n, 3)) < 0.3] = 0                       # flat (a wall's block)
    size[rng.random(n) < 0.05] = 0                           # a point
    lo = apex - rng.random((n, 3)) * size
    hi = lo + size
    return lo.astype(np.float32), np.maximum(hi.astype(np.float32), lo.astype(np.float32))


@pytest.mark.parametrize("mode", MODES)
def test_box_apex_never_empty_when_a_triangle_meets_the_hull(mode):
    # the hull of two boxes (a block of shading points and a node's box)
    rng = np.random.default_rng(40 + MODES.index(mode))
    n = 1500
    apex, bmin, bmax = random_shafts(rng, n)
    alo, ahi = random_box_apexes(rng, apex, bmin, bmax)
    tri = random_triangles(rng, alo, bmin, bmax, mode, apex_max=ahi)
    gap = exact_gap(alo, bmin, bmax, tri, apex_max=ahi)
    meets = gap <= 0
    for eps in (0.0, 1e-4):
        sep = shaft_triangle_separated(alo, bmin, bmax, tri, eps=eps, apex_max=ahi)
        bad = sep & meets
        assert not bad.any(), (mode, eps, np.flatnonzero(bad)[:5], gap[bad][:5])
    CASES["box_pairs"] += n
    if mode in ("inside", "crossing", "enclosing"):
        assert meets.mean() > 0.95, (mode, meets.mean())
    if mode in ("far", "near"):
        clear = gap > 0.02 * np.linalg.norm(bmax - alo, axis=1)
        sep = shaft_triangle_separated(alo, bmin, bmax, tri, apex_max=ahi)
        assert clear.sum() > n // 4
        assert sep[clear].mean() > 0.9, (mode, sep[clear].mean())


def test_box_apex_of_zero_size_is_the_point_apex():
    rng = np.random.default_rng(7)
    apex, bmin, bmax = random_shafts(rng, 2000)
    tri = random_triangles(rng, apex, bmin, bmax, "near")
    a = shaft_triangle_separated(apex, bmin, bmax, tri)
    b = shaft_triangle_separated(apex, bmin, bmax, tri, apex_max=apex.copy())
    np.testing.assert_array_equal(a, b)


def test_case_count():
    # runs after the property tests in file order
    assert CASES["pairs"] >= 20_000, CASES
    assert CASES["box_pairs"] >= 9_000, CASES


def random_scene(rng, n_tri):
    """Small triangles scattered in a 10 m cube plus a few large ones."""
    c = rng.uniform(-5, 5, (n_tri, 1, 3))
    size = np.exp(rng.uniform(np.log(0.05), np.log(1.5), (n_tri, 1, 1)))
    t = c + rng.normal(size=(n_tri, 3, 3)) * size
    big = rng.random(n_tri) < 0.02
    t[big] = rng.uniform(-8, 8, (int(big.sum()), 3, 3))
    return t.astype(np.float32)


@pytest.mark.parametrize("seed", range(3))
def test_bvh_equals_brute_force(seed):
    rng = np.random.default_rng(50 + seed)
    tri = random_scene(rng, 300 + 200 * seed)
    bvh = TriangleBVH(tri)
    n = 800
    apex = rng.uniform(-6, 6, (n, 3)).astype(np.float32)
    c = rng.uniform(-6, 6, (n, 3))
    half = np.exp(rng.uniform(np.log(0.01), np.log(1.0), (n, 3)))
    half[rng.random((n, 3)) < 0.1] = 0
    bmin, bmax = (c - half).astype(np.float32), (c + half).astype(np.float32)
    # short shafts too, so that some are empty
    short = rng.random(n) < 0.5
    apex[short] = (c[short] + rng.normal(size=(int(short.sum()), 3)) * 0.5).astype(np.float32)
    empty = shafts_empty(bvh, apex, bmin, bmax)
    eps = shaft.EPS_REL * bvh.diagonal
    t = tri.shape[0]
    # brute force: the leaf test of every (shaft, triangle) pair
    cols = shaft._Shafts(apex, bmin, bmax, eps, bvh.scene_abs).cols
    rec = shaft._triangle_records(tri)
    si = np.repeat(np.arange(n), t)
    sep = shaft._triangles_separated(cols, si, np.tile(rec, (1, n)))
    brute = sep.reshape(n, t).all(axis=1)
    np.testing.assert_array_equal(empty, brute)
    assert 0.1 < empty.mean() < 0.9, empty.mean()
    # and against the exact reference on the shafts reported empty
    e = np.flatnonzero(empty)[:12]
    si, ti = np.repeat(e, t), np.tile(np.arange(t), e.size)
    gap = exact_gap(apex[si], bmin[si], bmax[si], tri[ti])
    assert np.all(gap > 0)


def test_apex_inside_box_and_degenerate_inputs():
    rng = np.random.default_rng(3)
    tri = random_scene(rng, 200)
    bvh = TriangleBVH(tri)
    # apex inside: the shaft is the box
    lo = np.float32([[20, 20, 20]])
    hi = np.float32([[21, 21, 21]])
    assert shafts_empty(bvh, np.float32([[20.5, 20.5, 20.5]]), lo, hi).all()
    t = np.float32([[[20.4, 20.4, 20.4], [20.6, 20.4, 20.4], [20.4, 20.6, 20.4]]])
    b2 = TriangleBVH(np.concatenate([tri, t]))
    assert not shafts_empty(b2, np.float32([[20.5, 20.5, 20.5]]), lo, hi).any()
    # no shafts, no triangles, a single triangle
    z = np.zeros((0, 3), np.float32)
    assert shafts_empty(bvh, z, z, z).shape == (0,)
    assert shafts_empty(TriangleBVH(np.zeros((0, 3, 3), np.float32)), lo, lo, hi).all()
    one = TriangleBVH(t)
    assert not shafts_empty(one, np.float32([[20.5, 20.5, 19]]), lo, hi).any()
    assert shafts_empty(one, np.float32([[25, 25, 25]]), lo + 2, hi + 2).all()


def test_own_surface_with_offset_apex():
    # a floor made of two large triangles; shading points on it, apex offset
    # along the normal by 1e-4 of the scene size: lights above are visible,
    # a box reaching down to the floor is not proven visible
    floor = np.float32([[[-10, -10, 0], [10, -10, 0], [10, 10, 0]],
                        [[-10, -10, 0], [10, 10, 0], [-10, 10, 0]]])
    bvh = TriangleBVH(floor)
    rng = np.random.default_rng(4)
    n = 2000
    x = np.zeros((n, 3), np.float32)
    x[:, :2] = rng.uniform(-9, 9, (n, 2))
    apex = x + np.float32([0, 0, 1]) * np.float32(1e-4 * 28)
    c = rng.uniform(-9, 9, (n, 3)).astype(np.float32)
    c[:, 2] = rng.uniform(0.05, 3, n)
    half = rng.uniform(0, 0.04, (n, 3)).astype(np.float32)
    assert shafts_empty(bvh, apex, c - half, c + half).all()
    lo = c - half
    lo[:, 2] = 0
    assert not shafts_empty(bvh, apex, lo, c + half).any()
    # without the offset the point's own triangle touches the apex
    assert not shafts_empty(bvh, x, c - half, c + half).any()


# ---------------------------------------------------------------------------
# surface cells (shaftcells.py): proofs per (cell, node), view independent


def test_every_apex_lies_in_its_surface_cell_box():
    """The key of an apex names a box that holds it (the proof's premise),
    at every scale and far from the origin; tilted normals get no cell."""
    from lightcuts_core.shaftcells import CellLayout
    rng = np.random.default_rng(7)
    for scale, shift in ((1.0, 0.0), (50.0, 1000.0), (0.01, -0.02)):
        layout = CellLayout.of(np.full(3, shift - scale), 2 * np.sqrt(3) * scale, 1e-4 * 2 * np.sqrt(3) * scale)
        n = 20000
        apex = (rng.uniform(-scale, scale, (n, 3)) + shift).astype(np.float32)
        axis = rng.integers(0, 3, n)
        normal = np.zeros((n, 3), np.float32)
        normal[np.arange(n), axis] = rng.choice([-1.0, 1.0], n)
        tilted = rng.random(n) < 0.2
        ti = np.flatnonzero(tilted)
        normal[ti, (axis[ti] + 1) % 3] = rng.uniform(0.1, 0.5, ti.size) * rng.choice([-1.0, 1.0], ti.size)
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        key = layout.keys(apex, normal)
        assert np.all(key[tilted] == -1)
        ok = key >= 0
        assert ok.sum() > 0.75 * n
        lo, hi = layout.boxes(key[ok])
        assert np.all(lo <= apex[ok]) and np.all(apex[ok] <= hi)
        # thin along the normal: the box reaches less than half the offset
        # (offset = 4 q) from the apex towards the surface (apex - offset n)
        rows, ax = np.arange(ok.sum()), axis[ok]
        down = np.where(normal[ok][rows, ax] > 0, apex[ok][rows, ax] - lo[rows, ax],
                        hi[rows, ax] - apex[ok][rows, ax])
        assert np.all(down < 0.5 * 4 * layout.slab)


def test_surface_cell_proofs_are_conservative_against_embree():
    """A (surface cell, node) pair proven fully visible really is: shadow
    rays from every sample point of the cell (thousands, on the partition
    room's floor, walls and partitions, both sides) to points of the node's
    box are never blocked (Embree). Every pair is tested through the cache,
    as a render does; the same rays to the unproven pairs are often blocked
    (the check can fail)."""
    from lightcuts_core.fullvisibility import FullVisibility
    from lightcuts_core.lightforest import LightForest
    from lightcuts_core.raytrace import Tracer
    from lightcuts_core.shadow import point_offset, proof_offset
    from lightcuts_core.testscenes import partition_room
    scene = partition_room(2000, 16, 12)
    forest = LightForest.build(scene, seed=0)
    offset = proof_offset(scene)     # (what a render with lower bounds builds FullVisibility with)
    fv = FullVisibility(scene, forest, offset)
    rng = np.random.default_rng(3)
    tri = scene.tri_vertices.astype(np.float64)
    m = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(m, axis=1)
    n_pts = 30000
    t = rng.choice(tri.shape[0], n_pts, p=area / area.sum())
    u, v = rng.random(n_pts), rng.random(n_pts)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    x = tri[t, 0] + u[:, None] * (tri[t, 1] - tri[t, 0]) + v[:, None] * (tri[t, 2] - tri[t, 0])
    gn = m[t] / np.linalg.norm(m[t], axis=1, keepdims=True)
    gn *= rng.choice([-1.0, 1.0], n_pts)[:, None]
    apex = (x + gn * point_offset(x, offset)[:, None]).astype(np.float32)   # (where the rays start)
    key = fv.cells.layout.keys(apex, gn.astype(np.float32))
    assert (key >= 0).mean() > 0.9
    n_omni = forest.omni_tree.node_rep.shape[0]
    node = rng.integers(0, n_omni, n_pts)
    # every pair of the same cell and node shares the cell's answer
    proven = fv.cells.prove(key, node, lambda lo, hi, nd: fv._shafts(forest, lo, hi, nd))
    assert proven.sum() > 1000
    # and a second look-up answers from the cache, without shafts
    tested = fv.shafts_tested
    np.testing.assert_array_equal(fv.cells.state(key, node), np.where(proven, 1, fv.cells.state(key, node)))
    np.testing.assert_array_equal(fv.cells.prove(key, node, lambda *a: pytest.fail("tested again")), proven)
    assert fv.shafts_tested == tested
    # the rays: each pair to 8 points of its node's box (4 corners + 4 inside)
    k = 8
    lo = forest.bbox_min[node].astype(np.float64)
    hi = forest.bbox_max[node].astype(np.float64)
    w = rng.random((n_pts, k, 3))
    w[:, :4] = rng.integers(0, 2, (n_pts, 4, 3))
    target = lo[:, None] + w * (hi - lo)[:, None]
    org = np.repeat(apex.astype(np.float64), k, axis=0)
    d = target.reshape(-1, 3) - org
    dist = np.linalg.norm(d, axis=1)
    keep = dist > 4 * offset
    tracer = Tracer(scene.tri_vertices)
    blocked = np.zeros(n_pts * k, bool)
    blocked[keep] = tracer.occluded(org[keep], d[keep] / dist[keep, None], dist[keep] - 2 * offset)
    blocked = blocked.reshape(n_pts, k).any(axis=1)
    assert not blocked[proven].any(), f"{int(blocked[proven].sum())} proven pairs see a blocked ray"
    assert blocked[~proven].mean() > 0.2
    tracer.close()


def test_sorted_lookup_matches_a_dictionary():
    """shaftcells.sorted_lookup (the pair caches' look-up) against a dict:
    present keys give their values, absent ones (before, between, after the
    keys, and in an empty table) found False with a zero value."""
    from lightcuts_core.shaftcells import sorted_lookup
    rng = np.random.default_rng(11)
    keys = np.unique(rng.integers(0, 1000, 300)).astype(np.int64)
    for vals in (rng.random(keys.size) < 0.5, rng.integers(1, 9, keys.size).astype(np.int64)):
        table = dict(zip(keys.tolist(), vals.tolist()))
        query = rng.integers(-5, 1010, 2000).astype(np.int64)
        found, got = sorted_lookup(keys, vals, query)
        assert got.dtype == vals.dtype
        np.testing.assert_array_equal(found, [q in table for q in query.tolist()])
        np.testing.assert_array_equal(got, [table.get(q, 0) for q in query.tolist()])
        assert found.any() and not found.all()
        found, got = sorted_lookup(keys[:0], vals[:0], query)
        assert not found.any() and not got.any()
