"""The adaptive grid's estimate against what its cells realise, per built cell.

    python -m tools.bench.visgrid_cells [SEED ...]

The partition room at 320x240 (2,000 lights), one thread, no worker
process, for each render seed (the pilot's draw of cells): a plain render
and a cold adaptive render (a fresh cache folder); printed: the pilot's
figures (saving per point in build rays and in cut nodes, at
visgrid_frame.NODE_COST_IN_RAYS; cost per cell), the cells built, and per
built cell the cut nodes the grid realised (plain cut minus cold cut at
each of its shading points: one point per pixel here): in total, per
point, their quartiles, and how many cells realise more than the pilot's
cost; then plain and warm renders alternating three times (CPU seconds
of this process, each and the best).
"""
from __future__ import annotations

import sys
import tempfile
import time

import numpy as np
from lightcuts_core import testscenes, visgrid_frame as vf
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.visgrid import grid_geometry, flat_cell_ids


def main(argv=None) -> int:
    seeds = [int(s) for s in (sys.argv[1:] if argv is None else argv)] or [1]
    scene = testscenes.partition_room(2000, 320, 240)
    C = vf.NODE_COST_IN_RAYS
    for seed in seeds:
        r = Renderer(scene, threads=1)
        cap = {}
        real = r.frame_visibility
        def wrap(setup, points, xy, s, cancel=None):
            out = real(setup, points, xy, s, cancel)
            cap["pos"] = np.array(points.position); cap["xy"] = np.array(xy[np.arange(len(points.position))])
            cap["grid"] = out[0]; cap["stats"] = out[1]
            return out
        r.frame_visibility = wrap
        d = tempfile.mkdtemp()
        base = dict(threads=1, processes=False, seed=seed)
        plain = r.render(RenderSettings(visibility_grid=False, **base))
        c0 = time.process_time(); cold = r.render(RenderSettings(visibility_cache_dir=d, **base)); tc = time.process_time() - c0
        st = cap["stats"]; p = st.pilot; grid = cap["grid"]
        lo, cs, res = grid_geometry(scene)
        cell = flat_cell_ids(cap["pos"], lo, cs, res)
        x, y = cap["xy"][:, 0], cap["xy"][:, 1]
        dcut = plain.cut_size[y, x] - cold.cut_size[y, x]          # per point (one point per pixel here)
        built = grid.cell_flat if grid is not None else np.zeros(0, np.int64)
        inb = np.isin(cell, built)
        # per built cell: n_c, realised nodes removed, predicted n_c*saving
        u, inv = np.unique(cell[inb], return_inverse=True)
        n_c = np.bincount(inv); rem = np.bincount(inv, weights=dcut[inb])
        print(f"seed {seed}: pilot {p.cells} cells {p.points} pts, saving {p.saving:.1f} rays/pt "
              f"(= {p.saving / C:.2f} nodes/pt), cost {p.cost:.0f} rays/cell; built {st.cells_built}, in grid {built.size}; "
              f"cut {plain.stats.cut_mean:.1f} -> {cold.stats.cut_mean:.1f}; cold CPU {tc:.2f}, frame grid {st.seconds:.2f}")
        print(f"   built cells: points {n_c.sum()}, predicted saving {n_c.sum() * p.saving:,.0f} rays; realised "
              f"{rem.sum():,.0f} nodes = {rem.sum() / max(n_c.sum(), 1):.1f} nodes/pt in built cells "
              f"({rem.sum() * C:,.0f} rays at C={C}); outside built cells dcut {dcut[~inb].sum():,.0f}")
        print(f"   per cell realised nodes/pt: quartiles {np.percentile(rem / n_c, [0, 25, 50, 75, 100]).round(1)}; "
              f"cells realised*C > cost: {(rem * C > p.cost).sum()} of {u.size}")
        # timing plain vs warm interleaved
        tp, tw = [], []
        for _ in range(3):
            c0 = time.process_time(); r.render(RenderSettings(visibility_grid=False, **base)); tp.append(time.process_time() - c0)
            c0 = time.process_time(); w = r.render(RenderSettings(visibility_cache_dir=d, **base)); tw.append(time.process_time() - c0)
        print(f"   plain {min(tp):.2f} ({tp}), warm {min(tw):.2f} ({tw}); warm cut {w.stats.cut_mean:.1f}", flush=True)
        r.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
