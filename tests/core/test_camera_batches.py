"""Camera rays traced in batches of whole tiles (render.CAMERA_BATCH_SAMPLES,
Renderer._camera_paths) and tiles resolved from per-tile sums (render._Frame):
the per-pixel work arrays are bounded by the batch, and the image, every
pass and the statistics are those of one batch over the whole image."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import render as render_module, testscenes
from lightcuts_core.camera import look_at
from lightcuts_core.render import Renderer, RenderSettings, _tile_batches
from lightcuts_core.surface import MIRROR_EXPONENT

from test_aovs import ALL
from test_specular import CONTENT_LIGHTS, CONTENT_MATS, _content, make_scene, quad

FIELDS = ("radiance", "alpha", "cut_size", "shadow_rays", "error_bound", "block_size", "emission", "indirect")
STATS = ("cut_mean", "cut_max", "shadow_rays", "shadow_rays_per_pixel", "block_size_mean", "samples",
         "shading_points", "secondary_points", "specular_rays")


def _mirror_scene():
    eye, target = np.array([1.0, 0.0, 1.5]), np.array([0.0, 0.3, 1.3])
    mirror = (quad((0, 0, 1.5), (0, 6, 0), (0, 0, 3)), 3)
    return make_scene(_content() + [mirror], CONTENT_MATS + [dict(specular=0.8, exponent=MIRROR_EXPONENT * 2)],
                      look_at(eye, target), **CONTENT_LIGHTS)


def _dof_scene():
    scene = testscenes.room_with_point_lights(200, 40, 30)
    return dataclasses.replace(scene, camera_aperture_radius=0.05, camera_focus_distance=3.0)


CASES = {
    "block cuts": (lambda: testscenes.room_with_point_lights(300, 40, 30), dict()),
    "per pixel, spp 4, gaussian": (lambda: testscenes.room_with_point_lights(300, 40, 30),
                                   dict(block_cuts=False, spp=4, filter="gaussian", filter_width=1.5)),
    "indirect": (lambda: testscenes.room_with_point_lights(300, 40, 30), dict(indirect=True, vpl_count=256)),
    "mirror (secondary points)": (_mirror_scene, dict()),
    "data passes": (lambda: testscenes.room_with_point_lights(100, 40, 30), dict(aovs=ALL)),
    "depth of field": (_dof_scene, dict(lens_samples=2)),
    "adaptive grid": (lambda: testscenes.partition_room(300, 40, 30), dict(visibility_grid=True)),
}


def _render(make, kw, tmp_path):
    settings = RenderSettings(tile_size=8, threads=1, processes=False, visibility_cache_dir=str(tmp_path),
                              **{"visibility_grid": False, **kw})
    return Renderer(make(), threads=1).render(settings)


@pytest.mark.parametrize("case", sorted(CASES))
def test_batches_of_tiles_give_the_image_of_one_batch(case, tmp_path, monkeypatch):
    make, kw = CASES[case]
    if case == "adaptive grid":
        # (at 40x30 the pilot's cut blocks are larger than its cells: it
        # would stop before its build, too few interior blocks, and the
        # case would render without a grid)
        from lightcuts_core import visgrid_frame
        monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 0)
        monkeypatch.setattr(visgrid_frame, "PILOT_BUDGET", float("inf"))   # (nor its build budget)
    one = _render(make, kw, tmp_path / "one")
    # (8x8 tiles, 1 to 4 samples per pixel: about 3 tiles per batch)
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 200)
    batched = _render(make, kw, tmp_path / "batched")
    for field in FIELDS:
        a, b = getattr(one, field), getattr(batched, field)
        assert (a is None) == (b is None), field
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=field)
    for key in STATS:
        assert getattr(one.stats, key) == getattr(batched.stats, key), key
    if kw.get("aovs"):
        for name in ALL:
            np.testing.assert_array_equal(getattr(one.aovs, name), getattr(batched.aovs, name), err_msg=name)
    if case.startswith("mirror"):
        assert one.stats.secondary_points > 0
    if case == "adaptive grid":
        assert one.stats.visibility_grid and one.stats.visibility_frame.cells_built > 0


def test_tile_batches_are_runs_of_whole_tiles():
    tile_id = np.repeat(np.arange(7), [5, 5, 3, 9, 1, 4, 5])   # pixels in tile order
    batches = _tile_batches(tile_id, 8)
    assert batches[0][0] == 0 and batches[-1][1] == tile_id.size
    assert all(b0[1] == b1[0] for b0, b1 in zip(batches, batches[1:]))
    starts = {0, 5, 10, 13, 22, 23, 27, 32}
    for q0, q1 in batches:
        assert q0 in starts and q1 in starts                      # whole tiles
        assert q1 - q0 <= 8 or len(np.unique(tile_id[q0:q1])) == 1  # bounded, unless one tile is larger
    assert _tile_batches(tile_id, 10 ** 6) == [(0, tile_id.size)]
    assert _tile_batches(np.zeros(0, np.int64), 8) == [(0, 0)]


@pytest.mark.parametrize("case", ["per pixel, spp 4, gaussian", "mirror (secondary points)", "indirect"])
def test_cuts_per_point_in_chunks_give_the_image_of_one_call(case, tmp_path, monkeypatch):
    """refiners.POINT_CHUNK bounds a tile's points per refine_cuts call (a
    tile dense with secondary points); the image and the statistics are
    those of one call over the tile."""
    from lightcuts_core import refiners
    make, kw = CASES[case]
    if case == "adaptive grid":
        # (at 40x30 the pilot's cut blocks are larger than its cells: it
        # would stop before its build, too few interior blocks, and the
        # case would render without a grid)
        from lightcuts_core import visgrid_frame
        monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 0)
        monkeypatch.setattr(visgrid_frame, "PILOT_BUDGET", float("inf"))   # (nor its build budget)
    one = _render(make, kw, tmp_path / "one")
    monkeypatch.setattr(refiners, "POINT_CHUNK", 7)
    chunked = _render(make, kw, tmp_path / "chunked")
    for field in FIELDS:
        a, b = getattr(one, field), getattr(chunked, field)
        assert (a is None) == (b is None), field
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=field)
    for key in ("cut_mean", "cut_max", "shadow_rays", "secondary_points"):
        assert getattr(one.stats, key) == getattr(chunked.stats, key), key
