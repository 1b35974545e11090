"""A sky's sun disc as its own light: a fine patch of the disc's radiance
about the sun, looked up by escaping rays and split into directional lights.

Cycles 5.0.1 does the same for its Sky Texture (scene/light.cpp, the
background light: with one sun disc in the world, ``use_sun_guiding``; the
importance map is evaluated with PATH_RAY_IMPORTANCE_BAKE, for which
kernel/svm/sky.h leaves the disc out, and the disc is sampled as a cone of
the sun's half angle, ``sun_weight``). A sub-texel disc tabulated at the
texel centres of the world's 1,024 x 512 map would carry a light that
depends on where the disc falls between them (docs/MATERIALS.md: -2.6% to
-4.2% of a sun-lit floor); the patch is P x P points over the disc.

The patch: a frame (3,3), rows e1, e2, s (s the unit direction towards the
sun, e1, e2 unit and orthogonal to it), and an extent w (tangent-plane half
width, > tan of the disc's half angle so the border texels lie outside the
disc). Texel (i, j) of a (P, P, 3) patch, row 0 at +e2, is the direction
``normalize(s + x_j e1 + y_i e2)`` with x_j = w (2 (j + 0.5) / P - 1),
y_i = w (1 - 2 (i + 0.5) / P) (``patch_directions``). Its value is the
disc's radiance there: the world with the disc minus the world without it,
both evaluated by Cycles (addon/bake_world.py), so limb darkening
(1 - 0.6 (1 - sqrt(1 - (gamma / half)^2))), the sun's colour gradient
across the disc and the Earth's horizon are Cycles' own.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .shading import LUMINANCE64

# points per side of the patch: 64 over 1.15 disc diameters (0.0098 deg
# texels for the default 0.545 deg disc)
PATCH_SIZE = 64
# the patch's half width over tan of the disc's half angle
PATCH_MARGIN = 1.15
# texels per side of one directional light (8 x 8 blocks: ~52 lights over
# the disc)
LIGHT_BLOCK = 8


@dataclasses.dataclass(frozen=True)
class SunPatch:
    """radiance (P,P,3) float32 W/(sr m^2) of the disc alone; frame (3,3)
    float64 rows e1, e2, s; extent w (tangent-plane half width); half the
    disc's half angle (rad)."""
    radiance: np.ndarray
    frame: np.ndarray
    extent: float
    half: float


