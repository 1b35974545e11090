"""The viewport's Rendered shading below view_draw (addon/viewport.py): the
region camera against Blender's own view3d_utils, the cached export and its
incremental updates from depsgraph.updates, and the material/light previews
through the engine."""

import dataclasses
import math
from types import SimpleNamespace

import bpy
import numpy as np
import pytest
from bpy_extras import view3d_utils
from mathutils import Matrix, Vector

from blender_scenes import add_point_light, basic_scene, diffuse_material, render_lightcuts

from lightcuts_core.camera import generate_rays, look_at
from lightcuts_core.render import render


def _perspective(lens_tan_x, aspect, near, far):
    """A window matrix as Blender builds it for a perspective view:
    x_ndc = x / (-z tan), clip planes near/far."""
    p = np.zeros((4, 4))
    p[0, 0] = 1 / lens_tan_x
    p[1, 1] = aspect / lens_tan_x
    p[2, 2], p[2, 3] = -(far + near) / (far - near), -2 * far * near / (far - near)
    p[3, 2] = -1
    return p


def _ortho(half_x, aspect, near, far):
    p = np.eye(4)
    p[0, 0] = 1 / half_x
    p[1, 1] = aspect / half_x
    p[2, 2], p[2, 3] = -2 / (far - near), -(far + near) / (far - near)
    return p


def _rv3d(view, window, view_perspective, distance=10.0):
    view, window = Matrix(view.tolist()), Matrix(window.tolist())
    return SimpleNamespace(view_matrix=view, window_matrix=window, perspective_matrix=window @ view,
                           is_perspective=abs(window[3][3]) < 0.5, view_perspective=view_perspective,
                           view_distance=distance)


def _check_rays(viewport, region, rv3d, view, atol=1e-5):
    """The rays of the viewport's camera through pixel centres of its rect
    against region_2d_to_vector_3d / region_2d_to_origin_3d."""
    from lightcuts_core.scene import Scene
    x0, y0, x1, y1 = view.rect
    cam = view.camera()
    w, h = cam["width"], cam["height"]
    assert (w, h) == (x1 - x0, y1 - y0)
    us = np.unique(np.linspace(0, w - 1, 9).round().astype(int))
    vs = np.unique(np.linspace(0, h - 1, 7).round().astype(int))
    uu, vv = np.meshgrid(us, vs)
    px, py = uu.ravel() + 0.5, vv.ravel() + 0.5           # core pixels, rows from the top
    dummy = Scene(tri_vertices=np.zeros((1, 3, 3)), tri_normals=np.zeros((1, 3, 3)),
                  tri_material=np.zeros(1), mat_diffuse=np.zeros((1, 3)), mat_specular=np.zeros((1, 3)),
                  mat_exponent=np.zeros(1), **cam)
    origin, direction = generate_rays(dummy, px, py)
    for o, d, u, v in zip(origin, direction, px, py):
        coord = (x0 + u, y0 + (h - v))                       # region pixels, bottom-up
        want_d = np.array(view3d_utils.region_2d_to_vector_3d(region, rv3d, coord))
        want_o = np.array(view3d_utils.region_2d_to_origin_3d(region, rv3d, coord))
        np.testing.assert_allclose(d, want_d, atol=atol)
        if rv3d.is_perspective:
            np.testing.assert_allclose(o, want_o, atol=atol * max(1.0, np.abs(want_o).max()))
        else:  # the same line: Blender's origin is another point of it
            off = o - want_o
            perp = off - off.dot(want_d) * want_d
            assert np.abs(perp).max() < atol * max(1.0, np.abs(want_o).max())


def test_factory_viewport_rays(addon):
    """The real RegionView3D of Blender's startup file (camera view)."""
    from lightcuts_addon.viewport import region_view
    bpy.ops.wm.read_factory_settings()
    screen = bpy.data.screens["Layout"]
    area = next(a for a in screen.areas if a.type == 'VIEW_3D')
    region = next(r for r in area.regions if r.type == 'WINDOW')
    space = area.spaces[0]
    rv3d = space.region_3d
    view = region_view(region, rv3d, space, bpy.context.scene)
    assert view.rect == (0, 0, region.width, region.height)
    # This view clips at 0.01-1000 m: its single-precision matrices (as
    # stored, and as mathutils inverts them) fix a ray only to ~1e-4 (the
    # stored perspective matrix and window @ view, both rounded to float32,
    # give rays 3e-5 apart); the views of the other tests clip at 0.1-100 m
    # and match view3d_utils to 1e-5.
    _check_rays(None, region, rv3d, view, atol=3e-4)



