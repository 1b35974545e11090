"""Every Blender setting that is set and not honoured gets a warning naming
the object, light, material, collection or setting (addon/export/unsupported.py);
the plain scene gets none of them."""

import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import basic_scene, diffuse_material, link  # noqa: E402


def _warnings(scene):
    from lightcuts_addon.export.scene import export_scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return export_scene(depsgraph, scene.lightcuts).warnings


def _collection(scene, name, *objects):
    coll = bpy.data.collections.new(name)
    scene.collection.children.link(coll)
    for ob in objects:
        coll.objects.link(ob)
    return coll


def _set_catcher_motion(scene):
    bpy.data.objects["Box"].is_shadow_catcher = True
    scene.render.use_motion_blur = True
    return ("Box", "Shadow Catcher", "motion blur")


def _set_catcher_indirect(scene):
    bpy.data.objects["Box"].is_shadow_catcher = True
    scene.lightcuts.use_indirect = True
    return ("Box", "Shadow Catcher", "Indirect Light")


def _set_linking_indirect(scene):
    # (light linking's receivers are honoured by the VPLs too; shadow linking is not)
    coll = _collection(scene, "Blockers")
    bpy.data.objects["Light"].light_linking.blocker_collection = coll
    scene.lightcuts.use_indirect = True
    return ("Light", "shadow linking", "direct light")


def _set_light_no_shadow_indirect(scene):
    # (honoured for direct light; with indirect light on, named)
    bpy.data.objects["Light"].data.use_shadow = False
    scene.lightcuts.use_indirect = True
    return ("Light", "Cast Shadow", "particles")


def _set_volume_visibility(scene):
    bpy.data.objects["Box"].visible_volume_scatter = False
    return ("Box", "Volume Scatter")


def _principled(scene, name, key, value):
    mat = bpy.data.materials.new(name)       # (a Principled BSDF at its defaults)
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs[key].default_value = value
    bpy.data.objects["Box"].data.materials.append(mat)
    return (f"Material '{name}'", f"'{key}'", bsdf.name, "not supported")


def _set_principled_anisotropic(scene):
    return _principled(scene, "Brushed", "Anisotropic", 0.6)


def _set_principled_diffuse_roughness(scene):
    return _principled(scene, "Clay", "Diffuse Roughness", 0.5)


def _set_diffuse_visibility_indirect(scene):
    scene.lightcuts.use_indirect = True
    bpy.data.objects["Box"].visible_diffuse = False
    return ("Box", "Diffuse")


def _set_object_light_group(scene):
    # (the light an emissive object casts goes to its group; its surface seen does not)
    bpy.data.objects["Box"].lightgroup = "Key"
    return ("Box", "light group", "Key", "Emission pass")


def _set_rolling_shutter(scene):
    scene.render.use_motion_blur = True
    scene.cycles.rolling_shutter_type = "TOP"
    return ("Rolling Shutter",)


def _set_dof_ratio(scene):
    cam = scene.camera.data
    cam.dof.use_dof = True
    cam.dof.aperture_ratio = 2.0
    return ("Camera", "aperture ratio")


def _set_volume_material(scene):
    mat = diffuse_material("Smoke")
    nodes = mat.node_tree.nodes
    volume = nodes.new("ShaderNodeVolumePrincipled")
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    mat.node_tree.links.new(volume.outputs[0], out.inputs["Volume"])
    bpy.data.objects["Box"].data.materials.append(mat)
    return ("Smoke", "Volume")


def _set_world_volume(scene):
    world = bpy.data.worlds.new("Foggy")
    scene.world = world
    tree = world.node_tree
    out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld")
    volume = tree.nodes.new("ShaderNodeVolumeScatter")
    tree.links.new(volume.outputs[0], out.inputs["Volume"])
    return ("Foggy", "Volume")


def _set_displacement(scene):
    mat = diffuse_material("Bumpy")
    nodes = mat.node_tree.nodes
    disp = nodes.new("ShaderNodeDisplacement")
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    mat.node_tree.links.new(disp.outputs[0], out.inputs["Displacement"])
    bpy.data.objects["Floor"].data.materials.append(mat)
    return ("Bumpy", "Displacement")


def _set_hair(scene):
    floor = bpy.data.objects["Floor"]
    floor.modifiers.new("Fur", 'PARTICLE_SYSTEM')
    psys = floor.particle_systems[0]
    psys.settings.type = 'HAIR'
    psys.settings.count = 10
    return ("Floor", "hair", psys.name)


def _set_volume_object(scene):
    vol = link(bpy.data.objects.new("Cloud", bpy.data.volumes.new("Cloud")), scene)
    vol.location = (0, 0, 2)
    return ("Cloud", "VOLUME")


def _set_pass_vector(scene):
    bpy.context.view_layer.use_pass_vector = True
    return ("Vector", "pass")


KINDS = {f.__name__[5:]: f for f in (
    _set_catcher_motion, _set_catcher_indirect, _set_linking_indirect, _set_light_no_shadow_indirect, _set_volume_visibility,
    _set_principled_anisotropic, _set_principled_diffuse_roughness,
    _set_diffuse_visibility_indirect, _set_object_light_group, _set_rolling_shutter,
    _set_dof_ratio, _set_volume_material, _set_world_volume,
    _set_displacement, _set_hair, _set_volume_object, _set_pass_vector)}


def test_plain_scene_has_no_warnings(empty_scene):
    basic_scene(empty_scene)
    assert _warnings(empty_scene) == []


