"""Lightcuts against the exact reference (every light, every shadow ray).

Error targets of the core issue: per-pixel relative luminance error,
99th percentile <= 2% and mean <= 0.5%. Measured (see README "Accuracy"):
Walter et al.'s criterion bounds each cut node's error by `error` times the
pixel's estimate, not the pixel's total error; the pixel errors concentrate
at shadow boundaries, where a cluster is partly occluded. At the default
error 0.02 the mean is 0.5-0.7% and the 99th percentile 3-3.6%; the issue's
targets hold at error 0.005 (99th percentile 0.8-1.8%). At any setting every
pixel's error stays below the sum of its cut's error bounds, which is what
the criterion guarantees, and which the second test checks at 0.02.
"""

import numpy as np
import pytest

from cut_bounds import assert_within_cut_bound, exact_and_lazy_runs
from lightcuts_core import testscenes
from lightcuts_core.render import Renderer, RenderSettings

LUM = np.array([0.2126, 0.7152, 0.0722])

SCENES = {
    # name: (builder, max_cut for the accuracy test)
    "point_room_1000": (lambda: testscenes.room_with_point_lights(1000, 64, 48), 1000),
    "area_room_2000": (lambda: testscenes.room_with_area_lights(2000, 64, 48), 1000),
    # Deep shadows and the sky through a window give cuts that reach 1000
    # nodes (the seed's first problem), so allow every light there.
    "partitions_2000": (lambda: testscenes.partition_room(2000, 64, 48), 100000),
    "mixed": (lambda: testscenes.room_with_mixed_lights(width=64, height=48), 100000),
}


@pytest.fixture(scope="module", params=sorted(SCENES))
def scene_and_reference(request):
    build, max_cut = SCENES[request.param]
    scene = build()
    renderer = Renderer(scene)
    reference = renderer.render(RenderSettings(reference=True))
    yield request.param, renderer, reference, max_cut
    renderer.close()


# Plain Lightcuts (a cut per shading point) and the seed's coherent block
# cuts (a cut per 8x8 block, split when incoherent) must both meet the targets.
# (The visibility grid is on by default; these modes turn it off.)
MODES = {"plain": dict(block_cuts=False, visibility_grid=False),
         "block": dict(block_cuts=True, visibility_grid=False)}
# With the seed's visibility grid (sec. 3.1), alone and with block cuts:
# the whole grid (the adaptive frame grid builds a part of it: test_visgrid_frame.py).
GRID_MODES = {"grid": dict(block_cuts=False, visibility_grid=True, visibility_grid_adaptive=False),
              "grid+block": dict(block_cuts=True, visibility_grid=True, visibility_grid_adaptive=False)}
# Lower bounds by shaft culling (seed sec. 3.1), alone and with the grid.
LOWER_MODES = {"lower": dict(block_cuts=False, lower_bounds=True, visibility_grid=False),
               "lower+grid": dict(block_cuts=False, lower_bounds=True, visibility_grid=True,
                                  visibility_grid_adaptive=False)}


def _relative_errors(result, reference):
    lum = result.radiance @ LUM
    ref = reference.radiance @ LUM
    lit = ref > 1e-3 * np.median(ref[ref > 0])
    return np.abs(lum - ref)[lit] / ref[lit], lit


@pytest.mark.parametrize("mode", sorted(MODES))
def test_error_targets(scene_and_reference, mode):
    name, renderer, reference, max_cut = scene_and_reference
    result = renderer.render(RenderSettings(error=0.005, max_cut=max_cut, **MODES[mode]))
    rel, lit = _relative_errors(result, reference)
    assert lit.mean() > 0.5, f"{name}: too few lit pixels to measure"
    assert np.percentile(rel, 99) <= 0.02, f"{name}: p99 {np.percentile(rel, 99):.4f}"
    assert rel.mean() <= 0.005, f"{name}: mean {rel.mean():.4f}"
    # Lightcuts must actually cut: far fewer nodes than lights.
    assert result.stats.cut_mean < 0.5 * renderer.scene.n_lights


@pytest.mark.parametrize("mode", sorted(MODES))
def test_pixel_error_within_its_cut_bound(scene_and_reference, mode):
    """|L - L_exact| <= sum of the cut's node error bounds, pixel by pixel
    (each node's true error is at most its bound), at the default 2%."""
    name, renderer, reference, max_cut = scene_and_reference
    result = renderer.render(RenderSettings(max_cut=max_cut, **MODES[mode]))
    assert_within_cut_bound(result, reference, name)
    rel, _ = _relative_errors(result, reference)
    assert rel.mean() <= 0.01, f"{name}: mean {rel.mean():.4f} at the default error"