@pytest.mark.parametrize("kind", ["persp", "ortho"])
def test_free_view_rays(addon, empty_scene, kind):
    from lightcuts_addon.viewport import region_view
    region = SimpleNamespace(width=320, height=180)
    view = np.linalg.inv(look_at((3.0, -6.0, 2.5), (0.0, 0.5, 0.8)))
    if kind == "persp":
        window = _perspective(0.6, 320 / 180, 0.1, 100.0)
    else:
        window = _ortho(4.0, 320 / 180, -50.0, 50.0)
    rv3d = _rv3d(view, window, kind.upper())
    space = SimpleNamespace(use_render_border=False)
    _check_rays(None, region, rv3d, region_view(region, rv3d, space, empty_scene))
    # the viewport's own render region (Ctrl+B)
    space = SimpleNamespace(use_render_border=True, render_border_min_x=0.2, render_border_min_y=0.1,
                            render_border_max_x=0.7, render_border_max_y=0.6)
    v = region_view(region, rv3d, space, empty_scene)
    assert v.rect == (64, 18, 224, 108)
    _check_rays(None, region, rv3d, v)


def _camera_view(scene, region_w, region_h, zoom=1.0):
    """Blender's matrices of a camera view: the camera's projection for the
    region (calc_matrix_camera), zoomed out as the viewport does."""
    cam = scene.camera
    dg = bpy.context.evaluated_depsgraph_get()
    window = np.array(cam.calc_matrix_camera(dg, x=region_w, y=region_h))
    window[0, :] /= zoom
    window[1, :] /= zoom
    view = np.array(cam.matrix_world.inverted())
    return _rv3d(view, window, 'CAMERA')


@pytest.mark.parametrize("cam_type", ["PERSP", "ORTHO"])
def test_camera_view_with_shift_and_border(addon, empty_scene, cam_type):
    from lightcuts_addon.viewport import region_view
    basic_scene(empty_scene)
    cam = empty_scene.camera.data
    cam.type = cam_type
    cam.shift_x, cam.shift_y = 0.15, -0.1
    cam.ortho_scale = 9.0
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 64, 48
    region = SimpleNamespace(width=300, height=200)
    rv3d = _camera_view(empty_scene, 300, 200, zoom=1.3)
    space = SimpleNamespace(use_render_border=False)
    view = region_view(region, rv3d, space, empty_scene)
    assert view.rect == (0, 0, 300, 200)
    _check_rays(None, region, rv3d, view, atol=2e-5)
    r = empty_scene.render
    r.use_border = True
    r.border_min_x, r.border_min_y, r.border_max_x, r.border_max_y = 0.25, 0.1, 0.75, 0.6
    view = region_view(region, rv3d, space, empty_scene)
    x0, y0, x1, y1 = view.rect
    assert 0 < x0 < x1 < 300 and 0 < y0 < y1 < 200 and (x1 - x0) < 0.5 * 300
    _check_rays(None, region, rv3d, view, atol=2e-5)


@pytest.mark.parametrize("cam_type", ["PERSP", "ORTHO"])
def test_camera_view_is_the_f12_camera(addon, empty_scene, cam_type):
    """A camera view whose region is the render size gives the F12 rays."""
    from lightcuts_addon.export.camera import export_camera
    from lightcuts_addon.viewport import RegionView
    from lightcuts_core.scene import Scene
    basic_scene(empty_scene)
    cam = empty_scene.camera.data
    cam.type, cam.shift_x, cam.shift_y, cam.sensor_fit = cam_type, -0.1, 0.05, 'VERTICAL'
    w, h = 64, 48
    rv3d = _camera_view(empty_scene, w, h)
    view = RegionView(w, h, np.array(rv3d.view_matrix), np.array(rv3d.window_matrix), (0, 0, w, h))
    f12, _ = export_camera(bpy.context.evaluated_depsgraph_get().scene, w, h)
    geom = dict(tri_vertices=np.zeros((1, 3, 3)), tri_normals=np.zeros((1, 3, 3)), tri_material=np.zeros(1),
                mat_diffuse=np.zeros((1, 3)), mat_specular=np.zeros((1, 3)), mat_exponent=np.zeros(1))
    ys, xs = np.divmod(np.arange(w * h), w)
    o_ref, d_ref = generate_rays(Scene(**geom, **f12), xs + 0.5, ys + 0.5)
    o, d = generate_rays(Scene(**geom, **view.camera()), xs + 0.5, ys + 0.5)
    np.testing.assert_allclose(d, d_ref, atol=1e-5)
    off = (o - o_ref).astype(np.float64)
    perp = off - (off * d_ref).sum(1, keepdims=True) * d_ref
    assert np.abs(perp).max() < 1e-5


