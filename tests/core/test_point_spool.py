"""A frame of more than one camera batch spools its shading points
(point_spool.py, render.SPOOL_POINTS): the rows read back are the merged
frame's, the image and statistics are those of the points held in memory,
the parent holds no frame-sized points array, and the folder is gone
after the render (docs/PERFORMANCE.md, "Memory and scale")."""

import os
import tempfile
import tracemalloc

import numpy as np
import pytest

from lightcuts_core import point_spool, render as render_module, testscenes
from lightcuts_core.memory import traced_peak
from lightcuts_core.point_spool import PointSpool
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import ShadingPoints
from lightcuts_core.specular import _concat_points

from test_camera_batches import CASES, FIELDS, STATS, _render
from test_filter_glossy import _floor_and_metal
from test_lightsets import _tiny as _tiny_sets
from test_shadow_catcher import _tiny
from lightcuts_core import lightsets, microfacet


def _points(n, rng, smooth=False, obj=False, ggx=False):
    f = lambda *s: np.float32(rng.uniform(0.1, 1, (n,) + s))  # noqa: E731
    g = None
    if ggx:
        g = f(microfacet.GGX_COLUMNS)
        g[::2, 0] = 0          # (some rows Phong)
        g[:, microfacet.DIST_COLUMN] = rng.integers(0, 3, n)      # (the lobes' distributions)
    return ShadingPoints(f(3), f(3), f(3), f(3), f(3), f(3), f(), smooth_normal=f(3) if smooth else None,
                         object=rng.integers(0, 5, n).astype(np.int32) if obj else None, ggx=g)


def _same(a: ShadingPoints, b: ShadingPoints):
    for name in ShadingPoints._ARRAYS + ("smooth_normal", "object", "ggx"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and np.array_equal(x, y), name


def test_spooled_rows_are_the_merged_points():
    rng = np.random.default_rng(0)
    parts = [_points(40, rng), _points(25, rng, smooth=True), _points(0, rng), _points(30, rng, obj=True, ggx=True)]
    merged = _concat_points(parts)
    spool = PointSpool()
    try:
        for p in parts:
            spool.append(p)
        assert len(spool) == 95 and len(os.listdir(spool.path)) > 0
        for idx in (np.arange(95), np.array([94, 3, 50, 50, 41, 0]), np.arange(40, 65), np.arange(66, 66),
                    np.arange(0, 95, 2)):       # (any order, repeats, one batch, none, Phong rows only)
            _same(spool.take(idx), merged.take(idx))
        _same(spool.rows(65, 95), merged.take(np.arange(65, 95)))
        assert np.array_equal(spool.column("position"), merged.position)
        with pytest.raises(IndexError):
            spool.take([95])
    finally:
        spool.close()
    assert not os.path.exists(spool.path)


EXTRA = {
    "error floor": (lambda: testscenes.room_with_point_lights(300, 40, 30), dict(error_floor=0.03)),
    "glossy bounce": (_floor_and_metal, dict(glossy_samples=4)),
    "shadow catcher": (lambda: _tiny(True), dict(aovs=("object_index",))),
    "holdout, light linking": (lambda: _tiny_sets({"object_visibility": np.array([3, 3 | lightsets.OBJECT_HOLDOUT],
                                                                                   np.int32)}), dict()),
    "clamp compensation": (lambda: testscenes.cornell_box(64, 40, 30),
                           dict(indirect=True, vpl_count=256, vpl_compensation=4)),
}


@pytest.mark.parametrize("case", sorted(set(CASES) | set(EXTRA)))
def test_spooled_points_give_the_image_of_points_in_memory(case, tmp_path, monkeypatch):
    make, kw = {**CASES, **EXTRA}[case]
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 200)   # (several batches)
    monkeypatch.setattr(render_module, "SPOOL_POINTS", False)
    held = _render(make, kw, tmp_path / "held")
    monkeypatch.setattr(render_module, "SPOOL_POINTS", True)
    folder = tmp_path / "temp"            # (the system's temporary folder, for this render only)
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    batches = []
    append = point_spool.PointSpool.append
    monkeypatch.setattr(point_spool.PointSpool, "append", lambda self, p: (batches.append(len(p)), append(self, p)))
    spooled = _render(make, kw, tmp_path / "spooled")
    assert len(batches) > 1 and not os.listdir(folder)   # (spooled, then deleted)
    for field in FIELDS:
        a, b = getattr(held, field), getattr(spooled, field)
        assert (a is None) == (b is None), field
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=field)
    for key in STATS + ("vpl_clamped_energy", "error_floor_luminance"):
        assert getattr(held.stats, key) == getattr(spooled.stats, key), key
    if held.shadow_catcher is not None:
        for name in ("free", "shadowed", "coverage", "background"):
            np.testing.assert_array_equal(getattr(held.shadow_catcher, name), getattr(spooled.shadow_catcher, name))
    assert held.warnings == spooled.warnings
    if held.holdout is not None:
        np.testing.assert_array_equal(held.holdout, spooled.holdout)
    if case.startswith("holdout"):
        assert held.holdout is not None and held.holdout.any()
    if case == "glossy bounce":
        assert held.stats.secondary_points > 0
    if case == "error floor":
        assert held.stats.error_floor_luminance > 0


def test_the_parent_holds_no_frame_of_points(monkeypatch):
    """After the camera rays of a 160x120 frame in batches of 4,096 samples
    the spooled frame holds its pixels' and points' indices (~55 B per
    point here), not the points' arrays (76 B: 7 float32 fields) nor the
    samples' (56 B: emission, background, alpha in float64)."""
    scene = testscenes.room_with_point_lights(50, 160, 120)
    renderer = Renderer(scene, threads=1)
    settings, _ = RenderSettings(threads=1, processes=False, visibility_grid=False).resolve()
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 4096)
    held = {}
    for spool in (False, True):
        monkeypatch.setattr(render_module, "SPOOL_POINTS", spool)
        tracemalloc.start()
        try:
            start = tracemalloc.get_traced_memory()[0]
            out = renderer._camera_paths(scene, settings, None)
            held[spool] = tracemalloc.get_traced_memory()[0] - start
        finally:
            tracemalloc.stop()
        n = len(out[2].points)
        del out
    renderer.close()
    assert n > 15000
    assert held[False] - held[True] > 0.9 * (76 + 56) * n and held[True] < 60 * n, (held, n)


def test_a_spool_that_cannot_be_written_keeps_the_points_in_memory(tmp_path, monkeypatch):
    """The third batch's write fails (a full disk): the batches written are
    read back, the frame is held in memory, the image is the same and the
    render says why."""
    make, kw = CASES["mirror (secondary points)"]
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 200)
    monkeypatch.setattr(render_module, "SPOOL_POINTS", False)
    held = _render(make, kw, tmp_path / "held")
    monkeypatch.setattr(render_module, "SPOOL_POINTS", True)
    append = point_spool.PointSpool.append

    def failing(self, points):
        if len(self.fields) == 2:
            raise OSError(28, "No space left on device")
        append(self, points)
    monkeypatch.setattr(point_spool.PointSpool, "append", failing)
    failed = _render(make, kw, tmp_path / "failed")
    for field in FIELDS:
        a, b = getattr(held, field), getattr(failed, field)
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=field)
    assert any("held in memory" in w and "No space left" in w for w in failed.warnings), failed.warnings
