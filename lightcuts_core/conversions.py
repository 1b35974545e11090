"""Pure-geometry light conversions: area light -> stratified oriented lights,
sun -> cone of directional lights, uniform sky -> directional lights.

Blender's unit conventions (watts -> radiance, strength -> irradiance) belong
to the add-on; these functions take radiance / irradiance already converted.
Everything is vectorised (no Python loop per sample).

Stratification: ``stratified_square(n, n_rows, rng)`` splits the unit square
into exactly ``n`` equal-area strata (``n_rows`` rows; the first ``n % n_rows``
rows hold one cell more than the others, and each row's height is
proportional to its cell count) and draws one jittered sample in each. All
maps below from the square to a surface or a set of directions are
area-preserving, so every stratum keeps the same measure (area / solid angle)
after mapping and equal weights per sample are unbiased.
"""

from __future__ import annotations

import functools
import math

import numpy as np

AREA_SHAPES = ("RECTANGLE", "SQUARE", "DISK", "ELLIPSE")


# --------------------------------------------------------------------------
# sampling helpers
# --------------------------------------------------------------------------
def _rows_for(n: int, cell_aspect: float) -> int:
    """Number of rows so that the cells of an ``n``-cell grid over a domain of
    width/height ratio ``cell_aspect`` are about square:
    cell width = aspect * rows / n, height = 1 / rows  ->  rows = sqrt(n / aspect)."""
    rows = int(round(math.sqrt(max(n, 1) / max(cell_aspect, 1e-12))))
    return int(min(max(rows, 1), max(n, 1)))


def stratified_square(n: int, n_rows: int, rng: np.random.Generator | None = None,
                      jitter: bool = True):
    """One sample in each of ``n`` equal-area strata of the unit square.

    Row r (r = 0..n_rows-1) holds c_r cells, c_r = n // n_rows + (r < n % n_rows);
    it spans v in [S_r/n, (S_r + c_r)/n) with S_r = c_0 + ... + c_{r-1}, and
    its cell k spans u in [k/c_r, (k+1)/c_r): area = (1/c_r) * (c_r/n) = 1/n.

    Returns (u (n,), v (n,)) float64 in [0,1), plus the stratum layout
    (row (n,) int, col (n,) int, count_in_row (n,) int). Without jitter the
    sample is the stratum centre.
    """
    n = int(n)
    if n <= 0:
        z = np.zeros(0)
        zi = np.zeros(0, np.int64)
        return z, z.copy(), zi, zi.copy(), zi.copy()
    n_rows = int(min(max(n_rows, 1), n))
    base, extra = divmod(n, n_rows)
    counts = np.full(n_rows, base, np.int64)
    counts[:extra] += 1
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))  # S_r
    idx = np.arange(n)
    row = np.repeat(np.arange(n_rows), counts)
    col = idx - starts[row]
    c = counts[row]
    if jitter:
        if rng is None:
            rng = np.random.default_rng(0)
        xi = rng.random((2, n))
    else:
        xi = np.full((2, n), 0.5)
    u = (col + xi[0]) / c                        # u = (k + xi1) / c_r
    v = (starts[row] + xi[1] * c) / n            # v = (S_r + xi2 c_r) / n
    return u, v, row, col, c


def concentric_disk(u: np.ndarray, v: np.ndarray):
    """Shirley-Chiu concentric map of [0,1)^2 onto the unit disk (area
    preserving, up to the factor pi/4). Returns (x (n,), y (n,))."""
    a = 2.0 * u - 1.0
    b = 2.0 * v - 1.0
    first = np.abs(a) > np.abs(b)
    # |a| > |b|: r = a, phi = pi/4 * b/a ;  else: r = b, phi = pi/2 - pi/4 * a/b
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(first, a, b)
        phi = np.where(first, (math.pi / 4) * b / a, (math.pi / 2) - (math.pi / 4) * a / b)
    centre = (a == 0) & (b == 0)
    r = np.where(centre, 0.0, r)
    phi = np.where(centre, 0.0, phi)
    return r * np.cos(phi), r * np.sin(phi)


