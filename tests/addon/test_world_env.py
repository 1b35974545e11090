"""World lit by an Environment Texture (addon/export/world.py +
lightcuts_core.envmap) against Cycles.

Scenes: tests/data/env_scenes.py (the matched floor + boxes scene of
matched_scenes.py under an environment map built in code, packed).
- "constant": a constant map renders as Cycles' uniform world of the same
  colour (reference tests/data/cycles_world.exr of test_cycles_match.py).
- "bright": a dim sky and one bright blob, through a Mapping rotation;
  reference tests/data/env_bright.exr (tests/data/make_env_refs.py, once).
  Compared over the pixels that hit geometry, and the shadow of the tall
  box must fall on the side away from the blob; the background pixels
  (the map itself, seen by the escaping camera rays) separately.
Each comparison is made twice: the exported lights rendered exactly
(tests/data/check_units.py: every light, every shadow ray) and the scene
rendered by the engine through bpy.ops.render.render.
"""

import importlib
import math
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units
from blender_scenes import read_rgb
import env_scenes

LUM = np.array([0.2126, 0.7152, 0.0722])
BUDGET = 4096
# Lightcuts error threshold per kind. On a sky of ~4,000 directional lights the
# engine's global bias (sum of the difference / sum of Cycles) is a correlated,
# seed-dependent cut error, the same for the uniform sky of test_cycles_match.py
# and the constant map (measured over 4 export seeds x 2 render seeds, this
# scene): within +-1.4% at error 0.01 (constant map, seed 0: mean |rel err|
# 1.34%, bias +1.25%), within +-0.9% at 0.005 (seed 0: 0.81%, +0.73%). The
# exported lights rendered exactly: mean 0.16%, bias -0.07%.
ERROR = {"constant": 0.005, "bright": 0.01}
# exact render of the exported lights: the thresholds of test_cycles_match.py
EXACT_MEAN_REL_ERR, EXACT_BIAS = 0.015, 0.005
# the engine: "within 1.5%" on the mean relative error, the bias within the
# cut error above
ENGINE_MEAN_REL_ERR, ENGINE_BIAS = 0.015, 0.01
# bright map (~87% of its power in ~30 merged pixel lights; the reference's own
# per-pixel noise 0.15% rms): measured exact 0.48% / +0.05%, engine 0.69% / +0.25%
BRIGHT_MEAN_REL_ERR, BRIGHT_BIAS = 0.03, 0.01


def _reference(kind):
    name = "cycles_world.exr" if kind == "constant" else f"env_{kind}.exr"
    path = os.path.join(DATA, name)
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_env_refs.py {kind}")
    return read_rgb(path)


def _geometry_mask(scene):
    """(H, W) bool: the camera ray of the pixel centre hits a triangle."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
    tri, _ = check_units.scene_triangles(bpy.context.evaluated_depsgraph_get())
    o, d = check_units.camera_rays(scene)
    es = rtcs.EmbreeScene()
    TriangleMesh(es, np.ascontiguousarray(tri, np.float32))
    prim = np.asarray(es.run(o.astype(np.float32), d.astype(np.float32), output=1)["primID"])
    return (prim >= 0).reshape(scene.render.resolution_y, scene.render.resolution_x)


def _exact(kind, prepare=None):
    scene = env_scenes.build_env_scene(kind)
    if prepare is not None:
        prepare(scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    arrays, world_color, warnings = check_units.export_all(depsgraph, BUDGET, 0)
    tri, albedo = check_units.scene_triangles(depsgraph)
    o, d = check_units.camera_rays(scene)
    img = check_units.render_exact(tri, albedo, arrays, world_color, o, d,
                                   (scene.render.resolution_y, scene.render.resolution_x))
    return scene, img, warnings


def _engine(kind, addon, tmp_path):
    pytest.importorskip("lightcuts_core.render", reason="the core's render() has not landed yet")
    scene = env_scenes.build_env_scene(kind)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = BUDGET
    props.seed = 0
    props.error = ERROR[kind]
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_env_{kind}.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    return scene, read_rgb(scene.render.filepath)


def _compare(kind, scene, img, what, mask=None):
    ref = _reference(kind)
    if mask is not None:
        img, ref = img[mask][None], ref[mask][None]
    stats = check_units.compare(img, ref)
    print(f"{what} env {kind}: ratio {stats['ratio']:.4f}, mean |rel err| {100 * stats['mean_rel_err']:.3f}%, "
          f"bias {100 * stats['bias']:+.3f}%, p95 {100 * stats['p95_rel_err']:.2f}%, {stats['pixels']} px")
    assert stats["pixels"] > 1000
    return stats


def _floor_patch(scene, img, point, half=1):
    """Mean luminance of the (2 half + 1)^2 pixels around a world point."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    co = world_to_camera_view(scene, scene.camera, Vector(point))
    h, w = img.shape[:2]
    col, row = int(co.x * w), int((1.0 - co.y) * h)
    assert half <= col < w - half and half <= row < h - half, (point, col, row)
    return float((img[row - half:row + half + 1, col - half:col + half + 1] @ LUM).mean())


