"""The VPL clamp's bias compensation (clamp_compensation.py, Kollig & Keller
2004) against the exact many-light reference: every light and VPL, one
shadow ray each, with a clamp small enough to remove nothing measurable."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.clamp_compensation import compensate
from lightcuts_core.render import Renderer, RenderSettings, surface_points
from lightcuts_core.shading import LUMINANCE

REF = dict(indirect=True, vpl_count=4096, visibility_grid=False, reference=True)


@pytest.fixture(scope="module")
def cornell():
    return testscenes.cornell_box(256, 48, 36)


def total(res):
    return float((res.radiance @ LUMINANCE).sum())


@pytest.fixture(scope="module")
def unclamped(cornell):
    """The reference with a clamp of 0.2% of the diagonal (it removes < 0.1%)."""
    renderer = Renderer(cornell)
    return renderer, total(renderer.render(RenderSettings(vpl_clamp=0.002 * cornell.diagonal(), vpl_compensation=0,
                                                          **REF)))


@pytest.mark.parametrize("fraction", [0.06, 0.15])
def test_compensation_restores_the_light_the_clamp_removes(cornell, unclamped, fraction):
    renderer, y0 = unclamped
    clamp = fraction * cornell.diagonal()
    plain = renderer.render(RenderSettings(vpl_clamp=clamp, vpl_compensation=0, **REF))
    comp = renderer.render(RenderSettings(vpl_clamp=clamp, vpl_compensation=8, **REF))
    bias_plain, bias_comp = total(plain) / y0 - 1, total(comp) / y0 - 1
    print(f"clamp {fraction:.2f} x diagonal: bias {100 * bias_plain:+.3f}% -> {100 * bias_comp:+.3f}% "
          f"({comp.stats.secondary_points} compensation points)")
    assert bias_plain < -0.004                      # the clamp darkens (the test can fail)
    assert abs(bias_comp) < 0.25 * abs(bias_plain)
    assert comp.stats.secondary_points > 0
    assert comp.stats.vpl_compensation == 8 and plain.stats.vpl_compensation == 0
    assert "compensated by 8 rays" in comp.summary() and "compensated" not in plain.summary()
    # only the image's radiance changes, never its coverage
    np.testing.assert_array_equal(comp.alpha, plain.alpha)


def test_no_compensation_without_vpls_or_rays(cornell):
    renderer = Renderer(cornell)
    direct = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, visibility_grid=False, vpl_compensation=0))
    direct_c = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, visibility_grid=False,
                                              vpl_compensation=8))
    np.testing.assert_array_equal(direct.radiance, direct_c.radiance)
    assert direct_c.stats.secondary_points == 0
    # and with VPLs but 0 rays: nothing added
    gi = renderer.render(RenderSettings(vpl_compensation=0, **REF))
    assert gi.stats.secondary_points == 0


def test_the_second_level_gathers_back_the_clamp_at_the_compensation_points(cornell, unclamped, monkeypatch):
    """One level leaves the clamp at the compensation points (its share of
    the removed light); the second level's rays from them gather it back:
    at a clamp of 0.3 x the diagonal (it removes about 11%) the residual
    bias shrinks to under half of one level's (-2.66% -> -1.09% at the
    default 4 bounces; the rest: the clamp at the second level's points,
    not compensated, a large share of their light at this clamp). Before
    the bounce limit held at k >= 2 (each level saw every VPL, paths of up
    to k + 2 bounces: light added) it measured -2.3% -> -0.55%. The same
    VPLs (seed 0) as the unclamped reference."""
    from lightcuts_core import clamp_compensation
    renderer, y0 = unclamped
    settings = RenderSettings(vpl_clamp=0.3 * cornell.diagonal(), vpl_compensation=8, **REF)
    monkeypatch.setattr(clamp_compensation, "LEVELS", 1)
    one = renderer.render(settings)
    monkeypatch.setattr(clamp_compensation, "LEVELS", 2)
    two = renderer.render(settings)
    bias_one, bias_two = total(one) / y0 - 1, total(two) / y0 - 1
    print(f"bias: one level {100 * bias_one:+.3f}%, two {100 * bias_two:+.3f}% "
          f"({one.stats.secondary_points} -> {two.stats.secondary_points} points)")
    assert bias_one < -0.01                         # one level leaves the second clamp (the test can fail)
    assert abs(bias_two) < 0.5 * abs(bias_one)
    assert two.stats.secondary_points > one.stats.secondary_points


def test_compensation_points_are_diffuse_near_and_weighted_by_the_falloff(cornell, monkeypatch):
    """Every added point of the first level lies closer than d_min to its
    parent, has no glossy lobe, and its weight is at most rho_d(x) / K (the
    falloff is <= 1). (Every hit of K rays kept: KEPT_POINTS None; the
    resampled points: the next test.)"""
    from lightcuts_core import clamp_compensation
    monkeypatch.setattr(clamp_compensation, "LEVELS", 1)
    monkeypatch.setattr(clamp_compensation, "KEPT_POINTS", None)
    renderer = Renderer(cornell)
    settings = RenderSettings(**REF)
    setup = renderer.light_setup(settings.resolve()[0])
    scene = setup.scene
    _, _, paths = renderer._camera_paths(scene, settings.resolve()[0], None)
    d_min, k = 0.1 * scene.diagonal(), 4
    out = compensate(paths, scene, renderer.tracer, renderer.tri_normal_geo, surface_points, d_min, k,
                     renderer.offset_scale)
    added = np.flatnonzero(~out.primary)
    assert 0 < added.size <= k * len(paths.points)
    pts = out.points.take(added)
    assert not pts.specular.any()
    # parent: the sample's primary point (the Cornell room has no mirrors)
    prim = np.flatnonzero(out.primary)
    parent = prim[np.searchsorted(out.sample[prim], out.sample[added])]
    dist = np.linalg.norm(out.points.position[parent] - pts.position, axis=1)
    assert dist.max() < d_min * (1 + 1e-4)
    # rho_d(y) w with w <= rho_d(x) / K (every channel), rho_d(y) <= the largest albedo
    assert np.all(pts.diffuse <= out.points.diffuse[parent] * scene.mat_diffuse.max() / k * (1 + 1e-5))
    # and the falloff makes it vanish at d_min: the farthest points are the faintest
    far = dist > 0.9 * d_min
    if far.any():
        ratio = pts.diffuse.max(1) / (out.points.diffuse[parent].max(1) * scene.mat_diffuse.max() / k)
        assert ratio[far].max() <= 1 - 0.81 + 1e-4


def test_resampled_points_are_at_most_kept_per_point_and_weigh_what_their_rays_found(cornell):
    """With K = 16 rays and at most 2 points kept (clamp_compensation._level,
    resample_hits) each shading point gets at most 2 points of its hits:
    every one near and diffuse, and a point's kept points weigh together at
    most rho_d(x) rho_max (the falloff and the share of rays that hit <= 1)."""
    from lightcuts_core import clamp_compensation
    renderer = Renderer(cornell)
    settings = RenderSettings(**REF).resolve()[0]
    scene = renderer.light_setup(settings).scene
    _, _, paths = renderer._camera_paths(scene, settings, None)
    points = paths.points
    d_min, k, kept = 0.1 * scene.diagonal(), 16, 2
    ids = np.arange(len(points), dtype=np.uint64)
    y, par, rays = clamp_compensation._level(points, ids, k, scene, renderer.tracer, renderer.tri_normal_geo,
                                             surface_points, d_min, renderer.offset_scale, 1, kept)
    per_source = np.bincount(par, minlength=len(points))
    assert per_source.max() <= kept and (per_source == kept).any()    # resampled where more than 2 rays hit
    assert rays >= k * np.count_nonzero(per_source)
    assert not y.specular.any()
    dist = np.linalg.norm(points.position[par] - y.position, axis=1)
    assert dist.max() < d_min * (1 + 1e-4)
    summed = np.zeros((len(points), 3))
    np.add.at(summed, par, y.diffuse.astype(np.float64))
    assert np.all(summed <= points.diffuse * scene.mat_diffuse.max() * (1 + 1e-5))


def test_resampling_keeps_the_estimate_of_every_hit_in_expectation():
    """resample_hits (resampled importance): over many draws the mean of
    sum_j w_j L_j equals sum_i s_i L_i of all the hits, for any L; a source
    with at most `keep` hits keeps them unchanged; at most `keep` per source."""
    from lightcuts_core.clamp_compensation import resample_hits
    rng = np.random.default_rng(3)
    counts = np.array([1, 3, 4, 9, 17, 40])
    par = np.repeat(np.arange(counts.size), counts)
    scalar = rng.uniform(0, 1, par.size) * (rng.uniform(size=par.size) > 0.1)   # some zero weights
    value = rng.lognormal(0, 1, par.size)                                       # L_i
    exact = np.bincount(par, weights=scalar * value)
    keep, trials = 4, 4000
    got = np.zeros(counts.size)
    got2 = np.zeros(counts.size)
    for t in range(trials):
        ids = np.arange(counts.size, dtype=np.uint64) + np.uint64(1000 * t)
        rows, w = resample_hits(par, scalar, ids, keep)
        assert np.all(np.diff(rows) > 0)                      # distinct hits, in order
        assert np.bincount(par[rows], minlength=counts.size).max() <= keep
        est = np.bincount(par[rows], weights=w * value[rows], minlength=counts.size)
        got += est
        got2 += est * est
        if t == 0:                                            # the small sources: every hit, as it is
            small = np.isin(par, np.flatnonzero(counts <= keep))
            np.testing.assert_array_equal(rows[np.isin(par[rows], np.flatnonzero(counts <= keep))],
                                          np.flatnonzero(small))
            np.testing.assert_array_equal(w[np.isin(par[rows], np.flatnonzero(counts <= keep))], scalar[small])
    mean = got / trials
    se = np.sqrt(np.maximum(got2 / trials - mean ** 2, 0) / trials)
    assert np.all(np.abs(mean - exact) <= 4 * se + 1e-12 * exact)
    assert np.any(se > 0)                                     # the large sources do vary (the test can fail)


def test_the_compensated_light_is_all_in_the_indirect_pass(cornell, unclamped):
    """Direct + Indirect = the radiance, and the Direct pass is the plain
    render's: the light at compensation points (direct and indirect at y) is
    indirect light of the pixel."""
    renderer, _ = unclamped
    clamp = 0.1 * cornell.diagonal()
    plain = renderer.render(RenderSettings(vpl_clamp=clamp, vpl_compensation=0, **REF))
    comp = renderer.render(RenderSettings(vpl_clamp=clamp, vpl_compensation=4, **REF))
    np.testing.assert_allclose(comp.direct + comp.indirect, comp.radiance, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(comp.direct, plain.direct, rtol=1e-4, atol=1e-6 * plain.radiance.max())
    assert (comp.indirect @ LUMINANCE).sum() > 1.005 * (plain.indirect @ LUMINANCE).sum()


def test_the_seed_changes_the_compensation_rays(cornell):
    """The render's seed is mixed into the rays' random numbers (as the
    glossy rays', and as Cycles' seed changes every path): the same seed
    gives the same points, another seed other points of the same kind."""
    renderer = Renderer(cornell)
    settings = RenderSettings(**REF).resolve()[0]
    scene = renderer.light_setup(settings).scene
    _, _, paths = renderer._camera_paths(scene, settings, None)
    d_min, k = 0.1 * scene.diagonal(), 4

    def added(seed):
        out = compensate(paths, scene, renderer.tracer, renderer.tri_normal_geo, surface_points, d_min, k,
                         renderer.offset_scale, seed=seed)
        return out.points.take(np.flatnonzero(~out.primary))

    a, a2, b = added(0), added(0), added(1)
    np.testing.assert_array_equal(a.position, a2.position)
    n = min(len(a.position), len(b.position))
    assert not np.array_equal(a.position[:n], b.position[:n])
    # the same estimator: about as many points, of about the same total weight
    assert len(b.position) == pytest.approx(len(a.position), rel=0.1)
    assert b.diffuse.sum() == pytest.approx(a.diffuse.sum(), rel=0.1)


def _exact(points, setup, renderer):
    from lightcuts_core.lightcuts import refine_cuts
    return refine_cuts(points, setup.forest, setup.scene, renderer.tracer, 0.0, 10 ** 7,
                       renderer.offset_scale).radiance


@pytest.mark.parametrize("level", [1, 2])
def test_at_one_bounce_the_compensation_points_receive_only_direct_light(cornell, monkeypatch, level):
    """The Indirect Light bounce limit k: a path camera point -> level-l
    compensation point -> VPL of depth b has b + l diffuse bounces, so with
    k = 1 the compensation points (both levels) see the direct lights only,
    no VPL (as Cycles' paths of at most k bounces). Shaded exactly with the
    render's lights and VPLs, their light equals the direct lights' alone;
    the camera points still receive the VPLs (the test can fail)."""
    from lightcuts_core import clamp_compensation
    monkeypatch.setattr(clamp_compensation, "LEVELS", level)
    renderer = Renderer(cornell)
    settings = RenderSettings(indirect_bounces=1, vpl_compensation=4, **REF).resolve()[0]
    setup = renderer.light_setup(settings)
    direct = renderer._setups[None]
    _, _, paths = renderer._camera_paths(setup.scene, settings, None)
    out = compensate(paths, setup.scene, renderer.tracer, renderer.tri_normal_geo, surface_points,
                     0.1 * setup.scene.diagonal(), 4, renderer.offset_scale)
    added = np.flatnonzero(out.compensation)
    if level == 2:      # (k = 1: no second level, its points' direct light would be 2 bounces)
        monkeypatch.setattr(clamp_compensation, "LEVELS", 1)
        first = compensate(paths, setup.scene, renderer.tracer, renderer.tri_normal_geo, surface_points,
                           0.1 * setup.scene.diagonal(), 4, renderer.offset_scale)
        assert added.size == np.count_nonzero(first.compensation)
    assert added.size > 0
    pts = out.points.take(added)
    lit = _exact(pts, setup, renderer)
    np.testing.assert_allclose(lit, _exact(pts, direct, renderer), rtol=1e-5, atol=1e-7 * lit.max())
    # the camera points: the VPLs' light too
    cam = out.points.take(np.flatnonzero(out.primary)[:4000])
    assert (_exact(cam, setup, renderer) @ LUMINANCE).sum() > 1.01 * (_exact(cam, direct, renderer) @ LUMINANCE).sum()


def _vpls_of_depth(vpls, max_depth):
    """The VPLs of depth (bounce) <= max_depth."""
    keep = vpls.bounce <= max_depth
    return dataclasses.replace(vpls, position=vpls.position[keep], normal=vpls.normal[keep],
                               intensity=vpls.intensity[keep], bounce=vpls.bounce[keep],
                               source=None if vpls.source is None else vpls.source[keep])


@pytest.mark.parametrize("bounces", [2, 3])
def test_each_level_is_lit_by_the_vpls_within_the_bounce_limit(cornell, bounces):
    """The Indirect Light bounce limit k at k >= 2: a path camera point ->
    level-l compensation point -> VPL of depth b has b + l diffuse bounces,
    so the level-l points see the direct lights and the VPLs of depth
    <= k - l only, the camera points every VPL. Each level's points, shaded
    exactly through the render's light forest (error 0), equal the exact
    reference (every light, one shadow ray each) of a scene holding the
    direct lights and those VPLs alone; and the VPLs left out light them
    (the test can fail: before, every level saw every VPL)."""
    from lightcuts_core.instant_radiosity import with_vpls
    from lightcuts_core.lightsets import LightSets, compensation_level
    from lightcuts_core.reference import reference_shade
    renderer = Renderer(cornell)
    settings = RenderSettings(indirect_bounces=bounces, vpl_compensation=4, vpl_clamp=0.1 * cornell.diagonal(),
                              **REF).resolve()[0]
    setup = renderer.light_setup(settings)
    vpls, clamp = setup.vpls, setup.scene.vpl_clamp
    assert set(np.unique(vpls.bounce)) == set(range(1, bounces + 1))
    assert setup.scene.n_vpl_traced == len(vpls)
    # the render's camera paths, compensated (d_min = the clamp, 2 levels)
    _, _, out = renderer._camera_paths(setup.scene, settings, None)
    level = compensation_level(setup.scene, out.points.object)
    np.testing.assert_array_equal(level == 0, ~out.compensation)
    for lv in range(3):
        rows = np.flatnonzero(level == lv)
        assert rows.size > 50, lv
        pts = out.points.take(rows[np.linspace(0, rows.size - 1, min(rows.size, 1500)).astype(np.int64)])
        lit = _exact(pts, setup, renderer)
        seen = with_vpls(cornell, _vpls_of_depth(vpls, bounces - lv), clamp)
        assert LightSets.of(seen) is None            # (the points' level columns: ignored there)
        want = reference_shade(pts, seen, renderer.tracer, renderer.offset_scale).radiance
        np.testing.assert_allclose(lit, want, rtol=2e-5, atol=1e-6 * want.max())
        if lv:   # the deeper VPLs light these points: seeing them would add light
            every = reference_shade(pts, with_vpls(cornell, vpls, clamp), renderer.tracer,
                                    renderer.offset_scale).radiance
            assert (every @ LUMINANCE).sum() > 1.005 * (want @ LUMINANCE).sum(), lv


def _sheet_scene(alpha, with_sheet=True, h=0.5, half=20.0):
    """A floor (z = 0, rho 0.5) and, at z = h, a black sheet of coverage alpha."""
    from lightcuts_core.scene import Scene, face_normals
    quad = lambda z: [[[-half, -half, z], [half, -half, z], [half, half, z]],
                      [[-half, -half, z], [half, half, z], [-half, half, z]]]
    tris = np.asarray(quad(0.0) + (quad(h) if with_sheet else []), np.float32)
    fn = face_normals(tris)
    mat = np.asarray([0, 0] + ([1, 1] if with_sheet else []), np.int32)
    diffuse = np.asarray([[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]], np.float32)
    scene = Scene(tri_vertices=tris, tri_normals=np.repeat(fn[:, None], 3, axis=1), tri_material=mat,
                  mat_diffuse=diffuse, mat_specular=np.zeros((2, 3), np.float32),
                  mat_exponent=np.zeros(2, np.float32), camera_to_world=np.eye(4),
                  omni_position=np.float32([[0, 0, 5]]), omni_intensity=np.float32([[1, 1, 1]]),
                  omni_spot_axis=np.float32([[0, 0, -1]]), omni_spot_cos_half=np.float32([-2.0]),
                  omni_spot_blend=np.float32([0.0])).validate()
    scene.mat_alpha = np.asarray([1.0, alpha], np.float32)
    return scene, fn


def test_a_partly_covering_surface_passes_the_rest_of_a_compensation_ray():
    """A ray of the compensation meeting a surface of coverage alpha goes on
    straight with 1 - alpha of its weight (as Cycles' paths through alpha):
    under a black sheet of alpha 0.3 the floor's points are those without
    the sheet, at the same distance's falloff, weighted 0.7 x theirs.
    Before, the ray stopped at the sheet (no floor points)."""
    from lightcuts_core import clamp_compensation
    from lightcuts_core.raytrace import Tracer
    from lightcuts_core.shading import ShadingPoints
    n = 64
    rng = np.random.default_rng(5)
    pos = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), np.full(n, 1.0)]).astype(np.float32)
    down = np.tile(np.float32([0, 0, -1]), (n, 1))
    points = ShadingPoints(position=pos, normal=down, geo_normal=down, wo=down.copy(),
                           diffuse=np.full((n, 3), 0.8, np.float32), specular=np.zeros((n, 3), np.float32),
                           exponent=np.zeros(n, np.float32))
    ids = np.arange(n, dtype=np.uint64)
    found = {}
    for label, alpha, sheet in (("sheet", 0.3, True), ("bare", 1.0, False)):
        scene, fn = _sheet_scene(alpha, sheet)
        tracer = Tracer(scene.tri_vertices, threads=1)
        try:
            found[label] = clamp_compensation._level(points, ids, 8, scene, tracer, fn, surface_points,
                                                     d_min=3.0, offset=1e-4)
        finally:
            tracer.close()
    (y, par, rays), (y0, par0, rays0) = found["sheet"], found["bare"]
    assert y0 is not None and len(y0) > 0.5 * 8 * n
    assert y is not None and len(y) == len(y0)
    np.testing.assert_array_equal(par, par0)
    np.testing.assert_allclose(y.position, y0.position, atol=1e-4)
    np.testing.assert_allclose(y.diffuse, 0.7 * y0.diffuse, rtol=1e-4, atol=1e-7)
    assert rays > rays0            # the continued rays are traced too
