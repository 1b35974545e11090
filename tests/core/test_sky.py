"""The Sky Texture's Preetham model (lightcuts_core.sky, Cycles'
sky_radiance_preetham): at the zenith the Perez functions cancel, so the
colour is the zenith luminance and chromaticity of Preetham, Shirley &
Smits 1999 (their appendix, written out here in float64: Y_z in kcd/m^2
times Cycles' 0.06); the sun's own direction is the brightest of the sky
above the horizon. (Against Cycles: the converter scene ``sky_texture``.)"""

import math

import numpy as np
import pytest

from lightcuts_core.sky import preetham_sky, sky_radiance_preetham
from lightcuts_core.wavelength import XYZ_TO_REC709


def _zenith(theta, t):
    chi = (4 / 9 - t / 120) * (math.pi - 2 * theta)
    big_y = 0.06 * ((4.0453 * t - 4.9710) * math.tan(chi) - 0.2155 * t + 2.4192)
    th = np.array([theta ** 3, theta ** 2, theta, 1.0])
    mx = np.array([[0.00166, -0.00375, 0.00209, 0], [-0.02903, 0.06377, -0.03202, 0.00394],
                   [0.11693, -0.21196, 0.06052, 0.25886]])
    my = np.array([[0.00275, -0.00610, 0.00317, 0], [-0.04214, 0.08970, -0.04153, 0.00516],
                   [0.15346, -0.26756, 0.06670, 0.26688]])
    tt = np.array([t * t, t, 1.0])
    return big_y, tt @ mx @ th, tt @ my @ th


@pytest.mark.parametrize("sun, turbidity", [((0.3, 0.5, 0.8124038), 2.2), ((-0.6, 0.7, 0.3872983), 5.0)])
def test_zenith_is_preethams(sun, turbidity):
    sky = preetham_sky(sun, turbidity)
    rgb = sky_radiance_preetham(sky, np.array([[0.0, 0.0, 1.0]], np.float32))[0].astype(np.float64)
    xyz = np.linalg.solve(XYZ_TO_REC709.astype(np.float64), rgb)
    big_y, x, y = _zenith(math.acos(sun[2]), turbidity)
    np.testing.assert_allclose(xyz[1], big_y, rtol=2e-5)
    np.testing.assert_allclose(xyz[0] / xyz.sum(), x, rtol=2e-5)
    np.testing.assert_allclose(xyz[1] / xyz.sum(), y, rtol=2e-5)


def test_sun_direction_is_the_brightest():
    sun = np.array([0.3, 0.5, 0.8124038])
    sky = preetham_sky(sun, 3.0)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(4000, 3))
    d[:, 2] = np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lum = sky_radiance_preetham(sky, np.vstack([sun[None], d]).astype(np.float32)) @ [0.2126, 0.7152, 0.0722]
    assert lum[0] >= lum[1:].max()
