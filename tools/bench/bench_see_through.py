"""Shadow rays through the see-through triangles only (shadow.see_through_tracer):
what it saves on the conference room, old and new interleaved in one run.

    .venv/bin/python -m tools.bench.bench_see_through [--scale 25] [--repeat 2] [--blend FILE]

blend_scenes/conference.blend (its alpha-blended glass: a few partly
covering triangles) exported once, rendered by the core at the engine's
settings (addon engine.make_settings; one thread, no worker processes, the
visibility grid off as in tools/bench/gi.py), direct light only and with
indirect light (the automatic VPL budget, the clamp's compensation). "old"
walks every blocked shadow ray through the layers (shadow.transmittance),
as before see_through_tracer; "new" walks only the rays that cross a
see-through triangle. Each render's CPU seconds (time.process_time: Embree's
threads included), the best of --repeat rounds, old and new interleaved in
each round (tools/bench/timers.py); the rays traced (Tracer.rays_traced),
the pixels whose values differ and the summed |new - old| over the summed
old image (0 when they are identical bit for bit).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tools.bench.gi import DEFAULT_BLEND, open_scene
from tools.bench.timers import best_interleaved


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blend", default=DEFAULT_BLEND)
    parser.add_argument("--scale", type=int, default=25, help="resolution percentage of 640 x 480")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    import dataclasses

    import bpy
    from lightcuts_addon import register
    register()
    from lightcuts_addon.engine import make_settings
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import shadow
    from lightcuts_core.render import Renderer

    blend = open_scene(args.blend, args.scale)
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), blend.lightcuts).scene
    see = shadow.see_through_triangles(exported)
    print(f"conference {exported.width} x {exported.height}: {see.sum()} see-through triangles "
          f"of {see.shape[0]:,}", flush=True)
    base = dataclasses.replace(make_settings(blend.lightcuts), threads=1, processes=False,
                               visibility_grid=False)
    new_fn = shadow.see_through_tracer

    def old_fn(scene, tracer):          # (every blocked ray walks, as before)
        return tracer

    print(f"{'':>16} {'old CPU s':>9} {'new CPU s':>9} {'new/old':>7} {'old rays':>11} {'new rays':>11} {'px differ':>9} {'|diff|/sum':>10}")
    for label, indirect in (("direct", False), ("with indirect", True)):
        settings = dataclasses.replace(base, indirect=indirect)
        renderer = Renderer(exported, threads=1)
        try:
            out = {}

            def run(name, fn):
                def call():
                    shadow.see_through_tracer = fn
                    try:
                        before = renderer.tracer.rays_traced
                        result = renderer.render(settings)
                        out[name] = (result.radiance, renderer.tracer.rays_traced - before)
                    finally:
                        shadow.see_through_tracer = new_fn
                return call

            run("new", new_fn)()        # (warm-up: the VPLs, the light forest, the subset's BVH)
            times = best_interleaved([run("old", old_fn), run("new", new_fn)], args.repeat,
                                     clock=time.process_time)
        finally:
            renderer.close()
        old, new = out["old"][0], out["new"][0]
        differ = int(np.any(old != new, axis=-1).sum())
        diff = float(np.abs(new.astype(np.float64) - old).sum() / max(float(old.sum()), 1e-30))
        print(f"{label:>16} {times[0]:9.2f} {times[1]:9.2f} {times[1] / times[0]:7.3f} "
              f"{out['old'][1]:11,} {out['new'][1]:11,} {differ:9,} {diff:10.2e}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
