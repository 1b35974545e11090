"""Input nodes: Attribute, Geometry, Light Path, Light Falloff, Camera Data,
Texture Coordinate, Fresnel / Layer Weight, Ambient Occlusion, Bevel,
Tangent, Object Info, Particle Info, Wireframe.

Follows Cycles' intern/cycles/kernel/svm/attribute.h, geometry.h
(svm_node_geometry, svm_node_object_info, svm_node_particle_info),
light_path.h (svm_node_light_path, svm_node_light_falloff), camera.h,
tex_coord.h (svm_node_tex_coord, svm_node_tangent), fresnel.h, ao.h,
bevel.h, wireframe.h.
"""

from __future__ import annotations

import numpy as np

from .. import ambient_occlusion as _ao
from .. import bevel as _bevel
from .. import light_falloff as _light_falloff
from .. import microfacet
from .. import path_state
from .. import ray_differentials as _ray_differentials
from .attributes import (OBJECT_INFO, OBJECT_MATRIX, PARTICLE_INFO, PARTICLE_INFO_CHANNELS,
                         PARTICLE_INFO_LAYOUT, dummy_particle_row)
from .context import backfacing, viewer_side
from .op_table import _op
from .values import _F32, _f, _safe_inv, _unit, _v


@_op("attribute", 1)
def _attribute(ctx, args, p):
    """params: name, channels (2: a UV map as a vector with z = 0, 3, 4)."""
    a = ctx.attribute(p["name"])
    if p.get("output") == "alpha":
        return (a[:, 3] if a.shape[1] > 3 else np.ones(ctx.n, np.float32)),
    out = np.zeros((ctx.n, 3), np.float32)
    c = min(a.shape[1], 3)
    out[:, :c] = a[:, :c]
    return out,


@_op("geometry", 1)
def _geometry(ctx, args, p):
    """Geometry (svm_node_geometry): params which = position (P) | normal
    (sd->N) | geo_normal (sd->Ng) | incoming (sd->wi) | object_normal (the
    Texture Coordinate's Normal: args the object-space normal, negated
    with sd->N). sd->N and sd->Ng are on the viewer's side: negated on a
    backfacing hit; wi and P are not."""
    which = p["which"]
    if which == "object_normal":
        return viewer_side(ctx, _v(args[0], ctx.n)),
    if which in ("normal", "geo_normal"):
        return viewer_side(ctx, ctx.normal if which == "normal" else ctx.geo_normal),
    return {"position": ctx.position, "incoming": ctx.incoming}[which],


# Light Path's outputs (Blender's order), svm_node_light_path: the flag
# outputs 1 where the ray's path_flag has the bit (path_state.py)
LIGHT_PATH_OUTPUTS = ("Is Camera Ray", "Is Shadow Ray", "Is Diffuse Ray", "Is Glossy Ray", "Is Singular Ray",
                      "Is Reflection Ray", "Is Transmission Ray", "Is Volume Scatter Ray", "Ray Length",
                      "Ray Depth", "Diffuse Depth", "Glossy Depth", "Transparent Depth", "Transmission Depth",
                      "Portal Depth")


_LIGHT_PATH_BITS = (path_state.CAMERA, path_state.SHADOW, path_state.DIFFUSE, path_state.GLOSSY,
                    path_state.SINGULAR, path_state.REFLECT, path_state.TRANSMIT, path_state.VOLUME_SCATTER)


@_op("light_path", len(LIGHT_PATH_OUTPUTS))
def _light_path(ctx, args, p):
    """Light Path (svm_node_light_path) of ctx.path: Is ... Ray = (flag &
    bit) != 0; Ray Length sd->ray_length (0 where no ray is traced: the
    export warns); Ray Depth the bounce + 1 under SHADOW or EMISSION; the
    per-kind depths the path's counters; Portal Depth 0 (no portals)."""
    st = ctx.path
    flags = [((st.flags & bit) != 0).astype(np.float32) for bit in _LIGHT_PATH_BITS]
    length = np.zeros(ctx.n, np.float32) if st.ray_length is None else np.asarray(st.ray_length, np.float32)
    depths = [st.ray_depth()] + [np.asarray(c, np.float32) for c in
                                 (st.diffuse, st.glossy, st.transparent, st.transmission)]
    return tuple(flags) + (length,) + tuple(depths) + (np.zeros(ctx.n, np.float32),)


# Light Falloff's outputs (Blender's order)
LIGHT_FALLOFF_OUTPUTS = _light_falloff.OUTPUTS


