"""Equirectangular environment map -> importance-sampled directional lights.

Blender's equirectangular convention (verified against Cycles 5.0.1 renders
of the background through a perspective camera, with an Environment Texture
of a (u, v)-encoding float image, Closest interpolation: every pixel of five
camera orientations matched; tests/data/env_check_convention.py):

    u = 0.5 - atan2(y, x) / (2 pi)          (+X at u = 0.5, +Y at u = 0.25)
    v = 0.5 + atan2(z, hypot(x, y)) / pi    (zenith at v = 1, nadir at v = 0)

for a unit direction (x, y, z) in the map's space (Z up). ``image`` arrays
here follow the core's convention: row 0 at the **top** (v = 1), column 0 at
u = 0; the add-on flips Blender's bottom-up ``image.pixels``.

Pixel (r, c) of an (H, W) map covers the azimuth band
phi in [pi - 2 pi (c+1)/W, pi - 2 pi c/W] and the cos-polar band
z in [cos(pi (r+1)/H), cos(pi r/H)], so its solid angle is exactly
``(2 pi / W) * (cos(pi r/H) - cos(pi (r+1)/H))`` (``pixel_solid_angles``).
Its light direction is the pixel's centre in (phi, z): the azimuth midpoint
and the z midpoint (the solid-angle centroid in z, which makes the
cosine-weighted irradiance on a horizontal plane of a constant row exact).

Sampling (``envmap_to_directional``): pixels are drawn with probability
p = power / total, power = luminance(L) * solid angle (Rec. 709 luminance,
negative or non-finite values count as 0). The n uniforms are stratified
(``conversions.stratified_square``: n equal-area strata of the unit square,
about square) and mapped by the inverse CDF of the discrete 2D
distribution: v through the marginal CDF of the rows, u through the
conditional CDF of the columns of the chosen row (one ``searchsorted`` on the
flat row-major CDF). Each sample is a directional light of irradiance
``L * Omega / (n p)``; samples of the same pixel are merged into one light
carrying their sum. For any plane of normal N,
``sum_i E_i max(0, dot(N, d_i))`` is then an unbiased estimate (up to the
pixel-centre direction) of the plane's irradiance
``integral L(w) max(0, dot(N, w)) dw``. All of it vectorised.

Rotation: ``rotation`` is the (3,3) world-from-map matrix; light directions
are ``rotation @ d_map``. (For Blender's Mapping node the texture lookup
vector is ``R(euler XYZ) @ d_world`` for POINT / VECTOR / NORMAL and
``R^T @ d_world`` for TEXTURE, verified as above; world-from-map is the
transpose of that lookup matrix.)
"""

from __future__ import annotations

import math

import numpy as np

from .conversions import stratified_square
from .shading import LUMINANCE64



def _f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def _empty():
    return _f32(np.zeros((0, 3))), _f32(np.zeros((0, 3)))


def direction_to_uv(direction):
    """Blender's equirectangular (u, v) in [0, 1] of unit directions (..., 3)."""
    d = np.asarray(direction, np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    u = 0.5 - np.arctan2(y, x) / (2.0 * math.pi)
    v = 0.5 + np.arctan2(z, np.hypot(x, y)) / math.pi
    return u, v


def uv_to_direction(u, v):
    """Inverse of ``direction_to_uv``: unit directions (..., 3)."""
    u = np.asarray(u, np.float64)
    v = np.asarray(v, np.float64)
    phi = math.pi - 2.0 * math.pi * u
    elev = math.pi * (v - 0.5)
    c = np.cos(elev)
    return np.stack([c * np.cos(phi), c * np.sin(phi), np.sin(elev)], axis=-1)


def _row_z_bounds(height: int):
    """(z_top (H,), z_bottom (H,)) of the rows, row 0 at the top."""
    r = np.arange(height + 1, dtype=np.float64)
    z = np.cos(math.pi * r / height)
    z[0], z[-1] = 1.0, -1.0
    return z[:-1], z[1:]


def pixel_solid_angles(height: int, width: int):
    """Solid angle (sr) of each row's pixels, shape (H,) (the same for every
    column); they sum to 4 pi over the map."""
    z_top, z_bot = _row_z_bounds(int(height))
    return (2.0 * math.pi / int(width)) * (z_top - z_bot)


def pixel_directions(height: int, width: int):
    """Centre direction of every pixel, (H, W, 3) float64: azimuth midpoint,
    z midpoint."""
    z_top, z_bot = _row_z_bounds(int(height))
    z = 0.5 * (z_top + z_bot)
    phi = math.pi - 2.0 * math.pi * (np.arange(int(width)) + 0.5) / int(width)
    s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([s[:, None] * np.cos(phi)[None, :],
                     s[:, None] * np.sin(phi)[None, :],
                     np.broadcast_to(z[:, None], (z.size, phi.size))], axis=-1)


def _clean(image):
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"image: expected an (H, W, 3) array, got shape {img.shape}")
    img = np.asarray(img[..., :3], np.float64)
    return np.where(np.isfinite(img) & (img > 0), img, 0.0)


