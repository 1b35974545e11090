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

A sky's sun disc (one Sky Texture with Sun Disc on, its Vector unlinked or
the Texture Coordinate's Generated: the case Cycles' own sun guiding
handles, scene/light.cpp) is taken out of the map: the map is baked from a
copy of the world with the disc off, and the disc alone is a fine patch
about the sun (lightcuts_core.sun_patch: PATCH_SIZE^2 directions baked with
the disc and without, their difference), ``LC world sun <key>`` with the
patch's frame and extent in its properties. world.py lights it as its own
directional lights and adds it to what escaping rays see.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import bpy
import numpy as np

PREFIX = "LC world "
SUN_PREFIX = "LC world sun "
# the Sky Texture types with a sun disc (kernel/svm/sky.h)
DISC_TYPES = ("SINGLE_SCATTERING", "MULTIPLE_SCATTERING", "NISHITA")


@dataclasses.dataclass(frozen=True)
class SunDisc:
    """The world's one sun disc: its Sky Texture node, the unit world
    direction towards the sun (3,) and the disc's half angle (rad)."""
    node: object
    direction: np.ndarray
    half_angle: float


def sun_disc(world, sources) -> tuple:
    """(SunDisc or None, why not or None) of the world graph whose
    not-evaluated nodes are ``sources`` ((node, socket) of
    world.graph_bake_sources). As Cycles' sun guiding
    (scene/light.cpp, LightManager::device_update_background): one Sky
    Texture with its disc on, its Vector unlinked or from a Texture
    Coordinate's Generated, and (here) no texture mapping of its own. The
    direction (cos e sin r, cos e cos r, sin e), e = sun_elevation,
    r = sun_rotation: measured, the brightest texel of the node's 1,024 x
    512 bake at e = 30, r = 40 deg lies along (0.555, 0.664, 0.501); the
    patch's bake checks it (bake_world: the disc inside the patch). (None,
    None) without a disc."""
    from lightcuts_core.texture_mapping import TextureMapping
    skies = []
    for node, _ in sources:
        if node.bl_idname == "ShaderNodeTexSky" and getattr(node, "sun_disc", False) \
                and getattr(node, "sky_type", "") in DISC_TYPES and node not in skies:
            skies.append(node)
    if not skies:
        return None, None
    if len(skies) > 1:
        return None, f"{len(skies)} Sky Textures with a sun disc (Cycles too samples them through its map)"
    node = skies[0]
    vec = node.inputs.get("Vector")
    if vec is not None and vec.is_linked:
        link = vec.links[0]
        if link.from_node.bl_idname != "ShaderNodeTexCoord" or link.from_socket.name != "Generated":
            return None, (f"its Vector comes from '{link.from_node.name}' (Cycles too samples such a disc "
                          f"through its map)")
    tm = node.texture_mapping
    mapping = TextureMapping(tuple(tm.translation), tuple(tm.rotation), tuple(tm.scale), tm.vector_type,
                             (tm.mapping_x, tm.mapping_y, tm.mapping_z))
    if not mapping.skip():
        return None, "its own texture mapping is not the identity"
    e, r = float(node.sun_elevation), float(node.sun_rotation)
    direction = np.array([math.cos(e) * math.sin(r), math.cos(e) * math.cos(r), math.sin(e)])
    return SunDisc(node, direction / np.linalg.norm(direction), 0.5 * float(node.sun_size)), None


