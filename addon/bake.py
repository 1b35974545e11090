"""Node graphs the core does not evaluate (an Environment or IES texture on a surface...)
baked to images with Blender's own Cycles bake, then looked up per hit.
(The world's graph: addon/bake_world.py, called from bake_procedurals.)

For every mesh object with a UV map and every material socket fed by an
unsupported node (addon/export/nodes.py names them), the socket's value is
baked over the object's active render UV map: an Emission shader of that
value is wired to the material's output for the bake only, Cycles bakes
``EMIT`` into a float image (Non-Color, BAKE_RESOLUTION pixels square,
margin 4 px), and the tree is restored. The image is named
``LC bake <key>`` and packed; ``key`` hashes the node sub-graph feeding the
socket (node types, settings, input values), the mesh (positions and UVs)
and the resolution, so an unchanged material and mesh is baked once and
reused (by this and later renders of the file); a change bakes again.
nodes.py looks the image up by (material, node, output) and reads it with a
Linear lookup on the active UV map.

When: Blender does not allow a bake inside a render job (measured with
bpy 5.0.1: ``bpy.ops.object.bake`` called from ``RenderEngine.render``
hands the bake to the running engine, not to Cycles: it returns FINISHED
with an empty image and the render's engine instance is freed). It works
before the render starts, so the bake runs in a pre-render step: the
``render_init`` handler registered here bakes when Blender runs in
background (``blender -b ... -f 1``, ``lightcuts-render``, the bpy module:
the handler runs on the main thread there). Not ``render_pre``: the bake
operator shares the scene's render (``RE_NewSceneRender``) and copies the
scene's settings into it with the engine switched to Cycles, and Blender
takes a frame's engine from that copy after ``render_init`` but before
``render_pre``; so a bake in ``render_pre`` made the frame itself render
with Cycles at the file's Cycles samples (measured, bpy 5.0.1:
blend_scenes/interior.blend at 80x60 took 104 s in Cycles and never
reached the Lightcuts engine; 4.6 s with the bake in ``render_init``). An
animation (``-a``) bakes once, at the job's start. In the interactive UI the
render job's handlers run on its own thread, where operators are unsafe,
so the Render button does not bake: the operator ``lightcuts.bake_procedurals``
(Render menu > Bake Lightcuts Procedurals) does it, and the engine's
warnings name it for every socket still unbaked.

An object without a UV map, and a material used by more than one object
(one image cannot hold several UV layouts): the socket's average over the
material's objects (addon/bake_average.py: baked on a temporary layout of
their faces), named in a warning with the material, node and socket. Not
baked (a warning names material, node and socket; the socket's own value
is used): shader-typed outputs,
nodes whose value depends on the ray or the view (NOT_BAKEABLE: Light Path,
Ambient Occlusion...), material previews.
"""

from __future__ import annotations

import hashlib

import bpy
import numpy as np

from . import bake_average
from .export.nodes import NOT_BAKEABLE, bake_sources

BAKE_RESOLUTION = 256
PREFIX = "LC bake "
# Nodes whose value depends on the ray or the view (not baked): NOT_BAKEABLE of
# addon/export/nodes.py, whose warnings give the bake hint only where it helps