@_op("light_falloff", 3)
def _light_falloff_op(ctx, args, p):
    """Light Falloff (svm_node_light_falloff, lightcuts_core.light_falloff):
    args strength, smooth; the ray length of ctx.path (0 where no ray is
    traced, as Light Path's Ray Length). Outputs Quadratic, Linear, Constant."""
    st = ctx.path
    length = np.zeros(ctx.n, np.float32) if st.ray_length is None else np.asarray(st.ray_length, np.float32)
    return _light_falloff.light_falloff(_f(args[0], ctx.n), _f(args[1], ctx.n), length)


@_op("camera_data", 3)
def _camera_data(ctx, args, p):
    """Camera Data (svm_node_camera): with v = C^-1 (P - c) the hit in
    Cycles' camera space (ctx.camera_to_world), View Vector normalize(v),
    View Z Depth v.z, View Distance |v|."""
    cam = np.eye(4) if ctx.camera_to_world is None else np.asarray(ctx.camera_to_world, np.float64)
    v = (np.asarray(ctx.position, np.float64) - cam[:3, 3]) @ np.linalg.inv(cam[:3, :3]).T   # C^-1 (P - c)
    return (_unit(v).astype(np.float32), v[:, 2].astype(np.float32),
            np.linalg.norm(v, axis=1).astype(np.float32))


@_op("tex_coord", 1)
def _tex_coord(ctx, args, p):
    """Texture Coordinate outputs of svm_node_tex_coord computed from the
    hit: params which = window (the camera's projection of P in [0, 1]^2,
    z = 0), camera (C^-1 (P - c), Cycles' camera space),
    reflection (2 (N . wi) N - wi, wi towards the viewer, world space),
    object_of (A P + b, params matrix the 3 x 4 rows of the other object's
    inverse world matrix)."""
    which = p["which"]
    pos = np.asarray(ctx.position, np.float64)
    if which == "window":
        # Cycles camera_world_to_ndc(P), z = 0 (lightcuts_core.camera.world_to_window)
        out = None if ctx.window_fn is None else ctx.window_fn(ctx.position)
        return (np.zeros((ctx.n, 3), np.float32) if out is None else np.asarray(out, np.float32)),
    if which == "camera":
        cam = np.eye(4) if ctx.camera_to_world is None else np.asarray(ctx.camera_to_world, np.float64)
        out = (pos - cam[:3, 3]) @ np.linalg.inv(cam[:3, :3]).T
    elif which == "reflection":
        nrm = np.asarray(ctx.normal, np.float64)
        wi = np.asarray(ctx.incoming, np.float64)
        out = 2 * np.sum(nrm * wi, axis=1, keepdims=True) * nrm - wi     # 2 (N . wi) N - wi
    else:
        m = np.asarray(p["matrix"], np.float64)
        out = pos @ m[:, :3].T + m[:, 3]                                 # A P + b
    return out.astype(np.float32),


@_op("fresnel", 1)
def _fresnel(ctx, args, p):
    """Fresnel and Layer Weight (svm_node_fresnel, svm_node_layer_weight):
    args ior_or_blend, normal (None: the shading normal, flipped to the
    viewer's side as Cycles' sd->N); params kind fresnel | layer_fresnel |
    layer_facing. With c = wi . N and the hit backfacing when wi . Ng < 0:
    Fresnel F(c, eta) of eta = max(IOR, 1e-5) (1 / eta backfacing); Layer
    Weight's Fresnel F(c, 1 / max(1 - blend, 1e-5)) (not inverted
    backfacing); Facing 1 - |c|^b, b = 2 blend below 0.5, 0.5 / (1 - blend)
    above (blend clamped to [0, 1 - 1e-5]; b = 1 at 0.5). F is
    microfacet.fresnel_dielectric (Cycles' fresnel_dielectric_cos)."""
    n = ctx.n
    x = _f(args[0], n).astype(np.float64)
    wi = np.asarray(ctx.incoming, np.float64)
    back = backfacing(ctx)
    if args[1] is None:
        nrm = np.asarray(ctx.normal, np.float64) * np.where(back, -1.0, 1.0)[:, None]
    else:
        nrm = _v(args[1], n).astype(np.float64)
    c = np.sum(wi * nrm, axis=1)                                             # wi . N
    kind = p["kind"]
    if kind == "fresnel":
        eta = np.maximum(x, 1e-5)
        out = microfacet.fresnel_dielectric(c, np.where(back, 1.0 / eta, eta))
    elif kind == "layer_fresnel":
        eta = np.maximum(1.0 - x, 1e-5)
        out = microfacet.fresnel_dielectric(c, np.where(back, eta, 1.0 / eta))
    else:
        b = np.clip(x, 0.0, 1.0 - 1e-5)
        b = np.where(b < 0.5, 2.0 * b, 0.5 / (1.0 - b))                      # 2 blend | 0.5 / (1 - blend)
        out = 1.0 - np.where(x == 0.5, np.abs(c), np.abs(c) ** b)             # 1 - |c|^b
    return out.astype(np.float32),