def envmap_mean(image, strength: float = 1.0):
    """Solid-angle weighted mean radiance (3,) float64 of an equirectangular
    map: the uniform sky of the same radiant power (what camera rays see in
    the core, which has only a uniform background)."""
    img = _clean(image)
    omega = pixel_solid_angles(*img.shape[:2])
    return float(strength) * np.einsum("hwc,h->c", img, omega) / (4.0 * math.pi)


def envmap_to_directional(image, n_samples, seed=0, rotation=None, strength=1.0):
    """An equirectangular environment map as importance-sampled directional
    lights: (direction (N,3), irradiance (N,3)) of ``envmap_lights`` (see there)."""
    direction, irradiance, _ = envmap_lights(image, n_samples, seed, rotation, strength)
    return direction, irradiance


def envmap_lights(image, n_samples, seed=0, rotation=None, strength=1.0):
    """An equirectangular environment map as importance-sampled directional lights.

    image (H, W, 3) linear radiance W/(sr m^2), Blender's equirectangular
    convention, row 0 at the top (see the module docstring); n_samples the
    number of samples (the returned light count is at most that: samples of
    one pixel are merged); seed for the jitter of the strata; rotation (3,3)
    world-from-map or None; strength multiplies the radiance.

    Returns direction (N,3) unit, pointing towards the sky, irradiance
    (N,3) W/m^2 on a surface facing it and the solid angle (N,) sr each light
    stands for, float32, N <= n_samples (0 for a black map or n_samples <= 0).
    The solid angle is the spacing of the samples about the light: a pixel
    expecting m = n p samples is met once every 1 / m draws of its pixel's
    Omega, so a light stands for Omega / min(m, 1) (the whole pixel when its
    samples merge, m >= 1); the glossy lobes it lights are widened by it
    (shading.widened_exponent), as a uniform sky's by 4 pi / n.
    """
    img = _clean(image)
    n = int(n_samples)
    strength = float(strength)
    if n <= 0 or not (strength > 0) or not math.isfinite(strength):
        return _empty() + (_f32(np.zeros(0)),)
    h, w = img.shape[:2]
    omega_row = pixel_solid_angles(h, w)                       # (H,)
    power = (img @ LUMINANCE64) * omega_row[:, None]             # (H, W) lum(L) * Omega
    flat_cdf = np.cumsum(power.ravel())                        # row-major CDF, float64
    total = float(flat_cdf[-1])
    if not (total > 0) or not math.isfinite(total):
        return _empty() + (_f32(np.zeros(0)),)
    row_end = flat_cdf[w - 1::w]                               # CDF at each row's last pixel
    row_begin = np.concatenate(([0.0], row_end[:-1]))

    # stratified uniforms: about square strata
    rows = int(min(max(round(math.sqrt(n)), 1), n))
    su, sv, _, _, _ = stratified_square(n, rows, np.random.default_rng(seed))

    # marginal: the row (first row whose CDF exceeds sv * total has power > 0)
    live_rows = np.nonzero(row_end > row_begin)[0]
    row = np.minimum(np.searchsorted(row_end, sv * total, side="right"), live_rows[-1])
    # conditional: the column inside that row, on the same flat CDF
    t = row_begin[row] + su * (row_end[row] - row_begin[row])
    idx = np.searchsorted(flat_cdf, t, side="right")
    cols = np.arange(w)
    last = np.where(power > 0, cols[None, :], -1).max(axis=1)  # last lit column per row
    first = np.where(power > 0, cols[None, :], w).min(axis=1)
    idx = np.clip(idx, row * w + first[row], row * w + last[row])

    pix, count = np.unique(idx, return_counts=True)
    r, c = np.divmod(pix, w)
    lum = power.ravel()[pix] / omega_row[r]                    # luminance of the pixel
    # E = L * Omega / (n p) per sample, p = lum * Omega / total
    irradiance = img[r, c] * (strength * total / n * count / lum)[:, None]
    z_top, z_bot = _row_z_bounds(h)
    z = 0.5 * (z_top[r] + z_bot[r])
    phi = math.pi - 2.0 * math.pi * (c + 0.5) / w
    s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    direction = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    if rotation is not None:
        rot = np.asarray(rotation, np.float64).reshape(3, 3)
        direction = direction @ rot.T
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    expected = n * power.ravel()[pix] / total                  # m = n p of each light's pixel
    solid_angle = omega_row[r] / np.minimum(expected, 1.0)     # Omega / min(m, 1)
    return _f32(direction), _f32(irradiance), _f32(solid_angle)


