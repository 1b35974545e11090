"""Motion blur against Cycles 5.0.1 (tests/data/make_motion_refs.py): the
matched point-light scene with a moving box (and a spinning one whose
Motion Blur is off), with a moving, turning camera and with a deforming
box (a shape key)
(tests/data/motion_scenes.py), rendered by the Lightcuts engine with one
pixel-centre sample x MOTION_STEPS shutter times: the mean relative
luminance error over the lit pixels is <= 3%, and over the pixels the
motion blurs (where Cycles' blurred image differs from the still at the
shutter's centre by > 5%); the still differs from Cycles by far more there
(the test can fail). Plus the export: shutter times as Cycles places them,
the frame restored, lights held at the shutter's centre with a warning
naming a moving one, and the settings not honoured named."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytest.importorskip("OpenImageIO")

import motion_scenes  # noqa: E402
from blender_scenes import cycles_reference, render_with_lightcuts  # noqa: E402

MOTION_STEPS = 32
MEAN_REL_ERR = 0.03
LUM = np.array([0.2126, 0.7152, 0.0722])


def _render(kind, blur=True, steps=MOTION_STEPS):
    scene = motion_scenes.build_motion_scene(kind)
    scene.render.use_motion_blur = blur
    scene.lightcuts.motion_steps = steps
    scene.lightcuts.error = 0.0     # 3 lights: exact, so that only the motion is compared
    return scene, render_with_lightcuts(scene)


def _still_at_centre(kind):
    """Lightcuts' still at the shutter's centre (motion blur off)."""
    scene = motion_scenes.build_motion_scene(kind)
    r = scene.render
    delta = {"START": 0.5, "CENTER": 0.0, "END": -0.5}[r.motion_blur_position] * r.motion_blur_shutter
    t = motion_scenes.FRAME + delta
    scene.frame_set(int(t), subframe=t - int(t))
    r.use_motion_blur = False
    scene.lightcuts.error = 0.0
    return render_with_lightcuts(scene)["result"].radiance.astype(np.float64)


@pytest.mark.parametrize("kind", motion_scenes.KINDS)
def test_motion_blur_matches_cycles(addon, kind):
    ref = cycles_reference(f"cycles_motion_{kind}.exr", "make_motion_refs.py")
    scene, record = _render(kind)
    motion = record["motion"]
    assert motion is not None and len(motion.steps) == MOTION_STEPS
    assert record["motion_full_exports"] == 0      # (every time by export_step)
    assert scene.frame_current == motion_scenes.FRAME and scene.frame_subframe == 0.0   # (restored)
    img = record["result"].radiance.astype(np.float64)
    assert record["stats"].samples == MOTION_STEPS * scene.render.resolution_x * scene.render.resolution_y
    assert record["stats"].motion_steps == MOTION_STEPS
    still = _still_at_centre(kind)
    y, yr, ys = img @ LUM, ref @ LUM, still @ LUM
    lit = yr > 0.01 * yr.mean()
    rel = np.abs(y - yr) / np.where(lit, yr, 1)
    rel_still = np.abs(ys - yr) / np.where(lit, yr, 1)
    blurred = lit & (rel_still > 0.05)
    for label, mask in (("lit", lit), ("blurred", blurred)):
        err, err_still = rel[mask].mean(), rel_still[mask].mean()
        print(f"{kind} {label}: {mask.sum()} px, mean |rel err| {100 * err:.2f}% "
              f"(p95 {100 * np.percentile(rel[mask], 95):.2f}%; the still at the shutter's centre "
              f"{100 * err_still:.2f}%)")
        assert err <= MEAN_REL_ERR, (kind, label, err)
    assert blurred.sum() > 250, blurred.sum()
    assert rel_still[blurred].mean() > 3 * MEAN_REL_ERR      # the blur is visible, and matched
    bias = (y[lit] - yr[lit]).sum() / yr[lit].sum()
    print(f"{kind} bias {100 * bias:+.2f}%")
    assert abs(bias) < 0.005, bias


def test_shutter_times_and_held_objects(addon):
    """START, 0.8 frames at frame 2: the steps at 2 + (k + 1/2) 0.8 / K;
    BoxB (Motion Blur off) at the centre in every step; the lights held."""
    scene, record = _render("object", steps=4)
    motion = record["motion"]
    np.testing.assert_allclose(motion.times, (np.arange(4) + 0.5) * 0.2)
    main = record["scene"]
    b = main.object_names.index("BoxB")
    a = main.object_names.index("BoxA")
    xs = []
    for step in motion.steps:
        np.testing.assert_array_equal(step.tri_vertices[step.tri_object == b], main.tri_vertices[main.tri_object == b])
        from lightcuts_addon.export.motion import _HELD_FIELDS
        for name in _HELD_FIELDS:     # (lamps, their shapes, the world)
            if isinstance(getattr(main, name), np.ndarray):
                np.testing.assert_array_equal(getattr(step, name), getattr(main, name), err_msg=name)
        xs.append(step.tri_vertices[step.tri_object == a][..., 0].mean())
    # BoxA: 0.6 m per frame, 0.2 frames between steps
    np.testing.assert_allclose(np.diff(xs), 0.12, atol=1e-5)
    # the main export is at the shutter's centre (frame 2.4): BoxA half-way
    centre = main.tri_vertices[main.tri_object == a][..., 0].mean()
    np.testing.assert_allclose(centre, 0.5 * (xs[1] + xs[2]), atol=1e-5)
    warnings = [m for level, m in record["reports"] if level == "WARNING"]
    assert not any("Motion blur" in m for m in warnings), warnings


def test_moving_light_and_unsupported_motion_are_named(addon):
    scene = motion_scenes.build_motion_scene("object")
    light = bpy.data.objects["PointWarm"]
    light.parent = bpy.data.objects["BoxA"]           # moves with the box
    light.matrix_parent_inverse = bpy.data.objects["BoxA"].matrix_world.inverted()
    scene.cycles.rolling_shutter_type = "TOP"
    scene.lightcuts.motion_steps = 2
    record = render_with_lightcuts(scene)
    warnings = [m for level, m in record["reports"] if level == "WARNING"]
    assert any("'PointWarm'" in m and "shutter" in m for m in warnings), warnings
    assert any("Rolling Shutter" in m for m in warnings), warnings
    assert not any("'PointExposure'" in m for m in warnings), warnings


def test_view_layer_motion_blur_off_renders_a_still(addon):
    scene = motion_scenes.build_motion_scene("object")
    bpy.context.view_layer.use_motion_blur = False
    record = render_with_lightcuts(scene)
    assert record["motion"] is None
    assert record["stats"].motion_steps == 0


def test_emissive_mesh_lights_move_and_the_rest_is_shared(addon):
    """An emissive box's lights move with it (Cycles blurs emissive meshes:
    they are geometry); lamps stay; materials and textures are the main
    export's own arrays in every step (export_step: nothing converted again)."""
    scene = motion_scenes.build_motion_scene("object")
    mat = bpy.data.materials.new("Glow")
    nodes = mat.node_tree.nodes
    out = next(n for n in nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    emit = nodes.new('ShaderNodeEmission')
    emit.inputs["Strength"].default_value = 2.0
    mat.node_tree.links.new(emit.outputs[0], out.inputs["Surface"])
    box = bpy.data.objects["BoxA"]
    box.data.materials.clear()
    box.data.materials.append(mat)
    scene.lightcuts.emission_budget = 64
    scene.lightcuts.motion_steps = 4
    scene.lightcuts.error = 0.0
    record = render_with_lightcuts(scene)
    assert record["motion_full_exports"] == 0
    main, steps = record["scene"], record["motion"].steps
    n_emit = record["export_stats"]["emitters"]
    assert n_emit > 0
    lamps = main.n_oriented - n_emit
    xs = []
    for step in steps:
        assert step.mat_diffuse is main.mat_diffuse and step.mat_names is main.mat_names
        assert step.tri_material is main.tri_material and step.tri_object is main.tri_object   # (one copy)
        assert step.n_oriented == main.n_oriented
        np.testing.assert_array_equal(step.oriented_position[:lamps], main.oriented_position[:lamps])
        # the emitters lie on the box where it is at this time
        box_x = step.tri_vertices[step.tri_object == step.object_names.index("BoxA")][..., 0]
        x = step.oriented_position[lamps:, 0]
        assert box_x.min() - 2e-3 <= x.min() and x.max() <= box_x.max() + 2e-3   # (lights sit off the surface)
        xs.append(box_x.mean())
    np.testing.assert_allclose(np.diff(xs), 0.12, atol=1e-5)     # 0.6 m/frame, 0.2 frames apart
    assert steps[-1].oriented_position[lamps:, 0].min() > steps[0].oriented_position[lamps:, 0].max() - 0.8


def _step_triangles(record, name):
    main, steps = record["scene"], record["motion"].steps
    return ([s.tri_vertices[s.tri_object == s.object_names.index(name)] for s in steps],
            main.tri_vertices[main.tri_object == main.object_names.index(name)])


def test_deformation_blur_off_moves_the_shape_at_the_centre(addon):
    """Deformation off (Cycles: transform blur only): a box that only
    deforms stands still at its shape at the shutter's centre; a moving
    box under a (static) modifier moves rigidly, as with deformation on."""
    scene = motion_scenes.build_motion_scene("deform")
    bpy.data.objects["BoxA"].cycles.use_deform_motion = False
    scene.lightcuts.motion_steps = 3
    record = render_with_lightcuts(scene)
    steps, centre = _step_triangles(record, "BoxA")
    for tris in steps:
        np.testing.assert_allclose(tris, centre, atol=1e-6)
    scene.render.use_motion_blur = True
    bpy.data.objects["BoxA"].cycles.use_deform_motion = True
    deformed, _ = _step_triangles(render_with_lightcuts(scene), "BoxA")
    assert np.abs(deformed[0] - centre).max() > 0.3          # (with deformation the top slides)

    scene = motion_scenes.build_motion_scene("object")
    box = bpy.data.objects["BoxA"]
    box.modifiers.new("Twist", "SIMPLE_DEFORM").deform_axis = "Z"
    scene.lightcuts.motion_steps = 3
    on, _ = _step_triangles(render_with_lightcuts(scene), "BoxA")
    box.cycles.use_deform_motion = False
    record = render_with_lightcuts(scene)
    off, centre = _step_triangles(record, "BoxA")
    for a, b in zip(on, off):
        np.testing.assert_allclose(b, a, atol=2e-5)
    assert np.abs(off[0] - centre).max() > 0.1               # (it moves)
    assert not any("Deformation Blur" in m for level, m in record["reports"]), record["reports"]


def test_esc_while_the_shutter_times_export_stops_and_restores_the_frame(addon, monkeypatch):
    from lightcuts_addon import engine
    scene = motion_scenes.build_motion_scene("object")
    scene.lightcuts.motion_steps = 8
    calls = []

    def test_break(self):
        calls.append(1)
        return len(calls) > 2          # during the export of the shutter times

    monkeypatch.setattr(engine.LightcutsRenderEngine, "cancel_requested", test_break)
    record = render_with_lightcuts(scene)
    assert record["cancelled"] and record["result"] is None
    assert scene.frame_current == motion_scenes.FRAME and scene.frame_subframe == 0.0
    monkeypatch.undo()
    record = render_with_lightcuts(scene)
    assert not record["cancelled"] and record["stats"].motion_steps == 8


def test_the_shutter_curve_shapes_the_times(addon):
    """Blender's Shutter Curve as the time density (Cycles' inverted CDF):
    a ramp 0 -> 1 over the shutter puts tau_k at sqrt((k + 1/2) / K)."""
    from lightcuts_addon.export.motion import shutter_curve, shutter_offsets
    scene = motion_scenes.build_motion_scene("object")    # START, 0.8 frames
    assert shutter_curve(scene.render) is None             # (Blender's default: flat)
    np.testing.assert_allclose(shutter_offsets(scene, 4)[0], (np.arange(4) + 0.5) / 4 * 0.8)
    mapping = scene.render.motion_blur_shutter_curve
    points = mapping.curves[0].points
    while len(points) > 2:
        points.remove(points[1])
    points[0].location = (0.0, 0.0)
    points[1].location = (1.0, 1.0)
    points[0].handle_type = points[1].handle_type = "VECTOR"
    mapping.update()
    offsets, delta = shutter_offsets(scene, 8)
    assert delta == pytest.approx(0.4)
    np.testing.assert_allclose(offsets, np.sqrt((np.arange(8) + 0.5) / 8) * 0.8, atol=2e-3)


def test_an_object_hidden_at_the_centre_appears_in_its_times(addon):
    """BoxA rendered until frame 2 only (hide_render keyed at 2): hidden at
    the shutter's centre (frame 2, CENTER), it is in the times before; its
    material is not in the main export, so those times are exported in
    full (export_step cannot)."""
    scene = motion_scenes.build_motion_scene("camera")
    box = bpy.data.objects["BoxA"]
    box.hide_render = False
    box.keyframe_insert("hide_render", frame=1)
    box.hide_render = True
    box.keyframe_insert("hide_render", frame=2)
    scene.frame_set(motion_scenes.FRAME)
    scene.lightcuts.motion_steps = 4
    record = render_with_lightcuts(scene)
    assert record["error"] is None and record["stats"].motion_steps == 4
    main, steps = record["scene"], record["motion"].steps
    assert "BoxA" not in main.object_names
    present = ["BoxA" in s.object_names for s in steps]
    assert present == [True, True, False, False], present
    assert record["motion_full_exports"] == 2


def test_light_sets_groups_and_passes_under_motion_blur(addon):
    """Light linking, a light group and data passes with motion blur: every
    time keeps the main export's light sets, the groups sum to the image,
    the passes are written."""
    scene = motion_scenes.build_motion_scene("object")
    receivers = bpy.data.collections.new("Lit")
    scene.collection.children.link(receivers)
    receivers.objects.link(bpy.data.objects["Floor"])
    bpy.data.objects["PointWarm"].light_linking.receiver_collection = receivers
    bpy.ops.scene.view_layer_add_lightgroup(name="Warm")
    bpy.data.objects["PointWarm"].lightgroup = "Warm"
    layer = bpy.context.view_layer
    layer.use_pass_z = True
    layer.use_pass_cryptomatte_object = True
    scene.lightcuts.motion_steps = 3
    scene.lightcuts.error = 0.0
    record = render_with_lightcuts(scene)
    main, steps = record["scene"], record["motion"].steps
    assert main.light_set_receivers is not None
    for step in steps:
        for name in ("light_set_omni", "light_set_flags", "light_set_receivers", "light_set_group"):
            np.testing.assert_array_equal(getattr(step, name), getattr(main, name), err_msg=name)
    result = record["result"]
    assert result.light_groups is not None and result.aovs.depth is not None
    assert result.aovs.crypto_object is not None
    assert np.abs(result.light_groups.sum(axis=2) - result.radiance).max() > 0   # (one group: not all light)
    warm = result.light_groups[..., 0, :]
    assert warm.max() > 0


def test_the_motion_export_holds_no_second_copy_during_the_render(addon, monkeypatch):
    """In worker processes, while shutter time k renders, the exported
    steps 0..k and the main export at the shutter's centre are freed (weak
    references to their Scenes and moved vertices dead: step k's arrays
    are the views of its Renderer's blocks, core_render_motion gives the
    steps up, the earlier ones dropped), the later steps alive; the image
    is the one of a render that keeps the export (KEEP_EXPORT)."""
    import gc
    import weakref

    from lightcuts_addon import engine
    from lightcuts_addon.export import motion as export_motion_module
    from lightcuts_core import motion as core_motion, shared_arrays
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 256)    # (the test scene is small)
    scene = motion_scenes.build_motion_scene("object")
    scene.lightcuts.motion_steps, scene.lightcuts.error = 4, 0.0
    scene.lightcuts.threads, scene.lightcuts.tile_size, scene.lightcuts.use_visibility_grid = 2, 16, False
    refs, during = {}, []
    real_export = export_motion_module.export_motion

    def export_motion(*args, **kwargs):
        out = real_export(*args, **kwargs)
        refs["main"] = [weakref.ref(out.main.scene), weakref.ref(out.main.scene.tri_vertices)]
        for k, s in enumerate(out.motion.steps):
            refs[k] = [weakref.ref(s), weakref.ref(s.tri_vertices)]
        return out

    real_render = core_motion.render_motion

    def render_motion(motion, settings, progress=None, **kwargs):
        def watched(fraction, tile=None):
            if tile is None:
                gc.collect()
                during.append((max(int(np.ceil(fraction * 4 - 1e-9)) - 1, 0),    # (the time k rendering)
                               sorted((k for k, r in refs.items() if any(x() is not None for x in r)), key=str)))
            return progress(fraction, tile) if progress is not None else None
        return real_render(motion, settings, progress=watched, **kwargs)

    monkeypatch.setattr(export_motion_module, "export_motion", export_motion)
    monkeypatch.setattr(core_motion, "render_motion", render_motion)
    monkeypatch.setattr(engine, "KEEP_EXPORT", False)
    record = render_with_lightcuts(scene)
    assert record["stats"].workers == "2 processes" and record["stats"].motion_steps == 4
    assert {k for k, _ in during} == {0, 1, 2, 3}
    for k, alive in during:
        assert alive == list(range(k + 1, 4)), (k, alive)
    given_up = record["result"].radiance.copy()
    monkeypatch.setattr(engine, "KEEP_EXPORT", True)
    record = render_with_lightcuts(scene)
    assert len(record["motion"].steps) == 4
    np.testing.assert_array_equal(record["result"].radiance, given_up)
