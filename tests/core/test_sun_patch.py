"""lightcuts_core/sun_patch.py: a sky's sun disc as a patch about the sun
(seen by escaping rays) and as directional lights, against closed forms of
Cycles' disc (kernel/svm/sky.h: limb darkening 1 - 0.6 (1 - sqrt(1 - r^2)),
r = angle / half angle)."""

import math
import os
import sys

import numpy as np
import pytest

from lightcuts_core import envmap, sun_patch
from lightcuts_core.scene import SceneError, load_scene, save_scene

HALF = 0.5 * math.radians(0.545)
L0 = np.array([1.0e5, 0.8e5, 0.6e5])


def _limb(direction, frame):
    """Cycles' disc radiance (3,) per direction: L0 x limb darkening, 0 outside."""
    gamma = np.arccos(np.clip(direction @ frame[2], -1, 1))
    r = gamma / HALF
    limb = 1.0 - 0.6 * (1.0 - np.sqrt(np.maximum(1.0 - r * r, 0.0)))
    return np.where((r < 1)[..., None], limb[..., None] * L0, 0.0)


def _patch(sun=(0.55, 0.66, 0.5)):
    frame = sun_patch.sun_frame(sun)
    extent = sun_patch.patch_extent(HALF)
    d = sun_patch.patch_directions(frame, extent, sun_patch.PATCH_SIZE)
    return sun_patch.SunPatch(_limb(d, frame).astype(np.float32), frame, extent, HALF)


def test_power_and_lights_integrate_the_limb_darkened_disc():
    """sum L omega over the 64 x 64 patch = the disc's closed form
    L0 2 pi int_0^h (1 - 0.6 (1 - sqrt(1 - (g/h)^2))) sin g dg ~ 0.8 L0 pi h^2;
    the lights carry exactly the patch's power, from inside the disc, ~52."""
    patch = _patch()
    g = np.linspace(0, HALF, 200001)
    limb = 1.0 - 0.6 * (1.0 - np.sqrt(np.maximum(1.0 - (g / HALF) ** 2, 0.0)))
    exact = L0 * 2 * math.pi * np.trapz(limb * np.sin(g), g)
    power = sun_patch.patch_power(patch)
    np.testing.assert_allclose(power, exact, rtol=3e-3)
    direction, irradiance, solid_angle = sun_patch.patch_lights(patch)
    assert 40 <= direction.shape[0] <= 64
    np.testing.assert_allclose(irradiance.astype(np.float64).sum(0), power, rtol=1e-5)
    assert np.all(direction.astype(np.float64) @ patch.frame[2] > math.cos(HALF))
    np.testing.assert_allclose(solid_angle.sum(), math.pi * HALF ** 2, rtol=0.02)


def test_radiance_is_the_patch_inside_the_disc_and_zero_outside():
    """At the texel centres inside the disc the lookup returns the texel;
    between them the closed form; beyond the rim (and behind the sun) it
    is 0, with no blur of the rim."""
    patch = _patch()
    p = sun_patch.PATCH_SIZE
    d = sun_patch.patch_directions(patch.frame, patch.extent, p).reshape(-1, 3)
    got = sun_patch.patch_radiance(patch, d)
    np.testing.assert_allclose(got, patch.radiance.reshape(-1, 3), rtol=1e-5, atol=1e-3)
    # random directions about the sun: the closed form inside (the colour
    # bilinear, the darkening exact per direction), 0 outside
    rng = np.random.default_rng(1)
    ang = rng.uniform(0, 1.3 * HALF, 20000)
    phi = rng.uniform(0, 2 * math.pi, ang.size)
    f = patch.frame
    q = (np.cos(ang)[:, None] * f[2] + np.sin(ang)[:, None] * (np.cos(phi)[:, None] * f[0]
                                                              + np.sin(phi)[:, None] * f[1]))
    got = sun_patch.patch_radiance(patch, q)
    want = _limb(q, f)
    inside = ang < HALF
    assert np.all(got[~inside] == 0)
    rel = np.abs(got[inside, 1] - want[inside, 1]) / want[inside, 1]
    print(f"patch lookup vs closed form: max {100 * rel.max():.4f}%, mean {100 * rel.mean():.5f}%")
    assert rel.max() < 1e-3 and rel.mean() < 1e-4, (rel.max(), rel.mean())
    assert np.all(sun_patch.patch_radiance(patch, -q) == 0)


def test_background_adds_the_disc_and_the_scene_keeps_it(tmp_path):
    """envmap.background_radiance = the map + the disc; Scene validates and
    saves / loads the world_sun_* fields; a patch without the map is refused."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from test_specular import make_scene, quad
    from lightcuts_core.camera import look_at
    patch = _patch()
    img = np.full((8, 16, 3), 0.5, np.float32)
    env = dict(world_env_image=img, world_env_lookup=np.eye(3, dtype=np.float32),
               world_env_scale=np.float32([1.0, 1.0, 1.0]), world_env_closest=np.int32(0),
               world_color=np.float32([0.5, 0.5, 0.5]),
               directional_direction=np.float32([[0, 0, 1]]), directional_irradiance=np.float32([[1, 1, 1]]),
               world_sun_patch=patch.radiance, world_sun_frame=patch.frame.astype(np.float32),
               world_sun_extent=np.float32(patch.extent), world_sun_half=np.float32(HALF))
    wall = (quad((0, 3, 0), (1, 0, 0), (0, 0, 1)), 0)
    scene = make_scene([wall], [dict(diffuse=0.5)], look_at((0, 0, 0), (0, 1, 0)), **env)
    path = tmp_path / "sun.npz"
    save_scene(path, scene)
    scene = load_scene(path)
    np.testing.assert_array_equal(scene.world_sun_patch, patch.radiance)
    d = np.stack([patch.frame[2], -patch.frame[2]])
    seen = envmap.background_radiance(scene, d)
    np.testing.assert_allclose(seen[0], 0.5 + L0, rtol=5e-4)     # (between four texel centres)
    np.testing.assert_allclose(seen[1], 0.5, rtol=1e-6)
    scene.world_sun_half = None
    with pytest.raises(SceneError, match="world_sun"):
        scene.validate()
