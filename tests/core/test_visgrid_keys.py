"""Per-cell cache keys of the adaptive visibility grid (visgrid_keys.py):
after an edit, only the cells whose marks it can reach are built again."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import testscenes, visgrid_frame
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.visgrid import ForestLayout
from lightcuts_core.visgrid_keys import box_sums, cell_sums, prefix_sums

LUM = np.array([0.2126, 0.7152, 0.0722])


def test_box_sums_are_the_sums_of_the_boxes_cells():
    rng = np.random.default_rng(3)
    res = np.array([5, 4, 3])
    n = 40
    i0 = rng.integers(0, res, (n, 3))
    i1 = np.minimum(i0 + rng.integers(0, 3, (n, 3)), res - 1)
    values = rng.integers(0, 2 ** 63, (n, 2), dtype=np.uint64) * np.uint64(2) + np.uint64(1)
    per_cell = cell_sums(values, i0, i1, res)                 # (z, y, x, 2)
    expect = np.zeros((res[2], res[1], res[0], 2), np.uint64)
    for v, a, b in zip(values, i0, i1):                       # (brute force)
        expect[a[2]:b[2] + 1, a[1]:b[1] + 1, a[0]:b[0] + 1] += v
    np.testing.assert_array_equal(per_cell, expect)
    q0 = rng.integers(0, res, (30, 3))
    q1 = np.minimum(q0 + rng.integers(0, 4, (30, 3)), res - 1)
    got = box_sums(prefix_sums(per_cell), q0, q1)
    for g, a, b in zip(got, q0, q1):
        np.testing.assert_array_equal(g, expect[a[2]:b[2] + 1, a[1]:b[1] + 1, a[0]:b[0] + 1].sum((0, 1, 2),
                                                                                                dtype=np.uint64))


class _Recorder:
    """Renders through a Renderer, keeping each frame's grid and forest."""

    def __init__(self, monkeypatch):
        self.grids = []
        real = visgrid_frame.frame_grid_shaded

        def recording(*args, **kwargs):
            out = real(*args, **kwargs)
            self.grids.append((args[0], args[1], out[0]))
            return out

        monkeypatch.setattr(visgrid_frame, "frame_grid_shaded", recording)

    def render(self, scene, cache, **kw):
        renderer = Renderer(scene, threads=1)
        res = renderer.render(RenderSettings(threads=1, processes=False, visibility_cache_dir=str(cache), **kw))
        renderer.close()
        return res


def _light_sets(scene, forest, nodes):
    """Per node of ``nodes``: the frozenset of its lights' positions."""
    layout = ForestLayout.of(forest)
    sources = (scene.omni_position, scene.oriented_position, scene.directional_direction)
    return [frozenset(map(tuple, sources[int(forest.kind[k])][layout.lights(forest, int(k))].tolist()))
            for k in nodes]


