"""Point and spot lights' shapes seen by rays (lightcuts_core/light_shapes.py):
the sphere and Soft Falloff's disk against closed forms computed another way,
the spot's cone, the ray kinds, and a mirror showing a sphere light through
the renderer (reference and Lightcuts at error 0 alike)."""

import math

import numpy as np

from lightcuts_core.camera import look_at
from lightcuts_core.light_shapes import sphere_radiance
from lightcuts_core.scene import AREA_CAMERA, AREA_GLOSSY, AREA_TRANSMISSION, load_scene, save_scene

from test_specular import make_scene, quad, render


class Shapes:
    """A stand-in holding the Scene.sphere_* arrays."""

    def __init__(self, center, radius, radiance, disk, visibility, axis=None, cos_half=None, blend=None):
        n = len(radius)
        self.sphere_center = np.float32(center)
        self.sphere_radius = np.float32(radius)
        self.sphere_radiance = np.float32(radiance)
        self.sphere_disk = np.int32(disk)
        self.sphere_visibility = np.int32(visibility)
        self.sphere_spot_axis = np.float32(axis if axis is not None else [[0, 0, -1]] * n)
        self.sphere_spot_cos_half = np.float32(cos_half if cos_half is not None else [-2.0] * n)
        self.sphere_spot_blend = np.float32(blend if blend is not None else [0.0] * n)


def _rays(n, seed=0):
    rng = np.random.default_rng(seed)
    o = rng.uniform(-3, 3, (n, 3))
    target = rng.normal(0, 0.5, (n, 3))            # aimed about the origin, where the shape is
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o.astype(np.float32), d.astype(np.float32)


def test_sphere_and_disk_against_closed_forms():
    o, d = _rays(4000)
    r = 0.4
    tmax = np.full(o.shape[0], np.inf, np.float32)
    kind = np.full(o.shape[0], AREA_GLOSSY, np.int32)
    o64, d64 = o.astype(np.float64), d.astype(np.float64)
    for disk in (0, 1):
        got = sphere_radiance(Shapes([[0, 0, 0]], [r], [[2, 3, 4]], [disk], [AREA_GLOSSY]), o, d, tmax, kind)
        if disk:
            # the plane through the centre facing the origin: n = o / |o|;
            # t = -dot(o, n) / dot(d, n), inside |o + t d| <= r
            n = o64 / np.linalg.norm(o64, axis=1, keepdims=True)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = -(o64 * n).sum(1) / (d64 * n).sum(1)
            q = o64 + t[:, None] * d64
            want = (t > 0) & (np.linalg.norm(q, axis=1) <= r)
        else:
            # |o + t d|^2 = r^2 has a root t > 0
            roots = [np.roots([1.0, 2 * float(o64[i] @ d64[i]), float(o64[i] @ o64[i]) - r * r])
                     for i in range(o.shape[0])]
            want = np.array([bool(np.any((np.abs(x.imag) < 1e-12) & (x.real > 0))) for x in roots])
        hit = got.max(1) > 0
        assert 200 < want.sum() < 3800
        # (rays grazing the outline within float32 rounding may differ)
        assert (hit != want).sum() <= 2, (disk, (hit != want).sum())
        np.testing.assert_allclose(got[hit], np.broadcast_to([2, 3, 4], (hit.sum(), 3)), rtol=1e-6)
    # the disk's outline is the sphere's seen at angle atan(r/D) instead of asin(r/D)
    far = np.float32([[0, -1.5, 0]])
    up = math.atan(r / 1.5) - 1e-4, math.asin(r / 1.5) - 1e-4
    dirs = np.float32([[0, math.cos(a), math.sin(a)] for a in up])
    seen = [sphere_radiance(Shapes([[0, 0, 0]], [r], [[1, 1, 1]], [disk], [AREA_GLOSSY]), np.repeat(far, 2, 0),
                            dirs, np.full(2, np.inf, np.float32), np.full(2, AREA_GLOSSY, np.int32))[:, 0]
            for disk in (0, 1)]
    np.testing.assert_array_equal(seen[0], [1, 1])
    np.testing.assert_array_equal(seen[1], [1, 0])