def sun_frame(direction) -> np.ndarray:
    """(3,3) rows e1, e2, s: s = the unit ``direction``, e1 horizontal
    (z x s, or x for a sun at the zenith), e2 = s x e1 (upwards)."""
    s = np.asarray(direction, np.float64)
    s = s / np.linalg.norm(s)
    e1 = np.cross([0.0, 0.0, 1.0], s)
    if np.linalg.norm(e1) < 1e-9:
        e1 = np.array([1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(s, e1)
    return np.stack([e1, e2, s])


def patch_extent(half_angle: float) -> float:
    """The patch's half width w = PATCH_MARGIN tan(half angle)."""
    return PATCH_MARGIN * float(np.tan(half_angle))


def patch_coordinates(size: int, extent: float, rows=None, cols=None):
    """(y (R,), x (C,)) tangent-plane coordinates of the texel centres of
    rows/cols (default 0..size-1; -1 and size allowed: one ring beyond)."""
    rows = np.arange(size) if rows is None else np.asarray(rows)
    cols = np.arange(size) if cols is None else np.asarray(cols)
    x = extent * (2.0 * (cols + 0.5) / size - 1.0)
    y = extent * (1.0 - 2.0 * (rows + 0.5) / size)
    return y, x


def patch_directions(frame, extent: float, size: int, ring: int = 0) -> np.ndarray:
    """(size + 2 ring, size + 2 ring, 3) float64 unit directions of the texel
    centres, row 0 at +e2 (``ring`` extra texels beyond every border)."""
    idx = np.arange(-ring, size + ring)
    y, x = patch_coordinates(size, extent, idx, idx)
    f = np.asarray(frame, np.float64)
    d = f[2][None, None, :] + x[None, :, None] * f[0][None, None, :] + y[:, None, None] * f[1][None, None, :]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def patch_solid_angles(size: int, extent: float) -> np.ndarray:
    """(P,P) sr of each texel: dA / (1 + x^2 + y^2)^(3/2) (a unit-distance
    plane's area element seen from the origin), dA = (2 w / P)^2."""
    y, x = patch_coordinates(size, extent)
    da = (2.0 * extent / size) ** 2
    return da / (1.0 + x[None, :] ** 2 + y[:, None] ** 2) ** 1.5


# Cycles' limb darkening coefficient (kernel/svm/sky.h)
LIMB_DARKENING = 0.6


def limb_darkening(direction, frame, half: float) -> np.ndarray:
    """(...,) sky.h's 1 - 0.6 (1 - sqrt(1 - (gamma / half)^2)) of unit
    directions (..., 3), gamma the angle to frame[2] (clamped at the rim)."""
    d = np.asarray(direction, np.float64)
    s = np.asarray(frame, np.float64)[2]
    gamma = np.arctan2(np.linalg.norm(np.cross(d, s), axis=-1), d @ s)     # precise_angle
    r2 = np.minimum((gamma / half) ** 2, 1.0)
    return 1.0 - LIMB_DARKENING * (1.0 - np.sqrt(1.0 - r2))


def patch_radiance(patch: SunPatch, direction) -> np.ndarray:
    """(R,3) float64 the disc's radiance along unit ``direction`` (R,3): 0
    outside the disc (angle(d, s) >= half, sky.h's sun_dir_angle <
    half_angular); inside it the disc's colour without its limb darkening
    (the texels over limb_darkening at their centres: smooth, sky.h's
    interp(pixel_bottom, pixel_top, y) x sun_intensity) interpolated
    bilinearly between the texel centres in the disc (weights
    renormalised), times the limb darkening of the direction itself: the
    rim stays a step (from 0.4 of the centre to 0) and the darkening's
    steep sqrt next to it is Cycles' own, not a texel's blur."""
    d = np.asarray(direction, np.float64)
    out = np.zeros((d.shape[0], 3))
    f = patch.frame
    ds = d @ f[2]
    size = patch.radiance.shape[0]
    w = float(patch.extent)
    # angle(d, s) < half  <=>  |d x s| < tan(half) (d.s), d.s > 0
    cross = np.linalg.norm(np.cross(d, f[2]), axis=1)
    inside = np.flatnonzero((ds > 0) & (cross < np.tan(patch.half) * ds))
    if inside.size == 0:
        return out
    x = (d[inside] @ f[0]) / ds[inside]                # tangent plane: x = d.e1 / d.s
    y = (d[inside] @ f[1]) / ds[inside]
    # texel coordinates of the centres: j + 0.5 = (x / w + 1) P / 2
    cj = np.clip((x / w + 1.0) * 0.5 * size - 0.5, -0.5, size - 0.5)
    ci = np.clip((1.0 - y / w) * 0.5 * size - 0.5, -0.5, size - 0.5)
    j0, i0 = np.floor(cj).astype(np.int64), np.floor(ci).astype(np.int64)
    fx, fy = cj - j0, ci - i0
    # the colour without the darkening, zero beyond the border (padded)
    texel_limb = limb_darkening(patch_directions(f, w, size), f, patch.half)
    pad = np.zeros((size + 2, size + 2, 3))
    pad[1:-1, 1:-1] = patch.radiance / texel_limb[..., None]
    lit = pad.max(-1) > 0
    j0, i0 = j0 + 1, i0 + 1
    total = np.zeros((inside.size, 3))
    weight = np.zeros(inside.size)
    for di, dj, wk in ((0, 0, (1 - fy) * (1 - fx)), (0, 1, (1 - fy) * fx), (1, 0, fy * (1 - fx)), (1, 1, fy * fx)):
        k = wk * lit[i0 + di, j0 + dj]                 # (the four corners: not a loop over points)
        total += k[:, None] * pad[i0 + di, j0 + dj]
        weight += k
    ok = weight > 0
    limb = limb_darkening(d[inside[ok]], f, patch.half)
    out[inside[ok]] = total[ok] / weight[ok, None] * limb[:, None]
    return out


def patch_power(patch: SunPatch) -> np.ndarray:
    """(3,) W/m^2 the disc's irradiance on a plane facing the sun:
    sum L_ij omega_ij (the disc is < 1 deg: cos ~ 1 over it)."""
    omega = patch_solid_angles(patch.radiance.shape[0], patch.extent)
    return np.einsum("ijc,ij->c", patch.radiance.astype(np.float64), omega)


def patch_lights(patch: SunPatch, block: int = LIGHT_BLOCK, scale=None):
    """The disc as directional lights, one per block x block texels that
    carry light: (direction (N,3) unit towards the light, irradiance (N,3)
    W/m^2 = sum L omega of the block, solid angle (N,) sr of its lit texels),
    float32. The direction is the block's luminance-weighted mean
    direction; ``scale`` (3,) multiplies the radiance."""
    rad = np.maximum(np.asarray(patch.radiance, np.float64), 0.0)
    if scale is not None:
        rad = rad * np.asarray(scale, np.float64)
    size = rad.shape[0]
    omega = patch_solid_angles(size, patch.extent)
    dirs = patch_directions(patch.frame, patch.extent, size)
    nb = -(-size // block)
    pad = nb * block
    def blocks(a):                                      # (P,P,...) -> (nb, nb, block*block, ...)
        full = np.zeros((pad, pad) + a.shape[2:])
        full[:size, :size] = a
        return full.reshape(nb, block, nb, block, *a.shape[2:]).swapaxes(1, 2).reshape(
            nb * nb, block * block, *a.shape[2:])
    e = rad * omega[..., None]                          # L omega per texel
    eb = blocks(e)                                      # (B, k, 3)
    weight = blocks((e @ LUMINANCE64)[..., None])[..., 0]      # (B, k) luminance of L omega
    lit = blocks((rad.max(-1) > 0).astype(np.float64)[..., None])[..., 0]
    irradiance = eb.sum(1)
    keep = np.flatnonzero(weight.sum(1) > 0)
    if keep.size == 0:
        return (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros(0, np.float32))
    db = blocks(dirs)[keep]                             # (N, k, 3)
    direction = np.einsum("nk,nkc->nc", weight[keep], db)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    solid_angle = (blocks(omega[..., None])[keep, :, 0] * lit[keep]).sum(1)
    return (np.ascontiguousarray(direction, np.float32), np.ascontiguousarray(irradiance[keep], np.float32),
            np.ascontiguousarray(solid_angle, np.float32))


def scene_patch(scene) -> SunPatch | None:
    """The Scene's sun patch (Scene.world_sun_*), or None."""
    radiance = getattr(scene, "world_sun_patch", None)
    if radiance is None:
        return None
    return SunPatch(radiance, np.asarray(scene.world_sun_frame, np.float64), float(scene.world_sun_extent),
                    float(scene.world_sun_half))
