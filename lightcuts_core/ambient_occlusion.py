"""The Ambient Occlusion shader node's estimate (Cycles 5.0.1
kernel/svm/ao.h, svm_ao): the fraction of cosine-weighted directions about
a normal N in which no surface lies within the node's distance.

Cycles traces ``samples`` rays per evaluation (a concentric-disk sample
lifted to the hemisphere, z = sqrt(1 - x^2 - y^2), in the frame
make_orthonormals(N)) and returns unoccluded / samples; a converged Cycles
render shows its expectation,

    AO(P, N) = (1/pi) Int_{H(N)} V(P, w, d) (N . w) dw,

V = 1 where the ray P + t w, 0 < t < d, hits nothing. Here the same
directions are drawn stratified (an m x m jittered grid on the unit square,
m = ceil(sqrt(rays)), mapped through the concentric disk: Shirley & Chiu
1997) with the jitter hashed from the point's position, so that a point
gets the same value however its hits are batched (the exact reference and
Lightcuts share it), and all points x directions go to Embree as one
batch of occlusion rays (chunked to bound memory).

``Occluder`` is what a node_programs.Context holds to trace them: the
scene's ray tracer (anything with ``occluded(origin, direction, tfar)``)
and the ray offset off the surface (Cycles excludes the hit's own
primitive instead: ray.self.prim). Where a material is evaluated without
one (export-time emission, shadow-ray coverage, VPLs), AO is 1, as in
Cycles' shadow and light shader evaluations, whose node feature masks
exclude ray tracing (KERNEL_FEATURE_NODE_RAYTRACE).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import hash as _hash

RAY_CHUNK = 1 << 20   # occlusion rays per Embree call (bounds the (R,3) temporaries)


@dataclasses.dataclass
class Occluder:
    """tracer: has ``occluded(origin (R,3), direction (R,3), tfar (R,)) ->
    (R,) bool`` (and ``intersect(origin, direction) -> raytrace.Hits``
    for the Bevel); offset: shadow.shadow_offset, the ray-length term of
    where the rays start off the surface (shadow.point_offset, along the
    geometric normal, on the ray's side). tri_vertices (T,3,3), tri_normals
    (T,3,3), tri_object (T,) or None: the scene's, for the Bevel node's
    hits on the point's own object (lightcuts_core/bevel.py; None: no Bevel
    rays)."""

    tracer: object
    offset: float
    tri_vertices: np.ndarray | None = None
    tri_normals: np.ndarray | None = None
    tri_object: np.ndarray | None = None


def make_orthonormals(n: np.ndarray) -> tuple:
    """(T, B) (P,3) of unit normals n (P,3), as Cycles' make_orthonormals:
    T = (Nz - Ny, Nx - Nz, Ny - Nx) unless Nx = Ny = Nz, then
    (Nz - Ny, Nx + Nz, -Ny - Nx); normalised; B = N x T."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    same = (x == y) & (x == z)
    t = np.stack([z - y, np.where(same, x + z, x - z), np.where(same, -y - x, y - x)], axis=1)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-30)
    return t, np.cross(n, t)


def concentric_disk(u: np.ndarray, v: np.ndarray) -> tuple:
    """(x, y) on the unit disk of (u, v) in [0,1]^2 (Shirley & Chiu 1997):
    a = 2u - 1, b = 2v - 1; |a| > |b|: r = a, phi = pi/4 b/a; else r = b,
    phi = pi/2 - pi/4 a/b."""
    a, b = 2 * u - 1, 2 * v - 1
    wide = np.abs(a) > np.abs(b)
    r = np.where(wide, a, b)                                   # (0 where a = b = 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(wide, b / a, a / b)
    ratio = np.where(r == 0, 0, ratio)
    phi = np.where(wide, (math.pi / 4) * ratio, math.pi / 2 - (math.pi / 4) * ratio)
    return r * np.cos(phi), r * np.sin(phi)


