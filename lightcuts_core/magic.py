"""Cycles' Magic Texture (kernel/svm/magic.h: svm_magic), vectorised over
points in float32: x, y, z = sin / cos / -cos of sums of the coordinates
(each taken modulo 2 pi first) times 5 scale, then Depth rounds of
trigonometric cross-mixing, each times Distortion, divided by
2 Distortion at the end; Color = 0.5 - (x, y, z), Fac its average.

Shapes: coordinates (P, 3) float32; scale, distortion (P,) float32 or
floats; depth an int (a node setting). Returns (Color (P, 3), Fac (P,)).
"""

from __future__ import annotations

import numpy as np

_F = np.float32
M_2PI_F = _F(2 * np.pi)


def tex_magic(vector, scale, distortion, depth):
    """svm_magic of vector (not scaled: Scale enters the sums) at Depth depth."""
    co = np.asarray(vector, _F)
    s = np.asarray(scale, _F)
    d = np.asarray(distortion, _F)
    px, py, pz = (np.fmod(co[:, k], M_2PI_F) for k in range(3))     # fmodf(p, 2 pi)
    x = np.sin((px + py + pz) * _F(5.0) * s)                          # sin((px + py + pz) 5 scale)
    y = np.cos((-px + py - pz) * _F(5.0) * s)
    z = -np.cos((-px - py + pz) * _F(5.0) * s)
    n = int(depth)
    if n > 0:
        x, y, z = x * d, y * d, z * d
        y = -np.cos(x - y + z) * d
        if n > 1:
            x = np.cos(x - y - z) * d
        if n > 2:
            z = np.sin(-x - y - z) * d
        if n > 3:
            x = -np.cos(-x + y - z) * d
        if n > 4:
            y = -np.sin(-x + y + z) * d
        if n > 5:
            y = -np.cos(-x + y + z) * d
        if n > 6:
            x = np.cos(x + y + z) * d
        if n > 7:
            z = np.sin(x + y - z) * d
        if n > 8:
            x = -np.cos(-x - y + z) * d
        if n > 9:
            y = -np.sin(x - y + z) * d
    two_d = d * _F(2.0)
    nonzero = d != 0
    safe = np.where(nonzero, two_d, _F(1.0))
    x, y, z = (np.where(nonzero, v / safe, v) for v in (x, y, z))    # / (2 distortion) when distortion != 0
    colour = np.stack([_F(0.5) - x, _F(0.5) - y, _F(0.5) - z], axis=1).astype(_F)
    fac = ((colour[:, 0] + colour[:, 1] + colour[:, 2]) * _F(1.0 / 3.0)).astype(_F)   # average(color)
    return colour, fac
