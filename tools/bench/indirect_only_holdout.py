"""Cycles 5.0.1 with a holdout that is also Indirect Only: prints the
transparent pixels and the alpha / Combined max difference of the light-rule
"holdout" scene (tests/data/light_rule_scenes.py) rendered by Cycles as it
is and with both boxes' collections also set to Indirect Only (Cycles
exempts holdouts from Indirect Only: blender/object.cpp, sync_object).

    .venv/bin/python -m tools.bench.indirect_only_holdout
"""
import os, sys, tempfile
import numpy as np
ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
HERE = os.path.join(ROOT, "tests", "data")
sys.path.insert(0, HERE); sys.path[:0] = [ROOT, os.path.join(ROOT, "addon")]
import bpy, light_rule_scenes, matched_scenes
from make_light_rule_refs import _read_layers
out = {}
with tempfile.TemporaryDirectory() as tmp:
    for io in (False, True):
        scene = light_rule_scenes.build("holdout")
        if io:
            coll = bpy.data.collections.new("Bounce"); scene.collection.children.link(coll)
            scene.collection.objects.unlink(bpy.data.objects["BoxA"]); coll.objects.link(bpy.data.objects["BoxA"])
            for n in ("Masked", "Bounce"):
                bpy.context.view_layer.layer_collection.children[n].indirect_only = True
        matched_scenes.cycles_settings(scene, 16, 1)
        s = scene.render.image_settings
        s.media_type = "MULTI_LAYER_IMAGE"; s.file_format = "OPEN_EXR_MULTILAYER"; s.color_depth = "32"
        scene.render.filepath = os.path.join(tmp, f"{io}.exr")
        bpy.ops.render.render(write_still=True)
        out[io] = _read_layers(scene.render.filepath)
a0, a1 = out[False]["Combined.A"], out[True]["Combined.A"]
c0, c1 = out[False]["Combined"], out[True]["Combined"]
print("holdout px (alpha<0.5):", (a0 < 0.5).sum(), "with Indirect Only:", (a1 < 0.5).sum(),
      "alpha max |diff|", np.abs(a0 - a1).max(), "combined max |diff|", np.abs(c0 - c1).max())
