"""Point and spot lights of radius r > 0 shaded as Cycles 5.0.1 shades them.

Such a light is exported as oriented lights over its sphere (the shape
``Scene.sphere_*`` row k owns the oriented lights ``[sphere_first[k],
sphere_first[k] + sphere_count[k])``, conversions.sphere_light_to_oriented:
a Lambertian sphere of radiance L = I / (pi r^2)). Two factors (<= 1) then
multiply the M*G of each such oriented light y for a shaded point x
(shading.eval_mg; kernel/light/point.h and spot.h of Cycles):

- Soft Falloff (``sphere_disk`` = 1, Blender's default): Cycles replaces
  the sphere by a disk of radius r centred at c, facing x, of the same
  radiance L. Seen from x the disk subtends a cone of sin^2 = r^2 / (d^2 + r^2)
  (d = |c - x|), the sphere one of sin^2 = r^2 / d^2; the irradiance of a
  uniform cone above the horizon is L pi sin^2 cos(alpha), so the disk
  delivers the sphere's light times

      soft = d^2 / (d^2 + r^2)         (1 far away, 1/2 at d = r)

  exactly wherever both cones are above x's horizon (on a plane farther
  than r from c). Where the sphere straddles x's horizon (|h| < r, h =
  dot(n_x, c - x) the centre's height over x's tangent plane) both cones
  are clipped by it, and differently: the factor is then the clipped
  disk's irradiance over the clipped sphere's (horizon_factor,
  cone_irradiance: Snyder 1996), <= d^2 / (d^2 + r^2). The sphere's
  oriented lights' shadow rays end on the disk (soft_falloff_rays), so
  the shadows are the disk's (but a ray that would leave below x's
  surface keeps the sphere's end). With
  y = c + r n_y and cos_l = dot(n_y, x - y) / |x - y| (the emitter cosine):
  d^2 = |y - x|^2 + 2 r |y - x| cos_l + r^2.
- a spot's cone (``sphere_spot_cos_half`` >= -1): Cycles attenuates each
  sample of the sphere / disk by the smoothstep of the direction from the
  sample to x (spot_light_attenuation): shading.spot_factor of
  dot(x - y, axis) / |x - y|; with Soft Falloff the sample is the disk
  point y' that y maps to (_disk_cos_axis), not y.

- points inside the sphere, or within DISK_MAP r of its centre (a spot's
  DISK_MAP_SPOT r; Soft
  Falloff): every light over the sphere faces away from them (or but a
  few face them), yet Cycles' disk lights them as any other point; there
  each pair stands for a point of the disk instead (inside_disk: the
  sphere's equal-area lights mapped to the disk by Lambert's azimuthal
  equal-area projection, each with a quarter of its area), its wi, distance,
  emitter cosine and shadow ray the disk point's.

Both factors are <= 1, so the light tree's upper bounds (bounds.py) still
bound the shaded value; the disk's pairs near a sphere are bounded apart
(node_soft_balls, bounds.soft_inside_bound: M_ub / (4 d^2)); the lower
bounds (lowerbounds.py) do not hold: nodes holding such lights get none
(node_has_factor).
"""

from __future__ import annotations

import dataclasses

import numpy as np

# Per oriented light (Nf + 1 rows: the lights of the spheres, then one
# neutral row every later light maps to): soft_r, r with Soft Falloff (else
# 0); spot (Nf + 1, 8) [cos_half (-2: none), 1 / ((1 - cos_half) blend)
# (HARD for blend 0), axis x, y, z, 0, 0, 0]. A row without a factor gives
# exactly 1 (r = 0; cos_half = -2 and inverse 1: smoothstep(cos_axis + 2) = 1).
HARD = np.float32(1e30)   # blend 0: a hard step (t = +-huge, or 0 on the edge: 0, as cos_axis > cos_half)
EPS = np.float32(1e-30)   # (d = 0: 0/0 avoided; a row without Soft Falloff stays exactly 1)
# |x - c| < DISK_MAP r (DISK_MAP_SPOT r for a spot): the sphere's lights stand for the disk's points (inside_disk)
DISK_MAP = np.float32(1.1)
DISK_MAP_SPOT = np.float32(3.4)
_TABLES: dict = {}   # id(Scene.sphere_first) -> (arrays, FactorTable): the last scenes' tables


@dataclasses.dataclass
class FactorTable:
    """Over the first Nf oriented lights (those of the spheres, Nf =
    max(first + count)) and a neutral row Nf: soft_r (Nf+1,) float32 or
    None (no Soft Falloff), spot (Nf+1, 8) float32 or None (no cone);
    owned (Nf,) bool: the light has a factor."""
    soft_r: np.ndarray | None
    spot: np.ndarray | None
    owned: np.ndarray
    map_r: np.ndarray | None = None     # (Nf+1,) the disk map's radius (_inside): soft_r x DISK_MAP(_SPOT)
    reach: np.ndarray | None = None     # (Nf+1,) soft_r + map_r: |y - x| below it may be a disk pair (-1: never)

    @property
    def n(self) -> int:
        return self.owned.shape[0]


def _field(lights, name):
    return lights.get(name) if isinstance(lights, dict) else getattr(lights, name, None)


