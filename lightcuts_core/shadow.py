"""M*G*V of (shading point, light) pairs: the light's unshadowed M*G from
shading.eval_mg times its visibility, one shadow ray per pair whose M*G is
non-zero. Shared by the Lightcuts refinement and the exact reference, so
both see the same rays.

Transparent shadows, as Cycles' (kernel/integrator/shade_shadow.h): in a
scene with partly covering surfaces (alpha < 1: alpha-cut cards, the
Transparent BSDF), a shadow ray that something blocks is traced on through
them, V = prod (1 - alpha) over the surfaces it crosses (up to
TRANSPARENT_SHADOW_LAYERS of them, then V = 0, as Cycles' transparent
bounce limit). Any other surface blocks it: glass and mirrors are opaque to
shadow rays (Cycles' default: direct light through glass is a caustic, which
Cycles only finds along diffuse bounces)."""

from __future__ import annotations

import numpy as np

from . import shading


# Shadow rays' start offset, scaled to each point's float precision
# (docs/ACCURACY.md, "the shadow rays' offset, scaled to each point's float
# precision"): the rounding error of a hit P = o + t d in float32 (and of
# Embree's t) is a few units of 2^-23 (max_c |P_c| + t), so a ray started
#     eps = k (max_c |P_c| + t) 2^-23                 (k = OFFSET_ULPS)
# off the surface along the geometric normal never meets the surface it
# leaves (0 self-hits in 3.5M rays for k >= 1.5 on 6 scenes,
# tools/bench/shadow_acne.py); Cycles skips the primitive instead
# (kernel/bvh/util.h, intersection_skip_self_shadow), which embreex cannot.
OFFSET_ULPS = 2.0
ULP = 2.0 ** -23


def shadow_offset(scene) -> float:
    """The offset's ray-length term, k T 2^-23 (metres), for every point of
    the scene: T = 2 D bounds the length t of every ray that finds a
    shading point or a VPL, D the diagonal of the box holding the triangles,
    the camera and the positional lights (camera, specular, bounce and
    light particle rays start and end in the box; the sun's particles start
    within 1.42 R of the bounding sphere's centre, R = D / 2 at most, and
    end within R of it: t <= 2.42 R <= 2 D). A conservative substitute for
    each point's own t: per point, add point_offset's magnitude term."""
    lo, hi = scene.bounds()
    extra = [np.asarray(scene.camera_to_world, np.float64)[:3, 3][None]]
    for name in ("omni_position", "oriented_position"):
        pos = getattr(scene, name, None)
        if pos is not None and len(pos):
            extra.append(np.asarray(pos, np.float64).reshape(-1, 3))
    pts = np.concatenate(extra)
    lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
    t_bound = 2.0 * max(float(np.linalg.norm(hi - lo)), 1e-3)            # T = 2 D
    return OFFSET_ULPS * ULP * t_bound                                   # k T 2^-23


def proof_offset(scene) -> float:
    """The offset's ray-length term when lower bounds are on (shaft proofs,
    fullvisibility.py): 1e-4 of the scene's diagonal, the offset every ray
    had before point_offset. The shaft test counts geometry within its
    tolerance tol = 1e-6 D + 4e-6 M (shaft.py: eps + TOL_REL M, M the
    largest coordinate) as blocking, and point_offset's eps (~2.4e-7 (D +
    M)) is below it: a shaft from an apex that close to its own surface is
    never empty (measured: 0 shafts tested or proven on point_room_1000,
    tests/core/test_lightcuts.py::test_lower_bounds_keep_the_targets). With
    lower bounds a render's rays start 1e-4 D off, as the proofs need
    (render.Renderer passes it as the offset_scale); contacts then leak as
    before (docs/ACCURACY.md). The exact reference, which has no lower
    bounds, starts at point_offset."""
    return 1e-4 * max(scene.diagonal(), 1e-3)


def point_offset(position, offset_scale) -> np.ndarray:
    """(P,) float32 eps_i = k (max_c |P_i,c| + T) 2^-23 of points position
    (P,3), offset_scale = k T 2^-23 (shadow_offset): where a ray leaving P_i
    (along its geometric normal) starts, and how far short of P_i a ray
    ending there stops. The one home of every shadow, bounce and continued
    ray's offset."""
    mag = np.abs(np.asarray(position, np.float32)).max(axis=1)           # max_c |P_c|
    return (mag * np.float32(OFFSET_ULPS * ULP) + np.float32(offset_scale)).astype(np.float32, copy=False)


