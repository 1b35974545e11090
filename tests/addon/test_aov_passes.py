"""Blender's data passes (Depth, Mist, Position, Normal, UV, Object Index,
Material Index, Denoising Normal and Albedo, Cryptomatte) rendered by the Lightcuts
engine equal Cycles 5.0.1's for the same scene and camera, pixel by pixel
(one sample at the pixel centre; tests/data/make_pass_refs.py)."""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import pass_scenes
from test_passes import read_multilayer_exr

# pass -> channels
PASSES = {"Depth": "Z", "Mist": "Z", "Position": "XYZ", "Normal": "XYZ", "UV": "UVA",
          "Object Index": "X", "Material Index": "X", "Denoising Normal": "XYZ", "Denoising Albedo": "RGB",
          # Cryptomatte ranks 0 and 1 (ID, coverage): one sample, so coverage 1 and rank 1 empty
          "CryptoObject00": "rgba", "CryptoMaterial00": "rgba"}


def _pass(channels, name, chans):
    return np.stack([channels[f"ViewLayer.{name}.{c}"] for c in chans], axis=-1).astype(np.float64)


@pytest.fixture(scope="module", params=["PERSP", "ORTHO"])
def rendered(request, addon, tmp_path_factory):
    camera = request.param
    ref_path = os.path.join(DATA, f"cycles_passes_{camera.lower()}.exr")
    if not os.path.exists(ref_path):
        pytest.fail(f"{ref_path} is missing: run tests/data/make_pass_refs.py")
    scene = pass_scenes.build_pass_scene(camera)
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = 1
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    path = tmp_path_factory.mktemp("aov") / f"lightcuts_{camera}.exr"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    record = engine.LAST_RENDER
    assert record["error"] is None, record["reports"]
    # every pass asked is written
    assert [m for level, m in record["reports"] if "pass" in m] == [], record["reports"]
    return camera, read_multilayer_exr(path), read_multilayer_exr(ref_path)


def _hits(cycles):
    return _pass(cycles, "Depth", "Z")[..., 0] < 1e9


def test_misses_take_cycles_background_values(rendered):
    camera, ours, cycles = rendered
    miss = ~_hits(cycles)
    if not miss.any():
        pytest.skip("the camera sees no background")
    for name, chans in PASSES.items():
        np.testing.assert_array_equal(_pass(ours, name, chans)[miss], _pass(cycles, name, chans)[miss],
                                      err_msg=name)


@pytest.mark.parametrize("name", sorted(PASSES))
def test_pass_equals_cycles_at_pixel_centres(rendered, name):
    camera, ours, cycles = rendered
    a, b = _pass(ours, name, PASSES[name]), _pass(cycles, name, PASSES[name])
    hit = _hits(cycles)
    # pixels where both renderers hit the same object: Cycles' 0.01 px pixel
    # filter moves a sample off the centre by ~0.003 px, which can change
    # the object at silhouettes
    same = hit & (_pass(ours, "Object Index", "X") == _pass(cycles, "Object Index", "X"))[..., 0]
    assert same.sum() >= 0.995 * hit.sum(), (hit.sum(), same.sum())
    err = np.abs(a - b)[same].max(axis=-1)
    scale = {"Depth": 10.0, "Position": 5.0}.get(name, 1.0)
    print(f"{camera} {name}: max |diff| {err.max():.3g}, 99th percentile {np.percentile(err, 99):.3g} "
          f"over {same.sum()} px")
    if name in ("Object Index", "Material Index", "CryptoObject00", "CryptoMaterial00"):
        assert err.max() == 0
    else:
        # float precision (measured: 99th percentile <= 2.6e-6, max <= 1.5e-5)
        assert np.percentile(err, 99) <= 1e-5 * scale, name
        assert err.max() <= 1e-4 * scale, name


def _denoised(tmp_path, guides: bool):
    """The Combined image through the compositor's Denoise node, with or
    without the Denoising Albedo / Normal guides, and the raw render."""
    scene = pass_scenes.build_pass_scene()
    scene.render.engine = "LIGHTCUTS"
    tree = bpy.data.node_groups.new("Compositing", "CompositorNodeTree")
    scene.compositing_node_group = tree
    tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    layers = tree.nodes.new("CompositorNodeRLayers")
    denoise = tree.nodes.new("CompositorNodeDenoise")
    output = tree.nodes.new("NodeGroupOutput")
    tree.links.new(layers.outputs["Image"], denoise.inputs["Image"])
    if guides:
        tree.links.new(layers.outputs["Denoising Albedo"], denoise.inputs["Albedo"])
        tree.links.new(layers.outputs["Denoising Normal"], denoise.inputs["Normal"])
    tree.links.new(denoise.outputs["Image"], output.inputs[0])
    settings = scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    path = tmp_path / f"denoised_{guides}.exr"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    assert engine.LAST_RENDER["error"] is None
    image = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[..., :3]
    return image, engine.LAST_RENDER["result"].radiance


