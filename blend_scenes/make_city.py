"""Build city.blend: a night city for the memory and scale stress test (issue 16, item 4).

    .venv/bin/python blend_scenes/make_city.py [--out FILE] [--blocks 24] [--lit 0.06]

Everything is made here with numpy through bpy (no asset, nothing to
credit but this script); the file is not in the repository (it is made
again in seconds; tools/bench/city.py makes it when missing):

- `--blocks` x `--blocks` city blocks, one tower on each: linked duplicates
  of VARIANTS tower meshes (8 heights and widths, turned by multiples of
  90 degrees). A tower's facades are a grid of wall panels with a window in
  front of each (2 + 2 triangles per panel); a share `--lit` of the windows
  glow (an Emission material, warm white), the others are dark glass
  (Principled, roughness 0.2). At the defaults: 576 towers, about 2.2M
  triangles in the world from 30k triangles of meshes.
- Street lamps along every street, one every block on each side of it: a
  collection "StreetLamp" (a pole mesh and a 60 W point light, 3000 K
  warm) instanced by empties (collection instances), about 1,200 lamps.
- An asphalt ground, a black world (night; only the lamps and the windows
  light the city); a camera above the south-west corner looking over the
  city; 1920 x 1080.

Lights after export: each emissive window triangle becomes a pair of
oriented lights (addon/export/emission.py: at least one point per
triangle, both sides), so at the defaults about 130k oriented lights plus
the lamps' point lights. Engine LIGHTCUTS when the add-on can be
registered (else Cycles, with "LIGHTCUTS" in scene["lightcuts_engine"]).
"""

from __future__ import annotations

import argparse
import math
import os

import bpy
import numpy as np
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
VARIANTS = 8
PANEL_W = 3.0    # metres: one window column
FLOOR_H = 3.5    # metres: one storey
STREET = 14.0    # metres between two blocks' towers


def register_engine():
    try:
        import lightcuts_addon
        lightcuts_addon.register()
    except Exception as exc:  # noqa: BLE001
        print(f"make_city: Lightcuts add-on not registered ({exc}); keeping Cycles")
        return False
    return True


def mesh_from_quads(name, verts, quads, face_material, materials):
    """A mesh of quads (Q,4) over verts (V,3), face_material (Q,) into
    materials (slot order), filled with foreach_set."""
    me = bpy.data.meshes.new(name)
    me.vertices.add(verts.shape[0])
    me.vertices.foreach_set("co", np.ascontiguousarray(verts, np.float32).ravel())
    me.loops.add(quads.size)
    me.loops.foreach_set("vertex_index", np.ascontiguousarray(quads, np.int32).ravel())
    me.polygons.add(quads.shape[0])
    me.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    me.polygons.foreach_set("material_index", np.ascontiguousarray(face_material, np.int32))
    for m in materials:
        me.materials.append(m)
    me.update()
    me.validate()
    return me


