"""The adaptive visibility grid's decision per pilot draw, without the render.

    python -m tools.bench.visgrid_probe [--scenes conference partitions room area cornell cube conference-blend]
                                        [--seeds 0 1 ...] [--partition-sizes 64x48 96x72 160x120]

For every scene (first_render's SCENES) and render seed (the pilot's draw
of cells, RenderSettings.seed), a cold render (a fresh, empty cache) is
stopped right after its frame grid (visgrid_frame.frame_grid_shaded): no
tile is shaded. Printed per row: the probe's blocked fraction and share
of the lights in markable nodes (visgrid_frame.markable_light_share, the
decision's PROBE_MIN_MARKABLE), the points it probed, the frame's points
per missing cell (PILOT_DENSE_POINTS), whether the pilot went on, the
cells built, the pilot's figures (cost in rays per cell, saving in rays per
point, S/C = saving x pilot points / (cost x pilot cells): the pilot cells'
own payback) and the frame grid's CPU seconds (FrameGridStats.seconds:
probe, pilot, builds, cache entry; it includes the pilot's shading of
points that go into the image). --partition-sizes adds the partition
room at those sizes.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

from lightcuts_core import testscenes, visgrid_frame
from lightcuts_core.cancel import Cancelled
from lightcuts_core.render import Renderer, RenderSettings
from tools.bench.first_render import SCENES


def _decision(scene, seed):
    """(probe (blocked, share, points), FrameGridStats, points per missing cell) of one cold frame grid."""
    seen = {}
    probe, renderer_fv, pilot = visgrid_frame._probe, Renderer.frame_visibility, visgrid_frame._pilot

    def recording_probe(*args, **kwargs):
        out = probe(*args, **kwargs)
        seen["probe"] = out + (int(args[4].size),)
        return out

    def recording_pilot(*args, **kwargs):
        seen["dense"] = float(np.mean(args[6]))          # (per_cell: points of each missing cell)
        return pilot(*args, **kwargs)

    def stopping(self, *args, **kwargs):
        seen["stats"] = renderer_fv(self, *args, **kwargs)[1]
        raise Cancelled()                                # (the render ends there: no tile)

    visgrid_frame._probe, visgrid_frame._pilot, Renderer.frame_visibility = recording_probe, recording_pilot, stopping
    try:
        renderer = Renderer(scene)
        try:
            renderer.render(RenderSettings(visibility_cache_dir=tempfile.mkdtemp(prefix="lightcuts-probe-"),
                                           seed=seed))
        finally:
            renderer.close()
    finally:
        visgrid_frame._probe, visgrid_frame._pilot, Renderer.frame_visibility = probe, pilot, renderer_fv
    return seen.get("probe"), seen.get("stats"), seen.get("dense", float("nan"))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.visgrid_probe", description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", nargs="*", default=["conference", "partitions", "room", "area"],
                        choices=list(SCENES))
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    parser.add_argument("--partition-sizes", nargs="*", default=[], metavar="WxH")
    args = parser.parse_args(argv)
    jobs = [(f"partitions {size}", lambda size=size: testscenes.partition_room(2000, *map(int, size.split("x"))))
            for size in args.partition_sizes]
    jobs += [(name, SCENES[name]) for name in args.scenes]
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"# visgrid probe: load average {load[0]:.1f} on {os.cpu_count()} cores; PROBE_MIN_MARKABLE "
          f"{visgrid_frame.PROBE_MIN_MARKABLE}, PILOT_DENSE_POINTS {visgrid_frame.PILOT_DENSE_POINTS}, "
          f"PROBE_CELLS_FACTOR {visgrid_frame.PROBE_CELLS_FACTOR}", flush=True)
    for name, make in jobs:
        scene = make()
        for seed in args.seeds:
            probe, stats, dense = _decision(scene, seed)
            p = stats.pilot if stats is not None else None
            pilot = "-"
            if p is not None and np.isfinite(p.cost) and p.cost > 0:
                pilot = (f"pilot's cuts' rays blocked {p.blocked_fraction:.3f} cost {p.cost:.0f} rays/cell saving {p.saving:.1f} rays/pt "
                         f"S/C {p.saving * p.points / (p.cost * p.cells):.2f}")
            probed = (f"blocked {probe[0]:.3f} share {probe[1]:.3f} of {probe[2]} points" if probe
                      else "no probe")
            print(f"{name}/{seed}: probe {probed} | {dense:.0f} points per missing cell | "
                  f"{'pilot built' if stats and stats.cells_built else 'nothing built'}: "
                  f"{stats.cells_built if stats else 0} of {stats.cells_needed if stats else 0} cells | {pilot} | "
                  f"frame grid {stats.seconds if stats else 0.0:.2f} CPU s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
