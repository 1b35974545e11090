"""Passes: rendered through Blender, "Cut Size" and friends are in the
multilayer EXR and on the compositor's Render Layers node, and equal the
core's statistics for the same exported scene."""

import bpy
import numpy as np
import pytest

from blender_scenes import add_point_light, basic_scene, render_lightcuts

oiio = pytest.importorskip("OpenImageIO")
pytest.importorskip("lightcuts_core.render")


def read_multilayer_exr(path):
    """{channel name: (H,W) float32} of every part of a multi-part EXR."""
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    channels = {}
    try:
        sub = 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            pixels = inp.read_image(sub, 0, 0, spec.nchannels, oiio.FLOAT)
            pixels = np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)
            for c, name in enumerate(spec.channelnames):
                channels[name] = pixels[..., c]
            sub += 1
    finally:
        inp.close()
    return channels


def find(channels, pass_name, chan):
    hits = [k for k in channels if k.endswith(f"{pass_name}.{chan}")]
    assert hits, f"{pass_name}.{chan} not in {sorted(channels)}"
    return channels[hits[0]]


@pytest.fixture
def rendered_exr(empty_scene, tmp_path):
    scene = empty_scene
    basic_scene(scene)
    add_point_light(scene, location=(-2, -1, 3), energy=500, name="Light2")
    vl = scene.view_layers[0].lightcuts
    from lightcuts_addon.passes import EXTRA_PASSES
    for pdef in EXTRA_PASSES:
        if not pdef.blender_toggle:
            setattr(vl, pdef.prop, True)
    settings = scene.render.image_settings
    settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    scene.render.filepath = str(tmp_path / "still.exr")
    scene.lightcuts.error = 0.0  # tiny scene: every light refined, deterministic cut
    scene.lightcuts.use_block_cuts = True  # so the Block Size pass shows blocks
    from lightcuts_addon import engine
    bpy.ops.render.render(write_still=True)
    record = engine.LAST_RENDER
    assert record["error"] is None, record["reports"]
    path = tmp_path / "still.exr"
    assert path.exists(), list(tmp_path.iterdir())
    return scene, record, read_multilayer_exr(path)


def test_cut_size_in_exr_equals_core_statistic(rendered_exr):
    from lightcuts_addon.engine import make_settings
    from lightcuts_core.render import render
    scene, record, channels = rendered_exr
    cut = find(channels, "Cut Size", "X")
    assert cut.shape == (36, 48)
    core = render(record["scene"], make_settings(scene.lightcuts))
    np.testing.assert_array_equal(cut, core.cut_size)
    assert cut.max() >= 1
    np.testing.assert_array_equal(find(channels, "Shadow Rays", "X"), core.shadow_rays)
    np.testing.assert_allclose(find(channels, "Error Bound", "X"), core.error_bound, atol=1e-6)
    for i, c in enumerate("RGB"):
        np.testing.assert_allclose(find(channels, "Combined", c), core.radiance[..., i],
                                   rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(find(channels, "Direct", c), core.radiance[..., i],
                                   rtol=1e-5, atol=1e-6)
    # (Cycles' convention: the film is opaque, so alpha 1; the core's alpha
    # is the coverage, 0 on the background)
    want = core.alpha if scene.render.film_transparent else np.ones_like(core.alpha)
    np.testing.assert_allclose(find(channels, "Combined", "A"), want)
    np.testing.assert_array_equal(find(channels, "Block Size", "X"), core.block_size)
    assert core.block_size.max() >= 1


def test_stats_line_and_record(rendered_exr):
    scene, record, channels = rendered_exr
    stats = record["stats"]
    assert stats.lights == 2
    assert stats.cut_mean >= 1
    assert record["times"].export >= 0


def test_render_layers_node_outputs(rendered_exr):
    scene, record, channels = rendered_exr
    ng = bpy.data.node_groups.new("Compositing", 'CompositorNodeTree')
    scene.compositing_node_group = ng
    rl = ng.nodes.new('CompositorNodeRLayers')
    rl.scene = scene
    outputs = {s.name: s for s in rl.outputs if s.enabled}
    for name in ("Image", "Cut Size", "Shadow Rays", "Error Bound", "Direct", "Indirect", "Block Size"):
        assert name in outputs, sorted(outputs)
    # direct light only: the Indirect pass is black
    assert all(np.all(find(channels, "Indirect", c) == 0) for c in "RGB")


def test_indirect_pass_and_status_line(empty_scene, tmp_path):
    """Indirect Light on: Direct + Indirect = Combined in the multilayer EXR,
    both equal the core's render of the exported scene, and the status line
    names the VPLs and the clamped energy."""
    from lightcuts_addon import engine
    from lightcuts_core.render import render
    scene = empty_scene
    basic_scene(scene)
    vl = scene.view_layers[0].lightcuts
    vl.use_pass_direct = vl.use_pass_indirect = True
    settings = scene.render.image_settings
    settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    scene.render.filepath = str(tmp_path / "gi.exr")
    props = scene.lightcuts
    props.use_indirect = True
    props.vpl_budget = 512
    props.indirect_bounces = 2
    props.error = 0.0
    bpy.ops.render.render(write_still=True)
    record = engine.LAST_RENDER
    assert record["error"] is None, record["reports"]
    stats = record["stats"]
    assert 400 <= stats.vpls <= 640 and stats.indirect_bounces == 2
    line = engine._stats_line(1, stats.cut_mean, 1.0, stats)  # what update_stats was given
    assert f"+ {stats.vpls} VPLs (clamp removes" in line, line
    channels = read_multilayer_exr(tmp_path / "gi.exr")
    core = render(record["scene"], engine.make_settings(props))
    for i, c in enumerate("RGB"):
        direct, indirect = find(channels, "Direct", c), find(channels, "Indirect", c)
        np.testing.assert_allclose(direct + indirect, find(channels, "Combined", c), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(indirect, core.indirect[..., i], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(direct, core.direct[..., i], rtol=1e-5, atol=1e-6)
    assert (core.indirect.sum() > 0.02 * core.radiance.sum())
