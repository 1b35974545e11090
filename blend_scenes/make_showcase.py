"""Build blend_scenes/showcase.blend: a small scene exercising what the
Lightcuts add-on exports.

    .venv/bin/python blend_scenes/make_showcase.py [--out FILE]

- lights: two point lights (one with a colour temperature), a spot with a
  soft edge, a rectangle and a disk area light, a sun with a 2 deg disk, and
  a dim uniform sky (world Background);
- instancing: a "Pillar" collection (column + capital) instanced eight
  times by empties (collection instances), and a row of spheres that are
  linked duplicates (one mesh, several objects), one of them with negative
  scale;
- materials (Principled BSDF): coloured diffuse floor, walls and pillars,
  a glossy red (roughness 0.15), a brushed metal (metallic 1, roughness
  0.3), a matte blue, and a Diffuse BSDF;
- a Subdivision Surface modifier on Suzanne (exported after modifiers);
- 640 x 360, engine LIGHTCUTS when the add-on can be registered (else the
  file keeps Cycles and records "LIGHTCUTS" in scene["lightcuts_engine"]).
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import bpy
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))


def principled(name, colour, roughness=0.6, metallic=0.0, specular=0.5):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Specular IOR Level"].default_value = specular
    mat.diffuse_color = (*colour, 1.0)
    return mat


def diffuse(name, colour):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    node = nt.nodes.new("ShaderNodeBsdfDiffuse")
    node.inputs["Color"].default_value = (*colour, 1.0)
    nt.links.new(node.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    mat.diffuse_color = (*colour, 1.0)
    return mat


def aim(ob, target):
    ob.rotation_euler = (Vector(target) - ob.location).to_track_quat("-Z", "Y").to_euler()


def add_light(scene, name, kind, location, energy, target=None, **props):
    light = bpy.data.lights.new(name, kind)
    light.energy = energy
    for key, value in props.items():
        setattr(light, key, value)
    ob = bpy.data.objects.new(name, light)
    ob.location = location
    scene.collection.objects.link(ob)
    if target is not None:
        aim(ob, target)
    return ob


def active_object():
    return bpy.context.view_layer.objects.active


def register_engine():
    try:
        import lightcuts_addon
        lightcuts_addon.register()
    except Exception as exc:  # noqa: BLE001
        print(f"make_showcase: Lightcuts add-on not registered ({exc}); keeping Cycles")
        return False
    return True


def build(out_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = "Showcase"

    floor_mat = principled("Floor", (0.55, 0.5, 0.45), roughness=0.8)
    wall_mat = diffuse("Wall", (0.7, 0.72, 0.75))
    pillar_mat = principled("Pillar stone", (0.8, 0.78, 0.7), roughness=0.7)
    glossy_mat = principled("Glossy red", (0.7, 0.05, 0.04), roughness=0.15)
    metal_mat = principled("Brushed metal", (0.9, 0.8, 0.6), roughness=0.3, metallic=1.0)
    matte_mat = principled("Matte blue", (0.1, 0.25, 0.7), roughness=0.9, specular=0.2)

    # floor and a back wall
    bpy.ops.mesh.primitive_plane_add(size=16.0, location=(0, 0, 0))
    floor = active_object()
    floor.name = "Floor"
    floor.data.materials.append(floor_mat)
    bpy.ops.mesh.primitive_plane_add(size=16.0, location=(0, 5.0, 4.0), rotation=(math.radians(90), 0, 0))
    wall = active_object()
    wall.name = "Back wall"
    wall.data.materials.append(wall_mat)

    # a collection instanced by empties
    pillar = bpy.data.collections.new("Pillar")
    bpy.ops.mesh.primitive_cylinder_add(vertices=24, radius=0.18, depth=2.2, location=(0, 0, 1.1))
    column = active_object()
    column.name = "Column"
    column.data.materials.append(pillar_mat)
    bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0, 0, 2.3))
    capital = active_object()
    capital.name = "Capital"
    capital.scale = (1.0, 1.0, 0.3)
    capital.data.materials.append(pillar_mat)
    for ob in (column, capital):
        for coll in list(ob.users_collection):
            coll.objects.unlink(ob)
        pillar.objects.link(ob)
    for i in range(8):
        side = -1 if i < 4 else 1
        empty = bpy.data.objects.new(f"Pillar.{i:02d}", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = pillar
        empty.location = (side * 3.2, -3.0 + 2.0 * (i % 4), 0.0)
        scene.collection.objects.link(empty)

    # linked duplicates: one sphere mesh, five objects (one mirrored)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.35, location=(-1.6, -1.5, 0.35))
    sphere = active_object()
    sphere.name = "Sphere"
    sphere.data.materials.append(matte_mat)
    for i in range(1, 5):
        dup = bpy.data.objects.new(f"Sphere.{i:02d}", sphere.data)
        dup.location = (-1.6 + 0.8 * i, -1.5, 0.35)
        if i == 4:
            dup.scale = (-1.0, 1.0, 1.0)          # negative scale
        scene.collection.objects.link(dup)

    # glossy and metallic objects
    bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(0.0, 0.6, 0.75), rotation=(math.radians(-10), 0, 0))
    monkey = active_object()
    monkey.name = "Suzanne"
    monkey.data.materials.append(metal_mat)
    monkey.modifiers.new("Subdivision", "SUBSURF").levels = 1
    bpy.ops.mesh.primitive_torus_add(major_radius=0.45, minor_radius=0.15, location=(1.6, 0.4, 0.15))
    torus = active_object()
    torus.name = "Torus"
    torus.data.materials.append(glossy_mat)
    bpy.ops.mesh.primitive_cube_add(size=0.7, location=(-1.5, 0.8, 0.35), rotation=(0, 0, math.radians(30)))
    cube = active_object()
    cube.name = "Cube"
    cube.data.materials.append(glossy_mat)

    # lights
    add_light(scene, "Point warm", "POINT", (-2.0, -1.0, 2.6), 250.0, shadow_soft_size=0.0,
              use_temperature=True, temperature=3200.0)
    add_light(scene, "Point blue", "POINT", (2.4, -2.0, 1.4), 80.0, color=(0.5, 0.7, 1.0), shadow_soft_size=0.0)
    add_light(scene, "Spot", "SPOT", (1.5, -3.5, 3.5), 900.0, target=(0.0, 0.6, 0.7),
              spot_size=math.radians(35), spot_blend=0.4, shadow_soft_size=0.0)
    add_light(scene, "Area rectangle", "AREA", (0.0, 2.0, 3.4), 300.0, target=(0.0, 0.5, 0.0),
              shape="RECTANGLE", size=2.0, size_y=0.6)
    add_light(scene, "Area disk", "AREA", (-3.0, 1.5, 1.8), 120.0, target=(-1.0, 0.0, 0.4),
              shape="DISK", size=0.8, color=(1.0, 0.85, 0.7))
    sun = add_light(scene, "Sun", "SUN", (0, 0, 6), 1.5, angle=math.radians(2.0), color=(1.0, 0.95, 0.85))
    sun.rotation_euler = (math.radians(40), 0.0, math.radians(-35))

    world = bpy.data.worlds.new("Sky")
    scene.world = world
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Color"].default_value = (0.45, 0.55, 0.75, 1.0)
    bg.inputs["Strength"].default_value = 0.15

    cam = bpy.data.cameras.new("Camera")
    cam.lens = 32.0
    cam_ob = bpy.data.objects.new("Camera", cam)
    cam_ob.location = (0.0, -7.5, 2.6)
    scene.collection.objects.link(cam_ob)
    aim(cam_ob, (0.0, 0.3, 0.8))
    scene.camera = cam_ob

    scene.render.resolution_x = 640
    scene.render.resolution_y = 360
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene["lightcuts_engine"] = "LIGHTCUTS"
    scene.render.engine = "LIGHTCUTS" if register_engine() else "CYCLES"

    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    bpy.context.preferences.filepaths.save_version = 0   # no .blend1 backups
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out_path), compress=True)
    print(f"make_showcase: engine {scene.render.engine} -> {out_path} "
          f"({os.path.getsize(out_path) / 1e6:.2f} MB)")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if "--" in argv:
        argv = argv[argv.index("--") + 1:]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "showcase.blend"))
    args = ap.parse_args(argv)
    build(args.out)


if __name__ == "__main__":
    main()