def tower_quads(cols_x, cols_y, floors, lit, rng):
    """Facade quads of a tower centred on the origin, base at z = 0:
    (verts (V,3), quads (Q,4), material (Q,) 0 wall / 1 dark window / 2 lit
    window). Each facade panel is a wall quad with a window quad 5 cm in
    front of it (inset by 0.5 m at the sides, 0.8 m top and bottom); the
    roof is one quad."""
    hx, hy = cols_x * PANEL_W / 2, cols_y * PANEL_W / 2
    verts, quads, mats = [], [], []
    n = 0
    # the four sides: (origin corner, direction along the facade, outward normal, columns)
    sides = [((-hx, -hy), (1, 0), (0, -1), cols_x), ((hx, -hy), (0, 1), (1, 0), cols_y),
             ((hx, hy), (-1, 0), (0, 1), cols_x), ((-hx, hy), (0, -1), (-1, 0), cols_y)]
    for (ox, oy), (dx, dy), (nx, ny), cols in sides:
        c, f = np.meshgrid(np.arange(cols), np.arange(floors), indexing="xy")
        c, f = c.ravel().astype(np.float64), f.ravel().astype(np.float64)
        k = c.size

        def corner(u, z, out):
            return np.stack([ox + dx * u + nx * out, oy + dy * u + ny * out, z], axis=-1)

        # wall panel: u in [c, c+1] * PANEL_W, z in [f, f+1] * FLOOR_H
        u0, u1 = c * PANEL_W, (c + 1) * PANEL_W
        z0, z1 = f * FLOOR_H, (f + 1) * FLOOR_H
        wall = np.stack([corner(u0, z0, 0), corner(u1, z0, 0), corner(u1, z1, 0), corner(u0, z1, 0)], axis=1)
        win = np.stack([corner(u0 + 0.5, z0 + 0.8, 0.05), corner(u1 - 0.5, z0 + 0.8, 0.05),
                        corner(u1 - 0.5, z1 - 0.8, 0.05), corner(u0 + 0.5, z1 - 0.8, 0.05)], axis=1)
        for block, material in ((wall, np.zeros(k, np.int32)),
                                (win, np.where(rng.random(k) < lit, 2, 1).astype(np.int32))):
            verts.append(block.reshape(-1, 3))
            quads.append(n + np.arange(4 * k).reshape(k, 4))
            mats.append(material)
            n += 4 * k
    top = floors * FLOOR_H
    verts.append(np.array([[-hx, -hy, top], [hx, -hy, top], [hx, hy, top], [-hx, hy, top]]))
    quads.append(np.array([[n, n + 1, n + 2, n + 3]]))
    mats.append(np.zeros(1, np.int32))
    return np.concatenate(verts), np.concatenate(quads), np.concatenate(mats)


def pole_quads(sides=8, radius=0.12, height=8.0, arm=1.5):
    """A lamp post: an open cylinder of `sides` quads and a box arm at the
    top reaching +x to the lamp's head."""
    a = np.linspace(0, 2 * math.pi, sides, endpoint=False)
    ring = np.stack([radius * np.cos(a), radius * np.sin(a)], 1)
    verts = np.concatenate([np.c_[ring, np.zeros(sides)], np.c_[ring, np.full(sides, height)]])
    i = np.arange(sides)
    quads = [np.stack([i, (i + 1) % sides, sides + (i + 1) % sides, sides + i], 1)]
    lo, hi = np.array([0.0, -0.08, height - 0.15]), np.array([arm + 0.3, 0.08, height])
    box = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                    [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
    b = 2 * sides
    quads.append(b + np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]))
    return np.concatenate([verts, box]), np.concatenate(quads)


def principled(name, color, roughness=0.5, metallic=0.0):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    return m


def emission(name, color, strength):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nodes, links = m.node_tree.nodes, m.node_tree.links
    nodes.remove(nodes["Principled BSDF"])
    em = nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*color, 1.0)
    em.inputs["Strength"].default_value = strength
    links.new(em.outputs["Emission"], nodes["Material Output"].inputs["Surface"])
    return m


