"""The Sky Texture's Preetham model (Preetham, Shirley & Smits 1999, "A
Practical Analytic Model for Daylight") as Cycles 5.0 evaluates it: the
constants of scene/shader_nodes.cpp sky_texture_precompute_preetham and the
radiance of kernel/svm/sky.h sky_radiance_preetham, in float32.

Constants (sun direction s, turbidity T; theta_s = acos(s.z), phi_s =
atan2(s.x, s.y), sky_spherical_coordinates): the zenith luminance
Y_z = 0.06 ((4.0453 T - 4.9710) tan(chi) - 0.2155 T + 2.4192), chi =
(4/9 - T/120)(pi - 2 theta_s); the zenith chromaticities x_z, y_z cubic in
theta_s and quadratic in T; the Perez coefficients A..E of Y, x, y linear
in T; each zenith value divided by F(0, theta_s), the Perez function

    F(theta, gamma) = (1 + A e^(B / cos theta)) (1 + C e^(D gamma) + E cos^2 gamma).

Radiance of a direction d (not normalised: svm_node_tex_sky reads the
Vector as it is): theta = acos(d.z) (safe_acosf), phi = atan2(d.x, d.y),
gamma the angle to the sun (sky_angle_between: acos(sin theta sin
theta_s cos(phi_s - phi) + cos theta cos theta_s)), theta clamped to
pi/2 - 0.001; (x, y, Y) = (x_z F_x, y_z F_y, Y_z F_Y), XYZ = xyY_to_xyz,
RGB = max(M XYZ, 0) with M Blender's XYZ -> Rec.709 (wavelength.py: one
home). The other sky types (Hosek / Wilkie, Single and Multiple
Scattering) need Cycles' precomputed tables: not here (the add-on bakes
them).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .wavelength import XYZ_TO_REC709

_F32 = np.float32


@dataclasses.dataclass(frozen=True)
class PreethamSky:
    """theta, phi: the sun's spherical coordinates; zenith (3,) Y_z, x_z,
    y_z over F(0, theta_s); perez (3, 5) A..E of Y, x, y (float32)."""
    theta: float
    phi: float
    zenith: np.ndarray
    perez: np.ndarray


def perez(lam: np.ndarray, theta: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """(P,) the Perez function of one channel's A..E ``lam`` (5,)."""
    with np.errstate(over="ignore", divide="ignore"):
        cg = np.cos(gamma)
        return ((_F32(1) + lam[0] * np.exp(lam[1] / np.cos(theta)))                # 1 + A e^(B / cos theta)
                * (_F32(1) + lam[2] * np.exp(lam[3] * gamma) + lam[4] * cg * cg))  # 1 + C e^(D g) + E cos^2 g


def preetham_sky(sun_direction, turbidity: float) -> PreethamSky:
    """The constants of sky_texture_precompute_preetham."""
    s = np.asarray(sun_direction, np.float32)
    theta = _F32(np.arccos(np.clip(s[2], -1, 1)))
    phi = _F32(np.arctan2(s[0], s[1]))
    t = _F32(turbidity)
    t2, th2 = t * t, theta * theta
    th3 = th2 * theta
    chi = (_F32(4.0 / 9.0) - t / _F32(120.0)) * (_F32(np.pi) - _F32(2) * theta)
    big_y = ((_F32(4.0453) * t - _F32(4.9710)) * np.tan(chi) - _F32(0.2155) * t + _F32(2.4192)) * _F32(0.06)
    x = ((_F32(0.00166) * th3 - _F32(0.00375) * th2 + _F32(0.00209) * theta) * t2
         + (_F32(-0.02903) * th3 + _F32(0.06377) * th2 - _F32(0.03202) * theta + _F32(0.00394)) * t
         + (_F32(0.11693) * th3 - _F32(0.21196) * th2 + _F32(0.06052) * theta + _F32(0.25886)))
    y = ((_F32(0.00275) * th3 - _F32(0.00610) * th2 + _F32(0.00317) * theta) * t2
         + (_F32(-0.04214) * th3 + _F32(0.08970) * th2 - _F32(0.04153) * theta + _F32(0.00516)) * t
         + (_F32(0.15346) * th3 - _F32(0.26756) * th2 + _F32(0.06670) * theta + _F32(0.26688)))
    slope = np.array([[0.1787, -0.3554, -0.0227, 0.1206, -0.0670],
                      [-0.0193, -0.0665, -0.0004, -0.0641, -0.0033],
                      [-0.0167, -0.0950, -0.0079, -0.0441, -0.0109]], np.float32)
    offset = np.array([[-1.4630, 0.4275, 5.3251, -2.5771, 0.3703],
                       [-0.2592, 0.0008, 0.2125, -0.8989, 0.0452],
                       [-0.2608, 0.0092, 0.2102, -1.6537, 0.0529]], np.float32)
    coeffs = (slope * t + offset).astype(np.float32)                           # A..E = a T + b
    zero, th = np.zeros(1, np.float32), np.full(1, theta, np.float32)
    zenith = np.array([big_y, x, y], np.float32) / np.array(
        [perez(coeffs[c], zero, th)[0] for c in range(3)], np.float32)         # / F(0, theta_s)
    return PreethamSky(float(theta), float(phi), zenith.astype(np.float32), coeffs)


def xyy_to_xyz(x: np.ndarray, y: np.ndarray, big_y: np.ndarray) -> np.ndarray:
    """(P,3) Cycles' xyY_to_xyz: X = x / y Y, Z = (1 - x - y) / y Y (0 where y or Y is 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        big_x = np.where(y != 0, x / y * big_y, _F32(0))
        big_z = np.where((y != 0) & (big_y != 0), (_F32(1) - x - y) / y * big_y, _F32(0))
    return np.stack([big_x, big_y, big_z], axis=1).astype(np.float32)


def sky_radiance_preetham(sky: PreethamSky, direction: np.ndarray) -> np.ndarray:
    """(P,3) float32 linear Rec.709 radiance of (P,3) directions."""
    d = np.asarray(direction, np.float32)
    theta = np.arccos(np.clip(d[:, 2], -1, 1)).astype(np.float32)               # safe_acosf(d.z)
    phi = np.arctan2(d[:, 0], d[:, 1]).astype(np.float32)                      # -atan2(y, x) + pi/2
    ts, ps = _F32(sky.theta), _F32(sky.phi)
    cospsi = np.sin(theta) * np.sin(ts) * np.cos(ps - phi) + np.cos(theta) * np.cos(ts)
    gamma = np.arccos(np.clip(cospsi, -1, 1)).astype(np.float32)               # the angle to the sun
    theta = np.minimum(theta, _F32(np.pi / 2 - 0.001))                         # clamped to the horizon
    big_y = sky.zenith[0] * perez(sky.perez[0], theta, gamma)
    x = sky.zenith[1] * perez(sky.perez[1], theta, gamma)
    y = sky.zenith[2] * perez(sky.perez[2], theta, gamma)
    rgb = xyy_to_xyz(x, y, big_y) @ XYZ_TO_REC709.T                            # M XYZ
    return np.maximum(rgb, 0).astype(np.float32)
