"""Shadow catchers in the core (lightcuts_core/shadow_catcher.py,
lightsets.OBJECT_CATCHER) on the tiny scene: the room (floor and wall)
a catcher under the lid. Checked against scenes that mean the same thing:
where the camera sees the room, the catcher's shadowed light is the plain
image and its free light the image of the scene without the lid; the
film values are Cycles' formulas on them."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import lightsets, shadow_catcher, testscenes
from lightcuts_core.render import Renderer, RenderSettings

MODES = {"reference": dict(reference=True),
         "plain": dict(error=0.0, block_cuts=False, visibility_grid=False),
         "block": dict(error=0.0, block_cuts=True, visibility_grid=False)}


def _tiny(catcher: bool, lid: bool = True):
    scene = testscenes.tiny_scene(64, 48)
    scene.tri_object = np.array([0, 0, 0, 0, 1, 1], np.int32)
    scene.object_names = ("room", "lid")
    scene.object_pass_index = np.array([1, 2], np.int32)
    if catcher:
        scene.object_visibility = np.array([3 | lightsets.OBJECT_CATCHER, 3], np.int32)
    if not lid:
        keep = scene.tri_object == 0
        scene = dataclasses.replace(scene, tri_vertices=scene.tri_vertices[keep],
                                    tri_normals=scene.tri_normals[keep], tri_material=scene.tri_material[keep],
                                    tri_object=scene.tri_object[keep], object_visibility=None)
    return scene.validate()


def _render(scene, **kw):
    renderer = Renderer(scene)
    try:
        return renderer.render(RenderSettings(processes=False, aovs=("object_index",), **kw))
    finally:
        renderer.close()


@pytest.mark.parametrize("mode", sorted(MODES))
def test_catcher_light_with_and_without_the_occluder(mode):
    caught = _render(_tiny(True), **MODES[mode])
    plain = _render(_tiny(False), reference=True)
    gone = _render(_tiny(False, lid=False), reference=True)
    images = caught.shadow_catcher
    room = plain.aovs.object_index[..., 0] == 1
    lid = plain.aovs.object_index[..., 0] == 2
    assert room.sum() > 300 and lid.sum() > 20
    np.testing.assert_array_equal(images.coverage[room], 1)
    np.testing.assert_array_equal(images.coverage[~room], 0)
    # Combined is the plain image; the catcher's light in it, shadowed by the lid
    np.testing.assert_allclose(caught.radiance, plain.radiance, rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(images.shadowed[room], plain.radiance[room], rtol=2e-5, atol=1e-7)
    # its free light: the scene without the lid
    np.testing.assert_allclose(images.free[room], gone.radiance[room], rtol=2e-5, atol=1e-7)
    shadow = room & (np.abs(gone.radiance - plain.radiance).max(-1) > 0.01)
    assert shadow.sum() > 20                                  # (the lid's shadow on the room)
    # the film: the pass is the ratio on the room, 1 on the lid; the matte
    # is the lid alone, the room transparent
    sc = shadow_catcher.shadow_catcher_pass(images, caught.alpha)
    with np.errstate(divide="ignore", invalid="ignore"):
        want = np.where(gone.radiance > 0, plain.radiance / gone.radiance, 1.0)
    np.testing.assert_allclose(sc[room], want[room], rtol=1e-4, atol=1e-6)
    np.testing.assert_array_equal(sc[lid], 1)
    assert sc[shadow].mean() < 0.9
    rgb, alpha = shadow_catcher.matte(caught.radiance, caught.alpha, images)
    np.testing.assert_allclose(rgb[room], 0, atol=1e-6)
    np.testing.assert_allclose(rgb[lid], plain.radiance[lid], rtol=1e-6)
    np.testing.assert_array_equal(alpha[room], 0)
    np.testing.assert_array_equal(alpha[lid], 1)
    out = shadow_catcher.approximate(caught.radiance, caught.alpha, images, opaque=False)
    np.testing.assert_allclose(out[..., 3][room], 1 - np.clip(want[room].mean(-1), 0, 1), atol=1e-4)
    np.testing.assert_array_equal(out[..., 3][lid], 1)


def test_a_scene_without_catchers_has_no_catcher_images():
    assert _render(_tiny(False), reference=True).shadow_catcher is None


def test_a_catcher_and_shadow_linking_combine_their_blockers():
    """Shadow linking (the lid blocks none of the lights' shadow rays) on a
    catcher: its free light is the scene without the lid, and so is its
    shadowed light (nested subset tracers: lightsets.subset_tracer)."""
    scene = _tiny(True)
    scene.light_set_omni = np.array([0], np.int32)
    scene.light_set_oriented = np.array([0], np.int32)
    scene.light_set_directional = np.array([0], np.int32)
    scene.light_set_flags = np.array([lightsets.SET_SHADOW], np.int32)
    scene.light_set_blockers = np.array([[1, 0]], bool)
    scene = scene.validate()
    caught = _render(scene, reference=True)
    gone = _render(_tiny(False, lid=False), reference=True)
    room = caught.shadow_catcher.coverage == 1
    assert room.sum() > 300
    np.testing.assert_allclose(caught.shadow_catcher.free[room], gone.radiance[room], rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(caught.shadow_catcher.shadowed[room], gone.radiance[room], rtol=2e-5, atol=1e-7)
