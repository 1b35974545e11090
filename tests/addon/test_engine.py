"""The engine is registered and selectable; settings, panels and passes."""

import bpy
import numpy as np
import pytest

from blender_scenes import basic_scene


def test_engine_registered_and_selectable(empty_scene):
    from lightcuts_addon.engine import LightcutsRenderEngine
    assert LightcutsRenderEngine.bl_idname == "LIGHTCUTS"
    assert LightcutsRenderEngine.is_registered
    scene = empty_scene
    scene.render.engine = 'BLENDER_EEVEE'
    scene.render.engine = 'LIGHTCUTS'
    assert scene.render.engine == 'LIGHTCUTS'


def test_legacy_bl_info(addon):
    assert addon.bl_info["name"] == "Lightcuts"
    assert addon.bl_info["blender"] == (4, 2, 0)


def test_settings_defaults(empty_scene):
    s = empty_scene.lightcuts
    assert s.error == pytest.approx(0.02)
    assert s.max_cut == 1000
    assert s.light_budget == 4096
    assert s.spp == 1 and s.threads == 0
    s.error = 5.0  # clamped to max
    assert s.error == pytest.approx(1.0)
    vl = empty_scene.view_layers[0].lightcuts
    assert not vl.use_pass_cut_size


def test_render_settings_mapping(empty_scene):
    pytest.importorskip("lightcuts_core.render")
    from lightcuts_addon.engine import make_settings
    props = empty_scene.lightcuts
    props.error, props.max_cut, props.spp, props.seed, props.threads = 0.05, 50, 2, 7, 1
    st = make_settings(props)
    assert (st.error, st.max_cut, st.spp, st.seed, st.threads) == (pytest.approx(0.05), 50, 2, 7, 1)
    props.threads = 0
    assert make_settings(props).threads is None
    # tiles in worker processes by default (README, Performance)
    assert props.use_processes and make_settings(props).processes
    props.use_processes = False
    assert not make_settings(props).processes
    props.use_processes = True
    # block cuts on by default, with the core's block settings (README, Extensions)
    st = make_settings(props)
    assert props.use_block_cuts and st.block_cuts
    from lightcuts_core.render import RenderSettings
    core = RenderSettings()
    assert (st.block_size, st.block_split_cut, st.block_coherence) == (
        core.block_size, core.block_split_cut, pytest.approx(core.block_coherence))
    props.block_size, props.block_split_cut, props.block_coherence = "16", 64, 0.5
    st = make_settings(props)
    assert (st.block_cuts, st.block_size, st.block_split_cut, st.block_coherence) == (
        True, 16, 64, pytest.approx(0.5))
    props.use_block_cuts = False
    assert not make_settings(props).block_cuts
    props.use_block_cuts = True
    assert st.visibility_grid  # on by default (README, Extensions)
    props.use_visibility_grid = False
    assert not make_settings(props).visibility_grid
    props.use_visibility_grid = True
    assert make_settings(props).visibility_grid
    assert props.use_adaptive_grid and make_settings(props).visibility_grid_adaptive  # on by default
    props.use_adaptive_grid = False
    assert not make_settings(props).visibility_grid_adaptive
    props.use_adaptive_grid = True
    ERROR_FLOOR_DEFAULT = RenderSettings.default("error_floor")
    assert make_settings(props).error_floor == pytest.approx(ERROR_FLOOR_DEFAULT)
    props.error_floor = 0.05
    assert make_settings(props).error_floor == pytest.approx(0.05)
    props.error_floor = ERROR_FLOOR_DEFAULT
    props.use_lower_bounds = True
    # block cuts on too: the core's one rule applies (per-pixel cuts, a warning)
    st = make_settings(props)
    assert st.lower_bounds and st.block_cuts
    resolved, notes = st.resolve()
    assert resolved.lower_bounds and not resolved.block_cuts and notes
    props.use_block_cuts = False
    assert make_settings(props).lower_bounds and not make_settings(props).resolve()[1]


