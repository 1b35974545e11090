"""Point and spot lights of radius r > 0 (lightcuts_core.sphere_lights):
Soft Falloff (Cycles' disk facing the shaded point) and a spot's cone on the
sphere's oriented lights, against closed forms computed another way, and
Lightcuts against the exact reference with such lights: every pixel within
its cut's error bound (the factors are <= 1, the bounds must still hold),
with and without lower bounds."""

import dataclasses
import math

import numpy as np
import pytest

from cut_bounds import assert_within_cut_bound
from lightcuts_core import conversions, testscenes
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import ShadingPoints, eval_mg

N = 4096
RHO = 0.5


def _sphere_fields(centre, radius, radiance, soft, n=N, first=0, cone=None, seed=0):
    pos, nrm, inten = conversions.sphere_light_to_oriented(centre, radius, radiance, n, seed)
    axis, cos_half, blend = cone if cone is not None else ((0, 0, -1), -2.0, 0.0)
    shape = dict(sphere_center=[centre], sphere_radius=[radius], sphere_radiance=[radiance],
                 sphere_disk=[int(soft)], sphere_visibility=[0], sphere_spot_axis=[axis],
                 sphere_spot_cos_half=[cos_half], sphere_spot_blend=[blend], sphere_first=[first],
                 sphere_count=[n])
    return (pos, nrm, inten), shape


def _lights(parts, shapes):
    out = {k: np.concatenate([p[i] for p in parts]).astype(np.float32)
           for i, k in enumerate(("oriented_position", "oriented_normal", "oriented_intensity"))}
    for k in shapes[0]:
        out[k] = np.asarray(sum((s[k] for s in shapes), []),
                            np.int32 if k in ("sphere_disk", "sphere_visibility", "sphere_first", "sphere_count")
                            else np.float32)
    return out


def _floor_points(xy, z=0.0):
    p = len(xy)
    pos = np.float32([[x, y, z] for x, y in xy])
    n = np.tile(np.float32([0, 0, 1]), (p, 1))
    return ShadingPoints(pos, n, n.copy(), n.copy(), np.full((p, 3), RHO, np.float32),
                         np.zeros((p, 3), np.float32), np.zeros(p, np.float32))


def _irradiance_sum(points, lights):
    """sum over the oriented lights of M*G*I (luminance-free: channel 0) / (rho/pi)."""
    p = points.position.shape[0]
    n = lights["oriented_position"].shape[0]
    pt = np.repeat(np.arange(p), n)
    li = np.tile(np.arange(n), p)
    mg, _, _ = eval_mg("oriented", points, pt, lights, li)
    c = (mg[:, 0] * lights["oriented_intensity"][li, 0]).reshape(p, n).sum(1)
    return c / (RHO / math.pi)


@pytest.mark.parametrize("height", [0.45, 0.8, 2.0])
def test_soft_falloff_is_the_disk_facing_the_point(height):
    """Floor points below and beside a sphere of radius 0.3 m at height h:
    Cycles' disk facing x of radiance L gives E = L pi r^2 cos(alpha) /
    (d^2 + r^2) (the cap of sin^2 = r^2 / (d^2 + r^2)); the sphere without Soft
    Falloff E = L pi r^2 cos(alpha) / d^2 (the point light's), which the soft
    case must not give near the light."""
    r, L = 0.3, 2.0
    centre = (0.0, 0.0, height)
    xy = [(0.0, 0.0), (0.5, 0.0), (1.0, 0.7), (2.5, -1.0)]
    points = _floor_points(xy)
    d = np.array([math.sqrt(x * x + y * y + height * height) for x, y in xy])
    cos_a = height / d
    disk = L * math.pi * r * r * cos_a / (d * d + r * r)
    sphere = L * math.pi * r * r * cos_a / (d * d)
    for soft, want in ((True, disk), (False, sphere)):
        part, shape = _sphere_fields(centre, r, (L, L, L), soft)
        got = _irradiance_sum(points, _lights([part], [shape]))
        np.testing.assert_allclose(got, want, rtol=4e-3, err_msg=f"soft={soft}")
    assert disk[0] < sphere[0] * (1 - 0.5 * r * r / (height * height + r * r))


def test_spot_sphere_cone_and_soft_falloff():
    """A spot sphere far from the point: its light is the point light's
    times Cycles' smoothstep of the direction centre -> x (the samples'
    directions all but coincide), times d^2/(d^2+r^2) with Soft Falloff;
    outside the cone nothing; the plain sphere rows (no factor) untouched."""
    from lightcuts_core.shading import spot_factor
    r, L, h = 0.05, 3.0, 3.0
    cos_half, blend = math.cos(math.radians(30)), 0.4
    xy = [(0.0, 0.0), (1.0, 0.5), (1.5, 0.3), (3.0, 0.0)]
    points = _floor_points(xy)
    d = np.array([math.sqrt(x * x + y * y + h * h) for x, y in xy])
    cos_axis = np.float32(h / d)                               # axis straight down
    cone = spot_factor(cos_axis, np.full(4, cos_half, np.float32), np.full(4, blend, np.float32))
    assert cone[0] == 1 and 0 < cone[2] < 1 and cone[3] == 0
    part0, plain = _sphere_fields((-4.0, 0.0, 1.0), 0.2, (L, L, L), False, n=512)
    part, shape = _sphere_fields((0.0, 0.0, h), r, (L, L, L), True, n=1024, first=512,
                                 cone=((0, 0, -1), cos_half, blend))
    lights = _lights([part0, part], [plain, shape])
    both = _irradiance_sum(points, lights)
    only_plain = _irradiance_sum(points, _lights([part0], [plain]))
    want = L * math.pi * r * r * (h / d) / (d * d + r * r) * cone
    np.testing.assert_allclose(both - only_plain, want, rtol=3e-3, atol=1e-7)
    free = {k: v for k, v in _lights([part0], [plain]).items() if not k.startswith("sphere_")}
    np.testing.assert_array_equal(only_plain, _irradiance_sum(points, free))   # no factor: unchanged


def _scene_with_spheres():
    """tiny_scene (floor, glossy back wall, an occluder at z = 1) lit by a
    soft sphere of 0.4 m near the floor and the wall and a soft-off spot
    sphere of 0.3 m whose cone crosses the floor, plus its own lights."""
    base = testscenes.tiny_scene(48, 36)
    soft_part, soft = _sphere_fields((0.9, 1.2, 0.7), 0.4, (1.5, 1.4, 1.2), True, n=1024)
    spot_part, spot = _sphere_fields((-1.0, -0.3, 1.9), 0.3, (4.0, 4.0, 4.0), False, n=1024, first=1024,
                                     cone=((0.3, 0.2, -0.93), math.cos(math.radians(35)), 0.3), seed=1)
    own = (base.oriented_position, base.oriented_normal, base.oriented_intensity)
    lights = _lights([soft_part, spot_part, own], [soft, spot])
    lights.pop("sphere_visibility")
    return dataclasses.replace(base, **lights, sphere_visibility=np.zeros(2, np.int32)).validate()