def factor_table(lights) -> FactorTable | None:
    """The FactorTable of the lights (cached per Scene arrays), or None when
    no oriented light has a factor (no sphere with Soft Falloff or a cone)."""
    first = _field(lights, "sphere_first")
    count = _field(lights, "sphere_count")
    if first is None or count is None or not len(first):
        return None
    arrays = tuple(_field(lights, n) for n in ("sphere_first", "sphere_count", "sphere_radius", "sphere_disk",
                                                "sphere_spot_cos_half", "sphere_spot_blend", "sphere_spot_axis"))
    hit = _TABLES.get(id(first))
    if hit is not None and all(a is b for a, b in zip(hit[0], arrays)):
        return hit[1]
    first, count, radius, disk, cos_half, blend, axis = (np.asarray(a) for a in arrays)
    soft, cone = disk != 0, cos_half >= -1
    active = (count > 0) & (soft | cone)
    out = None
    if active.any():
        n = int((first + count)[active].max())
        owned = np.zeros(n, bool)
        k = np.repeat(np.flatnonzero(active), count[active])                # the sphere of each owned light
        rows = np.concatenate([np.arange(f, f + c) for f, c in zip(first[active], count[active])])
        owned[rows] = True
        soft_r = spot = None
        if soft[active].any():
            soft_r = np.zeros(n + 1, np.float32)
            soft_r[rows] = np.where(soft[k], radius[k], 0)
        if cone[active].any():
            spot = np.zeros((n + 1, 8), np.float32)
            spot[:, 0] = -2.0
            spot[:, 1] = 1.0
            ks, rs = k[cone[k]], rows[cone[k]]
            spot[rs, 0] = cos_half[ks]
            smooth = (1 - cos_half[ks].astype(np.float32)) * blend[ks].astype(np.float32)
            spot[rs, 1] = np.where(smooth > 0, 1 / np.maximum(smooth, 1e-30), HARD)
            spot[rs, 2:5] = axis[ks]
        map_r = None
        if soft_r is not None:
            with_cone = np.zeros(n + 1, bool) if spot is None else spot[:, 0] >= -1
            map_r = soft_r * np.where(with_cone, DISK_MAP_SPOT, DISK_MAP).astype(np.float32)
        reach = None if map_r is None else np.where(soft_r > 0, soft_r + map_r, -1).astype(np.float32)
        out = FactorTable(soft_r, spot, owned, map_r, reach)
    if len(_TABLES) > 8:
        _TABLES.clear()
    _TABLES[id(arrays[0])] = (arrays, out)
    return out


def cone_irradiance(cos_a, sin2):
    """E / L (float64, shape of the inputs) at a point of unit normal n from
    a uniform cone of directions of radiance L, half-angle sigma (sin2 =
    sin^2 sigma, in (0, 1)) about an axis at cos_a = dot(n, axis): the cone's
    solid angle projected on the tangent plane and clipped by its horizon
    (the sphere-light formula of Snyder 1996, in the form of Lagarde & de
    Rousiers 2014). Wholly above (cos_a >= sin sigma): pi sin^2 cos_a;
    wholly below (cos_a <= -sin sigma): 0; straddling: with x = cot sigma,
    y = -x cot alpha, s = sin alpha sqrt(1 - y^2):
    (cos_a acos(y) - x s) sin^2 + atan(s / x)."""
    cos_a = np.asarray(cos_a, np.float64)
    sin2 = np.asarray(sin2, np.float64)
    full = np.pi * sin2 * np.maximum(cos_a, 0)                  # pi sin^2 cos_a
    sin_a = np.sqrt(np.maximum(1 - cos_a * cos_a, 0))
    x = np.sqrt(np.maximum(1 / sin2 - 1, 0))                    # x = cot sigma
    y = np.clip(-x * cos_a / np.maximum(sin_a, 1e-300), -1, 1)  # y = -x cot alpha
    s = sin_a * np.sqrt(1 - y * y)
    part = (cos_a * np.arccos(y) - x * s) * sin2 + np.arctan2(s, x)
    return np.where(cos_a * cos_a >= sin2, full, np.maximum(part, 0))


def horizon_factor(h, d2, r2):
    """Soft Falloff's factor (float64 (N,)) where the sphere straddles x's
    horizon: h (N,) the height dot(n_x, c - x) of the centre over x's
    tangent plane (|h| < r), d2 (N,) = |c - x|^2 > r2 (N,) = r^2. Cycles'
    disk and the sphere, seen from x, are uniform cones about the same axis
    (cos_a = h / d) of sin^2 = r^2 / (d^2 + r^2) and r^2 / d^2; for a diffuse
    receiver Cycles integrates the disk's cone clipped by the horizon, the
    sphere's oriented lights the sphere's: the factor is their ratio
    (cone_irradiance, here with cot sigma = d / r for the disk and
    sqrt(d^2 - r^2) / r for the sphere), in [0, d^2 / (d^2 + r^2)] (the
    disk's cone lies inside the sphere's; clipping only removes negative
    cosines); where both cones are above the horizon it is d^2 / (d^2 + r^2)."""
    h, d2, r2 = (np.asarray(a, np.float64) for a in (h, d2, r2))
    inv_r = 1 / np.sqrt(r2)
    d = np.sqrt(d2)
    cos_a = np.clip(h / d, -1, 1)
    sin_a = np.sqrt(1 - cos_a * cos_a)
    cot_a = cos_a / np.maximum(sin_a, 1e-300)
    sin2_d, sin2_s = r2 / (d2 + r2), r2 / d2
    # the disk's cone: often wholly above (cot_a >= 1 / x_d) or below
    disk = np.pi * sin2_d * np.maximum(cos_a, 0)            # pi sin^2 cos_a (0 below)
    x_d = d * inv_r                                         # cot sigma of the disk = d / r
    cut = np.flatnonzero(np.abs(x_d * cot_a) < 1)
    if cut.size:
        disk[cut] = _clipped_cone(cos_a[cut], sin_a[cut], cot_a[cut], x_d[cut], sin2_d[cut])
    # the sphere's cone straddles (|h| < r)
    sphere = _clipped_cone(cos_a, sin_a, cot_a, np.sqrt(np.maximum(d2 - r2, 0)) * inv_r, sin2_s)
    out = np.divide(disk, sphere, out=np.zeros_like(disk), where=sphere > 0)
    return np.clip(out, 0, 1, out=out)


