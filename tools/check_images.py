"""Renders a few small deterministic scenes through the core and prints a
hash of each image and pass array: a restructuring that changes no image
prints the same lines, bit for bit.

    .venv/bin/python tools/check_images.py            (or: make check-images)

Each line: scene, settings, then for every array of the RenderResult
(radiance, alpha, cut_size, shadow_rays, error_bound, block_size, indirect)
the first 12 hex digits of the SHA-256 of its bytes (dtype and shape
included). Covered: per-pixel cuts, block cuts, the visibility grid (built,
then read back from its cache), lower bounds, indirect light, the exact
reference, worker processes, 4 samples per pixel with a Gaussian filter.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile

import numpy as np

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from lightcuts_core import testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402

ARRAYS = ("radiance", "alpha", "cut_size", "shadow_rays", "error_bound", "block_size", "indirect")


def digest(a) -> str:
    if a is None:
        return "-"
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()[:12]


def conference(n_lights, width, height):
    """The conference room (its OBJ, wherever the loader lives)."""
    try:
        from tools.bench.objscene import conference_scene
    except ImportError:
        from lightcuts_core.objscene import conference_scene
    return conference_scene(n_lights=n_lights, width=width, height=height)


def cases(cache_dir):
    """(scene name, scene factory, [(label, RenderSettings kwargs), ...])."""
    base = dict(threads=2, processes=False, visibility_cache_dir=cache_dir)
    off = dict(block_cuts=False, visibility_grid=False)
    return [
        ("points", lambda: testscenes.room_with_point_lights(300, 64, 48), [
            ("per-pixel", {**base, **off}),
            ("block-cuts", {**base, "visibility_grid": False}),
            ("grid+blocks", {**base}),
            ("lower-bounds", {**base, **off, "lower_bounds": True}),
            ("lower-bounds+grid", {**base, "block_cuts": False, "lower_bounds": True}),
            ("reference", {**base, "reference": True}),
            ("processes", {**base, "processes": True}),
            ("spp4-gauss", {**base, **off, "spp": 4, "filter": "gaussian", "filter_width": 1.5}),
        ]),
        # a new Renderer: the grid read back from the cache written above
        ("points", lambda: testscenes.room_with_point_lights(300, 64, 48), [
            ("grid+blocks(cached)", {**base}),
        ]),
        ("mixed", lambda: testscenes.room_with_mixed_lights(100, 100, 16, 64, 64, 48), [
            ("per-pixel", {**base, **off}),
            ("grid+blocks", {**base}),
            ("lower-bounds", {**base, **off, "lower_bounds": True}),
            ("reference", {**base, "reference": True}),
        ]),
        ("partition", lambda: testscenes.partition_room(400, 64, 48), [
            ("per-pixel", {**base, **off}),
            ("grid+blocks", {**base}),
            ("grid", {**base, "block_cuts": False}),
        ]),
        ("cornell", lambda: testscenes.cornell_box(64, 48, 36), [
            ("indirect", {**base, **off, "indirect": True, "vpl_count": 512}),
            ("indirect+grid+blocks", {**base, "indirect": True, "vpl_count": 512}),
            ("indirect-reference", {**base, "indirect": True, "vpl_count": 512, "reference": True}),
        ]),
        ("conference", lambda: conference(400, 48, 36), [
            ("grid+blocks", {**base}),
        ]),
    ]


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="lightcuts-check-") as cache_dir:
        for name, make, runs in cases(cache_dir):
            scene = make()
            renderer = Renderer(scene, threads=2)
            try:
                for label, kwargs in runs:
                    result = renderer.render(RenderSettings(**kwargs))
                    hashes = " ".join(f"{k}={digest(getattr(result, k))}" for k in ARRAYS)
                    print(f"{name:9s} {label:21s} {hashes}", flush=True)
            finally:
                renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