@pytest.fixture(scope="module")
def renderer_and_reference():
    scene = _scene_with_spheres()
    renderer = Renderer(scene)
    yield scene, renderer, renderer.render(RenderSettings(reference=True))
    renderer.close()


@pytest.mark.parametrize("mode", [dict(block_cuts=False, visibility_grid=False),
                                  dict(block_cuts=True, visibility_grid=False),
                                  dict(block_cuts=False, lower_bounds=True, visibility_grid=False)],
                         ids=["plain", "block", "lower"])
def test_lightcuts_within_bounds_with_sphere_factors(renderer_and_reference, mode):
    scene, renderer, reference = renderer_and_reference
    result = renderer.render(RenderSettings(error=0.02, **mode))
    assert_within_cut_bound(result, reference, str(mode))
    strict = renderer.render(RenderSettings(error=0.005, **mode))
    lum, ref = strict.radiance @ _lum(), reference.radiance @ _lum()
    lit = ref > 1e-3 * np.median(ref[ref > 0])
    assert np.mean(np.abs(lum - ref)[lit] / ref[lit]) <= 0.005


def test_the_factors_change_the_image(renderer_and_reference):
    """Without sphere_first/count (no factor) the same lights render
    measurably brighter: the factors are applied on the rendered path."""
    scene, renderer, reference = renderer_and_reference
    plain = dataclasses.replace(scene, sphere_count=np.zeros(2, np.int32)).validate()
    r2 = Renderer(plain)
    try:
        other = r2.render(RenderSettings(reference=True))
    finally:
        r2.close()
    lum, ref = other.radiance @ _lum(), reference.radiance @ _lum()
    assert lum.sum() > 1.05 * ref.sum()


def _lum():
    return np.array([0.2126, 0.7152, 0.0722])


def test_sphere_ranges_are_validated_and_saved(tmp_path):
    from lightcuts_core.scene import SceneError, load_scene, save_scene
    scene = _scene_with_spheres()
    save_scene(tmp_path / "s.npz", scene)
    back = load_scene(tmp_path / "s.npz")
    np.testing.assert_array_equal(back.sphere_first, [0, 1024])
    np.testing.assert_array_equal(back.sphere_count, [1024, 1024])
    with pytest.raises(SceneError, match="sphere_first, sphere_count"):
        dataclasses.replace(scene, sphere_first=np.int32([0, 1500])).validate()
    old = dataclasses.replace(scene, sphere_first=None, sphere_count=None).validate()
    np.testing.assert_array_equal(old.sphere_count, [0, 0])     # absent: no factor


def test_nodes_over_factor_lights_get_no_lower_bound():
    """De Bodt & Dutre's lower bound of a soft sphere light's leaf (the
    sphere's value, no factor) exceeds its shaded M*G near the light (so it
    must not be used), and FullVisibility gives those nodes none; the other
    oriented lights' leaves keep theirs."""
    from lightcuts_core.fullvisibility import FullVisibility
    from lightcuts_core.lightforest import LightForest
    from lightcuts_core.lowerbounds import lower_bound_mg
    scene = _scene_with_spheres()
    forest = LightForest.build(scene, seed=0)
    oriented = forest.kind == 1
    leaves = np.flatnonzero(forest.leaf & oriented)
    soft = leaves[forest.rep[leaves] < 1024]                    # the soft sphere's lights
    own = leaves[forest.rep[leaves] >= 2048]                    # tiny_scene's own oriented light
    points = _floor_points([(0.9, 1.2)], z=0.0)                 # right below the soft sphere
    pt = np.zeros(soft.size, np.int64)
    lb = lower_bound_mg("oriented", points, pt, forest.bbox_min[soft], forest.bbox_max[soft],
                        forest.cone_axis[soft], forest.cone_cos[soft])
    mg, _, _ = eval_mg("oriented", points, pt, scene, forest.rep[soft])
    assert (lb[:, 0] > mg[:, 0] * 1.2).any()                   # the factor ~ 0.75 here
    fv = FullVisibility(scene, forest, 1e-4)
    assert fv.sphere_nodes[soft].all() and not fv.sphere_nodes[own].any()
    errors = fv.lower_errors(forest, points, pt, soft)
    assert not errors.any()


def test_cached_visibility_grid_is_not_reused_across_soft_falloff(tmp_path):
    """A Soft Falloff sphere's shadow rays end on Cycles' disk, the grid's
    too (visgrid.RayEnds), so a grid built with Soft Falloff on is not
    proven for the rays of the scene with it off (or the spheres' ranges
    dropped): its cache key (visgrid.cache_key: each light's ray-end
    radius) differs, the toggled scene's grid is built again, with the
    marks and the image of a build in an empty cache (the scene without
    the ranges, whose rays are the same, reuses it); each render is
    within its cut's bound of the toggled scene's exact reference."""
    from lightcuts_core.visgrid import VisibilityGrid
    soft = _scene_with_spheres()
    hard = dataclasses.replace(soft, sphere_disk=np.zeros_like(soft.sphere_disk)).validate()
    plain = dataclasses.replace(soft, sphere_count=np.zeros_like(soft.sphere_count)).validate()
    grid = dict(visibility_grid=True, visibility_grid_adaptive=False, visibility_cache_dir=str(tmp_path),
                block_cuts=False)
    first = Renderer(soft)
    try:
        first.render(RenderSettings(error=0.02, **grid))
        built = first.visibility
        assert not built.from_cache and built.stats["invisible_pairs"] > 0, built.stats
    finally:
        first.close()
    keys = []
    for other in (hard, plain):
        r = Renderer(other)
        try:
            result = r.render(RenderSettings(error=0.02, **grid))
            keys.append(r.visibility.key)
            # (without Soft Falloff both scenes' rays end on the lights: the same key, hard's grid reused)
            assert r.visibility.from_cache == (other is plain) and r.visibility.key != built.key
            reference = r.render(RenderSettings(reference=True))
        finally:
            r.close()
        cold = Renderer(other)
        try:
            empty = cold.render(RenderSettings(error=0.02, **dict(grid, visibility_cache_dir=str(tmp_path / "e"))))
            np.testing.assert_array_equal(cold.visibility.marks, r.visibility.marks)
        finally:
            cold.close()
        np.testing.assert_array_equal(result.radiance, empty.radiance)
        assert_within_cut_bound(result, reference, "grid across the sphere fields")
    assert keys[0] == keys[1]


