"""Secondary points refined against their pixel's estimate
(lightcuts_core/pixel_threshold.py, issue 13): the floors of eq. (1) by
hand, and a glossy scene of many lights against the exact reference: every
pixel within 2 x error of its exact value (the module's guarantee), the
glossy bounce's cuts smaller than against each point's own estimate, and
error 0 still the reference."""

import numpy as np
import pytest

from lightcuts_core.pixel_threshold import secondary_floors
from test_specular import _glossy_room, render

LUM = np.float64([0.2126, 0.7152, 0.0722])


def test_floors_are_the_primary_estimate_shared_by_the_samples_secondary_points():
    primary = np.float64([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [0.5, 0.5, 0.5]])   # luminance 1, 2, 0.5
    primary_sample = np.array([10, 10, 20])       # sample 10: E = 3; sample 20: E = 0.5
    secondary_sample = np.array([10, 20, 10, 10, 30])   # 3 in sample 10, 1 in 20, 1 without primary
    got = secondary_floors(primary, primary_sample, secondary_sample, floor=0.0)
    np.testing.assert_allclose(got, [1.0, 0.5, 1.0, 1.0, 0.0])
    # the error floor stays the least
    np.testing.assert_allclose(secondary_floors(primary, primary_sample, secondary_sample, floor=0.7),
                               [1.0, 0.7, 1.0, 1.0, 0.7])
    # shares sum to at most the sample's primary estimate
    assert got[secondary_sample == 10].sum() == pytest.approx(3.0)


def _glossy_many_lights():
    """test_specular's glossy room (a GGX floor over a diffuse base, an
    alpha card, a mirror) lit by 300 point lights under the ceiling."""
    rng = np.random.default_rng(1)
    n = 300
    lights = dict(omni_position=np.float32(np.c_[rng.uniform(0.5, 5.5, n), rng.uniform(-2.5, 2.5, n),
                                                 rng.uniform(2.0, 3.0, n)]),
                  omni_intensity=np.float32(rng.uniform(0.01, 0.03, (n, 3))),
                  omni_spot_axis=np.float32([[0, 0, -1]] * n), omni_spot_cos_half=np.float32([-2.0] * n),
                  omni_spot_blend=np.float32([0.0] * n))
    return _glossy_room(lights)


@pytest.fixture(scope="module")
def glossy():
    scene = _glossy_many_lights()
    return scene, render(scene, reference=True, glossy_samples=4)


@pytest.mark.parametrize("block_cuts", [True, False])
def test_every_pixel_within_twice_the_error_of_the_exact_value(glossy, block_cuts):
    scene, ref = glossy
    error = 0.02
    kw = dict(reference=False, error=error, glossy_samples=4, block_cuts=block_cuts, visibility_grid=False)
    own = render(scene, pixel_threshold=False, **kw)
    lc = render(scene, pixel_threshold=True, **kw)
    assert ref.stats.secondary_points > 1000
    exact = ref.radiance.astype(np.float64) @ LUM
    got = lc.radiance.astype(np.float64) @ LUM
    lit = exact > 1e-6
    assert lit.mean() > 0.9
    # the guarantee: |Lightcuts - exact| <= 2 x error x exact on every pixel
    rel = np.abs(got - exact)[lit] / exact[lit]
    assert rel.max() <= 2 * error, rel.max()
    # the secondary points' cuts shrink (the pixels' cut sums, shadow rays)
    assert lc.cut_size.sum() < 0.95 * own.cut_size.sum(), (lc.cut_size.sum(), own.cut_size.sum())
    assert lc.shadow_rays.sum() < own.shadow_rays.sum()


@pytest.mark.parametrize("block_cuts", [True, False])
def test_error_zero_is_still_the_reference(glossy, block_cuts):
    scene, ref = glossy
    lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, block_cuts=block_cuts,
                visibility_grid=False, glossy_samples=4, pixel_threshold=True)
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