# -- the cached export and the session ---------------------------------------------------
def _room(scene):
    floor, box = basic_scene(scene)
    floor.data.materials.append(diffuse_material("FloorMat", (0.6, 0.6, 0.6)))
    box.data.materials.append(diffuse_material("BoxMat", (0.8, 0.3, 0.2)))
    scene.lightcuts.tile_size = 32
    scene.lightcuts.use_processes = False
    scene.lightcuts.use_visibility_grid = False
    scene.lightcuts.error = scene.lightcuts.viewport_error
    scene.render.resolution_x, scene.render.resolution_y = 48, 36
    bpy.context.evaluated_depsgraph_get()
    return floor, box


def test_viewport_export_is_the_f12_export(addon, empty_scene):
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_addon.viewport import ViewportExport
    floor, box = _room(empty_scene)
    add_point_light(empty_scene, location=(-2, 1, 3), name="Second")
    # light sets (lightcuts_core.lightsets): Ray Visibility, linking, a group
    second = bpy.data.objects["Second"]
    box.visible_shadow = False
    second.data.use_shadow = False
    receivers = bpy.data.collections.new("Receivers")
    receivers.objects.link(floor)
    second.light_linking.receiver_collection = receivers
    bpy.ops.scene.view_layer_add_lightgroup(name="Key")
    second.lightgroup = "Key"
    # an Indirect Only collection: hidden from camera rays in the viewport
    # as in F12 (Cycles' viewport syncs objects through the same
    # blender/object.cpp code as F12: no preview condition on it)
    bounce = bpy.data.collections.new("Bounce")
    empty_scene.collection.children.link(bounce)
    empty_scene.collection.objects.unlink(box)
    bounce.objects.link(box)
    bpy.context.view_layer.layer_collection.children["Bounce"].indirect_only = True
    mat = bpy.data.materials["BoxMat"]                 # a textured colour
    nodes = mat.node_tree.nodes
    checker = nodes.new('ShaderNodeTexChecker')
    mat.node_tree.links.new(checker.outputs["Color"], nodes["Diffuse BSDF"].inputs["Color"])
    dg = bpy.context.evaluated_depsgraph_get()
    f12 = export_scene(dg).scene
    assert any(f12.mat_program)
    assert f12.light_set_receivers is not None and f12.light_group_names == ("Key",)
    from lightcuts_core.lightsets import OBJECT_CAMERA
    vis = dict(zip(f12.object_names, f12.object_visibility))
    assert not vis["Box"] & OBJECT_CAMERA and vis["Floor"] & OBJECT_CAMERA, vis
    camera = {k: getattr(f12, k) for k in ("camera_to_world", "camera_type", "camera_fov", "width",
                                            "height", "clip_start", "clip_end", "camera_shift")}
    mine = ViewportExport(dg, empty_scene.lightcuts).scene(camera)
    def same(a, b, name):
        if isinstance(a, dict):
            assert isinstance(b, dict) and a.keys() == b.keys(), name
            for k in a:
                same(a[k], b[k], f"{name}[{k!r}]")
        elif isinstance(a, (list, tuple)) and any(isinstance(x, (np.ndarray, dict, list, tuple)) for x in a):
            assert isinstance(b, (list, tuple)) and len(a) == len(b), name
            for i, (x, y) in enumerate(zip(a, b)):
                same(x, y, f"{name}[{i}]")
        elif isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=name)
        elif dataclasses.is_dataclass(a):
            for f in dataclasses.fields(a):
                same(getattr(a, f.name), getattr(b, f.name), f"{name}.{f.name}")
        else:
            assert a == b, name

    for f in dataclasses.fields(f12):
        same(getattr(f12, f.name), getattr(mine, f.name), f.name)


