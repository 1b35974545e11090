"""Indirect light by instant radiosity: light particles traced from every
light of a Scene deposit virtual point lights (VPLs) at their diffuse hits.

Keller 1997, "Instant radiosity" (SIGGRAPH 97, sec. 3): particles leave the
lights with a share of their power, and at each diffuse hit a point light
is deposited that carries the light reflected there; the VPLs then stand for
the indirect light. Walter et al. 2005, "Lightcuts" (sec. 5 "Indirect
illumination" / sec. 6): the VPLs are oriented (cosine) lights and join the
oriented-light tree; their weak 1/d^2 singularity is clamped near the
shading point, and the energy the clamping removes is reported.

Conventions (docs/ARCHITECTURE.md): a VPL is a cosine emitter exactly like
the Scene's oriented lights: its contribution at x is

    L(x, wo) = M(x, wo) * max(0, dot(n_vpl, -wi)) / d^2 * V * J_vpl

with J_vpl (W/sr) its intensity along its normal n_vpl. A cosine emitter of
intensity J emits the power  int J cos(theta) dw = pi J  into its hemisphere.

Emitted power of each light kind (these also set how many particles a light
gets: the number is proportional to the luminance of its power):
    omni        Phi = I * Omega_spot,  Omega = 4 pi for a plain omni light;
                for a spot (Cycles' smoothstep cone, shading.spot_factor),
                with c = cos(angle to the axis), c_h = cos_half, b = blend:
                    Omega = 2 pi int_{-1}^{1} spot(c) dc
                          = 2 pi (1 - c_h) (1 - b / 2)
                since spot ramps from 0 to 1 as smoothstep over
                c in [c_h, c_h + (1 - c_h) b] (int_0^1 smoothstep = 1/2) and
                is 1 above (analytic, exact).
    oriented    Phi = pi I  (cosine emitter)
    directional Phi = E pi R^2: irradiance E through the disk of radius R
                (the scene's bounding-sphere radius) perpendicular to the
                light's direction, centred on the bounding sphere; the disk
                lies outside the sphere, particles leave it along -d.

Particles (Keller 1997, sec. 3.1; Veach's power sampling): the N particles
are spread over all lights of all groups by a stratified inverse CDF over the
luminance of the lights' power: particle k takes u_k = (k + xi_k) / N and the
light whose CDF interval holds u_k. A light l chosen with probability p_l
gives each of its particles the power Phi_l / (N p_l) (RGB), an unbiased
estimate even for lights that get no particle (sum over particles of the
expected power = sum_l Phi_l). Within a light the particles' directions
(disk points for a directional light) are stratified in one coordinate
(u1 = (j + xi) / c_l for the j-th of its c_l particles) and follow a golden-
ratio sequence rotated by a random shift per light in the other
(u2 = frac(j phi^-1 + s_l)); both marginals are uniform, so this is unbiased.

At a hit: a particle of power Phi (RGB) arriving at a diffuse surface of
albedo rho (the material evaluated at the hit, surface.evaluate_surface) is reflected as the
flux rho * Phi leaving a Lambertian point, i.e. a cosine emitter of intensity

    J = rho * Phi / pi      (W/sr along the surface normal)

whose normal is the triangle's geometric normal flipped to the side the
particle came from. Glossy lobes (mat_specular) are ignored: they reflect
nothing into VPLs (VPLs are purely diffuse; the glossy part of the light is
lost from the indirect light, a documented bias for glossy scenes).

Partly covering surfaces (a material's alpha a < 1: Blender's alpha mixes
the BSDF, weight a, with a transparent BSDF, weight 1 - a, as Cycles renders
it): a of the arriving flux meets the BSDF (the VPL carries rho a Phi) and
(1 - a) Phi goes straight on to the next surface within the same diffuse
bounce, split deterministically, through up to TRANSPARENT_SHADOW_LAYERS
surfaces as the shadow rays (_surface_hits; before, that part was absorbed).

Paths continue for ``bounces`` > 1 with a cosine-weighted direction about
that normal (the distribution of the light leaving the Lambertian VPL) and
power rho * Phi. Russian roulette (on by default; Keller 1997 continues a
fraction rho_bar of the paths at each bounce): the path survives with
probability q = min(1, max_c rho_c) and carries rho * Phi / q, unbiased
and never brighter than Phi in any channel; it spends more of the VPL
budget on the first bounce, which carries most of the indirect energy.
Without it every path continues with rho * Phi.

The VPLs represent the indirect light of up to ``bounces`` diffuse
reflections; the direct light stays with the original lights.

Rays: hit points are rebuilt from the barycentrics (float64), the next ray
starts ``shadow.point_offset`` (eps_p, its float precision) off the surface along the flipped
geometric normal; particles leaving an omni or oriented light start that
same distance along their direction (a light lying on a surface does not
hit that surface at t = 0; the renderer's shadow rays also stop that short
of a light). Misses escape.

VPL count: ``n_vpls`` is a target. A pilot batch (1/8 of the target, at
least min(target, 256) particles) measures the VPLs deposited per particle;
the rest of the particles are then sized to reach the target, and the two
batches are merged with weights N_batch / N_total (each batch is an unbiased
estimate with its own stratification). The actual count is ``len(vpls)``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .cancel import check as check_cancel
from .conversions import concentric_disk
from .scene import LIGHT_KINDS, face_normals
from .shading import LUMINANCE, orthonormal_basis
from .shadow import OFFSET_ULPS, TRANSPARENT_SHADOW_LAYERS, ULP, point_offset, shadow_offset
from .path_state import PathState
from .surface import SurfaceHit, evaluate_surface

_LUM64 = LUMINANCE.astype(np.float64)
_INV_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0      # 1 / phi, for the rotated sequence


@dataclasses.dataclass
class VPLs:
    """N virtual point lights (cosine emitters; see the module docstring).

    position  (N,3) float32 on the surface where the particle hit.
    normal    (N,3) float32 unit geometric normal, on the side the light
              arrived from.
    intensity (N,3) float32 W/sr along the normal (power = pi * intensity).
    bounce    (N,) int8, 1 = the first diffuse bounce.
    source    (N,) int32 the light its particle left, an index into the
              scene's omni, then oriented (before any VPL), then
              directional lights; None when not known.
    emitted_power (3,) float64 total power (W) of the scene's lights that
              particles were traced from.
    stats     dict: counts, fluxes per bounce, timings (see generate_vpls).
    """

    position: np.ndarray
    normal: np.ndarray
    intensity: np.ndarray
    bounce: np.ndarray
    emitted_power: np.ndarray
    stats: dict = dataclasses.field(default_factory=dict)
    source: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.position.shape[0])

    @property
    def power(self) -> np.ndarray:
        """(N,3) float64 power emitted by each VPL: pi * intensity."""
        return math.pi * self.intensity.astype(np.float64)

    def as_oriented(self) -> dict:
        """The Scene's ``oriented_*`` arrays for these VPLs."""
        return dict(oriented_position=self.position, oriented_normal=self.normal,
                    oriented_intensity=self.intensity)

    @classmethod
    def empty(cls, stats=None) -> "VPLs":
        z3 = np.zeros((0, 3), np.float32)
        return cls(z3, z3.copy(), z3.copy(), np.zeros(0, np.int8), np.zeros(3), dict(stats or {}))


