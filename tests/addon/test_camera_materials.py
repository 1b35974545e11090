"""Camera conversion (sensor fit, shift, ortho) against Blender's own view
frame, and the material mapping onto diffuse + normalised Phong."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from blender_scenes import add_camera, diffuse_material


def core_corner_rays(scene, cam_ob):
    from lightcuts_addon.export.camera import export_camera, render_resolution
    from lightcuts_core.camera import generate_rays
    from lightcuts_core.scene import Scene
    w, h = render_resolution(scene)
    fields, _ = export_camera(scene, w, h)
    lc = Scene(tri_vertices=np.zeros((1, 3, 3), np.float32), tri_normals=np.zeros((1, 3, 3), np.float32),
               tri_material=np.zeros(1, np.int32), mat_diffuse=np.zeros((1, 3), np.float32),
               mat_specular=np.zeros((1, 3), np.float32), mat_exponent=np.zeros(1, np.float32),
               **fields)
    px = np.array([0.0, w, w, 0.0])
    py = np.array([0.0, 0.0, h, h])
    return generate_rays(lc, px, py)


CASES = [
    dict(res=(64, 36), sensor_fit='AUTO'),
    dict(res=(36, 64), sensor_fit='AUTO'),
    dict(res=(36, 64), sensor_fit='HORIZONTAL'),
    dict(res=(64, 36), sensor_fit='VERTICAL', sensor_height=20.0),
    dict(res=(64, 36), sensor_fit='AUTO', shift_x=0.2, shift_y=-0.1, lens=35.0),
    dict(res=(36, 64), sensor_fit='HORIZONTAL', shift_x=0.1, shift_y=0.15),
]


@pytest.mark.parametrize("case", CASES + [dict(c, type='ORTHO', ortho_scale=4.0) for c in CASES[:4]])
def test_camera_matches_blender_view_frame(empty_scene, case):
    pytest.importorskip("lightcuts_core.camera")
    scene = empty_scene
    case = dict(case)
    scene.render.resolution_x, scene.render.resolution_y = case.pop("res")
    cam_ob = add_camera(scene, location=(1.0, -3.0, 2.0), rotation=(1.2, 0.1, 0.3), **case)
    cam_ob.scale = (2.0, 2.0, 2.0)  # scale must not change the view
    bpy.context.view_layer.update()
    origin, direction = core_corner_rays(scene, cam_ob)
    frame = cam_ob.data.view_frame(scene=scene)  # camera space, includes shift and fit
    rot = np.array(cam_ob.matrix_world.to_3x3().normalized())
    eye = np.array(cam_ob.matrix_world.translation)
    for corner in frame:
        c = np.array(corner)
        if cam_ob.data.type == 'PERSP':
            want = rot @ c
            want /= np.linalg.norm(want)
            err = np.min(np.linalg.norm(direction - want, axis=1))
        else:
            want = eye + rot @ np.array([c[0], c[1], 0.0])
            err = np.min(np.linalg.norm(origin - want, axis=1))
            np.testing.assert_allclose(direction[0], -rot[:, 2], atol=1e-6)
        assert err < 1e-5, (corner, direction, origin)


def test_no_camera_message(empty_scene):
    from lightcuts_addon.export import ExportError
    from lightcuts_addon.export.camera import export_camera
    with pytest.raises(ExportError, match="No camera"):
        export_camera(empty_scene, 48, 36)


def test_resolution_percentage(empty_scene):
    from lightcuts_addon.export.camera import render_resolution
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 1921, 1081
    empty_scene.render.resolution_percentage = 50
    assert render_resolution(empty_scene) == (960, 540)


# -- materials ------------------------------------------------------------------

def principled(name, **inputs):
    mat = bpy.data.materials.new(name)
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == 'ShaderNodeBsdfPrincipled')
    for key, value in inputs.items():
        node.inputs[key].default_value = value
    return mat, node


def test_principled_dielectric_mapping(addon):
    from lightcuts_addon.export.materials import convert_material
    mat, _ = principled("Plastic", **{"Base Color": (0.5, 0.2, 0.1, 1.0), "Roughness": 0.5,
                                      "Metallic": 0.0, "IOR": 1.5})
    info, warnings = convert_material(mat)
    assert warnings == []
    # the diffuse base under the dielectric layer: 1 - A(mu), A its
    # directional albedo as Cycles layers it (head-on: near F0 = 0.04 at
    # roughness 0.5): E(mu) W mix(F0, 1, s(mu))
    from lightcuts_core import microfacet as mf
    r, m, eta = np.array([0.5]), np.array([1.0]), np.array([1.5])
    fss = 0.04 + 0.96 * (mf.dielectric_fss(eta) - 0.04) / 0.96
    w = float(mf.multiscatter_weight(r, m, fss[:, None])[0, 0])
    e = float(mf.albedo_e(r, m)[0]) * w * (0.04 + 0.96 * float(mf.remap_s(r, m, eta)[0]))
    assert 0.03 < e < 0.05
    np.testing.assert_allclose(info.diffuse, np.array([0.5, 0.2, 0.1]) * (1 - e), rtol=1e-5)
    np.testing.assert_allclose(info.specular, [0.04 * w] * 3, rtol=1e-4)  # the Phong stand-in F(1) W
    alpha = 0.25
    assert info.exponent == pytest.approx(2 / alpha ** 2 - 2, rel=1e-5)
    assert info.program is not None   # rendered per point as a GGX lobe


def test_principled_metal_mapping(addon):
    from lightcuts_addon.export.materials import convert_material
    mat, _ = principled("Gold", **{"Base Color": (1.0, 0.8, 0.3, 1.0), "Roughness": 0.0,
                                   "Metallic": 1.0})
    info, _ = convert_material(mat)
    np.testing.assert_allclose(info.diffuse, 0, atol=1e-7)
    np.testing.assert_allclose(info.specular, [1.0, 0.8, 0.3], rtol=1e-4)
    assert info.exponent == 10000


def test_diffuse_bsdf_and_image_texture_average(addon):
    from lightcuts_addon.export.materials import convert_material
    mat = diffuse_material("Matte", (0.3, 0.6, 0.9))
    info, warnings = convert_material(mat)
    assert warnings == []
    np.testing.assert_allclose(info.diffuse, [0.3, 0.6, 0.9], rtol=1e-6)
    np.testing.assert_allclose(info.specular, 0)

    image = bpy.data.images.new("Checker", 4, 4, float_buffer=True)
    px = np.zeros((4, 4, 4), np.float32)
    px[..., 3] = 1
    px[::2, :, 0] = 1.0  # half the rows red
    px[:, :, 2] = 0.5
    image.pixels.foreach_set(px.ravel())
    mat2, node = principled("Textured", **{"Metallic": 0.0})
    tex = mat2.node_tree.nodes.new('ShaderNodeTexImage')
    tex.image = image
    mat2.node_tree.links.new(tex.outputs["Color"], node.inputs["Base Color"])
    info2, warnings2 = convert_material(mat2)
    assert warnings2 == []
    # the mean over the image, under the dielectric layer (one factor for all channels)
    np.testing.assert_allclose(info2.diffuse / info2.diffuse[0] * 0.5, [0.5, 0.0, 0.5], rtol=1e-4, atol=1e-7)
    assert 0.45 < info2.diffuse[0] < 0.5


def test_emission_is_recorded(addon):
    from lightcuts_addon.export.materials import convert_material
    mat, _ = principled("Glow", **{"Emission Color": (1.0, 0.5, 0.25, 1.0), "Emission Strength": 4.0})
    info, warnings = convert_material(mat)
    np.testing.assert_allclose(info.emission, [4.0, 2.0, 1.0])
    assert warnings == []


def test_textured_roughness_warns(addon):
    """A roughness from a texture the core does not evaluate (an IES
    Texture without a profile) is named; one from a Noise Texture is
    evaluated per hit (no warning)."""
    from lightcuts_addon.export.materials import convert_material
    mat, node = principled("Rough")
    ies = mat.node_tree.nodes.new('ShaderNodeTexIES')
    mat.node_tree.links.new(ies.outputs["Fac"], node.inputs["Roughness"])
    info, warnings = convert_material(mat)
    assert any("'Rough'" in w and "Roughness" in w for w in warnings), warnings
    mat, node = principled("NoisyRough")
    noise = mat.node_tree.nodes.new('ShaderNodeTexNoise')
    mat.node_tree.links.new(noise.outputs["Fac"], node.inputs["Roughness"])
    assert convert_material(mat)[1] == []


def test_transparent_alpha_warns_and_renders_opaque(addon):
    """conference.blend's glass has Alpha 0.1: exported opaque, with a
    warning naming the material."""
    from lightcuts_addon.export.materials import convert_material
    mat, _ = principled("Glass", **{"Alpha": 0.1, "Base Color": (0.5, 0.5, 0.5, 1.0)})
    from lightcuts_core import surface
    info, warnings = convert_material(mat)
    assert info.alpha == pytest.approx(0.1)
    if "alpha" not in surface.RENDERED_TERMS:
        assert any("'Glass'" in w and "Alpha" in w and "opaque" in w for w in warnings), warnings
    assert info.diffuse.max() > 0
    opaque, _ = principled("Opaque", **{"Alpha": 1.0})
    assert convert_material(opaque)[1] == []