@pytest.mark.parametrize("mode", sorted(MODES))
def test_full_cuts_keep_inherited_bounds_that_still_bound_the_error(scene_and_reference, mode):
    """A point (or block) whose cut reaches max_cut is done, so its last
    children keep their inherited bounds, not exact ones: with max_cut 12
    most pixels are full, and every pixel's error is still within its cut's
    summed bound."""
    name, renderer, reference, _ = scene_and_reference
    result = renderer.render(RenderSettings(max_cut=12, **MODES[mode]))
    assert (result.cut_size >= 12).mean() > 0.5, name  # (the path under test is taken)
    assert_within_cut_bound(result, reference, f"{name}/{mode}")


@pytest.mark.parametrize("mode", sorted(MODES))
@pytest.mark.parametrize("build", [
    lambda: testscenes.tiny_scene(32, 24),
    lambda: testscenes.room_with_point_lights(300, 40, 30),
    lambda: testscenes.room_with_mixed_lights(n_omni=60, n_oriented=60, n_sun=8, n_sky=64, width=40, height=30),
])
def test_error_zero_equals_reference(build, mode):
    scene = build()
    renderer = Renderer(scene)
    exact = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, **MODES[mode]))
    reference = renderer.render(RenderSettings(reference=True))
    scale = reference.radiance.max()
    assert scale > 0
    np.testing.assert_allclose(exact.radiance, reference.radiance, rtol=1e-5, atol=1e-6 * scale)
    # Every shading point's cut is then the set of lights with non-zero
    # bound, and never more shadow rays than the reference.
    assert exact.stats.shadow_rays <= reference.stats.shadow_rays


def test_cut_statistics_are_consistent():
    scene = testscenes.room_with_point_lights(2000, 48, 36)
    renderer = Renderer(scene)
    result = renderer.render(RenderSettings(max_cut=50, block_cuts=False, visibility_grid=False))
    hit = result.alpha > 0
    assert result.cut_size[hit].max() <= 50
    assert result.cut_size[hit].min() >= 1
    # One shadow ray per cut node at most: a refinement adds one node and
    # traces one ray (the child sharing the representative reuses it).
    assert np.all(result.shadow_rays <= result.cut_size + 1e-6)
    assert result.stats.cut_max == int(result.cut_size.max())
    assert abs(result.stats.cut_mean - result.cut_size[hit].mean()) < 1e-3
    for phase in ("tree_build", "camera_rays", "cut_selection", "shadow_rays", "shading", "total"):
        assert result.stats.as_dict()[f"time_{phase}"] >= 0
    assert np.all(result.alpha[~hit] == 0)


def test_budget_keeps_each_points_largest_errors():
    """Near max_cut only a point's `budget` largest errors are refined (the
    greedy order of Walter 2005), checked against a per-point sort."""
    from lightcuts_core.cuts import limit_to_budget as _limit_to_budget
    rng = np.random.default_rng(3)
    for trial in range(60):
        n_points, n = int(rng.integers(1, 30)), int(rng.integers(1, 800))
        pt = rng.integers(0, n_points, n).astype(np.int32)
        if trial % 2:
            pt.sort()  # (the frontier is sorted by point; block cuts' groups are not)
        err = rng.random(n).astype(np.float32)
        err[rng.random(n) < 0.1] = np.inf
        err[rng.random(n) < 0.1] = 0.25  # ties
        want = rng.random(n) < 0.7
        budget = rng.integers(0, 25, n_points)
        kept = _limit_to_budget(want, pt, err, budget, n_points)
        assert not (kept & ~want).any()
        for p in range(n_points):
            mine = np.flatnonzero(want & (pt == p))
            got = np.flatnonzero(kept & (pt == p))
            assert got.size == min(mine.size, budget[p])
            if 0 < got.size < mine.size:
                # every kept error >= every dropped one
                dropped = np.setdiff1d(mine, got)
                assert err[got].min() >= err[dropped].max()


