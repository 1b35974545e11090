"""Indirect light in the renderer: VPLs (instant_radiosity.generate_vpls) as
their own oriented tree, the clamped G of shading.eval_mg, the clamp in the
bounds, the Direct / Indirect split, and Lightcuts against the exact
many-light reference (every light and every VPL, one shadow ray each)."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.bounds import upper_bound_mg
from lightcuts_core.instant_radiosity import VPLs, vpl_scene, with_vpls
from lightcuts_core.render import MIN_AUTO_VPLS, Renderer, RenderSettings
from lightcuts_core.scene import SceneError, load_scene, save_scene
from lightcuts_core.shading import LUMINANCE, ShadingPoints, eval_mg

# the sampled visibility grid off (it is tested with VPLs below): exact comparisons
GI = dict(indirect=True, vpl_count=4096, visibility_grid=False)


@pytest.fixture(scope="module")
def cornell():
    return testscenes.cornell_box(256, 48, 36)


def rel_errors(img, ref):
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    mask = yr > 1e-3 * yr.mean()
    return np.abs(y - yr)[mask] / yr[mask], float((y - yr).sum() / yr.sum())


def test_error_zero_equals_the_exact_reference_with_vpls(cornell):
    renderer = Renderer(cornell)
    exact = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, **GI))
    ref = renderer.render(RenderSettings(reference=True, **GI))
    assert exact.stats.vpls > 3000 and ref.stats.vpls == exact.stats.vpls
    scale = ref.radiance.max()
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(exact.indirect, ref.indirect, rtol=1e-5, atol=1e-6 * scale)
    # the closed white room: indirect light is a large share of the image
    share = (ref.indirect @ LUMINANCE).sum() / (ref.radiance @ LUMINANCE).sum()
    assert 0.3 < share < 0.8, share


@pytest.mark.parametrize("seed", [0, 2])
def test_lightcuts_meets_the_core_targets_against_the_vpl_reference(seed):
    """p99 <= 2%, mean <= 0.5% (issue 2's targets) at error 0.0025: VPL
    clusters mix surfaces facing many ways, so at 0.005 one of three seeds
    measured mean 1.06% / p99 3.1% (README, "Indirect light")."""
    scene = testscenes.cornell_box(256, 64, 48)
    renderer = Renderer(scene, seed=seed)
    settings = dict(GI, seed=seed)
    ref = renderer.render(RenderSettings(reference=True, **settings))
    lc = renderer.render(RenderSettings(error=0.0025, **settings))
    err, bias = rel_errors(lc.radiance, ref.radiance)
    print(f"seed {seed}: cut {lc.stats.cut_mean:.1f} of {lc.stats.lights}, mean {100 * err.mean():.3f}%, "
          f"p99 {100 * np.percentile(err, 99):.3f}%, bias {100 * bias:+.3f}%")
    assert np.percentile(err, 99) <= 0.02
    assert err.mean() <= 0.005
    assert lc.stats.cut_mean < 0.25 * lc.stats.lights
    # every pixel within its cut's summed error bound
    y, yr = lc.radiance @ LUMINANCE, ref.radiance @ LUMINANCE
    hit = lc.alpha > 0
    assert np.all(np.abs(y - yr)[hit] <= lc.error_bound[hit] * y[hit] * (1 + 1e-3) + 1e-6 * yr.max())


def test_direct_plus_indirect_is_the_radiance_and_direct_matches_a_direct_render(cornell):
    renderer = Renderer(cornell)
    gi = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, **GI))
    direct = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, visibility_grid=False))
    assert direct.indirect is None and direct.stats.vpls == 0
    np.testing.assert_allclose(gi.direct + gi.indirect, gi.radiance, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(gi.direct, direct.radiance, rtol=1e-4, atol=1e-6 * direct.radiance.max())


def test_reference_indirect_equals_a_render_of_the_vpls_alone(cornell):
    """The Indirect part of the reference, against an independent render of
    a scene whose only lights are the VPLs (clamped the same way; without
    the clamp's compensation, whose points the direct lights light too)."""
    renderer = Renderer(cornell)
    ref = renderer.render(RenderSettings(reference=True, vpl_compensation=0, **GI))
    setup = renderer.light_setup(RenderSettings(**GI))
    only = vpl_scene(cornell, setup.vpls)
    only = dataclasses.replace(only, n_vpl=len(setup.vpls), vpl_clamp=setup.scene.vpl_clamp).validate()
    alone = Renderer(only).render(RenderSettings(reference=True, vpl_compensation=0))
    np.testing.assert_allclose(ref.indirect, alone.radiance, rtol=1e-5, atol=1e-7 * alone.radiance.max())


def test_auto_budget_is_8x_the_direct_lights_with_a_floor():
    scene = testscenes.room_with_point_lights(1000, 16, 12)
    renderer = Renderer(scene)
    setup = renderer.light_setup(RenderSettings(indirect=True))
    assert abs(len(setup.vpls) - 8000) <= 0.1 * 8000
    small = Renderer(testscenes.cornell_box(16, 16, 12)).light_setup(RenderSettings(indirect=True))
    assert abs(len(small.vpls) - MIN_AUTO_VPLS) <= 0.1 * MIN_AUTO_VPLS


def test_clamped_energy_is_measured_and_grows_with_the_clamp(cornell):
    renderer = Renderer(cornell)
    small = renderer.render(RenderSettings(vpl_clamp=0.02, **GI))
    large = renderer.render(RenderSettings(vpl_clamp=0.5, **GI))
    assert small.stats.vpl_clamp == pytest.approx(0.02)
    assert 0 <= small.stats.vpl_clamped_energy < large.stats.vpl_clamped_energy < 1
    assert large.stats.vpl_clamped_energy > 0.01  # measured 3.9% (0.5 m in a 2 m room)
    assert "VPLs" in large.summary() and "clamp" in large.summary()
    # the larger clamp removes light: the indirect image gets darker
    assert (large.indirect @ LUMINANCE).sum() < (small.indirect @ LUMINANCE).sum()


def test_eval_mg_clamps_only_the_vpls():
    """Two VPLs 1 cm and 6 cm above a point, clamp 0.2 m: G = cos cos / 0.2^2;
    a direct oriented light at 1 cm keeps its 1 / d^2."""
    scene = testscenes.cornell_box(4, 8, 6)
    n = scene.n_oriented
    direct = dataclasses.replace(scene, oriented_position=np.float32([[1.0, 1.0, 1.0]]).repeat(n, 0))
    vpls = VPLs(position=np.float32([[1.0, 1.0, 1.0], [1.0, 1.0, 1.05]]),
                normal=np.float32([[0, 0, -1], [0, 0, -1]]), intensity=np.ones((2, 3), np.float32),
                bounce=np.ones(2, np.int8), emitted_power=np.zeros(3))
    lights = with_vpls(direct, vpls, 0.2)
    points = ShadingPoints(np.float32([[1.0, 1.0, 0.99]]), np.float32([[0, 0, 1]]), np.float32([[0, 0, 1]]),
                           np.float32([[0, 0, 1]]), np.float32([[0.5, 0.5, 0.5]]), np.zeros((1, 3), np.float32),
                           np.zeros(1, np.float32))
    mg, _, dist = eval_mg("oriented", points, np.zeros(3, int), lights, np.array([0, n, n + 1]))
    f = 0.5 / np.pi  # Lambert BRDF, both cosines 1
    np.testing.assert_allclose(mg[1:, 0], f / 0.2 ** 2, rtol=1e-5)
    np.testing.assert_allclose(mg[0, 0], f / dist[0] ** 2, rtol=1e-4)
    assert dist[0] == pytest.approx(0.01, rel=1e-3)


def test_vpls_light_the_diffuse_lobe_only():
    """A mirror-like receiver (rho_d 0.2, rho_s 0.8, n = 10^4) facing a VPL
    along its mirror direction: the VPL gives rho_d / pi * G, a direct
    oriented light at the same place the full lobe."""
    scene = testscenes.cornell_box(4, 8, 6)
    n = scene.n_oriented
    vpls = VPLs(position=np.float32([[1.0, 1.0, 1.5]]), normal=np.float32([[0, 0, -1]]),
                intensity=np.ones((1, 3), np.float32), bounce=np.ones(1, np.int8), emitted_power=np.zeros(3))
    direct = dataclasses.replace(scene, oriented_position=np.float32([[1.0, 1.0, 1.5]]).repeat(n, 0),
                                 oriented_normal=np.float32([[0, 0, -1]]).repeat(n, 0))
    lights = with_vpls(direct, vpls, 0.01)
    z = np.float32([[0, 0, 1]])
    points = ShadingPoints(np.float32([[1.0, 1.0, 1.0]]), z, z, z, np.float32([[0.2, 0.2, 0.2]]),
                           np.float32([[0.8, 0.8, 0.8]]), np.float32([1e4]))
    mg, _, _ = eval_mg("oriented", points, np.zeros(2, int), lights, np.array([0, n]))
    g = 1 / 0.5 ** 2
    np.testing.assert_allclose(mg[1], 0.2 / np.pi * g, rtol=1e-5)
    assert mg[0, 0] > 100 * mg[1, 0]  # the glossy lobe of a direct light


def test_error_zero_equals_the_reference_with_glossy_receivers():
    """The benchmark room's glossy table lit by VPLs: bounds (diffuse lobe
    only for VPL nodes) and shading agree, error 0 = the exact reference."""
    scene = testscenes.room_with_point_lights(200, 32, 24)
    renderer = Renderer(scene)
    gi = dict(indirect=True, vpl_count=1024, visibility_grid=False)
    exact = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, **gi))
    ref = renderer.render(RenderSettings(reference=True, **gi))
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=1e-5, atol=1e-6 * ref.radiance.max())
    lc = renderer.render(RenderSettings(error=0.02, **gi))
    y, yr = lc.radiance @ LUMINANCE, ref.radiance @ LUMINANCE
    hit = lc.alpha > 0
    assert np.all(np.abs(y - yr)[hit] <= lc.error_bound[hit] * y[hit] * (1 + 1e-3) + 1e-6 * yr.max())