def test_properties_take_the_core_defaults_and_ranges(addon):
    """scene.lightcuts reads its defaults and hard ranges from the core's
    RenderSettings (lightcuts_core/settings.py), the one home of both."""
    from lightcuts_core.settings import RenderSettings
    rna = bpy.types.Scene.bl_rna.properties["lightcuts"].fixed_type.properties
    names = {"error": "error", "max_cut": "max_cut", "spp": "spp", "seed": "seed", "tile_size": "tile_size",
             "threads": "threads", "use_processes": "processes", "use_block_cuts": "block_cuts",
             "use_visibility_grid": "visibility_grid", "use_lower_bounds": "lower_bounds",
             "use_indirect": "indirect", "indirect_bounces": "indirect_bounces", "vpl_budget": "vpl_count",
             "vpl_clamp": "vpl_clamp", "vpl_compensation": "vpl_compensation",
             "block_split_cut": "block_split_cut",
             "block_coherence": "block_coherence", "lens_samples": "lens_samples",
             "motion_steps": "motion_steps",
             "glossy_samples": "glossy_samples"}
    for prop, field in names.items():
        p = rna[prop]
        default = RenderSettings.default(field)
        assert p.default == pytest.approx(0 if default is None else default), prop
        lo, hi = RenderSettings.limits(field)
        if lo is not None:
            assert p.hard_min == pytest.approx(lo), prop
        if hi is not None:
            assert p.hard_max == pytest.approx(hi), prop
    assert rna["block_size"].default == str(RenderSettings.default("block_size"))


def test_builtin_panels_reused(addon):
    import bl_ui.properties_data_camera as cam
    import bl_ui.properties_data_light as light
    import bl_ui.properties_material as mat
    import bl_ui.properties_world as world
    for panel in (cam.DATA_PT_lens, cam.DATA_PT_camera, light.DATA_PT_EEVEE_light, light.DATA_PT_spot,
                  mat.EEVEE_MATERIAL_PT_surface, mat.EEVEE_MATERIAL_PT_context_material,
                  world.EEVEE_WORLD_PT_surface, world.WORLD_PT_context_world):
        assert 'LIGHTCUTS' in panel.COMPAT_ENGINES, panel.__name__
    assert 'LIGHTCUTS' not in light.DATA_PT_EEVEE_light_shadow.COMPAT_ENGINES
    from lightcuts_addon import ui
    assert ui.LIGHTCUTS_RENDER_PT_settings.COMPAT_ENGINES == {'LIGHTCUTS'}
    assert hasattr(bpy.types, "LIGHTCUTS_RENDER_PT_settings")
    for name in ("LIGHTCUTS_RENDER_PT_motion_blur", "LIGHTCUTS_RENDER_PT_motion_blur_curve",
                 "LIGHTCUTS_OBJECT_PT_motion_blur"):     # (the motion blur settings it honours)
        assert hasattr(bpy.types, name), name
    assert hasattr(bpy.types, "LIGHTCUTS_VIEWLAYER_PT_passes")


def test_unregister_restores_panels(addon):
    import bl_ui.properties_data_light as light
    addon.unregister()
    try:
        assert 'LIGHTCUTS' not in light.DATA_PT_EEVEE_light.COMPAT_ENGINES
        assert not hasattr(bpy.types.Scene, "lightcuts")
    finally:
        addon.register()
    assert 'LIGHTCUTS' in light.DATA_PT_EEVEE_light.COMPAT_ENGINES


def test_pass_toggles_reach_the_compositor(empty_scene):
    scene = empty_scene
    basic_scene(scene)
    ng = bpy.data.node_groups.new("Comp", 'CompositorNodeTree')
    scene.compositing_node_group = ng
    rl = ng.nodes.new('CompositorNodeRLayers')
    outputs = {s.name for s in rl.outputs if s.enabled}
    assert "Cut Size" not in outputs
    vl = scene.view_layers[0].lightcuts
    vl.use_pass_cut_size = True
    vl.use_pass_shadow_rays = True
    vl.use_pass_error_bound = True
    vl.use_pass_direct = True
    outputs = {s.name for s in rl.outputs if s.enabled}
    assert {"Cut Size", "Shadow Rays", "Error Bound", "Direct"} <= outputs
    vl.use_pass_shadow_rays = False
    outputs = {s.name for s in rl.outputs if s.enabled}
    assert "Shadow Rays" not in outputs and "Cut Size" in outputs


