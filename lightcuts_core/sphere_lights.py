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

  exactly wherever both cones are above x's horizon (always on a plane
  farther than r from c); the sphere's oriented lights keep its soft
  shadows (the sphere's silhouette, asin(r/d) instead of atan(r/d)). With
  y = c + r n_y and cos_l = dot(n_y, x - y) / |x - y| (the emitter cosine):
  d^2 = |y - x|^2 + 2 r |y - x| cos_l + r^2.
- a spot's cone (``sphere_spot_cos_half`` >= -1): Cycles attenuates each
  sample of the sphere / disk by the smoothstep of the direction from the
  sample to x (spot_light_attenuation): shading.spot_factor of
  dot(x - y, axis) / |x - y|.

Both are <= 1, so the light tree's upper bounds (bounds.py) still bound the
shaded value; the lower bounds (lowerbounds.py) do not: nodes holding such
lights get none (node_has_factor).
"""

from __future__ import annotations

import numpy as np

# per-oriented-light table columns: r (0: no factor), soft (1/0), spot
# cos_half (< -1: none), blend, axis x, y, z, 0
_WIDTH = 8
_TABLES: dict = {}   # id(Scene.sphere_first) -> (arrays, table): the last scenes' tables


def _field(lights, name):
    return lights.get(name) if isinstance(lights, dict) else getattr(lights, name, None)


def factor_table(lights):
    """(Nf, 8) float32 table over the first Nf oriented lights (those of
    the spheres, Nf = max(first + count)), or None when no oriented light
    has a factor (no sphere with Soft Falloff or a cone)."""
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
    active = (count > 0) & ((disk != 0) | (cos_half >= -1))
    table = None
    if active.any():
        n = int((first + count)[active].max())
        table = np.zeros((n, _WIDTH), np.float32)
        table[:, 2] = -2.0
        owner = np.repeat(np.flatnonzero(active), count[active])            # sphere of each owned light
        rows = np.concatenate([np.arange(f, f + c) for f, c in zip(first[active], count[active])])
        table[rows, 0] = radius[owner]
        table[rows, 1] = disk[owner] != 0
        table[rows, 2] = cos_half[owner]
        table[rows, 3] = blend[owner]
        table[rows, 4:7] = axis[owner]
    if len(_TABLES) > 8:
        _TABLES.clear()
    _TABLES[id(arrays[0])] = (arrays, table)
    return table


def apply_factors(g, wx, wy, wz, dist, cos_l, lights, light_idx) -> None:
    """g (R,) float32 *= soft * spot (module docstring) for the pairs whose
    oriented light light_idx (R,) belongs to a sphere with a factor; wx, wy,
    wz (R,) the unit direction x -> y, dist (R,) |y - x|, cos_l (R,) the
    emitter cosine (>= 0; g is already 0 where it was clamped)."""
    table = factor_table(lights)
    if table is None or not light_idx.size:
        return
    sel = np.flatnonzero(light_idx < table.shape[0])
    if not sel.size:
        return
    rows = np.take(table, np.take(light_idx, sel), axis=0)
    keep = rows[:, 0] > 0
    if not keep.all():
        sel, rows = sel[keep], rows[keep]
        if not sel.size:
            return
    f = np.ones(sel.size, np.float32)
    soft = rows[:, 1] > 0
    if soft.any():
        r = rows[soft, 0]
        d = np.take(dist, sel[soft])
        # d_c^2 = |y - x|^2 + 2 r |y - x| cos_l + r^2 (c = y - r n_y)
        dc2 = d * d + 2 * r * d * np.take(cos_l, sel[soft]) + r * r
        # soft = d_c^2 / (d_c^2 + r^2)
        f[soft] = dc2 / (dc2 + r * r)
    spot = rows[:, 2] >= -1
    if spot.any():
        from .shading import spot_factor
        s = sel[spot]
        # cos_axis = dot(x - y, axis) / |x - y| = -dot(wi, axis)
        cos_axis = -(np.take(wx, s) * rows[spot, 4] + np.take(wy, s) * rows[spot, 5]
                     + np.take(wz, s) * rows[spot, 6])
        f[spot] *= spot_factor(cos_axis.astype(np.float32), rows[spot, 2].copy(), rows[spot, 3].copy())
    g[sel] *= f


def light_factors(lights, light_idx, direction) -> np.ndarray | None:
    """The spot factor (R,) float64 of oriented lights light_idx (R,) for
    light leaving them along unit direction (R,3) (instant radiosity's
    particles; Soft Falloff depends on the receiver and is left out), or
    None when none has one."""
    table = factor_table(lights)
    if table is None or not light_idx.size:
        return None
    out = np.ones(light_idx.size)
    sel = np.flatnonzero(light_idx < table.shape[0])
    rows = np.take(table, np.take(light_idx, sel), axis=0)
    spot = (rows[:, 0] > 0) & (rows[:, 2] >= -1)
    if not spot.any():
        return None
    from .shading import spot_factor
    s = sel[spot]
    cos_axis = np.sum(direction[s] * rows[spot, 4:7], axis=1).astype(np.float32)
    out[s] = spot_factor(cos_axis, rows[spot, 2].copy(), rows[spot, 3].copy())
    return out


def node_has_factor(forest, lights) -> np.ndarray | None:
    """(K,) bool per forest node: some oriented light below it has a
    factor (its lower bound must be 0), or None when none has. Vectorised:
    the leaves' flags, then OR over the children, one numpy pass per tree
    level until nothing changes."""
    table = factor_table(lights)
    if table is None:
        return None
    from .scene import LIGHT_KINDS
    owned = table[:, 0] > 0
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