def test_denoise_node_runs_with_the_guides(addon, tmp_path):
    guided, raw = _denoised(tmp_path, True)
    unguided, raw2 = _denoised(tmp_path, False)
    np.testing.assert_allclose(raw, raw2, rtol=1e-6, atol=1e-7)
    assert guided.shape == raw.shape and np.all(np.isfinite(guided))
    if np.array_equal(unguided, raw):
        pytest.skip("this Blender build has no denoiser (the Denoise node passes the image through)")
    assert not np.array_equal(guided, raw)          # the denoiser ran
    assert not np.array_equal(guided, unguided)     # and used the guides
    assert abs(guided.mean() / raw.mean() - 1) < 0.02


def _cryptomatte_matte(tmp_path, layer, matte_id):
    """The Matte of Blender's Cryptomatte node (source: the render) for
    ``matte_id`` on ``layer``, and the engine's record; the render's
    multilayer EXR is written too (for its metadata)."""
    scene = pass_scenes.build_pass_scene()
    scene.render.engine = "LIGHTCUTS"
    layer_settings = bpy.context.view_layer
    layer_settings.use_pass_cryptomatte_object = True
    layer_settings.use_pass_cryptomatte_material = True
    tree = bpy.data.node_groups.new("Compositing", "CompositorNodeTree")
    scene.compositing_node_group = tree
    tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    crypto = tree.nodes.new("CompositorNodeCryptomatteV2")
    crypto.scene = scene
    crypto.source = 'RENDER'
    crypto.layer_name = f"ViewLayer.{layer}"
    crypto.matte_id = matte_id
    output = tree.nodes.new("NodeGroupOutput")
    tree.links.new(crypto.outputs["Matte"], output.inputs[0])
    settings = scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    path = tmp_path / f"matte_{layer}.exr"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    from lightcuts_addon import engine
    record = engine.LAST_RENDER
    assert record["error"] is None, record["reports"]
    assert not [m for level, m in record["reports"] if "Cryptomatte" in m], record["reports"]
    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[..., 0], record


@pytest.mark.parametrize("layer,name,index_field,index", [
    ("CryptoObject", "BoxA", "object_pass_index", 2),
    ("CryptoObject", "Sphere", "object_pass_index", 7),
    ("CryptoMaterial", "SphereMat", "mat_pass_index", 9),
])
def test_cryptomatte_node_picks_the_pixels_of_one_name(addon, tmp_path, layer, name, index_field, index):
    """Blender's Cryptomatte node reads the engine's Cryptomatte layers and
    manifest: the matte of a name is exactly its pixels (one pixel-centre
    sample: coverage 1), i.e. the pixels of its pass index."""
    matte, record = _cryptomatte_matte(tmp_path, layer, name)
    from lightcuts_core.render import RenderSettings, render
    aov = "object_index" if index_field == "object_pass_index" else "material_index"
    ids = getattr(render(record["scene"], RenderSettings(aovs=(aov,), error=0.0, processes=False)).aovs, aov)
    want = (ids[..., 0] == index).astype(np.float32)
    assert want.sum() > 50
    np.testing.assert_array_equal(matte, want)


def test_cryptomatte_metadata_in_the_multilayer_exr(addon, tmp_path):
    scene = pass_scenes.build_pass_scene()
    scene.render.engine = "LIGHTCUTS"
    bpy.context.view_layer.use_pass_cryptomatte_object = True
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    path = tmp_path / "crypto.exr"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    import json
    from lightcuts_core.cryptomatte import layer_key, name_hash
    spec = oiio.ImageInput.open(str(path)).spec()
    prefix = f"cryptomatte/{layer_key('ViewLayer.CryptoObject')}/"
    assert spec.get_string_attribute(prefix + "name") == "ViewLayer.CryptoObject"
    manifest = json.loads(spec.get_string_attribute(prefix + "manifest"))
    assert manifest["BoxA"] == f"{name_hash('BoxA'):08x}" and "Floor" in manifest
    channels = read_multilayer_exr(path)
    assert {"ViewLayer.CryptoObject00.r", "ViewLayer.CryptoObject02.a"} <= set(channels)


def test_render_layers_node_offers_the_data_passes(rendered):
    """The compositor's Render Layers node has an output for every data
    pass switched on (UV included) when Lightcuts renders the scene."""
    scene = bpy.context.scene
    tree = bpy.data.node_groups.new("Compositing", "CompositorNodeTree")
    scene.compositing_node_group = tree
    layers = tree.nodes.new("CompositorNodeRLayers")
    layers.scene = scene
    outputs = {s.name for s in layers.outputs if s.enabled}
    for name in PASSES:
        if not name.startswith("Crypto"):
            assert name in outputs, sorted(outputs)
