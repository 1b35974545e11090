"""The supersampled pixel-centre reference (tools/bench/cycles_reference.py
centre_subpixels) and the probe's reading of a pixel's sample spread
(tools/bench/gi_pixel_footprint.py spread), on synthetic images."""

import numpy as np
import pytest

from tools.bench.cycles_reference import centre_subpixels
from tools.bench.gi_pixel_footprint import spread


def test_centre_subpixels_keeps_the_sub_pixel_at_each_pixel_centre():
    h, w, k = 4, 5, 3
    # a render at k x the resolution whose value is its sub-pixel's centre in 1x pixel units
    ys, xs = np.mgrid[0:h * k, 0:w * k]
    img = np.stack([(xs + 0.5) / k, (ys + 0.5) / k, np.zeros_like(xs, float)], -1)
    c = centre_subpixels(img, k)
    assert c.shape == (h, w, 3)
    np.testing.assert_allclose(c[..., 0], np.arange(w)[None, :] + 0.5 + np.zeros((h, 1)))   # x + 1/2
    np.testing.assert_allclose(c[..., 1], np.arange(h)[:, None] + 0.5 + np.zeros((1, w)))   # y + 1/2


def test_centre_subpixels_refuses_an_even_factor():
    with pytest.raises(ValueError):
        centre_subpixels(np.zeros((8, 8, 3)), 2)


@pytest.mark.parametrize("centre,half", [(0.5, 0.0), (0.3, 0.0), (0.5, 0.5)])
def test_spread_reads_the_samples_position_back(centre, half):
    # samples uniform over [centre - half, centre + half]: the share right of each probe row's edge
    edges = -1.5 + (np.arange(300) + 0.5) / 100.0
    if half == 0:
        right = (edges < centre).astype(float)
    else:
        right = np.clip((centre + half - edges) / (2 * half), 0.0, 1.0)
    mean, q = spread(right)
    assert abs(mean - centre) < 0.006
    assert abs(q[2] - centre) < 0.011
    assert abs((q[3] - q[1]) - half) < 0.011          # the interquartile range of U(-h, h) is h
