"""Point and spot lights' shapes as rays see them (Scene.sphere_*).

Cycles 5.0.1 intersects a point or spot light of radius r > 0 with the
rays that its Ray Visibility names (kernel/light/light.h lights_intersect,
point.h point_light_intersect; measured: the light objects' defaults are
camera off, glossy and transmission on, as area lights'): with Soft Falloff
(Blender's default) a disk of radius r through the light's centre facing the
ray's origin, without it the sphere of radius r. The shape's radiance is
uniform (measured: a 100 W light of radius 0.2 m reads 63.33 =
P / (4 pi * pi r^2) in the direct view, through a mirror, any ray kind), a
spot's multiplied by its cone's smoothstep in the direction from the light
to the ray's origin (spot.h spot_light_sample_from_intersection:
spot_light_attenuation(-D); none from inside the sphere). Lights are no
occluders: a ray gathers every shape it crosses before its surface and goes
on (as area lights', specular.area_radiance). Each kind of ray is tested
against the shapes it sees only; many (ray, shape) pairs are narrowed down
by Embree over a bounding cube per shape (tools/bench/bench_light_shapes.py,
2,000 shapes x 100,000 glossy rays, one run on the shared machine: 0.39 s,
every pair 23.1 s; camera rays, which see none by default: 0.00 s, where
testing every pair first cost 6.2 s).

A sun of angle > 0 is a disk of the sky seen by the rays that escape and
that its Ray Visibility names (shade_background.h integrate_distant_lights,
only with Multiple Importance on; measured: camera off by default, glossy
on), of uniform radiance L = E / (pi sin^2(angle / 2)) within
cos(angle / 2) of its direction (measured: 3 W/m^2 at 10 deg reads 125.71,
at 4 deg 784.03, E / (pi sin^2) to 5 digits; the cap's irradiance at
normal incidence pi sin^2(half) L is then E).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .shading import spot_factor

# (ray, shape) pairs tested per step of the direct search
PAIRS_PER_STEP = 1 << 20
# Above this many (ray, shape) pairs the candidates come from Embree (rays
# against a bounding cube per shape) instead of testing every pair.
DIRECT_PAIRS = 1 << 18
# Bounding cubes crossed per ray at most (two hits each) before giving up
MAX_CUBE_HITS = 64

# The 12 triangles of the unit cube [-1, 1]^3, outward normals, as corner indices
_CUBE_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
_CUBE_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                        [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])

def sphere_radiance(scene, origin, direction, tmax, ray_kind, direct: bool | None = None,
                    receiver=None) -> np.ndarray:
    """(R,3) float64 radiance of the point/spot lights' shapes that R rays
    (origin, direction (R,3), unit directions) cross before tmax (R,);
    ray_kind (R,) int AREA_* bit of each ray (the light's visibility must
    include it). Each kind of ray is tested against the shapes it sees only
    (camera rays against none, by default); the (ray, shape) pairs to test
    come from every pair when there are few (direct, None: at most
    DIRECT_PAIRS), else from Embree (_candidates). See _pair_radiance.
    receiver (R,) int or None: the object each ray left (-1: a camera ray);
    light linking hides a shape from the rays of the objects its light does
    not light, as Cycles' light_link_light_match for rays leaving a surface
    (the shape's set: its sphere's oriented lights', Scene.sphere_first)."""
    n_rays = origin.shape[0]
    out = np.zeros((n_rays, 3))
    centre = getattr(scene, "sphere_center", None)
    if centre is None or centre.shape[0] == 0 or n_rays == 0:
        return out
    linked = _linked_receives(scene) if receiver is not None else None
    ray_kind = np.asarray(ray_kind)
    for kind in np.unique(ray_kind):
        shapes = np.flatnonzero((scene.sphere_visibility & int(kind)) != 0)
        if shapes.size == 0:
            continue
        rows = np.flatnonzero(ray_kind == kind)
        o = origin[rows].astype(np.float64)
        d = direction[rows].astype(np.float64)
        t_end = tmax[rows].astype(np.float64)
        use_direct = rows.size * shapes.size <= DIRECT_PAIRS if direct is None else direct
        if use_direct:
            # every pair, narrowed to the rays whose line passes within r of
            # the centre ahead (or around) of the origin, as (r, S) matrices
            c = scene.sphere_center[shapes].astype(np.float64)
            r2 = scene.sphere_radius[shapes].astype(np.float64) ** 2
            step = max(1, PAIRS_PER_STEP // shapes.size)
            for a0 in range(0, rows.size, step):
                a1 = min(rows.size, a0 + step)
                oc = (o[a0:a1] ** 2).sum(1)[:, None] - 2 * o[a0:a1] @ c.T + (c * c).sum(1)[None, :]
                tc = d[a0:a1] @ c.T - (o[a0:a1] * d[a0:a1]).sum(1)[:, None]
                near = ((tc > 0) | (oc < r2[None, :])) & (oc - tc * tc <= r2[None, :] * (1 + 1e-9) + 1e-12)
                ri, j = np.nonzero(near)
                _accumulate(scene, o, d, t_end, ri + a0, shapes[j], out, rows, linked, receiver)
        else:
            ri, k = _candidates(scene, shapes, o, d, t_end)
            _accumulate(scene, o, d, t_end, ri, k, out, rows, linked, receiver)
    return out


@dataclasses.dataclass
class LinkedShapes:
    """Light linking of the lights' shapes: shape_set (N,) int32 the light
    set of each shape (-1: none known, seen by every ray); receives (S+1,
    O+1) bool of lightsets.LightSets (column O: no object)."""
    shape_set: np.ndarray
    receives: np.ndarray

    def sees(self, k, obj):
        """(P,) bool: shape k (P,) is seen by a ray leaving object obj (P,)
        (-1: a camera ray, which sees it)."""
        obj = np.where(obj < 0, self.receives.shape[1] - 1, obj)
        s = self.shape_set[k]
        return (s < 0) | self.receives[np.maximum(s, 0), obj]


def linked_receives(scene, oriented_light, kind: str = "oriented") -> LinkedShapes | None:
    """The LinkedShapes of shapes whose light is the light oriented_light
    (N,) int (-1 none) of that kind, or None when light linking excludes
    no object (or no shape has a light)."""
    from .lightsets import LightSets
    rules = LightSets.of(scene)
    if rules is None or rules.receives is None or oriented_light is None:
        return None
    oriented_light = np.asarray(oriented_light)
    own = oriented_light >= 0
    shape_set = np.full(oriented_light.shape[0], -1, np.int32)
    shape_set[own] = rules.set_of[kind][oriented_light[own]]
    return LinkedShapes(shape_set, rules.receives)


def _linked_receives(scene):
    """linked_receives of the spheres (their first oriented light when they
    have any)."""
    first = getattr(scene, "sphere_first", None)
    count = getattr(scene, "sphere_count", None)
    if first is None or count is None:
        return None
    return linked_receives(scene, np.where(count > 0, first, -1))


def _accumulate(scene, o, d, t_end, ri, k, out, rows, linked=None, receiver=None):
    """out[rows[ri]] += the radiance of the pairs (ri, k) that hit (and
    that light linking lets the ray's receiver see: linked, _linked_receives)."""
    ri, k, w = _pair_radiance(scene, o, d, t_end, ri, k)
    if linked is not None and ri.size:
        ok = linked.sees(k, np.asarray(receiver)[rows[ri]])
        ri, k, w = ri[ok], k[ok], w[ok]
    if ri.size:
        for ch in range(3):
            out[rows, ch] += np.bincount(ri, weights=w * scene.sphere_radiance[k, ch].astype(np.float64),
                                         minlength=rows.size)


def _pair_radiance(scene, o, d, t_end, ri, k):
    """The (ray ri, shape k) pairs whose ray crosses the shape before
    t_end: (ri, k, cone factor w) of those. o, d (R,3) float64.

    With w = c - o, the distance along the ray to the centre t_c = dot(w, d):
        sphere:  h2 = |w|^2 - t_c^2 <= r^2, t = t_c - sqrt(r^2 - h2)
                 (t_c + sqrt(...) from inside);
        disk (normal (o - c) / |o - c|):  t = |w|^2 / t_c (t_c > 0),
                 inside: |o + t d - c|^2 <= r^2."""
    c = scene.sphere_center[k].astype(np.float64)
    r2 = scene.sphere_radius[k].astype(np.float64) ** 2
    disk = scene.sphere_disk[k].astype(bool)
    spot = scene.sphere_spot_cos_half[k] >= -1
    wv = c - o[ri]
    dd = d[ri]
    oc = (wv * wv).sum(1)                                  # |w|^2
    tc = (wv * dd).sum(1)                                  # dot(w, d)
    h2 = oc - tc * tc                                      # squared distance of the ray's line to c
    inside = oc < r2
    # ahead of the origin, or (points) around it from inside the sphere;
    # a spot is one-sided (spot_light_intersect: dot(d, o - c) < 0)
    ok = ((tc > 0) | (inside & ~spot)) & (h2 <= r2)
    root = np.sqrt(np.maximum(r2 - h2, 0.0))
    t_sphere = np.where(inside, tc + root, tc - root)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_disk = oc / tc
    # the disk: |q - c|^2 = t^2 - 2 t t_c + |w|^2 with t = |w|^2 / t_c
    on_disk = t_disk * t_disk - 2 * t_disk * tc + oc <= r2
    t = np.where(disk, t_disk, t_sphere)
    hit = ok & np.where(disk, on_disk, True) & (t > 0) & (t < t_end[ri])
    ri, k, inside, disk, spot, dd = ri[hit], k[hit], inside[hit], disk[hit], spot[hit], dd[hit]
    w = np.ones(ri.size)
    s = np.flatnonzero(spot & ~(inside & ~disk))
    if s.size:
        # cone factor towards the ray's origin: cos_axis = dot(-d, axis)
        cos_axis = -(dd[s] * scene.sphere_spot_axis[k[s]].astype(np.float64)).sum(1)
        w[s] = spot_factor(cos_axis.astype(np.float32), scene.sphere_spot_cos_half[k[s]].copy(),
                           scene.sphere_spot_blend[k[s]].copy())
    return ri, k, w


# Cube tracers of recent scenes' shapes, by (id of the sphere_center array,
# the shapes): held here, not on the scene (which is pickled for worker
# processes; an Embree scene cannot be), checked by a weak reference.
_CUBE_TRACERS: dict = {}
_CUBE_TRACERS_KEPT = 4


def _cube_tracer(scene, shapes):
    """An Embree tracer over a bounding cube (half size 1.001 r) of each of
    ``shapes`` (kept for the last few scenes, _CUBE_TRACERS)."""
    import weakref
    key = (id(scene.sphere_center), shapes.tobytes())
    entry = _CUBE_TRACERS.get(key)
    if entry is not None and entry[0]() is scene.sphere_center:
        return entry[1]
    from .raytrace import Tracer
    c = scene.sphere_center[shapes].astype(np.float64)
    r = 1.001 * scene.sphere_radius[shapes].astype(np.float64)
    corners = c[:, None, :] + r[:, None, None] * _CUBE_CORNERS[None]          # (S,8,3)
    tris = corners[:, _CUBE_FACES]                                               # (S,12,3,3)
    tracer = Tracer(tris.reshape(-1, 3, 3).astype(np.float32), threads=1)
    while len(_CUBE_TRACERS) >= _CUBE_TRACERS_KEPT:
        _CUBE_TRACERS.pop(next(iter(_CUBE_TRACERS)))
    _CUBE_TRACERS[key] = (weakref.ref(scene.sphere_center), tracer)
    return tracer


def _candidates(scene, shapes, o, d, t_end):
    """(ri, k): the (ray, shape) pairs whose shape's bounding cube the ray
    enters before t_end (or starts in), found by tracing the rays against
    the cubes (Embree closest hits, each ray continued past every face it
    hits, up to 2 MAX_CUBE_HITS faces): a shape is a candidate where the ray
    hits a face of its cube, each pair once."""
    tracer = _cube_tracer(scene, shapes)
    n = o.shape[0]
    active = np.arange(n)
    t_off = np.zeros(n)
    out_r, out_k = [], []
    for step in range(2 * MAX_CUBE_HITS):
        if active.size == 0:
            break
        org = o[active] + d[active] * t_off[active, None]
        hits = tracer.intersect(org.astype(np.float32), d[active].astype(np.float32))
        t_hit = t_off[active] + hits.t.astype(np.float64)
        ok = (hits.tri >= 0) & np.isfinite(hits.t) & (t_hit < t_end[active])
        active, t_hit, tri = active[ok], t_hit[ok], hits.tri[ok]
        out_r.append(active)
        out_k.append(tri // 12)
        t_off[active] = t_hit + 1e-6 * (1.0 + t_hit)     # (past the face)
    if not out_r:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # each pair once (a cube crossed is hit twice, entering and leaving;
    # a ray starting inside a cube hits it once, leaving)
    pair = np.unique(np.concatenate(out_r).astype(np.int64) * shapes.size + np.concatenate(out_k))
    return pair // shapes.size, shapes[pair % shapes.size]


def sun_radiance(scene, direction, ray_kind, receiver=None) -> np.ndarray:
    """(R,3) float64 radiance of the suns' disks seen along R escaping rays
    (direction (R,3) unit; ray_kind (R,) AREA_* bits): the sum over the
    suns with dot(d, sun) >= cos_half whose visibility includes the ray's;
    receiver (R,) int or None: the object each ray left (-1: the camera),
    light linking hiding a sun from the objects it excludes (its set:
    Scene.sun_light's directional light)."""
    n_rays = direction.shape[0]
    out = np.zeros((n_rays, 3))
    sun = getattr(scene, "sun_direction", None)
    if sun is None or sun.shape[0] == 0 or n_rays == 0:
        return out
    cos = direction.astype(np.float64) @ sun.astype(np.float64).T                  # (R, Nu)
    seen = (cos >= scene.sun_cos_half[None, :]) & ((scene.sun_visibility[None, :] & ray_kind[:, None]) != 0)
    if receiver is not None:
        linked = linked_receives(scene, getattr(scene, "sun_light", None), "directional")
        if linked is not None:
            r, k = np.nonzero(seen)
            seen[r, k] = linked.sees(k, np.asarray(receiver)[r])
    return seen.astype(np.float64) @ scene.sun_radiance.astype(np.float64)
