"""Vector nodes: Mapping, Vector Rotate, Normal (Dot), Vector Transform,
Normal Map (tangent, object and world space), Bump.

Follows Cycles' intern/cycles/kernel/svm/mapping.h and mapping_util.h
(Euler XYZ rotation R = Rz Ry Rx), vector_rotate.h, normal.h,
vector_transform.h, tex_coord.h (svm_node_normal_map: tangent space
N = x T + y B + z N, B = sign (N x T)), bump.h (the height at three points,
the surface gradient of Mikkelsen 2010).
"""

from __future__ import annotations

import numpy as np

from .attributes import OBJECT_MATRIX
from .context import _normal_arg, viewer_side
from .op_table import _op
from .values import _dot3, _f, _safe_div, _safe_inv, _unit, _v


def _euler_matrix(rot):
    """(P,3,3) R = Rz Ry Rx of Euler XYZ angles (P,3)."""
    cx, cy, cz = np.cos(rot[:, 0]), np.cos(rot[:, 1]), np.cos(rot[:, 2])
    sx, sy, sz = np.sin(rot[:, 0]), np.sin(rot[:, 1]), np.sin(rot[:, 2])
    m = np.empty((rot.shape[0], 3, 3))
    m[:, 0, 0] = cy * cz
    m[:, 0, 1] = sy * sx * cz - cx * sz
    m[:, 0, 2] = sy * cx * cz + sx * sz
    m[:, 1, 0] = cy * sz
    m[:, 1, 1] = sy * sx * sz + cx * cz
    m[:, 1, 2] = sy * cx * sz - sx * cz
    m[:, 2, 0] = -sy
    m[:, 2, 1] = cy * sx
    m[:, 2, 2] = cy * cx
    return m


@_op("mapping", 1)
def _mapping(ctx, args, p):
    """params type POINT | TEXTURE | VECTOR | NORMAL; args vector, location,
    rotation (Euler XYZ), scale (Cycles mapping.h)."""
    n = ctx.n
    v = _v(args[0], n).astype(np.float64)
    loc = _v(args[1], n).astype(np.float64) if args[1] is not None else np.zeros((n, 3))
    rot = _euler_matrix(_v(args[2], n).astype(np.float64) if args[2] is not None else np.zeros((n, 3)))
    scale = _v(args[3], n).astype(np.float64) if args[3] is not None else np.ones((n, 3))
    kind = p["type"]
    if kind == "POINT":
        out = np.einsum("pij,pj->pi", rot, v * scale) + loc
    elif kind == "TEXTURE":
        out = _safe_div(np.einsum("pji,pj->pi", rot, v - loc), scale)
    elif kind == "VECTOR":
        out = np.einsum("pij,pj->pi", rot, v * scale)
    else:
        out = np.einsum("pij,pj->pi", rot, _safe_div(v, scale))
        out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)
    return out.astype(np.float32),


@_op("vector_rotate", 1)
def _vector_rotate(ctx, args, p):
    """args vector, center, axis, angle, rotation; params type AXIS_ANGLE |
    X_AXIS | Y_AXIS | Z_AXIS | EULER_XYZ, invert (svm_node_vector_rotate).
    Euler: R (v - c) + c with R = Rz Ry Rx (R^T when inverted); axis:
    Rodrigues' rotation of v - c about the unit axis k by the angle a
    (-a when inverted), v cos a + (k x v) sin a + k (k . v)(1 - cos a), + c;
    a zero axis leaves v unchanged."""
    n = ctx.n
    v = _v(args[0], n).astype(np.float64)
    c = _v(args[1], n).astype(np.float64) if args[1] is not None else np.zeros((n, 3))
    d = v - c
    kind = p["type"]
    if kind == "EULER_XYZ":
        r = _euler_matrix(_v(args[4], n).astype(np.float64) if args[4] is not None else np.zeros((n, 3)))
        spec = "pji,pj->pi" if p.get("invert") else "pij,pj->pi"
        return (np.einsum(spec, r, d) + c).astype(np.float32),
    if kind in ("X_AXIS", "Y_AXIS", "Z_AXIS"):
        axis = np.zeros((n, 3))
        axis[:, "XYZ".index(kind[0])] = 1.0
    else:
        axis = _v(args[2], n).astype(np.float64)
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    k = axis / np.where(length > 0, length, 1.0)
    angle = _f(args[3], n).astype(np.float64)[:, None]
    if p.get("invert"):
        angle = -angle
    cos, sin = np.cos(angle), np.sin(angle)
    rotated = d * cos + np.cross(k, d) * sin + k * np.sum(k * d, axis=1, keepdims=True) * (1 - cos)
    return np.where(length > 0, rotated + c, v).astype(np.float32),