def _subgraph_digest(node, out_name, h, seen):
    """Feed the description of ``node`` and everything upstream into h."""
    key = node.as_pointer()
    h.update(f"{node.bl_idname}/{out_name}/".encode())
    if key in seen:
        return
    seen.add(key)
    for prop in node.bl_rna.properties:
        if prop.is_readonly or prop.type not in {'ENUM', 'BOOLEAN', 'INT', 'FLOAT', 'STRING'}:
            continue
        if prop.identifier in {"name", "label", "location", "width", "height", "select", "hide",
                               "show_options", "show_preview", "show_texture", "use_custom_color"}:
            continue
        try:
            value = getattr(node, prop.identifier)
        except AttributeError:
            continue
        h.update(f"{prop.identifier}={value!r};".encode()
                 if not hasattr(value, "__len__") or isinstance(value, str)
                 else f"{prop.identifier}={tuple(value)!r};".encode())
    tree = getattr(node, "node_tree", None) if node.bl_idname == 'ShaderNodeGroup' else None
    if tree is not None:
        # a node group (baked as a whole, export/nodes.py): the nodes feeding its Group Outputs
        for gout in (n for n in tree.nodes if n.bl_idname == 'NodeGroupOutput'):
            _subgraph_digest(gout, "", h, seen)
    for sock in node.inputs:
        if sock.is_linked and sock.links[0].is_valid and not sock.links[0].is_muted:
            link = sock.links[0]
            h.update(f"<{sock.identifier}".encode())
            _subgraph_digest(link.from_node, link.from_socket.identifier, h, seen)
        elif hasattr(sock, "default_value"):
            v = sock.default_value
            h.update(f"{sock.identifier}:{tuple(v) if hasattr(v, '__len__') else v!r};".encode())


def bake_key(node, out_socket, mesh, resolution=BAKE_RESOLUTION) -> str:
    h = hashlib.sha1()
    _subgraph_digest(node, out_socket.identifier, h, set())
    n = len(mesh.vertices)
    pos = np.empty(n * 3, np.float32)
    mesh.attributes["position"].data.foreach_get("vector", pos)
    h.update(pos.tobytes())
    uv = next((u for u in mesh.uv_layers if u.active_render), None)
    if uv is not None:
        buf = np.empty(len(mesh.loops) * 2, np.float32)
        mesh.attributes[uv.name].data.foreach_get("vector", buf)
        h.update(buf.tobytes())
    h.update(f"res={resolution}".encode())
    return h.hexdigest()[:16]


def image_damage(image, width: int, height: int) -> str | None:
    """Why a cached bake (a packed float image made by this module or
    bake_world.py) cannot be used, or None: no pixels (its packed data
    unreadable), a size other than the bake's (width x height), or pixels
    that are NaN or infinite."""
    w, h = image.size
    if w * h == 0 or len(image.pixels) == 0:
        return "no pixels: its packed data cannot be read"
    if (w, h) != (width, height):
        return f"{w} x {h} pixels, the bake makes {width} x {height}"
    px = np.empty(w * h * image.channels, np.float32)
    image.pixels.foreach_get(px)
    bad = int(np.count_nonzero(~np.isfinite(px)))
    if bad:
        return f"{bad} pixel values are NaN or infinite"
    return None


def baked_image(material, node, out_socket):
    """The baked image of (material, node, output) or None (nodes.py); a
    damaged one (image_damage) is None: the socket renders unbaked, with
    nodes.py's warning, until bake_procedurals bakes it again."""
    for image in bpy.data.images:
        if image.name.startswith(PREFIX) and image.get("lightcuts_material") == material.name \
                and image.get("lightcuts_node") == node.name and image.get("lightcuts_socket") == out_socket.identifier \
                and image.get("lightcuts_valid", False):
            return image if image_damage(image, BAKE_RESOLUTION, BAKE_RESOLUTION) is None else None
    return None


def _users(scene):
    """material name -> list of mesh objects using it (visible objects of the scene)."""
    users: dict = {}
    for ob in scene.objects:
        if ob.type != 'MESH' or ob.hide_render:
            continue
        for slot in ob.material_slots:
            if slot.material is not None:
                users.setdefault(slot.material.name, [])
                if ob not in users[slot.material.name]:
                    users[slot.material.name].append(ob)
    return users