def test_grid_rays_to_a_cut_soft_sphere_end_on_the_disk(monkeypatch):
    """The visibility grid's rays to the lights of a Soft Falloff sphere
    sunk into the floor (cut: the render's rays end on the disk facing
    the shaded point at every distance) end on that disk too: a mark
    "every ray blocked" is then the render's rays' (a ray to the sphere is
    blocked where the disk's is not: the floor hides the sphere's lower
    lights, not the disk's points above the floor). Recorded ends inside
    the ball lie on the disk facing their origin; rays to the sphere would
    all end on its surface."""
    from lightcuts_core import visgrid
    from lightcuts_core.lightforest import LightForest
    from lightcuts_core.raytrace import Tracer
    scene = _floor_sphere_scene()
    ends = []
    real = visgrid.occluder_tracer

    class Recording:
        def __init__(self, inner):
            self.inner = inner

        def occluded(self, origin, direction, tfar, threads=None):
            ends.append((origin.copy(), origin + direction * tfar[:, None]))
            return self.inner.occluded(origin, direction, tfar)

    monkeypatch.setattr(visgrid, "occluder_tracer", lambda s, t: Recording(real(s, t)))
    tracer = Tracer(scene.tri_vertices, threads=1)
    try:
        forest = LightForest.build(scene)
        visgrid.VisibilityGrid.build(scene, forest, tracer, max_depth=4)
    finally:
        tracer.close()
    origin = np.concatenate([o for o, _ in ends]).astype(np.float64)
    end = np.concatenate([e for _, e in ends]).astype(np.float64)
    c, r = np.float64([0.8, 0.2, 0.05]), 0.35
    rc = np.linalg.norm(end - c, axis=1)
    inside = rc < 0.98 * r
    assert inside.sum() > 1000, inside.sum()
    axis = c - origin[inside]
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    assert np.abs(np.einsum("ij,ij->i", end[inside] - c, axis)).max() < 2e-3     # on the disk facing the origin


@pytest.mark.parametrize("d", [0.45, 0.8, 4.0])
def test_soft_falloff_shadow_rays_end_on_the_disk(d):
    """sphere_lights.soft_falloff_rays: the shadow rays of a Soft Falloff
    sphere's lights end on Cycles' disk (radius r through the centre,
    facing x), the silhouette on its rim, and the sphere's light (each
    light's solid angle, cos_l dA / dist^2) spreads over the disk's cone
    uniformly in solid angle, as the disk's uniform radiance does: the
    share within angle phi of the axis is (1 - cos phi) / (1 - cos
    phi_max). Farther than r / SOFT_RAY_MIN (d = 4 m) and without Soft
    Falloff the rays keep the sphere's ends."""
    from lightcuts_core.sphere_lights import SOFT_RAY_MIN, soft_falloff_rays
    r, centre = 0.3, np.array([0.2, -0.1, 1.0])
    lights = _lights(*zip(_sphere_fields(centre, r, (1, 1, 1), True, n=20000, seed=3)))
    x = (centre + d * np.array([0.6, 0.0, -0.8])).astype(np.float32)[None]
    y = lights["oriented_position"].astype(np.float64)
    n_y = lights["oriented_normal"].astype(np.float64)
    v = y - x
    dist = np.linalg.norm(v, axis=1)
    cos_l = -np.einsum("ij,ij->i", n_y, v) / dist
    lit = cos_l > 0
    idx = np.arange(y.shape[0])
    wi = (v / dist[:, None]).astype(np.float32)
    tfar = dist.astype(np.float32)
    soft_falloff_rays(x, np.zeros(idx.size, np.int64), lights, idx, wi, tfar, lit, 0.0)
    end = x.astype(np.float64) + wi * tfar[:, None].astype(np.float64)
    if r < SOFT_RAY_MIN * (d - r):
        np.testing.assert_allclose(end, y, atol=1e-5)
        return
    assert r > SOFT_RAY_MIN * math.sqrt(d * d - r * r)            # (every lit light's ray moves)
    axis = (centre - x[0]) / np.linalg.norm(centre - x[0])
    on = end[lit] - centre
    assert np.abs(on @ axis).max() < 1e-4                          # in the disk's plane
    assert np.linalg.norm(on, axis=1).max() <= r * (1 + 1e-4)      # within its radius
    assert np.linalg.norm(on, axis=1).max() > 0.98 * r             # the silhouette reaches the rim
    np.testing.assert_allclose(end[~lit], y[~lit], atol=1e-5)      # (no M*G: untouched)
    # solid angle of the sphere's light by the angle of its ray's end from the axis
    w = (cos_l * 4 * math.pi * r * r / y.shape[0] / dist ** 2)[lit]
    cos_end = (end[lit] - x[0]) @ axis / np.linalg.norm(end[lit] - x[0], axis=1)
    cos_max = d / math.sqrt(d * d + r * r)
    for frac in (0.25, 0.5, 0.75):
        cos_phi = 1 - frac * (1 - cos_max)
        np.testing.assert_allclose(w[cos_end >= cos_phi].sum() / w.sum(), frac, atol=0.02)
    # without Soft Falloff the rays are the sphere's
    hard = dict(lights, sphere_disk=np.zeros(1, np.int32))
    wi2, tfar2 = (v / dist[:, None]).astype(np.float32), dist.astype(np.float32)
    soft_falloff_rays(x, np.zeros(idx.size, np.int64), hard, idx, wi2, tfar2, lit, 0.0)
    np.testing.assert_array_equal(tfar2, dist.astype(np.float32))


def _cone_quadrature(cos_a, sin2, n=600):
    """E / L of a uniform cone (half-angle sin^2 = sin2, axis at cos_a to
    the normal z) clipped by the horizon, by the midpoint rule over the
    cone's (cos theta, phi): another way than sphere_lights.cone_irradiance."""
    cs = math.sqrt(1 - sin2)
    ct = 1 - (np.arange(n) + 0.5) / n * (1 - cs)                # uniform in solid angle
    ph = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi
    ct, ph = np.meshgrid(ct, ph, indexing="ij")
    st = np.sqrt(1 - ct * ct)
    sa = math.sqrt(1 - cos_a * cos_a)
    z = ct * cos_a - st * np.cos(ph) * sa                       # dot(n, direction)
    return 2 * math.pi * (1 - cs) * np.maximum(z, 0).mean()


