"""Cryptomatte (lightcuts_core/cryptomatte.py): the hash of the
specification (MurmurHash3_x86_32, reference vectors), IDs that are finite
normal floats, the metadata keys, and the per-pixel ranking of coverage."""

import json
import math
import struct

import numpy as np

from lightcuts_core.cryptomatte import (layer_key, metadata, murmurhash3_32, name_hash, name_id,
                                        rank_coverage)


def test_murmurhash3_reference_vectors():
    # Appleby's MurmurHash3_x86_32, seed 0
    assert murmurhash3_32(b"") == 0
    assert murmurhash3_32(b"hello") == 0x248BFA47
    assert murmurhash3_32(b"The quick brown fox jumps over the lazy dog") == 0x2E4FF723
    assert murmurhash3_32(b"abc", seed=0) == 0xB3DD93FA


def test_ids_are_finite_normal_floats_and_the_manifest_lists_them():
    for name in ("Cube", "BoxA", "Floor.001", "Ünïcode", "x" * 37):
        h = name_hash(name)
        assert (h >> 23) & 0xFF not in (0, 255)
        f = name_id(name)
        assert math.isfinite(f) and f != 0 and struct.unpack("<I", struct.pack("<f", f))[0] == h
    meta = metadata("ViewLayer.CryptoObject", ["BoxA", "Floor"])
    key = layer_key("ViewLayer.CryptoObject")
    assert len(key) == 7
    prefix = f"cryptomatte/{key}/"
    assert meta[prefix + "name"] == "ViewLayer.CryptoObject"
    assert meta[prefix + "hash"] == "MurmurHash3_32" and meta[prefix + "conversion"] == "uint32_to_float32"
    assert json.loads(meta[prefix + "manifest"]) == {"BoxA": f"{name_hash('BoxA'):08x}",
                                                     "Floor": f"{name_hash('Floor'):08x}"}


def test_rank_coverage_orders_names_by_coverage():
    ids = np.array([name_id("a"), name_id("b"), name_id("c")], np.float32)
    # pixel 0: a a a b (box filter); pixel 1: c, miss, c, b; pixel 2: misses
    names = np.array([0, 0, 0, 1, 2, -1, 2, 1, -1, -1, -1, -1])
    out = rank_coverage(names, np.ones(12), 4, ids, levels=3)
    assert out.shape == (3, 3, 2)
    np.testing.assert_array_equal(out[0], [[ids[0], 0.75], [ids[1], 0.25], [0, 0]])
    np.testing.assert_array_equal(out[1], [[ids[2], 0.5], [ids[1], 0.25], [0, 0]])
    assert np.all(out[2] == 0)
    # filter weights count
    w = np.array([1, 1, 1, 5, 1, 1, 1, 1, 1, 1, 1, 1], float)
    out = rank_coverage(names, w, 4, ids, levels=1)
    np.testing.assert_allclose(out[0, 0], [ids[1], 5 / 8])