def test_visibility_tmax_and_several_shapes():
    shapes = Shapes([[0, 2, 0], [0, 4, 0]], [0.3, 0.3], [[1, 0, 0], [0, 1, 0]], [1, 0],
                    [AREA_GLOSSY, AREA_GLOSSY | AREA_TRANSMISSION])
    o = np.zeros((4, 3), np.float32)
    d = np.float32([[0, 1, 0]] * 4)
    kind = np.int32([AREA_GLOSSY, AREA_TRANSMISSION, AREA_CAMERA, AREA_GLOSSY])
    tmax = np.float32([np.inf, np.inf, np.inf, 3.0])
    got = sphere_radiance(shapes, o, d, tmax, kind)
    # lights are no occluders: both summed; transmission sees the second; the
    # camera neither; tmax 3 stops before the second
    np.testing.assert_allclose(got, [[1, 1, 0], [0, 1, 0], [0, 0, 0], [1, 0, 0]])
    back = sphere_radiance(shapes, o, -d, np.full(4, np.inf, np.float32), kind)
    assert back.max() == 0


def test_spot_cone_towards_the_ray_origin():
    cos_half, blend = math.cos(math.radians(30)), 0.5
    shapes = Shapes([[0, 0, 0]], [0.2], [[1, 1, 1]], [0], [AREA_GLOSSY], axis=[[0, -1, 0]],
                    cos_half=[cos_half], blend=[blend])
    angles = np.radians(np.linspace(0, 50, 26))
    # rays from points at those angles off the spot's axis, aimed at its centre
    o = np.stack([np.sin(angles), -np.cos(angles), np.zeros_like(angles)], 1) * 3
    d = -o / 3
    got = sphere_radiance(shapes, o.astype(np.float32), d.astype(np.float32), np.full(26, np.inf, np.float32),
                          np.full(26, AREA_GLOSSY, np.int32))[:, 0]
    x = np.clip((np.cos(angles) - cos_half) / ((1 - cos_half) * blend), 0, 1)
    np.testing.assert_allclose(got, x * x * (3 - 2 * x), atol=1e-6)
    assert got[0] == 1 and got[-1] == 0 and 0 < got[12] < 1


def test_mirror_shows_sphere_light(tmp_path):
    """A mirror behind the camera shows a sphere light at 0.9 x its
    radiance; the camera does not see it (default visibility), until its
    camera bit is set; the fields survive save/load; Lightcuts at error 0
    equals the reference."""
    floor = (quad((0, 0, -1), (5, 0, 0), (0, 5, 0)), 0)
    mirror = (quad((0, -1.0, 0), (3, 0, 0), (0, 0, 3)), 1)
    mats = [dict(diffuse=0.5), dict(specular=0.9, exponent=1e4)]
    lights = dict(omni_position=np.float32([[0, 2, 0]]), omni_intensity=np.float32([[1, 1, 1]]),
                  omni_spot_axis=np.float32([[0, 0, -1]]), omni_spot_cos_half=np.float32([-2]),
                  omni_spot_blend=np.float32([0]),
                  sphere_center=np.float32([[0, 2, 0]]), sphere_radius=np.float32([0.3]),
                  sphere_radiance=np.float32([[5, 4, 3]]), sphere_disk=np.int32([1]),
                  sphere_visibility=np.int32([AREA_GLOSSY | AREA_TRANSMISSION]),
                  sphere_spot_axis=np.float32([[0, 0, -1]]), sphere_spot_cos_half=np.float32([-2]),
                  sphere_spot_blend=np.float32([0]))
    front = make_scene([floor, mirror], mats, look_at((0, 0.5, 0), (0, 2, 0)), **lights)
    assert render(front).emission.max() == 0
    front.sphere_visibility = np.int32([AREA_CAMERA])
    direct = render(front.validate())
    inside = direct.emission.max(-1) > 0
    assert inside.sum() > 20
    np.testing.assert_allclose(direct.emission[inside], np.broadcast_to([5, 4, 3], (inside.sum(), 3)), rtol=1e-6)
    back = make_scene([floor, mirror], mats, look_at((0, 0.5, 0), (0, -1, 0)), **lights)
    path = tmp_path / "s.npz"
    save_scene(path, back)
    back = load_scene(path)
    np.testing.assert_array_equal(back.sphere_radius, np.float32([0.3]))
    mirrored = render(back)
    seen = mirrored.emission.max(-1) > 0
    assert seen.sum() > 5
    np.testing.assert_allclose(mirrored.emission[seen], np.broadcast_to(0.9 * np.float32([5, 4, 3]),
                                                                        (seen.sum(), 3)), rtol=1e-5)
    lc = render(back, reference=False, error=0.0)
    np.testing.assert_allclose(lc.radiance, mirrored.radiance, rtol=2e-5, atol=1e-8)