def test_cone_irradiance_against_quadrature():
    """sphere_lights.cone_irradiance (the clipped cone's closed form) against
    the midpoint rule, above, across and below the horizon."""
    from lightcuts_core.sphere_lights import cone_irradiance
    for cos_a in (0.95, 0.6, 0.3, 0.1, 0.0, -0.1, -0.3, -0.6):
        for sin2 in (0.01, 0.1, 0.3, 0.6, 0.9):
            want = _cone_quadrature(cos_a, sin2)
            got = float(cone_irradiance(cos_a, sin2))
            assert abs(got - want) <= 2e-5 * max(want, 1e-3), (cos_a, sin2, got, want)


@pytest.mark.parametrize("zc", [0.2, 0.1, 0.0, -0.1, -0.2])
def test_soft_falloff_on_the_horizon_is_the_clipped_disk(zc):
    """A Soft Falloff sphere of radius 0.3 m through the floor (its centre
    at height zc, part of it below every nearby floor point's tangent
    plane): the floor's irradiance is Cycles' disk (sin^2 = r^2 / (d^2 +
    r^2), facing x) clipped by the horizon, L cone_irradiance(zc / d, .);
    d^2 / (d^2 + r^2) times the clipped sphere (the factor before) is up to
    27% (zc = 0) and many times (zc < 0) too bright there."""
    from lightcuts_core.sphere_lights import cone_irradiance
    r, L = 0.3, 2.0
    xy = [(0.45, 0.0), (0.6, 0.2), (1.0, 0.0), (2.0, 0.5), (0.0, 1.1)]
    d2 = np.array([x * x + y * y + zc * zc for x, y in xy])
    cos_a = zc / np.sqrt(d2)
    want = L * cone_irradiance(cos_a, r * r / (d2 + r * r))
    before = L * cone_irradiance(cos_a, r * r / d2) * d2 / (d2 + r * r)
    part, shape = _sphere_fields((0.0, 0.0, zc), r, (L, L, L), True)
    got = _irradiance_sum(_floor_points(xy), _lights([part], [shape]))
    np.testing.assert_allclose(got, want, rtol=2e-3)
    assert (before / want).max() > 1.02


def test_horizon_factor_is_within_0_1_and_not_the_soft_factor():
    """horizon_factor over random straddling configurations: in [0, 1]
    (the light tree's bounds, which leave the factors out, stay >= every
    pair's M*G) and no more than d^2 / (d^2 + r^2) (clipping the sphere's
    cone only removes negative cosines, so the clipped sphere gives at
    least pi sin^2 cos(alpha)), which it equals on the rim (|h| -> r) and
    is well below for some pairs."""
    from lightcuts_core.sphere_lights import horizon_factor
    rng = np.random.default_rng(4)
    r = rng.uniform(0.01, 1.0, 100000)
    d2 = (r * rng.uniform(1.0001, 20, r.size)) ** 2
    h = r * rng.uniform(-1, 1, r.size)
    f = horizon_factor(h, d2, r * r)
    soft = d2 / (d2 + r * r)
    assert np.all((f >= 0) & (f <= 1))
    assert np.all(f <= soft * (1 + 1e-9)) and (f < soft * 0.8).any()
    rim = horizon_factor(r * (1 - 1e-9), d2, r * r)
    np.testing.assert_allclose(rim, soft, rtol=1e-6)


def _floor_sphere_scene():
    """tiny_scene with a Soft Falloff sphere of 0.35 m sunk into the floor
    (centre at z = 0.05) by the occluder, and its own lights."""
    base = testscenes.tiny_scene(48, 36)
    part, shape = _sphere_fields((0.8, 0.2, 0.05), 0.35, (2.0, 1.8, 1.5), True, n=1024, seed=2)
    own = (base.oriented_position, base.oriented_normal, base.oriented_intensity)
    lights = _lights([part, own], [shape])
    lights.pop("sphere_visibility")
    return dataclasses.replace(base, **lights, sphere_visibility=np.zeros(1, np.int32)).validate()


def test_lightcuts_at_error_0_equals_the_reference_on_the_horizon():
    """The sphere sunk into the floor: Lightcuts at error 0 (every light its
    own cluster) equals the exact reference (they share the horizon factor
    and the disk's rays), plain, block cuts, lower bounds; the factor
    changes the image (against d^2 / (d^2 + r^2) everywhere)."""
    from lightcuts_core import sphere_lights
    scene = _floor_sphere_scene()
    renderer = Renderer(scene)
    try:
        ref = renderer.render(RenderSettings(reference=True)).radiance
        for kw in (dict(block_cuts=False, visibility_grid=False), dict(block_cuts=True, visibility_grid=False),
                   dict(block_cuts=False, visibility_grid=False, lower_bounds=True)):
            img = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, **kw)).radiance
            want = (renderer.render(RenderSettings(reference=True, lower_bounds=True)).radiance
                    if kw.get("lower_bounds") else ref)   # (with lower bounds the rays start shadow.proof_offset off: that mode's exact reference)
            np.testing.assert_allclose(img, want, rtol=2e-4, atol=1e-6 * ref.max(), err_msg=str(kw))
    finally:
        renderer.close()
    orig = sphere_lights._horizon_rows
    sphere_lights._horizon_rows = lambda *a, **k: None          # the factor before: soft everywhere
    try:
        r2 = Renderer(scene)
        try:
            before = r2.render(RenderSettings(reference=True)).radiance
        finally:
            r2.close()
    finally:
        sphere_lights._horizon_rows = orig
    y, yb = ref @ _lum(), before @ _lum()
    lit = y > 1e-3 * y.max()
    print(f"d^2/(d^2+r^2) everywhere instead: {int((yb[lit] > 1.02 * y[lit]).sum())} of {int(lit.sum())} lit "
          f"pixels > 2% brighter, max {100 * (yb[lit] / y[lit]).max() - 100:.1f}%")
    assert (yb[lit] / y[lit]).max() > 1.05


