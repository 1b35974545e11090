"""Render the Cycles references of the panoramic-camera tests (run once).

    .venv/bin/python tests/data/make_pano_refs.py [KIND ...]

For each camera of tests/data/pano_scenes.py, Cycles 5.0.1 with the
matched-scene settings (direct light only, Gaussian 0.01 px filter: every
sample at the pixel centre, CPU): one sample for the data passes (Depth,
Position, Object Index of that sample) -> cycles_pano_<kind>_passes.exr, and
SAMPLES samples for the image -> cycles_pano_<kind>.exr (Blender's
multilayer EXR); with depth of field (pano_scenes.DOF), DOF_SAMPLES
samples -> cycles_pano_<kind>_dof.exr. The film is transparent in the pass render, so that its
alpha shows which pixels Cycles traced.
"""

from __future__ import annotations

import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import bpy  # noqa: E402
from lightcuts_core.output import copy_image  # noqa: E402

import matched_scenes  # noqa: E402
import pano_scenes  # noqa: E402

SAMPLES = 2048
# depth of field (pano_scenes.DOF): the equirectangular and the mirror ball
DOF_SAMPLES = 4096


def render(kind, samples, transparent, out, seed=1, dof=False):
    scene = pano_scenes.build_pano_scene(kind, dof)
    matched_scenes.cycles_settings(scene, samples, seed)
    scene.render.film_transparent = transparent
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    settings.exr_codec = "ZIP"
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "out.exr")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        copy_image(path, out)   # (temporary file, read back, renamed)
    print(f"{kind} ({samples} samples): {os.path.getsize(out)} bytes -> {out}")


def main(kinds):
    for kind in kinds:
        name = kind.lower()
        render(kind, 1, True, os.path.join(HERE, f"cycles_pano_{name}_passes.exr"))
        render(kind, SAMPLES, False, os.path.join(HERE, f"cycles_pano_{name}.exr"))
        if kind in pano_scenes.DOF_KINDS:
            render(kind, DOF_SAMPLES, False, os.path.join(HERE, f"cycles_pano_{name}_dof.exr"), dof=True)


if __name__ == "__main__":
    main(sys.argv[1:] or pano_scenes.KINDS)
