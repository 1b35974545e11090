"""What a surface is at a ray hit: Blender's shader closures reduced, point by
point, to the terms the renderer works with.

This module is the one place where a hit point's material is evaluated. Every
consumer asks it: the camera rays' shading points (render.py), the specular
path continuation (mirrors, glass, alpha), the emission seen by camera and
specular rays, and the particles of the VPL tracing (instant_radiosity.py).

Per hit point (``SurfaceSample``, structure of arrays, P points):

- ``diffuse (P,3)``: rho_d, the Lambertian lobe that Lightcuts shades.
- ``specular (P,3)``, ``exponent (P,)``: rho_s and n of the normalised
  Phong lobe that Lightcuts shades (docs/ARCHITECTURE.md, "Materials"),
  or, where ``ggx (P,14)`` has a2 > 0, the GGX lobe's coefficients
  (shading.ShadingPoints.ggx; rho_s its Fresnel bound).
- ``normal (P,3)``: the unit shading normal after normal and bump maps
  (not yet faced towards the viewer; render.py does that).
- ``alpha (P,)`` in [0, 1]: coverage. The surface contributes ``alpha`` of
  its shading; ``1 - alpha`` of the ray goes on straight through. Every
  other term is that of the covered part: the renderer weights all of them
  (emission included) by ``alpha`` (Cycles: a Principled BSDF of Alpha a is
  ``(1-a) Transparent + a (its closures)``).
- ``emission (P,3)``: emitted radiance (W m^-2 sr^-1), seen by camera and
  specular rays (the same surfaces light the scene as oriented lights,
  addon/export/emission.py).
- ``mirror (P,3)``: weight of a delta (perfect-mirror) reflection that the
  renderer continues as a ray instead of shading it with point lights.
- ``transmission (P,3)``, ``transmission_reflection (P,3)``, ``ior (P,)``:
  a smooth dielectric interface (Glass BSDF, Principled transmission,
  Refraction BSDF) of index of refraction ``ior`` (outside / inside =
  1 / ior when the ray enters, Cycles' convention; ior on the far side when
  it leaves). With F = the dielectric Fresnel reflectance of the interface
  at the hit (real Fresnel, ior, cosine to the shading normal), the
  refracted ray carries ``transmission * (1 - F)`` and the reflected ray
  ``transmission_reflection_constant + transmission_reflection * F``
  (``transmission_reflection_constant (P,3)``, None: 0). Glass BSDF of
  colour C: both C, no constant. Principled transmission weight t
  (metallic m), Specular Tint T: Cycles' generalized Schlick Fresnel
  R = mix(f0, 1, s), f0 = saturate(F0 T), s = saturate((F - F0) / (1 - F0))
  (F0 = ((ior-1)/(ior+1))^2), that is R = (1 - k) + k F with
  k = (1 - f0) / (1 - F0) per channel: reflection weight (1-m) t k, its
  constant (1-m) t (1 - k), refraction (1-m) t k sqrt(Base Color) (Cycles'
  transmission tint: (1 - R) sqrt(Base) = k (1 - F) sqrt(Base)); T = 1:
  k = 1, no constant. The constant is negative where T < 1 (k > 1: R =
  f0 at F = F0), the reflected weight never (F >= F0). Refraction BSDF of
  colour C: C and 0 (no reflection).
- ``transmission_fresnel (P,)`` q in [0, 1]: the part of the refraction
  weights (smooth and rough) that takes the Fresnel transmittance; the
  refraction carries ``(1 - q F)`` where the text says ``(1 - F)``. 1 for
  the Glass BSDF and Principled transmission; 0 for the Refraction BSDF
  (Cycles 5.0.1: bsdf_microfacet_ggx_refraction_setup sets
  MicrofacetFresnel::NONE, and microfacet_fresnel gives a refraction-only
  closure transmittance 1, 0 at total internal reflection).
- ``rough_transmission (P,3)``, ``transmission_roughness (P,)`` (None:
  none): a rough dielectric interface (roughness above MIRROR_ROUGHNESS;
  lightcuts_core/dielectric.py): its refraction weight (the colour times
  the glass's multiscatter weight) that the renderer samples as refraction
  rays through VNDF-sampled microfacets (specular.py), its index ``ior``;
  its reflection is the point's GGX lobe (``ggx``, Fresnel F_d(c, eta)),
  lit by Lightcuts as the other glossy lobes.
- ``transmission_distribution (P,)`` int8 (None: GGX): the rough
  interface's microfacet distribution, microfacet.DIST_GGX or
  DIST_BECKMANN (Cycles' Beckmann glass: D, Smith Lambda and the visible
  normals its refraction rays are sampled from, dielectric.py; its
  reflection the ``ggx`` row's Beckmann lobe).

``RENDERED_TERMS`` names the terms beyond the diffuse and Phong lobes that
the renderer honours; the add-on warns when a material uses one that is not
in it (so nothing unsupported is silent while a term is being built).

Materials without a node program are constants per material (the Scene's
``mat_*`` arrays); a material with a node program (``Scene.mat_program``,
node_programs/) is evaluated per point from the hit's attributes (the
Scene's ``corner_attributes`` interpolated with the hit's barycentrics, and
their world-space gradients along the triangle), vectorised over the points
of each such material. ``SurfaceHit.footprint`` (the ray's width at the hit,
metres; None = unfiltered) selects the image textures' mip levels.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from . import camera
from . import node_programs

# Terms of SurfaceSample the renderer honours beyond diffuse, specular,
# exponent and normal (see the module docstring): the specular paths
# (specular.py) continue mirror and dielectric rays and straight-through
# alpha, and gather the emission they see.
RENDERED_TERMS: frozenset = frozenset({"alpha", "emission", "mirror", "transmission", "rough_transmission"})


@dataclasses.dataclass
class SurfaceHit:
    """P ray hits to evaluate materials at (float32 unless said).

    tri       (P,)   int64 triangle index.
    u, v      (P,)   barycentric coordinates of the hit (Embree's: the hit is
                     (1-u-v) p0 + u p1 + v p2).
    position  (P,3)  world-space hit point.
    direction (P,3)  unit direction of the incoming ray (towards the surface).
    normal    (P,3)  interpolated (smooth) shading normal, unit, unflipped.
    geo_normal (P,3) unit geometric (face) normal, unflipped.
    """

    tri: np.ndarray
    u: np.ndarray
    v: np.ndarray
    position: np.ndarray
    direction: np.ndarray
    normal: np.ndarray
    geo_normal: np.ndarray
    footprint: np.ndarray | None = None  # (P,) ray width at the hit (metres), for texture filtering
    # (P,) float64 or None: the alpha floor of the glossy lobes at the hits
    # (Filter Glossy: microfacet.blur_alpha of the ray's path; 0 or None: none)
    alpha_floor: np.ndarray | None = None
    # path_state.PathState (P rows) of the rays that reached the hits (Light
    # Path); None: camera rays of unknown length
    path: object | None = None
    # (P,) float32 or None: Cycles' compact ray differential of position at
    # the hits (sd->dP, metres; ray_differentials.py), for the Wireframe's
    # Pixel Size; None: rays without a camera behind them
    dP: np.ndarray | None = None
    # (P,) float64 or None: Cycles' min_ray_pdf of the rays' paths (the least
    # pdf of their glossy rays; inf from the camera and mirrors), for the
    # Bevel's rule (svm_bevel: none below 8); None: inf
    min_ray_pdf: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.tri.shape[0])


@dataclasses.dataclass
class SurfaceSample:
    """The material at P hit points; see the module docstring for each field."""

    diffuse: np.ndarray
    specular: np.ndarray
    exponent: np.ndarray
    normal: np.ndarray
    alpha: np.ndarray
    emission: np.ndarray
    mirror: np.ndarray
    transmission: np.ndarray
    ior: np.ndarray
    transmission_reflection: np.ndarray
    ggx: np.ndarray | None = None   # (P,14) GGX lobes (shading.ShadingPoints.ggx); None: none
    rough_transmission: np.ndarray | None = None      # (P,3) (the module docstring); None: none
    transmission_roughness: np.ndarray | None = None  # (P,)
    transmission_fresnel: np.ndarray | None = None    # (P,) (the module docstring); None: 1
    transmission_reflection_constant: np.ndarray | None = None   # (P,3) (the module docstring); None: 0
    transmission_distribution: np.ndarray | None = None  # (P,) int8 (the module docstring); None: GGX

    def __len__(self) -> int:
        return int(self.alpha.shape[0])


# Phong lobes at least this sharp are delta mirrors (near_specular_to_mirror):
# point-sampled lights would show as dots in them (Walter et al. 2005 leave
# such lobes to other methods). n = 2 / roughness^4 - 2: roughness <= ~0.14.
MIRROR_EXPONENT = 5000.0
# GGX lobes this smooth or smoother are delta mirrors (a2 = roughness^4).
# Measured against Cycles with the glossy bounce (Glossy Samples 4) on a
# metal plate reflecting an area light and the lit wall
# (tools/bench/bench_mirror_threshold.py, docs/MATERIALS.md): as a GGX lobe
# (its lights plus its glossy rays) the plate is closer to Cycles than as a
# mirror at every roughness >= 0.05 (plate mean error 4.0% against 28.5% at
# 0.06, 7.1% against 32.1% at 0.065; the mirror misses the blur), but the
# area light's stratified samples show as spikes in sharper lobes (brightest
# pixel 1.15x Cycles' at 0.05, 1.11x at 0.055, 1.08x at 0.06, 1.06x at
# 0.065). Roughness 0.06 stays a mirror, 0.065 is GGX: 0.0625 (0.105
# before the glossy bounce, measured without it).
MIRROR_ROUGHNESS = 0.0625


def near_specular_to_mirror(sample: SurfaceSample, min_exponent: float = MIRROR_EXPONENT,
                            direction: np.ndarray | None = None,
                            mirror_roughness: float | None = None) -> SurfaceSample:
    """Move Phong lobes of exponent >= min_exponent into the mirror weight
    (rho_s of a normalised Phong lobe is its albedo about the mirror
    direction), and GGX lobes of roughness <= mirror_roughness (their
    weight: the Fresnel factor F(mu_o) at the view, ``direction`` (P,3) the
    incoming rays): the renderer continues them as reflection rays, and no
    light shades them (mirror_roughness None: MIRROR_ROUGHNESS). Modifies
    and returns ``sample``."""
    if mirror_roughness is None:
        mirror_roughness = MIRROR_ROUGHNESS
    if sample.ggx is not None and direction is not None:
        smooth = (sample.ggx[:, 0] > 0) & (sample.ggx[:, 0] <= np.float32(mirror_roughness) ** 4)
        if smooth.any():
            from .microfacet import fresnel
            g = sample.ggx[smooth]
            mu = np.abs(np.einsum("ij,ij->i", np.asarray(direction, np.float32)[smooth],
                                  sample.normal[smooth])).astype(np.float32)
            f = fresnel(np.clip(mu, 0, 1), g[:, 1], g[:, 2:5], g[:, 5:8], g[:, 8:11], g[:, 11:14])
            sample.mirror = sample.mirror.copy()
            sample.mirror[smooth] += f.astype(np.float32)
            sample.specular = sample.specular.copy()
            sample.specular[smooth] = 0
            sample.ggx = sample.ggx.copy()
            sample.ggx[smooth] = 0
    sharp = sample.exponent >= min_exponent
    if sharp.any():
        sample.mirror = sample.mirror + np.where(sharp[:, None], sample.specular, 0).astype(np.float32)
        sample.specular = np.where(sharp[:, None], 0, sample.specular).astype(np.float32)
        sample.exponent = np.where(sharp, 0, sample.exponent).astype(np.float32)
    return sample


def _blurred(sample: SurfaceSample, hit: SurfaceHit) -> SurfaceSample:
    """sample with its glossy lobes blurred to hit.alpha_floor (Filter
    Glossy, microfacet.blur_lobes), before near-specular lobes become mirrors
    (Cycles blurs its singular closures too), and its glass too
    (_blurred_glass)."""
    if hit.alpha_floor is not None:
        from .microfacet import blur_lobes
        sample.ggx, sample.exponent = blur_lobes(sample.ggx, sample.exponent, hit.alpha_floor)
        sample = _blurred_glass(sample, hit)
    return sample


def _blurred_glass(sample: SurfaceSample, hit: SurfaceHit) -> SurfaceSample:
    """Filter Glossy on dielectrics (Cycles' bsdf_blur of a glass closure:
    alpha = max(alpha, floor), its weights as set up): a rough interface
    gets the roughness max(roughness, sqrt(floor)); a smooth one whose
    blurred roughness sqrt(floor) is above MIRROR_ROUGHNESS becomes a rough
    one (dielectric.py) of that roughness: its refraction the rough
    refraction (W = 1, a sharp glass's compensation), its reflection a GGX
    lobe of Fresnel A + C F_d(c, eta) (A the reflection's constant, C its
    F weight; eta = ior through the front face, 1 / ior through the back), added to the point's
    GGX lobe if it has one (its eta and distribution kept). A smooth
    Beckmann glass (transmission_distribution, node_programs.Bundle's
    smooth_beckmann_w) stays Beckmann: its refraction is sampled from
    Beckmann's normals and a new reflection lobe is Beckmann (Cycles'
    bsdf_microfacet_blur raises alpha only). Points with a Phong lobe and
    no GGX lobe stay smooth."""
    floor = np.asarray(hit.alpha_floor, np.float64)
    rough = np.sqrt(np.maximum(floor, 0))
    n = len(sample)
    if sample.rough_transmission is not None:
        lift = (floor > 0) & (sample.rough_transmission.max(1) > 0)
        if lift.any():
            sample.transmission_roughness = np.where(lift, np.maximum(sample.transmission_roughness, rough),
                                                     sample.transmission_roughness).astype(np.float32)
    constant = sample.transmission_reflection_constant
    if constant is None:
        constant = np.zeros((n, 3), np.float32)
    glass = (sample.transmission.max(1) > 0) | (sample.transmission_reflection.max(1) > 0)
    rows = np.flatnonzero(glass & (rough > MIRROR_ROUGHNESS))
    if sample.ggx is None:
        rows = rows[sample.exponent[rows] <= 0]
    else:
        rows = rows[(sample.exponent[rows] <= 0) | (sample.ggx[rows, 0] > 0)]
    if rows.size == 0:
        return sample
    if sample.rough_transmission is None:
        sample.rough_transmission = np.zeros((n, 3), np.float32)
        sample.transmission_roughness = np.zeros(n, np.float32)
    else:
        sample.rough_transmission = sample.rough_transmission.copy()
        sample.transmission_roughness = sample.transmission_roughness.copy()
    sample.rough_transmission[rows] += sample.transmission[rows]
    sample.transmission_roughness[rows] = np.maximum(sample.transmission_roughness[rows], rough[rows])
    from .microfacet import DIST_BECKMANN, DIST_COLUMN, GGX_COLUMNS
    ggx = np.zeros((n, GGX_COLUMNS), np.float32) if sample.ggx is None else sample.ggx.copy()
    if ggx.shape[1] < GGX_COLUMNS:   # (rows of 14 columns are GGX: microfacet.lobe_distribution)
        ggx = np.concatenate([ggx, np.zeros((n, GGX_COLUMNS - ggx.shape[1]), np.float32)], axis=1)
    front = np.einsum("ij,ij->i", np.asarray(hit.geo_normal, np.float64)[rows],
                      np.asarray(hit.direction, np.float64)[rows]) < 0
    ior = np.asarray(sample.ior, np.float64)[rows]
    empty = ggx[rows, 0] <= 0
    g = ggx[rows]
    g[:, 1] = np.where(empty, np.where(front, ior, 1.0 / np.maximum(ior, 1e-6)), g[:, 1])
    g[:, 0] = np.maximum(g[:, 0], (floor[rows] ** 2).astype(np.float32))          # a2 = alpha^2
    g[:, 2:5] += constant[rows]                                                 # A: the constant
    g[:, 8:11] += sample.transmission_reflection[rows]                          # C: F_d(c, eta)
    # a new lobe (no lobe before) of the glass's distribution: Cycles' blur
    # raises a Beckmann glass's alpha and keeps its Beckmann closure
    dist = sample.transmission_distribution
    if dist is not None:
        g[:, DIST_COLUMN] = np.where(empty & (np.asarray(dist)[rows] == DIST_BECKMANN), DIST_BECKMANN,
                                     g[:, DIST_COLUMN])
    ggx[rows] = g
    sample.ggx = ggx
    sample.specular = np.array(sample.specular, np.float32, copy=True)
    sample.specular[rows] += sample.transmission_reflection[rows] + constant[rows]   # (the lobe's Fresnel bound)
    sample.transmission_reflection_constant = constant
    for name in ("transmission", "transmission_reflection", "transmission_reflection_constant"):
        arr = np.array(getattr(sample, name), np.float32, copy=True)
        arr[rows] = 0
        setattr(sample, name, arr)
    return sample


def evaluate_surface(scene, hit: SurfaceHit, occluder=None) -> SurfaceSample:
    """The SurfaceSample of ``scene``'s materials at ``hit``. occluder: an
    ambient_occlusion.Occluder for the Ambient Occlusion node's rays (None:
    AO 1, as where Cycles evaluates a shader without ray tracing)."""
    mat = scene.tri_material[hit.tri]
    sample = SurfaceSample(
        diffuse=np.take(scene.mat_diffuse, mat, axis=0),
        specular=np.take(scene.mat_specular, mat, axis=0),
        exponent=np.take(scene.mat_exponent, mat),
        normal=hit.normal,
        alpha=np.take(scene.mat_alpha, mat),
        emission=np.take(scene.mat_emission, mat, axis=0),
        mirror=np.zeros((len(hit), 3), np.float32),
        transmission=np.take(scene.mat_transmission, mat, axis=0),
        ior=np.take(scene.mat_ior, mat),
        transmission_reflection=np.take(scene.mat_transmission_reflection, mat, axis=0),
        transmission_fresnel=np.take(scene.mat_transmission_fresnel, mat).astype(np.float32),
        transmission_reflection_constant=np.take(scene.mat_transmission_reflection_constant, mat, axis=0),
    )
    programs = _programs(scene)
    if not programs or len(hit) == 0:
        return near_specular_to_mirror(_blurred(sample, hit), direction=hit.direction)
    has_program = np.array([p is not None for p in programs], bool)
    rows_all = np.flatnonzero(has_program[mat])
    if rows_all.size == 0:
        return near_specular_to_mirror(_blurred(sample, hit), direction=hit.direction)
    sample.normal = np.array(hit.normal, np.float32, copy=True)
    # group the programmed points by material (materials of one batch,
    # _batches, count as one): one argsort, one split
    batch_of, batches = _batches(scene)
    key = np.where(batch_of[mat[rows_all]] >= 0, batch_of[mat[rows_all]] - len(batch_of), mat[rows_all])
    sort = np.argsort(key, kind="stable")
    order, sorted_key = rows_all[sort], key[sort]
    cuts = np.flatnonzero(np.diff(sorted_key)) + 1
    for rows in np.split(order, cuts):
        m = int(mat[rows[0]])
        if batch_of[m] >= 0:
            terms = batches[batch_of[m]].evaluate(_context(scene, hit, rows, occluder), mat[rows])
        else:
            terms = node_programs.evaluate(programs[m], _context(scene, hit, rows, occluder))
        for name in ("diffuse", "specular", "exponent", "normal", "alpha", "emission", "transmission",
                     "transmission_reflection", "ior"):
            getattr(sample, name)[rows] = getattr(terms, name)
        if terms.transmission_fresnel is not None:
            sample.transmission_fresnel[rows] = terms.transmission_fresnel
        sample.transmission_reflection_constant[rows] = (0 if terms.transmission_reflection_constant is None
                                                         else terms.transmission_reflection_constant)
        if terms.ggx is not None:
            if sample.ggx is None:
                sample.ggx = np.zeros((len(hit), terms.ggx.shape[1]), np.float32)
            sample.ggx[rows] = terms.ggx
        if terms.rough_transmission is not None:
            if sample.rough_transmission is None:
                sample.rough_transmission = np.zeros((len(hit), 3), np.float32)
                sample.transmission_roughness = np.zeros(len(hit), np.float32)
            sample.rough_transmission[rows] = terms.rough_transmission
            sample.transmission_roughness[rows] = terms.transmission_roughness
        if terms.transmission_distribution is not None:
            if sample.transmission_distribution is None:
                sample.transmission_distribution = np.zeros(len(hit), np.int8)
            sample.transmission_distribution[rows] = terms.transmission_distribution
    return near_specular_to_mirror(_blurred(sample, hit), direction=hit.direction)


# Closure operations whose every argument goes through node_programs.values._f /
# _v / _normal_arg, so that a constant may be given per point (_Batch).
BATCH_OPS = frozenset({"principled", "bsdf_diffuse", "bsdf_glossy", "emission", "transparent",
                       "dielectric", "mix_shader", "add_shader"})


class _Batch:
    """Node programs of several materials that differ only in their
    constant arguments (the same closures, wired alike, reading no
    per-point input): evaluated in one pass over all their points, each
    constant taken per point from its material's row (ops (j, kind, out,
    slots, params); a slot is ('r', register), None, or ('c', table) with
    table (M, C) float32, a row per material of the scene)."""

    def __init__(self, template, n_registers, surface):
        self.template, self.n_registers, self.surface = template, n_registers, surface

    def evaluate(self, ctx, mat) -> "node_programs.Terms":
        """The terms at ctx's points, mat (P,) their materials."""
        regs: list = [None] * self.n_registers
        for kind, out, slots, params in self.template:
            args = [regs[v] if tag == "r" else (None if tag is None else np.take(v, mat, axis=0))
                    for tag, v in slots]
            for k, value in enumerate(node_programs.OPS[kind].fn(ctx, args, params)):
                regs[out + k] = value
        bundle = regs[self.surface]
        if not isinstance(bundle, node_programs.Bundle):
            bundle = node_programs.Bundle.zeros(ctx.n)
        return node_programs.resolve(bundle, ctx.normal)


