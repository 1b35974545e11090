"""lightcuts_core.envmap: equirectangular map -> importance-sampled directional lights."""

import math

import numpy as np
import pytest

from lightcuts_core import envmap

LUM = np.array([0.2126, 0.7152, 0.0722])


def _plane_irradiance(direction, irradiance, normal):
    cos = np.maximum(0.0, direction.astype(np.float64) @ np.asarray(normal, np.float64))
    return cos @ irradiance.astype(np.float64)


def _exact_plane_irradiance(image, normal, rotation=None):
    """Sum over every pixel of L * Omega * max(0, cos) at the pixel centre."""
    h, w = image.shape[:2]
    d = envmap.pixel_directions(h, w).reshape(-1, 3)
    if rotation is not None:
        d = d @ np.asarray(rotation).T
    omega = np.repeat(envmap.pixel_solid_angles(h, w), w)
    cos = np.maximum(0.0, d @ np.asarray(normal, np.float64))
    return (cos * omega) @ image.reshape(-1, 3).astype(np.float64)


def _bright_spot(h=64, w=128, centre=(0.5, 0.75), radius=2, base=0.01, peak=500.0):
    """A dim map with a small bright disc of pixels around (u, v)."""
    img = np.full((h, w, 3), base, np.float32)
    r0 = int((1.0 - centre[1]) * h)
    c0 = int(centre[0] * w)
    rr, cc = np.mgrid[0:h, 0:w]
    img[(rr - r0) ** 2 + (cc - c0) ** 2 <= radius ** 2] = peak
    return img


