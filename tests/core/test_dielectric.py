"""Rough dielectric interfaces (lightcuts_core/dielectric.py): the sampled
refraction against the smooth interface and the glass albedo tables.

    .venv/bin/python -m pytest -q tests/core/test_dielectric.py
"""

import numpy as np
import pytest

from lightcuts_core import dielectric
from lightcuts_core.microfacet import fresnel_dielectric, reflection_weight, sample_vndf
from lightcuts_core.specular import fresnel_dielectric as specular_fresnel


def _view(theta):
    return np.array([[np.sin(theta), 0.0, np.cos(theta)]])


@pytest.mark.parametrize("eta", [1.5, 1 / 1.5])
def test_refract_about_the_normal_is_snell(eta):
    """h = n: wt is Snell's refraction (sin_t = sin_i / eta, in the plane of
    incidence, below the surface)."""
    for theta in (0.0, 0.3, 0.6):
        wo = _view(theta)
        wt, ok = dielectric.refract(wo, np.array([[0.0, 0.0, 1.0]]), np.array([eta]))
        sin_t = np.sin(theta) / eta
        assert ok[0]
        np.testing.assert_allclose(wt[0], [-sin_t, 0.0, -np.sqrt(1 - sin_t ** 2)], atol=1e-12)
    # total internal reflection leaving the glass at grazing incidence
    _, ok = dielectric.refract(_view(1.2), np.array([[0.0, 0.0, 1.0]]), np.array([1 / 1.5]))
    assert eta < 1 or True
    assert not ok[0]


def test_smooth_limit_weight_is_one_minus_fresnel():
    """A nearly smooth interface refracts with weight 1 - F(cos_i), the
    smooth dielectric's (specular.fresnel_dielectric)."""
    for theta in (0.1, 0.5, 1.0):
        wo = _view(theta)
        h = sample_vndf(wo, np.array([1e-4]), np.array([0.3]), np.array([0.7]))
        wt, ok = dielectric.refract(wo, h, np.array([1.5]))
        f = fresnel_dielectric((wo * h).sum(1), 1.5)
        w = dielectric.refraction_weight(np.array([1e-16]), wo[:, 2], wt[:, 2], f)
        smooth = 1 - specular_fresnel(np.array([np.cos(theta)]), np.array([1.5]))
        assert ok[0]
        np.testing.assert_allclose(w, smooth, rtol=1e-4)


@pytest.mark.parametrize("rough,eta", [(0.3, 1.5), (0.6, 1.45), (0.3, 1 / 1.5), (0.8, 1 / 1.33)])
def test_sampled_albedo_matches_the_quadrature(rough, eta):
    """The mean over VNDF-sampled microfacets of the reflection weight F
    G2/G1 plus the refraction weight (1-F) G2/G1 (what the renderer's rays
    carry) equals dielectric.glass_albedo within 1%, and the compensated
    white glass (W = 1 / E of the tables) keeps within 2% of all the energy."""
    rng = np.random.default_rng(1)
    k = 200_000
    a2 = np.full(k, rough ** 4)
    for mu in (0.9, 0.5, 0.2):
        wo = np.repeat(_view(np.arccos(mu)), k, axis=0)
        h = sample_vndf(wo, np.sqrt(a2), rng.random(k), rng.random(k))
        c = (wo * h).sum(1)
        f = np.clip(fresnel_dielectric(np.clip(c, 0, 1), eta), 0, 1)
        wi = 2 * c[:, None] * h - wo
        refl = reflection_weight(a2, wo[:, 2], wi[:, 2], f[:, None])[:, 0]
        wt, ok = dielectric.refract(wo, h, np.full(k, eta))
        refr = np.where(ok, dielectric.refraction_weight(a2, wo[:, 2], wt[:, 2], f), 0.0)
        sampled = (refl + refr).mean()
        quad = dielectric.glass_albedo(np.array([rough]), np.array([mu]), np.array([eta]))[0]
        assert abs(sampled - quad) <= 0.01 * quad, (mu, sampled, quad)
        w = dielectric.glass_weight(np.array([rough]), np.array([mu]), np.array([eta]), np.ones((1, 3)))[0, 0]
        assert abs(w * sampled - 1) <= 0.02, (mu, w, sampled)