def offset_bound(scene, offset_scale) -> float:
    """An upper bound of point_offset over the scene's box (triangles,
    camera, positional lights): the widening of shafts and grid cells that
    must hold every ray's start and end (float)."""
    lo, hi = scene.bounds()
    pts = [lo, hi, np.asarray(scene.camera_to_world, np.float64)[:3, 3]]
    for name in ("omni_position", "oriented_position"):
        pos = getattr(scene, name, None)
        if pos is not None and len(pos):
            pts.append(np.abs(np.asarray(pos, np.float64)).max(0))
    mag = max(float(np.abs(np.asarray(q, np.float64)).max()) for q in pts)
    # (rounded up by a few float32 units: point_offset computes in float32)
    return (mag * OFFSET_ULPS * ULP + float(offset_scale)) * (1 + 1e-5)


def light_end_offset(scene, kind: str, offset_scale) -> float:
    """How far short of a light of ``kind`` its shadow rays stop, beyond
    the start's offset: point_offset at the largest |y_c| of the kind's
    positions (a bound for each of them; a float). 0 for directional
    lights (unbounded rays)."""
    if kind == "directional":
        return 0.0
    pos = getattr(scene, f"{kind}_position", None)
    cache = scene.__dict__.setdefault("_light_end_offsets", {})        # (kept on the Scene, per kind)
    key = (id(pos), float(offset_scale))
    hit = cache.get(kind)
    if hit is not None and hit[0] == key:
        return hit[1]
    mag = float(np.abs(np.asarray(pos, np.float32)).max()) if pos is not None and len(pos) else 0.0
    value = mag * OFFSET_ULPS * ULP + float(offset_scale)                # k (max|y_c| + T) 2^-23
    cache[kind] = (key, value)
    return value


# transmittance's step past a see-through blocker: eps / |cos| along the
# ray, |cos| clamped here (at most 20 eps along it; as specular.py's rays)
MIN_STEP_COS = 0.05

# Partly covering surfaces a shadow ray may cross (Cycles' default
# max_transparent_bounces).
TRANSPARENT_SHADOW_LAYERS = 8


def has_transparency(scene) -> bool:
    """True when some material covers less than all of its surface, or may
    for shadow rays only: a node program reading Light Path (its mat_alpha
    is the camera rays' coverage; Is Shadow Ray may make it transparent)."""
    alpha = getattr(scene, "mat_alpha", None)
    if alpha is not None and np.any(np.asarray(alpha) < 1):
        return True
    cached = getattr(scene, "_reads_light_path", None)     # (kept on the Scene, as its parsed programs)
    if cached is None:
        from .surface import _programs
        cached = scene._reads_light_path = any(p is not None and any(op.kind == "light_path" for op in p.ops)
                                               for p in _programs(scene))
    return cached


def see_through_triangles(scene) -> np.ndarray:
    """(T,) bool: the triangles whose material may let a shadow ray through
    somewhere (surface.uniform_shadow not 0: partly covering, or evaluated
    per point). Kept on the Scene object."""
    from .surface import uniform_shadow
    per_material = uniform_shadow(scene)
    cached = getattr(scene, "_see_through_triangles", None)
    if cached is None or cached[0] is not per_material:   # (kept while the materials' factors are)
        factor = per_material[np.asarray(scene.tri_material)]             # 0: opaque everywhere
        cached = scene._see_through_triangles = (per_material, ~(factor == 0))   # (NaN: per point, may pass)
    return cached[1]


def see_through_tracer(scene, tracer):
    """A tracer over the see-through triangles of ``tracer``'s (a
    lightsets.SubsetTracer, cached on the scene's tracer), or None when
    every triangle is opaque (``tracer`` itself when its triangles are not
    the scene's: every blocked ray walks). A shadow ray that ``tracer`` finds blocked and
    that crosses none of these triangles is blocked by an opaque one: V = 0
    with no walk through the layers (transmittance), the same value as the
    walk's except for a ray whose blocker lies exactly at its end (hit t ==
    tfar: Embree's occluded counts it, the walk's t < tfar does not; V = 0
    now, as in a scene without see-through materials; 28 of ~10M rays on the
    conference with indirect light). Scenes with a few alpha cards (the
    conference's 72 of 63,718 triangles) so skip the walk's closest-hit rays
    for nearly every blocked shadow ray."""
    from .lightsets import SubsetTracer, subset_tracer
    mask = see_through_triangles(scene)
    if isinstance(tracer, SubsetTracer):   # (a blocker set's: its see-through triangles)
        mask = mask & tracer.mask
    elif len(getattr(tracer, "tri_vertices", ())) != mask.shape[0]:
        return tracer                      # (not the scene's triangles: every blocked ray walks)
    if not mask.any():
        return None
    return subset_tracer(tracer, mask)