def vpl_scene(scene, vpls: VPLs):
    """A shallow copy of ``scene`` whose only lights are the VPLs (as the
    oriented group; omni and directional groups empty): the indirect light."""
    z3 = np.zeros((0, 3), np.float32)
    z1 = np.zeros(0, np.float32)
    return dataclasses.replace(
        scene, omni_position=z3, omni_intensity=z3, omni_spot_axis=z3,
        omni_spot_cos_half=z1, omni_spot_blend=z1,
        directional_direction=z3, directional_irradiance=z3,
        oriented_position=np.ascontiguousarray(vpls.position, np.float32),
        oriented_normal=np.ascontiguousarray(vpls.normal, np.float32),
        oriented_intensity=np.ascontiguousarray(vpls.intensity, np.float32))


def with_vpls(scene, vpls: VPLs, clamp: float, bounces: int | None = None, cancel=None):
    """A shallow copy of ``scene`` lit by its own lights and the VPLs: the
    VPLs are appended to the oriented group (Scene.n_vpl of them, last) and
    their G is clamped at the distance ``clamp`` (Scene.vpl_clamp).
    bounces: the bounce limit k the VPLs were traced with, for the clamp
    compensation (clamp_compensation.py), None: not set (its points see
    every VPL). A path camera point -> level-l compensation point -> VPL of
    depth b has b + l diffuse bounces, so the level-l points may see only
    the VPLs of depth b <= k - l: after the VPLs come, for each level l =
    1 .. min(k, COMPENSATION_LEVELS), copies of the VPLs of depth <= k - l
    (Scene.vpl_level = l; the VPLs traced: 0), each level's own light set
    and hence its own tree (lightsets._with_vpl_levels), so the camera
    points' VPL tree stays the one over every VPL (Scene.n_vpl counts the
    copies, Scene.n_vpl_traced not).
    cancel: checked (cancel.check) at the start, before each of the three
    concatenations and before Scene.validate, its longest step (about 1 s of 4 s at 4.2M
    VPLs with the copies, two shared cores at load 21); it changes no
    array."""
    if scene.n_vpl:
        raise ValueError("with_vpls: the scene already holds VPLs")
    from .lightsets import COMPENSATION_LEVELS, vpl_groups
    check_cancel(cancel)
    light = np.arange(len(vpls))                   # (n_vpl,) each VPL light's index into vpls
    level = None
    if bounces is not None:
        k = int(bounces)
        parts = [light] + [np.flatnonzero(vpls.bounce.astype(np.int64) <= k - lv)     # b <= k - l
                           for lv in range(1, min(k, COMPENSATION_LEVELS) + 1)]
        light = np.concatenate(parts)
        level = np.concatenate([np.full(p.size, lv, np.int32) for lv, p in enumerate(parts)])
    def cat(a, b):
        check_cancel(cancel)
        return np.ascontiguousarray(np.concatenate([a, b[light]]), np.float32)
    source = getattr(vpls, "source", None)
    out = dataclasses.replace(
        scene,
        oriented_position=cat(scene.oriented_position, vpls.position),
        oriented_normal=cat(scene.oriented_normal, vpls.normal),
        oriented_intensity=cat(scene.oriented_intensity, vpls.intensity),
        n_vpl=int(light.size), vpl_clamp=float(clamp),
        vpl_light_group=vpl_groups(scene, None if source is None else np.asarray(source)[light]),
        vpl_level=level, vpl_bounces=0 if bounces is None else int(bounces))
    check_cancel(cancel)
    return out.validate()


# --------------------------------------------------------------------------
# light power
# --------------------------------------------------------------------------
def spot_solid_angle(cos_half: np.ndarray, blend: np.ndarray) -> np.ndarray:
    """Omega (K,) float64 = int spot(w) dw over the sphere for the spot
    parameters cos_half (K,), blend (K,) (shading.spot_factor):

        Omega = 2 pi int_{-1}^{1} spot(c) dc = 2 pi (1 - c_h) (1 - b/2)

    (smoothstep ramp of width (1 - c_h) b with mean 1/2, then 1 up to c = 1);
    4 pi for a plain omni light (cos_half < -1)."""
    ch = np.asarray(cos_half, np.float64)
    b = np.asarray(blend, np.float64)
    omega = 2.0 * math.pi * (1.0 - ch) * (1.0 - 0.5 * b)
    return np.where(ch < -1, 4.0 * math.pi, omega)