def _clipped_cone(cos_a, sin_a, cot_a, x, sin2):
    """cone_irradiance of cones that straddle the horizon (|x cot_a| <= 1),
    x = cot sigma: (cos_a acos(y) - x s) sin^2 + atan(s / x), y = -x cot_a,
    s = sin_a sqrt(1 - y^2) (float64, >= 0)."""
    y = x * cot_a
    np.negative(y, out=y)
    np.clip(y, -1, 1, out=y)
    s = y * y
    np.subtract(1, s, out=s)
    np.sqrt(s, out=s)
    s *= sin_a
    part = np.arccos(y)
    part *= cos_a
    y = np.multiply(x, s, out=y)
    part -= y
    part *= sin2
    np.divide(s, x, out=s)
    part += np.arctan(s, out=s)
    return np.maximum(part, 0, out=part)


def apply_factors(g, wx, wy, wz, dist, cos_l, lights, light_idx, normal=None, light_normal=None,
                  cos_i=None, inside=None) -> None:
    """g (R,) float32 *= soft * spot (module docstring) for the pairs whose
    oriented light light_idx (R,) belongs to a sphere with a factor; wx, wy,
    wz (R,) the unit direction x -> y, dist (R,) |y - x|, cos_l (R,) the
    emitter cosine (>= 0; g is already 0 where it was clamped). normal
    (R, >=3) the receivers' unit shading normals n_x (columns 0:3),
    light_normal (R, >=3) the lights' n_y (None: from the lights' arrays),
    cos_i (R,) the signed dot(n_x, wi) if already computed: where the
    sphere straddles x's horizon Soft Falloff is horizon_factor (normal
    None: d^2 / (d^2 + r^2) everywhere). inside (I,) or None: the rows
    whose x lies inside their Soft Falloff sphere, already the disk's
    (inside_disk): no soft factor, their spot cone from wi itself. Every
    pair of the block at once (rows without a factor give exactly 1)."""
    ft = factor_table(lights)
    if ft is None or not light_idx.size:
        return
    idx = np.minimum(light_idx, ft.n)      # later lights (emitters, VPLs): the neutral row
    if ft.soft_r is not None:
        r = np.take(ft.soft_r, idx)
        r2 = r * r
        # d_c^2 = |y - x|^2 + 2 r |y - x| cos_l + r^2 (c = y - r n_y)
        t = r * dist
        t *= cos_l
        t += t
        dc2 = dist * dist
        dc2 += t
        dc2 += r2
        dc2 += EPS
        horizon = None if normal is None else _horizon_rows(g, wx, wy, wz, dist, r, dc2, r2, lights, light_idx,
                                                             normal, light_normal, cos_i)
        # soft = d_c^2 / (d_c^2 + r^2)
        r2 += dc2
        np.divide(dc2, r2, out=dc2)
        if horizon is not None:
            dc2[horizon[0]] = horizon[1]
        if inside is not None:
            dc2[inside] = 1                                 # (already the disk's light: inside_disk)
        g *= dc2
    if ft.spot is not None:
        rows = np.take(ft.spot, idx, axis=0).T.copy()     # (8, R): contiguous columns
        # cos_axis = dot(x - y, axis) / |x - y| = -dot(wi, axis)
        c = wx * rows[2]
        c += wy * rows[3]
        c += wz * rows[4]
        np.negative(c, out=c)
        if ft.soft_r is not None:
            _disk_cos_axis(c, g, wx, wy, wz, dist, rows, ft, idx, lights, light_idx, light_normal, inside)
        # spot = smoothstep((cos_axis - cos_half) / ((1 - cos_half) blend)) (Cycles' spot_light_attenuation)
        c -= rows[0]
        c *= rows[1]
        np.clip(c, 0, 1, out=c)
        spot = c * c
        c *= -2
        c += 3
        spot *= c
        g *= spot