def test_lazy_bounds_skip_exact_bounds_but_not_the_criterion(monkeypatch):
    """Lazy bounds (cuts.LAZY_FACTOR, LAZY_DEPTH; depth 0: off) refine
    children far above their threshold on the inherited bound: fewer exact
    bounds, cuts within 1% of
    the exact-bound refinement's, and every pixel's error still below its
    cut's error bound against the exact reference."""
    from lightcuts_core import lightcuts
    scene = testscenes.partition_room(1000, 48, 36)
    renderer = Renderer(scene, threads=1)
    settings = RenderSettings(block_cuts=False, visibility_grid=False, threads=1)
    runs, counted = exact_and_lazy_runs(monkeypatch, renderer, settings, lightcuts, "error_bounds")
    assert counted[1] < 0.8 * counted[0]
    hit = runs["exact"].alpha > 0
    cut_exact, cut_lazy = runs["exact"].cut_size[hit].mean(), runs["lazy"].cut_size[hit].mean()
    assert cut_exact <= cut_lazy <= 1.01 * cut_exact
    assert_within_cut_bound(runs["lazy"], renderer.render(RenderSettings(reference=True, threads=1)))


def test_no_lazy_bounds_below_oriented_nodes(monkeypatch):
    """Oriented lights (area samples, VPLs) keep exact bounds: a child's cone
    often culls what its parent's does not. Lazy bounds on or off give the
    same cuts in an area-light room with VPLs."""
    from lightcuts_core import cuts
    scene = testscenes.room_with_area_lights(500, 32, 24)
    renderer = Renderer(scene, threads=1)
    settings = RenderSettings(visibility_grid=False, indirect=True, vpl_count=2048, threads=1)
    on = renderer.render(settings)
    monkeypatch.setattr(cuts, "LAZY_DEPTH", 0)
    off = renderer.render(settings)
    np.testing.assert_array_equal(on.cut_size, off.cut_size)
    np.testing.assert_array_equal(on.radiance, off.radiance)


def test_threads_do_not_change_the_image():
    scene = testscenes.room_with_point_lights(500, 48, 36)
    one = Renderer(scene, threads=1).render(RenderSettings(tile_size=16, threads=1, visibility_grid=False))
    two = Renderer(scene, threads=2).render(RenderSettings(tile_size=16, threads=2, visibility_grid=False))
    np.testing.assert_array_equal(one.radiance, two.radiance)
    np.testing.assert_array_equal(one.cut_size, two.cut_size)


def test_cancel_keeps_the_partial_image():
    scene = testscenes.room_with_point_lights(500, 64, 48)
    renderer = Renderer(scene, threads=1)
    calls = []

    def cancel():
        calls.append(1)
        return True

    partial = renderer.render(RenderSettings(tile_size=16, threads=1, visibility_grid=False), cancel=cancel)
    assert partial.cancelled
    assert 0 < partial.stats.tiles_done < partial.stats.tiles
    assert (partial.alpha > 0).sum() > 0  # the finished tiles are there
    full = renderer.render(RenderSettings(tile_size=16, threads=1, visibility_grid=False))
    assert not full.cancelled and full.stats.tiles_done == full.stats.tiles


@pytest.mark.parametrize("phase", ["vpl_generation", "preprocess", "pilot"])
def test_cancel_stops_the_set_up_phases(phase, tmp_path):
    """Esc during VPL tracing, the whole visibility grid's preprocess or
    the adaptive grid's pilot (its probe's rays, the pre-pass's first
    batch; this room's probe then finds too few lights hidden to build
    cells) stops the render there (no tile, an empty image, nothing
    cached), and the next render of the same Renderer is complete."""
    scene = testscenes.room_with_point_lights(300, 32, 24)
    renderer = Renderer(scene, threads=1)
    indirect = phase == "vpl_generation"
    settings = RenderSettings(indirect=indirect, vpl_count=4096, visibility_grid=not indirect,
                              visibility_grid_adaptive=phase == "pilot",
                              visibility_cache_dir=str(tmp_path), threads=1)
    calls = []

    def cancel():
        calls.append(1)
        return True

    stopped = renderer.render(settings, cancel=cancel)
    assert stopped.cancelled and len(calls) == 1  # the first check stopped it
    assert stopped.stats.tiles_done == 0
    assert not stopped.alpha.any() and not stopped.radiance.any()
    assert list(tmp_path.iterdir()) == []  # no grid file
    full = renderer.render(settings)
    assert not full.cancelled and full.stats.tiles_done == full.stats.tiles
    assert full.alpha.any()
    if indirect:
        assert full.stats.vpls > 0
    elif phase == "preprocess":
        assert full.stats.visibility_grid and not full.stats.visibility_from_cache
        assert len(list(tmp_path.iterdir())) == 1