def test_sun_disk_seen_by_escaping_rays():
    """sun_radiance: the disks' radiance within cos_half of each sun's
    direction for the rays its visibility names, summed over suns."""
    from lightcuts_core.light_shapes import sun_radiance

    class Suns:
        sun_direction = np.float32([[0, 0, 1], [0, 1, 0]])
        sun_cos_half = np.float32([math.cos(math.radians(5)), math.cos(math.radians(2))])
        sun_radiance = np.float32([[10, 20, 30], [1, 1, 1]])
        sun_visibility = np.int32([AREA_GLOSSY, AREA_CAMERA | AREA_GLOSSY])

    angles = np.radians([0.0, 4.9, 5.1, 30.0])
    d = np.stack([np.sin(angles), np.zeros(4), np.cos(angles)], 1).astype(np.float32)
    got = sun_radiance(Suns, d, np.full(4, AREA_GLOSSY, np.int32))
    np.testing.assert_allclose(got, [[10, 20, 30], [10, 20, 30], [0, 0, 0], [0, 0, 0]])
    assert sun_radiance(Suns, d, np.full(4, AREA_CAMERA, np.int32)).max() == 0
    both = sun_radiance(Suns, np.float32([[0, 1, 0], [0, 0.9999, 0.0141]]), np.int32([AREA_CAMERA, AREA_TRANSMISSION]))
    np.testing.assert_allclose(both, [[1, 1, 1], [0, 0, 0]])


def test_mirror_shows_sun_disk():
    """A floor mirror under a camera looking down reflects a sun's disk:
    0.9 x its radiance where the reflected ray is within the half angle;
    Lightcuts at error 0 equals the reference."""
    mirror = (quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), 0)
    mats = [dict(specular=0.9, exponent=1e4)]
    el = math.radians(50)
    to_sun = np.float32([0, math.cos(el), math.sin(el)])
    lights = dict(directional_direction=to_sun[None], directional_irradiance=np.float32([[1, 1, 1]]),
                  sun_direction=to_sun[None], sun_cos_half=np.float32([math.cos(math.radians(6))]),
                  sun_radiance=np.float32([[7, 6, 5]]), sun_visibility=np.int32([AREA_GLOSSY]))
    cam = look_at((0, -2.0, 2.0 * math.tan(el)), (0, 0, 0))        # its centre ray reflects towards the sun
    scene = make_scene([mirror], mats, cam, **lights)
    res = render(scene)
    seen = res.emission.max(-1) > 0
    assert seen.sum() > 20
    np.testing.assert_allclose(res.emission[seen], np.broadcast_to(0.9 * np.float32([7, 6, 5]), (seen.sum(), 3)),
                               rtol=1e-5)
    lc = render(scene, reference=False, error=0.0)
    np.testing.assert_allclose(lc.radiance, res.radiance, rtol=2e-5, atol=1e-8)
    scene.sun_visibility = np.int32([AREA_CAMERA])
    assert render(scene.validate()).emission.max() == 0