def _batches(scene) -> tuple:
    """(batch_of (M,) int, batches): the _Batch of each material whose
    program is made only of BATCH_OPS, reads no attribute or texture and
    shares its structure (ops, wiring, settings, constants' sizes) with
    another material's (-1 for the others). Kept on the Scene object."""
    cached = getattr(scene, "_program_batches", None)
    if cached is not None:
        return cached
    programs = _programs(scene)
    groups: dict = {}
    for m, program in enumerate(programs):
        if (program is None or program.attributes or program.textures
                or any(op.kind not in BATCH_OPS for op in program.ops)):
            continue
        shape = tuple((op.kind, op.out, json.dumps(op.params, sort_keys=True),
                       tuple(("r", a) if isinstance(a, int) else (None if a is None else ("c", len(a)))
                             for a in op.args)) for op in program.ops)
        groups.setdefault((shape, program.n_registers, program.surface), []).append(m)
    batch_of = np.full(len(programs), -1, np.int64)
    batches = []
    for (shape, n_registers, surface), members in groups.items():
        if len(members) < 2:
            continue
        template = []
        for j, (kind, out, params, slots) in enumerate(shape):
            filled = []
            for k, slot in enumerate(slots):
                if slot is not None and slot[0] == "c":
                    table = np.zeros((len(programs), slot[1]), np.float32)
                    for m in members:
                        table[m] = np.asarray(programs[m].ops[j].args[k], np.float32)
                    filled.append(("c", table))
                else:
                    filled.append(slot if slot is not None else (None, None))
            template.append((kind, out, filled, json.loads(params)))
        batch_of[members] = len(batches)
        batches.append(_Batch(template, n_registers, surface))
    scene._program_batches = (batch_of, batches)
    return scene._program_batches