@_op("normal_dot", 1)
def _normal_dot(ctx, args, p):
    """The Normal node's Dot: d . normalize(n) with d its (unit) direction
    (params direction) and n the Normal input (svm_node_normal)."""
    d = np.asarray(p["direction"], np.float64)
    d = d / max(float(np.linalg.norm(d)), 1e-30)
    nrm = _v(args[0], ctx.n).astype(np.float64)
    length = np.linalg.norm(nrm, axis=1)
    return np.where(length > 0, (nrm @ d) / np.where(length > 0, length, 1.0), 0.0).astype(np.float32),


def _object_to_world(v, kind, m, t):
    """Object -> world of (P,3) v with the object's (P,3,3) m and (P,3) t
    (Cycles' object_position_transform M v + t, object_dir_transform M v,
    object_normal_transform normalize(M^-T v))."""
    if kind == "POINT":
        return np.einsum("pij,pj->pi", m, v) + t
    if kind == "VECTOR":
        return np.einsum("pij,pj->pi", m, v)
    return _unit(np.einsum("pji,pj->pi", _safe_inv(m), v))


def _world_to_object(v, kind, m, t):
    """World -> object (object_inverse_*_transform: M^-1 (v - t), M^-1 v,
    normalize(M^T v))."""
    if kind == "POINT":
        return np.einsum("pij,pj->pi", _safe_inv(m), v - t)
    if kind == "VECTOR":
        return np.einsum("pij,pj->pi", _safe_inv(m), v)
    return _unit(np.einsum("pji,pj->pi", m, v))


@_op("vector_transform", 1)
def _vector_transform(ctx, args, p):
    """args vector; params type POINT | VECTOR | NORMAL, convert_from,
    convert_to WORLD | OBJECT | CAMERA (svm_node_vector_transform). With C
    the camera-to-world (ctx.camera_to_world, Cycles' cameratoworld):
    world -> camera C^-1 (v - c), C^-1 v, normalize(C^T v); camera ->
    world C v + c, C v, normalize(C^-T v); object spaces through the
    attribute OBJECT_MATRIX (_object_to_world, _world_to_object); from a
    space to itself: unchanged. Camera -> object goes through world, object
    -> camera too."""
    n = ctx.n
    v = _v(args[0], n).astype(np.float64)
    kind, src, dst = p["type"], p["convert_from"], p["convert_to"]
    cam = np.eye(4) if ctx.camera_to_world is None else np.asarray(ctx.camera_to_world, np.float64)
    c3, c = cam[:3, :3], cam[:3, 3]
    c3_inv = np.linalg.inv(c3)

    def obj():
        a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float64)
        if a.ndim != 2 or a.shape[1] != 12:      # (not exported: object space taken as world space)
            return np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3))
        a = a.reshape(n, 3, 4)
        return a[:, :, :3], a[:, :, 3]

    def to_camera(x):
        if kind == "NORMAL":
            return _unit(x @ c3)                     # normalize(C^T x)
        return (x - c) @ c3_inv.T if kind == "POINT" else x @ c3_inv.T

    def from_camera(x):
        if kind == "NORMAL":
            return _unit(x @ c3_inv)                 # normalize(C^-T x)
        return x @ c3.T + c if kind == "POINT" else x @ c3.T

    if src == dst:
        out = v
    elif src == "WORLD":
        out = to_camera(v) if dst == "CAMERA" else _world_to_object(v, kind, *obj())
    elif src == "CAMERA":
        out = from_camera(v)
        if dst == "OBJECT":
            out = _world_to_object(out, kind, *obj())
    else:
        out = _object_to_world(v, kind, *obj())
        if dst == "CAMERA":
            out = to_camera(out)
    return np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32),