def _shadow_patches(scene, img):
    """(lit, shadowed): floor patches 0.8 m from the tall box towards and away
    from the blob's horizontal direction."""
    sun = env_scenes.sun_direction()
    h = np.array([sun[0], sun[1], 0.0])
    h /= np.linalg.norm(h)
    box = np.array(bpy.data.objects["BoxB"].location)
    box[2] = 0.0
    return _floor_patch(scene, img, box + 0.8 * h), _floor_patch(scene, img, box - 0.8 * h)


# --------------------------------------------------------------------------
# export
# --------------------------------------------------------------------------
def _world_nodes():
    tree = bpy.context.scene.world.node_tree
    bg = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground")
    return tree, bg, tree.nodes["EnvMap"]


def _export(budget=BUDGET):
    return check_units.world_mod.export_world(bpy.context.evaluated_depsgraph_get(), budget, 0)


def test_constant_environment_exports_as_a_uniform_sky():
    env_scenes.build_env_scene("constant")
    colour, arrays, warnings = _export()
    assert not warnings, warnings
    L = np.array(env_scenes.CONSTANT) * env_scenes.CONSTANT_STRENGTH
    np.testing.assert_allclose(colour, L, rtol=1e-5)
    d, e = arrays["directional_direction"], arrays["directional_irradiance"]
    assert d.dtype == np.float32 and e.dtype == np.float32 and 0 < d.shape[0] <= BUDGET
    np.testing.assert_allclose(np.maximum(d[:, 2], 0) @ e.astype(np.float64), math.pi * L, rtol=0.01)


def test_bright_environment_exports_its_direction_through_the_mapping():
    env_scenes.build_env_scene("bright")
    colour, arrays, warnings = _export()
    assert not warnings, warnings
    d, e = arrays["directional_direction"], arrays["directional_irradiance"].astype(np.float64)
    y = e @ LUM
    sun = env_scenes.sun_direction()
    assert y[d @ sun > math.cos(math.radians(8))].sum() / y.sum() > 0.8
    assert d[np.argmax(y)] @ sun > math.cos(math.radians(3))
    # world_color: the solid-angle weighted mean of the map (rays that
    # escape see the map itself: Scene.world_env_*)
    from lightcuts_core import envmap
    np.testing.assert_allclose(colour, envmap.envmap_mean(env_scenes.bright_map()), rtol=1e-5)

    # TEXTURE with the opposite rotation is the same mapping
    tree, bg, env = _world_nodes()
    mapping = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeMapping")
    mapping.vector_type = "TEXTURE"
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, -env_scenes.MAPPING_Z)
    _, arrays2, warnings = _export()
    assert not warnings, warnings
    np.testing.assert_allclose(arrays2["directional_direction"], d, atol=1e-5)
    # strength scales the lights, the direction stays
    mapping.vector_type = "POINT"
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, env_scenes.MAPPING_Z)
    bg.inputs["Strength"].default_value = 2.0
    colour3, arrays3, _ = _export()
    np.testing.assert_allclose(arrays3["directional_irradiance"], 2.0 * e, rtol=1e-5)
    np.testing.assert_allclose(colour3, 2.0 * colour, rtol=1e-5)
    # no Mapping (vector straight from the Texture Coordinate): the map's own direction
    coords = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeTexCoord")
    tree.links.new(coords.outputs["Object"], env.inputs["Vector"])
    _, arrays4, warnings = _export()
    assert not warnings, warnings
    d4, y4 = arrays4["directional_direction"], arrays4["directional_irradiance"] @ LUM
    c, s = math.cos(env_scenes.MAPPING_Z), math.sin(env_scenes.MAPPING_Z)
    map_sun = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ sun      # lookup = Rz @ world
    assert d4[np.argmax(y4)] @ map_sun > math.cos(math.radians(3))