def _unit(v, name):
    v = np.asarray(v, np.float64).reshape(3)
    length = float(np.linalg.norm(v))
    if not (length > 1e-12) or not math.isfinite(length):
        raise ValueError(f"{name}: must be a non-zero finite vector, got {v}")
    return v / length


def orthonormal_frame(axis: np.ndarray, hint: np.ndarray | None = None):
    """(t (3,), b (3,)) with (t, b, axis) a right-handed orthonormal frame;
    t is ``hint`` made orthogonal to ``axis`` (Gram-Schmidt) when given and not
    parallel to it."""
    axis = _unit(axis, "axis")
    if hint is not None:
        hint = np.asarray(hint, np.float64).reshape(3)
        t = hint - axis * float(hint @ axis)
        if np.linalg.norm(t) > 1e-9 * max(np.linalg.norm(hint), 1e-300):
            t = t / np.linalg.norm(t)
            return t, np.cross(axis, t)
    # Duff et al. 2017 branchless frame
    s = math.copysign(1.0, axis[2])
    a = -1.0 / (s + axis[2])
    bb = axis[0] * axis[1] * a
    t = np.array([1.0 + s * axis[0] * axis[0] * a, s * bb, -s * axis[0]])
    b = np.array([bb, s + axis[1] * axis[1] * a, -axis[1]])
    return t, b


def _f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


# --------------------------------------------------------------------------
# area light -> oriented lights
# --------------------------------------------------------------------------
def area_of_shape(shape: str, size_u: float, size_v: float) -> float:
    """Surface area (m^2) of a Blender area-light shape. SQUARE and DISK use
    ``size_u`` for both axes (Blender's ``size``); sizes are full extents
    (side lengths / diameters)."""
    shape = shape.upper()
    if shape in ("SQUARE", "DISK"):
        size_v = size_u
    if shape in ("RECTANGLE", "SQUARE"):
        return float(size_u) * float(size_v)
    if shape in ("DISK", "ELLIPSE"):
        return math.pi * float(size_u) * float(size_v) / 4.0
    raise ValueError(f"shape: expected one of {AREA_SHAPES}, got {shape!r}")


@functools.lru_cache(maxsize=256)
def _area_pattern(n: int, rows: int, square: bool, seed) -> tuple:
    """(x (n,), y (n,)) float64 read-only: the jittered stratified samples
    of an area light in its own frame (a square of side 1 centred at 0, or
    a disk of diameter 1); the same for every light of that count, layout
    and seed, so a moved light (the viewport) is only transformed again."""
    u, v, _, _, _ = stratified_square(n, rows, np.random.default_rng(seed))
    if square:
        x, y = u - 0.5, v - 0.5                       # in [-1/2, 1/2)^2
    else:
        x, y = concentric_disk(u, v)                  # unit disk
        x, y = 0.5 * x, 0.5 * y                       # disk of diameter 1
    x.setflags(write=False)
    y.setflags(write=False)
    return x, y