# Node operations whose outputs are the same at every point when their
# inputs are (they read no hit attribute, texture, position, normal or
# view direction for the coverage): a program made only of these has one
# shadow factor for the whole material (uniform_shadow).
UNIFORM_OPS = frozenset({"const", "to_float", "math", "vector_math", "mix", "invert", "gamma",
                         "bright_contrast", "hue_sat", "separate", "combine", "table", "channel",
                         "mapping", "principled", "bsdf_diffuse", "bsdf_glossy", "emission",
                         "transparent", "dielectric", "mix_shader", "add_shader"})


# program JSON -> its shadow factor (the scenes of one view share programs)
_UNIFORM_SHADOW: dict = {}


def _shadow_factor(alpha, transmission, exponent, specular) -> np.ndarray:
    """What a blocker lets through of a shadow ray: 0 where it is opaque
    (covers all, alpha >= 1, or is a dielectric or a mirror: shadow.py),
    else 1 - alpha."""
    opaque = (alpha >= 1) | (transmission.max(1) > 0) | (
        (exponent >= MIRROR_EXPONENT) & (specular.max(1) > 0))
    return np.where(opaque, 0, 1 - alpha).astype(np.float32)


def uniform_shadow(scene) -> np.ndarray:
    """(M,) float32 per material: the factor a shadow ray crossing it keeps
    (0 opaque, 1 - alpha partly covering; as shadow.transmittance) where it
    is the same at every point of the material, NaN where it must be
    evaluated per point. Same everywhere: a constant material (the mat_*
    arrays), and a node program made only of UNIFORM_OPS that reads no
    attribute or texture (evaluated once; a sharp lobe that may be a mirror
    at some views only when it covers all). Kept on the Scene object (as its
    parsed programs), each program's value once per process."""
    cached = getattr(scene, "_uniform_shadow", None)
    if cached is not None:
        return cached
    factor = _shadow_factor(np.asarray(scene.mat_alpha, np.float32).reshape(-1),
                            np.asarray(scene.mat_transmission, np.float32).reshape(-1, 3),
                            np.asarray(scene.mat_exponent, np.float32).reshape(-1),
                            np.asarray(scene.mat_specular, np.float32).reshape(-1, 3))
    texts = getattr(scene, "mat_program", ()) or ()
    for m, program in enumerate(_programs(scene)):
        if program is None:
            continue
        value = _UNIFORM_SHADOW.get(texts[m])
        if value is None:
            value = np.nan
            if not (program.attributes or program.textures
                    or any(op.kind not in UNIFORM_OPS for op in program.ops)):
                t = node_programs.evaluate_constant(program)
                alpha = np.asarray(t.alpha, np.float32)
                transmission = np.asarray(t.transmission, np.float32).reshape(1, 3)
                sharp = float(t.exponent[0]) >= MIRROR_EXPONENT or (
                    t.ggx is not None and 0 < float(t.ggx[0, 0]) <= np.float32(MIRROR_ROUGHNESS) ** 4)
                if alpha[0] >= 1 or transmission.max() > 0 or not sharp:
                    value = float(_shadow_factor(alpha, transmission, np.zeros(1, np.float32),
                                                 np.zeros((1, 3), np.float32))[0])
            if len(_UNIFORM_SHADOW) >= 4096:
                _UNIFORM_SHADOW.clear()
            _UNIFORM_SHADOW[texts[m]] = value
        factor[m] = value
    scene._uniform_shadow = factor
    return factor


