"""Cycles' hash functions (util/hash.h), vectorised: Bob Jenkins' lookup3
hash (Jenkins 2006, "lookup3.c": its ``mix`` and ``final``) of 1 to 4
32-bit keys, and the float wrappers the White Noise texture uses
(hash_float*_to_float, hash_float*_to_float3): a float key is hashed by its
bit pattern, the hash h mapped to [0, 1] as float(h) / float(0xFFFFFFFF) in
single precision. Bit-exact: any other hash gives an equally white but
entirely different pattern.

Every function takes arrays of shape (P,) (the float ones float32; other
floats are rounded to float32 first, as Cycles' float inputs are) and
returns (P,) float32, or (P, 3) for the *_to_float3 ones.
"""

from __future__ import annotations

import numpy as np

_U32 = np.uint32


def _rot(x, k):
    return (x << _U32(k)) | (x >> _U32(32 - k))          # rot(x, k)


def _mix(a, b, c):
    """lookup3's mix(a, b, c) (returns new arrays)."""
    a = a - c; a ^= _rot(c, 4);  c = c + b
    b = b - a; b ^= _rot(a, 6);  a = a + c
    c = c - b; c ^= _rot(b, 8);  b = b + a
    a = a - c; a ^= _rot(c, 16); c = c + b
    b = b - a; b ^= _rot(a, 19); a = a + c
    c = c - b; c ^= _rot(b, 4);  b = b + a
    return a, b, c


def _final(a, b, c):
    """lookup3's final(a, b, c): the hash is the returned c."""
    c = c ^ b; c = c - _rot(b, 14)
    a = a ^ c; a = a - _rot(c, 11)
    b = b ^ a; b = b - _rot(a, 25)
    c = c ^ b; c = c - _rot(b, 16)
    a = a ^ c; a = a - _rot(c, 4)
    b = b ^ a; b = b - _rot(a, 14)
    c = c ^ b; c = c - _rot(b, 24)
    return c


def hash_uint(*keys) -> np.ndarray:
    """hash_uint, hash_uint2, hash_uint3, hash_uint4 of 1-4 (P,) uint32 keys
    -> (P,) uint32. The initial state is 0xdeadbeef + (n << 2) + 13."""
    keys = [np.asarray(k, _U32) for k in keys]
    n = len(keys)
    if not 1 <= n <= 4:
        raise ValueError(f"hash_uint: 1 to 4 keys, got {n}")
    with np.errstate(over="ignore"):
        init = np.broadcast_to(_U32((0xDEADBEEF + (n << 2) + 13) & 0xFFFFFFFF), keys[0].shape)
        a, b, c = init.copy(), init.copy(), init.copy()
        if n == 4:
            a, b, c = a + keys[0], b + keys[1], c + keys[2]
            a, b, c = _mix(a, b, c)
            a = a + keys[3]
        else:
            a = a + keys[0]
            if n > 1:
                b = b + keys[1]
            if n > 2:
                c = c + keys[2]
        return _final(a, b, c)


def _bits(x) -> np.ndarray:
    """__float_as_uint of float32 x."""
    return np.ascontiguousarray(x, np.float32).view(_U32)


def hash_float_to_float(*keys) -> np.ndarray:
    """hash_float_to_float .. hash_float4_to_float: (P,) float keys -> (P,)
    float32 in [0, 1], float(hash_uint(bits)) / float(0xFFFFFFFF)."""
    h = hash_uint(*(_bits(k) for k in keys))
    return h.astype(np.float32) / np.float32(4294967295.0)


def hash_float_to_float3(*keys) -> np.ndarray:
    """hash_float_to_float3 .. hash_float4_to_float3 of 1-4 (P,) float keys
    -> (P, 3) float32 (util/hash.h):
    1: (h(k), h(k, 1), h(k, 2)); 2: (h(x, y), h(x, y, 1), h(x, y, 2));
    3: (h(x, y, z), h(x, y, z, 1), h(x, y, z, 2));
    4: (h(x, y, z, w), h(z, x, w, y), h(w, z, y, x))."""
    keys = [np.asarray(k, np.float32) for k in keys]
    n = len(keys)
    one, two = np.ones_like(keys[0]), np.full_like(keys[0], 2.0)
    if n == 4:
        x, y, z, w = keys
        parts = (hash_float_to_float(x, y, z, w), hash_float_to_float(z, x, w, y),
                 hash_float_to_float(w, z, y, x))
    else:
        parts = (hash_float_to_float(*keys), hash_float_to_float(*keys, one), hash_float_to_float(*keys, two))
    return np.stack(parts, axis=1)