def transmittance(scene, tracer, origin, direction, tfar, offset_scale,
                  layers: int = TRANSPARENT_SHADOW_LAYERS, bounce_ray=None) -> np.ndarray:
    """(R,) float32 visibility of R shadow rays origin (R,3), unit direction
    (R,3), length tfar (R,) through partly covering surfaces (offset_scale:
shadow_offset; each segment starts point_offset past its blocker's plane): the product of
    (1 - alpha) of the surfaces crossed, 0 when an opaque surface (or more
    than `layers` surfaces) lies in the way. Materials are evaluated at the
    hits (surface.evaluate_surface) under the path state Cycles has there
    (path_state.py, for Light Path): a shadow ray's (SHADOW, its transparent
    depth the blockers crossed, its length from the origin); where
    bounce_ray (R,) bool (rays to VPLs: they stand for a diffuse bounce
    ray, instant_radiosity.py) a diffuse bounce's hit (DIFFUSE | REFLECT,
    bounce 1, its length from the last surface: Cycles continues the path
    through a transparent surface with a new ray)."""
    from .path_state import PathState
    from .scene import face_normals
    from .surface import SurfaceHit, evaluate_surface, uniform_shadow
    n = origin.shape[0]
    vis = np.ones(n, np.float32)
    live = np.arange(n)
    o = np.ascontiguousarray(origin, np.float32).copy()
    d = np.ascontiguousarray(direction, np.float32)
    left = np.asarray(tfar, np.float32).copy()
    travelled = np.zeros(n, np.float32)      # from the origin to the segment's start
    for layer in range(layers + 1):
        if live.size == 0:
            break
        hits = tracer.intersect(o[live], d[live], threads=1)
        inside = np.isfinite(hits.t) & (hits.tri >= 0) & (hits.t < left[live])
        live, hits_t = live[inside], hits.t[inside]
        if live.size == 0:
            break
        tri = hits.tri[inside].astype(np.int64)
        x = o[live] + d[live] * hits_t[:, None]
        # The blockers whose material lets the same through at every point
        # (most: opaque ones) are not evaluated (surface.uniform_shadow);
        # the others are, at their hits.
        factor = uniform_shadow(scene)[scene.tri_material[tri]]     # (NaN: per point)
        ev = np.flatnonzero(np.isnan(factor))
        if ev.size:
            t_ev = tri[ev]
            u, v = hits.u[inside][ev], hits.v[inside][ev]
            nn = scene.tri_normals[t_ev]
            sn = (1 - u - v)[:, None] * nn[:, 0] + u[:, None] * nn[:, 1] + v[:, None] * nn[:, 2]
            sn /= np.maximum(np.linalg.norm(sn, axis=1, keepdims=True), 1e-30)
            seg = hits_t[ev].astype(np.float32)
            state = PathState.shadow(ev.size, transparent=layer, ray_length=travelled[live[ev]] + seg)
            if bounce_ray is not None:
                b = np.flatnonzero(np.asarray(bounce_ray)[live[ev]])
                if b.size:
                    bounce = PathState.diffuse_bounce(b.size, ray_length=seg[b], transparent=layer)
                    for f in ("flags", "bounce", "diffuse", "glossy", "transmission", "transparent",
                              "ray_length"):
                        getattr(state, f)[b] = getattr(bounce, f)
            surf = evaluate_surface(scene, SurfaceHit(
                tri=t_ev, u=u, v=v, position=x[ev].astype(np.float32), direction=d[live[ev]],
                normal=sn.astype(np.float32), geo_normal=face_normals(scene.tri_vertices[t_ev]), path=state))
            opaque = (surf.alpha >= 1) | (surf.transmission.max(1) > 0) | (surf.mirror.max(1) > 0)
            factor[ev] = np.where(opaque, 0, 1 - surf.alpha).astype(np.float32)
        vis[live] *= factor
        opaque = factor <= 0
        go = ~opaque & (vis[live] > 0)
        live, hits_t, x, tri = live[go], hits_t[go], x[go], tri[go]
        # on along the ray, eps off the blocker's plane (point_offset at the
        # hit): step = eps / max(|cos|, MIN_STEP_COS) along d
        cos = np.abs(np.einsum("ij,ij->i", face_normals(scene.tri_vertices[tri]), d[live]))
        step = point_offset(x, offset_scale) / np.maximum(cos, np.float32(MIN_STEP_COS))
        o[live] = x + d[live] * step[:, None]
        left[live] -= hits_t + step
        travelled[live] += hits_t + step
    else:
        vis[live] = 0   # (more layers than the limit)
    return vis