@_op("ambient_occlusion", 2)
def _ambient_occlusion(ctx, args, p):
    """Ambient Occlusion (svm_node_ao, svm_ao): args color, distance,
    normal (None: the shading normal on the viewer's side, sd->N); params
    samples, inside. AO = the unoccluded fraction of cosine-weighted
    directions about N (-N for Inside) within distance
    (ambient_occlusion.unoccluded_fraction: the node's samples as
    stratified rays, ceil(sqrt(samples))^2 of them); 1 without an occluder,
    or where distance <= 0 or samples < 1. Outputs Color = AO Color, AO."""
    n = ctx.n
    colour = _v(args[0], n)
    dist = _f(args[1], n).astype(np.float64)
    back = backfacing(ctx)
    if args[2] is None:
        nrm = np.asarray(ctx.normal, np.float64) * np.where(back, -1.0, 1.0)[:, None]
    else:
        nrm = _v(args[2], n).astype(np.float64)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    if p.get("inside"):
        nrm = -nrm                                                              # NODE_AO_INSIDE: N = -N
    samples = int(p.get("samples", 16))
    if ctx.occluder is None or samples < 1:
        ao = np.ones(n, np.float32)
    else:
        # (in a Bump's height: from the shifted point, as Cycles' sd->P there)
        position = np.asarray(ctx.position, np.float64)
        ao = _ao.unoccluded_fraction(ctx.occluder, position, nrm, np.asarray(ctx.geo_normal, np.float64),
                                     dist, samples)
    return (colour * ao[:, None]).astype(np.float32), ao                        # Color = AO Color, AO


@_op("bevel", 1)
def _bevel_op(ctx, args, p):
    """Bevel (svm_node_bevel): args radius, normal (None: unlinked); params
    samples. The normal of the object's own surface within Radius
    (bevel.bevel_normal, Cycles' svm_bevel: the node's samples as
    stratified disk rays); with a Normal input N_in the output is
    normalize(N_in + (N_bevel - sd->N)). sd->N (the shading normal on the
    viewer's side) without an occluder (shadow rays, VPLs, export-time
    emission: as Cycles' evaluations without KERNEL_FEATURE_NODE_RAYTRACE
    or under its min_ray_pdf < 8 rule for diffuse bounces) and at the
    points whose path's min_ray_pdf (ctx.min_ray_pdf) is below 8 (svm_bevel:
    "don't bevel for blurry indirect rays")."""
    n = ctx.n
    sd_n = viewer_side(ctx, np.asarray(ctx.normal, np.float32)).astype(np.float64)
    occ = ctx.occluder
    samples = int(p.get("samples", 4))
    if occ is None or getattr(occ, "tri_normals", None) is None or ctx.tri is None:
        bevel = sd_n
    else:
        radius = _f(args[0], n).astype(np.float64)
        if ctx.min_ray_pdf is not None:
            radius = np.where(np.asarray(ctx.min_ray_pdf) < 8.0, 0.0, radius)       # min_ray_pdf < 8: sd->N
        bevel = _bevel.bevel_normal(occ, np.asarray(ctx.tri), np.asarray(ctx.position, np.float64), sd_n,
                                    viewer_side(ctx, np.asarray(ctx.geo_normal, np.float32)), backfacing(ctx),
                                    radius, samples).astype(np.float64)
    if args[1] is not None:
        bevel = _v(args[1], n).astype(np.float64) + (bevel - sd_n)                     # N_in + (N_bevel - sd->N)
        bevel /= np.maximum(np.linalg.norm(bevel, axis=1, keepdims=True), 1e-30)
    return bevel.astype(np.float32),


