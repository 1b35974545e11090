"""An absolute floor under Walter's relative error threshold.

Walter et al. (2005) stop refining a point's cut when every node's error
bound is below ``error`` times the point's estimate. In deep shadow the
estimate is 0 (every representative's shadow ray blocked), no bound is below
0, and the cut grows to max cut: measured in the 4,000-light room, 3% of the
pixels held 22% of the nodes, 61% of them exactly black. What a display
shows of such a pixel does not depend on those refinements: an 8-bit sRGB
display's first step above black is 1/255/12.92 = 3.0e-4 of white.

So the threshold of a point (or of a block, from its darkest point) is

    threshold = error * max(estimate, floor),     floor = error_floor * white,

with ``white`` the luminance the frame shows as white: the core's automatic
exposure (output.auto_exposure) maps the 95th percentile of the luminance to
0.8, so white = p95 / 0.8, estimated here from a pre-pass of
PREPASS_POINTS shading points spread over the frame (Lightcuts per point at
PREPASS_ERROR and PREPASS_MAX_CUT: a rough p95 is enough). A point whose
estimate is at or above the floor keeps Walter's guarantee unchanged (every
node of its cut bounded by error x its estimate: the threshold is the same
once the estimate is final, and parked nodes are re-checked against it);
only darker points stop earlier, each node's bound below error x floor.
``RenderSettings.error_floor`` sets the fraction (0: off);
``RenderSettings.error_floor_luminance`` sets the floor in luminance instead
(no pre-pass; e.g. from a render's exposure).
"""

from __future__ import annotations

import numpy as np

from .shading import luminance

PREPASS_POINTS = 1024
PREPASS_ERROR = 0.05
PREPASS_MAX_CUT = 100
WHITE_PERCENTILE = 95.0
WHITE_VALUE = 0.8          # output.auto_exposure: the 95th percentile -> 0.8


def prepass_index(n_points: int, k: int = PREPASS_POINTS) -> np.ndarray:
    """Up to k shading-point indices evenly spaced in tile order (spread
    over the image)."""
    if n_points == 0:
        return np.zeros(0, np.int64)
    return np.unique(np.linspace(0, n_points - 1, min(n_points, k)).round().astype(np.int64))


def white_from(radiance: np.ndarray) -> float:
    """The luminance shown as white for radiance samples (R,3): the 95th
    percentile of the positive luminances / 0.8 (0 when all are black)."""
    lum = luminance(np.asarray(radiance, np.float64))
    positive = lum[lum > 0]
    if positive.size == 0:
        return 0.0
    return float(np.percentile(positive, WHITE_PERCENTILE) / WHITE_VALUE)


def frame_floor(n_points: int, shade, error_floor: float) -> tuple[float, float]:
    """(floor luminance, white) of a frame of n_points shading points:
    shade(index (K,) int64) -> radiance (K,3) of those points (the
    pre-pass). error_floor <= 0: (0, 0), no pre-pass."""
    if error_floor <= 0 or n_points == 0:
        return 0.0, 0.0
    white = white_from(shade(prepass_index(n_points)))
    return error_floor * white, white
