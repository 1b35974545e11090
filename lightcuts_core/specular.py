"""Specular paths: camera rays continued through mirrors, glass and alpha,
as a wavefront over every ray of a render at once.

A camera ray that hits a surface (surface.evaluate_surface) splits its
throughput beta, with the surface's coverage ``alpha``, into

- a shading point of weight ``beta * alpha``: the diffuse and Phong lobes
  that Lightcuts (or the exact reference) shades with the lights. The
  weight is folded into the point's rho_d and rho_s (M is linear in them),
  so every consumer shades a weighted point as it shades a camera hit;
- the emission seen, ``beta * alpha * emission`` (both sides, as Cycles'
  emission closure);
- a mirror ray, ``beta * alpha * mirror``, along the reflection of the ray
  about the shading normal (a delta lobe: no light shades it, so nothing is
  counted twice);
- a dielectric (Cycles' sharp Glass BSDF, Principled transmission):
  with the Fresnel reflectance F = fresnel_dielectric(cos_i, eta),
  ``beta * alpha * (transmission_reflection_constant + transmission_reflection * F)``
  reflects (the constant: a tinted Principled glass's generalized Schlick
  Fresnel, surface.py) and
  ``beta * alpha * transmission * (1 - q F)`` refracts (Snell; eta = ior
  entering through the front face, 1 / ior leaving; total internal
  reflection refracts nothing; q = surface.SurfaceSample.transmission_
  fresnel, 0 for the Refraction BSDF, whose refraction takes no Fresnel);
- a rough dielectric (roughness above surface.MIRROR_ROUGHNESS:
  dielectric.py): its reflection is the point's GGX lobe (the glossy rays
  below); its refraction N = max(1, glossy_samples) rays at a path's first
  glossy or rough bounce (one later, through GLOSSY_ROULETTE), through
  microfacets sampled from the view's visible normals (GGX or Beckmann,
  SurfaceSample.transmission_distribution), each of weight
  ``beta * alpha * rough_transmission * (1 - q F(wo.h)) G2 / G1(wo) / N``
  (_rough_refraction_rays); the same BTDF is a transmission lobe that
  Lightcuts shades with the lights on the far side, a weighted point of its
  own (dielectric.transmission_points: Cycles' next-event estimation
  through the glass), so these rays gather what a glossy ray gathers
  (GlossyGather: emission and the world unless they are lights, no light's
  shape); where no lobe is made (dielectric.transmission_lobe_rows: a
  grazing view, an index near 1) they see what a refraction sees;
- a transparent ray, ``beta * (1 - alpha)``, straight on (alpha-cut cards,
  the Transparent BSDF);
- glossy rays (the glossy bounce, PathLimits.glossy_samples): from a GGX
  lobe rougher than a mirror (surface.MIRROR_ROUGHNESS), N reflection
  directions sampled from the lobe's visible normals
  (microfacet.sample_vndf; stratified: N-rooks over the two dimensions),
  each of weight ``beta * alpha * f cos / pdf / N`` =
  ``beta * alpha * F(wo.h) G2 / G1(wo) / N`` (microfacet.reflection_weight).
  The first glossy bounce of a path takes N rays, the later ones one each
  through a Russian roulette (GLOSSY_ROULETTE; the number of rays grows
  linearly with the bounces, not as N^k), but for one bounce per path
  inside a rough dielectric near total internal reflection
  (_inside_reflection): INSIDE_SPLIT rays of weight 1 / INSIDE_SPLIT each
  (splitting: the same expectation, less variance where the path leaves
  the glass near the critical angle, whose transmission lobe is sharp);
  each split ray goes on as a path (merging them back by a Russian
  roulette was measured and lost: docs/MATERIALS.md).
  Their random numbers are hashes
  of the seed, the sample's key (render.py: pixel and sample) and the
  branches the path took (_mix, _uniform): the same whatever the order of
  the wavefront or the pixels rendered. Where
  they hit, Lightcuts shades weighted secondary points as it does behind a
  mirror: light that reached the lobe by one bounce off the surroundings.
  The lobe's direct light is already Lightcuts' (its shading point's
  cut), so a glossy ray gathers no emission from what is represented as a
  light (a one-sample MIS that gives the whole weight to light sampling,
  which Cycles' NEE + MIS total equals): not the area, point and spot
  lights' shapes, not the suns' disks, not
  emissive surfaces when ``Scene.emission_as_lights`` (the add-on's
  export turns them into lights), not the world when
  ``Scene.world_as_lights`` (exported as directional lights); a mirror or
  glass bounce after it gathers again (lights seen through mirrors are no
  light's shading).

Filter Glossy (PathLimits.blur_glossy, Cycles' Light Paths > Caustics >
Filter Glossy; the rule in microfacet.py): every ray carries Cycles'
min_ray_pdf (inf at the camera; a glossy ray lowers it to its direction's
mixture pdf, _glossy_rays; mirror, glass and straight rays keep it), and
where a ray hits, the surface's glossy lobes are blurred to the alpha floor
0.5 sqrt(1 - min_ray_pdf / blur_glossy) where that root is real, before
near-specular lobes become mirrors (surface.SurfaceHit.alpha_floor): a
sharp metal seen in a rough glossy floor is a GGX lobe lit by the lights
there, as Cycles shades it. Lightcuts and the exact reference shade the
same blurred points. Glass is blurred too (surface._blurred_glass): a
rough dielectric's roughness is raised to sqrt(floor), a smooth one becomes
rough where that is above the mirror threshold; a rough refraction ray
lowers min_ray_pdf to its direction's pdf (dielectric.refraction_pdf).

The continued rays are traced together in the next round of the wavefront,
and so on until no ray is left. Bounce limits as Cycles counts them
(kernel/integrator/path_state.h): a mirror, dielectric or glossy-sampled
reflection counts a glossy bounce, a refraction (smooth or rough) a
transmission bounce, both count towards the
total ``max_bounces``; a straight-through ray counts a transparent bounce.
A ray whose bounce goes beyond a limit is still traced (a glossy ray only
when it can gather something, GlossyGather), but only gathers
the emission and background it sees (Cycles' "terminate after transparent":
a mirror under max_glossy_bounces = 0 still shows the lamps and the sky),
and shades nothing more.

Area lights' shapes (Scene.area_*) are seen by the rays their visibility
bits name (Cycles 5.0.1's defaults, measured: not by camera rays, by glossy
and transmission rays): a ray crossing a light's front face before its
surface gathers beta x the light's radiance and goes on (lights are no
occluders, as Cycles' shade_light advances the ray beyond them); so do
point and spot lights' spheres or disks (Scene.sphere_*, light_shapes.py).
Rays that escape see the suns' disks their visibility names (Scene.sun_*).

Rays that miss see the world background (``Scene.world_color``, or the
world's environment map, envmap.background_radiance) if the world's Ray
Visibility names them (``Scene.world_visibility``); a camera
ray's background seen through alpha-cut surfaces alone keeps the pixel
transparent (the pixel's alpha is 1 minus the weight that escapes that way).
Camera rays are clipped by the planes clip_start and clip_end along the
camera's view axis, as Cycles' camera does (kernel/camera/camera.h: the ray
starts at nearclip / z and ends at cliplength / z, z the direction's
component along the view axis).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .ambient_occlusion import Occluder
from . import dielectric, path_state
from .envmap import background_radiance
from .microfacet import concat_lobes
from .light_shapes import sphere_radiance, sun_radiance
from .scene import AREA_CAMERA, AREA_GLOSSY, AREA_TRANSMISSION
from .shading import ShadingPoints, luminance
from .shadow import point_offset
from .surface import SurfaceSample

# Cycles' path flags of a delta (mirror, smooth glass) bounce: path_state_next
# sets GLOSSY | SINGULAR for a LABEL_SINGULAR sample (path_state.py)
_SINGULAR_REFLECT = path_state.REFLECT | path_state.GLOSSY | path_state.SINGULAR
_SINGULAR_TRANSMIT = path_state.TRANSMIT | path_state.GLOSSY | path_state.SINGULAR

# (ray, area light) pairs tested per step
AREA_PAIRS_PER_STEP = 1 << 20

# Continued rays whose throughput luminance falls below this are dropped.
MIN_THROUGHPUT = 1e-6

# Glossy rays of a later bounce inside a rough dielectric near total internal
# reflection (_inside_reflection): INSIDE_SPLIT each, of weight 1 / INSIDE_SPLIT
# (after the roulette), once per path. Measured on beckmann_glass_pane's
# bottom edge (docs/MATERIALS.md, "Beckmann glass"; tools/bench/bench_pane_edge.py,
# seeds 0-7, 32 Glossy Samples): the paths' total internal reflection off
# the bottom face, then out through the back face near the critical angle;
# the row's brightest pixel 2.03-3.06 with one ray, 1.56-1.78 with 8,
# 1.58-2.10 with 4 (Cycles' row 1.63, its image 2.14; the spike bound
# 1.10 x 2.14 = 2.36), the row's mean as Cycles'. The spike is one lobe
# point's value, proportional to its path's weight: the largest 0.36-0.45
# with one ray, 0.107-0.115 with 4 (1 / 4 of it), 0.052-0.059 with 8. 4
# rays cost 0.66-0.68x the secondary points of 8 and 0.52-0.64x their CPU
# (docs/MATERIALS.md, "Merging the split rays back", fewer rays).
INSIDE_SPLIT = 4
# (from which reflection lobe Fresnel at the macro normal, F(n.wo), on: the
# reflection carries at least half the path; at IOR 1.5 from 41.5 deg inside
# on, the critical angle 41.8 deg)
INSIDE_SPLIT_FRESNEL = 0.5

# Russian roulette on the glossy rays after a path's first glossy bounce:
# such a ray goes on with probability p = min(1, w / GLOSSY_ROULETTE), w the
# largest channel of its bounce's weight F G2 / G1 (its throughput's
# shrink), and carries 1 / p more (unbiased). A dielectric layer's bounce
# (w ~ 0.04-0.2) mostly ends; a metal's or a glossy floor's goes on.
# Measured on the interior (docs/PERFORMANCE.md): the chains of
# Principled surfaces reflecting each other took 2/3 of the secondary
# points for 0.6% of the floor's light.
GLOSSY_ROULETTE = 0.5


@dataclasses.dataclass
class PathLimits:
    """Cycles' light-path bounce limits (Render Properties > Light Paths;
    defaults as Cycles'). Diffuse bounces are the VPLs' business
    (RenderSettings.indirect)."""

    max_bounces: int = 12
    glossy: int = 4
    transmission: int = 12
    transparent: int = 8
    # Glossy rays per shading point at a path's first glossy-sampled bounce
    # from a GGX lobe rougher than a mirror (module docstring; 0: none, the
    # lobe is lit by the lights alone); seed: their random numbers.
    glossy_samples: int = 0
    seed: int = 0
    # Cycles' Filter Glossy (Light Paths > Caustics, scene.cycles.blur_glossy,
    # default 1; 0: off): the glossy lobes a glossy ray hits are blurred
    # (microfacet.py, "Filter Glossy"; the module docstring).
    blur_glossy: float = 1.0

    def validate(self) -> "PathLimits":
        for name in ("max_bounces", "glossy", "transmission", "transparent"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} bounces must be >= 0, got {getattr(self, name)}")
        if int(self.glossy_samples) < 0:
            raise ValueError(f"glossy samples must be >= 0, got {self.glossy_samples}")
        b = float(self.blur_glossy)
        if not (b >= 0 and np.isfinite(b)):
            raise ValueError(f"blur_glossy (Filter Glossy) must be a finite number >= 0, got {self.blur_glossy}")
        return self


@dataclasses.dataclass
class CameraPaths:
    """What the camera rays of S samples found along their specular paths.

    sample    (P,)   int64 sample index of each shading point (sorted).
    primary   (P,)   bool: the point is its camera ray's first hit (the
                     others are reached through mirrors, glass or alpha).
    points    ShadingPoints (P,), their weights folded into rho_d and rho_s.
    emission  (S,3)  float64 emitted radiance seen (weighted).
    background (S,3) float64 world background seen (weighted).
    alpha     (S,)   float64 pixel coverage of each sample.
    rays      int    continuation rays traced (beyond the camera rays).
    camera_hit (H,)  int64 the samples whose camera ray hit a surface,
    camera_tri (H,)  the triangles hit, camera_points: their ShadingPoints
                     (unweighted; the data passes, aovs.py).
    """

    sample: np.ndarray
    primary: np.ndarray
    points: ShadingPoints
    emission: np.ndarray
    background: np.ndarray
    alpha: np.ndarray
    rays: int = 0
    camera_hit: np.ndarray | None = None
    camera_tri: np.ndarray | None = None
    camera_points: ShadingPoints | None = None
    # (S,) float64 weight of camera (and straight) rays that ended on a
    # holdout (lightsets.OBJECT_HOLDOUT; part of 1 - alpha), None: no holdouts
    holdout: np.ndarray | None = None
    # Shadow catchers (lightsets.OBJECT_CATCHER; shadow_catcher.py), None
    # without them: catcher (P,) bool the point is a camera (or straight)
    # ray's hit on a catcher; catcher_weight (S,) float64 the weight of
    # those rays (Cycles' matte transparency); catcher_background (S,3)
    # float64 the world behind them (Cycles' Background pass there).
    catcher: np.ndarray | None = None
    catcher_weight: np.ndarray | None = None
    catcher_background: np.ndarray | None = None
    # The VPL clamp's compensation points (clamp_compensation.py), None
    # without compensation: (P,) bool the point is one; all its light is
    # indirect light of its sample (the Indirect pass).
    compensation: np.ndarray | None = None


def fresnel_dielectric(cos_i: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance of a dielectric interface, Cycles'
    fresnel_dielectric_cos (kernel/closure/bsdf_util.h): cos_i (R,) the
    cosine of the incidence angle, eta (R,) = n_transmitted / n_incident.
    1 at total internal reflection.

        g = sqrt(eta^2 - 1 + c^2), A = (g - c) / (g + c),
        B = (c (g + c) - 1) / (c (g - c) + 1), F = A^2 (1 + B^2) / 2
    """
    c = np.abs(cos_i).astype(np.float64)
    g2 = eta.astype(np.float64) ** 2 - 1 + c * c
    g = np.sqrt(np.maximum(g2, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (g - c) / (g + c)
        b = (c * (g + c) - 1) / (c * (g - c) + 1)
        f = 0.5 * a * a * (1 + b * b)
    return np.where(g2 > 0, np.nan_to_num(f, nan=1.0), 1.0)


def camera_clip(scene, origin: np.ndarray, direction: np.ndarray):
    """Camera rays clipped as Cycles clips them: (origin moved to the near
    plane (R,3) float32, tmax (R,) float32 beyond which hits are clipped).
    Planes clip_start and clip_end along the view axis (-Z of the camera):
    t_near = clip_start / z, t_far = (clip_end - clip_start) / z from there,
    z = dot(direction, view axis). A panoramic camera clips along the ray
    (z = 1: Cycles' P += nearclip D, tmax = farclip - nearclip)."""
    if scene.camera_type == "PANO":
        origin = origin + direction * np.float32(scene.clip_start)
        tmax = np.full(origin.shape[0], scene.clip_end - scene.clip_start, np.float32)
        return np.ascontiguousarray(origin, np.float32), tmax
    m = np.asarray(scene.camera_to_world, np.float64)
    axis = -m[:3, 2] / np.linalg.norm(m[:3, 2])
    z = np.maximum(direction.astype(np.float64) @ axis, 1e-12)
    origin = origin + direction * (scene.clip_start / z)[:, None].astype(np.float32)
    tmax = ((scene.clip_end - scene.clip_start) / z).astype(np.float32)
    return np.ascontiguousarray(origin, np.float32), tmax


def area_radiance(scene, origin, direction, tmax, ray_kind, receiver=None) -> np.ndarray:
    """(R,3) float64 radiance of the area lights' shapes that R rays cross
    before tmax (R,) through their front faces; ray_kind (R,) int AREA_*
    bit of each ray (the lights' visibility must include it). receiver (R,)
    int or None: the object each ray left (-1: a camera ray); light linking
    hides a shape from the rays of the objects its light does not light
    (Cycles' light_link_light_match; its set: Scene.area_light's).

        t = dot(c - o, n) / dot(d, n) (dot(d, n) < 0: the front face),
        q = o + t d, a = dot(q - c, u) / |u|^2, b = dot(q - c, v) / |v|^2,
        inside: max(|a|, |b|) <= 1 (rectangle), a^2 + b^2 <= 1 (disk)."""
    n_rays = origin.shape[0]
    out = np.zeros((n_rays, 3))
    n_area = 0 if getattr(scene, "area_center", None) is None else scene.area_center.shape[0]
    if n_area == 0 or n_rays == 0:
        return out
    # only the rays of a kind some area light is seen by (camera rays: none by default)
    seen = np.flatnonzero((np.asarray(ray_kind) & int(np.bitwise_or.reduce(scene.area_visibility))) != 0)
    if seen.size < n_rays:
        if seen.size:
            out[seen] = area_radiance(scene, origin[seen], direction[seen], tmax[seen], ray_kind[seen],
                                      None if receiver is None else np.asarray(receiver)[seen])
        return out
    linked = None
    if receiver is not None:
        from .light_shapes import linked_receives
        linked = linked_receives(scene, getattr(scene, "area_light", None))
    c = scene.area_center.astype(np.float64)
    u = scene.area_u.astype(np.float64)
    v = scene.area_v.astype(np.float64)
    nrm = scene.area_normal.astype(np.float64)
    uu = (u * u).sum(1)
    vv = (v * v).sum(1)
    disk = scene.area_disk.astype(bool)
    step = max(1, AREA_PAIRS_PER_STEP // n_area)
    for a0 in range(0, n_rays, step):
        a1 = min(n_rays, a0 + step)
        o = origin[a0:a1].astype(np.float64)
        d = direction[a0:a1].astype(np.float64)
        dn = d @ nrm.T                                      # (r, A)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((c * nrm).sum(1)[None, :] - o @ nrm.T) / dn
        ok = (dn < 0) & (t > 0) & (t < tmax[a0:a1, None])
        ok &= (scene.area_visibility[None, :] & ray_kind[a0:a1, None]) != 0
        if not ok.any():
            continue
        r, k = np.nonzero(ok)
        q = o[r] + d[r] * t[r, k][:, None] - c[k]
        a = (q * u[k]).sum(1) / uu[k]
        b = (q * v[k]).sum(1) / vv[k]
        inside = np.where(disk[k], a * a + b * b <= 1, np.maximum(np.abs(a), np.abs(b)) <= 1)
        r, k = r[inside], k[inside]
        if linked is not None:
            keep = linked.sees(k, np.asarray(receiver)[a0:a1][r])
            r, k = r[keep], k[keep]
        for ch in range(3):
            out[a0:a1, ch] += np.bincount(r, weights=scene.area_radiance[k, ch].astype(np.float64),
                                          minlength=a1 - a0)
    return out


def _reflect(d, n):
    """d (R,3) mirrored about unit n (R,3): d - 2 dot(d, n) n."""
    return d - 2 * (d * n).sum(1, keepdims=True) * n


def _scaled(points: ShadingPoints, weight: np.ndarray) -> ShadingPoints:
    """points with rho_d and rho_s multiplied by weight (P,3)."""
    return points.scaled(weight)


def _concat_points(parts: list) -> ShadingPoints:
    """The points of ``parts`` in order; the smooth normals (normal and bump
    maps' shadowing term, shading.bump_shadowing) follow, a part without
    them contributing its shading normal (unmapped)."""
    names = ShadingPoints._ARRAYS
    if not parts:
        return ShadingPoints(*(np.zeros((0, 3) if n != "exponent" else (0,), np.float32) for n in names))
    smooth = None
    if any(p.smooth_normal is not None for p in parts):
        smooth = np.concatenate([p.normal if p.smooth_normal is None else p.smooth_normal for p in parts])
    obj = None
    if any(p.object is not None for p in parts):   # (-1: unknown, lit by every light)
        obj = np.concatenate([np.full(len(p), -1, np.int32) if p.object is None else p.object for p in parts])
    ggx = None
    if any(p.ggx is not None for p in parts):
        ggx = concat_lobes([len(p) if p.ggx is None else p.ggx for p in parts])
    return ShadingPoints(*(np.concatenate([getattr(p, n) for p in parts]) for n in names), smooth_normal=smooth,
                         object=obj, ggx=ggx)


def trace_camera_paths(scene, tracer, tri_normal_geo, origin, direction, surface_points,
                       limits: PathLimits | None = None, offset: float = 0.0,
                       valid: np.ndarray | None = None, sample_key: np.ndarray | None = None,
                       differentials: tuple | None = None) -> CameraPaths:
    """Trace S camera rays (origin, direction (S,3) float32, one per sample)
    and their specular continuations as a wavefront (module docstring).
    surface_points: render.surface_points (hits -> ShadingPoints and the
    SurfaceSample). offset: shadow.shadow_offset, the ray-length term of
    the distance continued rays start off the surface (shadow.point_offset). valid (S,) bool: the samples that have a ray
    (None: all); the others are not traced (no light, no background: black
    and, as Cycles 5.0.1 leaves them, measured, alpha 1 with the film
    transparent or not: a panoramic camera's pixels outside its image circle).
    sample_key (S,) int64: each sample's key for the glossy rays' random
    numbers (None: its index; render.py: pixel x spp + sample).
    differentials: (dP_0 (S,), dD (S,)) the camera rays' compact ray
    differentials (ray_differentials.camera_differentials) or None: each
    hit then gets dP = dP_0 + dD * (the path's length from the camera), as
    Cycles carries them along specular and transparent continuations."""
    limits = (limits or PathLimits()).validate()
    # (the Ambient Occlusion node's rays at every hit: ambient_occlusion.py)
    occluder = Occluder(tracer, max(float(offset), 1e-6), scene.tri_vertices, scene.tri_normals,
                        getattr(scene, "tri_object", None))
    n_samples = origin.shape[0]
    emission = np.zeros((n_samples, 3))
    background = np.zeros((n_samples, 3))
    escaped = np.zeros(n_samples)       # weight of camera rays leaving through alpha only
    world = np.asarray(scene.world_color, np.float64)

    # The wavefront: one row per ray in flight.
    sample = np.arange(n_samples, dtype=np.int64) if valid is None else np.flatnonzero(valid)
    n_rays = sample.size
    beta = np.ones((n_rays, 3))
    glossy = np.zeros(n_rays, np.int64)
    transmission = np.zeros(n_rays, np.int64)
    transparent = np.zeros(n_rays, np.int64)
    bounces = np.zeros(n_rays, np.int64)
    shade = np.ones(n_rays, bool)        # within the limits: shading points
    straight = np.ones(n_rays, bool)     # camera ray or alpha continuations only
    kind = np.full(n_rays, AREA_CAMERA, np.int32)   # which rays see which area lights
    # Cycles' path flags of each ray (path_state.py: what Light Path reads at its hit)
    ray_flags = np.full(n_rays, path_state.CAMERA, np.uint32)
    sees = np.ones(n_rays, bool)         # gathers what is represented as lights (not a glossy ray)
    # 0: the path has not split yet; 1: it took its N glossy (or rough
    # refraction) rays; 2: and its INSIDE_SPLIT rays inside a dielectric
    split = np.zeros(n_rays, np.int8)
    # Cycles' min_ray_pdf of each ray's path (Filter Glossy: microfacet.py):
    # inf at the camera, the least pdf of its glossy rays since
    min_pdf = np.full(n_rays, np.inf)
    from .microfacet import blur_alpha, filter_glossy
    filter_value = filter_glossy(limits.blur_glossy)
    glossy_gather = _glossy_gather(scene)
    # each ray's path id (hashes of the seed, the sample's key and the
    # branches taken): the glossy rays' random numbers, whatever the order
    # of the wavefront or the pixels rendered (a border render's pixels are
    # the full frame's)
    keys = np.arange(n_samples, dtype=np.int64) if sample_key is None else np.asarray(sample_key, np.int64)
    path = _mix(_mix(np.full(n_samples, int(limits.seed) & 0xFFFFFFFF, np.uint64), keys.astype(np.uint64)),
                _PATH_CAMERA)[sample]
    camera = True
    first = (np.zeros(0, np.int64), np.zeros(0, np.int32), _concat_points([]))
    if valid is not None:
        origin, direction = origin[sample], direction[sample]
    org, tmax = camera_clip(scene, origin, direction)
    dirn = np.ascontiguousarray(direction, np.float32)
    # each ray's distance from the camera to its origin (the near clip's
    # offset first: Cycles' ray->dP += nearclip ray->dD), for the hits' dP
    travelled = None
    if differentials is not None:
        dp0, dd = (np.asarray(a, np.float64)[sample] for a in differentials)
        travelled = np.linalg.norm(org.astype(np.float64) - np.asarray(origin, np.float64), axis=1)
    point_parts, sample_parts, primary_parts = [], [], []
    rays = 0

    from .lightsets import LightSets, subset_tracer
    rules = LightSets.of(scene)
    camera_tracer = None   # (objects the camera does not see: lightsets.OBJECT_CAMERA)
    if rules is not None and rules.camera_mask is not None:
        camera_tracer = subset_tracer(tracer, rules.camera_mask)
    holdout = None if rules is None else rules.holdout_mask   # (lightsets.OBJECT_HOLDOUT)
    held_weight = np.zeros(n_samples) if holdout is not None else None
    catcher = None if rules is None else rules.catcher_mask   # (lightsets.OBJECT_CATCHER)
    catcher_parts = []
    catcher_weight = np.zeros(n_samples) if catcher is not None else None
    catcher_background = np.zeros((n_samples, 3)) if catcher is not None else None
    # (objects glossy / transmission rays do not see: lightsets.OBJECT_NO_GLOSSY, _NO_TRANSMISSION)
    kind_tracers = {} if rules is None else {k: subset_tracer(tracer, m) for k, m in (
        (AREA_GLOSSY, rules.glossy_mask), (AREA_TRANSMISSION, rules.transmission_mask)) if m is not None}
    # the object each ray left (-1: the camera), for light linking of the
    # lights' shapes (light_shapes.sphere_radiance); None: no linking
    receiver = None
    if rules is not None and rules.receives is not None and scene.tri_object is not None:
        receiver = np.full(sample.size, -1, np.int64)
    while sample.size:
        hits = _intersect(tracer, camera_tracer, org, dirn, straight)
        if kind_tracers:
            _retrace_by_kind(hits, kind_tracers, org, dirn, kind, straight)
        if not camera:
            rays += sample.size
        if camera:
            hits.t[hits.t > tmax] = np.inf
        hits.tri[~np.isfinite(hits.t)] = -1
        # Area, point and spot lights crossed before the surface (or the clip plane).
        # (glossy rays see none: the lights shade their lobe)
        t_end = np.minimum(hits.t, tmax) if camera else hits.t
        seen_kind = np.where(sees, kind, 0).astype(np.int32)
        seen = (area_radiance(scene, org, dirn, t_end, seen_kind, receiver=receiver)
                + sphere_radiance(scene, org, dirn, t_end, seen_kind, receiver=receiver))
        lit_rays = np.flatnonzero(seen.max(1) > 0)
        if lit_rays.size:
            np.add.at(emission, sample[lit_rays], beta[lit_rays] * seen[lit_rays])
        if holdout is not None:
            # Holdouts: the ray ends; a camera (or straight) ray leaves its
            # share of the pixel transparent (Cycles' object holdout).
            held = np.flatnonzero(hits.tri >= 0)
            held = held[holdout[hits.tri[held]]]
            if held.size:
                s = held[straight[held]]
                np.add.at(escaped, sample[s], beta[s].mean(1))
                np.add.at(held_weight, sample[s], beta[s].mean(1))
                hits.tri[held] = -2      # (neither a miss nor a hit)
        missed = hits.tri == -1
        # Misses: the world background.
        if missed.any():
            m = np.flatnonzero(missed)
            # (seen by the rays the world's Ray Visibility names; by glossy
            # rays only when the world is no lights, GlossyGather)
            seen_bg = (int(getattr(scene, "world_visibility", 7)) & kind[m]) != 0
            if not glossy_gather.background:
                seen_bg &= sees[m]
            np.add.at(background, sample[m], beta[m] * seen_bg[:, None]
                      * (world if getattr(scene, "world_env_image", None) is None
                         else background_radiance(scene, dirn[m], ray_flags[m])))   # (its ray kind's map)
            left = None if receiver is None else receiver[m]
            np.add.at(emission, sample[m], beta[m] * sun_radiance(scene, dirn[m], seen_kind[m], left))   # suns' disks
            s = m[straight[m]]
            np.add.at(escaped, sample[s], beta[s].mean(1))
        # Filter Glossy: the hits' lobes get the alpha floor of their path
        # (0.5 sqrt(1 - filter_glossy min_ray_pdf) where that is < 1)
        floor = blur_alpha(filter_value, min_pdf)
        # (the rays' path state at their hits, for Light Path: ray length the hit's t)
        state = path_state.PathState(ray_flags, bounces.astype(np.int32), np.zeros(ray_flags.size, np.int32),
                                     glossy.astype(np.int32), transmission.astype(np.int32),
                                     transparent.astype(np.int32), np.asarray(hits.t, np.float32))
        # (differential_transfer_compact: dP = dP_0 + dD (travelled + t))
        ray_dp = None if travelled is None else dp0 + dd * (travelled + np.where(np.isfinite(hits.t), hits.t, 0.0))
        if floor.any():
            hit, points, surf = surface_points(scene, tri_normal_geo, org, dirn, hits, alpha_floor=floor,
                                               path=state, occluder=occluder, dP=ray_dp, min_ray_pdf=min_pdf)
        else:
            hit, points, surf = surface_points(scene, tri_normal_geo, org, dirn, hits, path=state,
                                               occluder=occluder, dP=ray_dp, min_ray_pdf=min_pdf)
        if camera:
            first = (sample[hit], hits.tri[hit], points)
        if hit.size == 0:
            break
        hs, hb = sample[hit], beta[hit]
        alpha = surf.alpha.astype(np.float64)
        coverage = hb * alpha[:, None]
        # Emission seen: beta alpha L_e.
        lit = np.flatnonzero(surf.emission.max(1) > 0)
        if lit.size and not glossy_gather.emission:
            lit = lit[sees[hit][lit]]
        if lit.size and receiver is not None and getattr(scene, "object_emission_set", None) is not None:
            # light linking: an emitter is not seen by the rays leaving the
            # objects its set does not light (Cycles' light_link_object_match)
            from .light_shapes import LinkedShapes
            tri_object = np.asarray(scene.tri_object, np.int64)
            lit = lit[LinkedShapes(np.asarray(scene.object_emission_set), rules.receives).sees(
                tri_object[hits.tri[hit][lit]], receiver[hit][lit])]
        if lit.size:
            np.add.at(emission, hs[lit], coverage[lit] * surf.emission[lit])
        # Shading points: beta alpha (rho_d, rho_s).
        sh = np.flatnonzero(shade[hit] & ((points.diffuse.max(1) > 0) | (points.specular.max(1) > 0))
                            & (alpha > 0))
        if sh.size:
            point_parts.append(_scaled(points.take(sh), coverage[sh]))
            sample_parts.append(hs[sh])
            primary_parts.append(np.full(sh.size, camera))
            if catcher is not None:
                catcher_parts.append(straight[hit][sh] & catcher[hits.tri[hit][sh]])
        entering = (tri_normal_geo[hits.tri[hit]] * dirn[hit]).sum(1) < 0
        # Rough dielectrics' transmission lobes: points of their own on the
        # far side, lit by the lights behind the glass (dielectric.py)
        lit_transmission = dielectric.transmission_lobe_rows(points, surf, entering) & shade[hit] & (alpha > 0)
        bt = np.flatnonzero(lit_transmission)
        if bt.size:
            point_parts.append(_scaled(dielectric.transmission_points(points, surf, entering, bt), coverage[bt]))
            sample_parts.append(hs[bt])
            primary_parts.append(np.zeros(bt.size, bool))
            if catcher is not None:
                catcher_parts.append(np.zeros(bt.size, bool))
        if catcher is not None:
            # Cycles' split at a camera (or straight) ray's catcher hit: its
            # weight average(beta) is the matte's transparency, the world
            # behind it the Background pass (shadow_catcher.py)
            c = np.flatnonzero(straight[hit] & catcher[hits.tri[hit]])
            if c.size:
                np.add.at(catcher_weight, hs[c], hb[c].mean(1))
                behind = (world if getattr(scene, "world_env_image", None) is None
                          else background_radiance(scene, dirn[hit[c]]))
                np.add.at(catcher_background, hs[c], hb[c] * behind)
        # Continued rays.
        # (the hits inside a rough dielectric near total internal reflection)
        boost = _inside_reflection(points, surf, entering)
        nxt = _continue(hit, entering, points, surf, coverage, hb, dirn, limits, offset,
                        glossy, transmission, transparent, bounces, shade, straight,
                        (sees, split, glossy_gather.any, path, min_pdf), lit_transmission, boost)
        if nxt is None:
            break
        (rows, new_beta, new_org, new_dir, counters, new_shade, new_straight, new_kind, new_sees, new_split,
         new_path, new_pdf, new_flags) = nxt
        new_flags = path_state.continued_flags(ray_flags[hit][rows], new_flags)
        keep = luminance(new_beta) > MIN_THROUGHPUT
        sample = hs[rows][keep]
        if travelled is not None:   # (a continued ray starts at its hit: keeps dD, from the hit's dP)
            travelled = (travelled + hits.t)[hit][rows][keep]
            dp0, dd = dp0[hit][rows][keep], dd[hit][rows][keep]
        beta = new_beta[keep]
        org = np.ascontiguousarray(new_org[keep], np.float32)
        dirn = np.ascontiguousarray(new_dir[keep], np.float32)
        glossy, transmission, transparent, bounces = (c[keep] for c in counters)
        shade, straight = new_shade[keep], new_straight[keep]
        sees, split, path = new_sees[keep], new_split[keep], new_path[keep]
        min_pdf = new_pdf[keep]
        ray_flags = new_flags[keep]
        kind = np.where(new_kind[keep] == 0, kind[hit][rows][keep], new_kind[keep]).astype(np.int32)
        if receiver is not None:   # (straight rays through alpha keep theirs)
            left = np.asarray(scene.tri_object, np.int64)[hits.tri[hit][rows][keep]]
            receiver = np.where(new_straight[keep], receiver[hit][rows][keep], left)
        camera = False

    points = _concat_points(point_parts)
    psample = np.concatenate(sample_parts) if sample_parts else np.zeros(0, np.int64)
    primary = np.concatenate(primary_parts) if primary_parts else np.zeros(0, bool)
    order = np.argsort(psample, kind="stable")    # (camera hits first within a sample)
    return CameraPaths(sample=psample[order], primary=primary[order], points=points.take(order),
                       emission=emission, background=background, alpha=np.clip(1.0 - escaped, 0.0, 1.0),
                       rays=rays, camera_hit=first[0], camera_tri=first[1], camera_points=first[2],
                       holdout=held_weight,
                       catcher=(np.concatenate(catcher_parts) if catcher_parts else np.zeros(0, bool))[order]
                       if catcher is not None else None,
                       catcher_weight=catcher_weight, catcher_background=catcher_background)


def _intersect(tracer, camera_tracer, org, dirn, straight):
    """Closest hits of the wavefront's rays: camera rays and their straight
    continuations through alpha (straight (R,) bool) through camera_tracer
    when some objects are hidden from the camera (None: all see them)."""
    if camera_tracer is None or not straight.any():
        return tracer.intersect(org, dirn)
    if straight.all():
        return camera_tracer.intersect(org, dirn)
    hits = tracer.intersect(org, dirn)
    s = np.flatnonzero(straight)
    cam = camera_tracer.intersect(org[s], dirn[s])
    for name in ("tri", "t", "u", "v"):
        getattr(hits, name)[s] = getattr(cam, name)
    return hits


def _retrace_by_kind(hits, kind_tracers: dict, org, dirn, kind, straight) -> None:
    """The hits of the rays of each kind in ``kind_tracers`` (AREA_GLOSSY,
    AREA_TRANSMISSION -> a tracer of the triangles those rays see), traced
    again through it in place (kind (R,) the rays' AREA_* kind; camera and
    straight rays are _intersect's)."""
    for ray_kind, sub in kind_tracers.items():
        r = np.flatnonzero((kind == ray_kind) & ~straight)
        if r.size:
            again = sub.intersect(org[r], dirn[r])
            for name in ("tri", "t", "u", "v"):
                getattr(hits, name)[r] = getattr(again, name)


def _continue(hit, entering, points: ShadingPoints, surf: SurfaceSample, coverage, beta, direction, limits,
              offset, glossy, transmission, transparent, bounces, shade, straight, gloss, lit_transmission=None,
              boost=None):
    """The rays that continue from the hits (rows index the hits): mirror
    and dielectric reflections, glossy rays, refractions and straight-through
    rays. entering (H,) bool: the ray hit the triangle's front face (its
    geometric normal against the ray). gloss: (sees, split (R,) int8 of the
    wavefront's rays (0: not split yet, 1: split, 2: split inside too), whether glossy rays beyond the limits gather anything,
    their path ids, their min_ray_pdf (R,)). lit_transmission (H,) bool or
    None: the hits whose rough refraction is a transmission lobe the lights
    shade (dielectric.transmission_lobe_rows): their refraction rays gather
    no light the lights stand for (as glossy rays). boost (H,) bool or None:
    the hits inside a rough dielectric near total internal reflection
    (_inside_reflection: their glossy rays split once per path). Returns
    None when there are none.
    A continued ray's min_ray_pdf is its parent's, a glossy ray's the least
    of it and its direction's pdf (mirror, glass and straight rays: Cycles'
    singular pdf 1e6 or a transparent bounce leaves it)."""
    d = direction[hit].astype(np.float64)
    n = points.normal.astype(np.float64)          # faced to the incoming side
    ng = points.geo_normal.astype(np.float64)     # faced to the incoming side
    x = points.position.astype(np.float64)
    g, tr, tp, b = glossy[hit], transmission[hit], transparent[hit], bounces[hit]
    alive = shade[hit]   # rays beyond a limit gather emission only (they stopped here)
    sees, split, glossy_gathers, path, min_pdf = gloss
    sees, split, path, min_pdf = sees[hit], split[hit], path[hit], min_pdf[hit]
    out = []   # (rows, beta, origin, direction, (g, tr, tp, b), shade, straight, kind, sees, split, path, pdf)

    def add(rows, w, dd, counters, within, is_straight, ray_kind, tag, ray_sees=True, ray_split=None,
            ray_pdf=None, flag=0):
        # The ray starts on its own line, just off the surface: at eps_x /
        # |cos| along its direction (eps_x = shadow.point_offset; at least eps_x off the plane up to
        # ~87 degrees from the normal), so its hits are those of the exact
        # ray (an origin pushed along the normal would move them).
        if rows.size:
            cos = np.abs((dd * ng[rows]).sum(1))
            o = x[rows] + dd * (point_offset(x[rows], offset) / np.maximum(cos, 0.05))[:, None]   # eps_x / |cos|
            child = _mix(path[rows], tag)
            out.append((rows, w, o, dd, counters, within, is_straight, ray_kind,
                        np.broadcast_to(ray_sees, rows.shape), split[rows] if ray_split is None else ray_split,
                        child, min_pdf[rows] if ray_pdf is None else np.minimum(min_pdf[rows], ray_pdf), flag))

    # Mirror reflection.
    mw = coverage * surf.mirror
    rows = np.flatnonzero(alive & (mw.max(1) > 0))
    if rows.size:
        r = _reflect(d[rows], n[rows])
        add(rows, mw[rows], r, (g[rows] + 1, tr[rows], tp[rows], b[rows] + 1),
            (g[rows] + 1 <= limits.glossy) & (b[rows] + 1 <= limits.max_bounces), False, AREA_GLOSSY,
            _PATH_MIRROR, flag=_SINGULAR_REFLECT)

    # Dielectric: Fresnel reflection and refraction.
    tw = coverage * surf.transmission
    rc = getattr(surf, "transmission_reflection_constant", None)
    rows = np.flatnonzero(alive & ((tw.max(1) > 0)
                                   | (getattr(surf, "transmission_reflection", surf.transmission).max(1) > 0)))
    if rows.size:
        dd, nn = d[rows], n[rows]
        ior = surf.ior[rows].astype(np.float64)
        eta = np.where(entering[rows], ior, 1.0 / ior)        # n_t / n_i
        cos_i = np.clip(-(dd * nn).sum(1), 0.0, 1.0)
        f = fresnel_dielectric(cos_i, eta)
        # (1 - q F): q the part of the refraction taking Fresnel (surface.py)
        tf = getattr(surf, "transmission_fresnel", None)
        qf = f if tf is None else f * tf[rows].astype(np.float64)
        # Reflection: constant + F of the interface's reflection weight
        # (Glass BSDF: its colour, as the refraction's, no constant;
        # Principled: Cycles' generalized Schlick R = (1 - k) + k F per
        # channel, surface.py; at total internal reflection F = 1, R = all)
        rw = coverage * getattr(surf, "transmission_reflection", surf.transmission)
        r_weight = rw[rows] * f[:, None]
        if rc is not None:
            r_weight = np.maximum(r_weight + coverage[rows] * rc[rows], 0)
        add(rows, r_weight, _reflect(dd, nn),
            (g[rows] + 1, tr[rows], tp[rows], b[rows] + 1),
            (g[rows] + 1 <= limits.glossy) & (b[rows] + 1 <= limits.max_bounces), False, AREA_GLOSSY,
            _PATH_REFLECT, flag=_SINGULAR_REFLECT)
        # Refraction (Snell): t = d / eta + (cos_i / eta - cos_t) n.
        sin2_t = (1 - cos_i ** 2) / eta ** 2
        ok = sin2_t < 1
        if ok.any():
            k = np.flatnonzero(ok)
            cos_t = np.sqrt(1 - sin2_t[k])
            t = dd[k] / eta[k, None] + (cos_i[k] / eta[k] - cos_t)[:, None] * nn[k]
            t /= np.linalg.norm(t, axis=1, keepdims=True)
            rk = rows[k]
            add(rk, tw[rk] * (1 - qf[k])[:, None], t,
                (g[rk], tr[rk] + 1, tp[rk], b[rk] + 1),
                (tr[rk] + 1 <= limits.transmission) & (b[rk] + 1 <= limits.max_bounces), False,
                AREA_TRANSMISSION, _PATH_REFRACT, flag=_SINGULAR_TRANSMIT)

    # Rough dielectric: refraction rays through VNDF-sampled microfacets
    # (dielectric.py; the reflection is the point's GGX lobe, below).
    rough_t = getattr(surf, "rough_transmission", None)
    if rough_t is not None:
        rtw = coverage * rough_t
        rows = np.flatnonzero(alive & (rtw.max(1) > 0))
        if rows.size:
            r, j, w, dd, pdf = _rough_refraction_rays(
                rows, split, path, d, n, ng, entering, surf.ior, surf.transmission_roughness, rough_t, coverage,
                max(1, int(limits.glossy_samples)), getattr(surf, "transmission_fresnel", None),
                getattr(surf, "transmission_distribution", None))
            # (where the lights shade the BTDF: the rays gather what a glossy ray does, GlossyGather)
            add(r, w, dd, (g[r], tr[r] + 1, tp[r], b[r] + 1),
                (tr[r] + 1 <= limits.transmission) & (b[r] + 1 <= limits.max_bounces), False, AREA_TRANSMISSION,
                _PATH_ROUGH + j.astype(np.uint64), ray_split=np.maximum(split[r], 1), ray_pdf=pdf,
                ray_sees=True if lit_transmission is None else ~lit_transmission[r],
                flag=path_state.TRANSMIT | path_state.GLOSSY)

    # Glossy rays from GGX lobes rougher than a mirror (the module docstring).
    lobe = points.ggx_lobe
    if int(limits.glossy_samples) > 0 and lobe is not None:
        within = alive & (g + 1 <= limits.glossy) & (b + 1 <= limits.max_bounces)
        rows = np.flatnonzero(lobe & (alive if glossy_gathers else within) & (coverage.max(1) > 0))
        if rows.size:
            r, j, w, dd, pdf, level = _glossy_rays(rows, split, path, d, n, ng, points.ggx, coverage,
                                                   int(limits.glossy_samples), _other_closures(points, surf),
                                                   boost=boost)
            add(r, w, dd, (g[r] + 1, tr[r], tp[r], b[r] + 1), within[r], False, AREA_GLOSSY,
                _PATH_GLOSSY + j.astype(np.uint64), ray_sees=False, ray_split=level, ray_pdf=pdf,
                flag=path_state.REFLECT | path_state.GLOSSY)

    # Straight on through the uncovered part (1 - alpha).
    pw = beta * (1.0 - surf.alpha.astype(np.float64))[:, None]
    rows = np.flatnonzero((pw.max(1) > 0) & (tp < limits.transparent))
    if rows.size:
        add(rows, pw[rows], d[rows],
            (g[rows], tr[rows], tp[rows] + 1, b[rows]), alive[rows], straight[hit][rows], 0,
            _PATH_STRAIGHT, ray_sees=sees[rows])

    if not out:
        return None
    rows = np.concatenate([o[0] for o in out])
    w = np.concatenate([o[1] for o in out])
    org = np.concatenate([o[2] for o in out])
    dirs = np.concatenate([o[3] for o in out])
    counters = tuple(np.concatenate([o[4][k] for o in out]) for k in range(4))
    within = np.concatenate([o[5] for o in out])
    is_straight = np.concatenate([np.broadcast_to(o[6], o[0].shape) for o in out])
    ray_kind = np.concatenate([np.full(o[0].shape, o[7], np.int32) for o in out])   # 0: the parent's
    ray_sees = np.concatenate([o[8] for o in out])
    ray_split = np.concatenate([o[9] for o in out])
    ray_path = np.concatenate([o[10] for o in out])
    ray_pdf = np.concatenate([o[11] for o in out])
    ray_flags = np.concatenate([np.full(o[0].shape, o[12], np.uint32) for o in out])   # 0: the parent's
    # A ray beyond its limits gathers emission and background only, and ends
    # at its next surface (through transparent ones, up to their limit).
    return (rows, w, org, dirs, counters, within, is_straight, ray_kind, ray_sees, ray_split, ray_path, ray_pdf,
            ray_flags)


def _inside_reflection(points: ShadingPoints, surf: SurfaceSample, entering) -> np.ndarray | None:
    """(H,) bool: the hits on the inside of a rough dielectric (rough_
    transmission > 0, the ray leaving: not entering) whose reflection lobe's
    Fresnel at the macro normal, F(n.wo), is at least INSIDE_SPLIT_FRESNEL
    (near or beyond total internal reflection); None without rough glass."""
    rough_t = getattr(surf, "rough_transmission", None)
    if rough_t is None or points.ggx is None:
        return None
    from .microfacet import fresnel
    inside = (np.asarray(rough_t).max(1) > 0) & ~np.asarray(entering, bool)
    if not inside.any():
        return inside
    rows = np.flatnonzero(inside)
    lobe = points.ggx[rows].astype(np.float32)
    cos_o = np.clip((points.normal[rows].astype(np.float64) * points.wo[rows].astype(np.float64)).sum(1), 0, 1)
    f = fresnel(cos_o.astype(np.float32), lobe[:, 1], *(lobe[:, j:j + 3] for j in (2, 5, 8, 11)))
    inside[rows] = np.asarray(f, np.float64).mean(1) >= INSIDE_SPLIT_FRESNEL
    return inside


def _other_closures(points: ShadingPoints, surf: SurfaceSample) -> tuple:
    """(diffuse (H,), rest (H,), alpha (H,)) float64: the sample weights of the
    hits' closures beside their GGX lobe, as Cycles' mixture pdf weighs them
    (each closure's mean weight, Cycles' sample_weight = average(weight)):
    the diffuse lobe mean(rho_d), the singular ones mean(mirror) +
    mean(transmission) (a pdf of 0 off their delta), and the coverage alpha
    (the terms are per covered part; the Transparent closure's weight is
    1 - alpha)."""
    return (points.diffuse.astype(np.float64).mean(1),
            surf.mirror.astype(np.float64).mean(1) + surf.transmission.astype(np.float64).mean(1),
            surf.alpha.astype(np.float64))


@dataclasses.dataclass
class GlossyGather:
    """What a glossy ray gathers where it ends (the module docstring):
    emission (bool) of the surfaces it hits, background (bool) where it
    misses; any: either (else rays beyond the bounce limits are not traced)."""

    emission: bool
    background: bool

    @property
    def any(self) -> bool:
        return self.emission or self.background


def _glossy_gather(scene) -> GlossyGather:
    """GlossyGather of ``scene``: a glossy ray gathers the surfaces' emission
    unless Scene.emission_as_lights, the world's background unless
    Scene.world_as_lights or the world is black."""
    world = np.asarray(scene.world_color, np.float64)
    return GlossyGather(emission=not bool(getattr(scene, "emission_as_lights", 0)),
                        background=bool(world.max() > 0) and not bool(getattr(scene, "world_as_lights", 0)))


# Branch tags of the path ids (_mix): a child's id is _mix(parent, tag).
_PATH_CAMERA, _PATH_MIRROR, _PATH_REFLECT, _PATH_REFRACT, _PATH_STRAIGHT = (np.uint64(t) for t in range(1, 6))
_PATH_GLOSSY = np.uint64(16)    # + j, the j-th glossy ray of a point
_PATH_ROUGH = np.uint64(1 << 20)    # + j, the j-th rough refraction ray of a point
_PATH_INSIDE = np.uint64(1 << 21)   # + j, the j-th of a point's INSIDE_SPLIT glossy rays


def _mix(a, b) -> np.ndarray:
    """uint64 hash of a and b (uint64 arrays or scalars, broadcast):
    splitmix64's finaliser (Steele, Lea & Flood 2014) of a ^ (b x 0x9E3779B97F4A7C15).

        z += 0x9E3779B97F4A7C15; z = (z ^ z >> 30) 0xBF58476D1CE4E5B9;
        z = (z ^ z >> 27) 0x94D049BB133111EB; z ^= z >> 31"""
    with np.errstate(over="ignore"):
        z = np.asarray(a, np.uint64) ^ (np.asarray(b, np.uint64) * np.uint64(0x9E3779B97F4A7C15))
        z = z + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def _uniform(ids, dim: int) -> np.ndarray:
    """float64 in [0, 1) of the path ids (any shape) for dimension dim: the
    top 53 bits of _mix(ids, dim) x 2^-53."""
    return (_mix(ids, np.uint64(dim)) >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


def _stratified(parents: np.ndarray, k: int, base=_PATH_GLOSSY) -> tuple:
    """(u1, u2) (P * k,) float64 in [0, 1) for k samples of each of the P
    path ids ``parents``, stratified in both dimensions (N-rooks: u =
    (pi(j) + xi) / k, pi a random permutation of the strata per parent and
    dimension), and the samples' ids (P * k,) uint64 (_mix(parent, base + j))."""
    ids = _mix(parents[:, None], base + np.arange(k, dtype=np.uint64)[None, :])    # (P, k)
    perm1 = np.argsort(_uniform(ids, 1), axis=1)
    perm2 = np.argsort(_uniform(ids, 2), axis=1)
    u1 = (perm1 + _uniform(ids, 3)) / k
    u2 = (perm2 + _uniform(ids, 4)) / k
    return u1.reshape(-1), u2.reshape(-1), ids.reshape(-1)


def _glossy_rays(rows, split, path, d, n, ng, ggx, coverage, n_samples, others=None, boost=None):
    """Glossy rays of the hits ``rows`` (their GGX lobes): N = n_samples
    each where the path has not split yet (split (H,) int8 0), else one,
    but INSIDE_SPLIT where boost (H,) bool (_inside_reflection; None: no
    hit) and the path split once only (split 1).
    d, n, ng (H,3) float64 the incoming directions, faced shading and
    geometric normals; ggx (H,14) the lobes (shading.ShadingPoints.ggx);
    coverage (H,3) beta alpha; path (H,) uint64 the path ids (the random
    numbers); others: _other_closures of the hits (None: the GGX lobe alone).
    Returns (rows (R,) of the rays' hits, j (R,) each ray's index
    among its point's, their weights (R,3) coverage f cos / pdf / N (F G2 / G1(wo) for GGX; the lobe's
    distribution, microfacet.sample_lobe / lobe_reflection_weight), directions (R,3),
    pdf (R,) Cycles' mixture pdf of each direction (Filter Glossy's
    min_ray_pdf), level (R,) int8 the rays' split level: 1 after a first
    bounce, 2 after an inside split, never below the path's); rays whose
    direction is below the shading or the geometric normal are dropped, the
    rays of later bounces (one, or INSIDE_SPLIT) go through the Russian
    roulette (GLOSSY_ROULETTE).

    The mixture pdf (Cycles' MIS over a point's closures, the sum of their
    pdfs weighted by their sample weights over the sum of those weights):
        pdf = alpha (s_g pdf_g + s_d cos_i / pi) / (alpha (s_g + s_d + s_s) + 1 - alpha)
    pdf_g the lobe's (microfacet.lobe_reflection_pdf), s_g = mean F(n.wo) its
    sample weight (Cycles' albedo estimate of the lobe), s_d, s_s the diffuse
    and singular closures' (_other_closures)."""
    from .microfacet import fresnel, lobe_distribution, lobe_reflection_pdf, lobe_reflection_weight, sample_lobe
    from .shading import GGX_MIN_COS_O, orthonormal_basis
    out_rows, out_j, out_w, out_d, out_pdf, out_level = [], [], [], [], [], []
    first = split[rows] == 0
    boosted = np.zeros(rows.size, bool) if boost is None else (split[rows] == 1) & boost[rows]
    # a path's first glossy bounce (N rays), its later ones inside a dielectric
    # near total internal reflection (INSIDE_SPLIT rays, once), the others (one)
    for later, base, k in ((False, rows[first], n_samples), (True, rows[boosted], INSIDE_SPLIT),
                           (True, rows[~first & ~boosted], 1)):
        if base.size == 0:
            continue
        u1, u2, ids = _stratified(path[base], k, _PATH_GLOSSY if k == 1 or not later else _PATH_INSIDE)
        r = np.repeat(base, k)
        j = np.tile(np.arange(k), base.size)
        wo = -d[r]
        nn = n[r]
        t, bt = orthonormal_basis(nn)
        cos_o = (wo * nn).sum(1)
        local = np.stack([(wo * t).sum(1), (wo * bt).sum(1), np.maximum(cos_o, 1e-7)], axis=1)
        lobe = ggx[r].astype(np.float64)
        a2 = lobe[:, 0]
        dist = lobe_distribution(lobe)                             # (the lobe's distribution: its sampling)
        h = sample_lobe(local, a2, dist, u1, u2)
        hw = h[:, :1] * t + h[:, 1:2] * bt + h[:, 2:3] * nn      # world space
        c = (wo * hw).sum(1)
        wi = 2 * c[:, None] * hw - wo                              # wi = 2 (wo.h) h - wo
        cos_i = (wi * nn).sum(1)
        f = fresnel(np.clip(c, 0, 1).astype(np.float32), lobe[:, 1].astype(np.float32),
                    *(lobe[:, j:j + 3].astype(np.float32) for j in (2, 5, 8, 11)))
        w = lobe_reflection_weight(a2, dist, cos_o, cos_i, c, h[:, 2], f)
        pdf = lobe_reflection_pdf(a2, dist, cos_o, h[:, 2], c)    # the lobe's (Cycles')
        if others is not None:
            s_d, s_s, cover = (o[r] for o in others)
            s_g = fresnel(np.clip(cos_o, 0, 1).astype(np.float32), lobe[:, 1].astype(np.float32),
                          *(lobe[:, j:j + 3].astype(np.float32) for j in (2, 5, 8, 11))).astype(np.float64).mean(1)
            total = cover * (s_g + s_d + s_s) + (1 - cover)
            pdf = cover * (s_g * pdf + s_d * np.maximum(cos_i, 0) / np.pi) / np.maximum(total, 1e-30)
        ok = (cos_o >= GGX_MIN_COS_O) & (cos_i > 0) & ((wi * ng[r]).sum(1) > 0) & (w.max(1) > 0)
        if later:   # (Russian roulette, GLOSSY_ROULETTE)
            p = np.minimum(1.0, w.max(1) / GLOSSY_ROULETTE)
            ok &= _uniform(ids, 5) < p
            w /= np.maximum(p, 1e-12)[:, None]
        w *= coverage[r] / k                                       # beta alpha F G2 / G1 / N
        out_rows.append(r[ok])
        out_j.append(j[ok])
        out_w.append(w[ok])
        out_d.append(wi[ok] / np.linalg.norm(wi[ok], axis=1, keepdims=True))
        out_pdf.append(pdf[ok])
        out_level.append(np.full(int(ok.sum()), 2 if (later and k > 1) else 1, np.int8))
    return (np.concatenate(out_rows), np.concatenate(out_j), np.concatenate(out_w), np.concatenate(out_d),
            np.concatenate(out_pdf), np.maximum(np.concatenate(out_level), split[np.concatenate(out_rows)]))


def _rough_refraction_rays(rows, split, path, d, n, ng, entering, ior, roughness, colour, coverage, n_samples,
                           fresnel=None, distribution=None):
    """Refraction rays of the hits ``rows`` through their rough dielectric
    interfaces (dielectric.py): N = n_samples each where the path has not
    split yet (split (H,) int8 0), else one through the Russian roulette
    (GLOSSY_ROULETTE). d, n, ng (H,3) float64 the incoming directions, faced
    shading and geometric normals; entering (H,) bool the ray hit the front
    face (eta = ior, else 1 / ior); ior, roughness (H,); colour (H,3) the
    refraction weight (surface.SurfaceSample.rough_transmission); coverage
    (H,3) beta alpha; path (H,) uint64 the path ids; fresnel (H,) q the
    part of the weight taking the Fresnel transmittance (surface.py; None:
    1): F below stands for q F (q = 0, the Refraction BSDF: weight G2 /
    G1(wo), lobe pdf 1, as Cycles' refraction-only closure); distribution
    (H,) int8 the interfaces' microfacet distributions (surface.SurfaceSample.
    transmission_distribution; None: GGX).

    Per ray: h from the view's visible normals (dielectric.sample_normals:
    GGX or Beckmann, stratified as the glossy rays, their own ids), wt its refraction, weight
    coverage colour (1 - F(wo.h)) G2 / G1(wo) / N (dielectric.refraction_
    weight); dropped where wt is not below both normals or at total
    internal reflection (the reflection lobe takes F = 1 there). Returns
    (rows (R,), j (R,), weights (R,3), directions (R,3), pdf (R,) the
    closure's pdf of each direction, dielectric.refraction_pdf)."""
    from . import dielectric
    from .microfacet import fresnel_dielectric
    from .shading import GGX_MIN_COS_O, orthonormal_basis
    out = ([], [], [], [], [])
    for later in (False, True):
        base = rows[(split[rows] > 0) == later]
        k = 1 if later else n_samples
        if base.size == 0:
            continue
        u1, u2, ids = _stratified(path[base], k, _PATH_ROUGH)
        r = np.repeat(base, k)
        j = np.tile(np.arange(k), base.size)
        wo = -d[r]
        nn = n[r]
        t, bt = orthonormal_basis(nn)
        t, bt = t.astype(np.float64), bt.astype(np.float64)
        cos_o = (wo * nn).sum(1)
        local = np.stack([(wo * t).sum(1), (wo * bt).sum(1), np.maximum(cos_o, 1e-7)], axis=1)
        a2 = np.maximum(roughness[r].astype(np.float64) ** 4, 1e-12)
        dist = None if distribution is None else distribution[r]
        h = dielectric.sample_normals(local, a2, dist, u1, u2)
        hw = h[:, :1] * t + h[:, 1:2] * bt + h[:, 2:3] * nn
        eta = np.where(entering[r], ior[r].astype(np.float64), 1.0 / np.maximum(ior[r].astype(np.float64), 1e-6))
        wt, ok = dielectric.refract(wo, hw, eta)
        c_o = (wo * hw).sum(1)
        f = np.clip(fresnel_dielectric(np.clip(c_o, 0, 1), eta), 0, 1)
        if fresnel is not None:
            f = f * fresnel[r].astype(np.float64)                # q F (the docstring)
        cos_t = (wt * nn).sum(1)
        w = dielectric.refraction_weight(a2, cos_o, cos_t, f, dist)
        pdf = dielectric.refraction_pdf(a2, cos_o, h[:, 2], c_o, (wt * hw).sum(1), eta, f, dist)
        w3 = colour[r].astype(np.float64) * w[:, None]
        ok &= (cos_o >= GGX_MIN_COS_O) & (cos_t < 0) & ((wt * ng[r]).sum(1) < 0) & (w > 0)
        if later:   # (Russian roulette, GLOSSY_ROULETTE)
            p = np.minimum(1.0, w3.max(1) / GLOSSY_ROULETTE)
            ok &= _uniform(ids, 5) < p
            w3 /= np.maximum(p, 1e-12)[:, None]
        w3 *= coverage[r] / k
        for lst, v in zip(out, (r, j, w3, wt, pdf)):
            lst.append(v[ok])
    return tuple(np.concatenate(v) for v in out)