def bake_procedurals(scene, resolution=BAKE_RESOLUTION) -> tuple[int, list[str]]:
    """Bake every unbaked (or changed) unsupported socket of the scene's
    materials. Returns (images baked, warnings). Must run outside a render
    job (see the module docstring)."""
    warnings: list[str] = []
    baked = 0
    users = _users(scene)
    for mat_name, objects in users.items():
        material = bpy.data.materials.get(mat_name)
        if material is None or material.node_tree is None:
            continue
        sources = [(n, o) for n, o in bake_sources(material) if n.bl_idname not in NOT_BAKEABLE]
        if not sources:
            continue
        ob = objects[0]
        if len(objects) > 1 or not ob.data.uv_layers:
            # the average over the objects instead (addon/bake_average.py)
            why = (f"used by {len(objects)} objects (one image cannot hold several UV layouts)"
                   if len(objects) > 1 else f"object '{ob.name}' has no UV map")
            if len(objects) > bake_average.MAX_OBJECTS:
                why += f"; averaged over its {bake_average.MAX_OBJECTS} largest"
            _invalidate(material)
            keep = []
            for node, out in sources:
                damaged = bake_average.stored_damage(material, node, out)
                if damaged is not None:
                    warnings.append(f"Material '{mat_name}': the cached average '{damaged[0]}' of node '{node.name}' "
                                    f"output '{out.name}' is damaged ({damaged[1]}); it was averaged again")
                    del material[damaged[0]]
                value, fail, now = bake_average.average_socket(scene, objects, material, node, out, _bake_one,
                                                               why)
                if value is None:
                    warnings.append(f"Material '{mat_name}': {why}; node '{node.name}' output '{out.name}' is "
                                    f"not baked nor averaged ({fail})")
                    continue
                keep.append(bake_average.PROPERTY + f"{node.name}:{out.identifier}")
                baked += int(now)
                warnings.append(f"Material '{mat_name}': {why}; node '{node.name}' output '{out.name}' is not "
                                f"baked: its average over the object{'s' if len(objects) > 1 else ''}, "
                                f"({', '.join(f'{x:.4g}' for x in value)}), is used")
            bake_average.invalidate(material, keep)
            continue
        bake_average.invalidate(material)
        for node, out in sources:
            key = bake_key(node, out, ob.data, resolution)
            name = PREFIX + key
            image = bpy.data.images.get(name)
            if image is not None and image.get("lightcuts_valid", False):
                damage = image_damage(image, resolution, resolution)
                if damage is None:
                    _tag(image, material, node, out)
                    continue
                # a damaged cached bake: removed, baked again, said
                warnings.append(f"Material '{mat_name}': the cached bake '{name}' of node '{node.name}' output "
                                f"'{out.name}' is damaged ({damage}); it was baked again")
                bpy.data.images.remove(image)
            elif image is not None:
                bpy.data.images.remove(image)     # (a stale image of that name: the new bake takes the name)
            image = _bake_one(scene, ob, material, node, out, name, resolution)
            if image is None:
                warnings.append(f"Material '{mat_name}': the bake of '{node.name}' output '{out.name}' failed")
                continue
            _tag(image, material, node, out)
            baked += 1
    # the world's graph, when it has nodes the program does not evaluate
    # (a Sky Texture of another type than Preetham): addon/bake_world.py
    from . import bake_world
    from .export import world as world_export
    if scene.world is not None and world_export.graph_bake_sources(scene.world):
        image, now, warning = bake_world.bake_world(scene, world_export.GRAPH_MAP_WIDTH)
        baked += int(now)
        if warning:
            warnings.append(warning)
    return baked, warnings


def _tag(image, material, node, out):
    # one valid image per (material, node, output): older bakes of it are dropped
    for other in list(bpy.data.images):
        if other is not image and other.name.startswith(PREFIX) and other.get("lightcuts_material") == material.name \
                and other.get("lightcuts_node") == node.name and other.get("lightcuts_socket") == out.identifier:
            other["lightcuts_valid"] = False
    image["lightcuts_material"] = material.name
    image["lightcuts_node"] = node.name
    image["lightcuts_socket"] = out.identifier
    image["lightcuts_valid"] = True


def _invalidate(material):
    for image in bpy.data.images:
        if image.name.startswith(PREFIX) and image.get("lightcuts_material") == material.name:
            image["lightcuts_valid"] = False


