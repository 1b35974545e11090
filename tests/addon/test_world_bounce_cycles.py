"""A world graph that reads Light Path, seen in a mirror, against Cycles
5.0.1 (tests/data/world_bounce_scenes.py, references
tests/data/world_bounce_<kind>.exr: tests/data/make_world_bounce_refs.py).

Cycles evaluates the world of a ray escaping after a mirror bounce with
that ray's path state (Is Camera Ray 0, Is Glossy Ray 1, Is Singular Ray 1,
Ray Depth 1); the export tabulates the graph under each bounce kind's state
(addon/export/world.py BOUNCE_KINDS) and escaping rays look up their kind's
map (envmap.background_radiance). Compared: the mirror's pixels (the
floor), the rest of the frame (the lit boxes and the background).
"""

import importlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import check_units
from blender_scenes import cycles_reference, read_rgb
import world_bounce_scenes

LUM = np.array([0.2126, 0.7152, 0.0722])
BUDGET = 4096
ERROR = 0.005
# measured (docs/MATERIALS.md), before (the camera map after every bounce) /
# now: see the figures printed
MIRROR_MEAN_REL_ERR, MIRROR_BIAS = 0.01, 0.005
REST_MEAN_REL_ERR, REST_BIAS = 0.015, 0.01


def _reference(kind):
    return cycles_reference(f"world_bounce_{kind}.exr", f"make_world_bounce_refs.py {kind}")


def _mirror_mask(scene):
    """(H, W) bool: the pixel centre's camera ray hits the mirror floor."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
    depsgraph = bpy.context.evaluated_depsgraph_get()
    floor = bpy.data.objects["Floor"].evaluated_get(depsgraph)
    mesh = floor.to_mesh()
    mesh.calc_loop_triangles()
    m = np.array(floor.matrix_world)
    v = np.array([m[:3, :3] @ np.array(x.co) + m[:3, 3] for x in mesh.vertices])
    tri_floor = np.array([[v[i] for i in t.vertices] for t in mesh.loop_triangles])
    floor.to_mesh_clear()
    tri, _ = check_units.scene_triangles(depsgraph)
    o, d = check_units.camera_rays(scene)
    def hits(t):
        es = rtcs.EmbreeScene()
        TriangleMesh(es, np.ascontiguousarray(t, np.float32))
        return np.asarray(es.run(o.astype(np.float32), d.astype(np.float32), output=1)["tfar"])
    t_all, t_floor = hits(tri), hits(tri_floor)
    shape = (scene.render.resolution_y, scene.render.resolution_x)
    return (np.isfinite(t_floor) & (t_floor < 1e30) & (np.abs(t_floor - t_all) < 1e-4)).reshape(shape)


def _engine(kind, addon, tmp_path):
    scene = world_bounce_scenes.build_scene(kind)
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = BUDGET
    props.seed = 0
    props.error = ERROR
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(tmp_path / f"lightcuts_world_bounce_{kind}.exr")
    bpy.ops.render.render(write_still=True)
    engine = importlib.import_module(addon.__name__ + ".engine")
    assert engine.LAST_RENDER.get("error") is None, engine.LAST_RENDER.get("error")
    return scene, read_rgb(scene.render.filepath)


def _stats(kind, img, ref, what, mask):
    s = check_units.compare(img[mask][None], ref[mask][None])
    print(f"lightcuts world_bounce {kind} {what}: ratio {s['ratio']:.4f}, mean |rel err| "
          f"{100 * s['mean_rel_err']:.3f}%, bias {100 * s['bias']:+.3f}%, p95 {100 * s['p95_rel_err']:.2f}%, "
          f"{s['pixels']} px")
    return s


def test_light_path_world_exports_a_map_per_bounce_kind():
    """Is Camera Ray: every bounce kind sees the lighting colour (one map
    each, none equal to the camera map); Is Glossy Ray: the four kinds all
    have GLOSSY, so they see the glossy colour; the warning says what is
    matched and names no depth (the graph reads none)."""
    import env_scenes
    for kind, after in (("camera_ray", env_scenes.LIGHTING), ("glossy_ray", env_scenes.SEEN)):
        scene = world_bounce_scenes.build_scene(kind)
        _, arrays, warnings = check_units.world_mod.export_world(bpy.context.evaluated_depsgraph_get(), BUDGET, 0)
        images, flags = arrays["world_env_bounce_images"], arrays["world_env_bounce_flags"]
        assert images.shape[0] == 4 and len(set(flags.tolist())) == 4
        np.testing.assert_allclose(images.reshape(-1, 3), np.broadcast_to(after, (images.size // 3, 3)), rtol=1e-6)
        assert len(warnings) == 1 and "Light Path" in warnings[0] and "depth" not in warnings[0], warnings


@pytest.mark.parametrize("kind", world_bounce_scenes.KINDS)
def test_light_path_world_in_a_mirror_as_cycles(kind, addon, tmp_path):
    scene, img = _engine(kind, addon, tmp_path)
    ref = _reference(kind)
    mirror = _mirror_mask(scene)
    assert mirror.sum() > 500
    s = _stats(kind, img, ref, "mirror", mirror)
    assert s["mean_rel_err"] <= MIRROR_MEAN_REL_ERR and abs(s["bias"]) <= MIRROR_BIAS, s
    s = _stats(kind, img, ref, "rest", ~mirror)
    assert s["mean_rel_err"] <= REST_MEAN_REL_ERR and abs(s["bias"]) <= REST_BIAS, s


def test_light_path_world_reading_a_depth_is_named():
    """A Mix by Ray Depth: its depth-2 value differs from the depth-1 maps
    (rays after two bounces see those): the warning says so."""
    scene = world_bounce_scenes.build_scene("camera_ray")
    tree = scene.world.node_tree
    path = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeLightPath")
    mix = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeMix")
    sockets = {s.identifier: s for s in mix.inputs}
    math_node = tree.nodes.new("ShaderNodeMath")
    math_node.operation = "MULTIPLY"
    math_node.inputs[1].default_value = 0.25
    tree.links.new(path.outputs["Ray Depth"], math_node.inputs[0])
    tree.links.new(math_node.outputs[0], sockets["Factor_Float"])
    _, arrays, warnings = check_units.world_mod.export_world(bpy.context.evaluated_depsgraph_get(), BUDGET, 0)
    assert arrays["world_env_bounce_images"].shape[0] == 4
    # (and the builder's own note on Ray Depth outside camera and specular hits)
    assert len([w for w in warnings if "the graph reads a depth" in w]) == 1, warnings
