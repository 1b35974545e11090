"""The colour of a black body at temperature T (Blender's Blackbody node).

``blackbody_rgb(kelvin)`` (K,) -> (K, 3) linear Rec.709 (Blender's default
scene-linear space), normalised to Rec.709 luminance 1: the temperature
changes the hue only, as Cycles' Blackbody node and a light's Temperature do.
Computed from first principles rather than a fitted table: Planck's law

    B(lambda, T) = 2 h c^2 / lambda^5 / (exp(h c / (lambda k T)) - 1)

integrated against the CIE 1931 2-degree colour matching functions in the
analytic multi-lobe form of Wyman, Sloan and Shirley (2013), XYZ -> linear
Rec.709 (D65), divided by Y. Cycles clamps the result to >= 0 and treats
T < 800 K as 800 K and T > 12000 K as 12000 K; so does this. Against
Blender's own ``Light.temperature_color`` (tests/addon/test_light_nodes.py)
the difference is below 1% per channel over 3000-12000 K, 2% at 2000 K
(7% in the faint blue channel) and up to 6% in red below 1500 K, where the
analytic matching functions are least accurate (the luminance stays 1).
"""

from __future__ import annotations

import numpy as np

T_MIN, T_MAX = 800.0, 12000.0

_LAMBDA_NM = np.arange(360.0, 831.0, 1.0)          # (L,) the visible range, 1 nm steps

# Wyman, Sloan & Shirley 2013, "multi-lobe" fit: (weight, mu, sigma below, sigma above) per lobe
_X_LOBES = ((1.056, 599.8, 37.9, 31.0), (0.362, 442.0, 16.0, 26.7), (-0.065, 501.1, 20.4, 26.2))
_Y_LOBES = ((0.821, 568.8, 46.9, 40.5), (0.286, 530.9, 16.3, 31.1))
_Z_LOBES = ((1.217, 437.0, 11.8, 36.0), (0.681, 459.0, 26.0, 13.8))

# CIE XYZ -> linear Rec.709 / sRGB primaries, D65 white
XYZ_TO_REC709 = np.array([[3.2404542, -1.5371385, -0.4985314],
                          [-0.9692660, 1.8760108, 0.0415560],
                          [0.0556434, -0.2040259, 1.0572252]])


def _lobes(lobes, lam):
    out = np.zeros_like(lam)
    for w, mu, s_lo, s_hi in lobes:
        s = np.where(lam < mu, s_lo, s_hi)
        out += w * np.exp(-0.5 * ((lam - mu) / s) ** 2)      # g(x; mu, s1, s2)
    return out


_CMF = np.stack([_lobes(_X_LOBES, _LAMBDA_NM), _lobes(_Y_LOBES, _LAMBDA_NM),
                 _lobes(_Z_LOBES, _LAMBDA_NM)], axis=1)       # (L, 3) xbar, ybar, zbar


def blackbody_rgb(kelvin) -> np.ndarray:
    """(K,) temperatures in kelvin -> (K, 3) linear Rec.709 colours of luminance 1
    (a scalar gives (3,))."""
    t = np.clip(np.asarray(kelvin, np.float64), T_MIN, T_MAX)
    scalar = t.ndim == 0
    t = np.atleast_1d(t)
    lam = _LAMBDA_NM * 1e-9
    c2 = 1.4387769e-2                                         # h c / k, m K
    # Planck B(lambda, T) up to a constant factor: lambda^-5 / (exp(c2 / (lambda T)) - 1)
    spectrum = lam[None, :] ** -5 / np.expm1(c2 / (lam[None, :] * t[:, None]))   # (K, L)
    xyz = spectrum @ _CMF                                     # (K, 3)
    xyz = xyz / xyz[:, 1:2]                                   # Y = 1
    rgb = np.maximum(xyz @ XYZ_TO_REC709.T, 0.0)              # (K, 3), Cycles clamps at 0
    return rgb[0] if scalar else rgb
