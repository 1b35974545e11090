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
on (as area lights', specular.area_radiance).

A sun of angle > 0 is a disk of the sky seen by the rays that escape and
that its Ray Visibility names (shade_background.h integrate_distant_lights,
only with Multiple Importance on; measured: camera off by default, glossy
on), of uniform radiance L = E / (pi sin^2(angle / 2)) within
cos(angle / 2) of its direction (measured: 3 W/m^2 at 10 deg reads 125.71,
at 4 deg 784.03, E / (pi sin^2) to 5 digits; the cap's irradiance at
normal incidence pi sin^2(half) L is then E).
"""

from __future__ import annotations

import numpy as np

from .shading import spot_factor

# (ray, shape) pairs tested per step
PAIRS_PER_STEP = 1 << 20


def sphere_radiance(scene, origin, direction, tmax, ray_kind) -> np.ndarray:
    """(R,3) float64 radiance of the point/spot lights' shapes that R rays
    (origin, direction (R,3), unit directions) cross before tmax (R,);
    ray_kind (R,) int AREA_* bit of each ray (the light's visibility must
    include it).

    With w = c - o, the distance along the ray to the centre t_c = dot(w, d):
        sphere:  h2 = |w|^2 - t_c^2 <= r^2, t = t_c - sqrt(r^2 - h2)
                 (t_c + sqrt(...) from inside);
        disk (normal (o - c) / |o - c|):  t = |w|^2 / t_c (t_c > 0),
                 inside: |o + t d - c|^2 <= r^2."""
    n_rays = origin.shape[0]
    out = np.zeros((n_rays, 3))
    centre = getattr(scene, "sphere_center", None)
    n_shapes = 0 if centre is None else centre.shape[0]
    if n_shapes == 0 or n_rays == 0:
        return out
    c = centre.astype(np.float64)
    r2 = scene.sphere_radius.astype(np.float64) ** 2
    disk = scene.sphere_disk.astype(bool)
    spot = scene.sphere_spot_cos_half >= -1
    step = max(1, PAIRS_PER_STEP // n_shapes)
    for a0 in range(0, n_rays, step):
        a1 = min(n_rays, a0 + step)
        o = origin[a0:a1].astype(np.float64)
        d = direction[a0:a1].astype(np.float64)
        oc = (o * o).sum(1)[:, None] - 2 * o @ c.T + (c * c).sum(1)[None, :]     # |w|^2 (r, Ns)
        tc = d @ c.T - (o * d).sum(1)[:, None]                                 # dot(w, d)
        h2 = oc - tc * tc                                 # squared distance of the ray's line to c
        # ahead of the origin, or (points) around it from inside the sphere;
        # a spot is one-sided (spot_light_intersect: dot(d, o - c) < 0)
        ok = ((tc > 0) | ((oc < r2[None, :]) & ~spot[None, :])) & (h2 <= r2[None, :])
        ok &= (scene.sphere_visibility[None, :] & ray_kind[a0:a1, None]) != 0
        if not ok.any():
            continue
        ri, k = np.nonzero(ok)
        tci, h2i, oci = tc[ri, k], h2[ri, k], oc[ri, k]
        inside = oci < r2[k]
        root = np.sqrt(np.maximum(r2[k] - h2i, 0.0))
        t_sphere = np.where(inside, tci + root, tci - root)
        with np.errstate(divide="ignore"):
            t_disk = oci / tci
        # the disk: |q - c|^2 = t^2 - 2 t t_c + |w|^2 with t = |w|^2 / t_c
        on_disk = t_disk * t_disk - 2 * t_disk * tci + oci <= r2[k]
        t = np.where(disk[k], t_disk, t_sphere)
        hit = np.where(disk[k], on_disk, True) & (t > 0) & (t < tmax[a0:a1][ri])
        ri, k, inside = ri[hit], k[hit], inside[hit]
        if ri.size == 0:
            continue
        w = np.ones(ri.size)
        s = np.flatnonzero(spot[k] & ~(inside & ~disk[k]))
        if s.size:
            # cone factor towards the ray's origin: cos_axis = dot(-d, axis)
            cos_axis = -(d[ri[s]] * scene.sphere_spot_axis[k[s]].astype(np.float64)).sum(1)
            w[s] = spot_factor(cos_axis.astype(np.float32), scene.sphere_spot_cos_half[k[s]].copy(),
                               scene.sphere_spot_blend[k[s]].copy())
        for ch in range(3):
            out[a0:a1, ch] += np.bincount(ri, weights=w * scene.sphere_radiance[k, ch].astype(np.float64),
                                          minlength=a1 - a0)
    return out


def sun_radiance(scene, direction, ray_kind) -> np.ndarray:
    """(R,3) float64 radiance of the suns' disks seen along R escaping rays
    (direction (R,3) unit; ray_kind (R,) AREA_* bits): the sum over the
    suns with dot(d, sun) >= cos_half whose visibility includes the ray's."""
    n_rays = direction.shape[0]
    out = np.zeros((n_rays, 3))
    sun = getattr(scene, "sun_direction", None)
    if sun is None or sun.shape[0] == 0 or n_rays == 0:
        return out
    cos = direction.astype(np.float64) @ sun.astype(np.float64).T                  # (R, Nu)
    seen = (cos >= scene.sun_cos_half[None, :]) & ((scene.sun_visibility[None, :] & ray_kind[:, None]) != 0)
    return seen.astype(np.float64) @ scene.sun_radiance.astype(np.float64)