def bounding_sphere(scene):
    """(centre (3,) float64, radius float) of the scene's bounding box."""
    lo, hi = scene.bounds()
    return 0.5 * (lo + hi), max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)


def light_powers(scene) -> dict:
    """Emitted power (W, RGB float64) of every light, per group:
    {"omni": (No,3), "oriented": (Nr,3), "directional": (Nd,3)} (formulas in
    the module docstring)."""
    _, radius = bounding_sphere(scene)
    omni = scene.omni_intensity.astype(np.float64) * spot_solid_angle(
        scene.omni_spot_cos_half, scene.omni_spot_blend)[:, None]          # I Omega
    oriented = math.pi * scene.oriented_intensity.astype(np.float64)        # pi I
    directional = (math.pi * radius * radius) * scene.directional_irradiance.astype(np.float64)  # E pi R^2
    return {"omni": omni, "oriented": oriented, "directional": directional}


# --------------------------------------------------------------------------
# sampling helpers (float64)
# --------------------------------------------------------------------------
def _cosine_directions(n: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Cosine-weighted directions (R,3) about unit n (R,3), pdf cos/pi:
    Malley's method on the concentric disk point of (u1, u2)."""
    x, y = concentric_disk(u1, u2)
    z = np.sqrt(np.maximum(0.0, 1.0 - x * x - y * y))
    t, b = orthonormal_basis(n)
    d = x[:, None] * t + y[:, None] * b + z[:, None] * n
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _spot_cosines(u: np.ndarray, cos_half: np.ndarray, blend: np.ndarray) -> np.ndarray:
    """c = cos(angle to the axis) (R,) distributed with density
    spot(c) / int spot (c in [c_h, 1]) by the inverse CDF of u (R,) in [0,1).

    Mass over c: ramp w_r = (1 - c_h) b / 2, flat w_f = (1 - c_h)(1 - b).
    m = u (w_r + w_f). Ramp (m < w_r): with s = (c - c_h) / ((1 - c_h) b),
    int_0^s smoothstep = s^3 - s^4 / 2 = m / ((1 - c_h) b), solved for s by
    bisection (monotone); flat: c = c_h + (1 - c_h) b + (m - w_r)."""
    ch = cos_half.astype(np.float64)
    b = blend.astype(np.float64)
    width = (1.0 - ch) * b                       # ramp width in c
    w_r = 0.5 * width
    m = u * (w_r + (1.0 - ch) * (1.0 - b))
    c = ch + width + (m - w_r)                   # flat part
    ramp = m < w_r
    if ramp.any():
        y = m[ramp] / width[ramp]                # in [0, 1/2)
        lo = np.zeros_like(y)
        hi = np.ones_like(y)
        for _ in range(40):                      # bisection, 2^-40
            mid = 0.5 * (lo + hi)
            below = mid ** 3 - 0.5 * mid ** 4 < y
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        c[ramp] = ch[ramp] + 0.5 * (lo + hi) * width[ramp]
    return np.clip(c, -1.0, 1.0)


# --------------------------------------------------------------------------
# emission
# --------------------------------------------------------------------------
def _emit(scene, n: int, rng: np.random.Generator, offset: float, cancel=None):
    """n light particles over all lights (stratified CDF over the luminance of
    the lights' power). Returns origin (n,3), direction (n,3) unit, power
    (n,3) all float64, particle counts per group and the light of each
    particle (n,) int64 (VPLs.source). cancel: checked before every chunk of
    PARTICLE_CHUNK particles (the random numbers drawn first, as one call
    each in the unchunked order: the particles do not depend on it)."""
    powers = light_powers(scene)
    kinds = LIGHT_KINDS
    phi = np.concatenate([powers[k] for k in kinds])                  # (L,3)
    group = np.repeat(np.arange(3), [powers[k].shape[0] for k in kinds])
    weight = phi @ _LUM64                                            # lum(Phi_l)
    from .lightsets import particle_rules
    rules = particle_rules(scene)
    if rules is not None:   # (a light whose Ray Visibility > Diffuse is off lights no diffuse bounce)
        weight = np.where(rules[1], weight, 0.0)
    total = float(weight.sum())
    counts_per_kind = {k: 0 for k in kinds}
    if n <= 0 or not total > 0:
        z = np.zeros((0, 3))
        return z, z.copy(), z.copy(), counts_per_kind, np.zeros(0, np.int64)
    xi_light, xi_u1, shift = rng.random(n), rng.random(n), rng.random(len(weight))
    chunks = [slice(a, min(a + PARTICLE_CHUNK, n)) for a in range(0, n, PARTICLE_CHUNK)]
    # stratified inverse CDF: u_k = (k + xi_k) / n, light = first cdf > u_k
    cdf = np.cumsum(weight) / total
    light = np.empty(n, np.int64)
    for rows in chunks:
        check_cancel(cancel)
        u = (np.arange(rows.start, rows.stop) + xi_light[rows]) / n
        lr = np.minimum(np.searchsorted(cdf, u, side="right"), len(weight) - 1)
        # a zero-weight light can only be chosen through float rounding at the top
        light[rows] = np.where(weight[lr] > 0, lr, np.flatnonzero(weight > 0)[-1])
    # index j of each particle among its light's c_l particles (sorted by light)
    counts = np.bincount(light, minlength=len(weight))
    start = np.cumsum(counts) - counts
    p = weight / total
    origin, direction, power = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    for rows in chunks:
        check_cancel(cancel)
        o, d, pw, kinds_rows = _emit_rows(scene, light[rows], np.arange(rows.start, rows.stop), xi_u1[rows],
                                          shift, counts, start, phi, p, group, n, offset)
        origin[rows], direction[rows], power[rows] = o, d, pw
        for k, m in kinds_rows.items():
            counts_per_kind[k] += m
    return origin, direction, power, counts_per_kind, light


def _emit_rows(scene, light, k, xi_u1, shift, counts, start, phi, p, group, n, offset):
    """_emit's particles k (R,) of lights ``light`` (R,): origin, direction,
    power (R,3) float64 and their counts per kind. xi_u1 (R,) their
    stratification draws, shift (L,) the lights' golden-sequence shifts,
    counts / start (L,) the particles per light and the first one's index,
    p (L,) the lights' selection probabilities."""
    counts_per_kind = {}
    # Phi_l / (n p_l): every particle carries the same luminance total / n
    power = phi[light] / (n * p[light])[:, None]
    j = k - start[light]
    c = counts[light]
    u1 = (j + xi_u1) / c                                              # stratified
    u2 = np.mod(j * _INV_GOLDEN + shift[light], 1.0)                  # rotated golden sequence
    g = group[light]

    origin = np.empty((light.shape[0], 3))
    direction = np.empty((light.shape[0], 3))
    n_omni = scene.n_omni
    n_orient = scene.n_oriented

    sel = np.flatnonzero(g == 0)
    if sel.size:
        li = light[sel]
        pos = scene.omni_position[li].astype(np.float64)
        ch = scene.omni_spot_cos_half[li]
        plain = ch < -1
        d = np.empty((sel.size, 3))
        # plain omni: uniform sphere, z = 1 - 2 u1, azimuth 2 pi u2 (Archimedes)
        pl = np.flatnonzero(plain)
        if pl.size:
            z = 1.0 - 2.0 * u1[sel[pl]]
            r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
            a = 2.0 * math.pi * u2[sel[pl]]
            d[pl] = np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)
        sp = np.flatnonzero(~plain)
        if sp.size:
            ls = li[sp]
            cz = _spot_cosines(u1[sel[sp]], scene.omni_spot_cos_half[ls], scene.omni_spot_blend[ls])
            r = np.sqrt(np.maximum(0.0, 1.0 - cz * cz))
            a = 2.0 * math.pi * u2[sel[sp]]
            axis = scene.omni_spot_axis[ls].astype(np.float64)
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            t, b = orthonormal_basis(axis)
            d[sp] = (r * np.cos(a))[:, None] * t + (r * np.sin(a))[:, None] * b + cz[:, None] * axis
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        direction[sel] = d
        origin[sel] = pos + point_offset(pos, offset)[:, None] * d                 # y + eps_y d
        ies_lights = getattr(scene, "ies_omni", None)
        if ies_lights is not None:
            # an IES light's intensity is its profile's bound: each particle
            # carries the profile's Fac / bound in its direction (ies.IESLights)
            f = ies_lights.factor(li, -d)
            if f is not None:
                power[sel] *= f[:, None]
        counts_per_kind["omni"] = int(sel.size)

    sel = np.flatnonzero(g == 1)
    if sel.size:
        li = light[sel] - n_omni
        nrm = scene.oriented_normal[li].astype(np.float64)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        d = _cosine_directions(nrm, u1[sel], u2[sel])                 # pdf cos / pi
        direction[sel] = d
        pos = scene.oriented_position[li].astype(np.float64)
        origin[sel] = pos + point_offset(pos, offset)[:, None] * d                 # y + eps_y d
        from .sphere_lights import light_factors
        f = light_factors(scene, li, d)     # a spot sphere's cone along d (sphere_lights.py)
        if f is not None:
            power[sel] *= f[:, None]
        counts_per_kind["oriented"] = int(sel.size)

    sel = np.flatnonzero(g == 2)
    if sel.size:
        li = light[sel] - n_omni - n_orient
        centre, radius = bounding_sphere(scene)
        to_light = scene.directional_direction[li].astype(np.float64)
        to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
        x, y = concentric_disk(u1[sel], u2[sel])                      # uniform on the unit disk
        t, b = orthonormal_basis(to_light)
        # disk of radius R perpendicular to d, centred at c + 1.01 R d:
        # outside the bounding sphere, so every scene point lies in front of it
        origin[sel] = (centre + (1.01 * radius + offset) * to_light
                       + radius * (x[:, None] * t + y[:, None] * b))
        direction[sel] = -to_light
        counts_per_kind["directional"] = int(sel.size)
    return origin, direction, power, counts_per_kind