def _programs(scene) -> list:
    """The parsed node program (or None) of each material; [] when none."""
    progs = getattr(scene, "programs", None)
    if progs is None:
        texts = getattr(scene, "mat_program", ()) or ()
        progs = [node_programs.Program.from_json(t) if t else None for t in texts]
        if not any(p is not None for p in progs):
            progs = []
        scene.programs = progs
    return progs


GRADIENT_CHUNK = 65536  # triangles per block of gradient_table (bounds its float64 temporaries)


def gradient_table(scene, name: str) -> np.ndarray | None:
    """(T,C,3) float32 world-space gradient of the per-corner attribute
    ``name`` (T,3,C) along each triangle (None: no such attribute), constant
    over a triangle since the attribute is interpolated linearly:
    g = (da1 (e2 x n) + da2 (n x e1)) / |n|^2 (e1, e2 the edges from corner
    0, n = e1 x e2, da1, da2 the attribute's differences along them), so
    g . e1 = da1, g . e2 = da2; formed in float64. Built once per triangle
    instead of once per hit (the texture lookups' footprints and bump's
    shifted evaluations read it at every camera and glossy hit) and cached
    on the scene (``_gradient_tables``, rebuilt when the attribute or the
    triangles are replaced)."""
    arr = scene.corner_attributes.get(name)
    if arr is None:
        return None
    cache = getattr(scene, "_gradient_tables", None)
    if cache is None:
        cache = {}
        scene._gradient_tables = cache
    hit = cache.get(name)
    if hit is not None and hit[0] is arr and hit[1] is scene.tri_vertices:
        return hit[2]
    verts = scene.tri_vertices
    t = verts.shape[0]
    table = np.empty((t, arr.shape[2], 3), np.float32)
    for a0 in range(0, t, GRADIENT_CHUNK):
        sl = slice(a0, min(a0 + GRADIENT_CHUNK, t))
        p = np.asarray(verts[sl], np.float64)
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        n = np.cross(e1, e2)
        nn = np.maximum(np.einsum("ij,ij->i", n, n), 1e-30)[:, None]    # |n|^2
        b1 = np.cross(e2, n) / nn
        b2 = np.cross(n, e1) / nn
        a = np.asarray(arr[sl], np.float64)
        da1, da2 = a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]                  # (t,C)
        table[sl] = da1[:, :, None] * b1[:, None, :] + da2[:, :, None] * b2[:, None, :]
    cache[name] = (arr, verts, table)
    return table


