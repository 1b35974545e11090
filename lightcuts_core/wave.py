"""Cycles' Wave Texture (kernel/svm/wave.h: svm_wave), vectorised over
points in float32: bands along X, Y, Z or the diagonal (n = 20 p_k, or
10 (x + y + z)), rings about X, Y, Z or the centre (n = 20 |p| without
that axis), plus Phase, plus Distortion times a 3D fBM of the coordinates
(lightcuts_core.noise, lacunarity 2, normalised: 2 fbm - 1), through the
sine (0.5 + 0.5 sin(n - pi/2)), saw (frac(n / 2 pi)) or triangle
(2 |n / 2 pi - floor(n / 2 pi + 0.5)|) profile.

Shapes: coordinates (P, 3) float32; settings (P,) float32 or floats;
returns Fac (P,) float32 (the Color output is (Fac, Fac, Fac)).
"""

from __future__ import annotations

import numpy as np

from . import noise as _noise

_F = np.float32
M_PI_2_F = _F(np.pi / 2)      # Cycles' M_PI_2_F
M_2PI_F = _F(2 * np.pi)       # M_2PI_F
BANDS, RINGS = "BANDS", "RINGS"
BAND_AXES = {"X": 0, "Y": 1, "Z": 2}
RING_AXES = {"X": 0, "Y": 1, "Z": 2}          # the axis left out of |p|; SPHERICAL keeps all three


def _col(x):
    return x[:, None] if isinstance(x, np.ndarray) and x.ndim == 1 else x


def tex_wave(vector, scale, distortion, detail, detail_scale, detail_roughness, phase, wave_type=BANDS,
             bands_direction="X", rings_direction="X", profile="SIN"):
    """svm_node_tex_wave: svm_wave at vector * scale, (P,) float32."""
    p = np.asarray(vector, _F) * _col(np.asarray(scale, _F) if np.ndim(scale) else _F(scale))
    p = (p + _F(0.000001)) * _F(0.999999)                # p = (p + 1e-6) 0.999999 (unit coordinates' precision)
    if wave_type == BANDS:
        if bands_direction in BAND_AXES:
            n = p[:, BAND_AXES[bands_direction]] * _F(20.0)          # n = 20 p_k
        else:
            n = (p[:, 0] + p[:, 1] + p[:, 2]) * _F(10.0)             # DIAGONAL: n = 10 (x + y + z)
    else:
        rp = p.copy()
        if rings_direction in RING_AXES:
            rp[:, RING_AXES[rings_direction]] = 0.0                  # rp *= (0, 1, 1) etc.
        n = np.sqrt(rp[:, 0] * rp[:, 0] + rp[:, 1] * rp[:, 1] + rp[:, 2] * rp[:, 2]) * _F(20.0)   # 20 |rp|
    n = n + np.asarray(phase, _F)
    distortion = np.asarray(distortion, _F)
    if np.any(distortion != 0):
        detail = np.asarray(detail, _F) if np.ndim(detail) else _F(detail)
        rough = np.asarray(detail_roughness, _F) if np.ndim(detail_roughness) else _F(detail_roughness)
        ds = np.asarray(detail_scale, _F) if np.ndim(detail_scale) else _F(detail_scale)
        fbm = np.empty(len(p), _F)
        for s in range(0, len(p), _noise.BLOCK):
            rows = slice(s, s + _noise.BLOCK)
            part = lambda x: x[rows] if isinstance(x, np.ndarray) and x.ndim else x   # noqa: E731
            fbm[rows] = _noise.fbm(p[rows] * _col(part(ds)), part(detail), part(rough), _F(2.0), True)
        n = np.where(distortion != 0, n + distortion * (fbm * _F(2.0) - _F(1.0)), n)   # n += d (2 fbm - 1)
    if profile == "SIN":
        return (_F(0.5) + _F(0.5) * np.sin(n - M_PI_2_F)).astype(_F)
    n = n / M_2PI_F
    if profile == "SAW":
        return (n - np.floor(n)).astype(_F)
    return (np.abs(n - np.floor(n + _F(0.5))) * _F(2.0)).astype(_F)   # TRI