def test_antialiasing_samples_average_to_the_pixel():
    scene = testscenes.room_with_point_lights(200, 32, 24)
    renderer = Renderer(scene)
    centre = renderer.render(RenderSettings(spp=1, visibility_grid=False))
    aa = renderer.render(RenderSettings(spp=16, filter="gaussian", filter_width=1.5, visibility_grid=False))
    assert aa.stats.samples == 16 * 32 * 24
    # Same overall brightness; different at edges.
    ratio = aa.radiance.mean() / centre.radiance.mean()
    assert 0.95 < ratio < 1.05
    assert np.abs(aa.radiance - centre.radiance).max() > 0


@pytest.mark.parametrize("by_normal", [True, False])
def test_block_cuts_share_cuts_and_split_where_incoherent(by_normal, monkeypatch):
    """Blocks keep one cut where coherent (most pixels of a lit room use an
    8x8 block's cut) and split down to single pixels at shadow boundaries.
    by_normal False: no window grouped by normal (blockcuts._normal_groups:
    where a window's normals spread, at the room's edges, its blocks are
    not squares of pixels), so every block is a square."""
    from lightcuts_core import blockcuts
    if not by_normal:
        monkeypatch.setattr(blockcuts, "NORMAL_GROUP_DEG", 180.0)
    scene = testscenes.room_with_point_lights(1000, 128, 96)
    renderer = Renderer(scene)
    # (in this process: the monkeypatch does not reach worker processes)
    result = renderer.render(RenderSettings(block_cuts=True, block_size=8, visibility_grid=False, processes=False))
    hit = result.alpha > 0
    sizes = result.block_size[hit]
    assert set(np.unique(sizes)) <= {1.0, 2.0, 4.0, 8.0}
    assert (sizes == 8).mean() > 0.3
    assert (sizes < 8).any()
    if by_normal:
        return
    # All pixels of an 8x8 block that kept its cut have the same cut size.
    ys, xs = np.nonzero(hit & (result.block_size == 8))
    key = (ys // 8) * 1000 + xs // 8
    for k in np.unique(key)[:50]:
        sel = key == k
        assert np.unique(result.cut_size[ys[sel], xs[sel]]).size == 1
    plain = renderer.render(RenderSettings(block_cuts=False, visibility_grid=False))
    assert np.all(plain.block_size[hit] == 1)


@pytest.fixture(scope="module")
def grid_cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("visgrid-cache"))


@pytest.mark.parametrize("mode", sorted(GRID_MODES))
def test_visibility_grid_keeps_the_targets(scene_and_reference, mode, grid_cache):
    """The grid's test is sampled, not conservative: measure its effect on
    the error against the exact reference, alone and with block cuts."""
    name, renderer, reference, max_cut = scene_and_reference
    settings = dict(GRID_MODES[mode], visibility_cache_dir=grid_cache)
    strict = renderer.render(RenderSettings(error=0.005, max_cut=max_cut, **settings))
    rel, _ = _relative_errors(strict, reference)
    assert np.percentile(rel, 99) <= 0.02, f"{name}/{mode}: p99 {np.percentile(rel, 99):.4f}"
    assert rel.mean() <= 0.005, f"{name}/{mode}: mean {rel.mean():.4f}"
    default = renderer.render(RenderSettings(max_cut=max_cut, **settings))
    plain = renderer.render(RenderSettings(max_cut=max_cut, block_cuts=False, visibility_grid=False))
    rel_default, _ = _relative_errors(default, reference)
    rel_plain, _ = _relative_errors(plain, reference)
    assert rel_default.mean() <= rel_plain.mean() * 1.25 + 1e-3
    assert default.stats.visibility_grid


