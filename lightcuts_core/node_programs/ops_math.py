"""Converter nodes on numbers and vectors: Value / RGB (const), the implicit
colour -> float conversion, Math, Vector Math, Map Range, Clamp, Separate /
Combine XYZ and RGB, a register's column (channel).

Follows Cycles' intern/cycles/kernel/svm/math.h and math_util.h
(svm_math, svm_vector_math: safe division, power, modulo, Compare's
FLT_EPSILON floor), map_range.h, clamp.h, sepcomb_vector.h, convert.h.
"""

from __future__ import annotations

import math

import numpy as np

from ..shading import LUMINANCE
from .op_table import _op
from .values import _f, _fract_d, _safe_div, _v


@_op("const", 1)
def _const(ctx, args, p):
    v = np.asarray(args[0], np.float32)
    return (_f(v, ctx.n) if v.size == 1 else _v(v, ctx.n)),


@_op("to_float", 1)
def _to_float(ctx, args, p):
    """colour -> float: luminance (Cycles' rgb_to_gray); vector -> the mean
    of its components (params mode = 'color' | 'vector')."""
    x = _v(args[0], ctx.n)
    return (x @ LUMINANCE if p.get("mode", "color") == "color" else x.mean(axis=1)),


@_op("math", 1)
def _math(ctx, args, p):
    n = ctx.n
    a = _f(args[0], n).astype(np.float64)
    b = _f(args[1], n).astype(np.float64) if len(args) > 1 and args[1] is not None else np.zeros(n)
    c = _f(args[2], n).astype(np.float64) if len(args) > 2 and args[2] is not None else np.zeros(n)
    r = _math_fn(p["operation"], a, b, c)
    if p.get("clamp"):
        r = np.clip(r, 0.0, 1.0)
    return np.nan_to_num(r, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32),


def _math_fn(op, a, b, c):
    with np.errstate(all="ignore"):
        if op == "ADD": return a + b
        if op == "SUBTRACT": return a - b
        if op == "MULTIPLY": return a * b
        if op == "DIVIDE": return _safe_div(a, b)
        if op == "MULTIPLY_ADD": return a * b + c
        if op == "POWER":  # Cycles safe_powf: negative base only with an integer exponent
            ok = (a >= 0) | (b == np.round(b))
            return np.where(ok, np.power(np.where(ok, a, 1.0), b), 0.0)
        if op == "LOGARITHM":
            return np.where((a > 0) & (b > 0) & (b != 1), np.log(np.maximum(a, 1e-300)) / np.log(np.where((b > 0) & (b != 1), b, 2.0)), 0.0)
        if op == "SQRT": return np.where(a > 0, np.sqrt(np.maximum(a, 0)), 0.0)
        if op == "INVERSE_SQRT": return np.where(a > 0, 1.0 / np.sqrt(np.where(a > 0, a, 1)), 0.0)
        if op == "ABSOLUTE": return np.abs(a)
        if op == "EXPONENT": return np.exp(a)
        if op == "MINIMUM": return np.minimum(a, b)
        if op == "MAXIMUM": return np.maximum(a, b)
        if op == "LESS_THAN": return (a < b).astype(float)
        if op == "GREATER_THAN": return (a > b).astype(float)
        if op == "SIGN": return np.sign(a)
        # Cycles svm_math: (a == b) || |a - b| <= max(c, FLT_EPSILON)
        if op == "COMPARE": return ((a == b) | (np.abs(a - b) <= np.maximum(c, FLT_EPSILON))).astype(float)
        if op == "ROUND": return np.floor(a + 0.5)
        if op == "FLOOR": return np.floor(a)
        if op == "CEIL": return np.ceil(a)
        if op == "TRUNC": return np.trunc(a)
        if op == "FRACT": return a - np.floor(a)
        if op == "MODULO": return np.where(b != 0, np.fmod(a, np.where(b != 0, b, 1)), 0.0)
        if op == "FLOORED_MODULO": return np.where(b != 0, a - np.floor(_safe_div(a, b)) * b, 0.0)
        if op == "WRAP":
            rng = a * 0 + (b - c)
            return np.where(rng != 0, a - rng * np.floor(_safe_div(a - c, rng)), c)
        if op == "SNAP": return np.floor(_safe_div(a, b)) * b
        if op == "PINGPONG":
            return np.where(b != 0, np.abs(_fract_d((a - b) / np.where(b != 0, 2 * b, 1)) * 2 * b - b), 0.0)
        if op == "SINE": return np.sin(a)
        if op == "COSINE": return np.cos(a)
        if op == "TANGENT": return np.tan(a)
        # Cycles safe_asinf / safe_acosf: asin(clamp(a, -1, 1)), acos(clamp(a, -1, 1))
        if op == "ARCSINE": return np.arcsin(np.clip(a, -1, 1))
        if op == "ARCCOSINE": return np.arccos(np.clip(a, -1, 1))
        if op == "ARCTANGENT": return np.arctan(a)
        if op == "ARCTAN2": return np.arctan2(a, b)
        if op == "SINH": return np.sinh(a)
        if op == "COSH": return np.cosh(a)
        if op == "TANH": return np.tanh(a)
        if op == "RADIANS": return a * (math.pi / 180)
        if op == "DEGREES": return a * (180 / math.pi)
        if op == "SMOOTH_MIN":
            h = np.where(c != 0, np.maximum(c - np.abs(a - b), 0) / np.where(c != 0, c, 1), 0.0)
            return np.minimum(a, b) - h ** 3 * c / 6
        if op == "SMOOTH_MAX":
            h = np.where(c != 0, np.maximum(c - np.abs(a - b), 0) / np.where(c != 0, c, 1), 0.0)
            return np.maximum(a, b) + h ** 3 * c / 6
    raise ValueError(f"math: operation {op} is not supported")


