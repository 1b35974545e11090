"""Bias compensation for the VPL clamp: the light the clamp removes, gathered
back by short path-traced rays (Kollig & Keller 2004, "Illumination in the
presence of weak singularities", sec. 3).

The VPLs' indirect light at a shading point x is

    L(x) = int_A f(x) L_o(y -> x) G(x, y) V dA(y),   G = cos_x cos_y / d^2

and the clamp (instant_radiosity.clamp_distance) replaces G by
G_c = cos_x cos_y / max(d^2, d_min^2). The part it removes is

    L_r(x) = int_A f(x) L_o(y) (G - G_c) V dA(y)
           = int_H2 f(x) L_o(y(w)) cos_x max(0, 1 - d^2 / d_min^2) dw

(dA = d^2 / cos_y dw; G - G_c = G max(0, 1 - d^2 / d_min^2)): only the
surfaces closer than d_min contribute. Sampled with K cosine-weighted
directions about x's shading normal (pdf cos_x / pi) and a Lambertian
f = rho_d / pi, one direction's estimate is

    rho_d(x) L_o(y) max(0, 1 - d^2 / d_min^2)

so each ray that hits a surface y at d < d_min adds a secondary shading
point at y of weight  w = rho_d(x) (1 - d^2 / d_min^2) / K  (RGB, folded
into y's rho_d as specular paths fold their throughput), lit by the same
lights and VPLs (Lightcuts gives L_o(y) = rho_d(y) / pi E(y), direct and
clamped indirect). The estimate is unbiased for the first level of the
clamp. Of a point's hits at most KEPT_POINTS become points, drawn in
proportion to their weights (resampled importance, Talbot et al. 2005;
resample_hits), each of weight rho_d(x) S / KEPT_POINTS, S the sum of
its hits' (1 - d^2 / d_min^2) / K: still unbiased, the points' cuts (the
cost) bounded while K rays (cheap) take the hit-or-miss variance down
(16 rays, 2 points: docs/ACCURACY.md, "Issue 16 item 3, session 16"). The clamp at y removes its share of L_o(y) again; a second level
(LEVELS = 2) gathers it back the same way: SECOND_LEVEL_RAYS cosine rays
from each y, a point z at d(y, z) < d_min of weight
w_z = w_y rho_d(y) (1 - d^2 / d_min^2) / K_2 (y's weighted rho_d as x's).
The clamp at z is not compensated (the product of three fractions).
A surface of coverage alpha < 1 on a ray's way takes alpha of its weight
and the ray goes on with the rest (Blender's alpha, as Cycles' paths pass
it; _level), as the particles (instant_radiosity) and the shadow rays do.
The bounce limit k (Indirect Light bounces): a path x -> y -> VPL of depth
b has b + 1 diffuse bounces (z: b + 2), so y may see only the VPLs of depth
<= k - 1 and z those of depth <= k - 2 (its direct light: 2 bounces, no
second level at k = 1). The level-l points are lit by copies of the VPLs
of depth <= k - l in a tree of their own (instant_radiosity.with_vpls,
Scene.vpl_level, lightsets._with_vpl_levels: their receiver columns), the
camera points by the tree over every VPL; min(k, LEVELS) levels.
Measured: Cornell box at a clamp of 0.3 x the diagonal, bias -10.7%
without compensation, -2.3% with one level of 8 rays, -0.55% with the
second level of 1 ray (tests/core/test_clamp_compensation.py). y's diffuse lobe only: VPLs carry diffuse
reflection only (instant_radiosity: glossy lobes deposit no VPLs), so
L_o(y) is y's diffuse radiance, as the VPLs represent it. The points' light
(direct and indirect at y) is all indirect light at x: the Indirect pass
counts all of it (CameraPaths.compensation).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .instant_radiosity import _cosine_directions
from .lightsets import COMPENSATION_LEVELS, compensation_objects
from .path_state import DIFFUSE, REFLECT, PathState
from .shadow import TRANSPARENT_SHADOW_LAYERS, point_offset
from .shading import ShadingPoints
from .specular import CameraPaths, _concat_points, _mix, _uniform

_PATH_COMPENSATION = np.uint64(0xC1A3)     # + j: the j-th compensation ray of a point
_PATH_LEVEL = np.uint64(0xC1A4 << 16)      # + i: the i-th point from a source point, its key
# Levels of compensation: 2 gathers back the clamp at the compensation points
# too (their share of it; the clamp at the second level's points is not
# compensated: the product of three fractions), SECOND_LEVEL_RAYS per point.
LEVELS = COMPENSATION_LEVELS
SECOND_LEVEL_RAYS = 1
# The first level keeps at most KEPT_POINTS points per shading point of
# the hits of its n_rays rays (the setting), resampled (resample_hits):
# the points' cuts are the compensation's cost, the rays cheap. None: every
# hit kept (as before session 16). 2 by measurement (docs/ACCURACY.md, "Issue
# 16 item 3, session 16").
KEPT_POINTS = 2
_PATH_RESAMPLE = np.uint64(0xC1A5 << 16)   # + j: the j-th draw among a point's hits


def compensation_rays(points: ShadingPoints, point_ids: np.ndarray, n_rays: int, offset: float):
    """K = n_rays cosine-weighted directions about each point's shading
    normal, stratified in both dimensions (N-rooks, per point), from the
    points with a diffuse lobe. point_ids (P,) uint64: each point's key for
    its random numbers. Returns (parent (R,) int64 index into points,
    origin (R,3) float32, direction (R,3) float32), the directions below the
    geometric surface dropped (they would leave through it)."""
    k = int(n_rays)
    live = np.flatnonzero(points.diffuse.max(1) > 0)
    if live.size == 0 or k <= 0:
        return np.zeros(0, np.int64), np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32)
    ids = _mix(point_ids[live, None], _PATH_COMPENSATION + np.arange(k, dtype=np.uint64)[None, :])  # (L, k)
    u1 = (np.argsort(_uniform(ids, 1), axis=1) + _uniform(ids, 3)) / k
    u2 = (np.argsort(_uniform(ids, 2), axis=1) + _uniform(ids, 4)) / k
    parent = np.repeat(live, k)
    n = points.normal[parent].astype(np.float64)
    d = _cosine_directions(n, u1.reshape(-1), u2.reshape(-1))       # pdf cos_x / pi
    ng = points.geo_normal[parent].astype(np.float64)
    up = np.einsum("ij,ij->i", d, ng) > 0
    parent, d, ng = parent[up], d[up], ng[up]
    x = points.position[parent]
    origin = x.astype(np.float64) + point_offset(x, offset)[:, None].astype(np.float64) * ng   # x + eps_x ng
    return parent, np.ascontiguousarray(origin, np.float32), np.ascontiguousarray(d, np.float32)


def resample_hits(par, scalar, source_ids, keep):
    """Which hits to keep, at most ``keep`` per source point, and their
    weights: (rows (H',) int64 into the hits, weight (H',) float64).

    par (H,) int64 sorted: each hit's source point; scalar (H,) float64 >= 0
    its estimate's scalar factor s_i (falloff x coverage / rays: the hit's
    weight without rho_d(x)); source_ids (P,) uint64 the source points'
    keys. A source with at most ``keep`` hits keeps them all, s_i as
    they are. One with n > keep hits draws ``keep`` of them with
    replacement, hit i with probability s_i / S (S = sum of its s_i:
    resampled importance, Talbot et al. 2005), each draw of weight S /
    keep; a hit drawn m times is one point of weight m S / keep. Given
    the rays, the expectation over the draws is

        E[sum_j (S / keep) L_j] = keep (S / keep) sum_i (s_i / S) L_i = sum_i s_i L_i,

    the estimate of every hit, so the compensation stays unbiased while its
    points (their cuts: the cost) are bounded by ``keep`` per point and the
    rays' hit-or-miss variance falls with the rays traced."""
    h = par.size
    if h == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    start = np.flatnonzero(np.r_[True, par[1:] != par[:-1]])
    count = np.diff(np.r_[start, h])
    big = count > keep
    if not big.any():
        return np.arange(h), scalar
    group = np.repeat(np.arange(start.size), count)
    small_rows = np.flatnonzero(~big[group])
    # the sources to resample: their hits' cumulative s, globally (a run per source)
    b = np.flatnonzero(big)
    rows_b = np.flatnonzero(big[group])                  # their hits, in order
    cum = np.cumsum(scalar[rows_b])
    run_first = np.r_[0, np.cumsum(count[b])[:-1]]       # each source's first row in rows_b
    before = np.where(run_first > 0, cum[run_first - 1], 0.0)
    total = cum[run_first + count[b] - 1] - before        # S per source
    ids = _mix(source_ids[par[start[b]]][:, None], _PATH_RESAMPLE + np.arange(keep, dtype=np.uint64)[None, :])
    u = (np.arange(keep)[None, :] + _uniform(ids, 1)) / keep      # stratified draws in [0, 1)
    target = before[:, None] + u * total[:, None]                  # (B, keep) on the cumulative axis
    pick = np.searchsorted(cum, target.reshape(-1), side="right")
    last = (run_first + count[b] - 1)[:, None]
    pick = np.minimum(pick.reshape(b.size, keep), last).reshape(-1)   # (rounding at the run's end)
    draw_w = np.repeat(total / keep, keep)
    live = draw_w > 0
    pick, draw_w = pick[live], draw_w[live]
    # a hit drawn m times: one point of weight m S / keep
    uniq, inv = np.unique(pick, return_inverse=True)
    w_b = np.bincount(inv.reshape(-1), weights=draw_w, minlength=uniq.size)
    rows = np.concatenate([small_rows, rows_b[uniq]])
    weight = np.concatenate([scalar[small_rows], w_b])
    order = np.argsort(rows, kind="stable")
    return rows[order], weight[order]