def _bake_one(scene, ob, material, node, out, name, resolution):
    nt = material.node_tree
    output = nt.get_output_node('CYCLES') or nt.get_output_node('ALL')
    if output is None:
        return None
    surface = output.inputs["Surface"]
    old = surface.links[0].from_socket if surface.is_linked else None
    emission = nt.nodes.new('ShaderNodeEmission')
    tex = nt.nodes.new('ShaderNodeTexImage')
    image = bpy.data.images.new(name, resolution, resolution, alpha=False, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    tex.image = image
    previous_active = nt.nodes.active
    previous_engine = scene.render.engine
    previous_samples = scene.cycles.samples
    try:
        nt.links.new(out, emission.inputs["Color"])
        emission.inputs["Strength"].default_value = 1.0
        nt.links.new(emission.outputs[0], surface)
        nt.nodes.active = tex
        scene.render.engine = 'CYCLES'
        scene.cycles.samples = 1          # an emission bake of a texture is exact at one sample
        with bpy.context.temp_override(scene=scene, object=ob, active_object=ob, selected_objects=[ob],
                                       selected_editable_objects=[ob]):
            result = bpy.ops.object.bake(type='EMIT', margin=4, use_clear=True)
        if 'FINISHED' not in result:
            bpy.data.images.remove(image)
            return None
        image.pack()
        return image
    except RuntimeError:
        bpy.data.images.remove(image)
        return None
    finally:
        nt.nodes.remove(emission)
        nt.nodes.remove(tex)
        if old is not None:
            nt.links.new(old, surface)
        nt.nodes.active = previous_active
        scene.render.engine = previous_engine
        scene.cycles.samples = previous_samples


class LIGHTCUTS_OT_bake_procedurals(bpy.types.Operator):
    """Bake the node graphs Lightcuts does not evaluate (an Environment texture on a surface...) to images with Cycles"""

    bl_idname = "lightcuts.bake_procedurals"
    bl_label = "Bake Lightcuts Procedurals"
    bl_options = {'REGISTER'}

    def execute(self, context):
        n, warnings = bake_procedurals(context.scene)
        for w in warnings:
            self.report({'WARNING'}, w)
        self.report({'INFO'}, f"Lightcuts: {n} procedural texture(s) baked")
        return {'FINISHED'}


def _menu(self, context):
    self.layout.operator(LIGHTCUTS_OT_bake_procedurals.bl_idname)


_IN_PRE = [False]
# the pre-render bake's warnings, scene name -> messages, until the render
# reports them (take_warnings: engine.py)
_PENDING: dict = {}


def take_warnings(scene) -> list:
    """The warnings of the bake that ran before this render of ``scene``
    (render_init), once."""
    return _PENDING.pop(scene.name, []) if scene is not None else []


@bpy.app.handlers.persistent
def render_init(scene, *args):
    """Background renders with the Lightcuts engine bake first (main thread),
    before Blender copies the scene's render settings for the job (see the
    module docstring: a bake after that copy renders the frame in Cycles)."""
    if not bpy.app.background or scene.render.engine != 'LIGHTCUTS' or _IN_PRE[0]:
        return
    if bpy.data.scenes.get(scene.name) != scene:
        return  # a material / world preview (its own scene): nothing is baked for it
    _IN_PRE[0] = True
    try:
        _PENDING[scene.name] = bake_procedurals(scene)[1]
    finally:
        _IN_PRE[0] = False


def register():
    bpy.utils.register_class(LIGHTCUTS_OT_bake_procedurals)
    bpy.types.TOPBAR_MT_render.append(_menu)
    if render_init not in bpy.app.handlers.render_init:
        bpy.app.handlers.render_init.append(render_init)


def unregister():
    if render_init in bpy.app.handlers.render_init:
        bpy.app.handlers.render_init.remove(render_init)
    bpy.types.TOPBAR_MT_render.remove(_menu)
    bpy.utils.unregister_class(LIGHTCUTS_OT_bake_procedurals)