def test_bounds_hold_for_the_clamped_g():
    """upper_bound_mg(min_d2) >= the clamped M*G of VPLs in and near the box,
    also with the shading point inside the box (finite there)."""
    rng = np.random.default_rng(7)
    r, k = 4000, 6
    x = rng.normal(size=(r, 3)).astype(np.float32)
    nx = rng.normal(size=(r, 3))
    nx /= np.linalg.norm(nx, axis=1, keepdims=True)
    nx = nx.astype(np.float32)
    points = ShadingPoints(x, nx, nx, nx, rng.random((r, 3)).astype(np.float32), np.zeros((r, 3), np.float32),
                           np.zeros(r, np.float32))
    centre = x + rng.normal(size=(r, 3)).astype(np.float32) * rng.choice([0.01, 0.1, 1.0], (r, 1)).astype(np.float32)
    half = rng.random((r, 3)).astype(np.float32) * 0.3
    bmin, bmax = centre - half, centre + half
    d_min = 0.25
    light_pos = bmin[:, None, :] + rng.random((r, k, 3)).astype(np.float32) * (bmax - bmin)[:, None, :]
    light_n = rng.normal(size=(r, k, 3))
    light_n /= np.linalg.norm(light_n, axis=2, keepdims=True)
    lights = {"oriented_position": light_pos.reshape(-1, 3), "oriented_normal": light_n.reshape(-1, 3).astype(
        np.float32), "n_vpl": r * k, "vpl_clamp": d_min}
    mg, _, _ = eval_mg("oriented", points, np.repeat(np.arange(r), k), lights, np.arange(r * k))
    ub = upper_bound_mg("oriented", points, None, bmin, bmax, min_d2=d_min ** 2)
    inside = np.all((x >= bmin) & (x <= bmax), axis=1)
    assert inside.sum() > 50  # the case the clamp makes finite
    assert np.all(np.isfinite(ub))
    assert np.all(mg.reshape(r, k, 3) <= ub[:, None, :])
    # and the clamp bound is never looser than without it
    plain = upper_bound_mg("oriented", points, None, bmin, bmax)
    assert np.all(ub <= plain)