def _level(points, point_ids, k, scene, tracer, tri_normal_geo, surface_points, d_min, offset, level=1,
           keep=None):
    """One level of compensation from ``points`` (their rho_d already
    weighted): k cosine rays each; (the secondary points at the hits closer
    than d_min with rho_d(y) x w folded in, (Y,) index of each one's source
    point, rays traced), or (None, None, rays) when none. keep: at most
    that many points per source point, resampled from its hits
    (resample_hits); None: every hit.

    A hit of coverage alpha < 1 (Blender's alpha: the BSDF weighted alpha,
    a transparent BSDF 1 - alpha, as Cycles' paths pass it) takes alpha of
    the ray's weight; the ray goes on straight with the rest, to the next
    surface still closer than d_min (its falloff at the distance from x),
    through up to TRANSPARENT_SHADOW_LAYERS surfaces as the shadow rays."""
    parent, origin, direction = compensation_rays(points, point_ids, k, offset)
    if parent.size == 0:
        return None, None, 0
    traced = int(parent.size)
    through = np.ones(parent.size)            # the rays' weight left by the surfaces passed
    lead = point_offset(points.position[parent], offset).astype(np.float64)   # the last start's offset (eps_x)
    travelled = lead.copy()   # |origin - x| along the ray (it starts eps_x off x)
    found, weights, sources = [], [], []
    for layer in range(TRANSPARENT_SHADOW_LAYERS + 1):
        hits = tracer.intersect(origin, direction)
        near = (hits.tri >= 0) & np.isfinite(hits.t) & (travelled - lead + hits.t < d_min)
        hits.tri[~near] = -1
        # (a cosine bounce's pdf cos / pi < 8: Cycles' Bevel is sd->N there, min_ray_pdf)
        # y is reached by a diffuse-scattered ray, ``level`` diffuse bounces from the
        # camera point (Light Path; no Principled specular layer there, Reflective
        # Caustics being off: node_programs/ops_bsdf._principled)
        path = PathState.of(origin.shape[0], DIFFUSE | REFLECT, bounce=level, diffuse=level, transparent=layer,
                            ray_length=np.asarray(hits.t, np.float32))
        hit, y, surf = surface_points(scene, tri_normal_geo, origin, direction, hits, path=path,
                                      min_ray_pdf=np.zeros(origin.shape[0]))
        if hit.size == 0:
            break
        d = travelled[hit] + hits.t[hit].astype(np.float64)              # |y - x|
        falloff = np.maximum(0.0, 1.0 - d * d / float(d_min) ** 2)        # (1 - d^2 / d_min^2)+
        alpha = surf.alpha.astype(np.float64)
        par = parent[hit]
        # w = rho_d(x) (1 - d^2/d_min^2) / K, times y's coverage alpha and
        # what the surfaces before y let through
        sc = falloff * alpha * through[hit] / k
        w = points.diffuse[par].astype(np.float64) * sc[:, None]
        live = np.flatnonzero((w.max(1) > 0) & (y.diffuse.max(1) > 0))
        if live.size:
            found.append(y.take(live))
            weights.append(sc[live])
            sources.append(par[live])
        on = np.flatnonzero(alpha < 1) if layer < TRANSPARENT_SHADOW_LAYERS else np.zeros(0, np.int64)
        if on.size == 0:
            break
        # (1 - alpha) of the weight straight on, from just past y
        rows = hit[on]
        lead = point_offset(y.position[on], offset).astype(np.float64)                  # eps_y
        origin = np.ascontiguousarray(y.position[on].astype(np.float64) + lead[:, None] * direction[rows], np.float32)
        direction = np.ascontiguousarray(direction[rows])
        parent, through = parent[rows], through[rows] * (1.0 - alpha[on])
        travelled = d[on] + lead
        traced += int(rows.size)
    if not found:
        return None, None, traced
    y = _concat_points(found) if len(found) > 1 else found[0]
    sc = np.concatenate(weights)
    par = np.concatenate(sources)
    if len(found) > 1:                        # (sorted by source point, as one layer's hits are)
        order = np.argsort(par, kind="stable")
        y, sc, par = y.take(order), sc[order], par[order]
    if keep is not None:                      # at most `keep` points per source (resample_hits)
        rows, sc = resample_hits(par, sc, point_ids, int(keep))
        if rows.size != par.size:
            y, par = y.take(rows), par[rows]
    # w = rho_d(x) (1 - d^2/d_min^2) alpha (through) / K (or its resampled S / keep)
    w = points.diffuse[par].astype(np.float64) * sc[:, None]
    # diffuse lobe only: rho_s = 0, no GGX lobe. Its object: the level's
    # receiver column (lightsets._with_vpl_levels: a level-l point sees the
    # copies of the VPLs of depth <= k - l, the bounce limit)
    obj = y.object
    if getattr(scene, "vpl_level", None) is not None:
        obj = compensation_objects(scene, y.object, level, len(y))
    y = ShadingPoints(y.position, y.normal, y.geo_normal, y.wo, y.diffuse * w.astype(np.float32),
                      np.zeros_like(y.specular), y.exponent, smooth_normal=y.smooth_normal, object=obj)
    return y, par, traced