def build(out_path, blocks=24, lit=0.06, seed=16):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rng = np.random.default_rng(seed)
    world = bpy.data.worlds.new("Night")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
    scene.world = world

    wall = principled("Facade", (0.35, 0.33, 0.30), roughness=0.8)
    glass = principled("DarkGlass", (0.02, 0.025, 0.03), roughness=0.2)
    window = emission("LitWindow", (1.0, 0.78, 0.5), 6.0)
    asphalt = principled("Asphalt", (0.05, 0.05, 0.05), roughness=0.9)
    steel = principled("Steel", (0.5, 0.5, 0.52), roughness=0.4, metallic=1.0)

    towers = []
    for v in range(VARIANTS):
        cols_x, cols_y = int(rng.integers(6, 10)), int(rng.integers(6, 10))
        floors = int(rng.integers(12, 49))
        verts, quads, mats = tower_quads(cols_x, cols_y, floors, lit, rng)
        towers.append((mesh_from_quads(f"Tower{v}", verts, quads, mats, [wall, glass, window]),
                       max(cols_x, cols_y) * PANEL_W))
    pitch = max(size for _, size in towers) + STREET
    city = bpy.data.collections.new("City")
    scene.collection.children.link(city)
    for j in range(blocks):
        for i in range(blocks):
            me, _ = towers[int(rng.integers(VARIANTS))]
            ob = bpy.data.objects.new(f"Tower_{i}_{j}", me)
            ob.location = (i * pitch, j * pitch, 0.0)
            ob.rotation_euler = (0.0, 0.0, 0.5 * math.pi * int(rng.integers(4)))
            city.objects.link(ob)

    extent = blocks * pitch
    lo, hi = -pitch, extent
    ground = mesh_from_quads("Ground", np.array([[lo, lo, 0], [hi, lo, 0], [hi, hi, 0], [lo, hi, 0]], float),
                             np.array([[0, 1, 2, 3]]), np.zeros(1, np.int32), [asphalt])
    scene.collection.objects.link(bpy.data.objects.new("Ground", ground))

    lamp = bpy.data.collections.new("StreetLamp")  # (instanced, not linked into the scene)
    pv, pq = pole_quads()
    pole = bpy.data.objects.new("LampPost", mesh_from_quads("LampPost", pv, pq, np.zeros(len(pq), np.int32),
                                                            [steel]))
    lamp.objects.link(pole)
    bulb = bpy.data.lights.new("StreetLight", 'POINT')
    bulb.energy = 60.0
    bulb.color = (1.0, 0.72, 0.42)
    bulb.shadow_soft_size = 0.1
    bulb.use_soft_falloff = False   # (Cycles 5.0 default on; not modelled by Lightcuts: a warning per lamp)
    head = bpy.data.objects.new("StreetLight", bulb)
    head.location = (1.6, 0.0, 7.7)
    lamp.objects.link(head)
    lamps = 0
    offset = STREET / 2 - 1.0     # from the street's centre line to the post
    for s in range(blocks + 1):   # the streets between the blocks, both directions
        centre = (s - 0.5) * pitch
        for k in range(blocks):   # one lamp per block length, on alternating sides
            side = 1 if (k + s) % 2 else -1
            along = k * pitch
            # (the arm reaches the post's +x: turned towards the street's centre)
            for x, y, rot in ((centre + side * offset, along, 0.0 if side < 0 else math.pi),
                              (along, centre + side * offset, 0.5 * math.pi if side < 0 else -0.5 * math.pi)):
                e = bpy.data.objects.new(f"Lamp_{lamps}", None)
                e.instance_type = 'COLLECTION'
                e.instance_collection = lamp
                e.location = (x, y, 0.0)
                e.rotation_euler = (0.0, 0.0, rot)
                scene.collection.objects.link(e)
                lamps += 1

    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = 28
    cam.data.clip_end = 4 * extent
    cam.location = (-0.12 * extent, -0.18 * extent, 0.09 * extent)
    target = Vector((0.55 * extent, 0.5 * extent, 0.0))
    cam.rotation_euler = (target - cam.location).to_track_quat('-Z', 'Y').to_euler()
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x = 1920
    scene.render.resolution_y = 1080
    scene.render.resolution_percentage = 100
    scene["lightcuts_engine"] = "LIGHTCUTS"
    scene.render.engine = "LIGHTCUTS" if register_engine() else "CYCLES"

    tris = sum(2 * len(t.polygons) for t, _ in towers)
    world_tris = sum(2 * len(ob.data.polygons) for ob in city.objects) + 2 * len(pq) * lamps + 2
    lit = {}
    for t, _ in towers:
        slots = np.empty(len(t.polygons), np.int32)
        t.polygons.foreach_get("material_index", slots)
        lit[t.name] = 2 * int(np.count_nonzero(slots == 2))
    lit_tris = sum(lit[ob.data.name] for ob in city.objects)
    bpy.context.preferences.filepaths.save_version = 0
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out_path), compress=True)
    print(f"make_city: {blocks * blocks} towers of {VARIANTS} meshes ({tris:,} triangles), {lamps:,} lamps; "
          f"{world_tris:,} triangles in the world, {lit_tris:,} of them lit windows; "
          f"engine {scene.render.engine} -> {out_path}")
    return dict(towers=blocks * blocks, lamps=lamps, triangles=world_tris, lit_triangles=lit_tris)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(HERE, "city.blend"))
    parser.add_argument("--blocks", type=int, default=24)
    parser.add_argument("--lit", type=float, default=0.06, help="share of the windows that glow")
    args = parser.parse_args(argv)
    build(args.out, args.blocks, args.lit)


if __name__ == "__main__":
    main()