@_op("normal_map_space", 1)
def _normal_map_space(ctx, args, p):
    """Object and world space normal maps (Cycles svm_node_normal_map):
    c = 2 (colour - 0.5), (c.x, -c.y, -c.z) in the Blender spaces
    ("strange blender convention"); OBJECT, BLENDER_OBJECT: N' =
    normalize(M^-T c) (object_normal_transform, M the attribute
    OBJECT_MATRIX); WORLD, BLENDER_WORLD: normalize(c); strength s:
    normalize(N + (N' - N) s), N the unflipped shading normal (Cycles
    negates N' and sd->N on a backfacing hit: the same result there); a
    zero N' is N; the output negated on a backfacing hit (a node value,
    Cycles' convention). params space. args strength, colour."""
    n = ctx.n
    space = p["space"]
    c = 2.0 * (_v(args[1], n).astype(np.float64) - 0.5)
    if space.startswith("BLENDER_"):
        c[:, 1:] = -c[:, 1:]
    if space.endswith("OBJECT"):
        a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float64)
        m = a.reshape(n, 3, 4)[:, :, :3] if a.ndim == 2 and a.shape[1] == 12 else np.broadcast_to(np.eye(3), (n, 3, 3))
        out = _unit(np.einsum("pji,pj->pi", _safe_inv(m), c))                # normalize(M^-T c)
    else:
        out = _unit(c)
    normal = np.asarray(ctx.normal, np.float64)
    strength = np.maximum(_f(args[0], n).astype(np.float64), 0.0)[:, None]
    mixed = np.where(strength != 1.0, _unit(normal + (out - normal) * strength), out)   # N + (N' - N) s
    zero = np.sum(mixed * mixed, axis=1, keepdims=True) == 0
    return viewer_side(ctx, np.where(zero, normal, mixed)),                 # Cycles: -N backfacing


@_op("normal_map", 1)
def _normal_map(ctx, args, p):
    """Tangent space (Cycles normal_map.h): c = 2 (colour - 0.5);
    N' = normalize(c.x T + c.y B + c.z N), B = sign (N x T); strength s:
    normalize(N + (N' - N) s). params tangent (attribute name). args
    strength, colour."""
    n = ctx.n
    strength = _f(args[0], n)
    colour = _v(args[1], n)
    c = 2.0 * (colour - 0.5)
    t4 = ctx.attribute(p["tangent"])
    normal = ctx.normal
    tangent = t4[:, :3]
    sign = np.where(t4[:, 3] < 0, -1.0, 1.0).astype(np.float32)[:, None]
    # Gram-Schmidt against the interpolated normal: t - n (t.n)
    tangent = tangent - normal * _dot3(tangent, normal)[:, None]
    tangent /= np.maximum(np.sqrt(_dot3(tangent, tangent))[:, None], 1e-30)
    bitangent = sign * np.cross(normal, tangent)
    out = c[:, :1] * tangent + c[:, 1:2] * bitangent + c[:, 2:3] * normal
    out /= np.maximum(np.sqrt(_dot3(out, out))[:, None], 1e-30)
    s = np.maximum(strength, 0)[:, None]
    out = normal + (out - normal) * s
    out /= np.maximum(np.sqrt(_dot3(out, out))[:, None], 1e-30)
    has_t = (_dot3(t4[:, :3], t4[:, :3]) > 0)[:, None]                   # |t| > 0
    return viewer_side(ctx, np.where(has_t, out, normal)),                  # Cycles: -N backfacing


@_op("bump", 1)
def _bump(ctx, args, p):
    """args strength, distance, normal, and the heights at the point and at
    the two shifted points (the program evaluates the height sub-graph
    three times, see ``evaluate``): h, h_x, h_y, with the shifts dPdx, dPdy
    stored in the context (Cycles bump.h: surfgrad = (h_x - h) Rx + (h_y -
    h) Ry, Rx = dPdy x N, Ry = N x dPdx, det = dPdx . Rx,
    N' = normalize(|det| N - dist sign(det) surfgrad), then mixed with N by
    strength)."""
    n = ctx.n
    strength = np.clip(_f(args[0], n), 0, None)[:, None]
    dist = _f(args[1], n)[:, None] * (-1.0 if p.get("invert") else 1.0)
    normal = _normal_arg(ctx, args[2])
    h, hx, hy = (_f(a, n)[:, None] for a in args[3:6])
    dpdx, dpdy = ctx.bump_dp
    rx = np.cross(dpdy, normal)
    ry = np.cross(normal, dpdx)
    det = np.einsum("ij,ij->i", dpdx, rx)[:, None]
    surfgrad = (hx - h) * rx + (hy - h) * ry
    out = np.abs(det) * normal - dist * np.sign(det) * surfgrad
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)
    out = normal + (out - normal) * strength
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)
    return viewer_side(ctx, out),          # (a node value: on the viewer's side, as _normal_arg takes it back)