FLT_EPSILON = float(np.finfo(np.float32).eps)     # C's FLT_EPSILON, Cycles' Compare floor


MATH_OPERATIONS = frozenset(
    "ADD SUBTRACT MULTIPLY DIVIDE MULTIPLY_ADD POWER LOGARITHM SQRT INVERSE_SQRT ABSOLUTE EXPONENT "
    "MINIMUM MAXIMUM LESS_THAN GREATER_THAN SIGN COMPARE ROUND FLOOR CEIL TRUNC FRACT MODULO "
    "FLOORED_MODULO WRAP SNAP PINGPONG SINE COSINE TANGENT ARCSINE ARCCOSINE ARCTANGENT ARCTAN2 "
    "SINH COSH TANH RADIANS DEGREES SMOOTH_MIN SMOOTH_MAX".split())


@_op("vector_math", 2)
def _vector_math(ctx, args, p):
    """outputs: Vector (P,3), Value (P,)."""
    n = ctx.n
    a = _v(args[0], n).astype(np.float64)
    b = _v(args[1], n).astype(np.float64) if len(args) > 1 and args[1] is not None else np.zeros((n, 3))
    c = _v(args[2], n).astype(np.float64) if len(args) > 2 and args[2] is not None else np.zeros((n, 3))
    s = _f(args[3], n).astype(np.float64)[:, None] if len(args) > 3 and args[3] is not None else np.ones((n, 1))
    op = p["operation"]
    val = np.zeros(n)
    vec = np.zeros((n, 3))
    dot = lambda x, y: np.einsum("ij,ij->i", x, y)  # noqa: E731
    with np.errstate(all="ignore"):
        if op == "ADD": vec = a + b
        elif op == "SUBTRACT": vec = a - b
        elif op == "MULTIPLY": vec = a * b
        elif op == "DIVIDE": vec = _safe_div(a, b)
        elif op == "MULTIPLY_ADD": vec = a * b + c
        elif op == "CROSS_PRODUCT": vec = np.cross(a, b)
        elif op == "PROJECT":
            bb = dot(b, b)[:, None]
            vec = np.where(bb != 0, b * dot(a, b)[:, None] / np.where(bb != 0, bb, 1), 0.0)
        elif op == "REFLECT":
            nb = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-30)
            vec = a - 2 * dot(nb, a)[:, None] * nb
        elif op == "DOT_PRODUCT": val = dot(a, b)
        elif op == "DISTANCE": val = np.linalg.norm(a - b, axis=1)
        elif op == "LENGTH": val = np.linalg.norm(a, axis=1)
        elif op == "SCALE": vec = a * s
        elif op == "NORMALIZE":
            length = np.linalg.norm(a, axis=1, keepdims=True)
            vec = np.where(length > 0, a / np.maximum(length, 1e-300), 0.0)
        elif op == "ABSOLUTE": vec = np.abs(a)
        elif op == "MINIMUM": vec = np.minimum(a, b)
        elif op == "MAXIMUM": vec = np.maximum(a, b)
        elif op == "FLOOR": vec = np.floor(a)
        elif op == "CEIL": vec = np.ceil(a)
        elif op == "FRACTION": vec = a - np.floor(a)
        elif op == "MODULO": vec = np.where(b != 0, np.fmod(a, np.where(b != 0, b, 1)), 0.0)
        elif op == "WRAP":     # Cycles wrapf(a, max b, min c) per component
            rng = b - c
            vec = np.where(rng != 0, a - rng * np.floor(_safe_div(a - c, rng)), c)
        elif op == "POWER": vec = _math_fn("POWER", a, b, c)      # Cycles safe_pow: safe_powf per component
        elif op == "SIGN": vec = np.sign(a)                       # compatible_sign
        elif op == "REFRACT":
            # Cycles refract(a, safe_normalize(b), eta = Scale):
            # k = 1 - eta^2 (1 - (n.a)^2); k < 0: 0; else eta a - (eta n.a + sqrt k) n
            nb = np.where(np.linalg.norm(b, axis=1, keepdims=True) > 0,
                          b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-300), 0.0)
            eta = s
            na = dot(nb, a)[:, None]
            k = 1 - eta * eta * (1 - na * na)
            vec = np.where(k >= 0, eta * a - (eta * na + np.sqrt(np.maximum(k, 0))) * nb, 0.0)
        elif op == "FACEFORWARD":     # Cycles faceforward(a, b, c): c.b < 0 ? a : -a
            vec = np.where(dot(c, b)[:, None] < 0, a, -a)
        elif op == "SNAP": vec = np.floor(_safe_div(a, b)) * b
        elif op == "SINE": vec = np.sin(a)
        elif op == "COSINE": vec = np.cos(a)
        elif op == "TANGENT": vec = np.tan(a)
        else:
            raise ValueError(f"vector math: operation {op} is not supported")
    return (np.nan_to_num(vec).astype(np.float32), np.nan_to_num(val).astype(np.float32))