def test_progressive_tiles_are_written(empty_scene, monkeypatch):
    """When the core hands the partial result to progress(), each finished
    tile is written (begin_result/end_result on the tile's rectangle)."""
    pytest.importorskip("lightcuts_core.render")
    from lightcuts_addon import engine
    from lightcuts_core.render import Tile
    basic_scene(empty_scene)
    real = engine.core_render
    regions = []

    def core_with_partials(scene, settings, progress=None, cancel=None):
        result = real(scene, settings)
        tiles = [Tile(0, 0, 24, 18), Tile(24, 0, 48, 18), Tile(0, 18, 48, 36)]
        for i, tile in enumerate(tiles):
            progress((i + 1) / len(tiles), tile, result)
        return result

    original_write = engine.LightcutsRenderEngine._write

    def spy(self, result, layer_name, pass_names, width, height, region):
        regions.append(region)
        return original_write(self, result, layer_name, pass_names, width, height, region)

    monkeypatch.setattr(engine, "core_render", core_with_partials)
    monkeypatch.setattr(engine.LightcutsRenderEngine, "_write", spy)
    from blender_scenes import render_lightcuts
    record = render_lightcuts(empty_scene)
    assert record["error"] is None
    assert regions == [(0, 0, 24, 18), (24, 0, 48, 18), (0, 18, 48, 36), None]


@pytest.mark.parametrize("crop", [False, True])
def test_border_render_writes_the_region(empty_scene, tmp_path, crop):
    oiio = pytest.importorskip("OpenImageIO")
    pytest.importorskip("lightcuts_core.render")
    from lightcuts_addon import engine
    scene = empty_scene
    basic_scene(scene)
    r = scene.render
    r.use_border = True
    r.use_crop_to_border = crop
    r.border_min_x, r.border_max_x = 0.25, 0.75
    r.border_min_y, r.border_max_y = 0.5, 1.0  # the top half
    r.image_settings.file_format = 'OPEN_EXR'
    r.image_settings.color_depth = '32'
    scene.lightcuts.use_block_cuts = False  # (block cuts: equal inside blocks, tests/core/test_region.py)
    r.use_border = False
    bpy.ops.render.render()
    full = engine.LAST_RENDER["result"]
    r.use_border = True
    r.filepath = str(tmp_path / "border.exr")
    bpy.ops.render.render(write_still=True)
    record = engine.LAST_RENDER
    assert record["error"] is None, record["reports"]
    # only the region is rendered: no cut, no shadow ray outside it
    region = record["result"]
    inside = np.zeros((36, 48), bool)
    inside[0:18, 12:36] = True
    assert record["stats"].pixels == 24 * 18
    assert np.all(region.cut_size[~inside] == 0) and np.all(region.shadow_rays[~inside] == 0)
    assert np.all(region.cut_size[inside & (full.alpha > 0)] > 0)
    assert record["stats"].shadow_rays < full.stats.shadow_rays
    img = oiio.ImageBuf(str(tmp_path / "border.exr"))
    spec = img.spec()
    pixels = img.get_pixels(oiio.FLOAT).reshape(spec.height, spec.width, -1)
    want = full.radiance[0:18, 12:36]     # the full frame's pixels
    np.testing.assert_array_equal(region.radiance[0:18, 12:36], want)
    if crop:
        assert (spec.width, spec.height) == (24, 18)
        np.testing.assert_allclose(pixels[..., :3], want, rtol=1e-5, atol=1e-6)
    else:
        assert (spec.width, spec.height) == (48, 36)
        np.testing.assert_allclose(pixels[0:18, 12:36, :3], want, rtol=1e-5, atol=1e-6)
        assert np.all(pixels[18:, :, :3] == 0)


def test_worker_processes_render_in_blender_and_a_failure_is_reported(empty_scene, monkeypatch):
    """With two threads the tiles render in worker processes (started from
    the Python that runs Blender); when they cannot start, the render still
    finishes in threads and Blender's report says why."""
    pytest.importorskip("lightcuts_core.render")
    import sys
    from blender_scenes import render_lightcuts
    from lightcuts_core import workers
    basic_scene(empty_scene)
    props = empty_scene.lightcuts
    props.threads, props.tile_size, props.use_visibility_grid = 2, 16, False
    record = render_lightcuts(empty_scene)
    assert record["error"] is None
    assert record["stats"].workers == "2 processes"
    assert not [m for level, m in record["reports"] if level == 'WARNING']
    in_workers = record["result"].radiance.copy()

    workers.close_shared_pool()
    monkeypatch.setattr(sys, "executable", "")
    record = render_lightcuts(empty_scene)
    assert record["error"] is None and record["stats"].workers == "2 threads"
    warnings = [m for level, m in record["reports"] if level == 'WARNING']
    assert len(warnings) == 1 and "rendered in threads, not in worker processes" in warnings[0]
    np.testing.assert_array_equal(record["result"].radiance, in_workers)
    monkeypatch.undo()

    props.use_processes = False
    record = render_lightcuts(empty_scene)
    assert record["stats"].workers == "2 threads" and not record["result"].warnings
    np.testing.assert_array_equal(record["result"].radiance, in_workers)


