"""Render the converged Cycles references of the motion-blur scenes (run once).

    .venv/bin/python tests/data/make_motion_refs.py [KIND ...] [--samples N]

For each kind of tests/data/motion_scenes.py: two Cycles 5.0.1 renders of N/2
samples (seeds 1 and 2; the matched-scene settings: direct light only,
Gaussian 0.01 px pixel filter, so that the samples differ only by their
time), averaged into tests/data/cycles_motion_<kind>.exr with the noise
estimate in the header (make_cycles_refs.converge).

    .venv/bin/python tests/data/make_motion_refs.py --check-lights

measures (writes nothing) whether Cycles motion-blurs lights: the matched
point-light scene with PointWarm moving 3 m along x per frame, Motion Blur
on (1 frame from the frame), against the still at the shutter's centre and
the mean of 5 stills over the shutter (Cycles, the same seed and samples);
export/motion.py holds lights at the centre because the first is 0.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402

import motion_scenes  # noqa: E402
import matched_scenes  # noqa: E402
from make_cycles_refs import converge_scene, render_still  # noqa: E402

SAMPLES = 4096


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="*", default=list(motion_scenes.KINDS))
    ap.add_argument("--samples", type=int, default=SAMPLES)
    ap.add_argument("--check-lights", action="store_true", help="measure whether Cycles blurs a moving light")
    args = ap.parse_args(argv)
    if args.check_lights:
        return check_lights()
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kinds:
            converge_scene(lambda kind=kind: motion_scenes.build_motion_scene(kind), matched_scenes.cycles_settings,
                           f"motion_{kind}", args.samples, os.path.join(HERE, f"cycles_motion_{kind}.exr"), tmp)


def check_lights(samples: int = 256):
    import numpy as np
    lum = np.array([0.2126, 0.7152, 0.0722])

    def render(blur, subframe, tmp):
        scene = matched_scenes.build_scene("point")
        scene.render.resolution_x, scene.render.resolution_y = 32, 24
        matched_scenes.cycles_settings(scene, samples, 1)
        light = bpy.data.objects["PointWarm"]
        x = light.location.x
        motion_scenes._animate(light, "location", [(1, (x, light.location.y, light.location.z)),
                                                   (2, (x + 3.0, light.location.y, light.location.z))])
        scene.frame_set(1, subframe=subframe)
        scene.render.use_motion_blur = blur
        scene.render.motion_blur_shutter = 1.0
        scene.render.motion_blur_position = "START"
        return render_still(scene, os.path.join(tmp, f"light_{blur}_{subframe}.exr")) @ lum

    with tempfile.TemporaryDirectory() as tmp:
        blurred = render(True, 0.0, tmp)
        centre = render(False, 0.5, tmp)
        mean = np.mean([render(False, t, tmp) for t in (0.1, 0.3, 0.5, 0.7, 0.9)], axis=0)
    for label, other in (("the still at the shutter's centre", centre), ("the mean of 5 stills", mean)):
        print(f"Cycles, a light moving 3 m during the shutter, Motion Blur on against {label}: "
              f"mean |difference| {100 * np.abs(blurred - other).mean() / blurred.mean():.2f}% of the mean")


if __name__ == "__main__":
    main()