def cycles_camera_to_world(scene) -> np.ndarray:
    """(4,4) Cycles' cameratoworld (blender/camera.cpp blender_camera_matrix):
    the camera's unscaled matrix times the flip to Cycles' camera axes,
    diag(1, 1, -1) (Blender's camera looks down -z, Cycles' down +z); for
    panoramas the rows (0, -1, 0), (0, 0, 1), (-1, 0, 0) (looking down +x),
    the mirror ball's (1, 0, 0), (0, 0, 1), (0, 1, 0)."""
    flip = np.eye(4)
    if scene.camera_type == "PANO":
        rows = ((1, 0, 0), (0, 0, 1), (0, 1, 0)) if scene.camera_panorama_type == "MIRRORBALL" else \
            ((0, -1, 0), (0, 0, 1), (-1, 0, 0))
        flip[:3, :3] = rows
    else:
        flip[2, 2] = -1.0
    return np.asarray(scene.camera_to_world, np.float64) @ flip


def _context(scene, hit: SurfaceHit, rows: np.ndarray, occluder=None) -> "node_programs.Context":
    """The node_programs.Context of the hits ``rows``: per-corner attributes
    interpolated at the hit, (1-u-v) a0 + u a1 + v a2, and their gradients
    along the triangle (gradient_table's rows of the hit triangles)."""
    tri = hit.tri[rows]
    u = hit.u[rows].astype(np.float32)[:, None]
    v = hit.v[rows].astype(np.float32)[:, None]
    w = 1.0 - u - v
    attrs = scene.corner_attributes

    def attribute(name):
        arr = attrs.get(name)
        if arr is None:
            return None
        a = np.take(arr, tri, axis=0)                                   # (P,3,C)
        return w * a[:, 0] + u * a[:, 1] + v * a[:, 2]

    def gradient(name):
        table = gradient_table(scene, name)                              # (T,C,3), constant per triangle
        return None if table is None else np.take(table, tri, axis=0)    # (P,C,3)

    footprint = None if hit.footprint is None else np.asarray(hit.footprint, np.float32)[rows]
    ctx = node_programs.Context(
        rows.size, np.asarray(hit.position, np.float32)[rows], np.asarray(hit.normal, np.float32)[rows],
        np.asarray(hit.geo_normal, np.float32)[rows], -np.asarray(hit.direction, np.float32)[rows],
        footprint, attribute, gradient, scene.textures, cycles_camera_to_world(scene),
        lambda position: camera.world_to_window(scene, position),
        path=None if hit.path is None else hit.path.take(rows),
        triangles_fn=lambda: np.take(scene.tri_vertices, tri, axis=0),    # (P,3,3) (the Wireframe's)
        dP=None if hit.dP is None else np.asarray(hit.dP, np.float32)[rows])
    ctx.occluder = occluder
    ctx.tri = tri
    ctx.min_ray_pdf = None if hit.min_ray_pdf is None else np.asarray(hit.min_ray_pdf)[rows]
    return ctx