def test_environment_node_own_texture_mapping_rotates_as_cycles():
    """The Environment Texture's own texture mapping (node.texture_mapping)
    after its Vector input, as Cycles' TextureMapping::compute_transform:
    POINT lookup = Rz Ry Rx, TEXTURE its inverse; composed after the
    Mapping node (lookup = own @ Mapping)."""
    env_scenes.build_env_scene("bright")
    _, reference, _ = _export()
    tree, bg, env = _world_nodes()
    mapping = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeMapping")
    c, s = math.cos(env_scenes.MAPPING_Z), math.sin(env_scenes.MAPPING_Z)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(reference["world_env_lookup"], rz, atol=1e-6)
    # the Mapping's rotation moved into the node's own mapping: the same lights and lookup
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.0)
    env.texture_mapping.rotation = (0.0, 0.0, env_scenes.MAPPING_Z)
    _, arrays, warnings = _export()
    assert not warnings, warnings
    np.testing.assert_allclose(arrays["world_env_lookup"], rz, atol=1e-6)
    np.testing.assert_allclose(arrays["directional_direction"], reference["directional_direction"], atol=1e-5)
    # TEXTURE type with the opposite rotation, and a uniform scale (|v| does not matter)
    env.texture_mapping.vector_type = "TEXTURE"
    env.texture_mapping.rotation = (0.0, 0.0, -env_scenes.MAPPING_Z)
    env.texture_mapping.scale = (3.0, 3.0, 3.0)
    _, arrays, warnings = _export()
    assert not warnings, warnings
    np.testing.assert_allclose(arrays["world_env_lookup"], rz, atol=1e-6)
    # both: own @ Mapping; Rx(90 deg) after Rz (Cycles' transform_euler: Rz Ry Rx)
    env.texture_mapping.vector_type = "POINT"
    env.texture_mapping.scale = (1.0, 1.0, 1.0)
    env.texture_mapping.rotation = (math.pi / 2, 0.0, 0.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, env_scenes.MAPPING_Z)
    _, arrays, warnings = _export()
    assert not warnings, warnings
    rx = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    np.testing.assert_allclose(arrays["world_env_lookup"], rx @ rz, atol=1e-6)
    # the bright blob's light moves with it: world direction = lookup^T (map direction)
    y = arrays["directional_irradiance"].astype(np.float64) @ LUM
    map_sun = rz @ env_scenes.sun_direction()
    sun = (rx @ rz).T @ map_sun
    assert arrays["directional_direction"][np.argmax(y)] @ (rz.T @ map_sun) < math.cos(math.radians(10))
    assert arrays["directional_direction"][np.argmax(y)] @ sun > math.cos(math.radians(3))


def test_environment_node_own_texture_mapping_beyond_a_rotation_is_the_node_program():
    """An Environment Texture's own texture mapping that is not a rotation
    times a uniform scale (a translation, a non-uniform or negative scale,
    an axis None or swapped) is evaluated by the world's node program
    (nodes.py's tex_mapping, as Cycles' TextureMapping), without a warning;
    a rotation stays the map path; use_min (ignored by Cycles too) is named."""
    env_scenes.build_env_scene("bright")
    world = bpy.context.scene.world
    tree, bg, env = _world_nodes()
    tm = env.texture_mapping
    tm.translation = (0.0, 1.0, 0.0)
    radiance, light, warnings = check_units.world_mod.world_light(world)
    assert not warnings and radiance is None and light["node"] is None, warnings
    tm.translation = (0.0, 0.0, 0.0)
    for scale, axes in (((1.0, 2.0, 1.0), ("X", "Y", "Z")), ((-1.0, -1.0, -1.0), ("X", "Y", "Z")),
                        ((1.0, 1.0, 1.0), ("X", "NONE", "Z")), ((1.0, 1.0, 1.0), ("Y", "X", "Z"))):
        tm.scale = scale
        tm.mapping_x, tm.mapping_y, tm.mapping_z = axes
        radiance, light, warnings = check_units.world_mod.world_light(world)
        assert not warnings and light["node"] is None, (scale, axes, warnings)
    tm.scale = (1.0, 1.0, 1.0)
    tm.mapping_x, tm.mapping_y, tm.mapping_z = "Y", "Z", "X"      # a cyclic permutation: a rotation
    radiance, light, warnings = check_units.world_mod.world_light(world)
    assert not warnings and light["node"] == env, warnings
    tm.mapping_x, tm.mapping_y, tm.mapping_z = "X", "Y", "Z"
    tm.use_min = True
    _, _, warnings = _export(64)
    assert len(warnings) == 1 and env.name in warnings[0] and "use_min" in warnings[0], warnings


