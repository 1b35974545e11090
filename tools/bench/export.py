"""Export benchmark: ~1M triangles with 1,000 instances, built with bpy.

    .venv/bin/python -m tools.bench.export [--repeat 3] [--scenes instanced,mixed,unique,textured]

Three scenes, each ~1M triangles in the world:
- instanced: one 1,000-triangle mesh, 1,000 linked duplicates;
- mixed: one unique 500k-triangle mesh + 1,000 collection instances of a
  500-triangle mesh;
- unique: 1,000 objects with 1,000 different 1,000-triangle meshes;
and issue 13's "a scene with 20 image textures exports in <= 2 s and
renders with the images loaded once":
- textured: 20 planes, each a material with its own 512 x 512 image mixed
  with one shared 256 x 256 image (21 images, each read once).
Prints the export time of each (the depsgraph evaluation is done before the
clock starts: it is Blender's work, the same for every engine) and the
images' pixel reads of the export; for "textured" also a whole render
through the engine (bpy.ops.render.render, 64 x 48: export, preprocess
and render) with the pixel reads counted over all of it (render_reads).
"""

from __future__ import annotations

import argparse
import time

import bpy
import numpy as np


def grid(name: str, nx: int, ny: int, size: float = 1.0) -> bpy.types.Mesh:
    """An nx*ny quad grid (2*nx*ny triangles) filled with foreach_set."""
    xs = np.linspace(-size, size, nx + 1, dtype=np.float32)
    ys = np.linspace(-size, size, ny + 1, dtype=np.float32)
    gx, gy = np.meshgrid(xs, ys)
    co = np.stack([gx.ravel(), gy.ravel(), 0.1 * np.sin(3 * gx.ravel()) * np.cos(2 * gy.ravel())], 1)
    j, i = np.divmod(np.arange(nx * ny), nx)
    a = j * (nx + 1) + i
    quads = np.stack([a, a + 1, a + nx + 2, a + nx + 1], 1).astype(np.int32)
    me = bpy.data.meshes.new(name)
    me.vertices.add(co.shape[0])
    me.vertices.foreach_set("co", co.ravel())
    me.loops.add(quads.size)
    me.loops.foreach_set("vertex_index", quads.ravel())
    me.polygons.add(quads.shape[0])
    me.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    me.update()
    return me


def _setup():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0, -60, 30)
    cam.rotation_euler = (1.1, 0, 0)
    scene.camera = cam
    light = bpy.data.objects.new("Light", bpy.data.lights.new("Light", 'POINT'))
    light.data.energy = 1000
    light.location = (0, 0, 20)
    scene.collection.objects.link(light)
    return scene


def _positions(n: int):
    k = int(np.ceil(np.sqrt(n)))
    j, i = np.divmod(np.arange(n), k)
    return np.stack([(i - k / 2) * 2.5, (j - k / 2) * 2.5, np.zeros(n)], 1)