def baked_sun_patch(world, width: int):
    """(radiance (P,P,3) float32, frame (3,3), extent, half angle) of the
    world's baked sun patch, or None."""
    key = world_key(world, width)
    image = bpy.data.images.get(SUN_PREFIX + key) if key is not None else None
    if image is None or not image.get("lightcuts_valid", False) or cache_damage(world, width, key) is not None:
        return None
    w, h = image.size[:]
    buf = np.empty(w * h * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    radiance = buf.reshape(h, w, image.channels)[::-1, :, :3]
    frame = np.array(image["lightcuts_sun_frame"], np.float64).reshape(3, 3)
    return (np.ascontiguousarray(np.maximum(radiance, 0.0), np.float32), frame, float(image["lightcuts_sun_extent"]),
            float(image["lightcuts_sun_half"]))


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
    # (the nodes' own texture mappings: not in _subgraph_digest's settings)
    for node in sorted(tree.nodes, key=lambda n: n.name):
        tm = getattr(node, "texture_mapping", None)
        if tm is not None:
            h.update(repr((node.name, tuple(tm.translation), tuple(tm.rotation), tuple(tm.scale), tm.vector_type,
                           tm.mapping_x, tm.mapping_y, tm.mapping_z)).encode())
    # (sun=patch: a sun disc split off into its own patch, sun_disc)
    h.update(f"world;w={width};sun=patch2".encode())
    return h.hexdigest()[:16]


def baked_world_image(world, width: int):
    """The valid baked map of ``world`` (bpy Image) or None."""
    key = world_key(world, width)
    if key is None:
        return None
    image = bpy.data.images.get(PREFIX + key)
    if image is None or not image.get("lightcuts_valid", False):
        return None
    return image if cache_damage(world, width, key) is None else None   # damaged: bake_world bakes again


def cache_damage(world, width: int, key: str) -> str | None:
    """Why the valid cached bake ``LC world <key>`` (and its sun patch when
    the disc was split off) cannot be used, or None (bake.image_damage:
    unreadable packed data, another size, NaN pixels; a patch missing or
    its frame not 9 finite numbers)."""
    from lightcuts_core import sun_patch
    from .bake import image_damage
    image = bpy.data.images.get(PREFIX + key)
    damage = image_damage(image, width, width // 2)
    if damage is not None or not image.get("lightcuts_sun_split", False):
        return damage
    patch = bpy.data.images.get(SUN_PREFIX + key)
    if patch is None or not patch.get("lightcuts_valid", False):
        return f"its sun patch '{SUN_PREFIX + key}' is missing"
    damage = image_damage(patch, sun_patch.PATCH_SIZE, sun_patch.PATCH_SIZE)
    if damage is None:
        try:
            frame = np.asarray(patch.get("lightcuts_sun_frame"), np.float64)
            ok = frame.shape == (9,) and np.all(np.isfinite(frame))
        except (TypeError, ValueError):
            ok = False
        damage = None if ok else "its frame is not 9 finite numbers"
    return None if damage is None else f"its sun patch '{SUN_PREFIX + key}': {damage}"


def _bake_mesh(direction):
    """A mesh of (H+2) x (W+2) vertices, one per texel centre of an H x W
    image and one ring beyond the borders (``direction`` (H+2, W+2, 3),
    row 0 at the top), its UVs the centres, its custom normals the
    directions."""
    nr, nc = direction.shape[:2]
    height, width = nr - 2, nc - 2
    u = (np.arange(-1, width + 1) + 0.5) / width
    v = 1.0 - (np.arange(-1, height + 1) + 0.5) / height
    uu, vv = np.meshgrid(u, v)                       # (H+2, W+2), row 0 at the top
    direction = direction.reshape(-1, 3)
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


def _map_directions(width: int, height: int):
    """(H+2, W+2, 3) the texel centres' directions of the equirectangular
    map, one ring beyond the borders (envmap.uv_to_direction)."""
    from lightcuts_core import envmap
    u = (np.arange(-1, width + 1) + 0.5) / width
    v = 1.0 - (np.arange(-1, height + 1) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    return envmap.uv_to_direction(uu, vv)


def _bake_into(scene, image, direction):
    """Cycles' ENVIRONMENT bake of ``scene.world`` into ``image`` along
    ``direction`` (H+2, W+2, 3): 'FINISHED' or the failure."""
    mesh = _bake_mesh(direction)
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
        return 'FINISHED' if 'FINISHED' in result else str(result)
    except RuntimeError as exc:
        return str(exc)
    finally:
        scene.render.engine, scene.cycles.samples = previous
        bpy.data.objects.remove(ob)
        bpy.data.meshes.remove(mesh)
        bpy.data.materials.remove(material)


def _new_image(name, width, height):
    image = bpy.data.images.get(name)
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=False, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    return image


def _pixels(image):
    w, h = image.size[:]
    buf = np.empty(w * h * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    return buf.reshape(h, w, image.channels)


def _without_disc(world, disc):
    """A copy of ``world`` whose sun disc is off (the user's world is not
    touched)."""
    off = world.copy()
    off.node_tree.nodes[disc.node.name].sun_disc = False
    return off


def bake_world(scene, width: int):
    """Bake ``scene.world``'s graph into ``LC world <key>`` (or reuse it),
    with a sun disc (sun_disc) split off into ``LC world sun <key>``.
    Returns (image or None, baked now: bool, warning or None)."""
    from lightcuts_core import sun_patch
    from .export import world as world_export
    world = scene.world
    key = world_key(world, width)
    if key is None:
        return None, False, None
    name = PREFIX + key
    image = bpy.data.images.get(name)
    damaged = None
    if image is not None and image.get("lightcuts_valid", False):
        damage = cache_damage(world, width, key)
        if damage is None:
            return image, False, None
        # a damaged cached bake: removed (with its patch), baked again, said
        damaged = f"World '{world.name}': the cached bake '{name}' of its node graph is damaged ({damage}); it was baked again"
        for old in (image, bpy.data.images.get(SUN_PREFIX + key)):
            if old is not None:
                bpy.data.images.remove(old)
    height = width // 2
    disc, _ = sun_disc(world, world_export.graph_bake_sources(world))
    image = _new_image(name, width, height)
    off = _without_disc(world, disc) if disc is not None else None
    patch = None
    try:
        if off is not None:
            # the disc alone: the patch with the disc minus without it
            frame = sun_patch.sun_frame(disc.direction)
            extent = sun_patch.patch_extent(disc.half_angle)
            size = sun_patch.PATCH_SIZE
            directions = sun_patch.patch_directions(frame, extent, size, ring=1)
            patch = _new_image(SUN_PREFIX + key, size, size)
            with_disc = _bake_into(scene, patch, directions)
            on = _pixels(patch)[..., :3].copy() if with_disc == 'FINISHED' else None
            scene.world = off
            without = _bake_into(scene, patch, directions) if on is not None else with_disc
            result = _bake_into(scene, image, _map_directions(width, height)) if without == 'FINISHED' else without
        else:
            result = _bake_into(scene, image, _map_directions(width, height))
    finally:
        if off is not None:
            scene.world = world
            bpy.data.worlds.remove(off)
    if result != 'FINISHED':
        bpy.data.images.remove(image)
        if patch is not None:
            bpy.data.images.remove(patch)
        return None, False, f"World '{world.name}': the Cycles bake of its node graph failed ({result})"
    why = None
    if patch is not None:
        # (rows bottom-up in Blender's pixels, as the map's)
        alone = np.maximum(on - _pixels(patch)[..., :3], 0.0)
        lum = alone.max(-1)
        border = max(lum[0].max(), lum[-1].max(), lum[:, 0].max(), lum[:, -1].max())
        if not lum.max() > 0 or border > 0:
            # the disc is not (wholly) where the node's settings put it (or
            # below the horizon): the map with the disc, as before
            why = "its disc was not found inside the patch about its direction" if lum.max() > 0 else None
            bpy.data.images.remove(patch)
            patch = None
            result = _bake_into(scene, image, _map_directions(width, height))
            if result != 'FINISHED':
                bpy.data.images.remove(image)
                return None, False, f"World '{world.name}': the Cycles bake of its node graph failed ({result})"
    if patch is not None:
        rgba = np.ones(alone.shape[:2] + (4,), np.float32)
        rgba[..., :3] = alone
        patch.pixels.foreach_set(rgba.ravel())
        patch["lightcuts_sun_frame"] = [float(x) for x in frame.ravel()]
        patch["lightcuts_sun_extent"] = float(extent)
        patch["lightcuts_sun_half"] = float(disc.half_angle)
        patch.pack()
        patch["lightcuts_valid"] = True
    image.pack()
    image["lightcuts_sun_split"] = patch is not None
    image["lightcuts_sun_why"] = why or ""
    image["lightcuts_valid"] = True
    return image, True, damaged
