"""A render region (camera.region_pixels -> Renderer.render(pixels=...)):
no camera ray, cut or shadow ray outside the region, and the region's
pixels equal those of the full render (with per-pixel cuts exactly; with
block cuts exactly in the blocks inside the region, and at its edges, where
blocks are cut by the region, within the two renders' error bounds)."""

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.camera import region_pixels
from lightcuts_core.render import Renderer, RenderSettings

LUM = np.array([0.2126, 0.7152, 0.0722])
X0, Y0, X1, Y1 = 13, 7, 45, 30     # not aligned to the 4 px blocks nor the 16 px tiles


@pytest.fixture(scope="module")
def renderer():
    r = Renderer(testscenes.room_with_point_lights(1000, 64, 48), threads=1)
    yield r
    r.close()


def _inside(shape):
    inside = np.zeros(shape, bool)
    inside[Y0:Y1, X0:X1] = True
    return inside


def test_region_pixels_cover_the_region_once():
    px = region_pixels(X0, Y0, X1, Y1)
    assert px.shape == ((X1 - X0) * (Y1 - Y0), 2)
    assert len({tuple(p) for p in px}) == px.shape[0]
    assert px[:, 0].min() == X0 and px[:, 0].max() == X1 - 1
    assert px[:, 1].min() == Y0 and px[:, 1].max() == Y1 - 1


@pytest.mark.parametrize("block_cuts", [False, True])
def test_region_renders_only_the_region_and_equals_the_full_render(renderer, block_cuts):
    settings = RenderSettings(block_cuts=block_cuts, processes=False, tile_size=16)
    full = renderer.render(settings)
    tiles = []
    region = renderer.render(settings, pixels=region_pixels(X0, Y0, X1, Y1),
                             progress=lambda f, tile: tiles.append((tile.x0, tile.y0, tile.x1, tile.y1)))
    inside = _inside(full.cut_size.shape)
    # no work outside the region
    assert region.stats.pixels == inside.sum()
    assert np.all(region.cut_size[~inside] == 0) and np.all(region.shadow_rays[~inside] == 0)
    assert np.all(region.radiance[~inside] == 0) and np.all(region.alpha[~inside] == 0)
    assert region.stats.shadow_rays == region.shadow_rays[inside].sum()
    assert 0 < region.stats.shadow_rays < full.stats.shadow_rays
    for x0, y0, x1, y1 in tiles:
        assert X0 <= x0 and x1 <= X1 and Y0 <= y0 and y1 <= Y1
    assert np.all(region.cut_size[inside] > 0)
    if not block_cuts:
        np.testing.assert_array_equal(region.radiance[inside], full.radiance[inside])
        np.testing.assert_array_equal(region.cut_size[inside], full.cut_size[inside])
        return
    # the 8 x 8 windows of four blocks wholly inside the region (a window's
    # points may be grouped by normal, blockcuts._normal_groups, so a block's
    # cut depends on its window's points)
    whole = np.zeros_like(inside)
    whole[8:24, 16:40] = True
    np.testing.assert_array_equal(region.radiance[whole], full.radiance[whole])
    edge = inside & ~whole
    diff = np.abs((full.radiance - region.radiance) @ LUM)
    # both estimates are within their cut's error bound (relative to the
    # estimate) of the exact value
    bound = full.error_bound * (full.radiance @ LUM) + region.error_bound * (region.radiance @ LUM)
    assert np.all(diff[edge] <= bound[edge] + 1e-6)