# --------------------------------------------------------------------------
# particle tracing
# --------------------------------------------------------------------------
def _albedo(scene, tri, u, v, position, direction, geo_normal) -> tuple:
    """((H,3) float64 diffuse albedo rho, (H,) float64 coverage alpha) at
    particle hits, from the material evaluated at the hit
    (surface.evaluate_surface: textures, attributes; the interpolated
    normal). The surface scatters alpha of the flux (rho alpha Phi leaves it
    diffusely), the rest goes straight on (_surface_hits)."""
    n = scene.tri_normals[tri].astype(np.float64)
    uu = np.asarray(u, np.float64)[:, None]
    vv = np.asarray(v, np.float64)[:, None]
    shading = (1 - uu - vv) * n[:, 0] + uu * n[:, 1] + vv * n[:, 2]
    shading /= np.maximum(np.linalg.norm(shading, axis=1, keepdims=True), 1e-30)
    sample = evaluate_surface(scene, SurfaceHit(
        tri=tri, u=np.asarray(u, np.float32), v=np.asarray(v, np.float32),
        position=np.ascontiguousarray(position, np.float32), direction=np.ascontiguousarray(direction, np.float32),
        normal=np.ascontiguousarray(shading, np.float32), geo_normal=np.ascontiguousarray(geo_normal, np.float32),
        # (a VPL's surface is what a diffuse bounce from a camera hit meets:
        # path_state.py; its ray length is not defined, the export warns)
        path=PathState.diffuse_bounce(len(tri))))
    return sample.diffuse.astype(np.float64), sample.alpha.astype(np.float64)


