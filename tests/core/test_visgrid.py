"""The visibility-grid preprocess (invisible clusters, seed 3.1) and its cache."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.lightforest import LightForest
from lightcuts_core.raytrace import Tracer
from lightcuts_core.visgrid import ForestLayout, VisibilityGrid, false_invisible_rate

# The build is a SAMPLED test (see lightcuts_core.visgrid): a node can be
# marked invisible although a point of the cell sees one of its lights. On
# 4000 marked pairs, each checked with 128 fresh points x 16 lights, we
# measure 0.05-0.1 % of the pairs in these two rooms (a few rays at penumbra
# edges crossing a cell); 0.5 % is the bound asserted (the brief's budget),
# well above the counting noise of 4000 pairs (~3 expected false pairs).
MAX_FALSE_RATE = 0.005


@pytest.fixture(scope="module")
def partition():
    scene = testscenes.partition_room(2000, width=32, height=24)
    forest = LightForest.build(scene)
    tracer = Tracer(scene.tri_vertices)
    grid = VisibilityGrid.build(scene, forest, tracer)
    yield scene, forest, tracer, grid
    tracer.close()


@pytest.fixture(scope="module")
def point_room():
    scene = testscenes.room_with_point_lights(1000, width=32, height=24)
    forest = LightForest.build(scene)
    tracer = Tracer(scene.tri_vertices)
    grid = VisibilityGrid.build(scene, forest, tracer)
    yield scene, forest, tracer, grid
    tracer.close()


def test_forest_layout_light_lists(partition):
    scene, forest, _, _ = partition
    layout = ForestLayout.of(forest)
    # every light once, in depth-first order
    n = layout.leaf_node.size
    assert n == forest.n_lights
    assert np.array_equal(np.sort(forest.rep[layout.leaf_node]), np.arange(n))
    inner = np.flatnonzero(~forest.leaf)
    s, o = forest.shared[inner], forest.other[inner]
    assert np.array_equal(layout.count[inner], layout.count[s] + layout.count[o])
    assert np.array_equal(layout.start[s], layout.start[inner])
    assert np.array_equal(layout.start[o], layout.start[inner] + layout.count[s])
    # the representative lies in the node's range and is the node's rep
    assert np.array_equal(forest.rep[layout.leaf_node[layout.rep_pos]], forest.rep)
    for node in (0, int(s[3]), int(o[10])):
        lights = layout.lights(forest, node)
        assert forest.rep[node] in lights and lights.size == layout.count[node]


def test_partition_room_marks_many_pairs(partition):
    _, _, _, grid = partition
    s = grid.stats
    assert s["cells"] > 1000 and s["tested_nodes"] > 100
    # about 60 % measured: behind the partitions most clusters are invisible
    assert grid.invisible_fraction > 0.4, s


@pytest.mark.parametrize("name", ["partition", "point_room"])
def test_false_invisible_rate(name, request):
    scene, forest, tracer, grid = request.getfixturevalue(name)
    assert grid.stats["invisible_pairs"] > 0
    chk = false_invisible_rate(grid, scene, forest, tracer, n_pairs=4000, points=128, lights=16, seed=777)
    assert chk["checked"] >= 3000
    assert chk["rate"] <= MAX_FALSE_RATE, (
        f"{name}: {chk['false']} of {chk['checked']} pairs marked invisible see a light from fresh "
        f"points of their cell ({chk['rate']:.3%} > {MAX_FALSE_RATE:.1%}); clear rays "
        f"{chk['clear_rays']} of {chk['rays']}")


def test_descendants_inherit(partition):
    _, forest, _, grid = partition
    layout = ForestLayout.of(forest)
    tested_index = np.full(forest.rep.size, -1)
    tested_index[grid.tested_nodes] = np.arange(grid.tested_nodes.size)
    # among tested nodes a child is marked wherever its parent is
    child = grid.tested_nodes[layout.depth[grid.tested_nodes] > 0]
    par = layout.parent[child]
    assert np.all(grid.marks[:, tested_index[child]] >= grid.marks[:, tested_index[par]])
    # untested (deeper) nodes inherit their deepest tested ancestor's mark
    deep = np.flatnonzero(layout.depth > layout.depth[grid.tested_nodes].max())
    assert deep.size > 0
    rng = np.random.default_rng(3)
    nodes = rng.choice(deep, 5000)
    cells = rng.integers(0, grid.n_cells, 5000)
    anc = nodes.copy()
    while np.any(tested_index[anc] < 0):
        anc = np.where(tested_index[anc] < 0, layout.parent[anc], anc)
    assert np.array_equal(grid.node_tested[nodes], tested_index[anc])
    assert np.array_equal(grid.invisible(cells, nodes), grid.marks[cells, tested_index[anc]])
    # and a marked pair of a tested node makes all its subtree invisible
    c, t = np.argwhere(grid.marks)[0]
    node = int(grid.tested_nodes[t])
    sub = np.flatnonzero((layout.start >= layout.start[node])
                         & (layout.start + layout.count <= layout.start[node] + layout.count[node]))
    assert np.all(grid.invisible(np.full(sub.size, c), sub))


def test_cell_of(partition):
    scene, _, _, grid = partition
    lo, hi = scene.bounds()
    outside = np.array([lo - 1.0, hi + 1.0, [lo[0] - 0.1, 0.5 * (lo[1] + hi[1]), 1.0], [np.nan, 0, 0]])
    assert np.all(grid.cell_of(outside) == -1)
    assert np.all(grid.invisible(grid.cell_of(outside), np.zeros(4, int)) == False)  # noqa: E712
    # points on the surfaces (floor, ceiling, the walls on the bounds) have cells
    on = np.array([[1.0, 1.0, 0.0], [4.0, 3.0, 3.0], [0.0, 2.0, 1.0], [8.0, 2.0, 1.0]])
    cell = grid.cell_of(on)
    assert np.all(cell >= 0)
    # the middle of the room (no surface) has no entry
    assert grid.cell_of(np.array([[1.5, 5.0, 1.5]]))[0] == -1


SMALL = dict(max_depth=3, points_per_cell=8, lights_per_node=4, max_cells=16)


def _small():
    scene = testscenes.partition_room(200, width=16, height=12)
    forest = LightForest.build(scene)
    return scene, forest, Tracer(scene.tri_vertices)


def _same(a, b):
    return (np.array_equal(a.marks, b.marks) and np.array_equal(a.cell_flat, b.cell_flat)
            and np.array_equal(a.tested_nodes, b.tested_nodes) and np.array_equal(a.node_tested, b.node_tested)
            and np.allclose(a.lo, b.lo) and np.allclose(a.cell_size, b.cell_size))


def test_cache_reused_for_camera_only(tmp_path):
    scene, forest, tracer = _small()
    first = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **SMALL)
    assert not first.from_cache and first.path.startswith(str(tmp_path))
    moved = dataclasses.replace(scene, camera_to_world=testscenes.look_at((7, 5, 2), (1, 1, 1)), width=99)
    assert VisibilityGrid.cache_key(moved, forest, **SMALL) == VisibilityGrid.cache_key(scene, forest, **SMALL)
    again = VisibilityGrid.load_or_build(moved, LightForest.build(moved), tracer, cache_dir=str(tmp_path), **SMALL)
    assert again.from_cache and _same(first, again)
    assert np.array_equal(again.invisible(np.zeros(5, int), np.arange(5)),
                          first.invisible(np.zeros(5, int), np.arange(5)))
    # other build parameters are another entry
    other = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **{**SMALL, "seed": 1})
    assert not other.from_cache
    tracer.close()


def test_cache_rebuilt_when_light_or_object_moves(tmp_path):
    scene, forest, tracer = _small()
    VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **SMALL)
    # a light moves
    pos = scene.omni_position.copy()
    pos[5] += np.float32([0.05, 0.0, 0.0])
    lit = dataclasses.replace(scene, omni_position=pos)
    g = VisibilityGrid.load_or_build(lit, LightForest.build(lit), tracer, cache_dir=str(tmp_path), **SMALL)
    assert not g.from_cache
    # an object moves (the middle box's 12 triangles are the last ones)
    tri = scene.tri_vertices.copy()
    tri[-12:] += np.float32([0.2, 0.0, 0.0])
    moved = dataclasses.replace(scene, tri_vertices=tri)
    tracer2 = Tracer(moved.tri_vertices)
    g = VisibilityGrid.load_or_build(moved, forest, tracer2, cache_dir=str(tmp_path), **SMALL)
    assert not g.from_cache
    # and each is found again afterwards
    assert VisibilityGrid.load_or_build(moved, forest, tracer2, cache_dir=str(tmp_path), **SMALL).from_cache
    tracer.close()
    tracer2.close()


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("LIGHTCUTS_CACHE_DIR", str(tmp_path / "env"))
    scene, forest, tracer = _small()
    g = VisibilityGrid.load_or_build(scene, forest, tracer, **SMALL)
    assert g.path.startswith(str(tmp_path / "env")) and not g.from_cache
    assert VisibilityGrid.load_or_build(scene, forest, tracer, **SMALL).from_cache
    tracer.close()


def test_damaged_cache_entry_is_rebuilt(tmp_path):
    scene, forest, tracer = _small()
    g = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **SMALL)
    with open(g.path, "wb") as f:
        f.write(b"not a zip")
    g2 = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **SMALL)
    assert not g2.from_cache and _same(g, g2)
    tracer.close()


def test_clipped_pieces_cover_each_triangle():
    """The triangle pieces clipped to the cells (whose vertices are cell
    samples) tile every triangle: their areas sum to its area, and every
    piece lies in its cell."""
    from lightcuts_core.visgrid import clip_triangles_to_cells

    rng = np.random.default_rng(4)
    lo, res = np.zeros(3), np.array([7, 5, 4])
    cell_size = np.array([0.5, 0.7, 0.9])
    tri = (rng.random((300, 3, 3)) * res * cell_size).astype(np.float32)
    tri[:100] = tri[:100, :1] + 0.1 * (tri[:100] - tri[:100, :1])       # small ones, often in one cell
    t, cell_flat, poly, count = clip_triangles_to_cells(tri, lo, cell_size, res)
    k = np.arange(1, 8)
    fan = np.cross(poly[:, k] - poly[:, :1], poly[:, k + 1] - poly[:, :1])
    piece_area = 0.5 * (np.linalg.norm(fan, axis=2) * (k[None, :] + 1 < count[:, None])).sum(1)
    v = tri.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    assert np.allclose(np.bincount(t, weights=piece_area, minlength=300), area, rtol=1e-6, atol=1e-9)
    ijk = np.stack([cell_flat % res[0], (cell_flat // res[0]) % res[1], cell_flat // (res[0] * res[1])], 1)
    valid = np.arange(9)[None, :] < count[:, None]
    c_lo = (lo + ijk * cell_size)[:, None, :] - 1e-9
    c_hi = (lo + (ijk + 1) * cell_size)[:, None, :] + 1e-9
    assert np.all(((poly >= c_lo) & (poly <= c_hi)).all(2) | ~valid[:, :, None].squeeze(2))


def test_node_extremes_maximise_the_projection(partition):
    from lightcuts_core.visgrid import EXTREME_DIRECTIONS, light_targets, node_extremes

    scene, forest, _, _ = partition
    layout = ForestLayout.of(forest)
    target, _ = light_targets(scene, forest, layout)
    ext = node_extremes(forest, layout, target)
    rng = np.random.default_rng(0)
    for node in rng.choice(forest.rep.size, 40, replace=False):
        a, n = int(layout.start[node]), int(layout.count[node])
        proj = target[a:a + n].astype(np.float64) @ EXTREME_DIRECTIONS.T
        assert np.all((ext[node] >= a) & (ext[node] < a + n))
        assert np.allclose(proj[ext[node] - a, np.arange(EXTREME_DIRECTIONS.shape[0])], proj.max(0))
