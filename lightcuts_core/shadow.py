"""M*G*V of (shading point, light) pairs: the light's unshadowed M*G from
shading.eval_mg times its binary visibility, one shadow ray per pair whose
M*G is non-zero. Shared by the Lightcuts refinement and the exact reference,
so both see the same rays."""

from __future__ import annotations

import numpy as np

from . import shading


def shadow_offset(scene) -> float:
    """Distance shadow rays start off the surface (and stop short of the
    light): 1e-4 of the scene's diagonal."""
    return 1e-4 * max(scene.diagonal(), 1e-3)


def _ray_origins(points, offset_scale):
    """(P,4) float32 shadow-ray origins x + geo_normal * offset in columns
    0-2 (16-byte rows: np.take moves them with one fixed-size copy, ~2x
    faster than 12-byte rows), computed once per batch of shading points and
    kept on it."""
    cached = getattr(points, "_shadow_origins", None)
    if cached is None or cached[0] != float(offset_scale):
        origin = np.zeros((points.position.shape[0], 4), np.float32)
        np.multiply(points.geo_normal, np.float32(offset_scale), out=origin[:, :3])
        origin[:, :3] += points.position
        cached = (float(offset_scale), origin)
        points._shadow_origins = cached
    return cached[1]


def shadowed_mg(kind, points, pt, light, scene, tracer, offset_scale, timer, known_visible=None):
    """Pairs pt (E,), light (E,) of one light kind. known_visible (E,) bool:
    pairs proven visible (an empty shaft: De Bodt & Dutre 2008, sec. 3.1) need no ray.

    Returns mgv (E,3) float32 = M*G*V and the point index of every traced
    shadow ray (for per-pixel ray counts)."""
    with timer("shading"):
        # Rays stop 2 offsets short of the light: tfar = d - 2 offset.
        mg, wi, tfar, lit = shading.eval_mg_rays(kind, points, pt, scene, light,
                                                 np.float32(2 * offset_scale))
        if known_visible is not None:
            lit &= ~known_visible
        all_lit = bool(lit.all())
        if not all_lit:
            lit = np.flatnonzero(lit)
    if not all_lit and lit.size == 0:
        return np.zeros_like(mg), pt[:0]
    with timer("cut_selection"):
        # Start above the surface along the (viewer-side) geometric normal.
        if all_lit:  # (most batches: no subset to gather)
            pl, direction = pt, wi
        else:
            pl = np.take(pt, lit)
            direction = np.take(wi, lit, axis=0)
            tfar = np.take(tfar, lit)
        # ((R,3) view of the gathered rows: Embree reads strided rows as is)
        origin = np.take(_ray_origins(points, offset_scale), pl, axis=0)[:, :3]
        if kind == "directional":
            tfar[~np.isfinite(tfar)] = np.float32(1e30)
    with timer("shadow_rays"):
        blocked = tracer.occluded(origin, direction, tfar, threads=1)
    with timer("shading"):
        blocked = np.flatnonzero(blocked)
        rows = blocked if all_lit else np.take(lit, blocked)
        for c in range(3):  # (a channel at a time: eval_mg's fast path is column-major)
            mg[:, c][rows] = 0
    return mg, pl
