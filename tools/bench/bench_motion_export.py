"""Export cost of one shutter time under motion blur (bpy): the matched
moving-box scene plus a moving 500 x 500 grid (500k triangles) with a
2048^2 image texture, exported in full (export.scene.export_scene) at the
frame and at another time, against export.motion.export_step (the
geometry, camera and emitters only, the main export's materials and
textures reused); checks that the step's triangles and lights equal the
full export's.

    .venv/bin/python tools/bench/bench_motion_export.py
"""

from __future__ import annotations

import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
# (not this folder: its cycles.py would shadow Blender's Cycles add-on)
sys.path = [ROOT, os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data")] + [
    p for p in sys.path if os.path.abspath(p or ".") != HERE]

import bpy  # noqa: E402
import numpy as np  # noqa: E402


def main():
    import lightcuts_addon
    lightcuts_addon.register()
    import motion_scenes
    from lightcuts_addon.export.motion import export_step
    from lightcuts_addon.export.scene import export_scene
    scene = motion_scenes.build_motion_scene("object")
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=500, y_subdivisions=500, size=2, location=(0, 0, 0.01))
    grid = bpy.context.active_object
    grid.keyframe_insert("location", frame=1)
    grid.location.x += 1
    grid.keyframe_insert("location", frame=3)
    img = bpy.data.images.new("Tex", 2048, 2048)
    img.pixels.foreach_set(np.random.default_rng(0).random(2048 * 2048 * 4).astype(np.float32))
    mat = bpy.data.materials.new("Textured")
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = img
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    mat.node_tree.links.new(tex.outputs[0], bsdf.inputs["Base Color"])
    grid.data.materials.append(mat)
    t0 = time.perf_counter()
    main_export = export_scene(bpy.context.evaluated_depsgraph_get(), scene.lightcuts)
    t1 = time.perf_counter()
    scene.frame_set(2, subframe=0.3)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    t2 = time.perf_counter()
    full = export_scene(depsgraph, scene.lightcuts)
    t3 = time.perf_counter()
    step, _ = export_step(depsgraph, main_export)
    t4 = time.perf_counter()
    np.testing.assert_array_equal(step.tri_vertices, full.scene.tri_vertices)
    np.testing.assert_array_equal(step.oriented_position, full.scene.oriented_position)
    print(f"{main_export.scene.n_triangles} triangles, a 2048^2 texture: full export {t1 - t0:.2f} s "
          f"(again at another time {t3 - t2:.2f} s), export_step {t4 - t3:.2f} s; the step's triangles and "
          f"lights = the full export's", flush=True)


if __name__ == "__main__":
    main()
