"""Wavelength to colour as Cycles 5.0's Wavelength node (kernel/svm/
wavelength.h, adapted there from Open Shading Language): the CIE 1931 2
degree colour matching functions at 5 nm from 380 to 780 nm (81 rows,
rounded to 4 decimals as OSL's table), interpolated linearly, taken to the
scene-linear Rec.709 of Blender's colour management, scaled by 1 / 2.52
and clamped at 0.

The table is CIE 015:2004's 1931 standard observer (the values as
distributed by colour-science 0.4.7, colorimetry/datasets/cmfs.py), sampled
every 5 nm. XYZ to RGB: Cycles' xyz_to_rgb (scene/shader.cpp
init_xyz_transforms) is the OCIO config's aces_interchange to scene_linear
times the inverse of ACES AP0 to XYZ D65 (Bradford), i.e. Blender's
config's "Linear Rec.709" from "Linear CIE-XYZ D65" matrix (datafiles/
colormanagement/config.ocio), to its 6 printed digits.
"""

from __future__ import annotations

import numpy as np

# (81, 3) x-bar, y-bar, z-bar at 380, 385, ..., 780 nm
CIE_1931 = np.array([
    (0.0014, 0.0000, 0.0065), (0.0022, 0.0001, 0.0105), (0.0042, 0.0001, 0.0201),
    (0.0076, 0.0002, 0.0362), (0.0143, 0.0004, 0.0679), (0.0232, 0.0006, 0.1102),
    (0.0435, 0.0012, 0.2074), (0.0776, 0.0022, 0.3713), (0.1344, 0.0040, 0.6456),
    (0.2148, 0.0073, 1.0391), (0.2839, 0.0116, 1.3856), (0.3285, 0.0168, 1.6230),
    (0.3483, 0.0230, 1.7471), (0.3481, 0.0298, 1.7826), (0.3362, 0.0380, 1.7721),
    (0.3187, 0.0480, 1.7441), (0.2908, 0.0600, 1.6692), (0.2511, 0.0739, 1.5281),
    (0.1954, 0.0910, 1.2876), (0.1421, 0.1126, 1.0419), (0.0956, 0.1390, 0.8130),
    (0.0580, 0.1693, 0.6162), (0.0320, 0.2080, 0.4652), (0.0147, 0.2586, 0.3533),
    (0.0049, 0.3230, 0.2720), (0.0024, 0.4073, 0.2123), (0.0093, 0.5030, 0.1582),
    (0.0291, 0.6082, 0.1117), (0.0633, 0.7100, 0.0782), (0.1096, 0.7932, 0.0573),
    (0.1655, 0.8620, 0.0422), (0.2257, 0.9149, 0.0298), (0.2904, 0.9540, 0.0203),
    (0.3597, 0.9803, 0.0134), (0.4334, 0.9950, 0.0087), (0.5121, 1.0000, 0.0057),
    (0.5945, 0.9950, 0.0039), (0.6784, 0.9786, 0.0027), (0.7621, 0.9520, 0.0021),
    (0.8425, 0.9154, 0.0018), (0.9163, 0.8700, 0.0017), (0.9786, 0.8163, 0.0014),
    (1.0263, 0.7570, 0.0011), (1.0567, 0.6949, 0.0010), (1.0622, 0.6310, 0.0008),
    (1.0456, 0.5668, 0.0006), (1.0026, 0.5030, 0.0003), (0.9384, 0.4412, 0.0002),
    (0.8544, 0.3810, 0.0002), (0.7514, 0.3210, 0.0001), (0.6424, 0.2650, 0.0000),
    (0.5419, 0.2170, 0.0000), (0.4479, 0.1750, 0.0000), (0.3608, 0.1382, 0.0000),
    (0.2835, 0.1070, 0.0000), (0.2187, 0.0816, 0.0000), (0.1649, 0.0610, 0.0000),
    (0.1212, 0.0446, 0.0000), (0.0874, 0.0320, 0.0000), (0.0636, 0.0232, 0.0000),
    (0.0468, 0.0170, 0.0000), (0.0329, 0.0119, 0.0000), (0.0227, 0.0082, 0.0000),
    (0.0158, 0.0057, 0.0000), (0.0114, 0.0041, 0.0000), (0.0081, 0.0029, 0.0000),
    (0.0058, 0.0021, 0.0000), (0.0041, 0.0015, 0.0000), (0.0029, 0.0010, 0.0000),
    (0.0020, 0.0007, 0.0000), (0.0014, 0.0005, 0.0000), (0.0010, 0.0004, 0.0000),
    (0.0007, 0.0002, 0.0000), (0.0005, 0.0002, 0.0000), (0.0003, 0.0001, 0.0000),
    (0.0002, 0.0001, 0.0000), (0.0002, 0.0001, 0.0000), (0.0001, 0.0000, 0.0000),
    (0.0001, 0.0000, 0.0000), (0.0001, 0.0000, 0.0000), (0.0000, 0.0000, 0.0000),
], np.float32)

# Blender 5.0's config.ocio: Linear CIE-XYZ D65 -> Linear Rec.709
XYZ_TO_REC709 = np.array([[3.2409699, -1.5373832, -0.4986108],
                          [-0.9692436, 1.8759675, 0.0415551],
                          [0.0556301, -0.2039770, 1.0569715]], np.float32)
# Cycles' "empirical scale from lg to make all comps <= 1"
SCALE = np.float32(1.0 / 2.52)


def wavelength_rgb(wavelength_nm) -> np.ndarray:
    """(P,3) float32 the colour of wavelengths (P,) in nm: with ii =
    (lambda - 380) / 5 and i = trunc(ii) (C's float-to-int: toward zero,
    so 375 < lambda < 380 extrapolates row 0 to 1 as Cycles does), XYZ =
    lerp(row i, row i + 1, ii - i) for 0 <= i < 80, else 0; RGB =
    max(M XYZ / 2.52, 0)."""
    lam = np.asarray(wavelength_nm, np.float32).reshape(-1)
    ii = (lam - np.float32(380.0)) * np.float32(1.0 / 5.0)             # scaled 0..80
    i = np.trunc(np.nan_to_num(ii, nan=-1.0, posinf=1e6, neginf=-1e6)).astype(np.int64)
    inside = (i >= 0) & (i < 80)
    j = np.clip(i, 0, 79)
    t = (ii - j.astype(np.float32))[:, None]
    xyz = CIE_1931[j] * (1 - t) + CIE_1931[j + 1] * t                  # interp(c_i, c_i+1, t)
    xyz = np.where(inside[:, None], xyz, np.float32(0))
    rgb = xyz @ XYZ_TO_REC709.T * SCALE
    return np.maximum(rgb, 0).astype(np.float32)