def test_an_edited_light_rebuilds_the_cells_that_mark_it(tmp_path, monkeypatch):
    """Partitions hide most lights: move one light that some built cells
    mark invisible (with its cluster) and others do not. The next render
    with the cache reuses exactly the cells none of whose top marks (a
    marked node, its parent not marked) holds a changed set of lights
    (found here by the lights' positions, not by the keys), rebuilds the
    others, and keeps the error of an empty cache's render against the
    exact reference."""
    rec = _Recorder(monkeypatch)
    # (a grid of many cells to edit, as the decision built at 160x120 with
    # the old NODE_COST_IN_RAYS: at the measured 0.87 its pilot keeps 3
    # cells, all marking the moved light; this test is about the keys)
    monkeypatch.setattr(visgrid_frame, "NODE_COST_IN_RAYS", 1.5)
    scene = testscenes.partition_room(2000, 160, 120)
    cache = tmp_path / "cache"
    rec.render(scene, cache)
    _, forest, grid = rec.grids[-1]
    layout = ForestLayout.of(forest)
    leaves = np.flatnonzero(forest.leaf)
    leaf_of = np.empty(scene.n_omni, np.int64)
    leaf_of[forest.rep[leaves]] = leaves
    marking = grid.marks[:, grid.node_tested[leaf_of]].sum(axis=0)   # (cells marking each light's cluster)
    light = int(np.argmin(np.where(marking > 0, marking, grid.n_cells + 1)))    # (fewest cells, not none)
    edited = dataclasses.replace(scene, omni_position=scene.omni_position.copy())
    edited.omni_position[light, 0] += np.float32(0.05)
    edited.validate()

    after = rec.render(edited, cache)
    frame = after.stats.visibility_frame
    assert frame.cells_reused > 0 and frame.cells_dropped > 0
    assert frame.cells_reused + frame.cells_dropped == grid.n_cells
    _, new_forest, new_grid = rec.grids[-1]
    # the affected cells, from the lights' positions
    parent = layout.parent[grid.tested_nodes]
    tested_pos = {int(k): i for i, k in enumerate(grid.tested_nodes)}
    top = grid.marks.copy()
    for i, p in enumerate(parent):
        if p >= 0:
            top[:, i] &= ~grid.marks[:, tested_pos[int(p)]]
    new_layout = ForestLayout.of(new_forest)
    new_tested = np.concatenate(new_layout.levels[:len(np.unique(layout.depth[grid.tested_nodes]))])
    now = set(_light_sets(edited, new_forest, new_tested))
    old = _light_sets(scene, forest, grid.tested_nodes)
    gone = np.array([s not in now for s in old])
    affected = grid.cell_flat[(top & gone[None, :]).any(axis=1)]
    kept = np.setdiff1d(grid.cell_flat, affected)
    assert affected.size == frame.cells_dropped and kept.size == frame.cells_reused
    # the reused cells hold their marks (on the nodes of the same lights)
    rows_old = np.searchsorted(grid.cell_flat, kept)
    rows_new = np.searchsorted(new_grid.cell_flat, kept)
    assert np.array_equal(new_grid.cell_flat[rows_new], kept)
    new_sets = _light_sets(edited, new_forest, new_grid.tested_nodes)
    index = {s: i for i, s in enumerate(new_sets)}
    cols = np.flatnonzero(~gone)
    np.testing.assert_array_equal(new_grid.marks[rows_new][:, [index[old[c]] for c in cols]],
                                  grid.marks[rows_old][:, cols])

    # the image: the error of an empty cache's render
    renderer = Renderer(edited, threads=1)
    ref = renderer.render(RenderSettings(reference=True, threads=1)).radiance @ LUM
    renderer.close()
    cold = rec.render(edited, tmp_path / "empty")
    plain = rec.render(edited, tmp_path / "none", visibility_grid=False)
    lit = ref > 1e-3 * np.median(ref[ref > 0])

    def rel(res):
        return np.abs(res.radiance @ LUM - ref)[lit] / ref[lit]

    assert rel(after).mean() <= 1.1 * max(rel(cold).mean(), rel(plain).mean()) + 1e-4
    assert np.percentile(rel(after), 99) <= 1.1 * max(np.percentile(rel(cold), 99),
                                                      np.percentile(rel(plain), 99)) + 1e-3
    assert after.stats.cut_mean <= 1.05 * cold.stats.cut_mean
    # and the next render of the edited scene reads its own state: nothing to do
    again = rec.render(edited, cache)
    assert again.stats.visibility_frame.cells_built == 0 and again.stats.visibility_frame.cells_reused == 0
    np.testing.assert_array_equal(again.radiance, after.radiance)


