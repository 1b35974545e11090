"""The conference room loader of the demo and benchmarks
(tools/bench/objscene.py) on the files shipped in blend_scenes/conference."""

import os
import time

import numpy as np
import pytest

from lightcuts_core.scene import SceneError
from tools.bench import objscene

CONF = objscene.conference_dir()


@pytest.fixture(scope="module")
def conference():
    t0 = time.perf_counter()
    scene = objscene.conference_scene(n_lights=4000)
    return scene, time.perf_counter() - t0


def test_conference_obj_triangle_count():
    verts, tris, mats, mtllib = objscene.read_obj(os.path.join(CONF, "conference.obj.gz"))
    assert tris.shape == (63766, 3)             # README: 63,766 triangles
    assert verts.shape == (111118, 3)
    assert mtllib == "conference.mtl"
    assert (mats == objscene.FIXTURE_MATERIAL).sum() == 48
    assert tris.min() >= 0 and tris.max() < verts.shape[0]


def test_conference_scene(conference):
    scene, _ = conference  # (its load time is a benchmark figure, docs/PERFORMANCE.md)
    scene.validate()
    # 63,766 minus the 48 troffer triangles minus zero-area ones
    assert 63000 < scene.n_triangles <= 63766 - 48
    assert scene.n_oriented == 4000 and scene.n_omni == 0 and scene.n_directional == 0
    assert len(scene.mat_names) == scene.mat_diffuse.shape[0] >= 37
    assert "table_mat" in scene.mat_names and "wall_mat" in scene.mat_names
    # Z up: the room spans about 11.1 x 7.0 x 2.71 m
    lo, hi = scene.bounds()
    assert np.all(np.abs((hi - lo) - [11.3, 7.17, 2.72]) < 0.1)
    assert abs(hi[2] - 2.713) < 1e-3 and abs(lo[2]) < 0.01


def test_conference_lights_below_ceiling(conference):
    scene, _ = conference
    ceiling = scene.tri_material == scene.mat_names.index("ceiling_mat")
    ceiling_z = float(scene.tri_vertices[ceiling][..., 2].min())
    assert abs(ceiling_z - 2.713) < 1e-3
    z = scene.oriented_position[:, 2]
    assert z.max() < ceiling_z and z.min() > ceiling_z - 0.01     # just below the ceiling
    np.testing.assert_allclose(scene.oriented_normal, np.broadcast_to([0, 0, -1], (4000, 3)),
                               atol=1e-6)
    area = 1.1552 * 0.5459
    np.testing.assert_allclose(scene.oriented_intensity.astype(np.float64).sum(0),
                               24 * 1.55 * area, rtol=1e-4)
    # ~167 per fixture, each inside one of the troffer rectangles
    centre, _, _, size, _ = objscene.read_fixtures(os.path.join(CONF, "fixtures.json"))
    d = np.abs(scene.oriented_position[:, None, :2] - centre[None, :, :2])
    inside = np.all(d <= size[None] / 2 + 1e-4, axis=2)
    assert np.all(inside.sum(1) == 1)
    per = inside.sum(0)
    assert per.min() == 166 and per.max() == 167
    # the camera is inside the room, below the ceiling
    eye = scene.camera_to_world[:3, 3]
    lo, hi = scene.bounds()
    assert np.all(eye > lo) and np.all(eye < hi)


def test_conference_fixture_polygons_match_fixtures_json():
    """After the Y-up -> Z-up conversion the OBJ's troffer polygons coincide
    with fixtures.json (Blender axes), just below the ceiling."""
    verts, tris, mats, _ = objscene.read_obj(os.path.join(CONF, "conference.obj.gz"))
    vb = objscene._obj_to_blender(verts)
    fix = vb[tris[mats == objscene.FIXTURE_MATERIAL]].reshape(-1, 3)
    centre, _, _, size, _ = objscene.read_fixtures(os.path.join(CONF, "fixtures.json"))
    d = np.abs(fix[:, None, :2] - centre[None, :, :2])
    assert np.all(np.any(np.all(d <= size[None] / 2 + 1e-3, axis=2), axis=1))
    assert np.allclose(fix[:, 2], 2.7091, atol=1e-3)
    assert np.allclose(centre[:, 2], 2.7091, atol=1e-4)


def test_conference_missing_folder_error(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        objscene.load_conference(tmp_path / "nope.obj", tmp_path / "nope.json")


def test_obj_parser_polygons_and_relative_indices(tmp_path):
    obj = tmp_path / "t.obj"
    obj.write_text("mtllib t.mtl\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\n"
                   "f 1 2 3 4\nv 0 0 1\nv 1 0 1\nv 0 1 1\nusemtl blue\nf -3/1/1 -2/2/2 -1/3/3\n"
                   "f 5 6 7\n")
    verts, tris, mats, mtllib = objscene.read_obj(obj)
    assert mtllib == "t.mtl" and verts.shape == (7, 3)
    assert tris.tolist() == [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 5, 6]]
    assert mats.tolist() == ["red", "red", "blue", "blue"]
    b = objscene._obj_to_blender(np.array([[1.0, 2.0, 3.0]]))
    assert b.tolist() == [[1.0, -3.0, 2.0]]
