"""The clamp's probe: CPU seconds and the removed fraction it reports, with
the far pairs sampled (instant_radiosity.FAR_VPLS, the default) and exact.

    .venv/bin/python -m tools.bench.clamp_probe [--scale 25] [--blend FILE] [--vpls N]

On blend_scenes/conference.blend (the engine's defaults with indirect light:
8 x 4,000 VPLs, 4 bounces, clamp 2% of the diagonal): the render's probe
points (render.Renderer._clamped_energy: up to CLAMP_PROBE_POINTS camera
hits spread over the image), then instant_radiosity.clamped_energy_fraction
on them every way: exact (every VPL, far_vpls=0) and sampled (FAR_VPLS, at
each of the first 4 offsets of the stride). Prints the CPU seconds
(time.process_time, Embree's threads included) and the fractions.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tools.bench.gi import DEFAULT_BLEND, open_scene


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blend", default=DEFAULT_BLEND)
    parser.add_argument("--scale", type=int, default=25, help="resolution percentage of 640 x 480")
    parser.add_argument("--vpls", type=int, default=0, help="VPL count (0 = the engine's automatic budget)")
    args = parser.parse_args(argv)
    import bpy
    from lightcuts_addon import register
    register()
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import instant_radiosity as ir
    from lightcuts_core import render as R
    from lightcuts_core.settings import RenderSettings

    scene = open_scene(args.blend, args.scale)
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), scene.lightcuts)
    settings, _ = RenderSettings(indirect=True, vpl_count=args.vpls, threads=2).resolve()
    renderer = R.Renderer(exported.scene, threads=2)
    try:
        setup = renderer.light_setup(settings)
        _, _, paths = renderer._camera_paths(setup.scene, settings, None)
        points = paths.points.take(np.flatnonzero(paths.primary))
        n = points.position.shape[0]
        k = min(n, R.CLAMP_PROBE_POINTS, max(32, R.CLAMP_PROBE_PAIRS // max(len(setup.vpls), 1)))
        probe = np.unique(np.linspace(0, n - 1, k).round().astype(np.int64))   # (as _clamped_energy)
        call = (points.position[probe], points.geo_normal[probe], points.diffuse[probe], setup.vpls,
                renderer.tracer, setup.scene.vpl_clamp)
        stride = max(1, -(-len(setup.vpls) // ir.FAR_VPLS))
        print(f"clamp probe: {exported.scene.width} x {exported.scene.height}, {len(probe)} points, "
              f"{len(setup.vpls):,} VPLs, clamp {setup.scene.vpl_clamp:.3f} m, far pairs: 1 VPL in {stride}")
        for label, far, off in [("exact (far_vpls=0)", 0, 0)] + [(f"sampled, offset {o}", None, o)
                                                                 for o in range(min(stride, 4))]:
            c0 = time.process_time()
            frac = ir.clamped_energy_fraction(*call, offset=renderer.offset_scale, far_vpls=far, far_offset=off)
            print(f"  {label}: removes {100 * frac:.3f}% in {time.process_time() - c0:.2f} CPU s", flush=True)
    finally:
        renderer.close()


if __name__ == "__main__":
    main()