def test_honoured_settings_give_no_warning(empty_scene):
    """Ray Visibility Camera / Shadow of objects, Shadow of lights, light
    and shadow linking of lights are honoured (lightcuts_core.lightsets);
    a light's Camera and Transmission (its shape drawn for the rays that
    see it: lightcuts_core.light_shapes); a Principled BSDF at its defaults."""
    basic_scene(empty_scene)
    box, light = bpy.data.objects["Box"], bpy.data.objects["Light"]
    box.visible_camera = False
    box.visible_shadow = False
    box.visible_glossy = False                   # (reflections / refractions pass through it)
    bpy.data.objects["Floor"].visible_transmission = False
    light.visible_shadow = False
    light.visible_diffuse = False
    light.visible_glossy = False
    light.data.shadow_soft_size = 0.2
    light.data.use_soft_falloff = False      # (its near field: named by the light export)
    light.visible_camera = True
    light.visible_transmission = False
    bpy.data.objects["Box"].data.materials.append(bpy.data.materials.new("Plain"))
    light.light_linking.receiver_collection = _collection(empty_scene, "Receivers", box)
    light.light_linking.blocker_collection = _collection(empty_scene, "Blockers")
    bpy.ops.scene.view_layer_add_lightgroup(name="Key")
    light.lightgroup = "Key"
    bpy.data.objects["Floor"].is_holdout = True
    if empty_scene.world is not None:
        empty_scene.world.lightgroup = "Key"    # (the world's light and background: honoured)
    box.light_linking.receiver_collection = _collection(empty_scene, "BoxReceivers")
    _collection(empty_scene, "Masked", box)
    bpy.context.view_layer.layer_collection.children["Masked"].holdout = True
    bpy.context.view_layer.layer_collection.children["Masked"].indirect_only = True   # (camera rays: linking.py)
    box.is_shadow_catcher = True                 # (lightcuts_core.shadow_catcher) and its pass
    bpy.context.view_layer.cycles.use_pass_shadow_catcher = True
    assert _warnings(empty_scene) == []


def test_tinted_smooth_glass_gives_no_warning(empty_scene):
    """A smooth Principled glass of Specular Tint (1, 0.3, 0): both lobes'
    generalized Schlick Fresnel tinted as Cycles tints it (lightcuts_core/
    surface.py; tinted_glass_pane in test_specular_cycles), nothing named."""
    basic_scene(empty_scene)
    mat = bpy.data.materials.new("TintedGlass")
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Transmission Weight"].default_value = 1.0
    bsdf.inputs["Roughness"].default_value = 0.0
    bsdf.inputs["Specular Tint"].default_value = (1.0, 0.3, 0.0, 1.0)
    bpy.data.objects["Box"].data.materials.append(mat)
    assert [w for w in _warnings(empty_scene) if "TintedGlass" in w] == []


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_unhonoured_setting_is_named(empty_scene, kind):
    basic_scene(empty_scene)
    before = set(_warnings(empty_scene))
    words = KINDS[kind](empty_scene)
    new = [w for w in _warnings(empty_scene) if w not in before]
    hits = [w for w in new if all(word in w for word in words)]
    assert len(hits) == 1, (kind, words, new)


def test_render_still_runs_with_warnings_in_the_report(empty_scene):
    from blender_scenes import render_lightcuts
    basic_scene(empty_scene)
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 16, 12
    bpy.data.objects["Box"].is_shadow_catcher = True
    empty_scene.render.use_motion_blur = True
    empty_scene.cycles.rolling_shutter_type = "TOP"
    empty_scene.lightcuts.motion_steps = 2
    record = render_lightcuts(empty_scene)
    assert record["error"] is None
    messages = [m for level, m in record["reports"] if level == 'WARNING']
    assert any("Box" in m and "Shadow Catcher" in m for m in messages), messages
    assert any("Rolling Shutter" in m for m in messages), messages
    assert record["stats"].motion_steps == 2


def test_light_groups_with_indirect_light_are_honoured(empty_scene):
    """View-layer light groups with Indirect Light on: no warning (each VPL
    is in its light's group, lightcuts_core.lightsets.vpl_groups), and the
    render's group passes add up to the light at the shading points, the
    indirect light included."""
    from blender_scenes import render_lightcuts
    import numpy as np
    basic_scene(empty_scene)
    bpy.ops.scene.view_layer_add_lightgroup(name="Key")
    bpy.data.objects["Light"].lightgroup = "Key"
    empty_scene.lightcuts.use_indirect = True
    assert not [w for w in _warnings(empty_scene) if "light group" in w]
    # (the VPLs follow a light's receivers and Ray Visibility > Diffuse / Glossy too)
    bpy.data.objects["Light"].light_linking.receiver_collection = _collection(empty_scene, "Receivers",
                                                                              bpy.data.objects["Box"])
    bpy.data.objects["Light"].visible_diffuse = False
    bpy.data.objects["Light"].visible_glossy = False
    assert _warnings(empty_scene) == []
    bpy.data.objects["Light"].visible_diffuse = True
    bpy.data.objects["Light"].light_linking.receiver_collection = None
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 24, 18
    record = render_lightcuts(empty_scene)
    assert record["error"] is None, record["reports"]
    res = record["result"]
    assert res.indirect is not None and res.indirect.max() > 0
    lit = res.radiance - res.emission
    np.testing.assert_allclose(res.light_groups.sum(2), lit, rtol=1e-5, atol=1e-6 * lit.max())
