"""Scene model: save/load round trip and validation errors naming the field."""

import dataclasses
import math

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.scene import SCENE_FORMAT, SCENE_VERSION, Scene, SceneError, load_scene, save_scene


def _scene():
    return testscenes.tiny_scene()


def _array_fields(scene):
    return [f.name for f in dataclasses.fields(scene) if isinstance(getattr(scene, f.name), np.ndarray)]


# --------------------------------------------------------------------------
# round trip
# --------------------------------------------------------------------------
@pytest.mark.parametrize("make", [testscenes.tiny_scene, testscenes.room_with_mixed_lights])
def test_round_trip_all_fields_equal(tmp_path, make):
    scene = make()
    path = tmp_path / "s.npz"
    save_scene(path, scene)
    back = load_scene(path)
    for f in dataclasses.fields(Scene):
        a, b = getattr(scene, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert isinstance(b, np.ndarray), f.name
            assert a.dtype == b.dtype and a.shape == b.shape, f.name
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert type(a) is type(b) and a == b, f.name
    assert back.mat_names == scene.mat_names and len(back.mat_names) == back.mat_diffuse.shape[0]
    assert back.n_lights == scene.n_lights > 0


def test_round_trip_empty_light_groups(tmp_path):
    scene = testscenes.room_with_point_lights(n_lights=10)
    assert scene.n_oriented == 0 and scene.n_directional == 0
    save_scene(tmp_path / "p.npz", scene)
    back = load_scene(tmp_path / "p.npz")
    assert back.oriented_position.shape == (0, 3) and back.directional_irradiance.shape == (0, 3)
    np.testing.assert_array_equal(back.omni_position, scene.omni_position)


# --------------------------------------------------------------------------
# validation errors
# --------------------------------------------------------------------------
def _expect(scene, field):
    with pytest.raises(SceneError) as info:
        scene.validate()
    assert field in str(info.value), str(info.value)
    return str(info.value)


@pytest.mark.parametrize("field,index", [
    ("tri_vertices", (1, 2, 0)),
    ("omni_position", (0, 1)),
    ("camera_to_world", (0, 3)),
])
def test_nan_is_named(field, index):
    scene = _scene()
    arr = np.array(getattr(scene, field), copy=True)
    arr[index] = np.nan
    setattr(scene, field, arr)
    msg = _expect(scene, field)
    assert "NaN" in msg or "non-finite" in msg


def test_no_lights():
    scene = _scene()
    for group in ("omni", "oriented", "directional"):
        for f in dataclasses.fields(Scene):
            if f.name.startswith(group + "_"):
                value = getattr(scene, f.name)
                setattr(scene, f.name, np.zeros((0,) + value.shape[1:], value.dtype))
    _expect(scene, "lights")


def test_no_triangles():
    scene = _scene()
    scene.tri_vertices = np.zeros((0, 3, 3), np.float32)
    scene.tri_normals = np.zeros((0, 3, 3), np.float32)
    scene.tri_material = np.zeros(0, np.int32)
    _expect(scene, "tri_vertices")


def test_mismatched_omni_lengths():
    scene = testscenes.room_with_point_lights(n_lights=10)
    scene.omni_intensity = scene.omni_intensity[:7]
    msg = _expect(scene, "omni_intensity")
    assert "omni_position" in msg


def test_tri_material_out_of_range():
    scene = _scene()
    mat = scene.tri_material.copy()
    mat[3] = scene.mat_diffuse.shape[0]
    scene.tri_material = mat
    _expect(scene, "tri_material")
    mat[3] = -1
    scene.tri_material = mat
    _expect(scene, "tri_material")


@pytest.mark.parametrize("field", ["oriented_normal", "directional_direction", "omni_spot_axis"])
def test_non_unit_normal(field):
    scene = _scene()
    arr = np.array(getattr(scene, field), copy=True)
    arr[0] *= 1.5
    setattr(scene, field, arr)
    msg = _expect(scene, field)
    assert "unit" in msg


def test_wrong_shape_named():
    scene = _scene()
    scene.tri_normals = scene.tri_normals[:, :2]
    _expect(scene, "tri_normals")


def test_negative_intensity_named():
    scene = _scene()
    scene.oriented_intensity = -scene.oriented_intensity
    _expect(scene, "oriented_intensity")


# --------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------
def _npz_of(scene, path, **override):
    save_scene(path, scene)
    with np.load(path) as npz:
        data = {k: npz[k] for k in npz.files}
    for k, v in override.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    np.savez(path, **data)


def test_other_version(tmp_path):
    path = tmp_path / "v999.npz"
    _npz_of(_scene(), path, version=np.asarray(999))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    assert "version" in msg and "999" in msg and str(SCENE_VERSION) in msg


def test_no_format_field(tmp_path):
    path = tmp_path / "noformat.npz"
    _npz_of(_scene(), path, format=None)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "format" in str(info.value) and SCENE_FORMAT in str(info.value)


def test_missing_field_in_file(tmp_path):
    path = tmp_path / "nofield.npz"
    _npz_of(_scene(), path, omni_spot_blend=None)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "omni_spot_blend" in str(info.value)


def test_nan_in_file_is_named(tmp_path):
    path = tmp_path / "nan.npz"
    scene = _scene()
    pos = scene.omni_position.copy()
    pos[0, 2] = np.nan
    _npz_of(scene, path, omni_position=pos)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "omni_position" in str(info.value)


def test_missing_file(tmp_path):
    path = tmp_path / "does_not_exist.npz"
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "does_not_exist.npz" in str(info.value) and "no such" in str(info.value)


def test_not_an_npz(tmp_path):
    path = tmp_path / "garbage.npz"
    path.write_bytes(b"this is not a zip archive at all\n" * 10)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "garbage.npz" in str(info.value) and "not a scene file" in str(info.value)


# --------------------------------------------------------------------------
# degenerate geometry
# --------------------------------------------------------------------------
def test_drop_degenerate_triangles():
    scene = _scene()
    t0 = scene.n_triangles
    v = scene.tri_vertices
    point = np.repeat(v[:1, :1], 3, axis=1)                          # all corners equal
    line = np.stack([v[0, 0], v[0, 1], 2 * v[0, 1] - v[0, 0]])[None]  # collinear corners
    scene.tri_vertices = np.concatenate([v[:2], point, line, v[2:]]).astype(np.float32)
    scene.tri_normals = np.concatenate([scene.tri_normals[:2], scene.tri_normals[:2],
                                        scene.tri_normals[2:]])
    mats = scene.tri_material
    scene.tri_material = np.concatenate([mats[:2], [1, 2], mats[2:]]).astype(np.int32)
    scene.validate()
    assert scene.n_triangles == t0 + 2
    removed = scene.drop_degenerate_triangles()
    assert removed == 2
    assert scene.n_triangles == t0
    np.testing.assert_array_equal(scene.tri_vertices, v)
    np.testing.assert_array_equal(scene.tri_material, mats)
    assert scene.drop_degenerate_triangles() == 0
    scene.validate()


def test_validate_coerces_dtypes():
    scene = _scene()
    scene.tri_vertices = scene.tri_vertices.astype(np.float64)
    scene.tri_material = scene.tri_material.astype(np.int64)
    scene.camera_fov = np.asarray(math.radians(50))
    scene.validate()
    assert scene.tri_vertices.dtype == np.float32 and scene.tri_vertices.flags.c_contiguous
    assert scene.tri_material.dtype == np.int32
    assert isinstance(scene.camera_fov, float)


def test_npy_file_is_not_a_scene(tmp_path):
    path = tmp_path / "array.npy"
    np.save(path, np.zeros(3))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "array.npy" in str(info.value)


def test_surface_arrays_default_per_material():
    """Scenes that give no alpha / emission / transmission / IOR get the
    defaults for every material (surface.py): opaque, dark, no glass."""
    scene = _scene().validate()
    m = scene.mat_diffuse.shape[0]
    assert scene.mat_alpha.shape == (m,) and np.all(scene.mat_alpha == 1)
    assert scene.mat_emission.shape == (m, 3) and not scene.mat_emission.any()
    assert scene.mat_transmission.shape == (m, 3) and not scene.mat_transmission.any()
    assert np.all(scene.mat_ior == np.float32(1.5))


def test_surface_arrays_round_trip_and_old_files(tmp_path):
    scene = _scene()
    m = scene.mat_diffuse.shape[0]
    scene.mat_alpha = np.linspace(0, 1, m)
    scene.mat_emission = np.full((m, 3), 2.5)
    scene.mat_ior = np.full(m, 1.33)
    scene.mat_transmission_reflection = np.full((m, 3), 0.75)
    save_scene(tmp_path / "s.npz", scene)
    back = load_scene(tmp_path / "s.npz")
    np.testing.assert_array_equal(back.mat_alpha, np.linspace(0, 1, m).astype(np.float32))
    np.testing.assert_array_equal(back.mat_emission, np.full((m, 3), 2.5, np.float32))
    np.testing.assert_array_equal(back.mat_ior, np.full(m, 1.33, np.float32))
    np.testing.assert_array_equal(back.mat_transmission_reflection, np.full((m, 3), 0.75, np.float32))
    # A file written before these fields existed loads with the defaults.
    _npz_of(_scene(), tmp_path / "old.npz", mat_alpha=None, mat_emission=None, mat_transmission=None,
            mat_ior=None, mat_transmission_reflection=None)
    old = load_scene(tmp_path / "old.npz")
    assert np.all(old.mat_alpha == 1) and not old.mat_emission.any()
    assert old.mat_transmission_reflection.shape == (m, 3) and not old.mat_transmission_reflection.any()


@pytest.mark.parametrize("field, value, words", [
    ("mat_alpha", 1.5, "[0, 1]"), ("mat_ior", 0.5, ">= 1"), ("mat_emission", -1.0, "negative"),
    ("mat_transmission", np.nan, "non-finite"), ("mat_transmission_reflection", -0.5, "negative")])
def test_surface_arrays_checked(field, value, words):
    scene = _scene()
    m = scene.mat_diffuse.shape[0]
    shape = (m, 3) if field in ("mat_emission", "mat_transmission", "mat_transmission_reflection") else (m,)
    setattr(scene, field, np.full(shape, value))
    with pytest.raises(SceneError, match=field) as info:
        scene.validate()
    assert words in str(info.value)


def test_bounds_follow_the_triangle_array():
    """Scene.bounds: the min and max of every corner (the axis-0 reduction,
    exactly), computed once per tri_vertices array, again for a replaced
    one, and not keeping the array alive."""
    import gc
    import weakref
    from lightcuts_core import scene as scene_module
    scene = testscenes.room_with_point_lights(10, 8, 6)
    v = scene.tri_vertices.reshape(-1, 3)
    lo, hi = scene.bounds()
    np.testing.assert_array_equal(lo, v.min(0).astype(np.float64))
    np.testing.assert_array_equal(hi, v.max(0).astype(np.float64))
    lo[:] = 99.0                                  # (a copy: the kept bounds are untouched)
    np.testing.assert_array_equal(scene.bounds()[0], v.min(0))
    computed = []
    inner = scene_module._vertex_bounds
    scene_module._vertex_bounds = lambda tv: computed.append(1) or inner(tv)
    try:
        scene.bounds()
        assert computed == []                     # (kept)
        moved = dataclasses.replace(scene, tri_vertices=scene.tri_vertices * np.float32(2))
        np.testing.assert_array_equal(moved.bounds()[1], moved.tri_vertices.reshape(-1, 3).max(0))
        assert computed == [1]                    # (a new array: computed again)
        ref = weakref.ref(moved.tri_vertices)
        moved.tri_vertices = moved.tri_vertices.copy()
        gc.collect()
        assert ref() is None                      # (the cache holds no reference)
    finally:
        scene_module._vertex_bounds = inner
    empty = dataclasses.replace(scene, tri_vertices=np.zeros((0, 3, 3), np.float32))
    assert [b.tolist() for b in empty.bounds()] == [[0.0] * 3, [0.0] * 3]