@pytest.mark.parametrize("keep", [False, True])
def test_no_copy_of_the_scene_is_kept_after_a_render(empty_scene, monkeypatch, keep):
    """After a render the engine holds no reference to the exported scene
    (LAST_RENDER keeps the result, stats and times that lightcuts-render
    reads; the scene's arrays go with the render): the exported Scene is
    collected once the render is done. KEEP_EXPORT (the add-on tests'
    switch) keeps it."""
    import gc
    import weakref

    pytest.importorskip("lightcuts_core.render")
    from lightcuts_addon import engine
    from lightcuts_addon.export import scene as export_module
    basic_scene(empty_scene)
    exported = []
    real = export_module.export_scene

    def export_scene(*args, **kwargs):
        out = real(*args, **kwargs)
        exported.append(weakref.ref(out.scene))
        return out

    monkeypatch.setattr(export_module, "export_scene", export_scene)
    monkeypatch.setattr(engine, "KEEP_EXPORT", keep)
    from blender_scenes import render_lightcuts
    record = render_lightcuts(empty_scene)
    gc.collect()
    assert record["error"] is None and record["result"] is not None and record["stats"].pixels == 48 * 36
    assert len(exported) == 1
    if keep:
        assert record["scene"] is exported[0]()
    else:
        assert record["scene"] is None and record["motion"] is None
        assert exported[0]() is None, gc.get_referrers(exported[0]())


def test_the_export_holds_no_second_copy_during_the_render(empty_scene, monkeypatch):
    """During a render in worker processes the exported scene's arrays are
    the read-only views of the Renderer's shared blocks (core_render gives
    them up: render(give_up_scene=True)): its own copies are freed (weak
    references dead) while the tiles render; the image is the same as when
    the export keeps its arrays."""
    import gc
    import weakref

    pytest.importorskip("lightcuts_core.render")
    from blender_scenes import render_lightcuts
    from lightcuts_addon import engine
    from lightcuts_addon.export import scene as export_module
    from lightcuts_core import render as core, shared_arrays
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 256)    # (the test scene is small)
    basic_scene(empty_scene)
    props = empty_scene.lightcuts
    props.threads, props.tile_size, props.use_visibility_grid = 2, 16, False
    originals, during = {}, []
    real = export_module.export_scene

    def export_scene(*args, **kwargs):
        out = real(*args, **kwargs)
        originals.update((k, weakref.ref(getattr(out.scene, k))) for k in ("tri_vertices", "tri_normals"))
        return out

    def progress_check(scene):
        gc.collect()
        during.append(([k for k, ref in originals.items() if ref() is not None],
                       [k for k in originals if not shared_arrays.in_kept_block(getattr(scene, k))]))

    real_render = core.render

    def render(scene, settings, progress=None, **kwargs):
        def watched(*a, **k):
            progress_check(scene)
            return progress(*a, **k) if progress is not None else None
        return real_render(scene, settings, progress=watched, **kwargs)

    monkeypatch.setattr(core, "render", render)
    monkeypatch.setattr(export_module, "export_scene", export_scene)
    record = render_lightcuts(empty_scene)
    assert record["error"] is None and record["stats"].workers == "2 processes"
    assert during and all(alive == [] and private == [] for alive, private in during), during[:1]
    given_up = record["result"].radiance.copy()
    monkeypatch.setattr(engine, "core_render", lambda scene, settings, progress=None, cancel=None, **kw:
                        real_render(scene, settings, progress=progress, cancel=cancel, **kw))
    record = render_lightcuts(empty_scene)
    np.testing.assert_array_equal(record["result"].radiance, given_up)