# The maps of the last scenes as textures (textures.ImageTexture), by the id
# of the Scene's world_env_image (checked by a weak reference): held here,
# not on the scene, which is pickled for worker processes.
_BACKGROUND_TEXTURES: dict = {}


# the bits of a ray's path flag that choose its map after a bounce
# (Scene.world_env_bounce_flags): REFLECT, TRANSMIT, GLOSSY, SINGULAR
# (path_state.py)
BOUNCE_KIND_BITS = (1 << 1) | (1 << 2) | (1 << 4) | (1 << 5)


def _map_texture(image):
    """textures.ImageTexture of an (H,W,3) map, cached by the array's id
    (checked by a weak reference)."""
    from .textures import ImageTexture
    import weakref
    tex = _BACKGROUND_TEXTURES.get(id(image))
    if tex is None or tex[0]() is not image:
        h, w = image.shape[:2]
        rgba = np.ones((h, w, 4), np.float32)
        rgba[..., :3] = image[::-1]                      # textures.py: row 0 at the bottom (v = 0)
        while len(_BACKGROUND_TEXTURES) >= 8:
            _BACKGROUND_TEXTURES.pop(next(iter(_BACKGROUND_TEXTURES)))
        tex = (weakref.ref(image), ImageTexture("world", rgba))
        _BACKGROUND_TEXTURES[id(image)] = tex
    return tex[1]


def background_radiance(scene, direction, flags=None) -> np.ndarray:
    """(R,3) float64 radiance of the world seen along R escaping rays
    (direction (R,3), world space): the scene's environment map
    (Scene.world_env_*) looked up as Cycles' Environment Texture does
    (svm_node_tex_environment: the map's (u, v) of lookup @ d,
    direction_to_uv; an unfiltered Linear or Closest lookup with texel
    centres at (i + 0.5) / W and REPEAT extension,
    EnvironmentTextureNode::image_params) times its scale, plus a sky's
    sun disc where it was taken out of the map (Scene.world_sun_*,
    sun_patch.patch_radiance), or Scene.world_color where the scene has no
    map. ``flags`` (R,) the rays' path flags (path_state.py): a ray after a
    bounce whose kind (flags & BOUNCE_KIND_BITS) has a map of its own
    (Scene.world_env_bounce_*: a graph that reads Light Path, tabulated
    under that ray kind's path state) sees that map."""
    n = direction.shape[0]
    image = getattr(scene, "world_env_image", None)
    if image is None or n == 0:
        return np.broadcast_to(np.asarray(scene.world_color, np.float64), (n, 3))
    from .textures import lookup
    d = direction.astype(np.float64) @ np.asarray(scene.world_env_lookup, np.float64).T
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-30)
    u, v = direction_to_uv(d)
    uv = np.stack([u, v], 1)
    mode = "Closest" if int(scene.world_env_closest) else "Linear"
    # which map each ray sees: -1 the camera map, k world_env_bounce_images[k]
    which = np.full(n, -1, np.int64)
    bounce = getattr(scene, "world_env_bounce_images", None)
    if bounce is not None and flags is not None:
        kind = np.asarray(flags, np.int64) & BOUNCE_KIND_BITS
        for k, pattern in enumerate(np.asarray(scene.world_env_bounce_flags, np.int64)):   # (K maps, K <= 4)
            which[kind == pattern] = k
    rgb = np.empty((n, 3), np.float64)
    for k in np.unique(which):
        rows = np.flatnonzero(which == k)
        tex = _map_texture(image if k < 0 else bounce[k])
        rgb[rows] = lookup(tex, uv[rows], None, mode, "REPEAT")[:, :3]
    seen = rgb * np.asarray(scene.world_env_scale, np.float64)
    from .sun_patch import patch_radiance, scene_patch
    sun = scene_patch(scene)
    if sun is not None:
        # a sky's sun disc, taken out of the map (sun_patch.py): L = map + disc
        seen += patch_radiance(sun, direction)
    return seen