def test_mix_multiply_colour_and_byte_images():
    import OpenImageIO as oiio
    env_scenes.build_env_scene("constant")
    tree, bg, env = _world_nodes()
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MULTIPLY"
    ins = {sock.identifier: sock for sock in mix.inputs}
    ins["Factor_Float"].default_value = 1.0
    ins["B_Color"].default_value = (0.5, 1.0, 2.0, 1.0)
    tree.links.new(env.outputs["Color"], ins["A_Color"])
    tree.links.new(next(o for o in mix.outputs if o.identifier == "Result_Color"), bg.inputs["Color"])
    colour, arrays, warnings = _export()
    assert not warnings, warnings
    L = np.array(env_scenes.CONSTANT) * env_scenes.CONSTANT_STRENGTH * np.array([0.5, 1.0, 2.0])
    np.testing.assert_allclose(colour, L, rtol=1e-5)
    d, e = arrays["directional_direction"], arrays["directional_irradiance"]
    np.testing.assert_allclose(np.maximum(d[:, 2], 0) @ e.astype(np.float64), math.pi * L, rtol=0.01)

    # a byte PNG: sRGB decoded, Non-Color as it is
    path = os.path.join(bpy.app.tempdir or "/tmp", "lightcuts_env_byte.png")
    spec = oiio.ImageSpec(16, 8, 3, oiio.UINT8)
    out = oiio.ImageOutput.create(path)
    out.open(path, spec)
    out.write_image(np.full((8, 16, 3), 128, np.uint8))
    out.close()
    tree.links.new(env.outputs["Color"], bg.inputs["Color"])
    env.image = bpy.data.images.load(path)
    assert not env.image.is_float and env.image.colorspace_settings.name == "sRGB"
    colour, _, warnings = _export()
    assert not warnings, warnings
    srgb = 128 / 255
    np.testing.assert_allclose(colour, ((srgb + 0.055) / 1.055) ** 2.4 * env_scenes.CONSTANT_STRENGTH, rtol=1e-4)
    env.image.colorspace_settings.name = "Non-Color"
    colour, _, warnings = _export()
    assert not warnings, warnings
    np.testing.assert_allclose(colour, srgb * env_scenes.CONSTANT_STRENGTH, rtol=1e-4)