def stratified_directions(position: np.ndarray, normal: np.ndarray, rays: int) -> np.ndarray:
    """(P,K,3) float32 cosine-weighted unit directions about normal (P,3),
    K = m^2, m = ceil(sqrt(rays)): stratum (i, j) at ((i + xi1) / m,
    (j + xi2) / m), xi hashed from the position's float bits and the
    stratum, through concentric_disk, lifted: D = x T + y B +
    sqrt(1 - x^2 - y^2) N. (A per-point shift of one jittered grid,
    Cranley & Patterson 1976, was tried: the ambient_occlusion matched
    scene's plane 0 went from 0.93% to 1.41% mean error at 16 samples, at
    the same cost.)"""
    p = position.shape[0]
    m = max(int(math.ceil(math.sqrt(max(rays, 1)))), 1)
    k = m * m
    key = _hash.hash_uint(*(_hash._bits(position[:, c]) for c in range(3)))          # (P,) per point
    stratum = np.arange(k, dtype=np.uint32)
    h1 = _hash.hash_uint(np.repeat(key, k), np.tile(stratum, p))
    h2 = _hash.hash_uint(h1, np.tile(stratum, p))
    u = (((stratum % m)[None, :] + (h1 / 4294967296.0).reshape(p, k)) / m).astype(np.float32)    # (i + xi1) / m
    v = (((stratum // m)[None, :] + (h2 / 4294967296.0).reshape(p, k)) / m).astype(np.float32)   # (j + xi2) / m
    local = np.empty((p, k, 3), np.float32)
    local[..., 0], local[..., 1] = concentric_disk(u, v)
    local[..., 2] = np.sqrt(np.maximum(1.0 - local[..., 0] ** 2 - local[..., 1] ** 2, 0.0))  # sqrt(1 - |d|^2)
    n = np.asarray(normal, np.float64)
    t, b = make_orthonormals(n)
    frame = np.stack([t, b, n], axis=1).astype(np.float32)                           # rows T, B, N
    return np.matmul(local, frame)                                                   # x T + y B + z N


def unoccluded_fraction(occluder: Occluder, position: np.ndarray, normal: np.ndarray, geo_normal: np.ndarray,
                        distance: np.ndarray, rays: int) -> np.ndarray:
    """(P,) float32 AO: the fraction of ``stratified_directions(position,
    normal, rays)`` whose ray stays clear over (0, distance) (P,); 1 where
    distance <= 0 or rays < 1 (svm_ao's early out). normal (P,3) unit (the
    node's N, already negated for Inside); geo_normal (P,3) the face's
    (any side: the ray starts on its own side of it)."""
    n_pts = position.shape[0]
    out = np.ones(n_pts, np.float32)
    live = np.flatnonzero((np.asarray(distance) > 0) & np.isfinite(distance))
    if rays < 1 or live.size == 0:
        return out
    k = max(int(math.ceil(math.sqrt(rays))), 1) ** 2
    per = max(RAY_CHUNK // k, 1)
    for a in range(0, live.size, per):
        rows = live[a:a + per]
        pos = np.asarray(position[rows], np.float32)
        d = stratified_directions(pos, np.asarray(normal[rows], np.float64), rays)          # (p,K,3)
        ng = np.asarray(geo_normal[rows], np.float32)
        side = np.where(np.einsum("pkj,pj->pk", d, ng) < 0, -1.0, 1.0).astype(np.float32)
        from .shadow import point_offset
        eps = point_offset(pos, occluder.offset)                                          # (p,) shadow.point_offset
        origin = pos[:, None, :] + side[:, :, None] * (ng * eps[:, None])[:, None, :]   # P + s Ng eps
        tfar = np.repeat(np.asarray(distance, np.float32)[rows], k)
        blocked = occluder.tracer.occluded(origin.reshape(-1, 3), d.reshape(-1, 3), tfar)
        out[rows] = 1.0 - blocked.reshape(-1, k).mean(axis=1)                             # unoccluded / K
    return out