def area_light_to_oriented(center, normal, u_axis, size_u, size_v, shape, radiance_rgb,
                           n_samples, seed=0):
    """Stratified oriented (cosine) lights over a one-sided Lambertian emitter.

    center (3,), normal (3,) the emitting side, u_axis (3,) the direction of
    ``size_u`` (made orthogonal to the normal), size_u/size_v full extents in
    metres (SQUARE and DISK use size_u for both), shape one of
    RECTANGLE/SQUARE/DISK/ELLIPSE, radiance_rgb (3,) W/(sr m^2).

    Samples: an equal-area stratified unit square (``stratified_square``, rows
    along v, cells about square in metres), used directly for rectangles and
    through the concentric map for disks/ellipses: one jittered sample per
    stratum, every stratum the same area A/n.

    A Lambertian emitter of radiance L and area A has radiant intensity
    I(theta) = L A cos(theta) along its normal, so each of the n samples is an
    oriented light of intensity L A / n (summing to L A).

    Returns position (n,3), normal (n,3), intensity (n,3), all float32.
    """
    shape = str(shape).upper()
    if shape not in AREA_SHAPES:
        raise ValueError(f"shape: expected one of {AREA_SHAPES}, got {shape!r}")
    size_u = float(size_u)
    size_v = float(size_u if shape in ("SQUARE", "DISK") else size_v)
    if not (size_u > 0 and size_v > 0):
        raise ValueError(f"size: area light sizes must be positive, got {size_u} x {size_v}")
    n = int(n_samples)
    if n <= 0:
        return _f32(np.zeros((0, 3))), _f32(np.zeros((0, 3))), _f32(np.zeros((0, 3)))
    nrm = _unit(normal, "normal")
    t, b = orthonormal_frame(nrm, u_axis)
    centre = np.asarray(center, np.float64).reshape(3)
    radiance = np.asarray(radiance_rgb, np.float64).reshape(3)
    x, y = _area_pattern(n, _rows_for(n, size_u / size_v), shape in ("RECTANGLE", "SQUARE"), seed)
    # p = c + x su t + y sv b
    position = centre + (x * size_u)[:, None] * t + (y * size_v)[:, None] * b
    area = area_of_shape(shape, size_u, size_v)
    intensity = np.broadcast_to(radiance * (area / n), (n, 3))   # I_i = L A / n
    normals = np.broadcast_to(nrm, (n, 3))
    return _f32(position), _f32(normals), _f32(intensity)