def build_instanced(n_instances=1000, tris_per_mesh=1000):
    scene = _setup()
    me = grid("Tile", 25, tris_per_mesh // 50)  # 25*20 quads = 1000 triangles
    for k, p in enumerate(_positions(n_instances)):
        ob = bpy.data.objects.new(f"Dup{k}", me)
        ob.location = p
        ob.rotation_euler = (0, 0, 0.01 * k)
        scene.collection.objects.link(ob)
    return scene


def build_mixed(n_instances=1000):
    scene = _setup()
    big = bpy.data.objects.new("Big", grid("Big", 500, 500, size=30.0))  # 500k triangles
    scene.collection.objects.link(big)
    coll = bpy.data.collections.new("Src")
    coll.objects.link(bpy.data.objects.new("Src", grid("Small", 25, 10)))  # 500 triangles
    for k, p in enumerate(_positions(n_instances)):
        empty = bpy.data.objects.new(f"Inst{k}", None)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = coll
        empty.location = (p[0], p[1], 2.0)
        empty.scale = (1.0, 1.0, -1.0) if k % 2 else (1.0, 1.0, 1.0)
        scene.collection.objects.link(empty)
    return scene


def build_unique(n_objects=1000):
    scene = _setup()
    for k, p in enumerate(_positions(n_objects)):
        ob = bpy.data.objects.new(f"U{k}", grid(f"U{k}", 25, 20))
        ob.location = p
        scene.collection.objects.link(ob)
    return scene


def build_textured(n_materials=20):
    """n_materials planes, each with a Diffuse BSDF whose colour mixes its own
    512 x 512 image with one shared 256 x 256 image (n_materials + 1 images)."""
    scene = _setup()
    shared = bpy.data.images.new("Shared", 256, 256)
    for i in range(n_materials):
        mat = bpy.data.materials.new(f"Mat{i}")
        nt = mat.node_tree
        for node in [n for n in nt.nodes if n.bl_idname != 'ShaderNodeOutputMaterial']:
            nt.nodes.remove(node)
        out = next(n for n in nt.nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
        bsdf = nt.nodes.new('ShaderNodeBsdfDiffuse')
        nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
        tex, tex2 = nt.nodes.new('ShaderNodeTexImage'), nt.nodes.new('ShaderNodeTexImage')
        tex.image, tex2.image = bpy.data.images.new(f"Tex{i}", 512, 512), shared
        mix = nt.nodes.new('ShaderNodeMix')
        mix.data_type = 'RGBA'
        nt.links.new(tex.outputs["Color"], mix.inputs[6])
        nt.links.new(tex2.outputs["Color"], mix.inputs[7])
        nt.links.new(mix.outputs[2], bsdf.inputs["Color"])
        me = grid(f"Plane{i}", 1, 1, size=0.5)
        me.uv_layers.new(name="UVMap")
        ob = bpy.data.objects.new(f"Plane{i}", me)
        ob.location = (i % 5 * 1.2, i // 5 * 1.2, 0)
        me.materials.append(mat)
        scene.collection.objects.link(ob)
    return scene


def time_export(scene, repeat=3):
    from lightcuts_addon.export.scene import export_scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    depsgraph.update()
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = export_scene(depsgraph)
        elapsed = time.perf_counter() - t0
        if best is None or elapsed < best[0]:
            best = (elapsed, result)
    return best


def render_reads(scene, width=64, height=48):
    """(pixel reads, wall s, the engine's LAST_RENDER) of one render of
    ``scene`` through the engine (bpy.ops.render.render): every image's
    pixels read from Blender in it (TextureTable.reads over every table's
    _add calls, and the world's own Environment Texture map, world.
    _image_pixels calls that read one),
    export, preprocess and render together."""
    from lightcuts_addon import engine
    from lightcuts_addon.export import nodes, world
    scene.render.engine = 'LIGHTCUTS'
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    add, reads = nodes.TextureTable._add, [0]
    image_pixels = world._image_pixels

    def counted_world(image, *args, **kwargs):
        px = image_pixels(image, *args, **kwargs)
        reads[0] += px is not None     # (None: nothing read, w * h == 0 or unreadable)
        return px

    def counted(self, *args, **kwargs):
        before = self.reads   # (TextureTable.reads: Image.pixels read into the table)
        try:
            return add(self, *args, **kwargs)
        finally:
            reads[0] += self.reads - before
    nodes.TextureTable._add = counted
    world._image_pixels = counted_world
    try:
        t0 = time.perf_counter()
        bpy.ops.render.render()
        elapsed = time.perf_counter() - t0
    finally:
        nodes.TextureTable._add = add
        world._image_pixels = image_pixels
    return reads[0], elapsed, engine.LAST_RENDER


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--scenes", default="instanced,mixed,unique,textured", help="comma-separated")
    args = parser.parse_args(argv)
    wanted = args.scenes.split(",")
    from lightcuts_addon import register
    register()
    for name, build in (("instanced", build_instanced), ("mixed", build_mixed),
                        ("unique", build_unique), ("textured", build_textured)):
        if name not in wanted:
            continue
        t0 = time.perf_counter()
        scene = build()
        t_build = time.perf_counter() - t0
        elapsed, result = time_export(scene, args.repeat)
        s = result.stats
        print(f"{name:9s}: {s['triangles']:,} triangles, {s['instances']:,} instances, "
              f"{s['unique_meshes']:,} unique meshes | export {elapsed:.3f} s "
              f"(meshes {s['time_meshes']:.3f} s) | {len(result.scene.textures)} textures, "
              f"{s.get('texture_reads', 0)} pixel reads | scene built in {t_build:.1f} s", flush=True)
        if name == "textured":
            reads, wall, record = render_reads(scene)
            print(f"{name:9s}: render through the engine (64 x 48, export + preprocess + render) {wall:.2f} s, "
                  f"{reads} pixel reads of {len(result.scene.textures)} images"
                  f"{', error: ' + str(record.get('error')) if record.get('error') else ''}", flush=True)


if __name__ == "__main__":
    main()