def _disk_cos_axis(c, g, wx, wy, wz, dist, rows, ft, idx, lights, light_idx, light_normal, inside=None) -> None:
    """A spot with Soft Falloff: Cycles attenuates each sample of the disk
    by the direction from that sample to x (spot.h), so for the pairs
    (g > 0) of lights with both, c (R,) cos_axis is set in place to
    dot(x - y', axis) / |x - y'| with y' the disk point that y maps to (the
    shadow rays' map, soft_falloff_rays: the same azimuth about the axis
    x -> c, sin(theta') = sin(theta) d / sqrt(d^2 + r^2)); from the pair's
    own w = (y - x) / |y - x|, dist and n_y: c - x = dist w - r n_y."""
    want = (np.take(ft.soft_r, idx) > 0) & (rows[0] >= -1) & (g > 0)
    if inside is not None:
        want[inside] = False                # (wi already goes to the disk point: inside_disk)
    sel = np.flatnonzero(want)
    if not sel.size:
        return
    r = np.take(ft.soft_r, np.take(idx, sel)).astype(np.float64)[:, None]
    w = np.stack([np.take(wx, sel), np.take(wy, sel), np.take(wz, sel)], 1).astype(np.float64)
    if light_normal is None:
        ny = np.take(_field(lights, "oriented_normal"), np.take(light_idx, sel), axis=0)
    else:
        ny = np.take(light_normal, sel, axis=0)[:, :3]
    a = np.take(dist, sel).astype(np.float64)[:, None] * w - r * ny      # c - x = dist w - r n_y
    d = np.sqrt(np.einsum("ij,ij->i", a, a))[:, None]
    axis = a / np.maximum(d, 1e-30)
    perp = w - np.einsum("ij,ij->i", w, axis)[:, None] * axis            # sin(theta) u
    sin_t = np.sqrt(np.einsum("ij,ij->i", perp, perp))[:, None]
    sin_p = np.minimum(sin_t * d / np.sqrt(d * d + r * r), 0.999999)     # sin(theta') = sin(theta) d / sqrt(d^2 + r^2)
    yx = a + perp * (d * sin_p / (np.sqrt(1 - sin_p * sin_p) * np.maximum(sin_t, 1e-30)))   # y' - x = (c - x) + d tan(theta') u
    yx /= np.maximum(np.sqrt(np.einsum("ij,ij->i", yx, yx)), 1e-30)[:, None]
    spot_axis = np.stack([rows[2][sel], rows[3][sel], rows[4][sel]], 1)
    c[sel] = -np.einsum("ij,ij->i", yx, spot_axis)                      # dot(x - y', axis) / |x - y'|


def _horizon_rows(g, wx, wy, wz, dist, r, dc2, r2, lights, light_idx, normal, light_normal, cos_i):
    """(rows (H,), factor (H,) float32) of the lit pairs (g > 0, y above
    x's horizon) whose Soft Falloff sphere straddles x's horizon (|h| < r,
    h = dot(n_x, c - x) = |y - x| dot(n_x, wi) - r dot(n_x, n_y); r = 0
    rows never), or None. The other pairs' value is 0 whatever the factor."""
    if cos_i is None:
        cos_i = wx * normal[:, 0]
        cos_i += wy * normal[:, 1]
        cos_i += wz * normal[:, 2]
    # candidates: 0 < dot(n_x, y - x) < 2 r (h >= dot(n_x, y - x) - r), g > 0
    hy = dist * cos_i
    cand = hy < r + r
    cand &= hy > 0
    cand &= g > 0
    rows = np.flatnonzero(cand)
    if not rows.size:
        return None
    if light_normal is None:
        ny = np.take(_field(lights, "oriented_normal"), np.take(light_idx, rows), axis=0)
    else:
        ny = np.take(light_normal, rows, axis=0)
    nx = np.take(normal, rows, axis=0)
    # h = |y - x| dot(n_x, wi) - r dot(n_x, n_y)
    q = nx[:, 0] * ny[:, 0]
    q += nx[:, 1] * ny[:, 1]
    q += nx[:, 2] * ny[:, 2]
    rr = np.take(r, rows)
    q *= rr
    h = np.take(hy, rows)
    h -= q
    d2 = np.take(dc2, rows)
    keep = np.abs(h) < rr
    keep &= d2 > np.take(r2, rows)                          # (x inside the sphere: the disk's pairs, inside_disk)
    if not keep.all():
        rows, h, d2, rr = rows[keep], h[keep], d2[keep], rr[keep]
        if not rows.size:
            return None
    return rows, horizon_factor(h, d2, rr * rr).astype(np.float32)


def _inside(x, y, ny, r, rk) -> np.ndarray:
    """(N,) bool: x (N,3) lies inside, or within rk (N,) (FactorTable.map_r)
    of the centre of, the sphere of radius r (N,) whose light sits at y
    (N,3) with outward normal ny (N,3): |x - c| < rk, c = y - r n_y
    (float32, the same operations wherever it is asked: eval_mg's
    inside_disk, soft_falloff_rays, grid_ray_ends). rk = DISK_MAP r: just
    outside the sphere (d < 1.05 r) the few lights of the visible cap
    straddle x's horizon: as the sphere's lights times horizon_factor they
    were up to 85% off Cycles' disk (tests/addon/test_sphere_light.py,
    sunk sphere). rk = DISK_MAP_SPOT r for a spot: the horizon factor
    rescales the lights above x's horizon, whose disk images do not span
    the cone's attenuation as the disk's clipped part does (spot_horizon:
    -31% at 1.1-1.5 r, -12% at 1.5-2 r, -2.3% at 2-3 r with 2 r). Out
    to 3.4 r since session 13, where a node's pairs are all the disk's
    its bound is the disk's alone (bounds.soft_disk_only; the usual
    bound, without the cone, kept the cuts at the cone's edge at
    max_cut)."""
    r = np.asarray(r, np.float32)
    a = np.asarray(ny, np.float32) * -r[:, None]
    a += y
    a -= x                                                  # c - x
    d2 = np.einsum("ij,ij->i", a, a)
    rk = np.asarray(rk, np.float32)
    return (d2 < rk * rk) & (r > 0)


