"""addon/export/nodes.py: Blender node trees -> node programs. Every
unsupported node (one test per kind) is named in a warning with the
material and the socket it feeds; textured materials become programs;
a scene of 20 image textures exports fast and reads each image once."""


import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


def _material(name):
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != 'ShaderNodeOutputMaterial':
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    bsdf = nt.nodes.new('ShaderNodeBsdfDiffuse')
    nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
    return mat, nt, bsdf


def _convert(mat):
    from lightcuts_addon.export.materials import convert_material
    return convert_material(mat)


# Nodes not evaluated natively and not baked here (their colour output on
# the Diffuse BSDF's Color): each must be named, with material and socket.
# (a new Sky Texture is of type Multiple Scattering, not evaluated natively:
# only Preetham is; a new IES Texture has no profile: named with its reason)
UNSUPPORTED = ['ShaderNodeTexSky',
               # (named by the same path; a test each since the issue 13 audit)
               'ShaderNodeTexIES']


# Of those, the nodes whose value depends on the ray or the view, which
# addon/bake.py does not bake: their warning must not send the user to the bake
RAY_DEPENDENT = {'ShaderNodeAmbientOcclusion'}
BAKE_HINT = "Render > Bake Lightcuts Procedurals bakes it"


@pytest.mark.parametrize("kind", UNSUPPORTED)
def test_unsupported_node_is_named(addon, kind):
    mat, nt, bsdf = _material(f"Uses{kind}")
    node = nt.nodes.new(kind)
    out = next((o for o in node.outputs if o.type in ('RGBA', 'VALUE')),
               next((o for o in node.outputs if o.type == 'VECTOR'), None))
    nt.links.new(out, bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    named = [w for w in warnings if f"'{mat.name}'" in w and node.name in w and kind in w and "Color" in w]
    assert named, warnings
    # the bake hint only where the bake serves the node
    if kind in RAY_DEPENDENT:
        assert not any(BAKE_HINT in w for w in named) and any("cannot bake it" in w for w in named), named
    else:
        assert any(BAKE_HINT in w for w in named), named


# The Info nodes on triangles: what Cycles 5.0.1 returns on a mesh (measured
# by rendering each output: every one 0 but Particle Info's Random, the dummy
# particle's hash_uint2_to_float(0, 0); matched scene info_nodes)
# (Particle Info reads the instance's particle: test_particle_info_reads_each_instance_particle)
INFO_NODES = ['ShaderNodeHairInfo', 'ShaderNodePointInfo', 'ShaderNodeVolumeInfo']


@pytest.mark.parametrize("kind", INFO_NODES)
def test_info_nodes_are_cycles_constants_on_meshes(addon, kind):
    from lightcuts_addon.export.nodes import PARTICLE_RANDOM_OF_INDEX_0, TextureTable, build_program
    from lightcuts_core.hash import hash_uint
    # (Cycles' util/hash.h hash_uint2(0, 0), by hand: 0xDC3C4979)
    assert int(hash_uint(np.zeros(1, np.uint32), np.zeros(1, np.uint32))[0]) == 3695015161
    assert abs(PARTICLE_RANDOM_OF_INDEX_0 - 3695015161 / 4294967295) < 1e-12
    mat, nt, bsdf = _material(f"Info{kind}")
    node = nt.nodes.new(kind)
    outputs = [o.name for o in node.outputs if o.enabled]
    assert len(outputs) >= 3, outputs
    for out_name in outputs:
        nt.links.new(node.outputs[out_name], bsdf.inputs["Color"])
        program = build_program(mat, TextureTable())[0]
        consts = [op for op in program.ops if op.kind == "const"]
        want = PARTICLE_RANDOM_OF_INDEX_0 if (kind, out_name) == ('ShaderNodeParticleInfo', "Random") else 0.0
        assert consts and all(np.allclose(op.args[0], want) for op in consts), (out_name, program.ops)
        assert _convert(mat)[1] == [], out_name


def test_particle_info_reads_each_instance_particle(empty_scene):
    """An object instanced by a particle system (Render As Object) whose
    material reads Particle Info gets its own particle's values, as Cycles'
    sync_dupli_particle: index persistent_id[0], random
    hash_uint2_to_float(index, 0), age frame - birth_time, lifetime,
    location, size, velocity, angular velocity (checked against each
    particle read one by one, the instance found by its position); the
    same object not instanced reads the dummy particle 0; nothing named."""
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_addon.export.unsupported import unsupported_settings
    from lightcuts_core.node_programs.attributes import PARTICLE_INFO_LAYOUT
    mat, nt, bsdf = _material("PerParticle")
    nt.links.new(nt.nodes.new('ShaderNodeParticleInfo').outputs["Age"], bsdf.inputs["Color"])
    scene = empty_scene
    pebble = bpy.data.objects.new("Pebble", bpy.data.meshes.new("Pebble"))
    pebble.data.from_pydata([(0, 0, 0), (0.01, 0, 0), (0, 0.01, 0)], [], [(0, 1, 2)])
    pebble.data.materials.append(mat)
    pebble.location = (0.0, 0.0, -5.0)
    emitter = bpy.data.objects.new("Emitter", bpy.data.meshes.new("Emitter"))
    emitter.data.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    emitter.data.materials.append(_material("Ground")[0])
    for ob in (pebble, emitter):
        scene.collection.objects.link(ob)
    _camera_and_sun(scene)
    try:
        emitter.modifiers.new("Scatter", 'PARTICLE_SYSTEM')
        part = emitter.particle_systems[0].settings
        part.count, part.frame_start, part.frame_end = 20, -8, 1
        part.lifetime_random, part.size_random, part.physics_type = 0.6, 0.7, 'NO'
        part.render_type, part.instance_object = 'OBJECT', pebble
        scene.frame_set(1)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        assert not any("Particle Info" in w for w in unsupported_settings(depsgraph))
        lc = export_scene(depsgraph).scene
        rows = lc.corner_attributes["particle_info"]                         # (T,3,14)
        assert np.all(rows == rows[:, :1]), "one row per triangle"
        rows = rows[:, 0]
        centre = lc.tri_vertices[:, 0]        # (each instance's pebble corner 0: its particle's location)
        psys = emitter.evaluated_get(depsgraph).particle_systems[0]
        from lightcuts_core.hash import hash_uint

        def col(name):
            first, width = PARTICLE_INFO_LAYOUT[name]
            return rows[:, first] if width == 1 else rows[:, first:first + width]
        seen = 0
        for i, pa in enumerate(psys.particles):
            if pa.alive_state != 'ALIVE':
                continue
            t = int(np.argmin(np.linalg.norm(centre - np.array(pa.location), axis=1)))
            assert np.linalg.norm(centre[t] - np.array(pa.location)) < 1e-4
            random = float(hash_uint(np.array([i], np.uint32), np.zeros(1, np.uint32))[0]) / 0xFFFFFFFF
            np.testing.assert_allclose(
                [col("index")[t], col("random")[t], col("age")[t], col("lifetime")[t], col("size")[t]],
                [i, random, scene.frame_current_final - pa.birth_time, pa.lifetime, pa.size], rtol=1e-6)
            for name in ("location", "velocity", "angular_velocity"):
                np.testing.assert_allclose(col(name)[t], getattr(pa, name), atol=1e-6)
            seen += 1
        assert seen >= 10
        assert len(np.unique(col("age")[col("index") > 0])) > 3       # (births spread over frames -8..1)
        # the pebble itself (not instanced: its own location) reads the dummy particle
        own = np.flatnonzero(np.abs(centre[:, 2] + 5.0) < 1e-4)
        assert len(own) == 1
        from lightcuts_core.node_programs.attributes import dummy_particle_row
        np.testing.assert_array_equal(rows[own[0]], dummy_particle_row())
    finally:
        for ob in (pebble, emitter):
            bpy.data.objects.remove(ob)


def test_bevel_is_native(addon):
    """The Bevel node is one bevel op (its Radius, Samples and the Normal
    input when linked), evaluated per hit with rays
    (lightcuts_core/bevel.py): no warning, nothing baked."""
    mat, nt, bsdf = _material("Bevelled")
    bevel = nt.nodes.new('ShaderNodeBevel')
    bevel.samples = 6
    bevel.inputs["Radius"].default_value = 0.07
    nt.links.new(bevel.outputs["Normal"], bsdf.inputs["Normal"])
    from lightcuts_addon.export.nodes import TextureTable, bake_sources, build_program
    ops = [op for op in build_program(mat, TextureTable())[0].ops if op.kind == "bevel"]
    assert len(ops) == 1 and np.allclose(ops[0].args[0], [0.07]) and ops[0].args[1] is None
    assert ops[0].params == {"samples": 6}
    assert _convert(mat)[1] == [] and bake_sources(mat) == []
    nt.links.new(nt.nodes.new('ShaderNodeNewGeometry').outputs["Normal"], bevel.inputs["Normal"])
    ops = [op for op in build_program(mat, TextureTable())[0].ops if op.kind == "bevel"]
    assert len(ops) == 1 and isinstance(ops[0].args[1], int)


def test_wireframe_is_native_and_its_pixel_size_named_where_no_camera_ray_reaches(addon):
    """The Wireframe node is one wireframe op (its Size), in world units or
    with Pixel Size (the camera path's ray differential at the hit:
    lightcuts_core/ray_differentials.py). Its width is 0 where no camera
    ray reaches the surface: named when the wire decides what a shadow ray
    through it sees (a Mix Shader's factor with a Transparent BSDF) or with
    indirect light on (the surfaces that place VPLs); not when it only
    colours a BSDF."""
    bpy.context.scene.lightcuts.use_indirect = False   # (the session's scene: another module may leave it on)
    mat, nt, bsdf = _material("Wires")
    wire = nt.nodes.new('ShaderNodeWireframe')
    wire.inputs["Size"].default_value = 0.05
    nt.links.new(wire.outputs["Fac"], bsdf.inputs["Color"])
    from lightcuts_addon.export.nodes import TextureTable, build_program
    ops = [op for op in build_program(mat, TextureTable())[0].ops if op.kind == "wireframe"]
    assert len(ops) == 1 and np.allclose(ops[0].args[0], [0.05]) and not ops[0].params.get("pixel_size")
    assert _convert(mat)[1] == []
    wire.use_pixel_size = True
    ops = [op for op in build_program(mat, TextureTable())[0].ops if op.kind == "wireframe"]
    assert len(ops) == 1 and ops[0].params.get("pixel_size") is True
    assert _convert(mat)[1] == []          # (a colour: only the camera paths' points read it)
    scene = bpy.context.scene
    scene.lightcuts.use_indirect = True
    try:
        warnings = _convert(mat)[1]
    finally:
        scene.lightcuts.use_indirect = False
    assert any(wire.name in w and "Pixel Size" in w and "VPLs" in w for w in warnings), warnings
    # the wire as a Mix Shader's factor over a Transparent BSDF: shadow rays see it
    out = next(n for n in nt.nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    mix = nt.nodes.new('ShaderNodeMixShader')
    nt.links.new(wire.outputs["Fac"], mix.inputs[0])
    nt.links.new(nt.nodes.new('ShaderNodeBsdfTransparent').outputs[0], mix.inputs[1])
    nt.links.new(bsdf.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    warnings = _convert(mat)[1]
    assert any(wire.name in w and "Pixel Size" in w and "shadow rays" in w and "VPLs" not in w
               for w in warnings), warnings


def test_unsupported_node_settings_are_named(addon):
    """Outputs and settings of native nodes that are not evaluated natively:
    the Texture Coordinate's Window output under a panoramic camera (native
    for perspective and orthographic ones), the Geometry's Pointiness
    (every Math / Vector Math operation, Mix blend mode, Map Range
    interpolation and data type, Clamp type and Normal Map space is
    native)."""
    cam = bpy.data.objects.new("PanoCam", bpy.data.cameras.new("PanoCam"))
    cam.data.type = 'PANO'
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam
    try:
        for kind, output in (('ShaderNodeTexCoord', "Window"), ('ShaderNodeNewGeometry', "Pointiness")):
            mat, nt, bsdf = _material(f"Odd{output}")
            node = nt.nodes.new(kind)
            nt.links.new(node.outputs[output], bsdf.inputs["Color"])
            _, warnings = _convert(mat)
            assert any(f"'Odd{output}'" in w and node.name in w and output in w for w in warnings), warnings
    finally:
        bpy.data.objects.remove(cam)


@pytest.mark.parametrize("kind, setting", [
    ('ShaderNodeMapRange', {"interpolation_type": 'SMOOTHSTEP'}),
    ('ShaderNodeMapRange', {"interpolation_type": 'SMOOTHERSTEP'}),
    ('ShaderNodeMapRange', {"interpolation_type": 'STEPPED'}),
    ('ShaderNodeMapRange', {"data_type": 'FLOAT_VECTOR'}),
    ('ShaderNodeClamp', {"clamp_type": 'RANGE'}),
    ('ShaderNodeVectorRotate', {"rotation_type": 'EULER_XYZ'}),
    ('ShaderNodeNormal', {}),
    ('ShaderNodeVectorTransform', {"convert_from": 'CAMERA', "convert_to": 'OBJECT'}),
    ('ShaderNodeCameraData', {}),
    ('ShaderNodeFresnel', {}),
    ('ShaderNodeLayerWeight', {}),
    ('ShaderNodeNormalMap', {"space": 'OBJECT'}),
    ('ShaderNodeNormalMap', {"space": 'BLENDER_WORLD'}),
    ('ShaderNodeObjectInfo', {}),
    ('ShaderNodeAmbientOcclusion', {"inside": True})])
def test_formerly_warned_nodes_are_native(addon, kind, setting):
    """Map Range's modes and vector type, Clamp's Range, Vector Rotate,
    Vector Transform, Camera Data, Fresnel, Layer Weight, the Normal node
    (its Dot), Normal Maps in object / world space, Object Info and Ambient
    Occlusion (Inside) become
    program operations, fed by the UVs,
    without a warning or a bake (their values against Cycles:
    test_converters_cycles)."""
    mat, nt, bsdf = _material(f"Native{kind}")
    node = nt.nodes.new(kind)
    for key, value in setting.items():
        setattr(node, key, value)
    coords = nt.nodes.new('ShaderNodeTexCoord')
    vin = next((s for s in node.inputs if s.enabled), None)     # (Value, Vector or Normal)
    if vin is not None:
        nt.links.new(coords.outputs["UV"], vin)
    out = next(o for o in node.outputs if o.enabled and o.type in ('VALUE', 'VECTOR') and
               (kind != 'ShaderNodeNormal' or o.name == "Dot"))
    nt.links.new(out, bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    assert warnings == []
    assert info.program is not None
    kinds = {op.kind for op in info.program.ops}
    assert kinds & {"map_range", "clamp", "vector_rotate", "normal_dot", "vector_transform", "camera_data",
                    "fresnel", "normal_map_space", "object_info", "ambient_occlusion"}, kinds
    if kind == 'ShaderNodeVectorTransform' or setting.get("space") == 'OBJECT':
        assert "object_matrix" in info.program.attributes


def test_ambient_occlusion_only_local_is_named(addon):
    """Ambient Occlusion's Only Local (Cycles' scene_intersect_local: only
    the shaded object occludes) is not honoured: every object occludes, and
    the warning names the material, the node and the setting."""
    mat, nt, bsdf = _material("LocalAO")
    node = nt.nodes.new('ShaderNodeAmbientOcclusion')
    node.only_local = True
    nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    assert any("'LocalAO'" in w and node.name in w and "Only Local" in w for w in warnings), warnings
    assert "ambient_occlusion" in {op.kind for op in info.program.ops}


def test_textured_material_becomes_a_program(addon):
    mat, nt, bsdf = _material("Textured")
    image = bpy.data.images.new("Tiny", 2, 2, float_buffer=True)
    image.pixels.foreach_set(np.array([1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1, 1, 1, 1, 1], np.float32))
    tex = nt.nodes.new('ShaderNodeTexImage')
    tex.image = image
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    assert warnings == []
    assert info.program is not None and "uv:" in info.program.attributes
    # the constants are the texture's mean over the UV square
    np.testing.assert_allclose(info.diffuse, [0.5, 0.5, 0.5], atol=1e-5)


def test_constant_node_graph_folds_to_constants(addon):
    """Math / RGB / Mix nodes without per-point inputs: no program, the
    evaluated constant."""
    mat, nt, bsdf = _material("Folded")
    rgb = nt.nodes.new('ShaderNodeRGB')
    rgb.outputs[0].default_value = (0.2, 0.4, 0.6, 1.0)
    mix = nt.nodes.new('ShaderNodeMix')
    mix.data_type = 'RGBA'
    mix.blend_type = 'MULTIPLY'
    mix.inputs[0].default_value = 1.0
    mix.inputs[7].default_value = (0.5, 0.5, 0.5, 1.0)
    nt.links.new(rgb.outputs[0], mix.inputs[6])
    nt.links.new(mix.outputs[2], bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    assert warnings == [] and info.program is None
    np.testing.assert_allclose(info.diffuse, [0.1, 0.2, 0.3], atol=1e-6)


def test_missing_uv_map_is_named(empty_scene):
    from lightcuts_addon.export.scene import export_scene
    scene = empty_scene
    mat, nt, bsdf = _material("NeedsUV")
    uvnode = nt.nodes.new('ShaderNodeUVMap')
    uvnode.uv_map = "Decals"
    sep = nt.nodes.new('ShaderNodeSeparateXYZ')
    nt.links.new(uvnode.outputs[0], sep.inputs[0])
    nt.links.new(sep.outputs[0], bsdf.inputs["Color"])
    bpy.ops.mesh.primitive_plane_add(size=2)
    plane = bpy.context.object
    plane.data.materials.append(mat)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location = (0, 0, 5)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.collection.objects.link(bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", 'SUN')))
    result = export_scene(bpy.context.evaluated_depsgraph_get())
    assert any(f"'{plane.name}'" in w and "Decals" in w for w in result.warnings), result.warnings


def test_twenty_image_textures_are_read_once(addon):
    """20 materials with one 512 x 512 image each, plus every material also
    using a shared image: the export holds 21 textures and reads each
    image's pixels once. (Its time, issue 13's <= 2 s, is measured by the
    benchmark `python -m tools.bench.export`, scene "textured".)"""
    from lightcuts_addon.export.scene import export_scene
    from tools.bench.export import build_textured
    scene = build_textured(20)
    scene.render.engine = 'LIGHTCUTS'
    result = export_scene(bpy.context.evaluated_depsgraph_get())
    assert len(result.scene.textures) == 21
    assert result.stats["texture_reads"] == 21


def test_twenty_image_textures_render_with_each_image_read_once(addon):
    """The same 21 images through a whole render (bpy.ops.render.render:
    export, preprocess, tiles, passes): each image's pixels are read from
    Blender once in all of it, and the render uses all 21. (Its time is
    printed by `python -m tools.bench.export`, not asserted here.)"""
    from tools.bench.export import build_textured, render_reads
    scene = build_textured(20)
    reads, _, record = render_reads(scene, 48, 36)
    assert record.get("error") is None
    assert len(record["scene"].textures) == 21
    assert reads == 21


@pytest.mark.parametrize("through", ["direct", "graph"])
def test_world_environment_image_read_once_in_a_render(addon, through):
    """A world Environment Texture's image with two textured materials (3
    images) through a whole render: 4 pixel reads, the world image's once
    (before, world.graph_bake_sources read it again in bake.render_init).
    direct: Environment Texture -> Background (the world's own map, world.
    _environment); graph: through a Gamma node (the tabulated graph map,
    world._graph_map), both seen as the world's environment image."""
    import bpy
    from tools.bench.export import build_textured, render_reads
    scene = build_textured(2)
    world = bpy.data.worlds.new("EnvWorld")
    world.use_nodes = True
    scene.world = world
    nt = world.node_tree
    env = nt.nodes.new('ShaderNodeTexEnvironment')
    env.image = bpy.data.images.new("Sky", 64, 32)
    # (not uniform: a uniform graph map is exported as a constant colour)
    env.image.pixels.foreach_set(np.linspace(0.0, 1.0, 64 * 32 * 4, dtype=np.float32))
    background = nt.nodes["Background"]
    if through == "direct":
        nt.links.new(env.outputs["Color"], background.inputs["Color"])
    else:
        gamma = nt.nodes.new('ShaderNodeGamma')
        nt.links.new(env.outputs["Color"], gamma.inputs["Color"])
        nt.links.new(gamma.outputs["Color"], background.inputs["Color"])
    reads, _, record = render_reads(scene, 48, 36)
    assert record.get("error") is None
    assert getattr(record["scene"], "world_env_image", None) is not None
    assert reads == 4


def _group(name, inputs, outputs):
    """A shader node group with interface sockets inputs / outputs
    [(name, socket type)]: (tree, Group Input node, Group Output node)."""
    tree = bpy.data.node_groups.new(name, 'ShaderNodeTree')
    for key, kind in inputs:
        tree.interface.new_socket(key, in_out='INPUT', socket_type=kind)
    for key, kind in outputs:
        tree.interface.new_socket(key, in_out='OUTPUT', socket_type=kind)
    return tree, tree.nodes.new('NodeGroupInput'), tree.nodes.new('NodeGroupOutput')


def test_shader_node_group_is_evaluated_natively(addon):
    """A group whose output is a shader (a Diffuse BSDF of the group's
    Colour input): the material is the Diffuse BSDF of the Group node's
    own Colour value; nothing named (before: grey, 'not supported')."""
    tree, gin, gout = _group("Wrapped", [("Colour", 'NodeSocketColor')], [("BSDF", 'NodeSocketShader')])
    diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
    tree.links.new(gin.outputs[0], diffuse.inputs["Color"])
    tree.links.new(diffuse.outputs[0], gout.inputs[0])
    mat, nt, bsdf = _material("UsesWrapped")
    nt.nodes.remove(bsdf)
    group = nt.nodes.new('ShaderNodeGroup')
    group.node_tree = tree
    group.inputs[0].default_value = (0.1, 0.5, 0.2, 1.0)
    out = next(n for n in nt.nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    nt.links.new(group.outputs[0], out.inputs["Surface"])
    info, warnings = _convert(mat)
    assert warnings == []
    np.testing.assert_allclose(info.diffuse, [0.1, 0.5, 0.2], atol=1e-6)


def test_node_group_converts_at_its_sockets(addon):
    """A colour leaving a group through a Float output socket is its
    luminance (Blender's colour -> float), repeated where a colour is
    wanted: Cycles' proxy nodes convert at group sockets."""
    tree, gin, gout = _group("ToFloat", [], [("Value", 'NodeSocketFloat')])
    rgb = tree.nodes.new('ShaderNodeRGB')
    rgb.outputs[0].default_value = (0.2, 0.4, 0.6, 1.0)
    tree.links.new(rgb.outputs[0], gout.inputs[0])
    mat, nt, bsdf = _material("UsesToFloat")
    group = nt.nodes.new('ShaderNodeGroup')
    group.node_tree = tree
    nt.links.new(group.outputs[0], bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    assert warnings == []
    y = 0.2126 * 0.2 + 0.7152 * 0.4 + 0.0722 * 0.6
    np.testing.assert_allclose(info.diffuse, [y, y, y], atol=1e-5)


def test_node_group_with_an_unsupported_node_is_named_and_baked_as_a_whole(addon):
    """A group with an IES Texture inside: named once, the Group node with
    the socket it feeds, and the group's output is what addon/bake.py bakes
    (the group's nodes are in another tree than the material's)."""
    from lightcuts_addon.export.nodes import bake_sources
    tree, gin, gout = _group("Noisy", [], [("Colour", 'NodeSocketColor')])
    ies = tree.nodes.new('ShaderNodeTexIES')
    tree.links.new(ies.outputs["Fac"], gout.inputs[0])
    mat, nt, bsdf = _material("UsesNoisy")
    group = nt.nodes.new('ShaderNodeGroup')
    group.node_tree = tree
    nt.links.new(group.outputs[0], bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    hits = [w for w in warnings if f"'{mat.name}'" in w and group.name in w and "Color" in w]
    assert len(hits) == 1 and len(warnings) == 1, warnings
    assert [(n.name, s.identifier) for n, s in bake_sources(mat)] == [(group.name, group.outputs[0].identifier)]
    # its bake is keyed by the group's nodes too: a change inside bakes again
    from lightcuts_addon.bake import bake_key
    mesh = bpy.data.meshes.new("Card")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0)], [], [(0, 1, 2)])
    mesh.uv_layers.new(name="UVMap")
    key = bake_key(group, group.outputs[0], mesh)
    assert bake_key(group, group.outputs[0], mesh) == key
    ies.inputs["Strength"].default_value = 9.0
    assert bake_key(group, group.outputs[0], mesh) != key


def _two_planes(scene, mat, shared_mesh):
    """Two 2 m planes of material mat: b a copy of a, with its own copy of
    the mesh or (shared_mesh) the same mesh drawn twice (instanced)."""
    bpy.ops.mesh.primitive_plane_add(size=2)
    a = bpy.context.object
    a.data.materials.append(mat)
    b = a.copy()
    if not shared_mesh:
        b.data = a.data.copy()
    scene.collection.objects.link(b)
    return a, b


def _camera_and_sun(scene):
    """A camera 9 m above the origin looking down, and a sun."""
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location = (0, 0, 9)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.collection.objects.link(bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", 'SUN')))
    bpy.context.view_layer.update()


@pytest.mark.parametrize("shared_mesh", [False, True])
def test_vector_transform_reads_each_instance_transform(empty_scene, shared_mesh):
    """Vector Transform's object space is each instance's own transform:
    the exported attribute object_matrix of every triangle holds the rows
    of its object's 3 x 4 matrix_world, for objects drawn once (one batch)
    and for a mesh drawn twice (instanced: transformed per instance)."""
    from lightcuts_addon.export.scene import export_scene
    scene = empty_scene
    mat, nt, bsdf = _material("ToObject")
    geo = nt.nodes.new('ShaderNodeNewGeometry')
    vt = nt.nodes.new('ShaderNodeVectorTransform')
    vt.vector_type, vt.convert_from, vt.convert_to = 'POINT', 'WORLD', 'OBJECT'
    nt.links.new(geo.outputs["Position"], vt.inputs["Vector"])
    nt.links.new(vt.outputs[0], bsdf.inputs["Color"])
    a, b = _two_planes(scene, mat, shared_mesh)
    a.location, a.rotation_euler, a.scale = (1.0, 2.0, 0.5), (0.3, 0.0, 0.7), (1.0, 2.0, 0.5)
    b.location, b.rotation_euler, b.scale = (-3.0, 0.0, 1.0), (0.0, -0.4, 0.2), (0.7, 0.7, 1.5)
    _camera_and_sun(scene)
    result = export_scene(bpy.context.evaluated_depsgraph_get())
    lc = result.scene
    rows = lc.corner_attributes["object_matrix"]                       # (T,3,12)
    names = [lc.object_names[i] for i in lc.tri_object]
    for ob in (a, b):
        mine = np.array([n == ob.name for n in names])
        assert mine.sum() == 2
        want = np.array(ob.matrix_world, np.float32)[:3, :4].ravel()
        np.testing.assert_allclose(rows[mine].reshape(-1, 12), np.broadcast_to(want, (6, 12)), atol=1e-5)


def test_average_over_many_objects_takes_the_largest(addon):
    """addon/bake_average.largest: a material on more objects than a bake
    each can afford is averaged over the largest ones (world-space area)."""
    from lightcuts_addon.bake_average import largest
    objects = []
    for i, size in enumerate((1.0, 3.0, 2.0, 0.5)):
        me = bpy.data.meshes.new(f"Sq{i}")
        me.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
        ob = bpy.data.objects.new(f"Sq{i}", me)
        ob.scale = (size, size, size)
        objects.append(ob)
    bpy.context.scene.collection.objects.link(objects[0])
    for ob in objects[1:]:
        bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.update()
    assert [ob.name for ob in largest(objects, 2)] == ["Sq1", "Sq2"]
    assert len(largest(objects, 8)) == 4


@pytest.mark.parametrize("shared_mesh", [False, True])
def test_object_info_is_each_objects_own(empty_scene, shared_mesh):
    """Object Info per object, for objects drawn once and for a mesh drawn
    twice (instanced): the exported attribute object_info holds each
    object's colour, alpha, pass index and Cycles' random number of its
    name (hash_uint2(hash_string(name), 0) / (2^32 - 1), matched against
    Cycles in test_converters_cycles[object_info])."""
    from lightcuts_addon.export.mesh import _hash_string, _hash_uint2
    from lightcuts_addon.export.scene import export_scene
    scene = empty_scene
    mat, nt, bsdf = _material("Info")
    info = nt.nodes.new('ShaderNodeObjectInfo')
    nt.links.new(info.outputs["Color"], bsdf.inputs["Color"])
    a, b = _two_planes(scene, mat, shared_mesh)
    b.location.x = 3.0
    a.color, a.pass_index = (0.9, 0.2, 0.1, 0.5), 4
    b.color, b.pass_index = (0.1, 0.7, 0.3, 0.8), 9
    _camera_and_sun(scene)
    lc = export_scene(bpy.context.evaluated_depsgraph_get()).scene
    rows = lc.corner_attributes["object_info"]                          # (T,3,6)
    names = [lc.object_names[i] for i in lc.tri_object]
    for ob in (a, b):
        mine = np.array([n == ob.name for n in names])
        want = list(ob.color) + [ob.pass_index, _hash_uint2(_hash_string(ob.name), 0) / 0xFFFFFFFF]
        np.testing.assert_allclose(rows[mine].reshape(-1, 6), np.broadcast_to(np.float32(want), (6, 6)), atol=1e-6)


def test_a_texture_read_twice_is_evaluated_once(addon):
    """A Noise Texture whose Fac and Color both feed the material: one
    tex_noise operation, both outputs read from it (as Cycles' one SVM
    node), and a Voronoi's Distance and Color likewise."""
    from lightcuts_addon.export.nodes import build_program
    mat, nt, bsdf = _material("NoiseTwice")
    noise = nt.nodes.new('ShaderNodeTexNoise')
    cells = nt.nodes.new('ShaderNodeTexVoronoi')
    mix = nt.nodes.new('ShaderNodeMix')
    mix.data_type = 'RGBA'
    nt.links.new(noise.outputs[0], mix.inputs[0])
    nt.links.new(noise.outputs["Color"], mix.inputs[6])
    nt.links.new(cells.outputs["Color"], mix.inputs[7])
    nt.links.new(cells.outputs["Distance"], bsdf.inputs["Roughness"])
    nt.links.new(mix.outputs[2], bsdf.inputs["Color"])
    from lightcuts_addon.export.nodes import TextureTable
    program = build_program(mat, TextureTable())[0]
    kinds = [op.kind for op in program.ops]
    assert kinds.count("tex_noise") == 1 and kinds.count("tex_voronoi") == 1, kinds


@pytest.mark.parametrize("kind", ['ShaderNodeTexNoise', 'ShaderNodeTexVoronoi', 'ShaderNodeTexChecker',
                                  'ShaderNodeTexBrick'])
def test_a_texture_nodes_own_texture_mapping_is_applied(addon, kind):
    """Cycles applies a texture node's own TexMapping (node.texture_mapping,
    which Blender 5.0 shows nowhere: set from Python or old files) to the
    Vector before the texture: one tex_mapping op, at the identity none.
    Its min / max clamping Cycles does not read (nor do we): named."""
    mat, nt, bsdf = _material(f"Mapped{kind}")
    tex = nt.nodes.new(kind)
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
    from lightcuts_addon.export.nodes import TextureTable, build_program
    kinds = [op.kind for op in build_program(mat, TextureTable())[0].ops]
    assert "tex_mapping" not in kinds and _convert(mat)[1] == []
    tex.texture_mapping.scale = (2.0, 1.0, 1.0)
    tex.texture_mapping.mapping_y = 'Z'
    ops = [op for op in build_program(mat, TextureTable())[0].ops if op.kind == "tex_mapping"]
    assert len(ops) == 1, [op.kind for op in build_program(mat, TextureTable())[0].ops]
    # POINT (Blender's default type): x' = 2 x, y' = z, z' = z
    want = [[2, 0, 0, 0], [0, 0, 1, 0], [0, 0, 1, 0]]
    np.testing.assert_allclose(np.reshape(ops[0].params["matrix"], (3, 4)), want, atol=1e-7)
    assert not [w for w in _convert(mat)[1] if "texture mapping" in w]
    tex.texture_mapping.use_min = True
    warnings = _convert(mat)[1]
    assert any(tex.name in w and "use_min" in w and f"'{mat.name}'" in w for w in warnings), warnings


def test_light_path_is_evaluated_and_its_inexact_outputs_are_named(addon):
    """Light Path (lightcuts_core/path_state.py): the ray-kind outputs are
    evaluated with no warning; Ray Length, the depth outputs and Is Singular
    Ray, not Cycles' in every place the engine evaluates a material, are
    named with material, node and output; a camera-only emitter (Mix by Is Camera Ray of
    Transparent and Emission) casts no light (its emission under
    PATH_RAY_EMISSION is the Transparent's) while camera rays see it."""
    from lightcuts_addon.export.materials import MaterialTable
    mat = bpy.data.materials.new("CameraOnlyEmitter")
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != 'ShaderNodeOutputMaterial':
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    mix, path = nt.nodes.new('ShaderNodeMixShader'), nt.nodes.new('ShaderNodeLightPath')
    emission = nt.nodes.new('ShaderNodeEmission')
    emission.inputs["Strength"].default_value = 5.0
    nt.links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
    nt.links.new(nt.nodes.new('ShaderNodeBsdfTransparent').outputs[0], mix.inputs[1])
    nt.links.new(emission.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    table = MaterialTable()
    index = table.index(mat)
    info = table.infos[index]
    assert not [w for w in table.warnings if "Light Path" in w], table.warnings
    assert np.allclose(info.emission, 5.0) and info.alpha == 1.0        # what camera rays see
    assert np.allclose(table.emission()[index], 0.0)                    # the light it casts
    assert table.light_path_warnings(True) and not table.light_path_warnings(False)
    for output in ("Ray Length", "Ray Depth", "Diffuse Depth", "Glossy Depth", "Transparent Depth",
                   "Transmission Depth", "Is Singular Ray"):
        mat2, nt2, bsdf = _material(f"Reads{output.replace(' ', '')}")
        node = nt2.nodes.new('ShaderNodeLightPath')
        nt2.links.new(node.outputs[output], bsdf.inputs["Color"])
        _, warnings = _convert(mat2)
        assert any(f"'{mat2.name}'" in w and f"Light Path '{node.name}'" in w and f"'{output}'" in w
                   for w in warnings), warnings


def test_shader_to_rgb_is_named_and_takes_the_inputs_own_value(addon):
    """Shader to RGB is EEVEE-only: Cycles 5.0.1 drops its links (measured:
    the converter scene ``shader_to_rgb``), so the input it feeds keeps its
    own value; named with material and node, and not baked (a Cycles bake
    of it would give the bake emission's white)."""
    mat, nt, bsdf = _material("Toon")
    bsdf.inputs["Color"].default_value = (0.2, 0.5, 0.7, 1.0)
    emission = nt.nodes.new('ShaderNodeEmission')
    to_rgb = nt.nodes.new('ShaderNodeShaderToRGB')
    nt.links.new(emission.outputs[0], to_rgb.inputs[0])
    nt.links.new(to_rgb.outputs["Color"], bsdf.inputs["Color"])
    info, warnings = _convert(mat)
    assert any(f"'{mat.name}'" in w and to_rgb.name in w and "EEVEE-only" in w for w in warnings), warnings
    from lightcuts_addon.export.nodes import TextureTable, bake_sources, build_program
    program = build_program(mat, TextureTable())[0]
    diffuse = [op for op in program.ops if op.kind == "bsdf_diffuse"]
    assert len(diffuse) == 1 and np.allclose(diffuse[0].args[0], [0.2, 0.5, 0.7])
    assert bake_sources(mat) == []


@pytest.mark.parametrize("kind", ['ShaderNodeTexImage', 'ShaderNodeTexEnvironment'])
@pytest.mark.parametrize("interpolation, named", [('Cubic', True), ('Smart', True), ('Closest', False),
                                                  ('Linear', False)])
def test_image_interpolation_other_than_linear_or_closest_is_named(addon, kind, interpolation, named):
    """Image and Environment Textures render Linear or Closest; Cubic and
    Smart are rendered as Linear and named with the node."""
    mat, nt, bsdf = _material(f"Interp{kind}{interpolation}")
    tex = nt.nodes.new(kind)
    tex.image = bpy.data.images.new(f"px{kind}{interpolation}", 4, 4)
    tex.interpolation = interpolation
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
    warnings = _convert(mat)[1]
    hit = [w for w in warnings if f"interpolation '{interpolation}' of {tex.name}" in w]
    assert bool(hit) == named, warnings