# --------------------------------------------------------------------------
# directions
# --------------------------------------------------------------------------
def _cap_directions(axis, cos_max: float, n: int, rng):
    """n stratified directions uniformly distributed (in solid angle) over the
    spherical cap {w : dot(w, axis) >= cos_max}. A concentric-disk point
    (x, y), rho = x^2 + y^2 uniform in [0,1], maps area-preservingly to the cap
    by cos(theta) = 1 - rho (1 - cos_max), azimuth = atan2(y, x)."""
    u, v, _, _, _ = stratified_square(n, _rows_for(n, 1.0), rng)
    x, y = concentric_disk(u, v)
    rho = x * x + y * y
    cos_t = 1.0 - rho * (1.0 - cos_max)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    r = np.sqrt(rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = np.where(r > 0, x / np.where(r > 0, r, 1.0), 1.0)
        cy = np.where(r > 0, y / np.where(r > 0, r, 1.0), 0.0)
    t, b = orthonormal_frame(axis)
    d = (sin_t * cx)[:, None] * t + (sin_t * cy)[:, None] * b + cos_t[:, None] * axis
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def sun_to_directional(direction, angle, irradiance_rgb, n_samples, seed=0):
    """A sun disk of full angular diameter ``angle`` (radians) as a cone of
    directional lights.

    direction (3,) points from the scene towards the sun (normalised here);
    irradiance_rgb (3,) W/m^2. With angle == 0 (or n_samples <= 1) one light
    along ``direction`` is returned. Otherwise n stratified directions,
    uniform in solid angle inside the cone of half angle angle/2 (equal-area
    strata of the cap), each carrying irradiance E/n.

    Convention: ``directional_irradiance`` is measured on a surface facing
    that light, so the n lights sum to E on surfaces facing each sample; on a
    plane perpendicular to the central direction the sun delivers
    E * mean(cos theta_i) >= E cos(angle/2) (1 - 1e-5 for the real sun's
    0.53 deg). I.e. ``irradiance_rgb`` is the sun's irradiance perpendicular
    to the central direction up to that factor.

    Returns direction (n,3) unit, irradiance (n,3), float32.
    """
    axis = _unit(direction, "direction")
    e = np.asarray(irradiance_rgb, np.float64).reshape(3)
    angle = float(angle)
    if not (0.0 <= angle < 2 * math.pi):
        raise ValueError(f"angle: expected a full angle in [0, 2 pi), got {angle}")
    n = int(n_samples)
    if n <= 0:
        return _f32(np.zeros((0, 3))), _f32(np.zeros((0, 3)))
    if angle == 0.0 or n == 1:
        return _f32(axis[None]), _f32(e[None])
    rng = np.random.default_rng(seed)
    d = _cap_directions(axis, math.cos(angle / 2.0), n, rng)
    return _f32(d), _f32(np.broadcast_to(e / n, (n, 3)))


def sun_sample_solid_angle(angle: float, n_samples: int) -> float:
    """Solid angle (sr) each of sun_to_directional's n lights stands for:
    the cap of half angle angle/2, 2 pi (1 - cos(angle/2)), shared by n
    (0 for a sharp sun: one exact direction)."""
    n = int(n_samples)
    if float(angle) <= 0 or n <= 1:
        return 0.0
    return 2 * math.pi * (1 - math.cos(float(angle) / 2)) / n


def sky_sample_solid_angle(n_samples: int, hemisphere: bool = False) -> float:
    """Solid angle (sr) each of uniform_sky_to_directional's n lights stands
    for: 4 pi / n (2 pi / n over the hemisphere)."""
    return (2 * math.pi if hemisphere else 4 * math.pi) / max(int(n_samples), 1)


def uniform_sky_to_directional(radiance_rgb, n_samples, seed=0, hemisphere=False):
    """A uniform sky of radiance L (W/(sr m^2)) as n directional lights.

    Directions: equal-area strata of the sphere (or the upper hemisphere,
    z >= 0) through Archimedes' map z = 1 - 2v (z = 1 - v), phi = 2 pi u of a
    stratified square, one jittered direction per stratum. Each light carries
    irradiance L * Omega / n (Omega = 4 pi, or 2 pi), so for any surface
    sum_i E_i max(0, cos theta_i) ~= L * integral max(0, cos) dw = pi L, the
    irradiance of an unoccluded Lambertian plane under a uniform sky.

    Returns direction (n,3) unit, irradiance (n,3), float32.
    """
    radiance = np.asarray(radiance_rgb, np.float64).reshape(3)
    n = int(n_samples)
    if n <= 0:
        return _f32(np.zeros((0, 3))), _f32(np.zeros((0, 3)))
    rng = np.random.default_rng(seed)
    z_range = 1.0 if hemisphere else 2.0
    # square cells at the equator: dz = z_range/rows, dphi = 2 pi rows / n
    rows = _rows_for(n, 2 * math.pi / z_range)
    u, v, _, _, _ = stratified_square(n, rows, rng)
    z = 1.0 - z_range * v          # rows are bands of z
    phi = 2.0 * math.pi * u
    s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    d = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    omega = 2.0 * math.pi * z_range        # 4 pi (sphere) or 2 pi (hemisphere)
    return _f32(d), _f32(np.broadcast_to(radiance * (omega / n), (n, 3)))


def sphere_light_to_oriented(center, radius, radiance_rgb, n_samples, seed=0):
    """A spherical Lambertian emitter (Blender's point light of radius > 0,
    as Cycles renders it with Soft Falloff off) as n stratified oriented
    (cosine) lights on its surface, normals outward.

    center (3,), radius > 0 metres, radiance_rgb (3,) W/(sr m^2). Points:
    a Fibonacci lattice of n equal-area cells on the sphere (Gonzalez 2010),
    randomly rotated by ``seed``; each carries the intensity of its cell,
    I = L 4 pi r^2 / n along its normal. Seen from a point x the lights with
    dot(normal, x - p) > 0 are the visible cap, so the sum over them is the
    sphere's light at x: in the far field L pi r^2, the point light of the
    same power. Returns position (n,3), normal (n,3), intensity (n,3) float32."""
    n = max(int(n_samples), 1)
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n                                    # equal-area bands
    phi = k * math.pi * (3.0 - math.sqrt(5.0))               # golden angle
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    normal = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    normal = normal @ (q * np.sign(np.diag(r))).T            # a random rotation
    position = np.asarray(center, np.float64) + radius * normal
    intensity = np.tile(np.asarray(radiance_rgb, np.float64) * 4.0 * math.pi * radius * radius / n, (n, 1))
    return (position.astype(np.float32), normal.astype(np.float32), intensity.astype(np.float32))