class _Viewport:
    """A ViewportState fed by depsgraph_update_post, as view_update is."""

    def __init__(self, scene, width=48, height=36):
        from lightcuts_addon.viewport import RegionView, ViewportState
        self.redraws = 0
        self.state = ViewportState(redraw=self._redraw)
        dg = bpy.context.evaluated_depsgraph_get()
        self.state.update(dg)
        cam = scene.camera
        window = np.array(cam.calc_matrix_camera(dg, x=width, y=height))
        self.view = RegionView(width, height, np.array(cam.matrix_world.inverted()), window,
                               (0, 0, width, height))
        self.state.set_view(self.view)
        bpy.app.handlers.depsgraph_update_post.append(self._handler)

    def _redraw(self):
        self.redraws += 1

    def _handler(self, scene, depsgraph):
        self.state.update(depsgraph)

    def final(self, generation=None):
        s = self.state.session
        want = s.generation if generation is None else generation
        p = s.wait(lambda p: p.final and p.generation == want, timeout=120)
        assert p is not None, (s.error, self.state.error)
        return p

    def close(self):
        bpy.app.handlers.depsgraph_update_post.remove(self._handler)
        self.state.free()


def _expected(vp):
    """The same scene rendered at once (no session)."""
    scene = vp.state.export.scene(vp.view.camera())
    return render(scene, dataclasses.replace(vp.state.settings, visibility_grid=False)).radiance


def test_incremental_updates(addon, empty_scene):
    floor, box = _room(empty_scene)
    light = empty_scene.objects["Light"]
    vp = _Viewport(empty_scene)
    try:
        first = vp.final()
        assert vp.redraws >= len(vp.state.session.strides)  # one per pass
        np.testing.assert_array_equal(first.image[..., :3], _expected(vp))
        stats, counts = vp.state.session.stats, vp.state.export.counts
        assert (stats.bvh_builds, counts["geometry"], counts["lights"]) == (1, 1, 1), (stats, counts)

        light.location.x += 1.5                     # a light moves
        bpy.context.evaluated_depsgraph_get().update()
        moved = vp.final()
        assert moved.generation >= 1
        assert stats.bvh_builds == 1 and counts["geometry"] == 1 and counts["lights"] == 2
        assert stats.forest_builds == 2
        np.testing.assert_array_equal(moved.image[..., :3], _expected(vp))
        assert not np.array_equal(moved.image, first.image)

        light.data.energy *= 2                     # a light is edited
        bpy.context.evaluated_depsgraph_get().update()
        brighter = vp.final()
        assert stats.bvh_builds == 1 and counts["lights"] == 3
        np.testing.assert_allclose(brighter.image[..., :3], 2 * moved.image[..., :3], rtol=1e-4, atol=1e-6)

        mat = bpy.data.materials["BoxMat"]          # a material is edited
        mat.node_tree.nodes["Diffuse BSDF"].inputs["Color"].default_value = (0.1, 0.9, 0.1, 1.0)
        bpy.context.evaluated_depsgraph_get().update()
        painted = vp.final()
        assert stats.bvh_builds == 1 and counts["geometry"] == 1 and counts["materials"] >= 1
        np.testing.assert_array_equal(painted.image[..., :3], _expected(vp))

        box.location.x += 0.7                       # an object moves: its triangles alone, a new BVH
        bpy.context.evaluated_depsgraph_get().update()
        shifted = vp.final()
        assert stats.bvh_builds == 2 and counts["geometry"] == 1 and counts["objects"] == 1
        np.testing.assert_array_equal(shifted.image[..., :3], _expected(vp))
        from lightcuts_addon.export.scene import export_scene
        f12 = export_scene(bpy.context.evaluated_depsgraph_get()).scene
        mine = vp.state.export
        def rows(v, m, o, names):  # triangles as sorted rows (the order differs)
            key = np.c_[v.reshape(len(v), -1), m, np.array(names)[o] == "Box"]
            return key[np.lexsort(key.T[::-1])]
        np.testing.assert_array_equal(
            rows(mine.tri_vertices, mine.tri_material, mine._objects["tri_object"],
                 mine._objects["object_names"]),
            rows(f12.tri_vertices, f12.tri_material, f12.tri_object, f12.object_names))

        mesh = box.data                              # geometry edited: everything again
        mesh.vertices[0].co.z -= 0.2
        mesh.update()
        bpy.context.evaluated_depsgraph_get().update()
        edited = vp.final()
        assert stats.bvh_builds == 3 and counts["geometry"] == 2 and counts["objects"] == 1
        np.testing.assert_array_equal(edited.image[..., :3], _expected(vp))
    finally:
        vp.close()
    assert vp.state.session is None


