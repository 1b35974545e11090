"""The glossy bounce's secondary points in the memory check
(memory.check_secondary_points, called by Renderer._camera_paths after each
batch of camera rays but the last): the projection of the points still to
come, and an over-budget glossy render refused with a clear message while
the same budget renders it without the bounce."""

import numpy as np
import pytest

from lightcuts_core import memory, render as render_module
from lightcuts_core.memory import NotEnoughMemory
from test_pixel_threshold import _glossy_many_lights
from test_specular import render


@pytest.fixture
def budget(monkeypatch):
    """set(n): n bytes available beside the headroom; no address-space limit."""
    monkeypatch.setattr(memory, "address_space_left", lambda: None)

    def set_budget(n):
        monkeypatch.setattr(memory, "available_bytes", lambda: memory.BASE_BYTES + int(n))
    return set_budget


def test_projection_of_the_points_still_to_come(budget):
    # 100 secondary points in the first 10 of 100 samples: 900 still to come
    need = memory.SECONDARY_POINT_BYTES * 900 + 5000   # (+ the held 5000 B merged again)
    budget(need + 1)
    memory.check_secondary_points(100, 10, 100, 5000, 8, 10, 10)
    budget(need - 1)
    with pytest.raises(NotEnoughMemory, match=r"glossy bounce of a 10x10 render \(8 glossy samples: about "
                                              r"1,000 secondary shading points, 10\.0 per pixel\).*Glossy Samples"):
        memory.check_secondary_points(100, 10, 100, 5000, 8, 10, 10)
    # the last batch (nothing to come) and no secondary point: nothing to check
    memory.check_secondary_points(100, 100, 100, 5000, 8, 10, 10)
    memory.check_secondary_points(0, 10, 100, 0, 8, 10, 10)


def test_an_over_budget_glossy_render_is_refused_before_its_points_are_kept(budget, monkeypatch):
    scene = _glossy_many_lights()
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 64)   # (many batches of 1 tile)
    kw = dict(reference=False, tile_size=8, visibility_grid=False)
    ample = render(scene, glossy_samples=4, **kw)
    secondary = ample.stats.secondary_points
    assert secondary > 500   # (the floor's bounce)
    # a budget for a quarter of the bounce's points (the camera's samples not counted)
    monkeypatch.setattr(memory, "check_pixels", lambda *a: None)
    budget(memory.SECONDARY_POINT_BYTES * secondary // 4)
    with pytest.raises(NotEnoughMemory, match="glossy bounce.*lower Glossy Samples"):
        render(scene, glossy_samples=4, **kw)
    without = render(scene, glossy_samples=0, **kw)
    assert without.stats.secondary_points < secondary   # (the mirror's points only: not glossy, not projected)


def test_the_check_leaves_the_image_unchanged(budget, monkeypatch):
    scene = _glossy_many_lights()
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 64)
    kw = dict(reference=False, tile_size=8, visibility_grid=False, glossy_samples=4)
    budget(1 << 40)
    checked = render(scene, **kw)
    calls = []
    monkeypatch.setattr(memory, "check_secondary_points", lambda *a: calls.append(a))
    unchecked = render(scene, **kw)
    assert calls   # (it was called, batch by batch)
    np.testing.assert_array_equal(checked.radiance, unchecked.radiance)


def test_spooled_points_are_not_counted_as_held(budget, monkeypatch):
    """A frame spooled to disk (render.SPOOL_POINTS) holds none of its
    points so far and merges none: the check gets held_bytes 0; held in
    memory, the points' bytes."""
    scene = _glossy_many_lights()
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 64)
    kw = dict(reference=False, tile_size=8, visibility_grid=False, glossy_samples=4)
    budget(1 << 40)
    held = {}
    for spooled in (True, False):
        calls = []
        monkeypatch.setattr(render_module, "SPOOL_POINTS", spooled)
        monkeypatch.setattr(memory, "check_secondary_points", lambda *a: calls.append(a))
        render(scene, **kw)
        assert calls and all(a[0] > 0 for a in calls)   # (batch by batch, with secondary points)
        held[spooled] = [a[3] for a in calls]
    assert all(h == 0 for h in held[True]), held[True]
    assert all(h > 0 for h in held[False]), held[False]
