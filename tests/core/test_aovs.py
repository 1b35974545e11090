"""Data passes from the primary hits (lightcuts_core/aovs.py), on scenes
built from plain data: values against the geometry computed by hand, the
first-sample / mean conventions with several samples, the object and
material pass indices, and the Scene fields they read (saved and loaded)."""

import math

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.aovs import MISS_DEPTH, MistSettings, check_names
from lightcuts_core.camera import look_at
from lightcuts_core.render import render, RenderSettings
from lightcuts_core.scene import SceneError, load_scene, save_scene

ALL = ("depth", "mist", "normal", "position", "object_index", "material_index", "albedo", "denoising_normal")


def _looking_down(camera_type="ORTHO"):
    """tiny_scene seen from 4 m straight above (the floor at z = 0, the
    occluder at z = 1), objects: floor+wall = 'room' (pass 3), occluder 'lid' (pass 8)."""
    scene = testscenes.tiny_scene(32, 24)
    scene.camera_to_world = look_at((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    scene.camera_type = camera_type
    scene.camera_ortho_scale = 3.0
    scene.camera_fov = math.radians(40)
    scene.tri_object = np.array([0, 0, 0, 0, 1, 1], np.int32)
    scene.object_names = ("room", "lid")
    scene.object_pass_index = np.array([3, 8], np.int32)
    scene.mat_pass_index = np.array([1, 2, 5], np.int32)
    return scene.validate()


def _render(scene, **kw):
    return render(scene, RenderSettings(aovs=ALL, processes=False, **kw))


def test_values_at_the_hits_match_the_geometry():
    scene = _looking_down("ORTHO")
    a = _render(scene, mist=MistSettings(start=2.5, depth=2.0, falloff=1.0)).aovs
    lid = a.object_index[..., 0] == 8
    floor = a.object_index[..., 0] == 3
    assert lid.sum() > 20 and floor.sum() > 20 and np.all(lid | floor)
    np.testing.assert_allclose(a.depth[lid, 0], 3.0, rtol=1e-6)          # 4 m - 1 m
    np.testing.assert_allclose(a.depth[floor, 0], 4.0, rtol=1e-6)
    np.testing.assert_allclose(a.position[lid, 2], 1.0, atol=1e-6)
    np.testing.assert_allclose(a.mist[lid, 0], 0.25, atol=1e-6)           # (3 - 2.5) / 2
    np.testing.assert_allclose(a.mist[floor, 0], 0.75, atol=1e-6)
    np.testing.assert_allclose(a.normal[lid], [[0, 0, 1]] * lid.sum(), atol=1e-6)
    # camera space: x right, y up, z forward (looking down -Z: the floor faces it)
    np.testing.assert_allclose(a.denoising_normal[floor], [[0, 0, -1]] * floor.sum(), atol=1e-6)
    assert set(np.unique(a.material_index[lid])) == {5}
    assert set(np.unique(a.material_index[floor])) == {1}
    np.testing.assert_allclose(a.albedo[lid], [[0.2, 0.5, 0.2]] * lid.sum(), atol=1e-6)


def test_perspective_mist_uses_the_distance_and_misses_take_the_background():
    scene = testscenes.tiny_scene(32, 24)
    scene.world_color = np.float32([0.1, 0.2, 0.3])
    a = _render(scene, mist=MistSettings(start=0.0, depth=10.0, falloff=2.0)).aovs
    eye = scene.camera_to_world[:3, 3]
    hit = a.depth[..., 0] < 1e9
    assert 0 < hit.sum() < hit.size
    d = np.linalg.norm(a.position[hit].astype(np.float64) - eye, axis=1)
    np.testing.assert_allclose(a.mist[hit, 0], (d / 10.0) ** 2, rtol=1e-5)
    forward = -scene.camera_to_world[:3, 2]
    np.testing.assert_allclose(a.depth[hit, 0], (a.position[hit] - eye) @ forward, rtol=1e-5)
    assert np.all(a.depth[~hit] == np.float32(MISS_DEPTH)) and np.all(a.mist[~hit] == 1)
    assert np.all(a.normal[~hit] == 0) and np.all(a.position[~hit] == 0)
    np.testing.assert_allclose(a.albedo[~hit], [[0.1, 0.2, 0.3]] * (~hit).sum())


def test_several_samples_first_sample_and_mean():
    """Depth and indices come from a pixel's first sample, the normal is the
    mean of its samples: at the lid's silhouette a pixel's normal mixes the
    lid's and the floor's only by the samples' mean, never by its depth."""
    scene = _looking_down("ORTHO")
    a = _render(scene, spp=16).aovs
    depth = a.depth[..., 0]
    assert set(np.unique(depth.round(5))) <= {3.0, 4.0}                   # never blended
    one = _render(scene, spp=1).aovs
    np.testing.assert_allclose(a.normal, one.normal, atol=1e-6)           # flat: the mean is the normal


def test_unknown_aov_is_an_error():
    with pytest.raises(ValueError, match="unknown AOV 'zdepth'"):
        check_names(["depth", "zdepth"])
    with pytest.raises(ValueError, match="unknown AOV"):
        RenderSettings(aovs=("nope",)).validate()


def test_object_fields_default_validate_and_round_trip(tmp_path):
    scene = testscenes.tiny_scene(8, 6)
    assert scene.object_names == () and scene.tri_object is None
    assert np.all(scene.object_pass_index_of(np.arange(6)) == 0)
    assert np.all(scene.mat_pass_index == 0)
    scene = _looking_down()
    path = tmp_path / "s.npz"
    save_scene(path, scene)
    back = load_scene(path)
    assert back.object_names == ("room", "lid")
    np.testing.assert_array_equal(back.tri_object, scene.tri_object)
    np.testing.assert_array_equal(back.object_pass_index, [3, 8])
    np.testing.assert_array_equal(back.mat_pass_index, [1, 2, 5])
    scene.tri_object = np.array([0, 0, 0, 0, 1, 2], np.int32)
    with pytest.raises(SceneError, match="tri_object"):
        scene.validate()


def test_uv_pass_interpolates_the_active_uv_map_at_the_hit():
    """UVs that are a linear function of the position (u = x/3 + 0.5,
    v = y/5): the pass reproduces that function at every hit; A = 1 where
    the triangle has a UV map ('uv:'), and the 'uv_pass' attribute (the
    add-on's, 0 on meshes without a map) is taken as it is."""
    scene = _looking_down("ORTHO")
    p = scene.tri_vertices.astype(np.float64)
    uv = np.stack([p[..., 0] / 3 + 0.5, p[..., 1] / 5], axis=-1).astype(np.float32)
    scene.corner_attributes = {"uv:": uv}
    scene.validate()
    a = render(scene, RenderSettings(aovs=("uv", "position"), processes=False)).aovs
    hit = np.abs(a.position).sum(-1) > 0
    assert hit.sum() > 100
    np.testing.assert_allclose(a.uv[hit, 0], a.position[hit, 0] / 3 + 0.5, atol=2e-6)
    np.testing.assert_allclose(a.uv[hit, 1], a.position[hit, 1] / 5, atol=2e-6)
    np.testing.assert_array_equal(a.uv[hit, 2], 1.0)
    # 'uv_pass' with no map on the lid (object 1): (0, 0, 0) there
    full = np.concatenate([uv, np.ones(uv.shape[:2] + (1,), np.float32)], axis=2)
    full[scene.tri_object == 1] = 0
    scene.corner_attributes = {"uv_pass": full}
    b = render(scene.validate(), RenderSettings(aovs=("uv", "object_index"), processes=False)).aovs
    lid = b.object_index[..., 0] == 8
    assert lid.sum() > 20
    np.testing.assert_array_equal(b.uv[lid], 0.0)
    np.testing.assert_allclose(b.uv[~lid & hit], a.uv[~lid & hit], atol=1e-7)