def _oriented_ancestors(forest):
    """Every (node, leaf below it) pair of the forest's oriented trees:
    (anc (Q,) node indices, leaf (Q,) leaf indices), each leaf with itself
    and every ancestor up to its root."""
    oriented = np.flatnonzero(forest.kind == 1)
    parent = np.full(forest.rep.shape[0], -1)
    inner = oriented[~forest.leaf[oriented]]
    parent[forest.shared[inner]] = inner
    parent[forest.other[inner]] = inner
    leaves = oriented[forest.leaf[oriented]]
    anc, leaf = [leaves], [leaves]
    up = parent[leaves]
    while (up >= 0).any():
        keep = up >= 0
        anc.append(up[keep])
        leaf.append(leaves[keep])
        leaves, up = leaves[keep], parent[up[keep]]
    return np.concatenate(anc), np.concatenate(leaf)


def test_tree_bounds_hold_over_horizon_pairs():
    """Every node of the light forest over the sunk sphere bounds the
    shaded M*G (with the horizon factor) of each oriented light below it,
    at floor points around the sphere (where it straddles their horizon)."""
    from lightcuts_core.bounds import upper_bound_mg
    from lightcuts_core.lightforest import LightForest
    scene = _floor_sphere_scene()
    forest = LightForest.build(scene, seed=0)
    anc, leaf = _oriented_ancestors(forest)
    ang = np.linspace(0, 2 * math.pi, 7, endpoint=False)
    xy = [(0.8 + s * math.cos(a), 0.2 + s * math.sin(a)) for s in (0.4, 0.5, 0.8) for a in ang]
    points = _floor_points(xy)
    p = len(xy)
    pt = np.repeat(np.arange(p), anc.size)
    nodes, lights = np.tile(anc, p), np.tile(forest.rep[leaf], p)
    mg, _, _ = eval_mg("oriented", points, pt, scene, lights)
    ub = upper_bound_mg("oriented", points, pt, forest.bbox_min[nodes], forest.bbox_max[nodes],
                        forest.cone_axis[nodes], forest.cone_cos[nodes])
    assert (mg[:, 0] > 0).sum() > 1000
    assert np.all(ub >= mg), (mg - ub).max()


def test_disk_rays_below_the_surface_keep_the_sphere():
    """A Soft Falloff sphere whose centre is 0.1 m below the floor: from a
    floor point 0.45 m away some lights above the floor map onto disk
    points below it (the disk faces x, its axis points down); with the
    points' geometric normals those rays keep the sphere's ends (above the
    floor: not blocked by the floor they leave), the others end on the disk."""
    from lightcuts_core.sphere_lights import soft_falloff_rays
    r, centre = 0.3, np.array([0.0, 0.0, -0.1])
    lights = _lights(*zip(_sphere_fields(centre, r, (1, 1, 1), True, n=4096, seed=5)))
    x = np.float32([[0.45, 0.0, 0.0]])
    n = np.float32([[0, 0, 1]])
    y = lights["oriented_position"].astype(np.float64)
    v = y - x
    dist = np.linalg.norm(v, axis=1)
    lit = (-np.einsum("ij,ij->i", lights["oriented_normal"], v) > 0) & (v[:, 2] > 0)
    idx = np.arange(y.shape[0])
    ends = []
    for normal in (None, n):
        wi, tfar = (v / dist[:, None]).astype(np.float32), dist.astype(np.float32)
        soft_falloff_rays(x, np.zeros(idx.size, np.int64), lights, idx, wi, tfar, lit, 0.0, geo_normal=normal)
        ends.append(x + wi * tfar[:, None])
    below = lit & (ends[0][:, 2] < 0)
    assert below.sum() > 5                                       # without normals: rays into the floor
    assert np.all(ends[1][lit][:, 2] > 0)
    np.testing.assert_allclose(ends[1][below], y[below], atol=1e-5)
    np.testing.assert_array_equal(ends[1][lit & ~below], ends[0][lit & ~below])


def test_spheres_cut_by_geometry_take_the_disk_rays_at_any_distance():
    """sphere_lights.cut_rows: the sphere sunk into the floor is cut (its
    lights flagged), a Soft Falloff sphere in the air is not; with the
    scene's tracer a far point's rays to the cut sphere's lights end on
    the disk (without it, farther than r / SOFT_RAY_MIN, on the sphere)."""
    from lightcuts_core.raytrace import Tracer
    from lightcuts_core.sphere_lights import SOFT_RAY_MIN, cut_rows, soft_falloff_rays
    base = _floor_sphere_scene()
    air_part, air = _sphere_fields((-1.0, -0.3, 1.6), 0.3, (1.0, 1.0, 1.0), True, n=512, first=1024, seed=3)
    own = (base.oriented_position[1024:], base.oriented_normal[1024:], base.oriented_intensity[1024:])
    sunk_part = (base.oriented_position[:1024], base.oriented_normal[:1024], base.oriented_intensity[:1024])
    _, sunk = _sphere_fields((0.8, 0.2, 0.05), 0.35, (2.0, 1.8, 1.5), True, n=1024, seed=2)
    lights = _lights([sunk_part, air_part, own], [sunk, air])
    lights.pop("sphere_visibility")
    scene = dataclasses.replace(base, **lights, sphere_visibility=np.zeros(2, np.int32)).validate()
    tracer = Tracer(scene.tri_vertices, threads=1)
    try:
        rows = cut_rows(scene, tracer)
        assert rows[:1024].all() and not rows[1024:].any()
        assert cut_rows(scene, None) is None
        x = np.float32([[-1.2, -1.6, 0.0]])                       # 2.6 m from the sunk sphere's centre
        idx = np.arange(1024)
        v = scene.oriented_position[idx] - x
        dist = np.linalg.norm(v, axis=1)
        lit = (-np.einsum("ij,ij->i", scene.oriented_normal[idx], v) > 0) & (v[:, 2] > 0)
        assert 0.35 < SOFT_RAY_MIN * dist.min()
        ends = []
        for t in (None, tracer):
            wi, tfar = (v / dist[:, None]).astype(np.float32), dist.astype(np.float32)
            soft_falloff_rays(x, np.zeros(idx.size, np.int64), scene, idx, wi, tfar, lit, 0.0,
                              geo_normal=np.float32([[0, 0, 1]]), tracer=t)
            ends.append(x + wi * tfar[:, None])
        np.testing.assert_allclose(ends[0], scene.oriented_position[idx], atol=1e-5)
        axis = np.float32([0.8, 0.2, 0.05]) - x[0]
        axis /= np.linalg.norm(axis)
        moved = lit & (np.abs(ends[1] - scene.oriented_position[idx]).max(axis=1) > 1e-4)
        assert moved.sum() > 0.9 * lit.sum()
        assert np.abs((ends[1][moved] - np.float32([0.8, 0.2, 0.05])) @ axis).max() < 1e-3   # on the disk
    finally:
        tracer.close()


