"""Emissive surfaces (Emission shader, Principled emission) -> oriented lights.

Cycles treats an emissive mesh as a mesh light of radiance L = colour x
strength emitting from both sides of every face. A Lambertian patch of
radiance L and area A has radiant intensity I(theta) = L A cos(theta) along
its normal, so each emissive triangle becomes n points, uniformly placed on
it, each a pair of back-to-back oriented lights of intensity L A / n (one per
side). n is allocated over the emissive triangles in proportion to their
power (luminance of L x A) with at least one per triangle; the total is the
budget unless there are more emissive triangles than that. The points are
lifted off the surface towards the side they light by 4e-4 of the scene
diagonal, so that grazing shadow rays end before the emitting face: the core
stops them a few float units short of the light (``lightcuts_core.shadow.
point_offset``; 1e-4 of the diagonal when lower bounds are on,
``shadow.proof_offset``), far less than the lift.

The surface itself, seen by camera and specular rays, is drawn with its
emission evaluated per hit (textured emission included: lightcuts_core's
specular paths). The light it casts on the scene is each material's mean
emission over its surface: an emission texture's pattern is not in the
light it casts (the warning says so).
"""

from __future__ import annotations

import numpy as np
from lightcuts_core.shading import LUMINANCE64

from .mesh import _cross



def _allocate(weights: np.ndarray, budget: int) -> np.ndarray:
    """Integer counts >= 1 per weight, about proportional, summing to
    max(budget, len(weights)) (largest remainders)."""
    n = weights.shape[0]
    total = max(int(budget), n)
    extra = total - n
    if extra == 0 or weights.sum() <= 0:
        return np.ones(n, np.int64)
    share = weights / weights.sum() * extra
    counts = np.floor(share).astype(np.int64)
    left = extra - int(counts.sum())
    if left > 0:
        counts[np.argsort(counts - share)[:left]] += 1  # largest fractional parts
    return counts + 1


def export_emission(tri_vertices: np.ndarray, tri_material: np.ndarray, emission: np.ndarray,
                    mat_names, budget: int, seed: int = 0):
    """Oriented lights for the emissive triangles.

    tri_vertices (T,3,3) world space, tri_material (T,), emission (M,3)
    radiance per material. Returns (arrays dict with oriented_position,
    oriented_normal, oriented_intensity (N,3) float32 and emitter_tri (N,)
    int64, the triangle each light stands on; warnings)."""
    warnings: list[str] = []
    empty = {k: np.zeros((0, 3), np.float32)
             for k in ("oriented_position", "oriented_normal", "oriented_intensity")}
    empty["emitter_tri"] = np.zeros(0, np.int64)
    emissive_mats = np.flatnonzero((emission > 0).any(axis=1))
    if emissive_mats.size == 0:
        return empty, warnings
    tri = np.flatnonzero(np.isin(tri_material, emissive_mats))
    if tri.size == 0:
        return empty, warnings
    v = tri_vertices[tri].astype(np.float64)
    cross = _cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    ok = double_area > 0
    tri, v, cross, double_area = tri[ok], v[ok], cross[ok], double_area[ok]
    if tri.size == 0:
        return empty, warnings
    area = 0.5 * double_area
    normal = cross / double_area[:, None]
    radiance = emission[tri_material[tri]].astype(np.float64)  # (E,3)
    counts = _allocate((radiance @ LUMINANCE64) * area, budget)

    rng = np.random.default_rng(seed)
    owner = np.repeat(np.arange(tri.size), counts)
    r1 = np.sqrt(rng.random(owner.size))
    r2 = rng.random(owner.size)
    a, b, c = v[owner, 0], v[owner, 1], v[owner, 2]
    pos = (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b + (r1 * r2)[:, None] * c
    n = normal[owner]
    intensity = radiance[owner] * (area[owner] / counts[owner])[:, None]

    lo = tri_vertices.reshape(-1, 3).min(0)
    hi = tri_vertices.reshape(-1, 3).max(0)
    lift = 4e-4 * max(float(np.linalg.norm(hi - lo)), 1e-3)
    arrays = {
        "oriented_position": np.concatenate([pos + lift * n, pos - lift * n]).astype(np.float32),
        "oriented_normal": np.concatenate([n, -n]).astype(np.float32),
        "oriented_intensity": np.concatenate([intensity, intensity]).astype(np.float32),
        "emitter_tri": np.concatenate([tri[owner], tri[owner]]).astype(np.int64),
    }
    names = sorted({mat_names[i] for i in np.unique(tri_material[tri])})
    warnings.append(
        f"Emissive material(s) {', '.join(repr(x) for x in names)}: {tri.size} triangles light the scene as "
        f"{2 * owner.size} oriented lights with each material's mean emission (an emission texture's "
        "pattern is seen on the surface, not in the light it casts)")
    return arrays, warnings