@_op("tangent", 1)
def _tangent(ctx, args, p):
    """Tangent (svm_node_tangent): params direction RADIAL | UV_MAP, axis
    X | Y | Z, attribute ("generated" or "tangent:<uv map>"). Radial, with
    g the Generated coordinates: T = (0, -(g.z - 0.5), g.y - 0.5) about X,
    (-(g.z - 0.5), 0, g.x - 0.5) about Y, (-(g.y - 0.5), g.x - 0.5, 0)
    about Z; UV map: T the map's object-space MikkTSpace tangent (the
    attribute holds it in world space, M T: M^-1 brings it back), zeros
    where the mesh has none. Then T' = M^-T T (object_normal_transform,
    M the attribute OBJECT_MATRIX) and the output N x normalize(T' x N)
    (N the shading normal; the same on either side)."""
    n = ctx.n
    a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float64)
    m = a.reshape(n, 3, 4)[:, :, :3] if a.ndim == 2 and a.shape[1] == 12 else np.broadcast_to(np.eye(3), (n, 3, 3))
    inv = _safe_inv(m)
    if p["direction"] == "UV_MAP":
        tw = np.asarray(ctx.attribute(p["attribute"]), np.float64)[:, :3]
        missing = np.sum(tw * tw, axis=1) == 0
        t = np.einsum("pij,pj->pi", inv, tw)                                 # M^-1 (M T)
    else:
        g = np.asarray(ctx.attribute(p["attribute"]), np.float64)[:, :3] - 0.5
        zero = np.zeros(n)
        t = {"X": (zero, -g[:, 2], g[:, 1]), "Y": (-g[:, 2], zero, g[:, 0]),
             "Z": (-g[:, 1], g[:, 0], zero)}[p["axis"]]
        t = np.stack(t, axis=1)
        missing = np.zeros(n, bool)
    t = _unit(np.einsum("pji,pj->pi", inv, t))                               # normalize(M^-T T)
    nrm = np.asarray(ctx.normal, np.float64)
    out = np.cross(nrm, _unit(np.cross(t, nrm)))                             # N x normalize(T' x N)
    return np.where(missing[:, None], 0.0, out).astype(np.float32),


@_op("object_info", 1)
def _object_info(ctx, args, p):
    """Object Info (svm_node_object_info): params output location (the
    translation of OBJECT_MATRIX), color, alpha, index (the pass index),
    random (random_id / (2^32 - 1)), from the attribute OBJECT_INFO."""
    out = p["output"]
    if out == "location":
        a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float32)
        return (a.reshape(ctx.n, 3, 4)[:, :, 3].copy() if a.ndim == 2 and a.shape[1] == 12 else
                np.zeros((ctx.n, 3), np.float32)),
    a = np.asarray(ctx.attribute(OBJECT_INFO), np.float32)
    if a.ndim != 2 or a.shape[1] != 6:
        a = np.zeros((ctx.n, 6), np.float32)
    if out == "color":
        return np.ascontiguousarray(a[:, :3]),
    return np.ascontiguousarray(a[:, {"alpha": 3, "index": 4, "random": 5}[out]]),


@_op("particle_info", 1)
def _particle_info(ctx, args, p):
    """Particle Info (svm_node_particle_info): params output, one of
    PARTICLE_INFO_LAYOUT's names, read from the attribute PARTICLE_INFO
    (each instance's particle; the dummy particle where it is absent).
    Output (P,) or (P,3)."""
    a = np.asarray(ctx.attribute(PARTICLE_INFO), np.float32)
    if a.ndim != 2 or a.shape[1] != PARTICLE_INFO_CHANNELS:
        a = np.broadcast_to(dummy_particle_row(), (ctx.n, PARTICLE_INFO_CHANNELS))
    first, width = PARTICLE_INFO_LAYOUT[p["output"]]
    return np.ascontiguousarray(a[:, first] if width == 1 else a[:, first:first + width]),


@_op("wireframe", 1)
def _wireframe(ctx, args, p):
    """Wireframe (svm/wireframe.h): args size; params pixel_size (bool). 1
    where the point is within Size / 2 of an edge of its triangle, else 0:
    with corners C_i, for each edge e = C_i - C_{i-1} and d = P - C_i,
    Cycles' test |e x d|^2 < |e|^2 (w Size / 2)^2 (|e x d| / |e| the
    distance to the edge's line), in float32; w = 1 (world units) or, with
    Pixel Size, the pixel's width at the hit from the ray's differential
    (ray_differentials.pixel_width of ctx.dP; 0 where the ray has none).
    0 without triangles (no mesh hit)."""
    n = ctx.n
    tris = None if ctx.triangles_fn is None else ctx.triangles_fn()
    if tris is None:
        return np.zeros(n, np.float32),
    co = np.asarray(tris, np.float32)
    size = _f(args[0], n)
    if p.get("pixel_size"):
        width = (np.zeros(n, np.float32) if ctx.dP is None else
                 _ray_differentials.pixel_width(ctx.dP, ctx.geo_normal, ctx.incoming))
        size = (width * size).astype(np.float32)                          # pixelwidth * size
    half = (_F32(0.5) * size).astype(np.float32)
    width2 = half * half                                                  # (Size / 2)^2
    pos = np.asarray(ctx.position, np.float32)
    wire = np.zeros(n, bool)
    for i in range(3):
        edge = co[:, i] - co[:, i - 1]                                    # C_i - C_{i2}, i2 = i - 1 (2 for i = 0)
        crs = np.cross(edge, pos - co[:, i]).astype(np.float32)           # e x (P - C_i)
        wire |= (crs * crs).sum(axis=1, dtype=np.float32) < (edge * edge).sum(axis=1, dtype=np.float32) * width2
    return wire.astype(np.float32),
