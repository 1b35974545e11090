"""The Light Falloff node as Cycles 5.0's svm_node_light_falloff
(kernel/svm/light_path.h), of the ray length the Light Path node reads
(path_state.PathState.ray_length, sd->ray_length: one home):

    Quadratic = s,  Linear = s L,  Constant = s L^2

for Strength s and ray length L, each then times L^2 / (smooth + L^2) when
Smooth > 0 and L^2 is finite (Cycles' distant lights set L = FLT_MAX).
Where the engine traces no ray (PathState.ray_length None) L is 0, as the
Light Path node's Ray Length there (the add-on names those places).
"""

from __future__ import annotations

import numpy as np

OUTPUTS = ("Quadratic", "Linear", "Constant")


def light_falloff(strength: np.ndarray, smooth: np.ndarray, ray_length: np.ndarray) -> tuple:
    """(Quadratic, Linear, Constant), each (P,) float32, of (P,) strength,
    smooth and ray length, in float32 as Cycles."""
    s = np.asarray(strength, np.float32)
    length = np.asarray(ray_length, np.float32)
    smooth = np.asarray(smooth, np.float32)
    with np.errstate(over="ignore", invalid="ignore"):
        squared = length * length                                            # L^2
        soft = (smooth > 0) & np.isfinite(squared)
        factor = np.where(soft, squared / np.where(soft, smooth + squared, 1), 1).astype(np.float32)  # L^2/(smooth+L^2)
        quadratic = s                                                        # s
        linear = s * length                                                  # s L
        constant = s * squared                                               # s L^2
    return tuple(np.ascontiguousarray(x * factor, np.float32) for x in (quadratic, linear, constant))
