"""The threshold of secondary points against their pixel's estimate
(issue 13: the glossy bounce's cost).

Walter et al. (2005) refine a cut until every node's error bound is below
`error` x the estimate; the error a viewer sees is the pixel's. A sample's
value (a pixel is a filter-weighted mean of its samples, weights >= 0) is
the sum over its shading points: its primary points (camera hits) and its
secondary points (reached through mirrors, glass, alpha and the glossy
rays of specular.py), each point's weight folded into its rho. A
secondary point's own estimate is small (a glossy ray's weight is
~F / N), so a cut against it refines the point as finely as a camera
hit: at 80x60 the interior's cut selection went 0.8 s -> 8.7 s with 4
glossy rays per point.

Here a tile's primary points are cut first; then each secondary point i of
sample s refines against

    threshold_i = error * max(L_i, floor, E_s / n_s)                    (1)

L_i its own running estimate (luminance), floor the error floor
(error_floor.py), E_s the luminance of the Lightcuts estimates of the
sample's primary points summed, n_s the number of the sample's secondary
points (equal shares 1 / n_s, summing to 1).

The guarantee, with L_s = E_s + sum_i L_i the sample's estimate:

- per node (Walter's criterion with the sample as the unit): every node of
  every cut of the sample has a bound <= error * L_s (L_i <= L_s,
  E_s / n_s <= L_s), and the largest node bounds of the secondary points
  sum to <= error * (sum_i L_i + E_s);
- per sample, on Walter's premise that a cut within error x B per node is
  within error x B (B its threshold's base): the sample's error is at most
  error * (E_s + sum_i max(L_i, E_s / n_s))
  <= error * (E_s + sum_i L_i + E_s) <= 2 * error * L_s:
  the secondary points together spend one primary point's error budget,
  so a pixel's relative error at most doubles (2% -> 4% at error 0.02).
  tests/core/test_pixel_threshold.py checks every pixel of a glossy scene
  against the exact reference with that bound.

At error 0 the threshold is 0 (every cut exact, as before). A secondary
point brighter than its share (behind a mirror, whose primary point is
black) keeps its own estimate's threshold. Points without a primary point
in their sample (none in a render) get share 0: their own threshold.
"""

from __future__ import annotations

import numpy as np

from .shading import luminance


def secondary_floors(primary_radiance: np.ndarray, primary_sample: np.ndarray,
                     secondary_sample: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """(S,) float64: max(floor, E_s / n_s) of eq. (1) for each secondary point.

    primary_radiance (P,3) the Lightcuts radiance of the tile's primary
    points, primary_sample (P,) int their samples, secondary_sample (S,)
    int the samples of the secondary points (any integer keys: global
    sample indices)."""
    keys, inverse = np.unique(np.concatenate([primary_sample, secondary_sample]), return_inverse=True)
    inverse = inverse.reshape(-1)
    p_key, s_key = inverse[:primary_sample.size], inverse[primary_sample.size:]
    e_sample = np.bincount(p_key, weights=luminance(np.asarray(primary_radiance, np.float64)),
                           minlength=keys.size)                               # E_s
    n_secondary = np.bincount(s_key, minlength=keys.size)                     # n_s
    share = np.take(e_sample, s_key) / np.maximum(np.take(n_secondary, s_key), 1)   # E_s / n_s
    return np.maximum(share, float(floor))