def _ray_origins(points, offset_scale):
    """(P,4) float32 shadow-ray origins x + geo_normal * eps in columns
    0-2, eps (P,) = point_offset(x, offset_scale) in column 3 (16-byte
    rows: np.take moves them with one fixed-size copy, ~2x faster than
    12-byte rows), computed once per batch of shading points and kept on
    it. The shafts (fullvisibility.py) start at the same floats."""
    cached = getattr(points, "_shadow_origins", None)
    if cached is None or cached[0] != float(offset_scale):
        origin = np.zeros((points.position.shape[0], 4), np.float32)
        origin[:, 3] = point_offset(points.position, offset_scale)                  # eps_i
        np.multiply(points.geo_normal, origin[:, 3:4], out=origin[:, :3])
        origin[:, :3] += points.position                                            # x + n eps_i
        cached = (float(offset_scale), origin)
        points._shadow_origins = cached
    return cached[1]


def shadowed_mg(kind, points, pt, light, scene, tracer, offset_scale, timer, known_visible=None):
    """Pairs pt (E,), light (E,) of one light kind. known_visible (E,) bool:
    pairs proven visible (an empty shaft: De Bodt & Dutre 2008, sec. 3.1) need no ray.

    The scene's light sets (lightsets.py) apply here, for every renderer:
    a point that does not receive a light's set gets M*G*V = 0 and no ray;
    a set without shadows gets no ray (V = 1); a set blocked by some
    objects only traces against those.

    Returns mgv (E,3) float32 = M*G*V and the point index of every traced
    shadow ray (for per-pixel ray counts)."""
    from .lightsets import LightSets
    rules = LightSets.of(scene)
    ray_class = None
    with timer("shading"):
        # Rays stop short of the light by both ends' offsets:
        # tfar = d - eps_i - eps_y (point_offset; eps_y: light_end_offset)
        eps_y = np.float32(light_end_offset(scene, kind, offset_scale))
        if rules is not None and rules.lobes is not None:
            mg, wi, tfar, lit = _eval_lobes(kind, points, pt, light, scene, rules, eps_y, tracer)
        else:
            mg, wi, tfar, lit = shading.eval_mg_rays(kind, points, pt, scene, light, eps_y, tracer)
        if kind != "directional":
            tfar -= np.take(_ray_origins(points, offset_scale)[:, 3], pt)             # - eps_i
        if known_visible is not None:
            lit &= ~known_visible
        if rules is not None:
            sets = np.take(rules.set_of[kind], light)
            receiving = rules.receiving(points, pt, sets)
            if receiving is not None:           # (light linking)
                mg[~receiving] = 0
                lit &= receiving
            if not rules.plain_shadows:
                ray_class = np.take(rules.shadow_class, sets)
                lit &= ray_class >= 0           # (no shadows: V = 1)
        all_lit = bool(lit.all())
        if not all_lit:
            lit = np.flatnonzero(lit)
    if not all_lit and lit.size == 0:
        return mg, pt[:0]
    with timer("cut_selection"):
        # Start above the surface along the (viewer-side) geometric normal.
        if all_lit:  # (most batches: no subset to gather)
            pl, direction = pt, wi
        else:
            pl = np.take(pt, lit)
            direction = np.take(wi, lit, axis=0)
            tfar = np.take(tfar, lit)
            if ray_class is not None:
                ray_class = np.take(ray_class, lit)
        # ((R,3) view of the gathered rows: Embree reads strided rows as is)
        origin = np.take(_ray_origins(points, offset_scale), pl, axis=0)[:, :3]
        if kind == "directional":
            tfar[~np.isfinite(tfar)] = np.float32(1e30)
    rows_all = None if all_lit else lit
    # rays to VPLs (the last n_vpl oriented lights) stand for diffuse bounce
    # rays: their transparent blockers see a diffuse ray's path state (transmittance)
    bounce_ray = None
    n_vpl = int(getattr(scene, "n_vpl", 0) or 0)
    if kind == "oriented" and n_vpl:
        first_vpl = int(scene.oriented_position.shape[0]) - n_vpl
        bounce_ray = np.asarray(light if all_lit else np.take(light, lit)) >= first_vpl
    if ray_class is None:
        _shadow_rays(mg, rows_all, origin, direction, tfar, scene, tracer, offset_scale, timer, bounce_ray)
    else:
        for c in np.unique(ray_class):   # (a loop over the scene's blocker sets)
            sel = np.flatnonzero(ray_class == c)
            rows = sel if rows_all is None else np.take(rows_all, sel)
            _shadow_rays(mg, rows, np.take(origin, sel, axis=0), np.take(direction, sel, axis=0),
                         np.take(tfar, sel), scene, rules.tracer_for(tracer, int(c)), offset_scale, timer,
                         None if bounce_ray is None else bounce_ray[sel])
    return mg, pl


