"""Depth of field (camera.py: thin lens as Cycles' camera model): aperture
sampling (disk, polygon of blades, rotation), rays through the plane of
focus, and a render in which the plane in focus is as sharp as the pinhole
image while the rest is blurred."""

import dataclasses
import math

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.camera import (aperture_positions, camera_samples, generate_rays, look_at,
                                   thin_lens_rays)
from lightcuts_core.render import RenderSettings, render
from lightcuts_core.scene import SceneError


def _grid(n):
    u = (np.arange(n) + 0.5) / n
    return np.stack(np.meshgrid(u, u), -1).reshape(-1, 2)


def test_round_aperture_is_the_uniform_unit_disk():
    p = aperture_positions(_grid(64))
    r2 = (p ** 2).sum(1)
    assert r2.max() <= 1 + 1e-12
    assert abs(r2.mean() - 0.5) < 2e-3                    # E[r^2] = 1/2 on the unit disk
    assert abs(p.mean(0)).max() < 1e-3


@pytest.mark.parametrize("blades,rotation", [(5, 0.0), (6, math.radians(20))])
def test_blades_sample_the_rotated_regular_polygon(blades, rotation):
    p = aperture_positions(_grid(60), blades, rotation)   # (60 values of u: 5 and 6 corners alike)
    # inside every edge's half plane: the edges' normals at rotation + k 2pi/n
    # (the corners at rotation + (k +- 1/2) 2pi/n), at distance cos(pi/n)
    angles = rotation + np.arange(blades) * 2 * math.pi / blades
    normals = np.stack([np.cos(angles), np.sin(angles)], 1)
    assert np.all(p @ normals.T <= math.cos(math.pi / blades) + 1e-9)
    # uniform: as many points in each corner's triangle, and the polygon filled
    sector = np.floor(((np.arctan2(p[:, 1], p[:, 0]) - rotation + math.pi / blades) % (2 * math.pi))
                      / (2 * math.pi / blades))
    counts = np.bincount(sector.astype(int), minlength=blades)
    assert counts.max() - counts.min() <= 0.02 * counts.mean()
    assert (p ** 2).sum(1).max() > 0.9            # reaches near the corners (radius 1)


def test_thin_lens_rays_meet_on_the_plane_of_focus():
    scene = testscenes.tiny_scene(32, 24)
    scene.camera_aperture_radius, scene.camera_focus_distance = 0.3, 4.0
    px = np.array([3.5, 16.0, 30.2])
    py = np.array([2.5, 12.0, 20.7])
    o, d = generate_rays(scene, px, py)
    forward = -scene.camera_to_world[:3, 2]
    focus = o + d * (4.0 / (d @ forward))[:, None]
    for uv in ([0.1, 0.2], [0.9, 0.5], [0.5, 0.99]):
        lo, ld = thin_lens_rays(scene, o, d, np.tile(uv, (3, 1)))
        assert np.all(np.abs((lo - scene.camera_to_world[:3, 3]) @ forward) < 1e-6)   # on the lens plane
        assert np.all(np.linalg.norm(lo - o, axis=1) <= 0.3 + 1e-6)
        t = 4.0 / (ld @ forward)
        np.testing.assert_allclose(lo + ld * t[:, None], focus, atol=1e-5)


def test_camera_samples_stratify_the_lens():
    scene = testscenes.tiny_scene(8, 6)
    offsets, lens = camera_samples(scene, 2, 8, 0, 5)
    assert lens is None and offsets.shape == (5, 2, 2)     # no aperture: no lens samples
    scene.camera_aperture_radius = 0.1
    offsets, lens = camera_samples(scene, 2, 8, 0, 5)
    assert offsets.shape == lens.shape == (5, 16, 2)
    np.testing.assert_array_equal(offsets[:, 0], offsets[:, 7])    # one pixel sample, 8 lens samples
    cells = np.floor(lens * 4).astype(int)                 # 16 samples: one per 4 x 4 stratum
    for q in range(5):
        assert len({tuple(c) for c in cells[q]}) == 16


def _facing_wall_scene():
    """tiny_scene with the camera level, facing the back wall (y = 2, made
    diffuse) from 7 m; its plane is at view depth 7."""
    scene = testscenes.tiny_scene(48, 36)
    scene.camera_to_world = look_at((0.0, -5.0, 1.5), (0.0, 2.0, 1.5))
    scene.camera_fov = math.radians(30)
    scene.mat_specular = np.zeros_like(scene.mat_specular)
    scene.tri_object = np.array([0, 0, 1, 1, 2, 2], np.int32)
    scene.object_names = ("floor", "wall", "lid")
    scene.object_pass_index = np.array([1, 2, 3], np.int32)
    return scene.validate()


def test_plane_in_focus_stays_sharp_and_the_rest_blurs():
    scene = _facing_wall_scene()
    settings = RenderSettings(error=0.0, processes=False, lens_samples=16, aovs=("object_index",))
    sharp = render(scene, settings)
    dof = render(dataclasses.replace(scene, camera_aperture_radius=0.4, camera_focus_distance=7.0), settings)
    assert dof.stats.samples == 16 * sharp.stats.samples
    wall = sharp.aovs.object_index[..., 0] == 2
    # wall pixels whose 7 x 7 neighbourhood is wall: every lens ray of the
    # pixel hits the same wall point
    k = 3
    pad = np.pad(wall, k, constant_values=False)
    inner = np.ones_like(wall)
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            inner &= pad[k + dy:k + dy + wall.shape[0], k + dx:k + dx + wall.shape[1]]
    assert inner.sum() > 100
    np.testing.assert_allclose(dof.radiance[inner], sharp.radiance[inner], rtol=2e-4, atol=1e-6)
    # the floor (nearer, out of focus) is blurred: its edge against the lid
    # and the wall changes
    diff = np.abs(dof.radiance - sharp.radiance).sum(-1)
    assert diff[~wall].max() > 0.05 * sharp.radiance.max()


def test_bad_depth_of_field_values_are_refused():
    scene = testscenes.tiny_scene(8, 6)
    scene.camera_aperture_radius = -1.0
    with pytest.raises(SceneError, match="camera_aperture_radius"):
        scene.validate()
    scene.camera_aperture_radius, scene.camera_focus_distance = 0.1, 0.0
    with pytest.raises(SceneError, match="camera_focus_distance"):
        scene.validate()
    with pytest.raises(ValueError, match="lens_samples"):
        RenderSettings(lens_samples=0).validate()
