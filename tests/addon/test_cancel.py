"""Cancel: a render stopped through test_break ends within a batch, keeps
the partial image, and a second render in the same process works."""

import bpy
import numpy as np
import pytest

from blender_scenes import basic_scene, render_lightcuts

pytest.importorskip("lightcuts_core.render")


def test_cancel_then_render_again(empty_scene, monkeypatch):
    from lightcuts_addon import engine
    scene = empty_scene
    basic_scene(scene)
    scene.camera.rotation_euler = (0.6, 0, 0)  # looking down: every tile sees the floor
    scene.lightcuts.tile_size = 8  # 6 x 5 = 30 tiles
    scene.lightcuts.threads = 2
    # (no preprocess: its own cancel checks would stop the render before
    # the tiles; test_cancel_during_vpl_tracing covers the set-up phases)
    scene.lightcuts.use_visibility_grid = False
    calls, tiles = [], []
    real_render = engine.core_render

    def counting_render(lc_scene, settings, progress=None, cancel=None, **kwargs):
        def counted(fraction, tile=None, *rest):
            tiles.append(1)
            if progress is not None:
                progress(fraction, tile, *rest)
        return real_render(lc_scene, settings, progress=counted, cancel=cancel, **kwargs)

    def test_break(self):
        calls.append(1)
        # the engine's own check after export passes; then Esc once a tile is done
        # (not a poll count: a slow first tile would be cancelled before it ends)
        return len(calls) > 1 and len(tiles) >= 1

    monkeypatch.setattr(engine, "core_render", counting_render)

    # Blender's own test_break (an RNA function) cannot be replaced from
    # Python; the engine polls it through cancel_requested().
    monkeypatch.setattr(engine.LightcutsRenderEngine, "cancel_requested", test_break)
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    result = record["result"]
    assert record["cancelled"] and result.cancelled
    stats = result.stats
    assert stats.tiles == 30
    # stopped after the first finished batch: at most the tiles in flight
    assert 1 <= stats.tiles_done <= 1 + 2 * 2
    assert np.count_nonzero(result.alpha) > 0  # the partial image is kept

    monkeypatch.undo()
    record = render_lightcuts(scene)
    assert record["error"] is None
    assert not record["cancelled"]
    assert record["result"].stats.tiles_done == 30
    full = record["result"]
    assert np.count_nonzero(full.alpha) > np.count_nonzero(result.alpha)
    done = result.alpha > 0  # the partial image is the finished tiles of the full one
    np.testing.assert_allclose(result.radiance[done], full.radiance[done], rtol=1e-5)


def test_cancel_during_vpl_tracing(empty_scene, monkeypatch):
    """Esc while the VPLs are traced (before any tile) stops the render
    there: no error, an empty image, the status says cancelled."""
    from lightcuts_addon import engine
    scene = empty_scene
    basic_scene(scene)
    scene.lightcuts.use_indirect = True
    scene.lightcuts.use_visibility_grid = False  # (a cached grid would not check)
    calls = []

    def test_break(self):
        calls.append(1)
        return len(calls) > 1  # after the export check: the first check in VPL tracing

    monkeypatch.setattr(engine.LightcutsRenderEngine, "cancel_requested", test_break)
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    assert record["cancelled"] and record["result"].cancelled
    assert record["result"].stats.tiles_done == 0
    assert not record["result"].alpha.any()
    assert len(calls) == 2