def _disk_spot_irradiance(x, centre, r, L, axis, cos_half, blend, n=400):
    """E / (1) at floor point x (3,) from Cycles' disk of radius r at centre
    facing x, radiance L, each sample attenuated by the smoothstep of the
    direction sample -> x (spot.h): a polar quadrature of the disk (n x n)."""
    from lightcuts_core.shading import spot_factor
    x, c = np.asarray(x, np.float64), np.asarray(centre, np.float64)
    a = (x - c) / np.linalg.norm(x - c)
    u = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    rho = (np.arange(n) + 0.5) / n * r
    phi = (np.arange(n) + 0.5) / n * 2 * np.pi
    rr, pp = np.meshgrid(rho, phi, indexing="ij")
    p = c + rr[..., None] * (np.cos(pp)[..., None] * u + np.sin(pp)[..., None] * v)
    w = x - p
    t = np.linalg.norm(w, axis=-1)
    w /= t[..., None]
    cos_p = w @ a                                        # the disk's cosine towards x
    cos_i = np.maximum(-w[..., 2], 0)                    # the floor's (normal +z)
    cone = spot_factor((w @ np.asarray(axis, np.float64)).astype(np.float32),
                       np.full(w.shape[:2], cos_half, np.float32), np.full(w.shape[:2], blend, np.float32))
    dA = rr * (r / n) * (2 * np.pi / n)
    return float(np.sum(L * cos_i * cone * cos_p / (t * t) * dA))


@pytest.mark.parametrize("x", [(0.0, 0.2, 0.0), (0.5, 0.6, 0.0), (0.0, 0.45, 0.0), (0.0, 1.2, 0.0)])
def test_spot_cone_with_soft_falloff_is_the_disk_samples(x):
    """A spot of radius 0.3 m with Soft Falloff, 0.5 m above the floor
    (both cones above every floor point's horizon), aimed along the floor:
    Cycles attenuates each disk sample by its own direction to x, so the
    irradiance is the disk's quadrature with the cone per sample
    (_disk_spot_irradiance), not the sphere's points' cone times the disk
    (sphere_lights._disk_cos_axis). Measured -5.2%, -0.8%, -3.7%, 0.0%
    (the cone is the disk image's, the floor's cosine still the sphere
    point's); with the sphere points' cone +367%, +27%, +1.0%, 0.0%."""
    r, L, centre = 0.3, 2.0, (0.0, 0.0, 0.5)
    axis = np.float32([0.0, 0.97, -0.243])
    axis /= np.linalg.norm(axis)
    cos_half, blend = math.cos(math.radians(30)), 0.5
    part, shape = _sphere_fields(centre, r, (L, L, L), True, n=N, cone=(tuple(axis), cos_half, blend))
    got = _irradiance_sum(_floor_points([x[:2]]), _lights([part], [shape]))[0]
    want = _disk_spot_irradiance(x, centre, r, L, axis, cos_half, blend)
    assert want > 0.005
    np.testing.assert_allclose(got, want, rtol=0.06)


def test_points_inside_a_soft_sphere_get_the_disk():
    """Floor points inside a Soft Falloff sphere of 0.35 m (centre 0.05 m
    above, and 0.1 m below the floor): Cycles' disk through the centre facing
    x still lights them (point.h), E = L times the disk's cone (sin^2 = r^2
    / (d^2 + r^2)) clipped by x's horizon (cone_irradiance); the sphere's
    lights all face away from them (0 before)."""
    from lightcuts_core.sphere_lights import cone_irradiance
    r, L = 0.35, 2.0
    for h in (0.05, -0.1):
        xy = [(0.1, 0.05), (0.25, 0.0), (0.0, 0.3), (0.32, 0.0)] + ([(0.0, 0.0)] if h > 0 else [])
        points = _floor_points(xy)
        d = np.array([math.sqrt(x * x + y * y + h * h) for x, y in xy])
        assert np.all(d < r)
        want = L * cone_irradiance(h / d, r * r / (d * d + r * r))
        part, shape = _sphere_fields((0.0, 0.0, h), r, (L, L, L), True, n=1024)
        got = _irradiance_sum(points, _lights([part], [shape]))
        np.testing.assert_allclose(got, want, rtol=3e-3, err_msg=f"h={h}")
        assert want.min() > 0.1 * L