@pytest.mark.parametrize("mode", [dict(block_cuts=True),
                                  dict(block_cuts=False, visibility_grid=True, visibility_grid_adaptive=False),
                                  dict(block_cuts=False, lower_bounds=True)])
def test_extensions_render_indirect_light(mode):
    renderer = Renderer(testscenes.cornell_box(64, 32, 24))
    gi = dict(indirect=True, vpl_count=512, visibility_grid=False)
    ref = renderer.render(RenderSettings(reference=True, **gi))
    if "visibility_grid" in mode:
        # the direct lights' grid, coarse to keep the test short; the render
        # with VPLs reuses it (the VPL tree comes after the direct trees)
        from lightcuts_core.visgrid import VisibilityGrid
        direct = renderer.light_setup(RenderSettings())
        direct.visibility = VisibilityGrid.build(direct.scene, direct.forest, renderer.tracer, max_cells=8)
        assert renderer.visibility_grid(setup=renderer.light_setup(RenderSettings(**gi))) is direct.visibility
        assert direct.visibility.invisible_fraction > 0
    lc = renderer.render(RenderSettings(error=0.0025, **{**gi, **mode}))
    assert lc.indirect is not None
    err, _ = rel_errors(lc.radiance, ref.radiance)
    assert err.mean() <= 0.01, (mode, err.mean())


def test_scene_vpl_fields_round_trip_and_validate(cornell, tmp_path):
    renderer = Renderer(cornell)
    gi = renderer.light_setup(RenderSettings(**GI)).scene
    path = tmp_path / "gi.npz"
    save_scene(path, gi)
    back = load_scene(path)
    assert back.n_vpl == gi.n_vpl > 0 and back.vpl_clamp == pytest.approx(gi.vpl_clamp)
    with pytest.raises(SceneError, match="n_vpl"):
        dataclasses.replace(cornell, n_vpl=cornell.n_oriented + 1).validate()
    with pytest.raises(SceneError, match="vpl_clamp"):
        dataclasses.replace(cornell, vpl_clamp=float("nan")).validate()


@pytest.mark.parametrize("bad", [dict(vpl_count=-1), dict(indirect_bounces=0), dict(vpl_clamp=-0.1),
                                 dict(vpl_clamp=float("inf"))])
def test_bad_indirect_settings_are_clear_errors(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        RenderSettings(indirect=True, **bad).validate()
