"""Bad scenes give a clear message in the report and no traceback."""

import bpy
import pytest

from blender_scenes import add_camera, add_point_light, basic_scene, box_mesh, link, render_lightcuts


def render_error(capfd):
    record, message = render_lightcuts(expect_error=True)
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err
    return record, message


def export_error(scene):
    """The add-on's own message (Blender refuses camera-less renders itself)."""
    from lightcuts_addon.export import ExportError
    from lightcuts_addon.export.scene import export_scene
    with pytest.raises(ExportError) as info:
        export_scene(bpy.context.evaluated_depsgraph_get())
    return str(info.value)


def test_empty_scene(empty_scene, capfd):
    _, message = render_error(capfd)
    assert message is not None and "no camera" in message.lower()
    assert "Empty scene" in export_error(empty_scene)


def test_no_camera(empty_scene, capfd):
    link(bpy.data.objects.new("Box", box_mesh("Box")), empty_scene)
    add_point_light(empty_scene)
    _, message = render_error(capfd)
    assert "no camera" in message.lower()
    assert "No camera" in export_error(empty_scene)


def test_no_lights(empty_scene, capfd):
    link(bpy.data.objects.new("Box", box_mesh("Box")), empty_scene)
    add_camera(empty_scene)
    _, message = render_error(capfd)
    assert "No lights" in message


@pytest.mark.parametrize("energy", [0.0, -50.0])
def test_light_without_power(empty_scene, capfd, energy):
    link(bpy.data.objects.new("Box", box_mesh("Box")), empty_scene)
    add_camera(empty_scene)
    add_point_light(empty_scene, energy=energy, name="Dead")
    record, message = render_error(capfd)
    assert "No lights" in message
    assert any("'Dead'" in m for level, m in record["reports"] if level == 'WARNING'), record["reports"]


def test_zero_power_light_beside_a_good_one_is_a_warning(empty_scene, capfd):
    basic_scene(empty_scene)
    add_point_light(empty_scene, energy=0.0, name="Dead")
    record, message = render_error(capfd)
    assert message is None and record["error"] is None
    assert any("'Dead'" in m for level, m in record["reports"] if level == 'WARNING')


def test_unsupported_object_types_only(empty_scene, capfd):
    scene = empty_scene
    link(bpy.data.objects.new("Empty", None), scene)
    arm = bpy.data.armatures.new("Arm")
    link(bpy.data.objects.new("Armature", arm), scene)
    add_camera(scene)
    add_point_light(scene)
    _, message = render_error(capfd)
    assert "Nothing to render" in message
    assert "armature" in message and "empty" in message


def test_unsupported_geometry_type_is_a_warning(empty_scene, capfd):
    scene = empty_scene
    basic_scene(scene)
    vol = bpy.data.volumes.new("Smoke")
    link(bpy.data.objects.new("Smoke", vol), scene)
    record, message = render_error(capfd)
    assert message is None
    warnings = [m for level, m in record["reports"] if level == 'WARNING']
    assert any("'Smoke'" in m and "VOLUME" in m for m in warnings), warnings


def test_camera_only(empty_scene, capfd):
    add_camera(empty_scene)
    _, message = render_error(capfd)
    assert "Nothing to render" in message


def test_unsupported_material_is_a_warning_naming_it(empty_scene, capfd):
    scene = empty_scene
    _, box = basic_scene(scene)
    mat = bpy.data.materials.new("Velvet")
    nodes = mat.node_tree.nodes
    out = next(n for n in nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    sheen = nodes.new('ShaderNodeBsdfSheen')
    mat.node_tree.links.new(sheen.outputs[0], out.inputs["Surface"])
    box.data.materials.append(mat)
    record, message = render_error(capfd)
    assert message is None
    warnings = [m for level, m in record["reports"] if level == 'WARNING']
    assert any("'Velvet'" in m and "not supported" in m for m in warnings), warnings
    lc = record["scene"]
    i = list(lc.mat_names).index("Velvet")
    assert lc.mat_diffuse[i].tolist() == pytest.approx([0.8, 0.8, 0.8])


def test_nan_camera(empty_scene, capfd):
    basic_scene(empty_scene)
    empty_scene.camera.location = (float("nan"), 0, 0)
    _, message = render_error(capfd)
    assert "Camera" in message and "NaN" in message


def test_indirect_light_without_any_vpl_is_a_warning(empty_scene, capfd):
    """A spot light aimed at the empty sky: no particle hits a surface, the
    render has direct light only and the report says why."""
    import math
    link(bpy.data.objects.new("Box", box_mesh("Box")), empty_scene)
    add_camera(empty_scene)
    spot = bpy.data.lights.new("Up", 'SPOT')
    spot.energy = 100.0
    spot.spot_size = math.radians(20)
    spot.shadow_soft_size = 0.0
    ob = link(bpy.data.objects.new("Up", spot), empty_scene)
    ob.location = (0, 0, 3)
    ob.rotation_euler = (math.pi, 0, 0)  # the spot points along its local -Z: now +Z, away from the box
    empty_scene.lightcuts.use_indirect = True
    record, message = render_error(capfd)
    assert message is None and record["error"] is None
    assert record["stats"].vpls == 0
    assert any("no VPLs" in m for level, m in record["reports"] if level == 'WARNING'), record["reports"]


@pytest.mark.parametrize("location", [(float("nan"), 0, 0), (1e30, 0, 0)])
def test_bad_light_location_named_by_its_object(empty_scene, capfd, location):
    """A NaN location (before: the core's 'oriented_position (2023, 0)') or
    one beyond what float32 renders (before: a silently wrong image): the
    light is skipped with a warning that names it, the others render."""
    basic_scene(empty_scene)
    bad = add_point_light(empty_scene, name="Broken")
    bad.location = location
    record, message = render_error(capfd)
    assert message is None and record["error"] is None
    warnings = [m for level, m in record["reports"] if level == 'WARNING']
    assert any("'Broken'" in m and "skipped" in m for m in warnings), warnings
    assert record["scene"].n_lights == 1