def test_tree_bounds_hold_inside_and_near_the_soft_sphere():
    """Every node of the light forest over the sunk sphere bounds the
    shaded M*G of each oriented light below it (the disk's pairs,
    sphere_lights.inside_disk) at floor points inside the sphere and just
    outside it, and a glossy point; the error bounds (NodeTable) too."""
    from lightcuts_core.bounds import NodeTable, error_bound, upper_bound_mg
    from lightcuts_core.lightforest import LightForest
    from lightcuts_core.shading import LUMINANCE
    scene = _floor_sphere_scene()
    forest = LightForest.build(scene, seed=0)
    assert forest.soft_ball is not None
    anc, leaf = _oriented_ancestors(forest)
    ang = np.linspace(0, 2 * math.pi, 5, endpoint=False)
    xy = [(0.8 + s * math.cos(a), 0.2 + s * math.sin(a)) for s in (0.0, 0.1, 0.25, 0.33, 0.345, 0.35, 0.4)
          for a in ang]
    points = _floor_points(xy)
    p = len(xy)
    points.specular[p // 2:] = 0.3                       # glossy points too
    points.exponent[p // 2:] = 40.0
    points.__post_init__()
    pt = np.repeat(np.arange(p), anc.size)
    nodes, lights = np.tile(anc, p), np.tile(forest.rep[leaf], p)
    mg, _, _ = eval_mg("oriented", points, pt, scene, lights)
    ub = upper_bound_mg("oriented", points, pt, forest.bbox_min[nodes], forest.bbox_max[nodes],
                        forest.cone_axis[nodes], forest.cone_cos[nodes], soft_ball=forest.soft_ball[nodes])
    centre = scene.sphere_center[0]
    inside = np.linalg.norm(points.position[pt] - centre, axis=1) < scene.sphere_radius[0]
    assert (mg[inside, 0] > 0).sum() > 10000 and (mg[~inside, 0] > 0).sum() > 1000
    assert np.all(ub >= mg), (mg - ub).max()
    assert np.isfinite(ub[inside & (mg[:, 0] > 0)]).mean() > 0.5     # (not merely infinite)
    # the bound of the disk's pairs shrinks down the sphere's subtree with the nodes' cones of
    # normals (bounds._disk_sector): at the leaves, far below the bound without the cone
    from lightcuts_core.bounds import soft_inside_bound
    rows, sector = soft_inside_bound(points, pt, forest.soft_ball[nodes], forest.cone_axis[nodes],
                                     forest.cone_cos[nodes])
    _, ball = soft_inside_bound(points, pt, forest.soft_ball[nodes])
    assert np.all(sector <= ball)
    at_leaf = forest.leaf[nodes[rows]] & (ball[:, 0] > 0) & np.isfinite(ball[:, 0])
    assert np.median(sector[at_leaf, 0] / ball[at_leaf, 0]) < 0.5
    table = NodeTable(forest.bbox_min, forest.bbox_max, forest.intensity, forest.cone_axis, forest.cone_cos,
                      soft_ball=forest.soft_ball)
    err = error_bound("oriented", points, pt, table, nodes)
    want = (mg * forest.intensity[nodes] * LUMINANCE).sum(1)
    assert np.all(err >= want * (1 - 1e-5)), (want - err).max()


@pytest.mark.parametrize("mode", [dict(block_cuts=False, visibility_grid=False),
                                  dict(block_cuts=True, visibility_grid=False),
                                  dict(block_cuts=True)], ids=["plain", "block", "grid"])
def test_lightcuts_within_bounds_inside_the_sunk_sphere(mode):
    """The sphere sunk into the floor: the floor pixels inside it are lit
    by the disk (reference), and Lightcuts at 2% keeps every pixel within
    its cut's error bound there too (plain, block cuts, the visibility
    grid), with cuts that do not take every light of the sphere."""
    scene = _floor_sphere_scene()
    renderer = Renderer(scene)
    try:
        ref = renderer.render(RenderSettings(reference=True))
        result = renderer.render(RenderSettings(error=0.02, **mode))
    finally:
        renderer.close()
    assert_within_cut_bound(result, ref, str(mode))
    assert result.cut_size.mean() < 0.5 * scene.sphere_count[0]


def _floor_spot_scene():
    """tiny_scene with a Soft Falloff spot sphere of 0.3 m, its centre 0.25 m
    above the floor, aimed along the floor (80 deg, blend 1), and its own
    lights (the addon's spot_horizon scene in small)."""
    base = testscenes.tiny_scene(48, 36)
    axis = np.array([1.0, 0.2, -0.25])
    axis /= np.linalg.norm(axis)
    part, shape = _sphere_fields((0.3, 0.0, 0.25), 0.3, (3.0, 2.8, 2.5), True, n=1024, seed=3,
                                 cone=(tuple(axis), math.cos(math.radians(40)), 1.0))
    own = (base.oriented_position, base.oriented_normal, base.oriented_intensity)
    lights = _lights([part, own], [shape])
    lights.pop("sphere_visibility")
    return dataclasses.replace(base, **lights, sphere_visibility=np.zeros(1, np.int32)).validate()


def test_tree_bounds_hold_near_a_soft_spot_sphere():
    """The spot sphere over the floor: every node bounds the M*G (the disk's
    pairs within DISK_MAP_SPOT r, with the cone from each disk point) of each of
    its lights at floor points around, in front of and behind the spot
    (out to 7 r), and the bound of the disk's pairs takes the cone
    (soft_spot_bound: behind the spot far below the bound without it), as
    the usual bound of a node of the spot's lights does beyond the map."""
    from lightcuts_core import bounds
    from lightcuts_core.lightforest import LightForest
    from lightcuts_core.sphere_lights import DISK_MAP_SPOT
    scene = _floor_spot_scene()
    forest = LightForest.build(scene, seed=0)
    anc, leaf = _oriented_ancestors(forest)
    r = 0.3
    ang = np.linspace(0, 2 * math.pi, 9, endpoint=False)
    xy = [(0.3 + s * r * math.cos(a), s * r * math.sin(a))
          for s in (0.5, 0.9, 1.2, 1.6, 2.5, 0.98 * float(DISK_MAP_SPOT), 1.02 * float(DISK_MAP_SPOT), 4.5, 7.0)
          for a in ang]
    points = _floor_points(xy)
    p = len(xy)
    pt = np.repeat(np.arange(p), anc.size)
    nodes, lights = np.tile(anc, p), np.tile(forest.rep[leaf], p)
    mg, _, _ = eval_mg("oriented", points, pt, scene, lights)
    ub = bounds.upper_bound_mg("oriented", points, pt, forest.bbox_min[nodes], forest.bbox_max[nodes],
                               forest.cone_axis[nodes], forest.cone_cos[nodes], soft_ball=forest.soft_ball[nodes])
    assert (mg[:, 0] > 0).sum() > 10000
    assert np.all(ub >= mg), (mg - ub).max()
    # where every pair of a node is the disk's (bounds.soft_disk_only: its lights all the sphere's, x
    # within the map radius) the disk's bound alone: there the usual one (the sphere's lights, no cone)
    # was most of it (cuts reached max_cut at the cone's edge)
    only = bounds.soft_disk_only(points.position[pt], forest.soft_ball[nodes])
    usual = bounds.upper_bound_mg("oriented", points, pt, forest.bbox_min[nodes], forest.bbox_max[nodes],
                                  forest.cone_axis[nodes], forest.cone_cos[nodes])
    lit = only & (usual[:, 0] > 0) & np.isfinite(usual[:, 0])
    assert lit.sum() > 10000 and np.any(~only & (mg[:, 0] > 0))
    print(f"disk pairs only: {int(only.sum())} pairs; bound below the usual one at "
          f"{100 * (ub[lit, 0] < usual[lit, 0]).mean():.0f}% of them, median ratio {np.median(ub[lit, 0] / usual[lit, 0]):.3g}")
    assert np.median(ub[lit, 0] / usual[lit, 0]) < 0.5
    rows, with_cone = bounds.soft_inside_bound(points, pt, forest.soft_ball[nodes])
    behind = np.take(points.position[:, 0], np.take(pt, rows)) < 0.3 - 1.5 * r
    assert behind.sum() > 100
    ones = forest.soft_ball[nodes][rows].copy()
    ones[:, 12] = -2
    _, without = bounds.soft_inside_bound(points, pt[rows], ones)
    assert np.all(with_cone <= without) and np.median(with_cone[behind, 0] / without[behind, 0]) < 0.1
    # beyond the map radius the usual bound of a node of the spot's lights takes the cone too
    # (bounds.soft_spot_rows): behind and beside the spot, most of those bounds are 0
    far = ~only & (np.linalg.norm(points.position[pt, :2] - [0.3, 0.0], axis=1) > 1.1 * float(DISK_MAP_SPOT) * r)
    spot_node = np.zeros(nodes.size, bool)
    spot_node[bounds.soft_spot_rows(forest.soft_ball[nodes])] = True
    out_of_cone = far & spot_node & (usual[:, 0] > 0) & (mg[:, 0] == 0)
    assert out_of_cone.sum() > 1000 and np.mean(ub[out_of_cone, 0] == 0) > 0.5, np.mean(ub[out_of_cone, 0] == 0)


def test_lightcuts_near_a_soft_spot_sphere_within_bounds_and_exact_at_error_0():
    """The spot sphere over the floor (the disk's pairs out to DISK_MAP_SPOT
    r, bounded by the disk's bound alone where every pair of a node is the
    disk's: bounds.soft_disk_only): Lightcuts at 2% keeps every pixel
    within its cut's error bound (plain, block cuts), and at error 0 it
    equals the exact reference."""
    scene = _floor_spot_scene()
    renderer = Renderer(scene)
    try:
        ref = renderer.render(RenderSettings(reference=True))
        for kw in (dict(block_cuts=False, visibility_grid=False), dict(block_cuts=True, visibility_grid=False)):
            result = renderer.render(RenderSettings(error=0.02, **kw))
            assert_within_cut_bound(result, ref, str(kw))
            img = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, **kw)).radiance
            np.testing.assert_allclose(img, ref.radiance, rtol=2e-4, atol=1e-6 * ref.radiance.max(), err_msg=str(kw))
    finally:
        renderer.close()


