"""A world node graph the core does not evaluate (a Sky Texture of type
Hosek / Wilkie, Single or Multiple Scattering: Cycles' precomputed tables)
baked by Cycles into the equirectangular map world.py tabulates.

How: Cycles' ENVIRONMENT bake (kernel/integrator/init_from_bake.h: the
background evaluated along the baked point's normal) of a temporary mesh
whose vertices sit at the map's texel centres (u, v) = ((j + 0.5) / W,
1 - (i + 0.5) / H) (world.graph_directions), one ring of texels beyond
every border so that each centre is an interior vertex, with custom
normals = the texel's world direction and UVs = the texel centre: the
bake's sample at a texel centre (sample 0 at the pixel centre, one
sample) lands on a vertex, where the interpolated normal is that
vertex's, so each texel is the world's radiance along its own direction
(no triangle interpolation). It is a Cycles bake, not a render through a
panoramic camera: a render cannot run inside the render job's
``render_init`` (Blender: one render per scene at a time), a bake can
(addon/bake.py, the surfaces' bakes, run from there too).

Cached: the image ``LC world <key>`` (float, packed), key = a hash of the
world tree feeding the active World Output (addon/bake.py
_subgraph_digest: node types, settings, input values) and the map size; an
unchanged world is baked once. world.py looks it up (baked_world_image).
Not baked: a graph that reads Light Path (the bake evaluates one ray kind):
named by world.py.
"""

from __future__ import annotations

import hashlib

import bpy
import numpy as np

PREFIX = "LC world "


def world_key(world, width: int) -> str | None:
    """The cache key of ``world``'s active output graph, or None without one."""
    from .bake import _subgraph_digest
    from .export.world import _active_output
    tree = world.node_tree if world is not None else None
    output = _active_output(tree) if tree is not None else None
    if output is None:
        return None
    h = hashlib.sha1()
    _subgraph_digest(output, "", h, set())
    h.update(f"world;w={width}".encode())
    return h.hexdigest()[:16]


def baked_world_image(world, width: int):
    """The valid baked map of ``world`` (bpy Image) or None."""
    key = world_key(world, width)
    if key is None:
        return None
    image = bpy.data.images.get(PREFIX + key)
    return image if image is not None and image.get("lightcuts_valid", False) else None


def _bake_mesh(width: int, height: int):
    """A mesh of (W+2) x (H+2) vertices at the texel centres (one ring
    beyond the borders), its UVs the centres, its custom normals the
    texels' world directions (envmap.uv_to_direction)."""
    from lightcuts_core import envmap
    cols = np.arange(-1, width + 1)
    rows = np.arange(-1, height + 1)
    u = (cols + 0.5) / width
    v = 1.0 - (rows + 0.5) / height
    uu, vv = np.meshgrid(u, v)                       # (H+2, W+2), row 0 at the top
    direction = envmap.uv_to_direction(uu, vv).reshape(-1, 3)
    nc, nr = cols.size, rows.size
    idx = np.arange(nr * nc).reshape(nr, nc)
    quads = np.stack([idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:], idx[:-1, :-1]], axis=-1).reshape(-1, 4)
    mesh = bpy.data.meshes.new("LC world bake")
    mesh.vertices.add(direction.shape[0])
    mesh.vertices.foreach_set("co", direction.astype(np.float32).ravel())
    mesh.loops.add(quads.size)
    mesh.loops.foreach_set("vertex_index", quads.astype(np.int32).ravel())
    mesh.polygons.add(quads.shape[0])
    mesh.polygons.foreach_set("loop_start", (np.arange(quads.shape[0]) * 4).astype(np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(quads.shape[0], 4, np.int32))
    mesh.polygons.foreach_set("use_smooth", np.ones(quads.shape[0], bool))
    uv = mesh.uv_layers.new(name="UVMap")
    uvs = np.stack([uu.ravel(), vv.ravel()], axis=1)[quads.ravel()]
    uv.data.foreach_set("uv", uvs.astype(np.float32).ravel())
    mesh.update(calc_edges=True)
    mesh.validate(clean_customdata=False)
    mesh.normals_split_custom_set_from_vertices([tuple(d) for d in direction])
    return mesh


def bake_world(scene, width: int):
    """Bake ``scene.world``'s graph into ``LC world <key>`` (or reuse it).
    Returns (image or None, baked now: bool, warning or None)."""
    world = scene.world
    key = world_key(world, width)
    if key is None:
        return None, False, None
    name = PREFIX + key
    image = bpy.data.images.get(name)
    if image is not None and image.get("lightcuts_valid", False):
        return image, False, None
    height = width // 2
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=False, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    mesh = _bake_mesh(width, height)
    ob = bpy.data.objects.new("LC world bake", mesh)
    material = bpy.data.materials.new("LC world bake")
    material.use_nodes = True
    tex = material.node_tree.nodes.new('ShaderNodeTexImage')
    tex.image = image
    material.node_tree.nodes.active = tex
    mesh.materials.append(material)
    scene.collection.objects.link(ob)
    previous = (scene.render.engine, scene.cycles.samples)
    try:
        scene.render.engine = 'CYCLES'
        scene.cycles.samples = 1          # sample 0 at the texel centre: the world along that direction
        with bpy.context.temp_override(scene=scene, object=ob, active_object=ob, selected_objects=[ob],
                                       selected_editable_objects=[ob]):
            result = bpy.ops.object.bake(type='ENVIRONMENT', margin=0, use_clear=True)
        if 'FINISHED' not in result:
            bpy.data.images.remove(image)
            return None, False, f"World '{world.name}': the Cycles bake of its node graph failed ({result})"
        image.pack()
        image["lightcuts_valid"] = True
        return image, True, None
    except RuntimeError as exc:
        bpy.data.images.remove(image)
        return None, False, f"World '{world.name}': the Cycles bake of its node graph failed ({exc})"
    finally:
        scene.render.engine, scene.cycles.samples = previous
        bpy.data.objects.remove(ob)
        bpy.data.meshes.remove(mesh)
        bpy.data.materials.remove(material)