def _disk_points(x, y, ny, r):
    """For x (N,3) inside Soft Falloff spheres (c = y - r n_y, radius r
    (N,)): the point y' of Cycles' disk (centre c, radius r, facing x:
    kernel/light/point.h samples it whatever |c - x|) that the sphere's
    light at y stands for, by Lambert's azimuthal equal-area map about the
    pole p = (x - c) / d: n_y at angle theta from p maps to radius r
    sin(theta / 2) at the same azimuth u, y' = c + r sqrt((1 - n_y.p) / 2) u.
    It maps area A on the sphere to A / 4 on the disk, so the sphere's
    equal-area lights (conversions.sphere_light_to_oriented) sample the
    disk uniformly, each for a quarter of its area. Returns (w (N,3) unit
    y' - x, t (N,) |y' - x| >= d, cos_d (N,) = d / t, the disk's cosine)
    float32."""
    x, y, ny = (np.asarray(a, np.float64) for a in (x, y, ny))
    r = np.asarray(r, np.float64)[:, None]
    c = y - r * ny
    a = x - c
    d = np.sqrt(np.einsum("ij,ij->i", a, a))[:, None]
    p = a / np.maximum(d, 1e-300)                                        # the pole, towards x
    cos_t = np.einsum("ij,ij->i", ny, p)[:, None]
    u = ny - cos_t * p                                                   # sin(theta) u
    su = np.sqrt(np.einsum("ij,ij->i", u, u))[:, None]
    # (n_y = -p exactly: any direction in the disk's plane)
    alt = np.cross(p, np.where(np.abs(p[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    u = np.where(su > 1e-12, u / np.maximum(su, 1e-300), alt / np.linalg.norm(alt, axis=1)[:, None])
    v = c + (r * np.sqrt(np.maximum(1 - cos_t, 0) * 0.5)) * u - x        # y' - x = c + r sin(theta/2) u - x
    t = np.sqrt(np.einsum("ij,ij->i", v, v))
    w = v / np.maximum(t, 1e-300)[:, None]
    return w.astype(np.float32), t.astype(np.float32), (d[:, 0] / np.maximum(t, 1e-300)).astype(np.float32)


_REACH: dict = {}   # id(oriented light table) -> (table, FactorTable, table with the reach column)


def reach_table(lights, table) -> np.ndarray:
    """shading's (N, 8) oriented light table [position, normal, 0, 0] with
    column 6 set to FactorTable.reach (-1 for the lights without Soft
    Falloff), so that inside_disk's first test costs no gather of its own
    (the table's rows are gathered per pair anyway); the table itself when
    no light has Soft Falloff. Cached per table and factor table."""
    ft = factor_table(lights)
    if ft is None or ft.reach is None:
        return table
    hit = _REACH.get(id(table))
    if hit is not None and hit[0] is table and hit[1] is ft:
        return hit[2]
    out = table.copy()
    out[:, 6] = -1
    n = min(ft.n, out.shape[0])
    out[:n, 6] = ft.reach[:n]
    if len(_REACH) > 8:
        _REACH.clear()
    _REACH[id(table)] = (table, ft, out)
    return out


def inside_disk(wx, wy, wz, dist, g, x, y, ny, lights, light_idx, reach=None):
    """Shading points inside a Soft Falloff sphere (|x - c| < r): Cycles'
    disk still lights them (point.h: the disk of radius r through c facing
    x, of the sphere's radiance L; from inside it fills the cone sin^2 =
    r^2 / (d^2 + r^2) as from outside), but every light over the sphere
    faces away from them; and just outside (|x - c| < DISK_MAP r) few of
    them face x. Each such pair instead stands for its disk point
    y' (_disk_points), with a quarter of its cell's area: for a light of
    intensity I = L A its M*G becomes f(wi') max(0, n_x.wi') cos_d /
    (4 t^2) (t = |y' - x|, cos_d = d / t). In place on the pair columns
    (R,) float32 wx, wy, wz (unit x -> y), dist (|y - x|), g (1 / dist^2,
    set to 1 / (4 t^2)); x, y, ny (R, >=3) the points' positions, the
    lights' positions and normals; reach (R,) or None: the pairs'
    FactorTable.reach (reach_table's column 6). Returns (rows (I,), cos_d (I,)) to
    replace the emitter cosine of (then apply_factors(inside=rows)), or
    None. A cut's bound of such pairs: <= M_ub / (4 d^2) (t >= d; bounds.py,
    soft_ball)."""
    ft = factor_table(lights)
    if ft is None or ft.soft_r is None or not light_idx.size:
        return None
    # (|c - x| < rk needs |y - x| < r + rk = reach)
    if reach is None:
        reach = np.take(ft.reach, np.minimum(light_idx, ft.n))
    cand = np.flatnonzero(dist < reach)
    if not cand.size:
        return None
    ic = np.minimum(np.take(light_idx, cand), ft.n)
    rc = np.take(ft.soft_r, ic)
    rkc = np.take(ft.map_r, ic)
    xc = np.take(x, cand, axis=0)[:, :3]
    yc = np.take(y, cand, axis=0)[:, :3]
    nc = np.take(ny, cand, axis=0)[:, :3]
    ins = _inside(xc, yc, nc, rc, rkc)
    if not ins.any():
        return None
    rows = cand[ins]
    w, t, cos_d = _disk_points(xc[ins], yc[ins], nc[ins], rc[ins])
    wx[rows], wy[rows], wz[rows] = w[:, 0], w[:, 1], w[:, 2]
    dist[rows] = t
    g[rows] = np.float32(0.25) / (t * t)                # 1 / (4 t^2): a quarter of the cell's area
    return rows, cos_d


SOFT_RAY_MIN = 0.3   # r / |y - x| below which a Soft Falloff light's shadow ray stays on the sphere
CUT_DIRECTIONS = 64  # rays from a Soft Falloff sphere's centre that look for geometry within r
_CUTS: dict = {}     # id(Scene.sphere_first) -> (arrays, weakref(tracer), rows): the last scenes' cut tables


def _fibonacci_directions(n):
    """(n, 3) float32 unit vectors spread evenly over the sphere."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = k * np.pi * (3 - np.sqrt(5))                      # the golden angle
    s = np.sqrt(1 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1).astype(np.float32)


def cut_rows(lights, tracer) -> np.ndarray | None:
    """(Nf + 1,) bool over the FactorTable's rows: the oriented light
    belongs to a Soft Falloff sphere that the scene's geometry cuts (one of
    CUT_DIRECTIONS rays from its centre hits a triangle within r: a light
    sunk into a floor or a wall, which Soft Falloff is meant for), or None
    when there is none (or no tracer). Seen from a far point, the floor
    hides less of such a sphere than of Cycles' disk facing that point (the
    sphere's front bulges over the floor line), so their shadow rays go to
    the disk at every distance (soft_falloff_rays). Cached per scene arrays
    and tracer."""
    ft = factor_table(lights)
    if tracer is None or ft is None or ft.soft_r is None or _field(lights, "sphere_center") is None:
        return None
    first = _field(lights, "sphere_first")
    arrays = tuple(_field(lights, n) for n in ("sphere_first", "sphere_count", "sphere_radius", "sphere_disk",
                                                "sphere_center"))
    hit = _CUTS.get(id(first))
    if hit is not None and hit[1]() is tracer and all(a is b for a, b in zip(hit[0], arrays)):
        return hit[2]
    first, count, radius, disk, centre = (np.asarray(a) for a in arrays)
    soft = np.flatnonzero((disk != 0) & (count > 0) & (radius > 0))
    rows = None
    if soft.size:
        dirs = _fibonacci_directions(CUT_DIRECTIONS)
        origin = np.repeat(centre[soft].astype(np.float32), CUT_DIRECTIONS, axis=0)
        direction = np.tile(dirs, (soft.size, 1))
        tfar = np.repeat(radius[soft].astype(np.float32), CUT_DIRECTIONS)
        cut = tracer.occluded(origin, direction, tfar).reshape(soft.size, CUT_DIRECTIONS).any(axis=1)
        if cut.any():
            k = soft[cut]
            rows = np.zeros(ft.n + 1, bool)
            rows[np.concatenate([np.arange(f, f + c) for f, c in zip(first[k], count[k])])] = True
    if len(_CUTS) > 8:
        _CUTS.clear()
    import weakref
    _CUTS[id(arrays[0])] = (arrays, weakref.ref(tracer), rows)
    return rows


def soft_falloff_rays(position, point_idx, lights, light_idx, wi, tfar, lit, ray_offset, geo_normal=None,
                      tracer=None) -> None:
    """Shadow rays of Soft Falloff spheres' lights end on Cycles' disk: for
    the pairs (point_idx (R,) into position (P,3), oriented light_idx (R,))
    whose light belongs to a sphere with Soft Falloff and whose M*G is
    non-zero (lit (R,)), wi (R,3) and tfar (R,) are set in place to the ray
    towards y' on the disk of radius r through the centre c facing x
    (kernel/light/point.h). Seen from x (d = |c - x|, axis a = (c - x) / d)
    the sphere fills the cone sin(theta) <= r / d, the disk the cone
    sin(theta') <= r / sqrt(d^2 + r^2), both of uniform radiance; y, at
    angle theta from the axis, maps to the direction of the same azimuth at
    sin(theta') = sin(theta) d / sqrt(d^2 + r^2), which maps solid angle
    uniformly onto solid angle, silhouette onto rim: y' = c + d tan(theta') u
    (u the azimuth's unit vector). M*G keeps the sphere's light (times the
    soft factor, apply_factors); the shadows are the disk's. geo_normal
    (P,3) the points' geometric normals, or None: where the sphere straddles
    x's horizon a ray to the disk can point below x's surface while y is
    above it (the centre below the plane); such a ray would be blocked by
    the surface it leaves, where Cycles' disk sample of that light is simply
    not there (its horizon is in apply_factors' factor): those pairs keep
    the ray to y on the sphere. tracer (raytrace.Tracer or None): the
    lights of spheres it finds cut by geometry (cut_rows) take the disk's
    rays at every distance."""
    ft = factor_table(lights)
    if ft is None or ft.soft_r is None or not light_idx.size:
        return
    r = np.take(ft.soft_r, np.minimum(light_idx, ft.n))
    # (only where r > SOFT_RAY_MIN |y - x|: farther, the disk's ray is the
    # sphere's to within sin(theta') / sin(theta) - 1 < 0.5%; but a sphere
    # cut by geometry is shadowed differently at any distance)
    near = r > np.float32(SOFT_RAY_MIN) * tfar
    cut = cut_rows(lights, tracer)
    if cut is not None:
        near |= np.take(cut, np.minimum(light_idx, ft.n))
    near &= lit
    rows = np.flatnonzero(near)
    if rows.size == 0:
        return
    r = r[rows]
    li = np.take(light_idx, rows)
    x = np.take(position, rows if point_idx is None else np.take(point_idx, rows), axis=0)
    y = np.take(_field(lights, "oriented_position"), li, axis=0)
    c = np.take(_field(lights, "oriented_normal"), li, axis=0)
    c *= -r[:, None]
    c += y                                                  # c = y - r n_y
    a = c - x
    d2 = np.einsum("ij,ij->i", a, a)
    out = _inside(x, y, np.take(_field(lights, "oriented_normal"), li, axis=0), r,
                  np.take(ft.map_r, np.minimum(li, ft.n)))
    if out.any():
        # (x inside the sphere or near it: eval_mg's wi, tfar already go to the disk point, inside_disk)
        keep = ~out
        rows, r, li, x, y, c, a, d2 = rows[keep], r[keep], li[keep], x[keep], y[keep], c[keep], a[keep], d2[keep]
        if not rows.size:
            return
    d = np.sqrt(d2)
    a /= np.maximum(d, EPS)[:, None]                        # axis x -> c
    v = y - x
    v /= np.maximum(np.sqrt(np.einsum("ij,ij->i", v, v)), EPS)[:, None]
    perp = np.einsum("ij,ij->i", v, a)[:, None] * a
    np.subtract(v, perp, out=perp)                          # sin(theta) u
    sin_t = np.sqrt(np.einsum("ij,ij->i", perp, perp))
    d2 += r * r
    sin_p = sin_t * d / np.sqrt(d2)                         # sin(theta') = sin(theta) d / sqrt(d^2 + r^2)
    np.minimum(sin_p, np.float32(0.999999), out=sin_p)
    # y' = c + d tan(theta') u, u = perp / sin(theta)
    k = d * sin_p / (np.sqrt(1 - sin_p * sin_p) * np.maximum(sin_t, EPS))
    perp *= k[:, None]
    perp += c
    perp -= x                                               # y' - x
    dist = np.sqrt(np.einsum("ij,ij->i", perp, perp))
    perp /= np.maximum(dist, EPS)[:, None]
    if geo_normal is not None:
        ng = np.take(geo_normal, rows if point_idx is None else np.take(point_idx, rows), axis=0)
        above = np.einsum("ij,ij->i", perp, ng) > 0         # dot(n_g, y' - x) > 0
        if not above.all():
            rows, perp, dist = rows[above], perp[above], dist[above]
    wi[rows] = perp
    tfar[rows] = dist - np.float32(ray_offset)              # tfar = |y' - x| - offset


def light_factors(lights, light_idx, direction) -> np.ndarray | None:
    """The spot factor (R,) float64 of oriented lights light_idx (R,) for
    light leaving them along unit direction (R,3) (instant radiosity's
    particles; Soft Falloff depends on the receiver and is left out), or
    None when none has one."""
    ft = factor_table(lights)
    if ft is None or ft.spot is None or not light_idx.size:
        return None
    rows = np.take(ft.spot, np.minimum(light_idx, ft.n), axis=0).astype(np.float64)
    # smoothstep((dot(direction, axis) - cos_half) * 1 / ((1 - cos_half) blend))
    u = np.clip((np.sum(direction * rows[:, 2:5], axis=1) - rows[:, 0]) * rows[:, 1], 0, 1)
    return u * u * (3 - 2 * u)


def node_has_factor(forest, lights) -> np.ndarray | None:
    """(K,) bool per forest node: some oriented light below it has a
    factor (its lower bound must be 0), or None when none has. Vectorised:
    the leaves' flags, then OR over the children, one numpy pass per tree
    level until nothing changes."""
    ft = factor_table(lights)
    if ft is None:
        return None
    from .scene import LIGHT_KINDS
    owned = ft.owned
    oriented = forest.kind == LIGHT_KINDS.index("oriented")
    flag = np.zeros(forest.rep.shape[0], bool)
    leaf = np.flatnonzero(forest.leaf & oriented)
    rep = forest.rep[leaf]
    inside = rep < owned.size
    flag[leaf[inside]] = owned[rep[inside]]
    inner = np.flatnonzero(~forest.leaf & oriented)
    a, b = forest.shared[inner], forest.other[inner]
    while True:
        new = flag[a] | flag[b]
        if np.array_equal(new, flag[inner]):
            return flag
        flag[inner] = new


def ray_end_radius(lights, light_idx) -> np.ndarray | None:
    """(R,) float32: per oriented light light_idx (R,), the radius r of its
    Soft Falloff sphere (whose shadow rays soft_falloff_rays may end on the
    disk), 0 for the others; None when no light has Soft Falloff. What
    decides a shadow ray's end besides the light's own position, normal
    and the geometry (cut_rows): the visibility grid's cache keys hash it
    (visgrid.py, visgrid_keys.py)."""
    ft = factor_table(lights)
    if ft is None or ft.soft_r is None:
        return None
    return np.take(ft.soft_r, np.minimum(np.asarray(light_idx, np.int64), ft.n))


def grid_ray_ends(origin, normal, light_idx, lights, direction, tfar, ray_offset, tracer) -> None:
    """The visibility grid's rays (visgrid._clear_rays) to Soft Falloff
    spheres' lights end where the render's do (soft_falloff_rays), so that
    a mark "every ray blocked" is proven for the rays the render would
    shoot. origin (R,3) the offset ray origins, normal (R,3) the surface's
    normal on the light's side, light_idx (R,) oriented light indices (-1:
    another kind, left alone), direction (R,3) and tfar (R,) set in place;
    tracer: the scene's (all triangles, for cut_rows). Lights facing away
    from the origin (dot(n_y, x - y) <= 0, never lit in the render) keep
    the ray to y."""
    light_idx = np.asarray(light_idx, np.int64)
    r = ray_end_radius(lights, np.maximum(light_idx, 0))
    if r is None:
        return
    rows = np.flatnonzero((light_idx >= 0) & (r > 0))
    if not rows.size:
        return
    li = light_idx[rows]
    ny = np.take(_field(lights, "oriented_normal"), li, axis=0)
    facing = np.einsum("ij,ij->i", ny, np.take(direction, rows, axis=0)) < 0   # dot(n_y, x - y) > 0
    wi = np.take(direction, rows, axis=0)
    tf = np.take(tfar, rows)
    x = np.take(origin, rows, axis=0)
    soft_falloff_rays(x, None, lights, li, wi, tf, facing, np.float32(ray_offset),
                      geo_normal=np.take(normal, rows, axis=0), tracer=tracer)
    # origins inside the sphere or near it: the render's rays go to the disk point inside_disk maps y to
    ft = factor_table(lights)
    ins = _inside(x, np.take(_field(lights, "oriented_position"), li, axis=0), ny, r[rows],
                  np.take(ft.map_r, np.minimum(li, ft.n)))
    if ins.any():
        k = np.flatnonzero(ins)
        w, t, _ = _disk_points(x[k], np.take(_field(lights, "oriented_position"), li[k], axis=0), ny[k], r[rows][k])
        wi[k] = w
        tf[k] = t - np.float32(ray_offset)
    direction[rows] = wi
    tfar[rows] = tf


SOFT_BALL_MARGIN = 1e-5   # relative (to |c| + r): the float32 centres eval_mg forms (y - r n_y) lie in the box


SOFT_BALL_COLUMNS = 15


def node_soft_balls(forest, lights) -> np.ndarray | None:
    """(K, 15) float32 per forest node: the box [lo (3), hi (3)] of the
    centres of the Soft Falloff spheres holding one of its oriented lights,
    their largest disk map radius (column 6, FactorTable.map_r) and radius (7), each
    widened by SOFT_BALL_MARGIN (|c| + r); the sphere (8: its index, -1
    for several) and, for one sphere with a cone, the spot [axis (9:12),
    cos_half (12), 1 / ((1 - cos_half) blend) (13)] (else -2, 1: no
    cone); 1 if every oriented light below belongs to a Soft Falloff
    sphere (14; else 0: with column 8 >= 0 the disk's pairs are one
    sphere's, yet the node may hold other lights too). Rows of nodes
    without such a light: lo +inf, hi -inf, 0. A
    point x within column 6 of the box may lie within the map radius of a
    centre, where its pairs are the disk's (inside_disk): the bounds add
    the bound of those (bounds.soft_inside_bound). None when no light has
    Soft Falloff. Vectorised: the leaves' rows, then unions over the
    children, one numpy pass per tree level until nothing changes."""
    ft = factor_table(lights)
    centre = _field(lights, "sphere_center")
    if ft is None or ft.soft_r is None or centre is None:
        return None
    from .scene import LIGHT_KINDS
    first, count = (np.asarray(_field(lights, n)) for n in ("sphere_first", "sphere_count"))
    sphere_of = np.full(ft.n + 1, -1, np.int64)                 # the sphere of each oriented light
    for_k = np.repeat(np.arange(first.size), count)
    rows = np.concatenate([np.arange(f, f + c) for f, c in zip(first, count)]) if first.size else np.zeros(0, int)
    ok = rows < ft.n
    sphere_of[rows[ok]] = for_k[ok]
    k = forest.rep.shape[0]
    out = np.empty((k, SOFT_BALL_COLUMNS), np.float64)
    out[:, 0:3] = np.inf
    out[:, 3:6] = -np.inf
    out[:, 6:8] = 0
    out[:, 8] = -2                                              # (-2: no Soft Falloff light below)
    out[:, 9:12] = 0
    out[:, 12] = -2
    out[:, 13] = 1
    out[:, 14] = 0
    oriented = forest.kind == LIGHT_KINDS.index("oriented")
    leaf = np.flatnonzero(forest.leaf & oriented)
    rep = np.minimum(forest.rep[leaf], ft.n)
    soft = np.take(ft.soft_r, rep) > 0
    leaf, rep = leaf[soft], rep[soft]
    if not leaf.size:
        return None
    sk = sphere_of[rep]
    c = np.asarray(centre, np.float64)[sk]
    r = np.asarray(ft.soft_r, np.float64)[rep]
    pad = SOFT_BALL_MARGIN * (np.abs(c).max(axis=1) + r + 1e-3)
    out[leaf, 0:3] = c - pad[:, None]
    out[leaf, 3:6] = c + pad[:, None]
    out[leaf, 6] = np.asarray(ft.map_r, np.float64)[rep] + pad
    out[leaf, 7] = r + pad
    out[leaf, 8] = sk
    out[leaf, 14] = 1
    if ft.spot is not None:
        spot = ft.spot[rep].astype(np.float64)
        out[leaf, 9:12] = spot[:, 2:5]
        out[leaf, 12] = spot[:, 0]
        out[leaf, 13] = spot[:, 1]
    inner = np.flatnonzero(~forest.leaf & oriented)
    a, b = forest.shared[inner], forest.other[inner]
    for _ in range(k):                          # (converges within the trees' depth <= K passes)
        new = np.empty((inner.size, SOFT_BALL_COLUMNS))
        new[:, 0:3] = np.minimum(out[a, 0:3], out[b, 0:3])
        new[:, 3:6] = np.maximum(out[a, 3:6], out[b, 3:6])
        new[:, 6:8] = np.maximum(out[a, 6:8], out[b, 6:8])
        ia, ib = out[a, 8], out[b, 8]
        one = np.where(ia == -2, ib, np.where((ib == -2) | (ia == ib), ia, -1))
        new[:, 8] = one
        src = np.where((ia == -2)[:, None], out[b, 9:14], out[a, 9:14])     # (the spot of the one sphere)
        new[:, 9:14] = np.where((one >= 0)[:, None], src, [[0, 0, 0, -2, 1]])
        new[:, 14] = np.minimum(out[a, 14], out[b, 14])             # (every light a soft sphere's)
        if np.array_equal(new, out[inner], equal_nan=True):
            break
        out[inner] = new
    return out.astype(np.float32)