@dataclasses.dataclass
class _ParticleHits:
    """The surfaces a bounce's particles meet (H rows): position (H,3)
    float64, geo_normal (H,3) facing the incoming side, direction (H,3) the
    incoming direction, tri (H,) int, rho (H,3) diffuse albedo times alpha,
    power (H,3) the flux arriving (before alpha), source (H,) int32, alpha
    (H,) the surface's coverage."""

    position: np.ndarray
    geo_normal: np.ndarray
    direction: np.ndarray
    tri: np.ndarray
    rho: np.ndarray
    power: np.ndarray
    source: np.ndarray
    alpha: np.ndarray


# Particles traced between two cancel checks within a bounce (Esc / SIGTERM
# wait for at most one chunk: a bounce of a 4,194,304 VPL budget is millions
# of particles). The chunks draw no random numbers and their hits are put
# back in the unchunked order, so the VPLs do not depend on it.
PARTICLE_CHUNK = 65536


def _surface_hits(scene, tracer, origin, direction, power, source, offset, geo_normals,
                  cancel=None) -> _ParticleHits:
    """_surface_hits_of over chunks of PARTICLE_CHUNK particles, with the
    cancel check (cancel.check) before each chunk; the rows as one call
    over all R particles gives them (each layer's hits of every chunk in
    particle order, then the next layer's), bit for bit."""
    r = origin.shape[0]
    chunks = []
    for start in range(0, max(r, 1), PARTICLE_CHUNK):
        check_cancel(cancel)
        rows = slice(start, start + PARTICLE_CHUNK)
        chunks.append(_surface_hits_of(scene, tracer, origin[rows], direction[rows], power[rows],
                                       source[rows], offset, geo_normals))
    # layer by layer, chunk by chunk: the unchunked call's order
    parts = [c[layer] for layer in range(max(len(c) for c in chunks)) for c in chunks if layer < len(c)]
    return _ParticleHits(*[np.concatenate(col) if len(parts) > 1 else col[0] for col in zip(*parts)])


def _surface_hits_of(scene, tracer, origin, direction, power, source, offset, geo_normals) -> list:
    """Trace one bounce of particles (R rows) to the surfaces they meet:
    per transparent layer, the tuple of _ParticleHits' columns of its hits.

    Blender's alpha mixes a surface's BSDF (weight alpha) with a transparent
    BSDF (weight 1 - alpha), as Cycles renders it: of the flux Phi arriving,
    alpha Phi meets the BSDF (rho alpha Phi leaves diffusely: the VPL) and
    (1 - alpha) Phi goes straight on, deterministically split (no random
    numbers: an opaque scene's particles are unchanged). The part going on
    meets the next surface within the same diffuse bounce (a transparent
    bounce is not a diffuse one), up to TRANSPARENT_SHADOW_LAYERS surfaces
    (Cycles' default max_transparent_bounces, as the shadow rays); beyond
    them it is absorbed. Alpha is the evaluated one (textured alpha
    included); where every hit is opaque, one layer."""
    parts = []
    layers = TRANSPARENT_SHADOW_LAYERS
    for layer in range(layers + 1):
        hits = tracer.intersect(origin.astype(np.float32), direction.astype(np.float32))
        hit = np.flatnonzero((hits.tri >= 0) & np.isfinite(hits.t))
        tri = hits.tri[hit]
        v = scene.tri_vertices[tri].astype(np.float64)                 # (H,3,3)
        bu = hits.u[hit].astype(np.float64)[:, None]
        bv = hits.v[hit].astype(np.float64)[:, None]
        p = v[:, 0] + bu * (v[:, 1] - v[:, 0]) + bv * (v[:, 2] - v[:, 0])
        ng = geo_normals[tri].astype(np.float64)
        wi = direction[hit]
        ng[(ng * wi).sum(1) > 0] *= -1                                 # face the incoming side
        rho, alpha = _albedo(scene, tri, hits.u[hit], hits.v[hit], p, wi, ng)
        arriving = power[hit]
        parts.append((p, ng, wi, tri, rho * alpha[:, None], arriving, source[hit], alpha))
        on = np.flatnonzero(alpha < 1) if layer < layers else np.zeros(0, np.int64)
        if on.size == 0:
            break
        # (1 - alpha) Phi straight on, from just past the surface
        origin = p[on] - point_offset(p[on], offset)[:, None] * ng[on]         # p - eps_p n
        direction = wi[on]
        power = arriving[on] * (1.0 - alpha[on])[:, None]
        source = source[hit][on]
    return parts


