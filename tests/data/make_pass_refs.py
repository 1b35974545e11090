"""Render the Cycles references of the data-pass tests (run once).

    .venv/bin/python tests/data/make_pass_refs.py

The scene of tests/data/pass_scenes.py (perspective and orthographic
cameras), Cycles 5.0.1 with one sample per pixel at the pixel centre (the
matched-scene settings: Gaussian 0.01 px filter, direct light only, CPU):
its Depth, Position, Object Index and Material Index passes come from that
sample, and its Normal, Mist and Denoising passes are the sample's value.
Written as Blender's multilayer EXR, tests/data/cycles_passes_<camera>.exr.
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
import pass_scenes  # noqa: E402


def main():
    with tempfile.TemporaryDirectory() as tmp:
        for camera in ("PERSP", "ORTHO"):
            scene = pass_scenes.build_pass_scene(camera)
            matched_scenes.cycles_settings(scene, 1, 1)
            settings = scene.render.image_settings
            settings.media_type = "MULTI_LAYER_IMAGE"
            settings.file_format = "OPEN_EXR_MULTILAYER"
            settings.color_depth = "32"
            settings.exr_codec = "ZIP"
            path = os.path.join(tmp, f"{camera}.exr")
            scene.render.filepath = path
            bpy.ops.render.render(write_still=True)
            out = os.path.join(HERE, f"cycles_passes_{camera.lower()}.exr")
            copy_image(path, out)   # (temporary file, read back, renamed)
            print(f"{camera}: {os.path.getsize(out)} bytes -> {out}")


if __name__ == "__main__":
    main()