VECTOR_MATH_OPERATIONS = frozenset(
    "ADD SUBTRACT MULTIPLY DIVIDE MULTIPLY_ADD CROSS_PRODUCT PROJECT REFLECT DOT_PRODUCT DISTANCE "
    "LENGTH SCALE NORMALIZE ABSOLUTE MINIMUM MAXIMUM FLOOR CEIL FRACTION MODULO SNAP SINE COSINE "
    "TANGENT WRAP POWER SIGN REFRACT FACEFORWARD".split())


@_op("separate", 3)
def _separate(ctx, args, p):
    c = _v(args[0], ctx.n)
    return c[:, 0].copy(), c[:, 1].copy(), c[:, 2].copy()


@_op("combine", 1)
def _combine(ctx, args, p):
    return np.stack([_f(a, ctx.n) for a in args[:3]], axis=1),


@_op("channel", 1)
def _channel(ctx, args, p):
    """One column of a vector/colour register (params index), e.g. a Color
    Ramp's alpha."""
    x = np.asarray(args[0], np.float32)
    return np.ascontiguousarray(x[:, p["index"]]),


# -- Map Range, Clamp, Vector Rotate, Normal (Cycles map_range.h, clamp.h,
# vector_rotate.h, normal.h) ------------------------------------------------
@_op("map_range", 1)
def _map_range(ctx, args, p):
    """args value, from_min, from_max, to_min, to_max, steps (floats, or
    (P,3) vectors when params data_type is FLOAT_VECTOR); params
    interpolation LINEAR | STEPPED | SMOOTHSTEP | SMOOTHERSTEP, clamp.

    Float (svm_node_map_range): 0 where from_max == from_min; the factor
    t = (x - a) / (b - a), stepped floor(t (s + 1)) / s (0 for s <= 0),
    smoothstep(a, b, x) = (3 - 2t) t^2 and smootherstep t^3 (t (6t - 15) + 10)
    of t clamped to [0, 1] (1 - ...(b, a, x) when a > b); then
    to_min + t (to_max - to_min), which Clamp confines to [to_min, to_max]
    either way round (MapRangeNode::expand adds a Clamp of type Range).
    Vector (svm_node_vector_map_range): per component, t of safe_divide
    (0 where b == a), the smooth modes of t clamped to [0, 1] and never
    clamped after."""
    n = ctx.n
    vector = p.get("data_type") == "FLOAT_VECTOR"
    get = (lambda a: _v(a, n).astype(np.float64)) if vector else (lambda a: _f(a, n).astype(np.float64))
    x, a, b, lo, hi, steps = (get(arg) for arg in args[:6])
    mode = p.get("interpolation", "LINEAR")
    with np.errstate(all="ignore"):
        if vector or mode in ("LINEAR", "STEPPED"):
            t = _safe_div(x - a, b - a)                       # t = (x - a) / (b - a)
            if mode == "STEPPED":                             # floor(t (s + 1)) / s
                t = np.where(steps > 0, np.floor(t * (steps + 1)) / np.where(steps > 0, steps, 1), 0.0)
            elif mode in ("SMOOTHSTEP", "SMOOTHERSTEP"):
                t = np.clip(t, 0.0, 1.0)
        else:
            # smoothstep(min(a, b), max(a, b), x), mirrored when a > b
            e0, e1 = np.minimum(a, b), np.maximum(a, b)
            t = np.clip(_safe_div(x - e0, e1 - e0), 0.0, 1.0)
            if mode == "SMOOTHSTEP":
                t = (3 - 2 * t) * t * t                       # (3 - 2t) t^2
            else:
                t = t * t * t * (t * (t * 6 - 15) + 10)       # t^3 (t (6t - 15) + 10)
            t = np.where(a > b, 1 - t, t)
        if vector and mode == "SMOOTHSTEP":
            t = (3 - 2 * t) * t * t
        elif vector and mode == "SMOOTHERSTEP":
            t = t * t * t * (t * (t * 6 - 15) + 10)
        out = lo + t * (hi - lo)                              # to_min + t (to_max - to_min)
        if not vector:
            out = np.where(b != a, out, 0.0)
        if p.get("clamp") and not (vector and mode in ("SMOOTHSTEP", "SMOOTHERSTEP")):
            out = np.clip(out, np.minimum(lo, hi), np.maximum(lo, hi))
    return np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32),


@_op("clamp", 1)
def _clamp(ctx, args, p):
    """args value, min, max; params type MINMAX | RANGE (svm_node_clamp:
    clamp(x, lo, hi) = min(max(x, lo), hi); Range swaps lo and hi when
    lo > hi)."""
    n = ctx.n
    x, lo, hi = (_f(a, n) for a in args[:3])
    if p.get("type") == "RANGE":
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    return np.minimum(np.maximum(x, lo), hi).astype(np.float32),
