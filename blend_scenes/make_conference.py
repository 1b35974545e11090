"""Build blend_scenes/conference.blend from blend_scenes/conference/.

    .venv/bin/python blend_scenes/make_conference.py [--scenes DIR] [--out FILE]

Conference room: Anat Grynberg and Greg Ward, Lawrence Berkeley Laboratory,
1991 (credit required: it is stored in the file as the text datablock
"CREDITS" and the scene custom property "credits").

- geometry and materials: conference.obj(.gz, unpacked to a temporary file)
  through Blender's OBJ importer
  (wm.obj_import; Y up -> Z up in each object's rotation);
- the 24 ceiling troffers of fixtures.json become RECTANGLE area lights of
  the fixture's size at its centre, facing down (-Z, the light's default),
  with Cycles' area convention L = P / (pi A) (measured, see
  addon/export/lights.py): P = 1.55 * pi * A W gives the fixtures' radiance
  of 1.55 W/(sr m^2) per channel. The OBJ's own emitting fixture polygons
  (material lum_bright) are removed, so the light is not counted twice
  (Cycles and Lightcuts would both turn an emissive mesh into light);
- a camera inside the room near the east end (clear of the elevator shaft
  at x > 8.84 m), looking west along the room over the table and chairs
  towards the blackboard (the view of Walter et al. 2005, figure 1);
- render settings: 640 x 480, engine LIGHTCUTS when the add-on can be
  registered (light budget 4,000 for the fixtures, as in the
  experiment of Walter et al. 2005), else the file keeps Cycles and records "LIGHTCUTS" in the
  scene property "lightcuts_engine"; a black world (direct light only).
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import os
import shutil
import sys
import tempfile

import bpy
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_SCENES = os.path.join(HERE, "conference")
CREDITS = "Conference room: Anat Grynberg and Greg Ward, Lawrence Berkeley Laboratory, 1991"
RADIANCE = 1.55                   # W/(sr m^2) per channel, lum_bright
CAMERA_LOCATION = (8.70, 5.70, 1.65)
CAMERA_TARGET = (3.9, 3.5, 0.55)
CAMERA_FOV_DEG = 62.0


def register_engine():
    """Register the Lightcuts add-on from the development install; True if
    the LIGHTCUTS engine is available."""
    try:
        import lightcuts_addon
        lightcuts_addon.register()
    except Exception as exc:  # noqa: BLE001
        print(f"make_conference: Lightcuts add-on not registered ({exc}); keeping Cycles")
        return False
    return any(getattr(e, "bl_idname", None) == "LIGHTCUTS" for e in bpy.types.RenderEngine.__subclasses__())


def build(scenes_dir: str, out_path: str):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = "Conference"

    obj = os.path.join(scenes_dir, "conference.obj")
    if os.path.isfile(obj):
        bpy.ops.wm.obj_import(filepath=obj)
    else:                                   # the repository ships it gzipped
        with tempfile.TemporaryDirectory() as tmp:
            for name in ("conference.obj", "conference.mtl"):
                src = os.path.join(scenes_dir, name + (".gz" if name.endswith(".obj") else ""))
                opener = gzip.open if src.endswith(".gz") else open
                with opener(src, "rb") as fi, open(os.path.join(tmp, name), "wb") as fo:
                    shutil.copyfileobj(fi, fo)
            bpy.ops.wm.obj_import(filepath=os.path.join(tmp, "conference.obj"))
    with open(os.path.join(scenes_dir, "fixtures.json")) as fh:
        fixtures = json.load(fh)["fixtures"]

    # the emitting polygons of the OBJ: replaced by the area lights
    for ob in [o for o in scene.objects if o.type == "MESH" and o.name.startswith("fixture_")]:
        mats = {s.material.name for s in ob.material_slots if s.material}
        if mats <= {"lum_bright"}:
            bpy.data.objects.remove(ob, do_unlink=True)
    mat = bpy.data.materials.get("lum_bright")
    if mat is not None and mat.users == 0:
        bpy.data.materials.remove(mat)

    lights = bpy.data.collections.new("Fixtures")
    scene.collection.children.link(lights)
    for fx in fixtures:
        size_u, size_v = fx["size_m"]
        area = size_u * size_v
        light = bpy.data.lights.new(fx["name"], "AREA")
        light.shape = "RECTANGLE"
        light.size = size_u
        light.size_y = size_v
        light.energy = fx.get("radiance_W_sr_m2", RADIANCE) * math.pi * area   # L = P / (pi A)
        light.color = (1.0, 1.0, 1.0)
        light.normalize = True
        ob = bpy.data.objects.new(fx["name"], light)
        ob.location = fx["center_m"]
        normal = Vector(fx["normal"])
        ob.rotation_euler = (-normal).to_track_quat("Z", "Y").to_euler()   # -Z along the normal
        lights.objects.link(ob)

    cam = bpy.data.cameras.new("Camera")
    cam.lens_unit = "FOV"
    cam.sensor_fit = "AUTO"
    cam.angle = math.radians(CAMERA_FOV_DEG)
    cam.clip_start = 0.05
    cam.clip_end = 50.0
    cam_ob = bpy.data.objects.new("Camera", cam)
    cam_ob.location = CAMERA_LOCATION
    cam_ob.rotation_euler = (Vector(CAMERA_TARGET) - Vector(CAMERA_LOCATION)).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam_ob)
    scene.camera = cam_ob

    world = bpy.data.worlds.new("World")
    scene.world = world
    world.color = (0.0, 0.0, 0.0)
    if world.node_tree is not None:
        for node in world.node_tree.nodes:
            if node.bl_idname == "ShaderNodeBackground":
                node.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
                node.inputs["Strength"].default_value = 0.0

    scene.render.resolution_x = 640
    scene.render.resolution_y = 480
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    # Cycles, for comparisons: direct light only
    scene.cycles.max_bounces = 0
    scene["lightcuts_engine"] = "LIGHTCUTS"
    if register_engine():
        scene.render.engine = "LIGHTCUTS"
        if hasattr(scene, "lightcuts"):
            scene.lightcuts.light_budget = 4000
    else:
        scene.render.engine = "CYCLES"

    text = bpy.data.texts.new("CREDITS")
    text.write(CREDITS + "\n\nThe classic many-light test scene (LBL Building 90, 3rd floor): "
               "Radiance model by Anat Grynberg and Greg Ward, Lawrence Berkeley Laboratory, 1991. "
               "\"Please do not use this model for any purpose without giving proper credit.\"\n"
               "24 ceiling fixtures as area lights of radiance 1.55 W/(sr m^2); built by "
               "blend_scenes/make_conference.py.\n")
    text.use_fake_user = True
    scene["credits"] = CREDITS

    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    bpy.context.preferences.filepaths.save_version = 0   # no .blend1 backups
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out_path), compress=True)
    n_tris = sum(len(o.data.polygons) for o in scene.objects if o.type == "MESH")
    print(f"make_conference: {len(fixtures)} area lights, {n_tris} faces, engine {scene.render.engine} "
          f"-> {out_path} ({os.path.getsize(out_path) / 1e6:.2f} MB)")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if "--" in argv:
        argv = argv[argv.index("--") + 1:]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=DEFAULT_SCENES, help="the folder of conference.obj(.gz), .mtl and fixtures.json")
    ap.add_argument("--out", default=os.path.join(HERE, "conference.blend"))
    args = ap.parse_args(argv)
    build(args.scenes, args.out)


if __name__ == "__main__":
    main()