def test_environment_setups_beyond_a_rotation_go_through_the_node_program():
    """What the map path cannot take (a Mapping's Location or non-uniform
    Scale, a mirror ball, a Mix in Add mode, a linked Strength) is the
    world's node program (world._graph_map), without a warning; what that
    cannot evaluate in the world (Texture Coordinate's Window) is named."""
    env_scenes.build_env_scene("bright")
    tree, bg, env = _world_nodes()
    mapping = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeMapping")
    coords = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeTexCoord")
    world = bpy.context.scene.world

    def graph():
        radiance, light, warnings = check_units.world_mod.world_light(world)
        assert radiance is None and light["node"] is None, "expected the node program's map"
        return light["image"], warnings

    mapping.inputs["Location"].default_value = (1.0, 0.0, 0.0)
    _, arrays, warnings = _export(64)
    assert not warnings, warnings
    assert arrays["directional_direction"].shape[0] > 0
    shifted, _ = graph()
    mapping.inputs["Location"].default_value = (0.0, 0.0, 0.0)
    mapping.inputs["Scale"].default_value = (1.0, 2.0, 1.0)
    stretched, warnings = graph()
    assert not warnings, warnings
    assert np.abs(stretched - shifted).max() > 0.1                # the two setups differ
    mapping.inputs["Scale"].default_value = (2.0, 2.0, 2.0)         # uniform: the map path again
    radiance, light, warnings = check_units.world_mod.world_light(world)
    assert not warnings and light["node"] == env, warnings

    tree.links.new(coords.outputs["Window"], mapping.inputs["Vector"])
    _, _, warnings = _export(64)
    assert len(warnings) == 1 and coords.name in warnings[0] and "Window" in warnings[0], warnings
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])

    env.projection = "MIRROR_BALL"
    ball, warnings = graph()
    assert not warnings, warnings
    env.projection = "EQUIRECTANGULAR"

    mix = tree.nodes.new("ShaderNodeMix")                            # Mix in Add mode: the program's
    mix.data_type = "RGBA"
    mix.blend_type = "ADD"
    mix.inputs["Factor"].default_value = 1.0
    sockets = {s.identifier: s for s in mix.inputs}
    sockets["B_Color"].default_value = (0.25, 0.0, 0.0, 1.0)
    tree.links.new(env.outputs["Color"], sockets["A_Color"])
    tree.links.new(next(o for o in mix.outputs if o.identifier == "Result_Color"), bg.inputs["Color"])
    added, warnings = graph()
    assert not warnings, warnings
    tree.links.new(env.outputs["Color"], bg.inputs["Color"])

    value = tree.nodes.new("ShaderNodeValue")
    value.outputs[0].default_value = 3.0
    tree.links.new(value.outputs[0], bg.inputs["Strength"])
    tripled, warnings = graph()
    assert not warnings, warnings
    # Add: A + f B (f = 1) = the map + (0.25, 0, 0); Strength 3: 3 x the map
    np.testing.assert_allclose(added[..., 0] - 0.25, tripled[..., 0] / 3, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(added[..., 1:], tripled[..., 1:] / 3, rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------
# against Cycles
# --------------------------------------------------------------------------
def test_constant_environment_matches_cycles_uniform_world_exact():
    scene, img, warnings = _exact("constant")
    assert not warnings, warnings
    stats = _compare("constant", scene, img, "exact")
    assert stats["mean_rel_err"] <= EXACT_MEAN_REL_ERR and abs(stats["bias"]) <= EXACT_BIAS, stats


def test_constant_environment_matches_cycles_uniform_world_engine(addon, tmp_path):
    scene, img = _engine("constant", addon, tmp_path)
    stats = _compare("constant", scene, img, "lightcuts")
    assert stats["mean_rel_err"] <= ENGINE_MEAN_REL_ERR and abs(stats["bias"]) <= ENGINE_BIAS, stats


def test_bright_environment_matches_cycles_exact():
    scene, img, warnings = _exact("bright")
    assert not warnings, warnings
    stats = _compare("bright", scene, img, "exact", _geometry_mask(scene))
    assert stats["mean_rel_err"] <= BRIGHT_MEAN_REL_ERR and abs(stats["bias"]) <= BRIGHT_BIAS, stats


def test_bright_environment_matches_cycles_engine_and_casts_its_shadow(addon, tmp_path):
    scene, img = _engine("bright", addon, tmp_path)
    stats = _compare("bright", scene, img, "lightcuts", _geometry_mask(scene))
    assert stats["mean_rel_err"] <= BRIGHT_MEAN_REL_ERR and abs(stats["bias"]) <= BRIGHT_BIAS, stats
    lit, shadowed = _shadow_patches(scene, img)
    ref_lit, ref_shadowed = _shadow_patches(scene, _reference("bright"))
    print(f"floor patches lit / shadowed: lightcuts {lit:.4f} / {shadowed:.4f}, "
          f"Cycles {ref_lit:.4f} / {ref_shadowed:.4f}")
    assert ref_shadowed < 0.4 * ref_lit               # the scene does test the direction
    assert shadowed < 0.4 * lit
    assert abs(shadowed / ref_shadowed - 1) < 0.1 and abs(lit / ref_lit - 1) < 0.05


def test_environment_is_seen_as_the_map(addon, tmp_path):
    """The camera sees the map itself where its rays escape, as Cycles'
    Environment Texture through the Mapping rotation (Linear lookup;
    envmap.background_radiance): the background pixels of the bright map's
    scene against tests/data/env_bright.exr; its mean colour instead (the
    core's uniform background) is measurably different."""
    scene, img = _engine("bright", addon, tmp_path)
    sky = ~_geometry_mask(scene)
    ref = _reference("bright")
    stats = check_units.compare(img[sky][None], ref[sky][None])
    engine = importlib.import_module(addon.__name__ + ".engine")
    mean = np.broadcast_to(engine.LAST_RENDER["scene"].world_color.astype(np.float64), ref[sky][None].shape)
    flat = check_units.compare(mean, ref[sky][None])
    print(f"background: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%, "
          f"max {100 * np.max(np.abs(img[sky] @ LUM - ref[sky] @ LUM) / (ref[sky] @ LUM)):.2f}%, "
          f"{stats['pixels']} px; as the map's mean: {100 * flat['mean_rel_err']:.1f}%")
    assert stats["pixels"] > 300
    assert stats["mean_rel_err"] <= 0.01 and abs(stats["bias"]) <= 0.005, stats
    assert flat["mean_rel_err"] > 0.1


def test_world_ray_visibility_as_cycles(addon):
    """The world's Ray Visibility as Cycles 5.0.1 renders it (measured on the
    matched world scene): Camera off, a black background for camera rays;
    Diffuse off, its lights light no diffuse lobe (the floor is black);
    both on: neither (the test can fail)."""
    import matched_scenes
    from blender_scenes import render_with_lightcuts
    scene = matched_scenes.build_scene("world")
    scene.lightcuts.light_budget = 1024
    plain = render_with_lightcuts(scene)["result"].radiance.astype(np.float64) @ LUM
    sky = ~_geometry_mask(scene)
    assert sky.sum() > 100 and plain[sky].min() > 0.1 and plain[~sky].mean() > 0.1
    scene.world.cycles_visibility.camera = False
    record = render_with_lightcuts(scene)
    no_camera = record["result"].radiance.astype(np.float64) @ LUM
    assert record["scene"].world_visibility == 6
    assert no_camera[sky].max() == 0
    np.testing.assert_allclose(no_camera[~sky], plain[~sky], rtol=1e-4, atol=1e-6)
    scene.world.cycles_visibility.camera = True
    scene.world.cycles_visibility.diffuse = False
    no_diffuse = render_with_lightcuts(scene)["result"].radiance.astype(np.float64) @ LUM
    assert no_diffuse[~sky].max() == 0
    np.testing.assert_allclose(no_diffuse[sky], plain[sky], rtol=1e-6)


# --------------------------------------------------------------------------
# node-graph worlds (world._graph_map) against Cycles: tests/data/env_<kind>.exr
# (tests/data/make_env_refs.py sky_preetham light_path gradient --samples 4096)
# --------------------------------------------------------------------------
GRAPH_MATCHED = ("sky_preetham", "light_path", "gradient")
GRAPH_ERROR = 0.005
GRAPH_MEAN_REL_ERR, GRAPH_BIAS = 0.015, 0.01
SEEN_MEAN_REL_ERR, SEEN_BIAS = 0.01, 0.005


def test_graph_worlds_warn_only_for_what_is_left():
    """A Preetham sky and a Gradient world export without a warning; Light
    Path is named once (what the rays after a specular bounce see); a Sky
    Texture of another type is named with its type."""
    for kind in env_scenes.GRAPH_KINDS:
        env_scenes.build_env_scene(kind)
        radiance, light, warnings = check_units.world_mod.world_light(bpy.context.scene.world)
        if kind in ("sky_preetham", "gradient"):
            assert not warnings and light is not None and light["light"] is None, (kind, warnings)
        elif kind == "light_path":
            assert len(warnings) == 1 and "Light Path" in warnings[0], warnings
            seen, lighting = light["image"].reshape(-1, 3), light["light"].reshape(-1, 3)
            np.testing.assert_allclose(seen, np.broadcast_to(env_scenes.SEEN, seen.shape), rtol=1e-6)
            np.testing.assert_allclose(lighting, np.broadcast_to(env_scenes.LIGHTING, seen.shape), rtol=1e-6)
        else:   # (until baked: test_multiple_scattering_sky_world_baked_matches_cycles)
            assert len(warnings) == 1 and "'Sky'" in warnings[0] and "MULTIPLE_SCATTERING" in warnings[0], warnings


def _graph_engine(kind, addon, tmp_path):
    ERROR.setdefault(kind, GRAPH_ERROR)
    return _engine(kind, addon, tmp_path)


@pytest.mark.parametrize("kind", GRAPH_MATCHED)
def test_graph_world_matches_cycles_exact(kind):
    scene, img, warnings = _exact(kind)
    stats = _compare(kind, scene, img, "exact", _geometry_mask(scene))
    assert stats["mean_rel_err"] <= GRAPH_MEAN_REL_ERR and abs(stats["bias"]) <= GRAPH_BIAS, stats


@pytest.mark.parametrize("kind", GRAPH_MATCHED)
def test_graph_world_matches_cycles_engine_and_is_seen(kind, addon, tmp_path):
    scene, img = _graph_engine(kind, addon, tmp_path)
    mask = _geometry_mask(scene)
    stats = _compare(kind, scene, img, "lightcuts", mask)
    assert stats["mean_rel_err"] <= GRAPH_MEAN_REL_ERR and abs(stats["bias"]) <= GRAPH_BIAS, stats
    ref = _reference(kind)
    seen = check_units.compare(img[~mask][None], ref[~mask][None])
    print(f"lightcuts env {kind} background (seen by camera rays): mean |rel err| "
          f"{100 * seen['mean_rel_err']:.3f}%, bias {100 * seen['bias']:+.3f}%, {seen['pixels']} px")
    assert seen["pixels"] > 100
    assert seen["mean_rel_err"] <= SEEN_MEAN_REL_ERR and abs(seen["bias"]) <= SEEN_BIAS, seen


def test_world_bake_is_the_world_along_each_texel_direction(monkeypatch):
    """addon/bake_world.py (Cycles' ENVIRONMENT bake on the texel-centre
    mesh) against the program's own Preetham sky (lightcuts_core.sky, an
    independent implementation) at a 64 x 32 map: measured max 0.27%, mean
    0.08% of the texel's radiance (Cycles' float math); a bake looking along
    -D instead would differ by ~64%."""
    from importlib import import_module
    bake_world = import_module("addon.bake_world")
    world_mod = check_units.world_mod
    scene = env_scenes.build_env_scene("sky_preetham")
    monkeypatch.setattr(world_mod, "GRAPH_MAP_WIDTH", 64)
    image, now, warning = bake_world.bake_world(scene, 64)
    try:
        assert image is not None and now and warning is None, warning
        baked = world_mod._image_pixels(image, "", [])
        ours = world_mod._graph_map(scene.world, world_mod._active_output(scene.world.node_tree), [])["image"]
        rel = np.abs(baked - ours).max(-1) / ours.max(-1)
        print(f"bake vs program, Preetham 64x32: max {100 * rel.max():.3f}%, mean {100 * rel.mean():.3f}%")
        assert rel.max() < 0.005 and rel.mean() < 0.002
        assert bake_world.bake_world(scene, 64)[1] is False            # cached: not baked again
    finally:
        bpy.data.images.remove(image)


def test_multiple_scattering_sky_world_baked_matches_cycles(addon, tmp_path):
    """A Multiple Scattering sky (Cycles' precomputed tables: not in the
    core) baked by addon/bake_world.py before the render (bake.render_init,
    as background renders do; here bake_procedurals directly for the exact
    check), then lit and seen as its map, no warning left; against
    tests/data/env_sky_multiple.exr (2,048 spp)."""
    from importlib import import_module
    bake = import_module(addon.__name__ + ".bake")
    def prepare(scene):
        baked, bake_warnings = bake.bake_procedurals(scene)
        assert baked == 1 and not bake_warnings, bake_warnings
        radiance, light, warnings = check_units.world_mod.world_light(scene.world)
        assert not warnings and light is not None, warnings

    scene, img, warnings = _exact("sky_multiple", prepare)
    assert not warnings, warnings
    mask = _geometry_mask(scene)
    stats = _compare("sky_multiple", scene, img, "exact", mask)
    assert stats["mean_rel_err"] <= GRAPH_MEAN_REL_ERR and abs(stats["bias"]) <= GRAPH_BIAS, stats
    scene, img = _graph_engine("sky_multiple", addon, tmp_path)
    stats = _compare("sky_multiple", scene, img, "lightcuts", mask)
    assert stats["mean_rel_err"] <= GRAPH_MEAN_REL_ERR and abs(stats["bias"]) <= GRAPH_BIAS, stats
    ref = _reference("sky_multiple")
    seen = check_units.compare(img[~mask][None], ref[~mask][None])
    print(f"lightcuts env sky_multiple background: mean |rel err| {100 * seen['mean_rel_err']:.3f}%, "
          f"bias {100 * seen['bias']:+.3f}%, {seen['pixels']} px")
    assert seen["pixels"] > 100
    assert seen["mean_rel_err"] <= SEEN_MEAN_REL_ERR and abs(seen["bias"]) <= SEEN_BIAS, seen


def test_world_graph_not_bakeable_is_named_without_the_bake_hint():
    """A Multiple Scattering sky in a graph that also reads Light Path (one
    ray kind per bake) or the Texture Coordinate's Window (not the render
    camera's in a bake) is not baked: graph_bake_sources is empty and the
    sky's warning says why instead of pointing at the bake."""
    world_mod = check_units.world_mod
    scene = env_scenes.build_env_scene("sky_multiple")
    tree = scene.world.node_tree
    assert world_mod.graph_bake_sources(scene.world)                  # alone: bakeable
    sky = tree.nodes["Sky"]
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    sockets = {s.identifier: s for s in mix.inputs}
    tree.links.new(sky.outputs["Color"], sockets["A_Color"])
    tree.links.new(next(o for o in mix.outputs if o.identifier == "Result_Color"),
                   next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground").inputs["Color"])
    for what, output in (("Light Path", ("ShaderNodeLightPath", "Is Camera Ray")),
                         ("Window", ("ShaderNodeTexCoord", "Window"))):
        node = tree.nodes.new(output[0])
        link = tree.links.new(node.outputs[output[1]], sockets["Factor_Float"])
        assert world_mod.graph_bake_sources(scene.world) == [], what
        _, _, warnings = world_mod.world_light(scene.world)
        sky_warning = [w for w in warnings if "'Sky'" in w]
        assert len(sky_warning) == 1 and "is not baked" in sky_warning[0] and what in sky_warning[0] \
            and "Bake Lightcuts Procedurals" not in sky_warning[0], warnings
        tree.links.remove(link)
        tree.nodes.remove(node)


# the sun disc split off the map (addon/bake_world.py, lightcuts_core.sun_patch)
# against tests/data/env_sky_multiple_sun.exr (1,024 spp, noise 0.359%):
# the floor and boxes lit by the sky and its 0.545 deg disc. Before (the
# disc at the map's texel centres): exact 2.72%, bias -2.64%.
SUN_MEAN_REL_ERR, SUN_BIAS = 0.015, 0.01


def _bake_sun(addon, kind):
    from importlib import import_module
    bake = import_module(addon.__name__ + ".bake")
    def prepare(scene):
        baked, bake_warnings = bake.bake_procedurals(scene)
        assert baked == 1 and not bake_warnings, bake_warnings
    return prepare


def test_baked_sky_sun_disc_is_its_own_light(addon):
    """A baked Sky Texture with its sun disc on (Blender's default): the map
    is baked without the disc and the disc alone is a patch about the sun
    (its Cycles radiance with minus without), centred on the node's sun
    direction, limb-darkened (the rim ~0.4 of the centre, sky.h), lit as
    its own directional lights and seen on top of the map; no warning. A
    disc under the node's own texture mapping (not split here) keeps the
    warning, with the reason."""
    from importlib import import_module
    from lightcuts_core import sun_patch
    bake = import_module(addon.__name__ + ".bake")
    scene = env_scenes.build_env_scene("sky_multiple_sun")
    baked, bake_warnings = bake.bake_procedurals(scene)
    assert baked == 1 and not bake_warnings, bake_warnings
    _, light, warnings = check_units.world_mod.world_light(scene.world)
    assert light is not None and not warnings, warnings
    sun = light["sun"]
    assert sun is not None
    p = sun.radiance.shape[0]
    lum = sun.radiance.astype(np.float64) @ LUM
    # nothing on the patch's border (the disc lies inside), the peak at the centre
    assert lum[0].max() == 0 and lum[-1].max() == 0 and lum[:, 0].max() == 0 and lum[:, -1].max() == 0
    centre = lum[p // 2 - 2:p // 2 + 2, p // 2 - 2:p // 2 + 2].mean()
    assert lum.max() <= 1.05 * centre
    ys, xs = np.nonzero(lum > 0)
    assert abs(ys.mean() - (p - 1) / 2) < 1.0 and abs(xs.mean() - (p - 1) / 2) < 1.0
    # the disc's radius in texels: tan(half) / extent * p / 2
    radius = math.tan(0.5 * scene.world.node_tree.nodes["Sky"].sun_size) / sun.extent * p / 2
    assert abs(np.sqrt(ys.size / math.pi) - radius) < 1.0, (ys.size, radius)
    rim = lum[p // 2, int(p // 2 + radius - 1.5)]
    print(f"sun patch: radius {radius:.1f} texels, rim / centre {rim / centre:.3f}")
    assert 0.3 < rim / centre < 0.6          # limb darkening 1 - 0.6 (1 - sqrt(1 - r^2))
    # the map has no disc left: its brightest texel is the sky's
    sky = light["image"].astype(np.float64) @ LUM
    assert sky.max() < 0.01 * centre
    # exported: the disc's lights carry its power, the scene sees the patch
    depsgraph = bpy.context.evaluated_depsgraph_get()
    _, arrays, _ = check_units.world_mod.export_world(depsgraph, BUDGET, 0)
    assert arrays["world_sun_patch"].shape == (p, p, 3)
    power = sun_patch.patch_power(sun) @ LUM
    direction, irradiance, solid_angle = sun_patch.patch_lights(sun)
    k = direction.shape[0]
    assert 30 <= k <= 64
    np.testing.assert_array_equal(arrays["directional_direction"][-k:], direction)
    np.testing.assert_array_equal(arrays["directional_irradiance"][-k:], irradiance)
    assert abs(irradiance.astype(np.float64).sum(0) @ LUM / power - 1) < 1e-5
    assert np.all(direction.astype(np.float64) @ sun.frame[2] > math.cos(0.5 * math.radians(0.545)))
    # the node's own texture mapping rotated (not split here): named, with why
    scene.world.node_tree.nodes["Sky"].texture_mapping.rotation[2] = 0.3
    bake.bake_procedurals(scene)
    _, light, warnings = check_units.world_mod.world_light(scene.world)
    assert light is not None and light["sun"] is None and len(warnings) == 1 \
        and "'Sky'" in warnings[0] and "sun disc" in warnings[0] and "texture mapping" in warnings[0], warnings


def test_sky_sun_disc_lights_the_floor_as_cycles(addon, tmp_path):
    """The diffuse floor and boxes lit by the sky and its disc (the
    -2.64% case) against tests/data/env_sky_multiple_sun.exr: the exported
    lights rendered exactly and the engine (error 0.005)."""
    scene, img, warnings = _exact("sky_multiple_sun", _bake_sun(addon, "sky_multiple_sun"))
    assert not warnings, warnings
    mask = _geometry_mask(scene)
    stats = _compare("sky_multiple_sun", scene, img, "exact", mask)
    assert stats["mean_rel_err"] <= SUN_MEAN_REL_ERR and abs(stats["bias"]) <= SUN_BIAS, stats
    scene, img = _graph_engine("sky_multiple_sun", addon, tmp_path)
    stats = _compare("sky_multiple_sun", scene, img, "lightcuts", mask)
    assert stats["mean_rel_err"] <= SUN_MEAN_REL_ERR and abs(stats["bias"]) <= SUN_BIAS, stats
