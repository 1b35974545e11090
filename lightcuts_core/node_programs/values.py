"""A node value's forms and the numeric rules the ops share: ``_f`` (a
``(P,)`` float32 of any argument: a colour by its luminance, Cycles'
implicit colour -> float conversion, kernel/svm/convert.h), ``_v`` (a
``(P,3)`` float32 vector or colour), the safe division, fraction,
normalisation and inverse of Cycles' util/math_float*.h and
kernel/svm/math_util.h (safe_divide, safe_normalize).
"""

from __future__ import annotations

import numpy as np

from ..shading import LUMINANCE


_F32 = np.float32


def _f(x, n):
    """(P,) float32 of a float argument."""
    x = np.asarray(x, np.float32)
    if x.ndim == 2:
        x = x[:, 0] if x.shape[1] == 1 else x[:, :3] @ LUMINANCE
    elif x.ndim == 1 and x.shape[0] != n:
        x = x[0] if x.shape[0] == 1 else x[:3] @ LUMINANCE
    return np.broadcast_to(x, (n,)).astype(np.float32)


def _v(x, n):
    """(P,3) float32 of a vector / colour argument (a float is repeated)."""
    x = np.asarray(x, np.float32)
    if x.ndim == 0:
        x = np.full(3, x, np.float32)
    elif x.ndim == 1 and x.shape[0] == n and n != 3:
        x = x[:, None]
    elif x.ndim == 1 and x.shape[0] not in (3,):
        x = np.full(3, x[0], np.float32) if x.shape[0] == 1 else x[:3]
    elif x.ndim == 2 and x.shape[1] != 3:
        x = x[:, :1] if x.shape[1] == 1 else x[:, :3]
    return np.ascontiguousarray(np.broadcast_to(x, (n, 3)), np.float32)


def _safe_div(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b != 0, a / np.where(b != 0, b, 1), 0.0)


def _fract_d(x):
    return x - np.floor(x)


def _safe_inv(m):
    det = np.linalg.det(m)
    ok = np.abs(det) > 1e-30
    out = np.zeros_like(m)
    if ok.any():
        out[ok] = np.linalg.inv(m[ok])
    return out


def _unit(v):
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(length > 0, v / np.where(length > 0, length, 1.0), 0.0)


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) a.b of (P,3) rows, (a0 b0 + a1 b1) + a2 b2 column by column: the
    same float32 sums as np.linalg.norm's and einsum's over rows of 3, a
    third of their time on (P,3) arrays."""
    s = a[:, 0] * b[:, 0]
    s += a[:, 1] * b[:, 1]
    s += a[:, 2] * b[:, 2]
    return s