def compensate(paths: CameraPaths, scene, tracer, tri_normal_geo, surface_points, d_min: float,
               n_rays: int, offset: float, sample_key: np.ndarray | None = None, seed: int = 0) -> CameraPaths:
    """paths with the clamp's compensation points added (module docstring):
    for every shading point with a diffuse lobe, n_rays cosine rays; each
    that hits a surface closer than d_min adds a secondary point (primary
    False) of its sample there. surface_points: render.surface_points.
    sample_key (S,) int64: the samples' keys for the random numbers (None:
    their index); seed: the render's seed, mixed into them (as Cycles' seed
    and the glossy rays', specular.py: another seed, other rays). Returns a new CameraPaths (points sorted by sample) and
    marks the added points in ``compensation`` (their light is the sample's
    indirect light); the input is not changed."""
    points = paths.points
    unchanged = dataclasses.replace(paths, compensation=np.zeros(len(points), bool))
    if len(points) == 0 or n_rays <= 0 or not d_min > 0:
        return unchanged
    keys = (np.arange(paths.alpha.shape[0], dtype=np.uint64) if sample_key is None
            else np.asarray(sample_key).astype(np.uint64))
    # a point's key: the seed, its sample's key and its rank among its sample's points
    first = np.searchsorted(paths.sample, paths.sample, side="left")
    rank = np.arange(len(points)) - first
    seeded = _mix(np.full(keys.shape[0], int(seed) & 0xFFFFFFFF, np.uint64), keys)
    point_ids = _mix(seeded[paths.sample], rank.astype(np.uint64))
    traced = 0
    added, owners = [], []                 # the levels' points and their indices into ``points``' samples
    src, src_ids, src_owner = points, point_ids, np.arange(len(points))
    # the first level: n_rays rays, at most KEPT_POINTS points kept of each point's hits
    k = int(n_rays)
    keep = KEPT_POINTS if KEPT_POINTS is not None and k > KEPT_POINTS else None
    levels = LEVELS
    if getattr(scene, "vpl_level", None) is not None and int(getattr(scene, "vpl_bounces", 0)) > 0:
        # a level-l point's direct light has l diffuse bounces: at most k
        # levels (k = 1: one)
        levels = min(LEVELS, int(scene.vpl_bounces))
    for level in range(1, levels + 1):
        ys, par, rays = _level(src, src_ids, k, scene, tracer, tri_normal_geo, surface_points, d_min, offset,
                               level, keep)
        traced += rays
        if ys is None:
            break
        added.append(ys)
        owners.append(src_owner[par])
        # the next level from these points (their weight already folded in)
        src, src_owner, k, keep = ys, src_owner[par], SECOND_LEVEL_RAYS, None
        # a point's key: its source's and its rank among the source's points
        # (par is sorted: the same whatever the order of the pixels)
        rank = np.arange(len(par)) - np.searchsorted(par, par, side="left")
        src_ids = _mix(src_ids[par], _PATH_LEVEL + rank.astype(np.uint64))
    unchanged = dataclasses.replace(unchanged, rays=paths.rays + traced)
    if not added:
        return unchanged
    y = _concat_points(added) if len(added) > 1 else added[0]
    owner = np.concatenate(owners)
    keep = np.arange(len(owner))
    par = owner
    sample = np.concatenate([paths.sample, paths.sample[par[keep]]])
    primary = np.concatenate([paths.primary, np.zeros(keep.size, bool)])
    order = np.argsort(sample, kind="stable")
    catcher = paths.catcher
    if catcher is not None:
        catcher = np.concatenate([catcher, np.zeros(keep.size, bool)])[order]
    out = CameraPaths(sample=sample[order], primary=primary[order],
                      points=_concat_points([points, y]).take(order),
                      emission=paths.emission, background=paths.background, alpha=paths.alpha,
                      rays=paths.rays + traced, camera_hit=paths.camera_hit,
                      camera_tri=paths.camera_tri, camera_points=paths.camera_points, holdout=paths.holdout,
                      catcher=catcher, catcher_weight=paths.catcher_weight,
                      catcher_background=paths.catcher_background,
                      compensation=np.concatenate([np.zeros(len(points), bool), np.ones(keep.size, bool)])[order])
    return out