def _trace(scene, tracer, n, bounces, rng, russian_roulette, offset, geo_normals, cancel=None):
    """Trace n particles for ``bounces`` diffuse bounces. Returns the VPL
    arrays (float64 / int8) and per-batch statistics. cancel: checked before
    every chunk of PARTICLE_CHUNK particles of every bounce (cancel.check)."""
    origin, direction, power, per_kind, source = _emit(scene, n, rng, offset, cancel)
    out_pos, out_nrm, out_int, out_bounce, out_src = [], [], [], [], []
    from .lightsets import particle_rules
    rules = particle_rules(scene)
    linked = rules is not None and rules[2] is not None and scene.tri_object is not None
    per_bounce = []
    for bounce in range(1, bounces + 1):
        if origin.shape[0] == 0:
            break
        met = _surface_hits(scene, tracer, origin, direction, power, source, offset, geo_normals, cancel)
        # the flux meeting a BSDF: alpha Phi of what arrives (opaque: all);
        # escaped: the rest (missed everything, or absorbed past the layers)
        arriving = met.power * met.alpha[:, None]
        info = {"rays": int(origin.shape[0]), "hits": int(len(met.tri)),
                "flux_escaped": (power.sum(0) - arriving.sum(0)),
                "flux_arriving": arriving.sum(0)}
        tri, source, p, ng, rho = met.tri, met.source, met.position, met.geo_normal, met.rho
        reflected = rho * met.power                                    # flux leaving: rho alpha Phi
        info["flux_reflected"] = reflected.sum(0)
        keep = np.flatnonzero(reflected.max(1) > 0)                    # black surfaces absorb
        vpl = keep
        if linked:
            # light linking: a VPL only on its light's receivers (the particle goes on)
            obj = np.asarray(scene.tri_object, np.int64)[tri[keep]]
            vpl = keep[rules[2][rules[0][source[keep]], obj]]
        out_pos.append(p[vpl])
        out_nrm.append(ng[vpl])
        out_int.append(reflected[vpl] / math.pi)                       # J = rho Phi / pi
        out_bounce.append(np.full(vpl.size, bounce, np.int8))
        out_src.append(source[vpl])
        info["vpls"] = int(vpl.size)
        per_bounce.append(info)
        if bounce == bounces:
            break
        # continue: cosine-weighted about the normal, power rho Phi (/ q)
        p, ng, rho, reflected = p[keep], ng[keep], rho[keep], reflected[keep]
        source = source[keep]
        if russian_roulette:
            q = np.clip(rho.max(1), 0.0, 1.0)                          # survival probability
            live = np.flatnonzero(rng.random(q.size) < q)
            reflected = reflected[live] / q[live][:, None]
            p, ng = p[live], ng[live]
            source = source[live]
        xi = rng.random((2, p.shape[0]))
        direction = _cosine_directions(ng, xi[0], xi[1])
        origin = p + point_offset(p, offset)[:, None] * ng                     # p + eps_p n
        power = reflected
    cat = (lambda parts, shape: np.concatenate(parts) if parts else np.zeros(shape))
    return (cat(out_pos, (0, 3)), cat(out_nrm, (0, 3)), cat(out_int, (0, 3)),
            cat(out_bounce, (0,)).astype(np.int8), per_bounce, per_kind, cat(out_src, (0,)).astype(np.int32))


def generate_vpls(scene, tracer, n_vpls: int, bounces: int = 1, seed: int = 0,
                  russian_roulette: bool = True, max_particles: int | None = None,
                  pilot_fraction: float = 0.125, cancel=None) -> VPLs:
    """Instant radiosity (Keller 1997): about ``n_vpls`` VPLs for the
    indirect light of up to ``bounces`` diffuse bounces of every light of
    ``scene`` (omni and spot, oriented, directional), traced with ``tracer``
    (a raytrace.Tracer over scene.tri_vertices). Deterministic for a seed.

    russian_roulette: paths continue with probability min(1, max rho) (see
    the module docstring); False: every path continues with power rho Phi.
    max_particles: cap on the particles traced (default 64 * n_vpls), for
    scenes where most particles escape.
    cancel: a callback checked before every chunk of PARTICLE_CHUNK
    particles of every bounce of every batch; True raises cancel.Cancelled.

    Returns VPLs; ``stats`` holds n_vpls, n_target, n_particles, n_pilot,
    particles_per_kind, per_bounce (list of dicts: rays, hits, vpls and the
    RGB fluxes escaped / arriving / reflected of that bounce, W), power_vpls
    (3,) (sum of pi J), russian_roulette, time_s.
    """
    t0 = time.perf_counter()
    n_vpls = int(n_vpls)
    bounces = int(bounces)
    if bounces < 1:
        raise ValueError(f"bounces: expected >= 1, got {bounces}")
    powers = light_powers(scene)
    emitted = sum(v.sum(0) for v in powers.values()).astype(np.float64)
    stats = {"n_target": n_vpls, "bounces": bounces, "russian_roulette": bool(russian_roulette),
             "n_particles": 0, "n_pilot": 0, "particles_per_kind": {}, "per_bounce": []}
    if n_vpls <= 0 or not float(emitted @ _LUM64) > 0:
        out = VPLs.empty(stats)
        out.emitted_power = emitted
        out.stats.update(n_vpls=0, power_vpls=np.zeros(3), time_s=time.perf_counter() - t0)
        return out
    max_particles = int(max_particles if max_particles is not None else 64 * n_vpls)
    rng = np.random.default_rng(seed)
    offset = shadow_offset(scene)
    geo_normals = face_normals(scene.tri_vertices)

    n_pilot = int(min(n_vpls, max(math.ceil(pilot_fraction * n_vpls), 256)))
    batches = [(n_pilot, _trace(scene, tracer, n_pilot, bounces, rng, russian_roulette,
                                offset, geo_normals, cancel))]
    got = batches[0][1][0].shape[0]
    per_particle = got / n_pilot
    n_rest = 0
    if got < n_vpls and per_particle > 0:
        n_rest = int(round((n_vpls - got) / per_particle))
        n_rest = max(0, min(n_rest, max_particles - n_pilot))
        if n_rest > 0:
            batches.append((n_rest, _trace(scene, tracer, n_rest, bounces, rng, russian_roulette,
                                           offset, geo_normals, cancel)))
    n_total = n_pilot + n_rest

    # merge: each batch is unbiased for its own particle count; weight N_b / N
    pos, nrm, inten, bnc, src = [], [], [], [], []
    per_bounce = [dict(rays=0, hits=0, vpls=0, flux_escaped=np.zeros(3), flux_arriving=np.zeros(3),
                       flux_reflected=np.zeros(3)) for _ in range(bounces)]
    per_kind = {"omni": 0, "oriented": 0, "directional": 0}
    for n_b, (p, nr, j, b, pb, pk, sc) in batches:
        w = n_b / n_total
        src.append(sc)
        pos.append(p)
        nrm.append(nr)
        inten.append(j * w)
        bnc.append(b)
        for k, v in pk.items():
            per_kind[k] += v
        for acc, info in zip(per_bounce, pb):
            for key in ("rays", "hits", "vpls"):
                acc[key] += info[key]
            for key in ("flux_escaped", "flux_arriving", "flux_reflected"):
                acc[key] = acc[key] + w * info[key]
    position = np.ascontiguousarray(np.concatenate(pos), np.float32)
    normal = np.concatenate(nrm)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    intensity64 = np.concatenate(inten)
    out = VPLs(position=position,
               normal=np.ascontiguousarray(normal, np.float32),
               intensity=np.ascontiguousarray(intensity64, np.float32),
               bounce=np.concatenate(bnc).astype(np.int8),
               emitted_power=emitted, stats=stats, source=np.concatenate(src).astype(np.int32))
    stats.update(n_vpls=len(out), n_particles=n_total, n_pilot=n_pilot,
                 particles_per_kind=per_kind, per_bounce=per_bounce,
                 power_vpls=math.pi * intensity64.sum(0),
                 time_s=time.perf_counter() - t0)
    return out