def test_an_edited_triangle_rebuilds_the_cells_that_hold_it_not_all(tmp_path, monkeypatch):
    """A small triangle added in a built cell: the cells holding it (their
    surface samples) are built again, with the cells whose marks' shafts
    reach it; cells elsewhere are reused."""
    rec = _Recorder(monkeypatch)
    scene = testscenes.partition_room(2000, 160, 120)
    cache = tmp_path / "cache"
    rec.render(scene, cache)
    _, _, grid = rec.grids[-1]
    # a small triangle (a crumb) added in the middle of a built cell with marks
    lo, cs, res = visgrid_frame.grid_geometry(scene)
    c = grid.cell_flat[np.flatnonzero(grid.marks.any(axis=1))[0]]
    centre = lo + (np.array([c % res[0], (c // res[0]) % res[1], c // (res[0] * res[1])]) + 0.5) * cs
    crumb = np.float32(centre + 0.05 * cs * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]))[None]
    edited = dataclasses.replace(scene, tri_vertices=np.concatenate([scene.tri_vertices, crumb]),
                                 tri_normals=np.concatenate([scene.tri_normals, scene.tri_normals[:1]]),
                                 tri_material=np.concatenate([scene.tri_material, scene.tri_material[:1]]))
    edited.validate()
    built = []
    real = visgrid_frame.VisibilityGrid.build.__func__

    def recording(cls, *args, cells=None, **kwargs):
        built.append(np.asarray(cells))
        return real(cls, *args, cells=cells, **kwargs)

    monkeypatch.setattr(visgrid_frame.VisibilityGrid, "build", classmethod(recording))
    after = rec.render(edited, cache).stats.visibility_frame
    rebuilt = np.unique(np.concatenate(built))
    assert after.cells_dropped > 0 and after.cells_reused > 0
    assert after.cells_reused + after.cells_dropped == grid.n_cells
    t0 = np.floor((crumb[0].min(0) - lo) / cs).astype(int)
    t1 = np.floor((crumb[0].max(0) - lo) / cs).astype(int)
    ijk = np.stack([grid.cell_flat % res[0], (grid.cell_flat // res[0]) % res[1],
                    grid.cell_flat // (res[0] * res[1])], 1)
    holding = grid.cell_flat[np.all((ijk >= t0) & (ijk <= t1), axis=1)]
    assert np.array_equal(holding, [c]) and c in rebuilt


def test_soft_falloff_is_in_the_keys_of_the_nodes_of_its_lights():
    """A Soft Falloff sphere's rays end on Cycles' disk (visgrid.RayEnds):
    toggling Soft Falloff changes the content hash N(k) of exactly the
    nodes holding that sphere's lights (the cells marking them are
    rebuilt, the others reused), and with it on, those nodes' shaft boxes
    hold the sphere's ball (its disk's points, and the triangles the cut
    test sees), with it off not."""
    from lightcuts_core import visgrid
    from lightcuts_core.lightforest import LightForest
    from lightcuts_core.visgrid_keys import CellKeys
    import sys, os
    sys.path.insert(0, os.path.dirname(__file__))
    from test_sphere_lights import _floor_sphere_scene
    soft = _floor_sphere_scene()
    hard = dataclasses.replace(soft, sphere_disk=np.zeros_like(soft.sphere_disk)).validate()
    forest = LightForest.build(soft)
    lo, cell_size, res = visgrid.grid_geometry(soft)
    occluder = visgrid.grid_occluders(soft)
    ranges = visgrid._tri_cell_ranges(soft.tri_vertices, lo, cell_size, res)
    keys = []
    for scene in (soft, hard):
        layout, target, _ = visgrid._forest_lights(scene, forest)
        keys.append(CellKeys.of(scene, forest, layout, target, lo, cell_size, res, occluder, ranges))
    layout = ForestLayout.of(forest)
    first, count = int(soft.sphere_first[0]), int(soft.sphere_count[0])
    oriented = forest.kind == 1
    light = forest.rep[layout.leaf_node]
    lights_of = [light[layout.start[k]:layout.start[k] + layout.count[k]] for k in range(forest.rep.shape[0])]
    holds = np.array([o and bool(((l >= first) & (l < first + count)).any()) for o, l in zip(oriented, lights_of)])
    assert holds.any() and (~holds).any()
    changed = np.any(keys[0].node_hash != keys[1].node_hash, axis=1)
    np.testing.assert_array_equal(changed, holds)
    # the ball of the sphere, in cells, inside the boxes of its nodes with Soft Falloff
    c, r = soft.sphere_center[0].astype(np.float64), float(soft.sphere_radius[0])
    ball_lo = np.clip(np.floor((c - r - lo) / cell_size), -1, res).astype(np.int64)
    ball_hi = np.clip(np.floor((c + r - lo) / cell_size), -1, res).astype(np.int64)
    k = np.flatnonzero(holds)
    assert np.all(keys[0].node_lo[k] <= ball_lo) and np.all(keys[0].node_hi[k] >= ball_hi)
    assert not (np.all(keys[1].node_lo[k] <= ball_lo, axis=1) & np.all(keys[1].node_hi[k] >= ball_hi, axis=1)).all()


def test_the_surface_keys_of_a_few_cells_are_the_whole_surfaces():
    """An entry without built cells (the pilot stopped) stores its tried
    cells' surface keys from the triangles touching them only
    (_SceneKeys.cell_surface before the full keys are computed): the same
    values as the whole surface's, and the same light hashes."""
    from lightcuts_core.lightcuts import LightForest
    from lightcuts_core.visgrid import grid_geometry
    scene = testscenes.partition_room(300, width=16, height=12)
    forest = LightForest.build(scene)
    lo, cell_size, res = grid_geometry(scene)
    part = visgrid_frame._SceneKeys(scene, forest, lo, cell_size, res)
    rng = np.random.default_rng(4)
    cells = np.sort(rng.choice(int(np.prod(res)), 60, replace=False))
    few, lights = part.cell_surface(cells), part.light_hash
    assert part._keys is None                                   # (computed without the full keys)
    whole = visgrid_frame._SceneKeys(scene, forest, lo, cell_size, res).keys
    assert np.count_nonzero(whole.cell_surface(cells).any(axis=1)) > 10   # (cells holding surface among them)
    np.testing.assert_array_equal(few, whole.cell_surface(cells))
    np.testing.assert_array_equal(lights, whole.light_hash)
