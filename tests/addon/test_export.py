"""Export: instances, modifiers, hidden objects, multi-material meshes,
negative scale, curves/text/metaballs give the triangle counts and bounds
Blender reports."""

import math

import bpy
import numpy as np
import pytest

from blender_scenes import (add_camera, add_point_light, blender_reference, box_mesh,
                            diffuse_material, grid_mesh, link, render_lightcuts)


def exported(scene):
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    return record["scene"], record


def check_against_blender(scene, skip=lambda ob: False):
    lc, record = exported(scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    n, lo, hi, boxes = blender_reference(depsgraph, skip)
    assert lc.n_triangles == n
    got_lo, got_hi = lc.bounds()
    np.testing.assert_allclose(got_lo, lo, atol=1e-4)
    np.testing.assert_allclose(got_hi, hi, atol=1e-4)
    # inside the union of Blender's transformed bound boxes
    assert np.all(got_lo >= boxes.min(0) - 1e-4) and np.all(got_hi <= boxes.max(0) + 1e-4)
    # unit shading normals
    length = np.linalg.norm(lc.tri_normals, axis=2)
    np.testing.assert_allclose(length, 1.0, atol=1e-4)
    return lc, record


def test_plain_objects(empty_scene):
    scene = empty_scene
    floor = link(bpy.data.objects.new("Floor", grid_mesh("Floor", 3, 2, size=4.0)), scene)
    box = link(bpy.data.objects.new("Box", box_mesh("Box")), scene)
    box.location = (0.3, -0.2, 0.5)
    box.rotation_euler = (0.3, 0.5, 0.7)
    add_camera(scene)
    add_point_light(scene)
    lc, _ = check_against_blender(scene)
    assert lc.n_triangles == 3 * 2 * 2 + 12


def test_linked_duplicates_and_collection_instances(empty_scene):
    scene = empty_scene
    mesh = box_mesh("Shared")
    for i in range(3):  # linked duplicates
        ob = link(bpy.data.objects.new(f"Dup{i}", mesh), scene)
        ob.location = (i * 1.5, 0, 0)
    coll = bpy.data.collections.new("Src")
    src = bpy.data.objects.new("Src", box_mesh("SrcMesh", 0.25))
    coll.objects.link(src)  # not linked to the scene: only its instances render
    for i in range(4):
        empty = link(bpy.data.objects.new(f"Inst{i}", None), scene)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = coll
        empty.location = (0, 2 + i, 1)
        empty.rotation_euler = (0, 0, i * 0.4)
        empty.scale = (1 + i * 0.5,) * 3
    add_camera(scene)
    add_point_light(scene)
    lc, record = check_against_blender(scene)
    assert lc.n_triangles == 12 * 7
    assert record["export_stats"]["unique_meshes"] == 2
    assert record["export_stats"]["instances"] == 7


def test_geometry_nodes_instances(empty_scene):
    scene = empty_scene
    base = link(bpy.data.objects.new("Points", grid_mesh("Pts", 3, 3, size=2.0)), scene)
    tree = bpy.data.node_groups.new("Scatter", 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    nodes, links = tree.nodes, tree.links
    gin = nodes.new('NodeGroupInput')
    gout = nodes.new('NodeGroupOutput')
    cube = nodes.new('GeometryNodeMeshCube')
    cube.inputs["Size"].default_value = (0.2, 0.2, 0.2)
    iop = nodes.new('GeometryNodeInstanceOnPoints')
    links.new(gin.outputs[0], iop.inputs["Points"])
    links.new(cube.outputs[0], iop.inputs["Instance"])
    links.new(iop.outputs[0], gout.inputs[0])
    mod = base.modifiers.new("GN", 'NODES')
    mod.node_group = tree
    add_camera(scene)
    add_point_light(scene)
    lc, record = check_against_blender(scene)
    assert lc.n_triangles == 16 * 12  # 4x4 grid points, one cube each
    assert record["export_stats"]["unique_meshes"] == 1


def test_modifiers_subdivision_and_array(empty_scene):
    scene = empty_scene
    ob = link(bpy.data.objects.new("Arr", box_mesh("ArrMesh")), scene)
    arr = ob.modifiers.new("Array", 'ARRAY')
    arr.count = 3
    sub = ob.modifiers.new("Sub", 'SUBSURF')
    sub.levels = sub.render_levels = 2
    add_camera(scene)
    add_point_light(scene)
    lc, _ = check_against_blender(scene)
    # array merges nothing by default: 3 boxes of 6 faces, each face -> 16 quads
    assert lc.n_triangles == 3 * 6 * 16 * 2


def test_hidden_objects_are_skipped(empty_scene):
    scene = empty_scene
    visible = link(bpy.data.objects.new("Visible", box_mesh("V")), scene)
    hidden = link(bpy.data.objects.new("Hidden", box_mesh("H")), scene)
    hidden.location = (5, 0, 0)
    hidden.hide_render = True
    coll = bpy.data.collections.new("HiddenColl")
    scene.collection.children.link(coll)
    other = bpy.data.objects.new("InHidden", box_mesh("C"))
    coll.objects.link(other)
    other.location = (-5, 0, 0)
    coll.hide_render = True
    add_camera(scene)
    add_point_light(scene)
    lc, _ = check_against_blender(scene, skip=lambda ob: ob.name in ("Hidden", "InHidden"))
    assert lc.n_triangles == 12
    lo, hi = lc.bounds()
    np.testing.assert_allclose(hi, [0.5, 0.5, 0.5], atol=1e-6)


def test_multi_material_mesh(empty_scene):
    scene = empty_scene
    me = grid_mesh("Multi", 4, 1, size=1.0)
    red, green, blue = (diffuse_material(n, c) for n, c in
                        (("Red", (0.8, 0, 0)), ("Green", (0, 0.8, 0)), ("Blue", (0, 0, 0.8))))
    for m in (red, green, blue):
        me.materials.append(m)
    me.polygons.foreach_set("material_index", [0, 1, 2, 7])  # 7: clamped to the last slot
    me.update()
    ob = link(bpy.data.objects.new("Multi", me), scene)
    add_camera(scene)
    add_point_light(scene)
    lc, _ = check_against_blender(scene)
    names = list(lc.mat_names)
    per_tri = [names[i] for i in lc.tri_material]
    assert per_tri == ["Red"] * 2 + ["Green"] * 2 + ["Blue"] * 4
    np.testing.assert_allclose(lc.mat_diffuse[names.index("Green")], [0, 0.8, 0], atol=1e-6)
    # faces without a material use Blender's default surface: a Principled
    # BSDF at its defaults (base 0.8 under its dielectric layer), per point
    ob.data.materials.clear()
    lc2, _ = exported(scene)
    assert set(lc2.tri_material.tolist()) == {0}
    assert lc2.mat_program and lc2.mat_program[0]
    # (the constants: head-on, the base under a layer of albedo ~F0 = 0.04;
    # the GGX lobe's Phong stand-in F(1) W, node_programs.phong_fallback)
    assert np.all((lc2.mat_diffuse[0] > 0.8 * 0.95) & (lc2.mat_diffuse[0] < 0.8))
    np.testing.assert_allclose(lc2.mat_specular[0], 0.04, rtol=0.05)


def test_negative_scale_keeps_shading_normals(empty_scene):
    scene = empty_scene
    me = grid_mesh("Tilted", 1, 1, size=1.0)
    ob = link(bpy.data.objects.new("Mirrored", me), scene)
    ob.scale = (-1.0, 2.0, -1.5)
    ob.rotation_euler = (0.4, 0.0, 0.3)
    add_camera(scene)
    add_point_light(scene)
    lc, _ = check_against_blender(scene)
    # The plane's normal is local +Z; in world space it is R S^-1 z (the
    # inverse transpose), up to the sign the core faces to the viewer anyway.
    m = np.array(ob.matrix_world)[:3, :3]
    expected = np.linalg.inv(m).T @ np.array([0, 0, 1.0])
    expected /= np.linalg.norm(expected)
    n = lc.tri_normals.reshape(-1, 3)
    np.testing.assert_allclose(n, np.broadcast_to(expected, n.shape), atol=1e-5)


def test_curves_text_metaballs(empty_scene):
    scene = empty_scene
    curve = bpy.data.curves.new("Tube", 'CURVE')
    curve.dimensions = '3D'
    curve.bevel_depth = 0.1
    curve.render_resolution_u = curve.resolution_u
    spline = curve.splines.new('POLY')
    spline.points.add(2)
    for p, co in zip(spline.points, [(0, 0, 0, 1), (1, 0, 0, 1), (1, 1, 0, 1)]):
        p.co = co
    link(bpy.data.objects.new("Tube", curve), scene)
    text = bpy.data.curves.new("Text", 'FONT')
    text.body = "Lc"
    t_ob = link(bpy.data.objects.new("Text", text), scene)
    t_ob.location = (0, 0, 2)
    meta = bpy.data.metaballs.new("Meta")
    meta.elements.new()
    meta.render_resolution = meta.resolution  # the reference reads the viewport depsgraph
    m_ob = link(bpy.data.objects.new("Meta", meta), scene)
    m_ob.location = (-2, 0, 0)
    add_camera(scene)
    add_point_light(scene)
    lc, record = check_against_blender(scene)
    assert record["export_stats"]["types"].get("FONT") == 1
    assert lc.n_triangles > 100


def test_non_finite_matrix_is_skipped_with_warning(empty_scene):
    scene = empty_scene
    link(bpy.data.objects.new("Good", box_mesh("G")), scene)
    bad = link(bpy.data.objects.new("Broken", box_mesh("B")), scene)
    bad.location = (float("nan"), 0, 0)
    add_camera(scene)
    add_point_light(scene)
    lc, record = exported(scene)
    assert lc.n_triangles == 12
    warnings = [m for level, m in record["reports"] if level == 'WARNING']
    assert any("'Broken'" in m and "NaN" in m for m in warnings), warnings


def test_quad_tessellation_matches_blender(addon):
    """The numpy split of (folded) quads equals Blender's loop_triangles."""
    from lightcuts_addon.export.mesh import read_mesh
    bpy.ops.wm.read_factory_settings(use_empty=True)
    me = grid_mesh("Noisy", 30, 30, size=1.0)
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    co += np.random.default_rng(3).normal(0, 0.05, co.shape).astype(np.float32)
    me.vertices.foreach_set("co", co)
    me.update()
    local = read_mesh(me)
    loops = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", loops)
    pos = co.reshape(-1, 3)
    np.testing.assert_array_equal(local.vertices, pos[loops.reshape(-1, 3)])


def test_ngons_use_blender_tessellation(addon):
    from lightcuts_addon.export.mesh import read_mesh
    bpy.ops.wm.read_factory_settings(use_empty=True)
    me = bpy.data.meshes.new("Star")
    angles = np.arange(10) * 2 * math.pi / 10
    radius = np.where(np.arange(10) % 2 == 0, 1.0, 0.4)  # concave
    verts = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(10)], 1)
    me.from_pydata(verts.tolist(), [], [list(range(10))])
    me.update()
    local = read_mesh(me)
    assert local.n_triangles == 8
    area = 0.5 * np.linalg.norm(np.cross(local.vertices[:, 1] - local.vertices[:, 0],
                                         local.vertices[:, 2] - local.vertices[:, 0]), axis=1).sum()
    x, y = verts[:, 0], verts[:, 1]
    shoelace = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
    assert area == pytest.approx(shoelace, rel=1e-5)