# --------------------------------------------------------------------------
# clamping
# --------------------------------------------------------------------------
def clamp_distance(vpls: VPLs, scene, fraction: float = 0.02, mode: str = "diagonal") -> float:
    """A suggested minimum distance d_min for clamping the VPLs' geometric
    term G = cos cos / d^2 to cos cos / max(d^2, d_min^2).

    mode "diagonal": fraction * the scene diagonal (the default 2%: the
    clamped region is small against the room, the bias stays a few percent
    of the indirect light; clamped_energy_fraction measures it).
    mode "spacing": fraction * 50 * the mean VPL spacing sqrt(A / N), A the
    area of the triangles with a non-black diffuse albedo (with the default
    fraction, one mean spacing: below it the VPLs are seen as isolated
    spikes rather than a smooth light distribution)."""
    if mode == "diagonal":
        return float(fraction) * scene.diagonal()
    if mode == "spacing":
        v = scene.tri_vertices.astype(np.float64)
        area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
        lit = scene.mat_diffuse[scene.tri_material].max(1) > 0
        spacing = math.sqrt(float(area[lit].sum()) / max(len(vpls), 1))
        return float(fraction) * 50.0 * spacing
    raise ValueError(f"mode: expected 'diagonal' or 'spacing', got {mode!r}")


# The probe's far pairs (d >= d_min: unclamped, they count in the total
# only) are traced for one VPL in `stride` (stride = ceil(N / FAR_VPLS))
# and weighted by stride: a systematic sample of the VPLs, so the total is
# unbiased over the stride's offsets (exact summed over them). The near
# pairs, which hold all of the removed light, are traced for every VPL,
# found in a grid of cells of side d_min (_probe_pairs).
# (conference 160x120, 256 points x 32,301 VPLs: 0.23 CPU s, 10.15% removed,
# against 2.00 s for every pair; tools/bench/clamp_probe.py, docs/PERFORMANCE.md)
FAR_VPLS = 2048


def clamped_energy_fraction(points_position, points_normal, points_diffuse, vpls: VPLs, tracer,
                            d_min: float, offset: float | None = None,
                            block_pairs: int = 1 << 20, far_vpls: int | None = None,
                            far_offset: int = 0) -> float:
    """Fraction of the VPLs' exact diffuse contribution at P shading points
    that clamping G to 1/max(d^2, d_min^2) removes (luminance-weighted):
    removed / total of clamped_energy_sums (0 when the total is 0)."""
    removed, total = clamped_energy_sums(points_position, points_normal, points_diffuse, vpls, tracer,
                                         d_min, offset, block_pairs, far_vpls, far_offset)
    return removed / total if total > 0 else 0.0


def clamped_energy_sums(points_position, points_normal, points_diffuse, vpls: VPLs, tracer,
                        d_min: float, offset: float | None = None, block_pairs: int = 1 << 20,
                        far_vpls: int | None = None, far_offset: int = 0) -> tuple[float, float]:
    """(removed, total): the luminance the clamp removes from the VPLs' exact
    diffuse contribution at P shading points, and that contribution:

        C_pv   = rho_p / pi * max(0, n_p . w) * max(0, n_v . -w) * V_pv * J_v / d^2
        C'_pv  = same with 1 / max(d^2, d_min^2)
        removed = sum lum(C - C')  over the near pairs (d < d_min), every VPL
        total   = sum_near lum(C) + s * sum_far lum(C) over the VPLs v with
                  v = far_offset (mod s), s = ceil(N / far_vpls)

    (far pairs: C = C'; the systematic sample is unbiased over the offsets
    0..s-1 and exact summed over them; far_vpls None: FAR_VPLS, 0: every
    VPL, s = 1). One shadow ray per traced pair with C > 0, vectorised in
    blocks of about ``block_pairs`` pairs. points_position (P,3),
    points_normal (P,3) unit (facing the viewer; also the shadow-ray offset
    direction), points_diffuse (P,3) rho_d. offset: shadow.shadow_offset's
    ray-length term (default: over the points' and VPLs' box); the rays
    start and stop shadow.point_offset off both ends.
    """
    x = np.asarray(points_position, np.float32).reshape(-1, 3)
    nx = np.asarray(points_normal, np.float32).reshape(-1, 3)
    rho = np.asarray(points_diffuse, np.float64).reshape(-1, 3)
    n_p, n_v = x.shape[0], len(vpls)
    if n_p == 0 or n_v == 0:
        return 0.0, 0.0
    if offset is None:   # (shadow.shadow_offset's k T 2^-23 over the points' and VPLs' box: T = 2 D)
        both = np.concatenate([x, vpls.position]).astype(np.float64)
        offset = OFFSET_ULPS * ULP * 2 * max(float(np.linalg.norm(both.max(0) - both.min(0))), 1e-3)
    eps_x = point_offset(x, offset)                                    # (P,) shadow.point_offset
    eps_v = point_offset(vpls.position, offset)                        # (N,)
    d_min2 = float(d_min) ** 2
    far_vpls = FAR_VPLS if far_vpls is None else int(far_vpls)
    stride = max(1, -(-n_v // far_vpls)) if far_vpls > 0 else 1     # s = ceil(N / far_vpls)
    far_traced = (np.arange(n_v) % stride) == (int(far_offset) % stride)   # (N,) bool
    # K_pv = sum_c w_c rho_pc J_vc / pi: luminance of the colour product
    j_lum = vpls.intensity.astype(np.float64) * _LUM64                 # (N,3)
    total = 0.0
    removed = 0.0
    for pt, vl, w, d2 in _probe_pairs(x, vpls.position, d_min, far_traced, stride, int(block_pairs)):
        w = w.astype(np.float64)
        d2 = d2.astype(np.float64)
        d = np.sqrt(d2)
        inv_d = np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)
        w *= inv_d[:, None]
        cos_p = np.einsum("ij,ij->i", nx[pt], w)
        cos_v = -np.einsum("ij,ij->i", vpls.normal[vl], w)
        k = np.einsum("ij,ij->i", rho[pt], j_lum[vl]) / np.pi
        cc = np.maximum(cos_p, 0) * np.maximum(cos_v, 0) * k
        live = np.flatnonzero((cc > 0) & (d > 0))
        if live.size == 0:
            continue
        e_x = eps_x[pt[live]]
        origin = x[pt[live]] + e_x[:, None] * nx[pt[live]]                 # x + eps_x n
        tfar = np.maximum(d[live] - e_x - eps_v[vl[live]], 0).astype(np.float32)   # d - eps_x - eps_v
        blocked = tracer.occluded(origin, w[live].astype(np.float32), tfar)
        vis = live[~blocked]
        cc_v, d2_v = cc[vis], d2[vis]
        exact = cc_v / d2_v                                            # G = cos cos / d^2
        near = d2_v < d_min2
        # (near: every VPL, weight 1; far: C' = C, weight stride)
        total += float(exact[near].sum()) + stride * float(exact[~near].sum())
        removed += float((exact[near] - cc_v[near] / d_min2).sum())    # C - C', d < d_min
    return removed, total


_NEIGHBOURS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], np.int64)  # (27,3)