def test_camera_view_final_pass_equals_f12(addon, empty_scene):
    _room(empty_scene)
    vp = _Viewport(empty_scene, 48, 36)
    try:
        final = vp.final()
    finally:
        vp.close()
    f12 = render_lightcuts()
    assert f12["error"] is None
    ref = f12["result"].radiance
    got = final.image[..., :3]
    assert got.shape == ref.shape
    # the rays agree to 1e-5 (test_camera_view_is_the_f12_camera): the same
    # image but for pixels whose ray grazes an edge
    close = np.isclose(got, ref, rtol=1e-4, atol=1e-5).all(-1)
    assert close.mean() > 0.995
    assert abs(got.mean() - ref.mean()) < 1e-3 * ref.mean()


def test_view_change_restarts_and_errors_are_shown(addon, empty_scene):
    from lightcuts_addon.viewport import RegionView
    _room(empty_scene)
    vp = _Viewport(empty_scene)
    try:
        vp.final()
        v = vp.view
        wider = RegionView(60, 36, v.view_matrix, v.window_matrix, (0, 0, 60, 36))
        vp.state.set_view(wider)
        p = vp.final()
        assert p.image.shape[:2] == (36, 60) and vp.state.session.stats.bvh_builds == 1
        assert "done" in vp.state.status()
        empty_scene.objects["Light"].hide_render = True   # no light left: an error, no crash
        empty_scene.objects["Light"].data.energy = 0.0
        bpy.context.evaluated_depsgraph_get().update()
        assert vp.state.error and "light" in vp.state.error.lower()
        assert "light" in vp.state.status().lower()
    finally:
        vp.close()


@pytest.mark.parametrize("where", ["moved object", "material", "full export"])
def test_an_unexpected_exception_in_a_partial_export_is_reported(addon, empty_scene, monkeypatch, capsys, where):
    """A bug in a (partial) export is not dropped: the status names what
    was being exported and the exception, the traceback is on the console,
    and once the bug is gone the next update exports everything again and
    renders what F12's export gives."""
    import lightcuts_addon.viewport as viewport
    from lightcuts_addon.export import materials
    floor, box = _room(empty_scene)
    vp = _Viewport(empty_scene)
    try:
        vp.final()
        assert vp.state.error is None
        export_meshes, index = viewport.export_meshes, materials.MaterialTable.index

        def broken_meshes(depsgraph, table, *args, **kwargs):
            if where == "full export" or isinstance(depsgraph, viewport._OnlyObjects):
                for inst in depsgraph.object_instances:
                    if inst.object.name == "Box":
                        raise AttributeError("'Object' object has no attribute 'made_up'")
            return export_meshes(depsgraph, table, *args, **kwargs)

        def broken_index(self, material):
            if material is not None and material.name == "BoxMat":
                raise AttributeError("'Material' object has no attribute 'made_up'")
            return index(self, material)

        monkeypatch.setattr(viewport, "export_meshes", broken_meshes)
        monkeypatch.setattr(materials.MaterialTable, "index", broken_index)
        capsys.readouterr()
        if where == "material":
            bpy.data.materials["BoxMat"].node_tree.nodes["Diffuse BSDF"].inputs["Color"].default_value = (
                0.1, 0.9, 0.1, 1.0)
            expected = "exporting material 'BoxMat' failed: AttributeError"
        elif where == "moved object":
            box.location.x += 0.5
            expected = "exporting the moved object 'Box' failed: AttributeError"
        else:
            box.data.vertices[0].co.z -= 0.2          # a mesh edit: the full export
            box.data.update()
            expected = "exporting object 'Box' failed: AttributeError"
        bpy.context.evaluated_depsgraph_get().update()
        err = capsys.readouterr().err
        assert vp.state.error is not None and expected in vp.state.error, vp.state.error
        assert "made_up" in vp.state.error and expected in vp.state.status()
        assert f"Lightcuts viewport: {expected.split(' failed')[0]} failed" in err
        assert "Traceback (most recent call last)" in err and "AttributeError" in err, err
        assert vp.state.export is None                  # (half updated: dropped)

        monkeypatch.undo()                              # the bug fixed: the next edit recovers
        floor.location.z += 0.0                        # (any update)
        box.location.x += 0.1
        bpy.context.evaluated_depsgraph_get().update()
        assert vp.state.error is None and vp.state.export is not None
        recovered = vp.final()
        np.testing.assert_array_equal(recovered.image[..., :3], _expected(vp))
    finally:
        vp.close()


