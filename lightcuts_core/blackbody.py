"""The colour of a black body at temperature T (Blender's Blackbody node and
a light's Temperature).

``blackbody_rgb(kelvin)`` (K,) -> (K, 3) scene-linear Rec.709 (Blender's
default working space), of Rec.709 luminance 1 (the temperature sets the
hue only), clamped to >= 0: Cycles' own piecewise fit of Planck's law
(svm_math_blackbody_color_rec709 in kernel/svm/math_util.h, coefficients
kernel/tables.h), so the node matches Cycles exactly rather than to a few
percent. Per interval i of T (edges 965, 1167, 1449, 1902, 3315, 6365 K):

    R = r0 / T + r1 T + r2,   G = g0 / T + g1 T + g2,
    B = ((b0 T + b1) T + b2) T + b3;

T >= 12000 K and T < 800 K give Cycles' constants at those ends (its
"arbitrary lower limit, matching OSL"). The fit's primaries are Rec.709's
(Cycles' rec709_to_rgb is the identity in Blender's default colour space).
"""

from __future__ import annotations

import numpy as np

T_MIN, T_MAX = 800.0, 12000.0

_EDGES = np.array([965.0, 1167.0, 1449.0, 1902.0, 3315.0, 6365.0])   # interval i: T >= _EDGES[i - 1]

_R = np.array([[1.61919106e+03, -2.05010916e-03, 5.02995757e+00],
               [2.48845471e+03, -1.11330907e-03, 3.22621544e+00],
               [3.34143193e+03, -4.86551192e-04, 1.76486769e+00],
               [4.09461742e+03, -1.27446582e-04, 7.25731635e-01],
               [4.67028036e+03, 2.91258199e-05, 1.26703442e-01],
               [4.59509185e+03, 2.87495649e-05, 1.50345020e-01],
               [3.78717450e+03, 9.35907826e-06, 3.99075871e-01]], np.float32)
_G = np.array([[-4.88999748e+02, 6.04330754e-04, -7.55807526e-02],
               [-7.55994277e+02, 3.16730098e-04, 4.78306139e-01],
               [-1.02363977e+03, 1.20223470e-04, 9.36662319e-01],
               [-1.26571316e+03, 4.87340896e-06, 1.27054498e+00],
               [-1.42529332e+03, -4.01150431e-05, 1.43972784e+00],
               [-1.17554822e+03, -2.16378048e-05, 1.30408023e+00],
               [-5.00799571e+02, -4.59832026e-06, 1.09098763e+00]], np.float32)
_B = np.array([[5.96945309e-11, -4.85742887e-08, -9.70622247e-05, -4.07936148e-03],
               [2.40430366e-11, 5.55021075e-08, -1.98503712e-04, 2.89312858e-02],
               [-1.40949732e-11, 1.89878968e-07, -3.56632824e-04, 9.10767778e-02],
               [-3.61460868e-11, 2.84822009e-07, -4.93211319e-04, 1.56723440e-01],
               [-1.97075738e-11, 1.75359352e-07, -2.50542825e-04, -2.22783266e-02],
               [-1.61997957e-13, -1.64216008e-08, 3.86216271e-04, -7.38077418e-01],
               [6.72650283e-13, -2.73078809e-08, 4.24098264e-04, -7.52335691e-01]], np.float32)
_HOT = np.array([0.8262954810464208, 0.9945080501520986, 1.566307710274283])      # T >= 12000 K
_COLD = np.array([5.413294490189271, -0.20319390035873933, -0.0822535242887164])  # T < 800 K


def blackbody_rgb(kelvin) -> np.ndarray:
    """(K,) temperatures in kelvin -> (K, 3) linear Rec.709 colours of luminance 1
    (a scalar gives (3,))."""
    t = np.asarray(kelvin, np.float64)
    scalar = t.ndim == 0
    t = np.atleast_1d(t)
    i = np.searchsorted(_EDGES, t, side="right")             # the interval: T >= _EDGES[i - 1]
    r, g, b = _R[i].astype(np.float64), _G[i].astype(np.float64), _B[i].astype(np.float64)
    tc = np.clip(t, T_MIN, T_MAX)
    rgb = np.stack([r[:, 0] / tc + r[:, 1] * tc + r[:, 2],                 # r0 / T + r1 T + r2
                    g[:, 0] / tc + g[:, 1] * tc + g[:, 2],                 # g0 / T + g1 T + g2
                    ((b[:, 0] * tc + b[:, 1]) * tc + b[:, 2]) * tc + b[:, 3]], axis=1)   # ((b0 T + b1) T + b2) T + b3
    rgb = np.where((t >= T_MAX)[:, None], _HOT, np.where((t < T_MIN)[:, None], _COLD, rgb))
    rgb = np.maximum(rgb, 0.0)                                  # Cycles: max(colour, 0)
    return rgb[0] if scalar else rgb
