"""Cryptomatte (Friedman & Jones 2015, Psyop's specification 1.2): ID
mattes by object and by material, readable by Blender's Cryptomatte node,
Nuke and other compositors.

A name's ID is ``MurmurHash3_x86_32(utf-8 name, seed 0)`` stored as the
float32 with those bits, its exponent nudged off 0 and 255 (no denormals,
infinities or NaNs; the spec's ``uint32_to_float32``). Each pixel keeps
the ``levels`` names covering it most, as (ID, coverage) pairs by falling
coverage, two pairs per RGBA layer: ``<Layer>00`` = (id0, cov0, id1, cov1),
``<Layer>01`` = (id2, cov2, id3, cov3), ... Coverage is the filter-weighted
fraction of the pixel's camera samples that hit the name (a miss covers
nothing). The EXR metadata of a layer (``metadata``): under
``cryptomatte/<key>/`` with key the first 7 hex digits of the layer name's
hash, ``name``, ``hash`` = MurmurHash3_32, ``conversion`` =
uint32_to_float32 and ``manifest``, a JSON object name -> 8-digit hex hash.
"""

from __future__ import annotations

import json
import struct

import numpy as np


def murmurhash3_32(data: bytes, seed: int = 0) -> int:
    """MurmurHash3_x86_32 (Appleby) of ``data``: an unsigned 32-bit int."""
    c1, c2 = 0xCC9E2D51, 0x1B873593
    h = seed & 0xFFFFFFFF
    n = len(data) // 4
    for i in range(n):
        k = int.from_bytes(data[4 * i:4 * i + 4], "little")
        k = (k * c1) & 0xFFFFFFFF
        k = ((k << 15) | (k >> 17)) & 0xFFFFFFFF
        k = (k * c2) & 0xFFFFFFFF
        h ^= k
        h = ((h << 13) | (h >> 19)) & 0xFFFFFFFF
        h = (h * 5 + 0xE6546B64) & 0xFFFFFFFF
    tail = data[4 * n:]
    k = 0
    if len(tail) >= 3:
        k ^= tail[2] << 16
    if len(tail) >= 2:
        k ^= tail[1] << 8
    if len(tail) >= 1:
        k ^= tail[0]
        k = (k * c1) & 0xFFFFFFFF
        k = ((k << 15) | (k >> 17)) & 0xFFFFFFFF
        k = (k * c2) & 0xFFFFFFFF
        h ^= k
    h ^= len(data)
    h ^= h >> 16
    h = (h * 0x85EBCA6B) & 0xFFFFFFFF
    h ^= h >> 13
    h = (h * 0xC2B2AE35) & 0xFFFFFFFF
    h ^= h >> 16
    return h


def name_hash(name: str) -> int:
    """The uint32 Cryptomatte hash of a name, exponent nudged as the spec
    says so that its float32 is finite and normal."""
    h = murmurhash3_32(name.encode("utf-8"))
    exponent = (h >> 23) & 0xFF
    if exponent in (0, 255):
        h ^= 1 << 23
    return h


def name_id(name: str) -> float:
    """The float32 ID of a name (its hash's bits)."""
    return struct.unpack("<f", struct.pack("<I", name_hash(name)))[0]


def layer_key(layer_name: str) -> str:
    """The metadata key of a layer: 7 hex digits of its name's MurmurHash3."""
    return f"{murmurhash3_32(layer_name.encode('utf-8')):08x}"[:7]


def metadata(layer_name: str, names) -> dict:
    """EXR header fields of one Cryptomatte layer over ``names``."""
    prefix = f"cryptomatte/{layer_key(layer_name)}/"
    manifest = {name: f"{name_hash(name):08x}" for name in names}
    return {prefix + "name": layer_name, prefix + "hash": "MurmurHash3_32",
            prefix + "conversion": "uint32_to_float32",
            prefix + "manifest": json.dumps(manifest, sort_keys=True, separators=(",", ":"))}


def rank_coverage(sample_name: np.ndarray, weights: np.ndarray, spp: int, ids: np.ndarray,
                  levels: int = 6) -> np.ndarray:
    """Per-pixel (ID, coverage) pairs, (Q, levels, 2) float32, of the names
    hit by each pixel's spp samples.

    sample_name (Q*spp,) int: index into ``ids`` of the name each sample hit
    (-1: a miss); weights (Q*spp,) filter weights; ids (N,) float32 the
    names' IDs. Pairs by falling coverage; empty ranks are (0, 0)."""
    q = sample_name.size // spp
    names = sample_name.reshape(q, spp)
    wgt = weights.reshape(q, spp).astype(np.float64)
    wgt = wgt / np.maximum(wgt.sum(1, keepdims=True), 1e-300)
    out = np.zeros((q, levels, 2), np.float32)
    if not ids.size or not q:
        return out
    # coverage per (pixel, name) by a sort of the samples' (pixel, name) keys
    pixel = np.repeat(np.arange(q), spp)
    flat = names.ravel()
    keep = flat >= 0
    key = pixel[keep] * ids.size + flat[keep]
    uniq, inverse = np.unique(key, return_inverse=True)
    cover = np.bincount(inverse, weights=wgt.ravel()[keep])
    upix, uname = np.divmod(uniq, ids.size)
    # rank within each pixel by falling coverage
    order = np.lexsort((-cover, upix))
    upix, uname, cover = upix[order], uname[order], cover[order]
    first = np.searchsorted(upix, upix, side="left")
    rank = np.arange(upix.size) - first
    sel = rank < levels
    out[upix[sel], rank[sel], 0] = ids[uname[sel]]
    out[upix[sel], rank[sel], 1] = cover[sel]
    return out