def test_viewport_settings(addon, empty_scene):
    from lightcuts_addon.engine import make_settings
    from lightcuts_addon.viewport import viewport_settings
    props = empty_scene.lightcuts
    props.use_indirect = True
    s = viewport_settings(props)
    assert s.error == pytest.approx(0.05) and props.error == pytest.approx(0.02)
    assert not s.indirect and not s.visibility_grid and not s.processes
    assert make_settings(props).indirect
    props.viewport_use_indirect = True
    props.viewport_error = 0.1
    s = viewport_settings(props)
    assert s.indirect and s.error == pytest.approx(0.1)
    assert hasattr(bpy.types, "LIGHTCUTS_RENDER_PT_viewport")


@pytest.mark.parametrize("what", ["material", "light"])
def test_preview_renders_through_the_engine(addon, empty_scene, what):
    """Blender renders the preview scene (sphere, floor, lights) with the
    engine at the preview's size (asset_generate_preview renders at once
    even headless)."""
    from lightcuts_addon import engine
    if what == "material":
        item = diffuse_material("Preview", (0.2, 0.5, 0.9))
    else:
        item = bpy.data.lights.new("PreviewLight", 'AREA')
    engine.LAST_RENDER.clear()
    item.asset_generate_preview()
    record = engine.LAST_RENDER
    assert record.get("error") is None, record.get("error")
    assert not [m for level, m in record["reports"] if level == 'ERROR']
    size = tuple(item.preview.image_size)
    assert size[0] > 0 and (record["stats"].width, record["stats"].height) == size
    # the previews' own settings (engine.preview_settings) and light budgets
    assert record["stats"].error == pytest.approx(max(empty_scene.lightcuts.viewport_error,
                                                         engine.PREVIEW_ERROR))
    assert record["stats"].samples == size[0] * size[1]         # one sample, one lens sample
    assert record["stats"].lights <= 2 * engine.PREVIEW_LIGHT_BUDGET + 2 * engine.PREVIEW_EMISSION_BUDGET
    pixels = np.array(item.preview.image_pixels_float[:])
    assert pixels.size == size[0] * size[1] * 4 and pixels.max() > 0
    # no warning about Blender's preview scene (engine.preview_warnings)
    assert not [m for level, m in record["reports"] if level == 'WARNING'], record["reports"]


def test_preview_warns_about_the_previewed_material_only(addon, empty_scene):
    """A material of the user's with a node the engine does not support is
    still named in its preview; the preview scene's own materials are not."""
    from lightcuts_addon import engine
    mat = diffuse_material("Mine", (0.2, 0.5, 0.9))
    nodes = mat.node_tree.nodes
    # (a Toon BSDF: not supported, rendered as grey diffuse; Ambient Occlusion
    # is native since 63a9c32, Bevel since session 17)
    add = nodes.new('ShaderNodeAddShader')
    mat.node_tree.links.new(nodes["Diffuse BSDF"].outputs[0], add.inputs[0])
    mat.node_tree.links.new(nodes.new('ShaderNodeBsdfToon').outputs[0], add.inputs[1])
    output = next(n for n in nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    mat.node_tree.links.new(add.outputs[0], output.inputs["Surface"])
    engine.LAST_RENDER.clear()
    mat.asset_generate_preview()
    warned = [m for level, m in engine.LAST_RENDER["reports"] if level == 'WARNING']
    assert warned and all(m.startswith("Material 'Mine'") for m in warned), warned
    assert any("ShaderNodeBsdfToon" in m for m in warned), warned


def test_camera_view_of_a_panoramic_camera_renders_and_says_so(addon, empty_scene):
    """A camera view through a panoramic camera renders the region's
    projection (no error) and the status bar says F12 renders the panorama."""
    from lightcuts_addon.viewport import panoramic_note
    _room(empty_scene)
    cam = empty_scene.camera
    cam.data.type = 'PANO'
    cam.data.panorama_type = 'FISHEYE_EQUIDISTANT'
    vp = _Viewport(empty_scene, 48, 36)
    try:
        final = vp.final()
        vp.state.note = panoramic_note(SimpleNamespace(view_perspective='CAMERA'), empty_scene)
        status = vp.state.status()
    finally:
        vp.close()
    assert vp.state.error is None and final.image.shape[:2] == (36, 48)
    assert np.isfinite(final.image).all() and final.image[..., :3].max() > 0
    assert "Camera" in status and "FISHEYE_EQUIDISTANT" in status and "F12" in status
    assert panoramic_note(SimpleNamespace(view_perspective='PERSP'), empty_scene) == ""
    # F12 renders the fisheye: the corners outside its circle are black
    f12 = render_lightcuts()
    assert f12["error"] is None
    img = f12["result"].radiance
    assert img[0, 0].max() == 0 and img[-1, -1].max() == 0 and img[18, 24].max() > 0