def _eval_lobes(kind, points, pt, light, scene, rules, ray_offset, tracer=None):
    """shading.eval_mg_rays of pairs whose sets light only some lobes
    (lightsets.SET_NO_DIFFUSE / SET_NO_GLOSSY): each lobe combination on
    its copy of the points (LightSets.lobe_points)."""
    lobes = np.take(rules.lobes, np.take(rules.set_of[kind], light))
    present = np.unique(lobes)
    if present.size == 1:
        return shading.eval_mg_rays(kind, rules.lobe_points(points, int(present[0])), pt, scene, light, ray_offset,
                                    tracer)
    n = pt.shape[0]
    mg = np.zeros((n, 3), np.float32)
    wi = np.zeros((n, 3), np.float32)
    tfar = np.zeros(n, np.float32)
    lit = np.zeros(n, bool)
    for lobe in present:   # (a loop over lobe combinations, at most 4)
        sel = np.flatnonzero(lobes == lobe)
        m, w, t, li = shading.eval_mg_rays(kind, rules.lobe_points(points, int(lobe)), np.take(pt, sel), scene,
                                           np.take(light, sel), ray_offset, tracer)
        mg[sel], wi[sel], tfar[sel], lit[sel] = m, w, t, li
    return mg, wi, tfar, lit


def _shadow_rays(mg, rows, origin, direction, tfar, scene, tracer, offset_scale, timer, bounce_ray=None):
    """Trace the shadow rays of the pairs ``rows`` (R,) of mg (E,3) (None:
    every pair) and scale their M*G by their visibility, in place.
    bounce_ray (R,) bool or None: the rays to VPLs (transmittance)."""
    with timer("shadow_rays"):
        blocked = tracer.occluded(origin, direction, tfar, threads=1)
    with timer("shading"):
        blocked = np.flatnonzero(blocked)
        see_through = see_through_tracer(scene, tracer) if blocked.size and has_transparency(scene) else None
        if see_through is not None:
            # V = 0 for the rays no partly covering triangle crosses (only
            # opaque ones block them); the others walk through the layers
            if see_through is tracer:      # (not the scene's triangles: every blocked ray walks)
                crossed = np.ones(blocked.size, bool)
            else:
                with timer("shadow_rays"):
                    crossed = see_through.occluded(origin[blocked], direction[blocked], tfar[blocked],
                                                   threads=1)
            walk = np.take(blocked, np.flatnonzero(crossed))
            if walk.size:
                with timer("shadow_rays"):  # (through partly covering surfaces)
                    vis = transmittance(scene, tracer, origin[walk], direction[walk], tfar[walk],
                                        offset_scale, bounce_ray=None if bounce_ray is None else bounce_ray[walk])
                # (the walked rows first, scaled by V; then every blocked row
                # not walked zeroed: V = 0)
                walk_rows = walk if rows is None else np.take(rows, walk)
                for c in range(3):
                    mg[:, c][walk_rows] *= vis
                blocked = np.take(blocked, np.flatnonzero(~crossed))
        hit_rows = blocked if rows is None else np.take(rows, blocked)
        for c in range(3):  # (a channel at a time: eval_mg's fast path is column-major)
            mg[:, c][hit_rows] = 0
