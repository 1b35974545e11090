"""The threshold's absolute floor (error_floor.py): black pixels stop
refining, every pixel at or above the floor keeps Walter's guarantee."""

import numpy as np
import pytest

from lightcuts_core import lightcuts, testscenes
from lightcuts_core.error_floor import frame_floor, prepass_index, white_from
from lightcuts_core.render import Renderer, RenderSettings

from cut_bounds import LUM, assert_within_cut_bound

ERROR = 0.02


@pytest.fixture(scope="module")
def room():
    """4,000 point lights, furniture: pixels in deep shadow (exactly black)."""
    scene = testscenes.room_with_point_lights(4000, 64, 48)
    renderer = Renderer(scene, threads=1)
    reference = renderer.render(RenderSettings(reference=True, threads=1))
    yield renderer, reference
    renderer.close()


def _cuts_of_every_point(monkeypatch, renderer, settings):
    """Render with per-point cuts in this process and return, per shading
    point of every tile: the largest error bound among its final cut's
    nodes, its cut size and its estimate (luminance)."""
    got = {"max_err": [], "live": [], "lum": []}
    real = lightcuts._ParkedCuts.totals

    def totals(self, intensity, group=None):
        radiance, err_sum, indirect = real(self, intensity, group)
        max_err = np.full(self.n_points, -np.inf)
        for pt, _node, _mgv, err in self._chunks:
            np.maximum.at(max_err, pt, err.astype(np.float64))
        got["max_err"].append(max_err)
        got["live"].append(self.live.copy())
        got["lum"].append(radiance @ LUM)
        return radiance, err_sum, indirect

    monkeypatch.setattr(lightcuts._ParkedCuts, "totals", totals)
    result = renderer.render(settings)
    # (the first cuts are the floor's pre-pass, at its own error and max cut)
    return result, {k: np.concatenate(v[1:]) for k, v in got.items()}


def test_no_pixel_above_the_floor_loses_its_guarantee(room, monkeypatch):
    """Every node of the final cut of a point whose estimate is at or above
    the floor is bounded by error x its estimate (Walter's criterion, as
    without the floor); below the floor by error x the floor; only cuts
    that are full (max cut) are exempt."""
    renderer, reference = room
    settings = RenderSettings(threads=1, processes=False, block_cuts=False, visibility_grid=False,
                              error=ERROR, error_floor=0.05)
    result, cut = _cuts_of_every_point(monkeypatch, renderer, settings)
    floor = result.stats.error_floor_luminance
    assert floor > 0 and result.stats.frame_white > 0
    open_cut = cut["live"] < settings.max_cut
    above = open_cut & (cut["lum"] >= floor)
    below = open_cut & (cut["lum"] < floor)
    assert above.sum() > 1000 and below.sum() > 20          # (both kinds are there)
    tol = 1e-5
    assert np.all(cut["max_err"][above] <= ERROR * cut["lum"][above] * (1 + tol) + 1e-12)
    assert np.all(cut["max_err"][below] <= ERROR * floor * (1 + tol))
    # and the pixels' errors stay within their cuts' bounds
    assert_within_cut_bound(result, reference, "floor")


def test_the_floor_saves_cut_where_pixels_are_black(room):
    renderer, reference = room
    base = dict(threads=1, visibility_grid=False, error=ERROR)
    plain = renderer.render(RenderSettings(error_floor=0.0, **base))
    floored = renderer.render(RenderSettings(error_floor=0.05, **base))
    assert plain.stats.error_floor_luminance == 0 and floored.stats.error_floor_luminance > 0
    lum_ref = reference.radiance @ LUM
    hit = reference.alpha > 0
    black = hit & (lum_ref == 0)
    assert black.sum() > 10
    # black pixels: the floor stops them before max cut (measured: 1000 -> 565)
    assert np.all(plain.cut_size[black] == 1000)
    assert floored.cut_size[black].mean() < 0.7 * plain.cut_size[black].mean()
    assert floored.stats.cut_mean < plain.stats.cut_mean
    # bright pixels: the same image as without the floor, within the error
    bright = hit & (lum_ref >= floored.stats.error_floor_luminance * 10)
    rel_floor = np.abs(floored.radiance @ LUM - lum_ref)[bright] / lum_ref[bright]
    rel_plain = np.abs(plain.radiance @ LUM - lum_ref)[bright] / lum_ref[bright]
    assert rel_floor.mean() <= 1.05 * rel_plain.mean() + 1e-4
    assert_within_cut_bound(floored, reference, "floor, block cuts")


def test_zero_floor_is_the_render_without_it(room):
    renderer, _ = room
    base = dict(threads=1, visibility_grid=False)
    a = renderer.render(RenderSettings(error_floor=0.0, **base))
    b = renderer.render(RenderSettings(error_floor=0.0, error_floor_luminance=0.0, **base))
    np.testing.assert_array_equal(a.radiance, b.radiance)
    np.testing.assert_array_equal(a.cut_size, b.cut_size)


def test_white_and_prepass():
    rad = np.zeros((100, 3))
    rad[:, 1] = np.arange(100) / 0.7152     # luminance 0 .. 99
    assert white_from(rad) == pytest.approx(np.percentile(np.arange(1, 100), 95) / 0.8)
    assert white_from(np.zeros((5, 3))) == 0.0
    idx = prepass_index(10 ** 6)
    assert idx.size == 1024 and idx[0] == 0 and idx[-1] == 10 ** 6 - 1 and np.all(np.diff(idx) > 0)
    assert prepass_index(10).tolist() == list(range(10))
    seen = []
    floor, white = frame_floor(5000, lambda i: (seen.append(i.size), rad[:i.size % 100])[1], 1e-3)
    assert seen == [1024] and floor == pytest.approx(1e-3 * white)
    assert frame_floor(5000, None, 0.0) == (0.0, 0.0)


@pytest.mark.parametrize("bad", [dict(error_floor=-1e-3), dict(error_floor=float("nan")),
                                 dict(error_floor_luminance=-1.0), dict(error_floor_luminance=float("inf"))])
def test_bad_floor_is_a_clear_error(bad):
    with pytest.raises(ValueError, match="error_floor"):
        RenderSettings(**bad).validate()