def _probe_pairs(x, vpl_position, d_min, far_traced, stride, block_pairs):
    """The probe's traced (point, VPL) pairs in chunks of about block_pairs:
    yields (pt (M,) int64, vl (M,) int64, w (M,3) float32 = p_v - x_pt,
    d2 (M,) float32 = |w|^2). stride 1: every pair, point rows at a time.
    Else every pair with d2 < d_min^2 (found in a grid of cells of side
    d_min: such a VPL lies in one of the 27 cells around the point's) and
    the pairs of the VPLs far_traced (N,) with d2 >= d_min^2."""
    n_p, n_v = x.shape[0], vpl_position.shape[0]
    d_min2 = float(d_min) ** 2          # (compared in float64, as the caller's near / far)
    lo = np.minimum(x.min(0), vpl_position.min(0)).astype(np.float64)
    extent = np.maximum(x.max(0), vpl_position.max(0)).astype(np.float64) - lo
    cells = np.prod(extent / float(d_min) + 3) if d_min2 > 0 else 0.0
    if stride == 1 or cells > 2.0 ** 60:
        # every pair (stride 1), or too many cells for an int64 key: the
        # pairs of all VPLs, point rows at a time, filtered
        rows = max(1, block_pairs // n_v)
        for a in range(0, n_p, rows):
            w = (vpl_position[None, :, :] - x[a:a + rows, None, :]).reshape(-1, 3)   # x -> VPL
            d2 = np.einsum("ij,ij->i", w, w)
            pv = np.arange(w.shape[0])
            keep = np.flatnonzero((d2.astype(np.float64) < d_min2) | far_traced[pv % n_v])
            yield a + keep // n_v, keep % n_v, w[keep], d2[keep]
        return
    pt = vl = np.zeros(0, np.int64)
    if d_min2 > 0:
        cell_v = np.floor((vpl_position - lo) / float(d_min)).astype(np.int64) + 1   # (N,3), >= 1
        cell_x = np.floor((x - lo) / float(d_min)).astype(np.int64) + 1              # (P,3)
        dims = np.maximum(cell_v.max(0), cell_x.max(0)) + 2
        key = lambda c: (c[..., 0] * dims[1] + c[..., 1]) * dims[2] + c[..., 2]     # a cell's index
        order = np.argsort(key(cell_v), kind="stable")
        sorted_keys = key(cell_v)[order]
        around = key(cell_x[:, None, :] + _NEIGHBOURS[None])                          # (P,27)
        start = np.searchsorted(sorted_keys, around, side="left").ravel()
        count = np.searchsorted(sorted_keys, around, side="right").ravel() - start
        pt = np.repeat(np.repeat(np.arange(n_p), _NEIGHBOURS.shape[0]), count)
        # the j-th VPL of each cell's run: start + j
        j = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        vl = order[np.repeat(start, count) + j]
    far_v = np.flatnonzero(far_traced)
    pt = np.concatenate([pt, np.repeat(np.arange(n_p), far_v.size)])
    vl = np.concatenate([vl, np.tile(far_v, n_p)])
    n_near = pt.size - n_p * far_v.size
    for a in range(0, pt.size, block_pairs):
        p_, v_ = pt[a:a + block_pairs], vl[a:a + block_pairs]
        w = vpl_position[v_] - x[p_]
        d2 = np.einsum("ij,ij->i", w, w)
        near = d2.astype(np.float64) < d_min2
        # near candidates: only d2 < d_min^2; far ones: only d2 >= d_min^2 (no pair twice)
        keep = np.where(np.arange(a, a + p_.size) < n_near, near, ~near)
        yield p_[keep], v_[keep], w[keep], d2[keep]