def test_embree_candidates_equal_every_pair():
    """Many shapes: the pairs found through Embree's bounding cubes give the
    radiance of testing every pair (overlapping spheres and disks, spots,
    tmax, rays starting inside a cube)."""
    rng = np.random.default_rng(7)
    n = 300
    centre = rng.uniform(-2, 2, (n, 3))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    spot = rng.random(n) < 0.3
    shapes = Shapes(centre, rng.uniform(0.05, 0.4, n), rng.uniform(0.5, 2, (n, 3)), rng.integers(0, 2, n),
                    np.full(n, AREA_GLOSSY), axis=axis, cos_half=np.where(spot, 0.5, -2.0),
                    blend=np.where(spot, 0.3, 0.0))
    o = rng.uniform(-3, 3, (4000, 3)).astype(np.float32)
    d = rng.normal(size=(4000, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    tmax = rng.uniform(0.5, 8, 4000).astype(np.float32)
    kind = np.full(4000, AREA_GLOSSY, np.int32)
    every = sphere_radiance(shapes, o, d, tmax, kind, direct=True)
    traced = sphere_radiance(shapes, o, d, tmax, kind, direct=False)
    hit = every.max(1) > 0
    assert 500 < hit.sum() < 3900
    differ = np.abs(traced - every).max(1) > 1e-6 * (1 + every.max(1))
    # (measured: 1 of 4,000, a ray grazing a cube in float32)
    assert differ.sum() <= 2, differ.sum()
    # camera rays see none of them: nothing traced
    assert sphere_radiance(shapes, o, d, tmax, np.full(4000, AREA_CAMERA, np.int32)).max() == 0


def test_scene_stays_picklable_after_shapes_are_traced():
    """The shapes' Embree tracer and the world map's texture are cached
    outside the scene: a scene rendered once still pickles (worker
    processes get it pickled)."""
    import pickle
    rng = np.random.default_rng(1)
    n = 1000
    lights = dict(omni_position=np.float32([[0, 2, 0]]), omni_intensity=np.float32([[1, 1, 1]]),
                  omni_spot_axis=np.float32([[0, 0, -1]]), omni_spot_cos_half=np.float32([-2]),
                  omni_spot_blend=np.float32([0]),
                  sphere_center=rng.uniform(-3, 3, (n, 3)).astype(np.float32),
                  sphere_radius=np.full(n, 0.05, np.float32), sphere_radiance=np.ones((n, 3), np.float32),
                  sphere_disk=np.ones(n, np.int32), sphere_visibility=np.full(n, AREA_GLOSSY, np.int32),
                  sphere_spot_axis=np.tile(np.float32([0, 0, -1]), (n, 1)),
                  sphere_spot_cos_half=np.full(n, -2, np.float32), sphere_spot_blend=np.zeros(n, np.float32),
                  world_env_image=np.ones((4, 8, 3), np.float32), world_env_lookup=np.eye(3, dtype=np.float32),
                  world_env_scale=np.ones(3, np.float32), world_env_closest=np.int32(0))
    mirror = (quad((0, -1.0, 0), (3, 0, 0), (0, 0, 3)), 0)
    scene = make_scene([mirror], [dict(specular=0.9, exponent=1e4)], look_at((0, 0.5, 0), (0, -1, 0)), **lights)
    from lightcuts_core import envmap, light_shapes
    light_shapes._CUBE_TRACERS.clear()
    render(scene)
    assert light_shapes._CUBE_TRACERS and envmap._BACKGROUND_TEXTURES     # (both caches were used)
    pickle.dumps(scene)


def test_world_visibility_of_the_background():
    """Scene.world_visibility: the rays it names see the background, the
    others black (a mirror under world_visibility = camera only shows no
    sky; the camera still sees it)."""
    mirror = (quad((0, 3, 0), (0.5, 0, 0), (0, 0, 0.5)), 0)        # a small mirror ahead, facing -y
    lights = dict(directional_direction=np.float32([[0, 0, 1]]), directional_irradiance=np.float32([[1, 1, 1]]),
                  world_color=np.float32([0.2, 0.4, 0.6]))
    scene = make_scene([mirror], [dict(specular=0.9, exponent=1e4)], look_at((0, 0, 0), (0, 1, 0)), **lights)
    full = render(scene).radiance.reshape(-1, 3)
    scene.world_visibility = AREA_CAMERA
    camera_only = render(scene.validate()).radiance.reshape(-1, 3)
    sky = np.all(np.isclose(full, [0.2, 0.4, 0.6], rtol=1e-5), axis=1)
    in_mirror = np.all(np.isclose(full, 0.9 * np.float32([0.2, 0.4, 0.6]), rtol=1e-5), axis=1)
    assert sky.sum() > 100 and in_mirror.sum() > 20
    np.testing.assert_allclose(camera_only[sky], full[sky], rtol=1e-6)
    assert camera_only[in_mirror].max() == 0
    scene.world_visibility = AREA_GLOSSY
    glossy_only = render(scene.validate()).radiance.reshape(-1, 3)
    assert glossy_only[sky].max() == 0
    np.testing.assert_allclose(glossy_only[in_mirror], full[in_mirror], rtol=1e-6)