def test_batch_of_unique_meshes_keeps_materials(empty_scene):
    """Several meshes drawn once (one export batch): quads, an n-gon, object-
    and data-linked materials; per-material triangle counts as Blender's."""
    scene = empty_scene
    red, green, blue, grey = (diffuse_material(n, c) for n, c in (
        ("Red", (0.8, 0, 0)), ("Green", (0, 0.8, 0)), ("Blue", (0, 0, 0.8)), ("Grey", (0.5,) * 3)))
    a = grid_mesh("A", 3, 2, size=1.0)
    a.materials.append(red)
    a.materials.append(green)
    a.polygons.foreach_set("material_index", [0, 1, 1, 0, 1, 1])
    a.update()
    link(bpy.data.objects.new("A", a), scene).location = (-3, 0, 0)
    star = bpy.data.meshes.new("Star")
    ang = np.arange(10) * 2 * math.pi / 10
    rad = np.where(np.arange(10) % 2 == 0, 1.0, 0.4)
    star.from_pydata(np.stack([rad * np.cos(ang), rad * np.sin(ang), np.zeros(10)], 1).tolist(), [],
                     [list(range(10))])
    star.materials.append(blue)
    link(bpy.data.objects.new("Star", star), scene).location = (3, 0, 0)
    c = link(bpy.data.objects.new("C", grid_mesh("C", 2, 2, quads=False)), scene)
    c.data.materials.append(blue)
    c.material_slots[0].link = 'OBJECT'
    c.material_slots[0].material = grey  # object-linked overrides the mesh's
    add_camera(scene)
    add_point_light(scene)
    lc, record = check_against_blender(scene)
    assert record["export_stats"]["unique_meshes"] == 3
    names = [lc.mat_names[i] for i in lc.tri_material]
    assert {n: names.count(n) for n in set(names)} == {"Red": 4, "Green": 8, "Blue": 8, "Grey": 8}


def test_an_instanced_lights_warning_is_given_once(empty_scene):
    """A square spot in a collection instanced 5 times: one warning naming
    the light, the first instance and how many more (not 5 copies)."""
    scene = empty_scene
    link(bpy.data.objects.new("Floor", grid_mesh("Floor", 2, 2, size=6.0)), scene)
    spot = bpy.data.lights.new("SquareSpot", 'SPOT')
    spot.use_square = True
    spot.energy = 100.0
    coll = bpy.data.collections.new("Lamps")
    lamp = bpy.data.objects.new("Lamp", spot)
    lamp.location = (0, 0, 2)
    coll.objects.link(lamp)
    for i in range(5):
        empty = link(bpy.data.objects.new(f"Street{i}", None), scene)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = coll
        empty.location = (i - 2.0, 0, 0)
    add_camera(scene)
    _, record = exported(scene)
    square = [m for _, m in record["reports"] if "square spot" in m]
    assert len(square) == 1, square
    assert "Light 'Lamp' (instanced by 'Street" in square[0] and "and 4 more" in square[0], square[0]
