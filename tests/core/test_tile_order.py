"""The frame's per-sample data made per camera batch, not for the whole
frame (docs/PERFORMANCE.md, "Memory and scale: the night city"): the
pixels in tile order computed per run (tile_order.TileOrder) equal the
stable sort by tile id the render made, the sub-pixel and lens samples of a
run of pixels (camera.camera_samples' rows) equal the whole frame's rows
bit for bit, and a spooled frame keeps ~5 B per shading point."""

import dataclasses
import tracemalloc

import numpy as np
import pytest

from lightcuts_core import render as render_module
from lightcuts_core import testscenes
from lightcuts_core.camera import camera_samples, filter_weights
from lightcuts_core.render import Renderer, RenderSettings, _tile_batches
from lightcuts_core.tile_order import TileOrder


def _sorted_pixels(w, h, ts, pixels=None):
    """The arrays the render built before: every pixel (or ``pixels``)
    sorted stably by tile id. (xs, ys, tile_id) (Q,)."""
    if pixels is None:
        ys, xs = np.divmod(np.arange(w * h, dtype=np.int64), w)
    else:
        xs, ys = pixels[:, 0].astype(np.int64), pixels[:, 1].astype(np.int64)
    tile_id = (ys // ts) * ((w + ts - 1) // ts) + xs // ts
    order = np.argsort(tile_id, kind="stable")
    return xs[order], ys[order], tile_id[order]


@pytest.mark.parametrize("w,h,ts", [(64, 48, 16), (70, 45, 16), (5, 3, 8), (130, 1, 64), (1, 1, 1), (33, 17, 4)])
def test_tile_order_is_the_stable_sort_by_tile(w, h, ts):
    xs, ys, tile_id = _sorted_pixels(w, h, ts)
    order = TileOrder.of_frame(w, h, ts)
    assert order.size == w * h
    gx, gy = order.xy(slice(0, order.size))
    assert np.array_equal(gx, xs) and np.array_equal(gy, ys)
    q = np.random.default_rng(0).integers(0, w * h, 200)
    qx, qy = order.xy(q)
    assert np.array_equal(qx, xs[q]) and np.array_equal(qy, ys[q])
    a, b = (w * h) // 3, (2 * w * h) // 3 + 1
    rx, ry = order.xy(slice(a, b))
    assert np.array_equal(rx, xs[a:b]) and np.array_equal(ry, ys[a:b])
    assert np.array_equal(order.tile_ids, np.unique(tile_id))
    for max_pixels in (1, 7, ts * ts, 3 * ts * ts + 5, 10 ** 6):
        assert order.batches(max_pixels) == _tile_batches(tile_id, max_pixels)


def test_tile_order_of_given_pixels():
    rng = np.random.default_rng(3)
    pixels = np.unique(np.stack([rng.integers(0, 50, 400), rng.integers(0, 30, 400)], axis=1), axis=0)
    pixels = pixels[rng.permutation(len(pixels))]
    xs, ys, tile_id = _sorted_pixels(50, 30, 8, pixels)
    order = TileOrder.of_frame(50, 30, 8, pixels)
    gx, gy = order.xy(slice(0, order.size))
    assert np.array_equal(gx, xs) and np.array_equal(gy, ys)
    assert np.array_equal(order.tile_ids, np.unique(tile_id))
    first = np.searchsorted(tile_id, order.tile_ids)
    assert np.array_equal(order.tile_start[:-1], first) and order.tile_start[-1] == len(pixels)
    assert order.batches(20) == _tile_batches(tile_id, 20)


@pytest.mark.parametrize("spp,lens,seed,motion,aperture",
                         [(1, 1, 0, (), 0.0), (4, 1, 3, (), 0.0), (5, 4, 7, (), 0.05), (8, 1, 3, (1, 4), 0.0),
                          (3, 2, 0, (2, 4), 0.05), (1, 3, 5, (0, 2), 0.05)])
def test_camera_samples_of_a_run_are_the_frames_rows(spp, lens, seed, motion, aperture):
    scene = dataclasses.replace(testscenes.room_with_point_lights(4, 8, 6), camera_aperture_radius=aperture)
    q = 41
    whole = camera_samples(scene, spp, lens, seed, q, motion)
    for rows in ((0, q), (3, 17), (q - 1, q), (5, 5)):
        part = camera_samples(scene, spp, lens, seed, q, motion, rows=rows)
        for a, b in zip(whole, part):
            assert (a is None) == (b is None)
            if a is not None:
                assert np.array_equal(a[rows[0]:rows[1]], b)
        wa = filter_weights(whole[0], "gaussian", 1.5)[rows[0]:rows[1]]
        assert np.array_equal(wa, filter_weights(part[0], "gaussian", 1.5))


def test_a_spooled_frame_keeps_a_few_bytes_per_point(monkeypatch):
    """After the camera rays a spooled frame holds the points' sample
    indices (int32) and primary flags, 5 B per point (and the spool's
    open files, ~1 KiB each, a constant): the pixels' (Q,)
    coordinates and tile ids, the (Q*spp,) filter weights and sub-pixel
    offsets are made per batch (before: ~24 B per pixel and 9 B per
    sample more, int64 sample indices, held to the last tile)."""
    scene = testscenes.room_with_point_lights(30, 192, 144)
    renderer = Renderer(scene, threads=1, processes=False)
    monkeypatch.setattr(render_module, "CAMERA_BATCH_SAMPLES", 4096)
    monkeypatch.setattr(render_module, "SPOOL_POINTS", True)
    settings, _ = RenderSettings(threads=1, processes=False, visibility_grid=False, spp=2,
                                 filter="gaussian").resolve()
    renderer._camera_paths(scene, settings, None)[2].points.close()   # (first-use tables and caches)
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        order, weights, paths = renderer._camera_paths(scene, settings, None)
        held = tracemalloc.get_traced_memory()[0] - start
    finally:
        tracemalloc.stop()
    n = len(paths.points)
    try:
        assert n == 192 * 144 * 2   # (every sample hits the room)
        assert paths.sample.dtype == np.int32
        assert held < 5 * n + (96 << 10), (held, n)
        # the weights read per tile from the spool: those of the frame
        offsets, _ = camera_samples(scene, 2, 1, settings.seed, order.size)
        assert np.array_equal(weights[0:n], filter_weights(offsets, "gaussian", settings.filter_width).reshape(-1))
    finally:
        paths.points.close()
        renderer.close()
