"""Cost of depth of field per sample: the same scene rendered with S
samples per pixel as pinhole pixel samples (spp = S, jittered over the
pixel) and as depth-of-field lens samples (spp = 1 at the pixel centre x S
lens samples), each shaded with its own lightcut.

    .venv/bin/python tools/bench/bench_dof.py [--scene point_room|area_room] [--samples 16]
        [--width 160] [--height 120] [--radius 0.15] [--threads N]

Prints per render: seconds, microseconds per sample, mean cut size and
shadow rays per sample, for block cuts on (the default) and off.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from lightcuts_core import testscenes
from lightcuts_core.render import Renderer, RenderSettings

SCENES = {"point_room": testscenes.room_with_point_lights, "area_room": testscenes.room_with_area_lights}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", choices=sorted(SCENES), default="point_room")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--radius", type=float, default=0.15, help="aperture radius in metres")
    ap.add_argument("--focus", type=float, default=0.0, help="focus distance (0: the scene's centre)")
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args(argv)
    scene = SCENES[args.scene](width=args.width, height=args.height)
    import numpy as np
    focus = args.focus or float(np.linalg.norm(scene.bounds()[0] * 0.5 + scene.bounds()[1] * 0.5
                                               - scene.camera_to_world[:3, 3]))
    dof = dataclasses.replace(scene, camera_aperture_radius=args.radius, camera_focus_distance=focus)
    print(f"{args.scene} {args.width}x{args.height}, {scene.n_lights} lights, {args.samples} samples/px, "
          f"aperture radius {args.radius} m, focus {focus:.2f} m")
    for block_cuts in (True, False):
        for label, sc, settings in (
                ("pinhole", scene, RenderSettings(spp=args.samples, block_cuts=block_cuts, threads=args.threads)),
                ("dof", dof, RenderSettings(spp=1, lens_samples=args.samples, block_cuts=block_cuts,
                                            threads=args.threads))):
            renderer = Renderer(sc, threads=args.threads)
            renderer.render(dataclasses.replace(settings, spp=1, lens_samples=1))  # warm: caches, workers
            t0 = time.perf_counter()
            result = renderer.render(settings)
            seconds = time.perf_counter() - t0
            renderer.close()
            s = result.stats
            print(f"block cuts {'on ' if block_cuts else 'off'} {label:8s}: {seconds:7.2f} s, "
                  f"{1e6 * seconds / s.samples:6.1f} us/sample, cut {s.cut_mean:6.1f}, "
                  f"{s.shadow_rays / s.samples:6.1f} shadow rays/sample", flush=True)


if __name__ == "__main__":
    main()
