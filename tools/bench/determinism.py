"""Worker modes against one thread, bit for bit: a stress of the rule that
every pass is a function of its tile alone (docs/PERFORMANCE.md, "One image
in every worker mode").

    python -m tools.bench.determinism --rounds 10 --tile 8

renders the workers test's room (testscenes.room_with_point_lights) once
in one thread, then `rounds` times in worker processes and in threads
(interleaved; a new Renderer each time, the shared pool of worker
processes kept, as the test suite does), and prints per worker mode and
pass the renders that differ from one thread, the pixels that differ in
all and the largest relative difference. Indirect light by default (the
clamp's compensation points: secondary points cut per point against their
pixel, pixel_threshold.py). --fresh-pool starts new worker processes for
every render (new interpreters: new hash seeds, heaps and BVHs). First it
lists the set-up's arrays that are not C-contiguous (strided_arrays: their
workers' copies are, so a layout-following reduction could differ).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time

import numpy as np

from lightcuts_core import testscenes, workers
from lightcuts_core.render import Renderer, RenderSettings

PASSES = ("radiance", "alpha", "cut_size", "shadow_rays", "error_bound", "block_size", "indirect")


@dataclasses.dataclass
class PassDiff:
    """How one worker mode's renders differ from one thread in one pass."""
    renders: int = 0       # renders with at least one pixel differing
    pixels: int = 0        # differing pixels, summed over the renders
    max_rel: float = 0.0   # largest |a - b| / |b| over them (b != 0)


def compare(result, expected, table: dict) -> None:
    """Add result's differences from expected to table (pass -> PassDiff)."""
    for name in PASSES:
        a, b = getattr(result, name), getattr(expected, name)
        if a is None and b is None:
            continue
        differ = a != b
        if differ.ndim == 3:
            differ = differ.any(axis=2)
        d = table.setdefault(name, PassDiff())
        n = int(differ.sum())
        if n:
            d.renders += 1
            d.pixels += n
            aa, bb = np.asarray(a, np.float64), np.asarray(b, np.float64)
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.abs(aa - bb) / np.abs(bb)
            rel = rel[np.isfinite(rel)]
            d.max_rel = max(d.max_rel, float(rel.max()) if rel.size else 0.0)


def strided_arrays(obj, path="setup", depth=0, seen=None) -> list:
    """(path, shape, dtype, strides) of the arrays in obj (its attributes,
    lists, tuples and dicts, 6 levels down) that are not C-contiguous. A
    worker's copy of such an array is C-contiguous (shared_arrays: a block
    view; pickle: a C copy of a non-contiguous array), and a reduction whose
    order follows the memory layout gives other bits there: np.einsum
    ("ij,ij->i") of float64 (N, 3) rows, C- against F-ordered, differs in
    the last bit for about 30% of the rows (numpy 1.26)."""
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 6:
        return []
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return [] if obj.flags.c_contiguous or obj.size < 2 else [(path, obj.shape, obj.dtype.str, obj.strides)]
    if isinstance(obj, (list, tuple)):
        items = [(f"{path}[{i}]", v) for i, v in enumerate(obj)]
    elif isinstance(obj, dict):
        items = [(f"{path}[{k!r}]", v) for k, v in obj.items()]
    else:
        items = [(f"{path}.{k}", v) for k, v in (getattr(obj, "__dict__", None) or {}).items()]
    return [row for p, v in items for row in strided_arrays(v, p, depth + 1, seen)]


def run(rounds: int, tile: int, lights: int, width: int, height: int, vpls: int, fresh_pool: bool,
        out=sys.stdout) -> dict:
    scene = testscenes.room_with_point_lights(lights, width, height)
    cache = tempfile.mkdtemp(prefix="lightcuts-det-")

    def settings(**kw):
        base = dict(tile_size=tile, visibility_grid=False, visibility_cache_dir=cache)
        if vpls:
            base.update(indirect=True, vpl_count=vpls)
        base.update(kw)
        return RenderSettings(**base)

    expected = Renderer(scene, threads=1).render(settings(threads=1))
    strided = []
    pickle_setup = workers.pickle_setup

    def spy(setup, shared=None):          # (the set-up the workers are sent)
        strided.extend(strided_arrays(setup))
        return pickle_setup(setup, shared)
    workers.pickle_setup = spy
    try:
        Renderer(scene, threads=2).render(settings(threads=2, processes=True))
    finally:
        workers.pickle_setup = pickle_setup
    print(f"set-up arrays not C-contiguous: {len(strided)}" + "".join(f"\n  {row}" for row in strided), file=out)
    tables = {"processes": {}, "threads": {}}
    t0 = time.perf_counter()
    for _ in range(rounds):
        if fresh_pool:
            workers.close_shared_pool()
        procs = Renderer(scene, threads=2).render(settings(threads=2, processes=True))
        assert procs.stats.workers == "2 processes", procs.warnings
        compare(procs, expected, tables["processes"])
        threads = Renderer(scene, threads=2).render(settings(threads=2, processes=False))
        compare(threads, expected, tables["threads"])
    print(f"{width}x{height}, {lights} lights, {vpls} VPLs, tiles of {tile} ({expected.stats.tiles}), "
          f"{rounds} rounds{' (a new pool each)' if fresh_pool else ''}, "
          f"{time.perf_counter() - t0:.0f} s", file=out)
    print(f"{'mode':<10} {'pass':<12} {'renders differing':>17} {'pixels':>7} {'max rel':>9}", file=out)
    for mode, table in tables.items():
        for name, d in table.items():
            print(f"{mode:<10} {name:<12} {d.renders:>11} / {rounds:<3} {d.pixels:>7} {d.max_rel:>9.2e}", file=out)
    return tables


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--tile", type=int, default=16)
    ap.add_argument("--lights", type=int, default=400)
    ap.add_argument("--size", type=int, nargs=2, default=(48, 36), metavar=("W", "H"))
    ap.add_argument("--vpls", type=int, default=512, help="0: direct light only")
    ap.add_argument("--fresh-pool", action="store_true")
    a = ap.parse_args(argv)
    run(a.rounds, a.tile, a.lights, a.size[0], a.size[1], a.vpls, a.fresh_pool)


if __name__ == "__main__":
    main()
