"""The first render of a new scene: the visibility grid's preprocess, end to end.

    python -m tools.bench.first_render [--scenes cube conference-blend conference partitions room area cornell]
                                       [--modes plain adaptive full edit] [--threads N] [--repeat N]
                                       [--seeds 0 1 ...] [--node-cost 1.5 ...]

For every scene, one run per row, in this order, each on a fresh Renderer
(its BVH and light trees are built before the clock starts, the same in
every row) and, for the grid, a fresh, empty cache folder:

- ``plain``: the visibility grid off;
- ``plain2`` (row ``plain again``): the same plain render again, after the
  grid's rows (``--modes plain adaptive plain2``): its ratio to ``plain`` is
  the noise floor of the run, the same work timed twice;
- ``adaptive cold`` / ``adaptive warm``: the adaptive frame grid
  (``RenderSettings.visibility_grid_adaptive``, the default: visgrid_frame.py),
  first with an empty cache, then again with the cache the first left
  (``--modes cold``: the cold row alone);
- ``full cold`` / ``full warm``: the whole grid built before the first pixel
  (the default until this benchmark; ``visibility_grid_adaptive=False``);
- ``edit: before`` / ``edit: after`` / ``edit: after cold``: the adaptive
  grid on the scene, then on the scene with one light moved (``edited``)
  with the cache the first left (cells reused by their keys), then on the
  edited scene with an empty cache.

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
``area``, ``cornell``); ``interior`` and ``showcase`` (blend_scenes/, 320x240 and
320x180), ``conference-640`` (the OBJ room at 640x480) and
``partitions-WxH`` (the partition room at 64x48, 96x72, 160x120: frames
of few points per grid cell). The machine's load average is printed first;
compare ratios within one run. ``--seeds``: every row of a scene again
with each render seed (``RenderSettings.seed``: the adaptive grid's pilot
draws its cells with it; the plain row too, for its ratios), printed as
``scene/seed``. ``--node-cost C ...``: the adaptive cold and warm rows
again with ``visgrid_frame.NODE_COST_IN_RAYS`` set to C (labelled
``cold C=..``), after the modes of each scene and seed: another constant's
decisions in the same run.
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
    "interior": lambda: _blender_scene(os.path.join(ROOT, "blend_scenes", "interior.blend"), 320, 240),
    "showcase": lambda: _blender_scene(os.path.join(ROOT, "blend_scenes", "showcase.blend"), 320, 180),
    "conference": lambda: _conference_obj(320, 240),
    "conference-640": lambda: _conference_obj(640, 480),
    "partitions": lambda: testscenes.partition_room(2000, 320, 240),
    "room": lambda: testscenes.room_with_point_lights(4000, 320, 240),
    "area": lambda: testscenes.room_with_area_lights(4000, 320, 240),
    "cornell": lambda: testscenes.cornell_box(width=320, height=240),
    "partitions-64x48": lambda: testscenes.partition_room(2000, 64, 48),
    "partitions-96x72": lambda: testscenes.partition_room(2000, 96, 72),
    "partitions-160x120": lambda: testscenes.partition_room(2000, 160, 120),
}

def edited(scene):
    """scene with one light moved by 1% of the scene's diagonal along x (the
    middle omni light, else the middle oriented one; directional lights:
    the middle one turned by 0.01 rad): the "edit" rows."""
    scene = dataclasses.replace(scene)
    step = np.float32(0.01 * max(scene.diagonal(), 1e-6))
    for name in ("omni_position", "oriented_position"):
        arr = getattr(scene, name)
        if arr.shape[0]:
            arr = arr.copy()
            arr[arr.shape[0] // 2, 0] += step
            setattr(scene, name, arr)
            return scene.validate()
    d = scene.directional_direction.copy()
    i = d.shape[0] // 2
    d[i] = d[i] + np.float32(0.01) * np.cross(d[i], np.float32([0, 0, 1]) if abs(d[i][2]) < 0.9 else np.float32([1, 0, 0]))
    d[i] /= np.linalg.norm(d[i])
    scene.directional_direction = d
    return scene.validate()


ROWS = {
    "plain": [("plain", dict(visibility_grid=False), False)],
    # the plain render again, after the grid's rows of each repeat: the
    # same work as "plain", its ratio the noise floor of this run
    "plain2": [("plain again", dict(visibility_grid=False), False)],
    "adaptive": [("adaptive cold", dict(visibility_grid_adaptive=True), True),
                 ("adaptive warm", dict(visibility_grid_adaptive=True), False)],
    "cold": [("adaptive cold", dict(visibility_grid_adaptive=True), True)],    # (the cold row alone)
    "full": [("full cold", dict(visibility_grid_adaptive=False), True),
             ("full warm", dict(visibility_grid_adaptive=False), False)],
    # one light moved: its first render with the cache of the scene before
    # the edit (cells reused by their keys, visgrid_keys.py), then with an
    # empty cache; ratios against the edited scene's cold render
    "edit": [("edit: before", dict(visibility_grid_adaptive=True), True),
             ("edit: after", dict(visibility_grid_adaptive=True), False),
             ("edit: after cold", dict(visibility_grid_adaptive=True), True)],
}


def node_cost_mode(value: float) -> str:
    """The mode (added to ROWS) of the adaptive rows with
    visgrid_frame.NODE_COST_IN_RAYS set to value (``--node-cost``: the
    decision with another constant in the same run, rows interleaved)."""
    mode = f"adaptive@{value:g}"
    ROWS[mode] = [(f"cold C={value:g}", dict(visibility_grid_adaptive=True, node_cost=value), True),
                  (f"warm C={value:g}", dict(visibility_grid_adaptive=True, node_cost=value), False)]
    return mode


def _timed(scene, settings, threads, node_cost=None):
    from lightcuts_core import visgrid_frame
    renderer = Renderer(scene, threads=threads)
    kept = visgrid_frame.NODE_COST_IN_RAYS
    if node_cost is not None:
        visgrid_frame.NODE_COST_IN_RAYS = node_cost
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        res = renderer.render(settings)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0 + res.stats.worker_cpu_seconds
    finally:
        visgrid_frame.NODE_COST_IN_RAYS = kept
        renderer.close()
    return res, wall, cpu


def run(names, modes, threads=None, repeat=1, out=sys.stdout, seeds=None):
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"# first render: load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores; "
          f"wall and CPU seconds of Renderer.render (preprocess included; its CPU seconds in brackets), "
          f"{'one run per row' if repeat == 1 else f'medians of {repeat} runs per row, the modes alternating'}",
          file=out, flush=True)
    for scene_name in names:
        scene = SCENES[scene_name]()
        warm = Renderer(scene, threads=threads)          # (untimed: imports, page faults, the pool's first tiles)
        warm.render(RenderSettings(visibility_grid=False),
                    pixels=np.stack(np.divmod(np.arange(0, scene.width * scene.height, 97), scene.width)[::-1], 1))
        warm.close()
        for seed in (seeds or [None]):
            name = scene_name if seed is None else f"{scene_name}/{seed}"
            _rows(name, scene, modes, threads, repeat, out, {} if seed is None else dict(seed=seed))


def _rows(name, scene, modes, threads, repeat, out, seed_kw):
    """The rows of one scene (and seed: seed_kw)."""
    runs = {}
    for _ in range(repeat):
        for mode in modes:
            cache_dir = tempfile.mkdtemp(prefix="lightcuts-first-render-")
            for label, kw, cold in ROWS[mode]:
                if label == "edit: after cold":
                    cache_dir = tempfile.mkdtemp(prefix="lightcuts-first-render-")
                if label == "edit: after":
                    scene_edit = edited(scene)
                row_scene = scene_edit if label.startswith("edit: after") else scene
                kw = dict(kw)
                node_cost = kw.pop("node_cost", None)
                res, wall, cpu = _timed(row_scene, RenderSettings(visibility_cache_dir=cache_dir, **kw, **seed_kw),
                                        threads, node_cost)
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
            cells = (f"cells {frame.get('cells_in_grid', 0)}/{frame.get('cells_needed', 0)} in grid, "
                     f"{frame.get('cells_built', 0)} built" if frame
                     else ("whole grid" if last["grid"] else ""))
            if frame.get("cells_reused") or frame.get("cells_dropped"):
                cells += f", {frame['cells_reused']} reused, {frame['cells_dropped']} dropped"
            if frame.get("points_reused"):
                cells += f", pilot's cuts of {frame['points_reused']} points in the image"
            ratio = ""
            if "plain" in med and mode != "plain":
                ratio += f" | vs plain wall x{m['wall'] / med['plain']['wall']:.2f} cpu x{m['cpu'] / med['plain']['cpu']:.2f}"
            if mode == "edit" and label == "edit: after":
                c = med["edit: after cold"]
                ratio += f" | after/after-cold wall x{m['wall'] / c['wall']:.2f} cpu x{m['cpu'] / c['cpu']:.2f}"
                if "adaptive warm" in med:
                    w = med["adaptive warm"]
                    ratio += f" | after/warm wall x{m['wall'] / w['wall']:.2f} cpu x{m['cpu'] / w['cpu']:.2f}"
            elif not cold and mode not in ("plain", "plain2"):
                c = med[ROWS[mode][0][0]]
                ratio += f" | cold/warm wall x{c['wall'] / m['wall']:.2f} cpu x{c['cpu'] / m['cpu']:.2f}"
            pilot = frame.get("pilot") or {}
            extra = (f" | probe blocked {pilot.get('probe_blocked', float('nan')):.0%}, pilot's cuts' rays blocked "
                     f"{pilot['blocked_fraction']:.0%}, cost {pilot['cost']:.0f} rays/cell "
                     f"saving {pilot['saving']:.1f} rays/pt"
                     if pilot and cold else "")
            if frame.get("cells_abandoned"):
                cells += f", {frame['cells_abandoned']} past their budget (left out)"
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
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="render seeds: every row of a scene again with each (the pilot's draw of cells)")
    parser.add_argument("--node-cost", type=float, nargs="+", default=[],
                        help="adaptive rows again with visgrid_frame.NODE_COST_IN_RAYS set to each value")
    args = parser.parse_args(argv)
    args.modes = list(args.modes) + [node_cost_mode(v) for v in args.node_cost]
    run(args.scenes, args.modes, args.threads, args.repeat, seeds=args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
