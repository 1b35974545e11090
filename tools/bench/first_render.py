"""The first render of a new scene: the visibility grid's preprocess, end to end.

    python -m tools.bench.first_render [--scenes cube conference-blend conference partitions room area cornell]
                                       [--modes plain adaptive full] [--threads N] [--repeat N]

For every scene, one run per row, in this order, each on a fresh Renderer
(its BVH and light trees are built before the clock starts, the same in
every row) and, for the grid, a fresh, empty cache folder:

- ``plain``: the visibility grid off;
- ``adaptive cold`` / ``adaptive warm``: the adaptive frame grid
  (``RenderSettings.visibility_grid_adaptive``, the default: visgrid_frame.py),
  first with an empty cache, then again with the cache the first left;
- ``full cold`` / ``full warm``: the whole grid built before the first pixel
  (the default until this benchmark; ``visibility_grid_adaptive=False``).

Each row prints wall seconds and CPU seconds (this process and the worker
processes) of ``Renderer.render`` (preprocess included), the preprocess
alone, the mean cut, the cells built, and the ratios the goals are about:
cold / warm and grid / plain. An untimed render of 1% of the scene's pixels
(grid off) comes before its first row. Every other setting is the
engine's default (block cuts on, 2% error).

Scenes: ``cube`` (Blender's default cube scene, exported through the
add-on at 320x240: the world as 4,096 directional lights; needs the bpy
module), ``conference-blend`` (blend_scenes/conference.blend through the
add-on at 640x480), and the bench_extensions scenes at 320x240
(``conference``: the OBJ room with 4,000 lights, ``partitions``, ``room``,
``area``, ``cornell``). The machine's load average is printed first;
compare ratios within one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time

import numpy as np

from lightcuts_core import testscenes
from lightcuts_core.render import Renderer, RenderSettings

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _blender_scene(blend: str | None, width: int, height: int):
    """A .blend (None: Blender's factory start-up, the default cube) exported
    through the add-on's exporter at width x height."""
    import bpy
    import lightcuts_addon
    from lightcuts_addon.export.scene import export_scene
    if not hasattr(bpy.types.Scene, "lightcuts"):
        lightcuts_addon.register()
    if blend is None:
        bpy.ops.wm.read_factory_settings()
    else:
        bpy.ops.wm.open_mainfile(filepath=blend)
    sc = bpy.context.scene
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = width, height, 100
    props = getattr(sc, "lightcuts", None)
    return export_scene(bpy.context.evaluated_depsgraph_get(), props, width, height).scene


def _conference_obj(width, height):
    try:
        from tools.bench.objscene import conference_scene
    except ImportError:
        from lightcuts_core.objscene import conference_scene
    return conference_scene(n_lights=4000, width=width, height=height)


SCENES = {
    "cube": lambda: _blender_scene(None, 320, 240),
    "conference-blend": lambda: _blender_scene(os.path.join(ROOT, "blend_scenes", "conference.blend"), 640, 480),
    "conference": lambda: _conference_obj(320, 240),
    "partitions": lambda: testscenes.partition_room(2000, 320, 240),
    "room": lambda: testscenes.room_with_point_lights(4000, 320, 240),
    "area": lambda: testscenes.room_with_area_lights(4000, 320, 240),
    "cornell": lambda: testscenes.cornell_box(width=320, height=240),
}

ROWS = {
    "plain": [("plain", dict(visibility_grid=False), False)],
    "adaptive": [("adaptive cold", dict(visibility_grid_adaptive=True), True),
                 ("adaptive warm", dict(visibility_grid_adaptive=True), False)],
    "full": [("full cold", dict(visibility_grid_adaptive=False), True),
             ("full warm", dict(visibility_grid_adaptive=False), False)],
}


def _timed(scene, settings, threads):
    renderer = Renderer(scene, threads=threads)
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        res = renderer.render(settings)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0 + res.stats.worker_cpu_seconds
    finally:
        renderer.close()
    return res, wall, cpu


def run(names, modes, threads=None, repeat=1, out=sys.stdout):
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"# first render: load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores; "
          f"wall and CPU seconds of Renderer.render (preprocess included; its CPU seconds in brackets), "
          f"{'one run per row' if repeat == 1 else f'medians of {repeat} runs per row, the modes alternating'}",
          file=out, flush=True)
    for name in names:
        scene = SCENES[name]()
        warm = Renderer(scene, threads=threads)          # (untimed: imports, page faults, the pool's first tiles)
        warm.render(RenderSettings(visibility_grid=False),
                    pixels=np.stack(np.divmod(np.arange(0, scene.width * scene.height, 97), scene.width)[::-1], 1))
        warm.close()
        runs = {}
        for _ in range(repeat):
            for mode in modes:
                cache_dir = tempfile.mkdtemp(prefix="lightcuts-first-render-")
                for label, kw, cold in ROWS[mode]:
                    res, wall, cpu = _timed(scene, RenderSettings(visibility_cache_dir=cache_dir, **kw), threads)
                    vf = res.stats.visibility_frame
                    frame = dataclasses.asdict(vf) if vf is not None else {}
                    runs.setdefault(label, []).append(dict(
                        wall=wall, cpu=cpu, pre=res.stats.times.preprocess, pre_cpu=frame.get("seconds", 0.0),
                        cut=res.stats.cut_mean, frame=frame, grid=res.stats.visibility_grid))
        med = {label: {k: float(np.median([r[k] for r in rs])) for k in ("wall", "cpu", "pre", "pre_cpu", "cut")}
               for label, rs in runs.items()}
        for mode in modes:
            for label, kw, cold in ROWS[mode]:
                m, last = med[label], runs[label][-1]
                frame = last["frame"]
                cells = (f"cells {frame.get('cells_in_grid', 0)}/{frame.get('cells_needed', 0)} built" if frame
                         else ("whole grid" if last["grid"] else ""))
                ratio = ""
                if "plain" in med and mode != "plain":
                    ratio += f" | vs plain wall x{m['wall'] / med['plain']['wall']:.2f} cpu x{m['cpu'] / med['plain']['cpu']:.2f}"
                if not cold and mode != "plain":
                    c = med[ROWS[mode][0][0]]
                    ratio += f" | cold/warm wall x{c['wall'] / m['wall']:.2f} cpu x{c['cpu'] / m['cpu']:.2f}"
                pilot = frame.get("pilot") or {}
                extra = (f" | pilot blocked {pilot['blocked_fraction']:.0%} cost {pilot['cost']:.0f} rays/cell "
                         f"saving {pilot['saving']:.1f} rays/pt" if pilot and cold else "")
                pre_cpu = f" ({m['pre_cpu']:.2f} cpu)" if frame else ""
                print(f"{name:16s} {label:14s} | wall {m['wall']:6.2f} s cpu {m['cpu']:6.2f} s | preprocess "
                      f"{m['pre']:5.2f} s{pre_cpu} | cut {m['cut']:6.1f} | {cells}{ratio}{extra}", file=out, flush=True)


def res_cells(res) -> str:
    return "whole grid" if res.stats.visibility_grid else "-"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.first_render", description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--modes", nargs="+", default=list(ROWS), choices=list(ROWS))
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=1, help="runs per row (medians), the modes alternating")
    args = parser.parse_args(argv)
    run(args.scenes, args.modes, args.threads, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
