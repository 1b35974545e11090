"""Emissive surfaces become oriented lights: an emissive quad lights the
floor as an area light of the same radiance does."""

import math

import bpy
import numpy as np
import pytest

from blender_scenes import add_camera, diffuse_material, grid_mesh, link, render_lightcuts

pytest.importorskip("lightcuts_core.render")


def floor_and_camera(scene):
    floor = link(bpy.data.objects.new("Floor", grid_mesh("Floor", 1, 1, size=6.0)), scene)
    floor.data.materials.append(diffuse_material("FloorMat", (0.8, 0.8, 0.8)))
    add_camera(scene, location=(0, -6, 1.0), rotation=(math.radians(70), 0, 0))
    return floor


def test_emissive_quad_matches_area_light(empty_scene):
    scene = empty_scene
    scene.lightcuts.error = 0.002
    scene.lightcuts.emission_budget = 256
    scene.lightcuts.light_budget = 256
    floor_and_camera(scene)
    strength, size, height = 5.0, 1.0, 2.0
    quad = link(bpy.data.objects.new("Panel", grid_mesh("Panel", 1, 1, size=size / 2)), scene)
    quad.location = (0, 0, height)
    mat = bpy.data.materials.new("Glow")
    nodes = mat.node_tree.nodes
    out = next(n for n in nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    emit = nodes.new('ShaderNodeEmission')
    emit.inputs["Strength"].default_value = strength
    mat.node_tree.links.new(emit.outputs[0], out.inputs["Surface"])
    quad.data.materials.append(mat)

    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    lc = record["scene"]
    assert lc.n_oriented == 2 * 256
    # each side carries L A in total
    np.testing.assert_allclose(lc.oriented_intensity.sum(0), 2 * strength * size * size, rtol=1e-5)
    emissive = record["result"].radiance.copy()
    glow = [m for level, m in record["reports"] if level == 'WARNING' and "'Glow'" in m]
    # what it says is true: the light cast carries the mean emission; the
    # surface itself is drawn (specular paths see emitters since session 7)
    assert len(glow) == 1 and "mean emission" in glow[0] and "not drawn" not in glow[0]

    # the same as a one-sided area light facing down, of power L pi A
    bpy.data.objects.remove(quad)
    light = bpy.data.lights.new("Area", 'AREA')
    light.shape = 'SQUARE'
    light.size = size
    light.energy = strength * math.pi * size * size
    ob = link(bpy.data.objects.new("Area", light), scene)
    ob.location = (0, 0, height)  # emits down its -Z
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    area = record["result"].radiance
    lum = lambda img: img @ np.array([0.2126, 0.7152, 0.0722])
    seen = lum(area) > 0
    ratio = lum(emissive)[seen].mean() / lum(area)[seen].mean()
    assert ratio == pytest.approx(1.0, abs=0.02)


def test_no_emission_no_emitters(addon):
    from lightcuts_addon.export.emission import export_emission
    arrays, warnings = export_emission(np.zeros((2, 3, 3), np.float32), np.zeros(2, np.int32),
                                       np.zeros((1, 3), np.float32), ("Default",), 16)
    assert arrays["oriented_position"].shape == (0, 3) and warnings == []
