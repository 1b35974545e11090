"""Tests of lightcuts_core.lighttree: structure, bounds, cones, representatives,
determinism, and the PLOC build's quality against an exact greedy build."""

import numpy as np
import pytest

from lightcuts_core.scene import LIGHT_KINDS
from lightcuts_core.shading import LUMINANCE64 as LUMINANCE
from lightcuts_core.lighttree import (
    LightTree,
    _cone_union,
    build_light_tree,
    tree_metric,
)


# --------------------------------------------------------------------------
# Data


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_lights(n, seed=0, clustered=False):
    """position (n,3), intensity (n,3), normal (n,3) float32."""
    rng = np.random.default_rng(seed)
    if clustered:
        centres = rng.random((max(1, n // 50), 3)) * [10.0, 8.0, 3.0]
        position = centres[rng.integers(0, len(centres), n)] + 0.05 * rng.normal(size=(n, 3))
        normal = unit(np.array([0.0, 0.0, -1.0]) + 0.3 * rng.normal(size=(n, 3)))
        intensity = rng.lognormal(0.0, 1.0, (n, 1)) * rng.random((n, 3))
    else:
        position = rng.random((n, 3)) * [10.0, 8.0, 3.0]
        normal = unit(rng.normal(size=(n, 3)))
        intensity = rng.random((n, 3))
    return position.astype(np.float32), intensity.astype(np.float32), normal.astype(np.float32)


def build(kind, position, intensity, normal, seed=0):
    if kind == "directional":
        position = normal  # directional lights cluster by direction
    tree = build_light_tree(kind, position, intensity, normal, seed=seed, scene_diagonal=13.0)
    return tree, position


# --------------------------------------------------------------------------
# Invariant checks


def parents_of(tree):
    """(K,) parent id, -1 at the root."""
    parent = np.full(tree.n_nodes, -1, np.int64)
    internal = np.nonzero(tree.node_left >= 0)[0]
    parent[tree.node_left[internal]] = internal
    parent[tree.node_right[internal]] = internal
    return parent


def ancestor_chains(tree):
    """Yield (leaf_nodes, ancestor_nodes) pairs, one per tree level: for every
    leaf, its ancestors one step further up each time (masked when done)."""
    parent = parents_of(tree)
    leaves = np.nonzero(tree.node_left < 0)[0]
    current = parent[leaves]
    while np.any(current >= 0):
        alive = current >= 0
        yield leaves[alive], current[alive]
        current = np.where(alive, parent[np.maximum(current, 0)], -1)


def check_tree(tree, kind, position, intensity, normal):
    n = position.shape[0]
    k = 2 * n - 1
    assert isinstance(tree, LightTree)
    assert tree.kind == kind and tree.n_lights == n and tree.n_nodes == k
    for name, shape, dtype in [
        ("node_bbox_min", (k, 3), np.float32), ("node_bbox_max", (k, 3), np.float32),
        ("node_cone_axis", (k, 3), np.float32), ("node_cone_cos", (k,), np.float32),
        ("node_intensity", (k, 3), np.float32), ("node_rep", (k,), np.int32),
        ("node_left", (k,), np.int32), ("node_right", (k,), np.int32),
        ("node_light", (k,), np.int32),
    ]:
        a = getattr(tree, name)
        assert a.shape == shape and a.dtype == dtype, name
        assert a.flags.c_contiguous, name

    left, right, light = tree.node_left, tree.node_right, tree.node_light
    leaf = left < 0
    # leaves have no children and a light; internal nodes two children, no light
    assert np.array_equal(leaf, right < 0)
    assert np.array_equal(leaf, light >= 0)
    assert leaf.sum() == n
    # every light in exactly one leaf
    assert np.array_equal(np.sort(light[leaf]), np.arange(n))
    # every node except the root (0) is a child exactly once; parents first
    internal = np.nonzero(~leaf)[0]
    children = np.concatenate([left[internal], right[internal]])
    assert np.array_equal(np.sort(children), np.arange(1, k))
    assert np.all(left[internal] > internal) and np.all(right[internal] > internal)

    # leaves: box = the light's position, intensity = the light's, rep = light
    p32 = np.asarray(position, np.float32)
    assert np.array_equal(tree.node_bbox_min[leaf], p32[light[leaf]])
    assert np.array_equal(tree.node_bbox_max[leaf], p32[light[leaf]])
    np.testing.assert_allclose(tree.node_intensity[leaf], intensity[light[leaf]], rtol=1e-6)
    assert np.array_equal(tree.node_rep[leaf], light[leaf])

    # intensity = sum of children; root = total
    it = tree.node_intensity.astype(np.float64)
    np.testing.assert_allclose(it[internal], it[left[internal]] + it[right[internal]],
                               rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(it[0], np.asarray(intensity, np.float64).sum(axis=0),
                               rtol=1e-5, atol=1e-7)
    # boxes contain the children's boxes exactly
    for child in (left[internal], right[internal]):
        assert np.all(tree.node_bbox_min[internal] <= tree.node_bbox_min[child])
        assert np.all(tree.node_bbox_max[internal] >= tree.node_bbox_max[child])

    # representatives: exactly one child shares the parent's
    rep = tree.node_rep
    same_l = rep[internal] == rep[left[internal]]
    same_r = rep[internal] == rep[right[internal]]
    assert np.all(same_l ^ same_r)

    # direct checks against every ancestor of every leaf
    rep_found = np.zeros(k, bool)
    rep_found[leaf] = True
    axis = tree.node_cone_axis.astype(np.float64)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    half = np.arccos(np.clip(tree.node_cone_cos.astype(np.float64), -1, 1))
    for leaves, anc in ancestor_chains(tree):
        lp = p32[light[leaves]]
        assert np.all(tree.node_bbox_min[anc] <= lp) and np.all(tree.node_bbox_max[anc] >= lp)
        # representative is a descendant light: it is some leaf under anc
        rep_found[anc[rep[anc] == light[leaves]]] = True
        if kind == "oriented":
            nl = unit(np.asarray(normal, np.float64)[light[leaves]])
            angle = np.arccos(np.clip(np.einsum("ij,ij->i", nl, axis[anc]), -1, 1))
            assert np.all(angle <= half[anc] + 1e-4)
    assert np.all(rep_found)

    if kind == "oriented":
        assert np.all(tree.node_cone_cos >= -1) and np.all(tree.node_cone_cos <= 1)
        assert np.all(tree.node_cone_cos[leaf] == 1)
        np.testing.assert_allclose(tree.node_cone_axis[leaf], normal[light[leaf]], atol=1e-6)
    else:
        assert np.all(tree.node_cone_cos == -1)
        assert np.all(tree.node_cone_axis == np.float32([0, 0, 1]))


# --------------------------------------------------------------------------
# Tests


@pytest.mark.parametrize("kind", LIGHT_KINDS)
@pytest.mark.parametrize("n", [1, 2, 3, 17, 1000])
def test_invariants_random(kind, n):
    position, intensity, normal = random_lights(n, seed=n)
    tree, pos = build(kind, position, intensity, normal)
    check_tree(tree, kind, pos, intensity, normal)


@pytest.mark.parametrize("kind", LIGHT_KINDS)
def test_invariants_clustered(kind):
    position, intensity, normal = random_lights(3000, seed=5, clustered=True)
    tree, pos = build(kind, position, intensity, normal)
    check_tree(tree, kind, pos, intensity, normal)


def test_single_light_is_a_leaf_root():
    tree = build_light_tree("oriented", [[1, 2, 3]], [[1, 1, 1]], [[0, 0, -1]])
    assert tree.n_nodes == 1
    assert tree.node_left[0] == -1 and tree.node_right[0] == -1
    assert tree.node_light[0] == 0 and tree.node_rep[0] == 0
    assert tree.node_cone_cos[0] == 1
    assert np.array_equal(tree.node_cone_axis[0], np.float32([0, 0, -1]))


@pytest.mark.parametrize("kind", LIGHT_KINDS)
def test_empty_group_gives_empty_tree(kind):
    tree = build_light_tree(kind, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    assert tree.n_nodes == 0 and tree.n_lights == 0 and tree.root == -1
    assert tree.node_bbox_min.shape == (0, 3) and tree.node_rep.shape == (0,)


def test_bad_input_raises():
    p = np.zeros((4, 3))
    with pytest.raises(ValueError):
        build_light_tree("spot", p, p)
    with pytest.raises(ValueError):
        build_light_tree("oriented", p, p)  # no normals
    with pytest.raises(ValueError):
        build_light_tree("omni", p, np.zeros((3, 3)))
    with pytest.raises(ValueError):
        build_light_tree("oriented", p, p, np.zeros((4, 3)))  # zero normals
    with pytest.raises(ValueError):
        build_light_tree("omni", np.full((4, 3), np.nan), p)


def test_opposite_and_degenerate_cones():
    # normals in exactly opposite directions, and coincident positions
    normal = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 0, 1]], np.float32)
    position = np.zeros((5, 3), np.float32)
    intensity = np.ones((5, 3), np.float32)
    tree = build_light_tree("oriented", position, intensity, normal, scene_diagonal=2.0)
    check_tree(tree, "oriented", position, intensity, normal)
    assert tree.node_cone_cos[0] < 0.1  # opposite normals need (at least) a hemisphere


def test_cone_union_contains_both_cones():
    rng = np.random.default_rng(3)
    m = 20000
    a1, a2 = unit(rng.normal(size=(m, 3))), unit(rng.normal(size=(m, 3)))
    # include nearly equal and nearly opposite axes
    a2[:1000] = unit(a1[:1000] + 1e-7 * rng.normal(size=(1000, 3)))
    a2[1000:2000] = unit(-a1[1000:2000] + 1e-7 * rng.normal(size=(1000, 3)))
    t1, t2 = rng.random(m) * np.pi * 0.6, rng.random(m) * np.pi * 0.6
    t1[:500] = 0.0
    t2[:500] = 0.0
    axis, t = _cone_union(a1, t1, a2, t2)
    assert np.all(t >= np.maximum(t1, t2) - 1e-12) and np.all(t <= np.pi)
    np.testing.assert_allclose(np.linalg.norm(axis, axis=1), 1.0, atol=1e-9)
    # each input cone lies inside the union: its farthest direction from the
    # union's axis is at angle(axis, a) + t_a (or the union is the sphere)
    sphere = t >= np.pi
    assert np.any(sphere) and not np.all(sphere)
    for a, ta in ((a1, t1), (a2, t2)):
        ang = np.arccos(np.clip(np.einsum("ij,ij->i", a, axis), -1, 1))
        assert np.all((ang + ta <= t + 1e-7) | sphere)
    # the union is tight when neither cone contains the other
    alpha = np.arccos(np.clip(np.einsum("ij,ij->i", a1, a2), -1, 1))
    general = (alpha + t2 > t1 + 1e-6) & (alpha + t1 > t2 + 1e-6)
    expected = np.minimum(0.5 * (alpha + t1 + t2), np.pi)
    np.testing.assert_allclose(t[general], expected[general], atol=1e-6)


@pytest.mark.parametrize("kind", LIGHT_KINDS)
def test_deterministic_for_a_seed(kind):
    position, intensity, normal = random_lights(1000, seed=11)
    t1, _ = build(kind, position, intensity, normal, seed=7)
    t2, _ = build(kind, position, intensity, normal, seed=7)
    for f in ("node_bbox_min", "node_bbox_max", "node_cone_axis", "node_cone_cos",
              "node_intensity", "node_rep", "node_left", "node_right", "node_light"):
        assert np.array_equal(getattr(t1, f), getattr(t2, f)), f
    # another seed: the same clustering, other representatives
    t3, _ = build(kind, position, intensity, normal, seed=8)
    assert np.array_equal(t1.node_left, t3.node_left)
    assert np.array_equal(t1.node_right, t3.node_right)
    assert not np.array_equal(t1.node_rep, t3.node_rep)


@pytest.mark.parametrize("i0, i1, p_expected", [
    ((1, 1, 1), (3, 3, 3), 0.25),
    # luminance weights, not channel sums: 0.2126 / (0.2126 + 0.7152)
    ((1, 0, 0), (0, 1, 0), 0.2126 / 0.9278),
])
def test_representative_frequency(i0, i1, p_expected):
    position = np.array([[0, 0, 0], [1, 0, 0]], np.float32)
    intensity = np.array([i0, i1], np.float32)
    trials = 4000
    hits = sum(int(build_light_tree("omni", position, intensity, seed=s).node_rep[0] == 0)
               for s in range(trials))
    sd = np.sqrt(p_expected * (1 - p_expected) / trials)
    assert abs(hits / trials - p_expected) < 4 * sd


def test_representative_frequency_in_a_deeper_tree():
    # rep of the root of 4 lights: probability proportional to each luminance
    position = np.array([[0, 0, 0], [1, 0, 0], [5, 0, 0], [6, 0, 0]], np.float32)
    lum = np.array([1.0, 2.0, 3.0, 4.0])
    intensity = (lum[:, None] * np.ones(3)).astype(np.float32)
    trials = 3000
    counts = np.bincount([build_light_tree("omni", position, intensity, seed=s).node_rep[0]
                          for s in range(trials)], minlength=4)
    p = lum / lum.sum()
    sd = np.sqrt(p * (1 - p) / trials)
    assert np.all(np.abs(counts / trials - p) < 4 * sd)


def test_zero_intensity_lights():
    position, _, normal = random_lights(200, seed=2)
    intensity = np.zeros((200, 3), np.float32)
    intensity[::7] = [0.0, 0.0, 1e-3]  # some lights with zero luminance... almost
    intensity[::11] = [1.0, 0.0, 0.0]
    for kind in LIGHT_KINDS:
        tree, pos = build(kind, position, intensity, normal)
        check_tree(tree, kind, pos, intensity, normal)
    # a zero light never wins against a bright one
    tree = build_light_tree("omni", [[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [1, 1, 1]], seed=0)
    assert tree.node_rep[0] == 1


def test_ties_stay_balanced():
    # equally spaced equal lights: every neighbour metric ties; the build must
    # still merge many pairs per iteration and give a shallow tree
    n = 4096
    position = np.zeros((n, 3), np.float32)
    position[:, 0] = np.arange(n)
    intensity = np.ones((n, 3), np.float32)
    tree = build_light_tree("omni", position, intensity)
    check_tree(tree, "omni", position, intensity, None)
    depth = np.zeros(tree.n_nodes, np.int64)
    for v in range(tree.n_nodes):  # test-only: parents come before children
        if tree.node_left[v] >= 0:
            depth[tree.node_left[v]] = depth[tree.node_right[v]] = depth[v] + 1
    assert depth.max() <= 40  # log2(4096) = 12; an O(N)-deep chain would be ~4096
    # coincident lights
    tree = build_light_tree("omni", np.zeros((n, 3)), intensity)
    check_tree(tree, "omni", np.zeros((n, 3), np.float32), intensity, None)


# --------------------------------------------------------------------------
# Quality against the exact greedy agglomerative build (test-only code)


def greedy_total_metric(kind, position, intensity, normal, c):
    """Exact greedy agglomerative clustering (Walter et al. 2005, sec. 4.1):
    repeatedly merge the pair with the smallest metric. O(N^2) per step.
    Returns the sum of the metric over the internal nodes."""
    n = position.shape[0]
    lo = position.astype(np.float64).copy()
    hi = lo.copy()
    w = np.asarray(intensity, np.float64) @ LUMINANCE
    oriented = kind == "oriented"
    ax = unit(np.asarray(normal, np.float64)) if oriented else None
    ang = np.zeros(n)
    active = np.ones(n, bool)

    def metric_row(i):
        ext = np.maximum(hi, hi[i]) - np.minimum(lo, lo[i])
        m = (w + w[i]) * np.einsum("ij,ij->i", ext, ext)
        if oriented:
            _, t = _cone_union(np.broadcast_to(ax[i], ax.shape), np.full(n, ang[i]), ax, ang)
            m = m + (w + w[i]) * c * c * (1 - np.cos(t)) ** 2
        m[~active] = np.inf
        m[i] = np.inf
        return m

    dist = np.stack([metric_row(i) for i in range(n)])
    total = 0.0
    for _ in range(n - 1):
        i, j = np.unravel_index(np.argmin(dist), dist.shape)
        total += dist[i, j]
        lo[i] = np.minimum(lo[i], lo[j])
        hi[i] = np.maximum(hi[i], hi[j])
        if oriented:
            a, t = _cone_union(ax[i:i + 1], ang[i:i + 1], ax[j:j + 1], ang[j:j + 1])
            ax[i], ang[i] = a[0], t[0]
        w[i] += w[j]
        active[j] = False
        dist[j, :] = np.inf
        dist[:, j] = np.inf
        row = metric_row(i)
        dist[i, :] = row
        dist[:, i] = row
    return total


@pytest.mark.parametrize("kind", LIGHT_KINDS)
@pytest.mark.parametrize("clustered", [False, True])
def test_quality_close_to_greedy(kind, clustered):
    position, intensity, normal = random_lights(400, seed=21, clustered=clustered)
    c = 13.0
    tree, pos = build(kind, position, intensity, normal)
    internal = tree.node_left >= 0
    ploc = tree_metric(tree, c)[internal].sum()
    greedy = greedy_total_metric(kind, pos, intensity, normal, c if kind == "oriented" else 0.0)
    assert ploc <= 1.2 * greedy, (ploc, greedy)


def subtree_labels(tree, label_of_light):
    """(K,) label of every node whose lights all share one label, -1 for a
    mixed subtree; and (K,) subtree sizes. Test-only loop over nodes."""
    k = tree.n_nodes
    lab = np.full(k, -1, np.int64)
    size = np.ones(k, np.int64)
    leaf = tree.node_left < 0
    lab[leaf] = label_of_light[tree.node_light[leaf]]
    for v in range(k - 1, -1, -1):  # children have larger ids than parents
        lft, rgt = tree.node_left[v], tree.node_right[v]
        if lft >= 0:
            size[v] = size[lft] + size[rgt]
            lab[v] = lab[lft] if lab[lft] == lab[rgt] else -1
    return lab, size


@pytest.mark.parametrize("kind", ["omni", "oriented"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_separated_clusters_form_subtrees(kind, seed):
    # tight, well separated groups of equal lights on a grid: each group must
    # be exactly one subtree, as in the exact greedy build (merging inside a
    # group costs < 0.5, across groups > 8). Seed 0: a 3x3x3 grid whose
    # middle plane is the centre of the bounds (a Morton split plane);
    # others: random grid size, spacing and offset.
    rng = np.random.default_rng(seed)
    size = 3 if seed == 0 else int(rng.integers(2, 6))
    spacing = np.full(3, 3.0) if seed == 0 else rng.uniform(2.0, 4.0, 3)
    g = np.stack(np.meshgrid(*[np.arange(float(size))] * 3, indexing="ij"), -1).reshape(-1, 3)
    g = g * spacing + (0.0 if seed == 0 else rng.normal(size=3) * 10)
    n = 2000
    label = rng.integers(0, len(g), n)
    position = (g[label] + 0.01 * rng.normal(size=(n, 3))).astype(np.float32)
    normal = np.tile(np.float32([0, 0, -1]), (n, 1))
    intensity = np.ones((n, 3), np.float32)
    tree = build_light_tree(kind, position, intensity, normal, scene_diagonal=10.0)
    lab, size = subtree_labels(tree, label)
    counts = np.bincount(label, minlength=len(g))
    split = [group for group in range(len(g))
             if counts[group] and not np.any((lab == group) & (size == counts[group]))]
    assert split == []


def test_oriented_lights_cluster_by_normal_when_c_is_large():
    # same region, normals up or down: with c = 10 the cone term
    # c^2 (1 - cos b)^2 dominates, so each normal group is one subtree; with
    # c = 0 (omni, position only) the groups are mixed
    rng = np.random.default_rng(6)
    n = 1000
    position = rng.random((n, 3)).astype(np.float32)
    up = rng.random(n) < 0.5
    normal = np.where(up[:, None], [0, 0, 1], [0, 0, -1]).astype(np.float32)
    intensity = np.ones((n, 3), np.float32)
    tree = build_light_tree("oriented", position, intensity, normal, scene_diagonal=10.0)
    check_tree(tree, "oriented", position, intensity, normal)
    lab, size = subtree_labels(tree, up.astype(np.int64))
    assert lab[tree.node_left[0]] != -1 and lab[tree.node_right[0]] != -1
    assert {lab[tree.node_left[0]], lab[tree.node_right[0]]} == {0, 1}
    # the root's children have single-direction cones (cos 1 up to the
    # stored margin); two opposite directions give a hemisphere (cos 0)
    assert np.all(tree.node_cone_cos[[tree.node_left[0], tree.node_right[0]]] > 0.999)
    assert -1e-4 < tree.node_cone_cos[0] <= 0
    omni = build_light_tree("omni", position, intensity)
    lab, _ = subtree_labels(omni, up.astype(np.int64))
    assert lab[omni.node_left[0]] == -1 or lab[omni.node_right[0]] == -1