def test_convention_axes_and_round_trip():
    u, v = envmap.direction_to_uv(np.array([[1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float))
    np.testing.assert_allclose(u[:3], [0.5, 0.25, 0.75], atol=1e-12)
    np.testing.assert_allclose(v, [0.5, 0.5, 0.5, 1.0, 0.0], atol=1e-12)
    rng = np.random.default_rng(3)
    d = rng.normal(size=(1000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(envmap.uv_to_direction(*envmap.direction_to_uv(d)), d, atol=1e-12)
    # pixel centres map back into their own pixel
    h, w = 16, 32
    uu, vv = envmap.direction_to_uv(envmap.pixel_directions(h, w))
    cols = np.floor(uu * w).astype(int)
    rows = h - 1 - np.floor(vv * h).astype(int)     # row 0 = top = v 1
    assert np.all(cols == np.arange(w)[None, :]) and np.all(rows == np.arange(h)[:, None])


def test_solid_angles_sum_to_the_sphere():
    for h, w in ((1, 1), (3, 7), (64, 128), (1000, 2000)):
        omega = envmap.pixel_solid_angles(h, w)
        assert omega.shape == (h,)
        assert abs(omega.sum() * w - 4 * math.pi) < 1e-9


def test_constant_map_gives_pi_l_on_any_plane():
    L = np.array([0.4, 0.5, 0.7])
    img = np.broadcast_to(L.astype(np.float32), (128, 256, 3)).copy()
    d, e = envmap.envmap_to_directional(img, 4096, seed=1)
    assert d.dtype == np.float32 and e.dtype == np.float32 and d.flags.c_contiguous
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    horizontal = _plane_irradiance(d, e, (0, 0, 1))
    np.testing.assert_allclose(horizontal, math.pi * L, rtol=0.01)
    rng = np.random.default_rng(0)
    for _ in range(5):
        nrm = rng.normal(size=3)
        nrm /= np.linalg.norm(nrm)
        np.testing.assert_allclose(_plane_irradiance(d, e, nrm), math.pi * L, rtol=0.015)
    # the whole sphere: sum of E = 4 pi L exactly (each sample carries lum total / n)
    np.testing.assert_allclose(e.astype(np.float64).sum(0), 4 * math.pi * L, rtol=1e-5)


def test_strength_scales_and_mean_is_solid_angle_weighted():
    rng = np.random.default_rng(2)
    img = rng.random((32, 64, 3)).astype(np.float32)
    d1, e1 = envmap.envmap_to_directional(img, 500, seed=4)
    d2, e2 = envmap.envmap_to_directional(img, 500, seed=4, strength=2.5)
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_allclose(e2, 2.5 * e1, rtol=1e-6)
    omega = np.repeat(envmap.pixel_solid_angles(32, 64), 64)
    np.testing.assert_allclose(envmap.envmap_mean(img, 2.0),
                               2.0 * (omega @ img.reshape(-1, 3).astype(np.float64)) / (4 * math.pi), rtol=1e-9)
    np.testing.assert_allclose(envmap.envmap_mean(np.ones((5, 9, 3))), 1.0, rtol=1e-12)


def test_single_bright_region_dominates_in_its_direction():
    img = _bright_spot(centre=(0.5, 0.75))               # u 0.5 -> +X, v 0.75 -> 45 deg up
    target = envmap.uv_to_direction(0.5, 0.75)
    d, e = envmap.envmap_to_directional(img, 2048, seed=0)
    y = e.astype(np.float64) @ LUM
    near = d.astype(np.float64) @ target > math.cos(math.radians(10))
    assert y[near].sum() / y.sum() > 0.95
    # the merged lights of the spot: few lights, most of the samples
    assert (y > 0.1).sum() <= 13 and d.shape[0] < 2048
    weighted = (y[:, None] * d).sum(0)
    assert weighted @ target / np.linalg.norm(weighted) > 0.99


def test_sample_density_follows_pixel_power():
    # upper hemisphere 3x the luminance of the lower: 3/4 of the samples up there
    h, w = 256, 512                                      # more pixels than samples: few merges
    img = np.ones((h, w, 3), np.float32)
    img[: h // 2] = 3.0
    n = 4000
    d, e = envmap.envmap_to_directional(img, n, seed=5)
    y = e.astype(np.float64) @ LUM
    count = np.rint(y / (y.sum() / n)).astype(int)       # each sample carries lum total / n
    assert count.sum() == n
    up = count[d[:, 2] > 0].sum() / n
    assert abs(up - 0.75) < 0.01, up
    # density per solid angle, by polar band: proportional to the radiance (x3 up)
    z = d[:, 2].astype(np.float64)
    for lo, hi in ((0.0, 0.5), (0.5, 1.0)):
        a = count[(z >= lo) & (z < hi)].sum()
        b = count[(z >= -hi) & (z < -lo)].sum()
        assert abs(a / b - 3.0) < 0.2, (lo, hi, a, b)
    # colour: a light's irradiance keeps its pixel's chromaticity
    img2 = np.ones((8, 16, 3), np.float32) * np.array([1.0, 0.5, 0.25], np.float32)
    _, e2 = envmap.envmap_to_directional(img2, 50, seed=0)
    np.testing.assert_allclose(e2 / e2[:, :1], np.broadcast_to([1.0, 0.5, 0.25], e2.shape), rtol=1e-5)


def test_unbiased_and_stratified_on_random_planes():
    rng = np.random.default_rng(7)
    img = (rng.random((24, 48, 3)) ** 4 * 10).astype(np.float32)   # very uneven
    normals = rng.normal(size=(6, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    exact = np.stack([_exact_plane_irradiance(img, nn) for nn in normals])
    exact_y = exact @ LUM
    ests = []
    for seed in range(200):
        d, e = envmap.envmap_to_directional(img, 256, seed=seed)
        ests.append(np.stack([_plane_irradiance(d, e, nn) for nn in normals]) @ LUM)
    ests = np.array(ests)                                            # (seeds, planes) luminance
    se = ests.std(0) / math.sqrt(ests.shape[0])
    assert np.all(np.abs(ests.mean(0) - exact_y) < 4 * se + 1e-9 * exact_y), (ests.mean(0), exact_y, se)
    assert np.all(np.abs(ests.mean(0) - exact_y) / exact_y < 0.01)
    # stratification: one estimate of 256 samples is already close
    assert np.median(np.abs(ests - exact_y) / exact_y) < 0.03


def test_duplicates_are_merged():
    img = np.zeros((8, 16, 3), np.float32)
    img[2, 3] = 5.0
    img[5, 10] = [1.0, 2.0, 3.0]
    d, e = envmap.envmap_to_directional(img, 1000, seed=0)
    assert d.shape == (2, 3)
    omega = envmap.pixel_solid_angles(8, 16)
    power = np.array([5.0 * omega[2], np.dot([1.0, 2.0, 3.0], LUM) * omega[5]])
    # each sample carries lum total / n: the luminance sums exactly, counts follow the power
    y = e.astype(np.float64) @ LUM
    np.testing.assert_allclose(y.sum(), power.sum(), rtol=1e-5)
    order = np.argsort(-d[:, 2])
    counts = np.rint(y[order] / (power.sum() / 1000))
    assert counts.sum() == 1000
    np.testing.assert_allclose(counts / 1000, power / power.sum(), atol=5e-3)
    expected = envmap.pixel_directions(8, 16)[[2, 5], [3, 10]]
    np.testing.assert_allclose(d[order], expected, atol=1e-6)


def test_rotation_moves_the_bright_direction():
    img = _bright_spot(centre=(0.5, 0.5))                # towards +X on the horizon
    target = np.array([1.0, 0.0, 0.0])

    def peak(rotation):
        d, e = envmap.envmap_to_directional(img, 1024, seed=0, rotation=rotation)
        y = e.astype(np.float64) @ LUM
        v = (y[:, None] * d).sum(0)
        return v / np.linalg.norm(v)

    assert peak(None) @ target > 0.99
    c, s = math.cos(math.radians(90)), math.sin(math.radians(90))
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert peak(rz) @ np.array([0.0, 1.0, 0.0]) > 0.99
    ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])    # +X -> -Z
    assert peak(ry) @ np.array([0.0, 0.0, -1.0]) > 0.99
    # rotation is applied to every light: plane irradiance rotates with it
    d0, e0 = envmap.envmap_to_directional(img, 512, seed=3)
    d1, e1 = envmap.envmap_to_directional(img, 512, seed=3, rotation=rz)
    np.testing.assert_allclose(d1, d0 @ rz.T.astype(np.float32), atol=1e-6)
    np.testing.assert_array_equal(e0, e1)


def test_empty_cases_and_validation():
    for img, n, strength in ((np.zeros((4, 8, 3)), 10, 1.0), (np.ones((4, 8, 3)), 0, 1.0),
                             (np.ones((4, 8, 3)), 10, 0.0), (-np.ones((4, 8, 3)), 10, 1.0)):
        d, e = envmap.envmap_to_directional(img, n, strength=strength)
        assert d.shape == (0, 3) and e.shape == (0, 3) and d.dtype == np.float32
    bad = np.ones((4, 8, 3))
    bad[0, 0] = np.nan
    bad[1, 1] = np.inf
    d, e = envmap.envmap_to_directional(bad, 64)
    assert np.all(np.isfinite(e)) and d.shape[0] > 0
    with pytest.raises(ValueError):
        envmap.envmap_to_directional(np.ones((4, 8)), 10)
    # RGBA input: alpha ignored
    d4, e4 = envmap.envmap_to_directional(np.ones((4, 8, 4)), 10, seed=1)
    d3, e3 = envmap.envmap_to_directional(np.ones((4, 8, 3)), 10, seed=1)
    np.testing.assert_array_equal(e4, e3)


def test_large_map_many_lights():
    rng = np.random.default_rng(0)
    img = rng.random((1024, 2048, 3)).astype(np.float32)
    d, e = envmap.envmap_to_directional(img, 16384, seed=0)
    assert d.shape[0] > 16000


def test_solid_angle_each_light_stands_for():
    """envmap_lights: a light stands for Omega / min(n p, 1): its pixel's
    solid angle when the pixel expects a sample or more (merged), else the
    spacing of the samples, 1 / (n pdf) (4 pi / n on a uniform map)."""
    coarse = np.ones((8, 16, 3))
    d, e, omega = envmap.envmap_lights(coarse, 4096, seed=0)
    r, _ = np.divmod(np.arange(8 * 16), 16)
    z = d[:, 2].astype(np.float64)
    rows = np.clip(np.floor(np.arccos(np.clip(z, -1, 1)) / np.pi * 8), 0, 7).astype(int)
    np.testing.assert_allclose(omega, envmap.pixel_solid_angles(8, 16)[rows], rtol=1e-5)
    fine = np.ones((128, 256, 3))
    d, e, omega = envmap.envmap_lights(fine, 512, seed=0)
    np.testing.assert_allclose(omega, 4 * np.pi / 512, rtol=1e-4)
    # a map twice as bright on its upper half: the samples there are twice as dense
    two = np.ones((128, 256, 3))
    two[:64] *= 2.0
    d, e, omega = envmap.envmap_lights(two, 512, seed=0)
    total = 4 * np.pi * 1.5
    want = np.where(d[:, 2] > 0, total / (512 * 2.0), total / 512)
    np.testing.assert_allclose(omega, want, rtol=1e-4)
    d2, e2 = envmap.envmap_to_directional(two, 512, seed=0)
    np.testing.assert_array_equal(d2, d)
    np.testing.assert_array_equal(e2, e)


def test_background_radiance_looks_the_map_up_as_cycles():
    """envmap.background_radiance: Closest returns the pixel holding the
    direction, Linear at a pixel centre its value, between two centres their
    mean; the lookup matrix turns world directions into the map's; the
    scale multiplies; a scene without a map sees world_color."""
    from types import SimpleNamespace
    h, w = 8, 16
    rng = np.random.default_rng(3)
    img = rng.uniform(0.1, 2.0, (h, w, 3)).astype(np.float32)
    centres = envmap.pixel_directions(h, w).reshape(-1, 3)
    scene = SimpleNamespace(world_env_image=img, world_env_lookup=np.eye(3, dtype=np.float32),
                            world_env_scale=np.float32([1, 2, 3]), world_env_closest=np.int32(1),
                            world_color=np.zeros(3, np.float32))
    # (pixel_directions' z midpoint is not the v centre: Closest only needs the pixel)
    got = envmap.background_radiance(scene, centres)
    np.testing.assert_allclose(got, img.reshape(-1, 3) * [1, 2, 3], rtol=1e-6)
    scene.world_env_closest = np.int32(0)
    u = (np.arange(w) + 0.5) / w
    v = 1.0 - (np.arange(h) + 0.5) / h
    uu, vv = np.meshgrid(u, v)
    d = envmap.uv_to_direction(uu, vv).reshape(-1, 3)
    np.testing.assert_allclose(envmap.background_radiance(scene, d), img.reshape(-1, 3) * [1, 2, 3], rtol=1e-5)
    mid = envmap.uv_to_direction(np.float64([(3 + 1.0) / w]), np.float64([1.0 - 2.5 / h]))   # between cols 3, 4
    np.testing.assert_allclose(envmap.background_radiance(scene, mid)[0], 0.5 * (img[2, 3] + img[2, 4]) * [1, 2, 3],
                               rtol=1e-5)
    # a lookup turning the world 90 deg about Z: world +Y reads the map's +X
    rz = np.float32([[0, 1, 0], [-1, 0, 0], [0, 0, 1]])
    scene.world_env_lookup = rz
    x_map = envmap.background_radiance(SimpleNamespace(**{**vars(scene), "world_env_lookup": np.eye(3)}),
                                       np.float64([[1, 0, 0]]))
    np.testing.assert_allclose(envmap.background_radiance(scene, np.float64([[0, 1, 0]])), x_map, rtol=1e-6)
    plain = SimpleNamespace(world_color=np.float32([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(envmap.background_radiance(plain, np.ones((2, 3))), [[0.1, 0.2, 0.3]] * 2, rtol=1e-6)


def test_camera_and_mirror_see_the_map(tmp_path):
    """Rendered: escaping camera rays see the map (background_radiance of
    their directions); a mirror shows it x its colour; the map survives
    save/load; Lightcuts at error 0 equals the reference."""
    import sys
    import os
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from test_specular import make_scene, quad, render
    from lightcuts_core.camera import look_at
    from lightcuts_core.scene import load_scene, save_scene
    rng = np.random.default_rng(5)
    img = rng.uniform(0.1, 2.0, (16, 32, 3)).astype(np.float32)
    env = dict(world_env_image=img, world_env_lookup=np.eye(3, dtype=np.float32),
               world_env_scale=np.float32([1.0, 0.5, 2.0]), world_env_closest=np.int32(0),
               world_color=np.float32([0.3, 0.3, 0.3]),
               directional_direction=np.float32([[0, 0, 1]]), directional_irradiance=np.float32([[1, 1, 1]]))
    mirror = (quad((0, 3, 0), (1, 0, 0), (0, 0, 1)), 0)          # a small mirror ahead, facing -y
    scene = make_scene([mirror], [dict(specular=0.9, exponent=1e4)], look_at((0, 0, 0), (0, 1, 0)), **env)
    path = tmp_path / "env.npz"
    save_scene(path, scene)
    scene = load_scene(path)
    np.testing.assert_array_equal(scene.world_env_image, img)
    res = render(scene)
    lc = render(scene, reference=False, error=0.0)
    np.testing.assert_allclose(lc.radiance, res.radiance, rtol=2e-5, atol=1e-7)
    # the background's colours vary like the map's (not one mean colour),
    # within the map's range x scale
    seen = res.radiance.reshape(-1, 3).astype(np.float64)
    assert np.ptp(seen[:, 0]) > 0.5
    assert seen.max(0)[2] <= img[..., 2].max() * 2.0 * 1.0001 and seen.min() >= 0.1 * 0.5 * 0.9 - 1e-6


def test_rays_after_a_bounce_see_their_kind_s_map():
    """Scene.world_env_bounce_*: a ray whose last bounce's kind (REFLECT /
    TRANSMIT, GLOSSY, SINGULAR) has a map sees it; camera rays (and
    straight-through ones, which keep CAMERA), a kind without a map, and
    calls without flags see the camera map."""
    from types import SimpleNamespace
    from lightcuts_core import path_state as ps
    seen = np.full((4, 8, 3), 0.25, np.float32)
    mirror = np.full((4, 8, 3), 2.0, np.float32)
    glass = np.full((4, 8, 3), 3.0, np.float32)
    scene = SimpleNamespace(world_env_image=seen, world_env_lookup=np.eye(3, dtype=np.float32),
                            world_env_scale=np.float32([1.0, 1.0, 1.0]), world_env_closest=np.int32(0),
                            world_color=np.float32([0.25] * 3),
                            world_env_bounce_images=np.stack([mirror, glass]),
                            world_env_bounce_flags=np.int32([ps.REFLECT | ps.GLOSSY | ps.SINGULAR,
                                                             ps.TRANSMIT | ps.GLOSSY | ps.SINGULAR]))
    d = np.tile(np.float64([[0.3, 0.4, 0.866]]), (5, 1))
    flags = np.uint32([ps.CAMERA, ps.REFLECT | ps.GLOSSY | ps.SINGULAR, ps.TRANSMIT | ps.GLOSSY | ps.SINGULAR,
                       ps.REFLECT | ps.GLOSSY, ps.CAMERA | ps.TRANSPARENT])
    got = envmap.background_radiance(scene, d, flags)[:, 0]
    np.testing.assert_allclose(got, [0.25, 2.0, 3.0, 0.25, 0.25], rtol=1e-6)
    np.testing.assert_allclose(envmap.background_radiance(scene, d)[:, 0], 0.25, rtol=1e-6)
