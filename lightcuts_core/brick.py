"""Cycles' Brick Texture (kernel/svm/brick.h: svm_brick,
svm_node_tex_brick), vectorised over points in float32: rows of height
Row Height, bricks of width Brick Width (every Offset Frequency-th row
shifted by Offset x width, every Squash Frequency-th row's bricks Squash
times as wide), each brick's tint Cycles' integer hash brick_noise of
(row << 16) + (brick & 0xFFFF) plus Bias; mortar where the point is within
Mortar Size of the brick's edge, smoothed by Mortar Smooth (smoothstep of
(1 - distance / size) / smooth).

Shapes: coordinates (P, 3) float32; colours (P, 3); settings (P,) float32
or floats; the frequencies and Offset / Squash amounts node settings.
Returns (Color (P, 3), Fac (P,): the mortar).
"""

from __future__ import annotations

import numpy as np

_F = np.float32
_U32 = np.uint32


def brick_noise(n):
    """brick_noise of (P,) uint32: n = (n + 1013) & 0x7fffffff, n ^= n >> 13,
    0.5 ((n (n^2 60493 + 19990303) + 1376312589) & 0x7fffffff) / 2^30."""
    with np.errstate(over="ignore"):
        n = (n + _U32(1013)) & _U32(0x7FFFFFFF)
        n = (n >> _U32(13)) ^ n
        nn = (n * (n * n * _U32(60493) + _U32(19990303)) + _U32(1376312589)) & _U32(0x7FFFFFFF)
    return _F(0.5) * (nn.astype(_F) / _F(1073741824.0))


def _smoothstepf(f):
    """smoothstepf: 0 at or below 0, 1 from 1, else 3 f^2 - 2 f^3."""
    ff = f * f
    return np.where(f <= 0, _F(0.0), np.where(f >= 1, _F(1.0), _F(3.0) * ff - _F(2.0) * ff * f))


def svm_brick(p, mortar_size, mortar_smooth, bias, brick_width, row_height, offset_amount, offset_frequency,
              squash_amount, squash_frequency):
    """(tint (P,), mortar (P,)) at the scaled coordinates p (P, 3)."""
    x_in, y_in = p[:, 0], p[:, 1]
    row = np.floor(y_in / row_height).astype(np.int32)              # rownum = floor_to_int(p.y / row_height)
    brick_width = np.broadcast_to(np.asarray(brick_width, _F), row.shape)
    offset = np.zeros_like(x_in)
    if offset_frequency and squash_frequency:
        # C's %: the sign of the dividend (np.fmod on ints)
        brick_width = np.where(np.fmod(row, np.int32(squash_frequency)) != 0, brick_width,
                               brick_width * _F(squash_amount))                              # squash
        offset = np.where(np.fmod(row, np.int32(offset_frequency)) != 0, _F(0.0),
                          brick_width * _F(offset_amount))                                  # offset
    shifted = x_in + offset
    brick = np.floor(shifted / brick_width).astype(np.int32)        # bricknum = floor_to_int((x + offset) / width)
    x = shifted - brick_width * brick.astype(_F)
    y = y_in - row_height * row.astype(_F)
    with np.errstate(over="ignore"):
        key = (row.view(_U32) << _U32(16)) + (brick.view(_U32) & _U32(0xFFFF))   # (rownum << 16) + (bricknum & 0xFFFF)
    tint = np.clip(brick_noise(key) + bias, _F(0.0), _F(1.0))       # saturatef(brick_noise + bias)
    min_dist = np.minimum(np.minimum(x, y), np.minimum(brick_width - x, row_height - y))
    smooth = np.broadcast_to(np.asarray(mortar_smooth, _F), row.shape)
    safe_size = np.where(mortar_size != 0, mortar_size, _F(1.0))
    safe_smooth = np.where(smooth != 0, smooth, _F(1.0))
    soft = _smoothstepf((_F(1.0) - min_dist / safe_size) / safe_smooth)   # smoothstepf((1 - d / size) / smooth)
    mortar = np.where(min_dist >= mortar_size, _F(0.0), np.where(smooth == 0, _F(1.0), soft))
    return tint.astype(_F), mortar.astype(_F)


def tex_brick(vector, color1, color2, mortar_colour, scale, mortar_size, mortar_smooth, bias, brick_width,
              row_height, offset_amount=0.5, offset_frequency=2, squash_amount=1.0, squash_frequency=2):
    """svm_node_tex_brick: svm_brick at vector * scale; where the point is
    not all mortar the bricks' colour is (1 - tint) color1 + tint color2;
    Color = that (1 - f) + mortar f, Fac = f."""
    scale = np.asarray(scale, _F)
    p = np.asarray(vector, _F) * (scale[:, None] if scale.ndim else scale)
    tint, f = svm_brick(p, np.asarray(mortar_size, _F), np.asarray(mortar_smooth, _F), np.asarray(bias, _F),
                        np.asarray(brick_width, _F), np.asarray(row_height, _F), offset_amount,
                        int(offset_frequency), squash_amount, int(squash_frequency))
    c1, c2, cm = (np.asarray(c, _F) for c in (color1, color2, mortar_colour))
    bricks = np.where((f != 1)[:, None], (_F(1.0) - tint)[:, None] * c1 + tint[:, None] * c2, c1)
    colour = bricks * (_F(1.0) - f)[:, None] + cm * f[:, None]
    return colour.astype(_F), f