def test_visibility_grid_shrinks_cuts_in_deep_shadow(grid_cache):
    # (the whole grid: at 64x48 too few pixels share a cell for the
    # adaptive grid to build many cells; test_visgrid_frame.py tests it)
    scene = testscenes.partition_room(2000, 64, 48)
    renderer = Renderer(scene)
    plain = renderer.render(RenderSettings(block_cuts=False, visibility_grid=False))
    grid = renderer.render(RenderSettings(block_cuts=False, visibility_grid=True, visibility_grid_adaptive=False,
                                          visibility_cache_dir=grid_cache))
    assert grid.stats.cut_mean < 0.7 * plain.stats.cut_mean
    # Built once, then reused from the cache by a new renderer of the scene.
    again = Renderer(scene).render(RenderSettings(block_cuts=False, visibility_grid=True,
                                                  visibility_grid_adaptive=False, visibility_cache_dir=grid_cache))
    assert again.stats.visibility_from_cache
    np.testing.assert_array_equal(again.radiance, grid.radiance)


@pytest.mark.parametrize("mode", sorted(LOWER_MODES))
def test_lower_bounds_keep_the_targets(scene_and_reference, mode, grid_cache):
    """Lower bounds make each node's bound (upper - lower) tight, so the
    real error comes closer to the bound: at the same setting the error is
    higher than without them (README, "Accuracy"); the targets hold at 0.0025."""
    name, renderer, _, max_cut = scene_and_reference
    settings = dict(LOWER_MODES[mode], visibility_cache_dir=grid_cache)
    # (with lower bounds the rays start shadow.proof_offset off, as the
    # shafts' proofs need: the exact reference of those rays)
    reference = renderer.render(RenderSettings(reference=True, lower_bounds=True))
    strict = renderer.render(RenderSettings(error=0.0025, max_cut=max_cut, **settings))
    rel, _ = _relative_errors(strict, reference)
    assert np.percentile(rel, 99) <= 0.02, f"{name}/{mode}: p99 {np.percentile(rel, 99):.4f}"
    assert rel.mean() <= 0.005, f"{name}/{mode}: mean {rel.mean():.4f}"
    result = renderer.render(RenderSettings(max_cut=max_cut, **settings))
    # (proofs per surface cell are kept across renders: this one may find them all)
    cells = renderer.lower_bounds().cells
    assert result.stats.shafts_tested > 0 or (cells is not None and cells.proven.sum() > 0)
    if not settings.get("visibility_grid"):
        # The tighter (upper - lower) bounds still bound every pixel's error.
        # (Not with the grid: its sampled test can wrongly zero a bound.)
        assert_within_cut_bound(result, reference, f"{name}/{mode}")


@pytest.mark.parametrize("fallback", [False, True])
def test_grouped_shaft_proofs_keep_every_pixel_within_its_bound(fallback):
    """One box-apex shaft per group of points (FullVisibility.group_pixels):
    a proof then covers every point of the group, so every pixel must still
    lie within its (upper - lower) bound."""
    scene = testscenes.partition_room(2000, 48, 36)
    renderer = Renderer(scene)
    reference = renderer.render(RenderSettings(reference=True))
    fv = renderer.lower_bounds()
    fv.group_pixels, fv.point_fallback, fv.cells = 8, fallback, None   # (the per-batch groups, not the cells)
    result = renderer.render(RenderSettings(lower_bounds=True, block_cuts=False, max_cut=100000,
                                            visibility_grid=False))
    assert result.stats.shafts_empty > 0
    assert_within_cut_bound(result, reference)
    renderer.close()


def test_lower_bounds_shrink_cuts_and_save_rays():
    scene = testscenes.room_with_point_lights(1000, 48, 36)
    renderer = Renderer(scene)
    plain = renderer.render(RenderSettings(block_cuts=False, visibility_grid=False))
    lower = renderer.render(RenderSettings(lower_bounds=True, block_cuts=False, visibility_grid=False))
    assert lower.stats.shafts_empty > 0
    assert lower.stats.cut_mean < 0.9 * plain.stats.cut_mean   # (proofs only above 2x the threshold: PROOF_MIN_RATIO)
    assert lower.stats.shadow_rays < plain.stats.shadow_rays
    # The one compatibility rule (settings.py): lower bounds asked for with
    # block cuts render with per-pixel cuts, and the render says so.
    both = renderer.render(RenderSettings(lower_bounds=True, block_cuts=True, visibility_grid=False))
    np.testing.assert_array_equal(both.radiance, lower.radiance)
    assert not both.stats.block_cuts and both.stats.lower_bounds
    assert any("per-pixel cuts" in w for w in both.warnings) and not lower.warnings
    settings, notes = RenderSettings(lower_bounds=True, block_cuts=True).resolve()
    assert not settings.block_cuts and settings.lower_bounds and len(notes) == 1
    renderer.close()