def _block_bounds(scene, centre, r, offsets, halves, glossy=False):
    """Blocks of 4 floor points (the corners of squares of half-side
    halves around centre + offsets) over scene's forest: (forest, every
    (block, node, leaf below it, point of the block) as
    (mg (Q,3) of the point and leaf, ub (Q,3) the block's group bound of
    the node), the pairs' nodes (Q,), soft_disk_only per pair (Q,))."""
    from lightcuts_core.blockcuts import _Groups, _soft_inside_groups, group_upper_bound_mg
    from lightcuts_core.bounds import soft_disk_only
    from lightcuts_core.lightforest import LightForest
    forest = LightForest.build(scene, seed=0)
    anc, leaf = _oriented_ancestors(forest)
    xy = [(centre[0] + ox + sx * h, centre[1] + oy + sy * h) for ox, oy in offsets for h in halves
          for sx, sy in ((-1, -1), (1, -1), (-1, 1), (1, 1))]
    points = _floor_points(xy)
    if glossy:
        points.specular[len(xy) // 2:] = 0.3
        points.exponent[len(xy) // 2:] = 40.0
        points.__post_init__()
    n_blocks = len(xy) // 4
    groups = _Groups(points, None)
    groups.add(np.arange(n_blocks) * 4, np.arange(n_blocks) * 4 + 4, np.ones(n_blocks, np.int32),
               np.arange(n_blocks))
    g = np.repeat(np.arange(n_blocks), anc.size)
    nodes = np.tile(anc, n_blocks)
    rows = groups.table[g]
    node_cone = forest.bound_tables[0].cone[nodes]
    ub = group_upper_bound_mg("oriented", rows, forest.bbox_min[nodes], forest.bbox_max[nodes], node_cone)
    _soft_inside_groups(ub, rows, forest.soft_ball[nodes], node_cone)
    only = soft_disk_only(rows[:, 0:3], forest.soft_ball[nodes], rows[:, 3:6])
    q = np.arange(g.size)
    pt = (g[:, None] * 4 + np.arange(4)[None, :]).ravel()
    qq = np.repeat(q, 4)
    mg, _, _ = eval_mg("oriented", points, pt, scene, forest.rep[leaf][np.tile(np.arange(anc.size), n_blocks)][qq])
    return forest, mg, ub[qq], nodes[qq], only[qq]


@pytest.mark.parametrize("which", ["sunk", "spot"])
def test_block_bounds_hold_inside_and_near_soft_spheres(which):
    """Block cuts' group bound (blockcuts._soft_inside_groups: the nodes'
    sectors of disk images over the block's box, bounds.soft_group_bound)
    bounds the shaded M*G of every point of the block with each light below
    the node: blocks of 4 floor points (half-sides 2, 8 and 25 cm: the
    poles of the widest span up to 82 deg from their centre's) inside,
    across and near the sunk sphere (DISK_MAP r) and the spot sphere (out to
    DISK_MAP_SPOT r, its cone), glossy blocks too; and it is tighter than
    the balls' box without the sector (most of the sphere's nodes)."""
    from lightcuts_core import blockcuts
    if which == "sunk":
        scene, centre, r, ring = _floor_sphere_scene(), (0.8, 0.2), 0.35, (0.0, 0.2, 0.37)
    else:
        scene, centre, r, ring = _floor_spot_scene(), (0.3, 0.0), 0.3, (0.0, 0.45, 0.9, 1.0, 1.5)
    ang = np.linspace(0, 2 * math.pi, 4, endpoint=False) + 0.3
    offsets = [(s * math.cos(a), s * math.sin(a)) for s in ring for a in ang]
    forest, mg, ub, nodes, only = _block_bounds(scene, centre, r, offsets, (0.02, 0.08, 0.25), glossy=True)
    assert (mg[:, 0] > 0).sum() > 20000 and only.sum() > 20000
    assert np.all(ub >= mg), (mg - ub).max()
    # without the sector nor the disk-only rule (the bound before): looser at most lit pairs
    orig = blockcuts.soft_group_bound

    def ball_only(p_lo, p_hi, soft_rows, cone_axis, cone_cos):
        sr = np.array(soft_rows)
        sr[:, 8] = -1                               # (as several spheres: no sector, no disk-only)
        return orig(p_lo, p_hi, sr, cone_axis, cone_cos)

    blockcuts.soft_group_bound = ball_only
    try:
        _, _, before, _, _ = _block_bounds(scene, centre, r, offsets, (0.02, 0.08, 0.25), glossy=True)
    finally:
        blockcuts.soft_group_bound = orig
    lit = only & (mg[:, 0] > 0) & np.isfinite(before[:, 0])
    ratio = ub[lit, 0] / before[lit, 0]
    print(f"{which}: {int(only.sum())} disk-only pairs; group bound / before: median {np.median(ratio):.3g}, "
          f"p90 {np.percentile(ratio, 90):.3g}")
    assert np.all(ub[np.isfinite(before[:, 0])] <= before[np.isfinite(before[:, 0])] * (1 + 1e-5))
    assert np.median(ratio) < 0.5
