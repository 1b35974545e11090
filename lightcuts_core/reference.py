"""The exact reference: every light, one shadow ray each, through the same
shading and shadow-ray code as the Lightcuts refinement (shadow.shadowed_mg).

L(x, wo) = sum_i M_i G_i V_i I_i   (Walter et al. 2005, eq. 1)
"""

from __future__ import annotations

import numpy as np

from .cuts import CutResult, CutStats
from .scene import LIGHT_KINDS
from .shadow import shadow_offset, shadowed_mg
from .timing import PhaseTimer

# (shading point, light) pairs evaluated per step.
PAIRS_PER_STEP = 1 << 20


def _group(scene, kind):
    return {
        "omni": scene.omni_intensity,
        "oriented": scene.oriented_intensity,
        "directional": scene.directional_irradiance,
    }[kind]


def reference_shade(points, scene, tracer, offset_scale: float | None = None) -> CutResult:
    """Exact light at P shading points: every light, VPLs included (their
    clamped G, shading.eval_mg). cut_size is the number of lights,
    error_bound 0; indirect (P,3) the VPLs' part when the scene has any;
    light_groups (P,G,3) each light group's part (lightsets.py)."""
    from .lightsets import LightSets
    rules = LightSets.of(scene)
    n_groups = rules.n_groups if rules is not None else 0
    timer = PhaseTimer()
    if offset_scale is None:
        offset_scale = shadow_offset(scene)
    n_points = points.position.shape[0]
    radiance = np.zeros((n_points, 3), np.float64)
    rays = np.zeros(n_points, np.int64)
    indirect = np.zeros((n_points, 3), np.float64) if scene.n_vpl else None
    light_groups = np.zeros((n_points * n_groups, 3)) if n_groups else None
    for kind in LIGHT_KINDS:
        intensity = _group(scene, kind)
        n_lights = intensity.shape[0]
        if n_lights == 0 or n_points == 0:
            continue
        # Blocks of points x blocks of lights, each about PAIRS_PER_STEP pairs.
        light_block = max(1, min(n_lights, PAIRS_PER_STEP // max(n_points, 1)))
        point_block = max(1, min(n_points, PAIRS_PER_STEP // light_block))
        for p0 in range(0, n_points, point_block):
            p1 = min(n_points, p0 + point_block)
            for l0 in range(0, n_lights, light_block):
                l1 = min(n_lights, l0 + light_block)
                pt = np.repeat(np.arange(p0, p1, dtype=np.int32), l1 - l0)
                light = np.tile(np.arange(l0, l1, dtype=np.int32), p1 - p0)
                mgv, traced = shadowed_mg(kind, points, pt, light, scene, tracer, offset_scale, timer)
                with timer("shading"):
                    contrib = mgv * intensity[light]
                    for c in range(3):
                        radiance[:, c] += np.bincount(pt, weights=contrib[:, c], minlength=n_points)
                    if indirect is not None and kind == "oriented" and l1 > scene.vpl_start:
                        v = np.flatnonzero(light >= scene.vpl_start)
                        for c in range(3):
                            indirect[:, c] += np.bincount(pt[v], weights=contrib[v, c], minlength=n_points)
                    if light_groups is not None:
                        group = rules.group[np.take(rules.set_of[kind], light)]
                        g = np.flatnonzero(group >= 0)
                        slot = pt[g].astype(np.int64) * n_groups + group[g]
                        for c in range(3):
                            light_groups[:, c] += np.bincount(slot, weights=contrib[g, c],
                                                              minlength=n_points * n_groups)
                    rays += np.bincount(traced, minlength=n_points)
    return CutResult(radiance, np.full(n_points, scene.n_lights, np.int32), rays.astype(np.int32),
                     np.zeros(n_points), CutStats(timer.times), indirect,
                     light_groups=None if light_groups is None else light_groups.reshape(n_points, n_groups, 3))
