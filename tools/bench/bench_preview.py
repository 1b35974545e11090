"""Preview benchmark: material and light previews rendered by the engine.

    .venv/bin/python tools/bench/bench_preview.py [--runs 3] [--before]

Blender renders its preview scene (a sphere on a floor under area lights
and a world, through a camera with depth of field) with the Lightcuts
engine at the icon's size (128 x 128) when ``ID.asset_generate_preview``
is called: the same path as the Material Properties preview and the icons,
which runs at once even in the headless bpy module. Prints, per preview
(a Principled material, an area light) and run, the wall time of the call,
the engine's own total, the lights, samples and average cut.

``--before`` renders the same previews with the settings they had before
the previews got their own (engine.preview_settings): the viewport's
settings (16 lens samples through the preview camera's depth of field) and
the render's light budgets (4,096 for the lights, 4,096 for the world),
after the rows with the previews' settings, so that the ratio comes from
one run on the same machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
# (this folder holds a cycles.py that Blender would take for its add-on)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != HERE]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--before", action="store_true",
                        help="also render with the settings before previews had their own")
    args = parser.parse_args(argv)

    import bpy
    import lightcuts_addon
    from lightcuts_addon import engine
    bpy.ops.wm.read_factory_settings(use_empty=True)
    lightcuts_addon.register()
    bpy.context.scene.render.engine = 'LIGHTCUTS'

    def previews(label):
        times = []
        for run in range(args.runs):
            for what in ("material", "light"):
                if what == "material":
                    item = bpy.data.materials.new(f"Preview{run}")
                    item.use_nodes = True
                    item.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (
                        0.2, 0.5, 0.9, 1.0)
                else:
                    item = bpy.data.lights.new(f"PreviewLight{run}", 'AREA')
                engine.LAST_RENDER.clear()
                t = time.perf_counter()
                item.asset_generate_preview()
                seconds = time.perf_counter() - t
                rec = engine.LAST_RENDER
                if rec.get("error"):
                    raise SystemExit(f"{what} preview failed: {rec['error']}")
                s = rec["stats"]
                print(f"{label:<9} {what:<8} run {run + 1}: {seconds:6.2f} s (engine {rec['times'].blender_total:.2f} s)"
                      f" | {s.width}x{s.height} | {s.lights} lights | {s.samples} samples"
                      f" | cut {s.cut_mean:.0f} | error {s.error:.3g}", flush=True)
                times.append((what, seconds))
        return times

    now = previews("previews")
    if args.before:
        from lightcuts_addon import viewport
        engine.preview_settings = viewport.viewport_settings
        engine._PreviewProps = lambda props: props
        old = previews("before")
        for what in ("material", "light"):
            a = np.median([t for w, t in old if w == what])
            b = np.median([t for w, t in now if w == what])
            print(f"{what} preview: median {a:.2f} s before, {b:.2f} s now: {a / b:.1f}x faster")
    else:
        for what in ("material", "light"):
            print(f"{what} preview: median {np.median([t for w, t in now if w == what]):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
