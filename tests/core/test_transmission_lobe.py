"""A rough dielectric's transmission lobe (lightcuts_core/dielectric.py, "The
transmission lobe"): the glass BTDF that Lightcuts shades with the lights
behind the surface.

- its M equals an independent float64 evaluation of Cycles 5.0.1's
  bsdf_microfacet_eval for a glass closure's transmission (H = -(eta wo +
  wi), D / cos_NI eta^2 |H.wi H.wo| / |H|^2, G2 height-correlated);
- its integral over the far hemisphere equals the mean weight of the
  sampled refraction rays (one BTDF shared by the lobe and the rays);
- its bounds (bounds.upper_bound_mg / error_bound) are >= M*G of every
  light of a node, at the refraction peak too;
- a light behind a frosted pane is counted once: lit through the lobe, it
  equals what the refraction rays gathered from its shape before;
- Lightcuts at error 0 equals the exact reference with a lamp behind it.
"""

import math

import numpy as np
import pytest

from lightcuts_core import dielectric, microfacet
from lightcuts_core.bounds import NodeTable, upper_bound_mg
from lightcuts_core.shading import ShadingPoints, eval_mg, ggx_mg, ggx_table
from test_bounds import K, lights_in_boxes, unit
import test_microfacet
from test_microfacet import _check, check_directional_bound, check_omni_and_oriented_bounds


P = test_microfacet.P   # (check_omni_and_oriented_bounds and check_directional_bound draw P boxes)


def transmission_points(rng, p, far=False):
    """p random transmission lobes (roughness 0.07..1, eta entering 1.1-2.4
    or leaving 1 / that, q 0 or 1, views down to grazing)."""
    nf, wo = test_microfacet.random_views(rng, p)            # nf: the view side's normal
    ior = rng.uniform(1.1, 2.4, p)
    eta = np.where(rng.random(p) < 0.5, ior, 1 / ior)
    colour = rng.uniform(0.2, 1.5, (p, 3))
    q = (rng.random(p) < 0.8).astype(np.float64)
    lobe = np.zeros((p, microfacet.GGX_COLUMNS), np.float32)
    lobe[:, 0] = rng.uniform(0.07, 1.0, p) ** 4
    lobe[:, 1] = eta
    lobe[:, 2:5] = colour
    lobe[:, 8:11] = -q[:, None] * colour
    # a third Beckmann glass's
    lobe[:, microfacet.DIST_COLUMN] = np.where(rng.random(p) < 1 / 3, microfacet.DIST_BECKMANN_TRANSMISSION,
                                               microfacet.DIST_GGX_TRANSMISSION)
    position = rng.normal(size=(p, 3)) * 3
    if far:
        position += rng.choice([-1000, 1000], size=(p, 3)) * rng.random((p, 1))
    pts = ShadingPoints(position, -nf, -nf, wo, np.zeros((p, 3)), colour, np.zeros(p), ggx=lobe)
    # (test_bounds.random_boxes aims a fifth of its boxes at pts.mirror, the
    # GGX peak: here the smooth refraction direction, the lobe's peak; the
    # transmission bound does not read the mirror direction)
    peak, ok = dielectric.refract(wo, nf, eta)
    pts._mirror = np.where(ok[:, None], peak, -nf).astype(np.float32)
    return pts


def cycles_transmission(nf, wo, wi, a2, eta, colour, q, beckmann=False):
    """Cycles 5.0.1's bsdf_microfacet_eval of a GGX glass closure for a light
    below the surface (cos_NO < 0; Cycles' wi is our view wo, its wo our
    light wi), float64, with Walter's side conditions (the refraction
    rays' pairs), times colour (1 - q F_d(H.wi_cycles, eta))."""
    h = -(eta * wi + wo)
    inv_len = 1 / np.linalg.norm(h)
    h = h * inv_len
    cos_ni, cos_no, cos_nh = nf @ wo, nf @ wi, nf @ h
    if cos_nh < 0:
        h, cos_nh = -h, -cos_nh
    if not (h @ wo > 0 > h @ wi):
        return np.zeros(3)
    if beckmann:   # (bsdf_D, bsdf_lambda of MicrofacetType::BECKMANN)
        d = math.exp((1 - 1 / cos_nh ** 2) / a2) / (math.pi * a2 * cos_nh ** 4)
        lam = [float(microfacet.lambda_beckmann(a2, abs(c))) for c in (cos_ni, cos_no)]
    else:
        d = a2 / (math.pi * (1 + (a2 - 1) * cos_nh ** 2) ** 2)
        lam = [microfacet.lambda_ggx(a2, abs(c)) for c in (cos_ni, cos_no)]
    common = d / cos_ni * (eta * inv_len) ** 2 * abs((h @ wi) * (h @ wo))
    f = microfacet.fresnel_dielectric(abs(h @ wo), eta)
    return colour * (1 - q * f) * common / (1 + lam[0] + lam[1])


def test_transmission_lobe_is_cycles_btdf():
    rng = np.random.default_rng(7)
    pts = transmission_points(rng, 400)
    p = len(pts)
    # light directions behind the surface, a third near the refraction peak
    wi = unit(rng, p)
    nf = -pts.normal.astype(np.float64)
    wi *= np.where(np.sum(wi * nf, 1) > 0, -1, 1)[:, None]
    wo = pts.wo.astype(np.float64)
    eta = pts.ggx[:, 1].astype(np.float64)
    peak, ok = dielectric.refract(wo, nf, eta)
    near = (rng.random(p) < 0.33) & ok
    wi[near] = peak[near] + 0.1 * unit(rng, int(near.sum()))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wi = wi.astype(np.float32)
    t = ggx_table(pts)
    n = pts.normal
    cos_i = np.maximum(np.sum(n * wi, 1), 0).astype(np.float32)
    m = ggx_mg(t, n, pts.wo, wi[:, 0].copy(), wi[:, 1].copy(), wi[:, 2].copy(), cos_i)
    q = -pts.ggx[:, 8] / pts.ggx[:, 2]
    beckmann = pts.ggx[:, microfacet.DIST_COLUMN] == microfacet.DIST_BECKMANN_TRANSMISSION
    expect = np.array([cycles_transmission(nf[i], wo[i], wi[i].astype(np.float64), float(pts.ggx[i, 0]), eta[i],
                                           pts.ggx[i, 2:5].astype(np.float64), q[i], beckmann[i])
                       if t[i, 14] >= 1e-4 else np.zeros(3) for i in range(p)])
    assert (expect[beckmann].max(1) > 0).sum() > 40
    assert (expect.max(1) > 0).sum() > 120
    np.testing.assert_allclose(m, expect, rtol=2e-3, atol=1e-6 * expect.max())


@pytest.mark.parametrize("rough, mu, eta, q, dist", [(0.3, 0.9, 1.5, 1, 0), (0.5, 0.3, 1 / 1.5, 1, 0),
                                                     (0.3, 0.95, 1 / 1.5, 1, 0), (0.7, 0.5, 1.5, 0, 0),
                                                     (0.3, 0.9, 1.5, 1, 1), (0.5, 0.4, 1 / 1.5, 0, 1)])
def test_lobe_integrates_to_the_refraction_rays_weight(rough, mu, eta, q, dist):
    """int M dw over the far hemisphere (a 1,000 x 2,000 midpoint grid in
    cos and azimuth) = E[(1 - q F) G2 / G1(wo)] of VNDF-sampled refractions
    (dielectric.refraction_weight, 200,000 samples), within 0.2%; dist 1:
    Beckmann glass (its visible normals, dielectric.sample_normals)."""
    wo = np.array([math.sqrt(1 - mu * mu), 0, mu])
    nf = np.array([0, 0, 1.0])
    lobe = np.zeros((1, microfacet.GGX_COLUMNS), np.float32)
    lobe[0, 0], lobe[0, 1], lobe[0, 2:5], lobe[0, 8:11] = rough ** 4, eta, 1, -q
    lobe[0, microfacet.DIST_COLUMN] = (microfacet.DIST_BECKMANN_TRANSMISSION if dist
                                       else microfacet.DIST_GGX_TRANSMISSION)
    pts = ShadingPoints(np.zeros((1, 3)), -nf[None], -nf[None], wo[None], np.zeros((1, 3)), np.ones((1, 3)),
                        np.zeros(1), ggx=lobe)
    n_grid = 1000
    c, phi = np.meshgrid((np.arange(n_grid) + 0.5) / n_grid, (np.arange(2 * n_grid) + 0.5) / n_grid * math.pi,
                         indexing="ij")
    s = np.sqrt(1 - c * c)
    wi = np.stack([s * np.cos(phi), s * np.sin(phi), -c], -1).reshape(-1, 3).astype(np.float32)
    mg, _, _ = eval_mg("directional", pts, np.zeros(wi.shape[0], np.int64), dict(directional_direction=wi),
                       np.arange(wi.shape[0]))
    integral = mg[:, 0].astype(np.float64).sum() / n_grid * (math.pi / n_grid)
    k = 200_000
    rng = np.random.default_rng(1)
    a2 = np.full(k, rough ** 4)
    codes = np.full(k, microfacet.DIST_BECKMANN if dist else microfacet.DIST_GGX)
    h = dielectric.sample_normals(np.tile(wo, (k, 1)), a2, codes, rng.random(k), rng.random(k))
    wt, ok = dielectric.refract(np.tile(wo, (k, 1)), h, np.full(k, eta))
    f = q * np.clip(microfacet.fresnel_dielectric(np.clip(h @ wo, 0, 1), eta), 0, 1)
    w = np.where(ok, dielectric.refraction_weight(a2, np.full(k, mu), wt[:, 2], f, codes), 0)
    assert integral == pytest.approx(w.mean(), rel=2e-3, abs=4 * w.std() / math.sqrt(k))


@pytest.mark.parametrize("round_", range(2))
def test_transmission_omni_and_oriented_bounds_are_conservative(round_):
    rng = np.random.default_rng(900 + round_)
    check_omni_and_oriented_bounds(rng, transmission_points(rng, P, far=round_ == 1))


@pytest.mark.parametrize("widen", [0.0, 8 * (4 * math.pi / 4096) / (2 * math.pi)])
def test_transmission_directional_bound_is_conservative(widen):
    rng = np.random.default_rng(910)
    check_directional_bound(rng, transmission_points(rng, P), widen)


def test_transmission_bound_holds_at_the_refraction_peak():
    """Tiny boxes 1-20 m away along the smooth refraction direction (where
    the lobe peaks and head-on the bound is nearly reached): omni lights in
    them stay within the bound, which is within 10x of the peak there."""
    rng = np.random.default_rng(920)
    pts = transmission_points(rng, P)
    nf = -pts.normal.astype(np.float64)
    peak, ok = dielectric.refract(pts.wo.astype(np.float64), nf, pts.ggx[:, 1].astype(np.float64))
    keep = np.flatnonzero(ok & (ggx_table(pts)[:, 14] >= 1e-4))
    pts = pts.take(keep)
    peak = peak[keep]
    p = len(pts)
    dist = rng.uniform(1, 20, p)
    c = pts.position.astype(np.float64) + peak * dist[:, None]
    half = dist[:, None] * rng.choice([1e-4, 1e-2], p)[:, None]
    bmin, bmax = (c - half).astype(np.float32), (c + half).astype(np.float32)
    bound = upper_bound_mg("omni", pts, np.arange(p), bmin, bmax)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    lights = dict(omni_position=pos, omni_spot_axis=np.zeros((p * K, 3), np.float32),
                  omni_spot_cos_half=np.full(p * K, -2, np.float32), omni_spot_blend=np.zeros(p * K, np.float32))
    intensity = rng.random((p, 3)).astype(np.float32)
    mg, b = _check("omni", pts, bound, lights, K, intensity, NodeTable(bmin, bmax, intensity), np.arange(p))
    head_on = np.repeat(np.sum(pts.wo * -pts.normal, 1) > 0.99, K)
    assert np.median((mg / b)[head_on & (mg.max(1) > 0), 0]) > 0.1


def _views_and_normals(rng, p):
    """p (view side normal nv, view wo, eta): views head-on to grazing,
    eta entering 1.05-2.5 or leaving 1 / that, a quarter of the leaving
    views within 2 degrees inside the critical angle (the lobe's widest)."""
    nv, wo = test_microfacet.random_views(rng, p)
    ior = rng.uniform(1.05, 2.5, p)
    eta = np.where(rng.random(p) < 0.5, ior, 1 / ior)
    crit = (eta < 1) & (rng.random(p) < 0.25)
    t = np.cross(nv, unit(rng, p))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    theta = np.arcsin(np.minimum(eta, 1)) - np.radians(rng.uniform(0, 2, p))
    wo = np.where(crit[:, None], nv * np.cos(theta)[:, None] + t * np.sin(theta)[:, None], wo)
    return nv, wo, eta


def test_half_angle_bound_holds_for_every_refraction():
    """bounds.transmission_half_angle_lb: for random views, relative indices
    (entering, leaving, near the critical angle) and microfacet normals h
    (near n and anywhere wo refracts), the light direction wi that wo
    refracts into through h is at some angle theta from the peak t; the
    angle of h from n is at least the bound of cos theta (float64); and the
    bound is not the peak's (0): the median ratio to the true angle is
    above 0.5 entering, above 0.3 leaving within 0.05 radian of n (further
    off, near the critical angle, the leaving bound may be 0)."""
    from lightcuts_core.bounds import transmission_half_angle_lb
    rng = np.random.default_rng(930)
    p = 200000
    nv, wo, eta = _views_and_normals(rng, p)
    peak, ok = dielectric.refract(wo, nv, eta)
    # h: about n by up to 1 (a fifth 0.05) radian, on the view's side
    spread = np.where(rng.random(p) < 0.2, 0.05, 1.0) * rng.random(p)
    t = np.cross(nv, unit(rng, p))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    h = nv * np.cos(spread)[:, None] + t * np.sin(spread)[:, None]
    wi, refracts = dielectric.refract(wo, h, eta)
    keep = ok & refracts & (np.sum(h * nv, 1) > 0)
    cos_t = np.clip(np.sum(wi * peak, 1), -1, 1)[keep]
    angle_h = np.arctan2(np.linalg.norm(np.cross(h, nv), axis=1), np.sum(h * nv, 1))[keep]
    lb = transmission_half_angle_lb(cos_t, eta[keep], np.sum(wo * nv, 1)[keep])
    assert keep.sum() > p // 2
    bad = lb > angle_h
    assert not bad.any(), (int(bad.sum()), lb[bad][:5], angle_h[bad][:5])
    entering = (eta[keep] > 1) & (angle_h > 1e-3)
    assert np.median(lb[entering] / angle_h[entering]) > 0.5
    leaving = (eta[keep] < 1) & (angle_h > 1e-3) & (angle_h < 0.05)
    assert np.median(lb[leaving] / angle_h[leaving]) > 0.3


@pytest.mark.parametrize("kind", ["omni", "directional"])
def test_transmission_bound_holds_off_the_refraction_peak(kind):
    """Small boxes at 0-90 degrees off the smooth refraction direction (the
    bound off the peak, bounds._transmission_peak; views near the critical
    angle too): omni lights in them (directional: directions in them) stay
    within the bound, and it is tighter than the peak's (D <= 1 / (pi a2))
    for most pairs 20 degrees off or more."""
    from lightcuts_core import bounds
    rng = np.random.default_rng(940 if kind == "omni" else 941)
    pts = transmission_points(rng, P)
    nv, wo, eta = _views_and_normals(rng, P)
    pts = ShadingPoints(pts.position, -nv, -nv, wo, np.zeros((P, 3)), pts.specular, np.zeros(P),
                        ggx=np.column_stack([pts.ggx[:, :1], eta, pts.ggx[:, 2:]]).astype(np.float32))
    peak, ok = dielectric.refract(wo, nv, eta)
    keep = np.flatnonzero(ok & (ggx_table(pts)[:, 14] >= 1e-4))
    pts, peak = pts.take(keep), peak[keep]
    p = len(pts)
    ang = np.radians(rng.uniform(0, 90, p))
    t = np.cross(peak, unit(rng, p))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    d = peak * np.cos(ang)[:, None] + t * np.sin(ang)[:, None]
    half = rng.choice([1e-3, 2e-2, 0.1], p)[:, None] * np.ones(3)
    if kind == "omni":
        c = pts.position.astype(np.float64) + d * rng.uniform(1, 20, p)[:, None]
        half = half * np.linalg.norm(c - pts.position, axis=1, keepdims=True)
    else:
        c = d
    bmin, bmax = (c - half).astype(np.float32), (c + half).astype(np.float32)
    bound = upper_bound_mg(kind, pts, np.arange(p), bmin, bmax)
    pos = lights_in_boxes(rng, bmin, bmax, K)
    if kind == "omni":
        lights = dict(omni_position=pos, omni_spot_axis=np.zeros((p * K, 3), np.float32),
                      omni_spot_cos_half=np.full(p * K, -2, np.float32), omni_spot_blend=np.zeros(p * K, np.float32))
    else:
        pos = pos / np.linalg.norm(pos, axis=1, keepdims=True)
        lights = dict(directional_direction=pos.astype(np.float32))
    intensity = rng.random((p, 3)).astype(np.float32)
    _check(kind, pts, bound, lights, K, intensity, NodeTable(bmin, bmax, intensity), np.arange(p))
    off = bounds._transmission_peak
    try:
        bounds._transmission_peak = lambda *a: None
        at_peak = upper_bound_mg(kind, pts, np.arange(p), bmin, bmax)
    finally:
        bounds._transmission_peak = off
    assert np.all(bound <= at_peak * (1 + 1e-5))
    far = (np.degrees(ang) > 20) & (at_peak[:, 1] > 0)
    assert np.mean(bound[far, 1] < 0.5 * at_peak[far, 1]) > 0.5


# -- in renders ----------------------------------------------------------------------


@pytest.mark.parametrize("rough", [0.5])
def test_rough_glass_under_sky_lights_keeps_the_worlds_energy(rough):
    """A white rough glass plane filling the view under a uniform world 0.5
    exported as 1,024 directional lights over the whole sphere
    (world_as_lights): the lights below the plane shade its transmission
    lobe, those above its reflection lobe, and the rays gather no sky (the
    lights stand for it), so the image is the world's 0.5 within 3% (the
    rays' sky counted again would give ~0.95; the lobe unlit, as before,
    ~0.05: the rays saw the sky, but not the sky's lights)."""
    from test_specular import _furnace_plane, _rough_glass_program, render
    scene = _furnace_plane(sky_lights=True)
    scene.mat_program = (_rough_glass_program((1, 1, 1), rough),)
    res = render(scene.validate(), glossy_samples=4)
    y = res.radiance.mean(-1)
    assert y.mean() == pytest.approx(0.5, rel=0.03), y.mean()


def _backlit_pane(lamp):
    """test_specular's glass slab (roughness 0.3, IOR 1.5) before its
    sunlit wall with ``lamp`` (a dict of light arrays) between them."""
    from test_specular import _pane_scene, _rough_glass_program
    scene = _pane_scene(1.5)
    scene.mat_program = ("", _rough_glass_program((0.9, 1.0, 0.95), 0.3))
    for key, value in lamp.items():
        old = getattr(scene, key)
        setattr(scene, key, np.concatenate([old, value]) if old is not None and len(old) else value)
    if "area_center" in lamp:
        scene.area_light = np.full(len(lamp["area_center"]), -1, np.int32)
    return scene.validate()


def test_area_light_behind_rough_glass_is_counted_once(monkeypatch):
    """A 0.6 m square area light between the pane and the wall, facing the
    pane, black world, no sun: the pane shows it through its BTDF. Lit by
    Lightcuts through the transmission lobe (its shape no longer seen by the
    refraction rays), the image's light equals what the refraction rays
    gathered from the shape before (the lobe switched off), within 3% (the
    rays' noise; counted both ways it would be ~2x)."""
    from lightcuts_core.scene import AREA_GLOSSY, AREA_TRANSMISSION
    from test_specular import render
    n = 8
    g = (np.arange(n) + 0.5) / n * 2 - 1
    a, b = (x.ravel() for x in np.meshgrid(g, g))
    centre, half, radiance = np.array([0.0, 2.0, 1.0]), 0.3, 4.0
    samples = centre + np.stack([a * half, np.zeros_like(a), b * half], 1)
    lamp = dict(area_center=np.float32([centre]), area_u=np.float32([[half, 0, 0]]),
                area_v=np.float32([[0, 0, half]]), area_normal=np.float32([[0, -1, 0]]),
                area_radiance=np.float32([[radiance] * 3]), area_disk=np.int32([0]),
                area_visibility=np.int32([AREA_GLOSSY | AREA_TRANSMISSION]),
                oriented_position=samples.astype(np.float32),
                oriented_normal=np.tile(np.float32([0, -1, 0]), (n * n, 1)),
                oriented_intensity=np.full((n * n, 3), radiance * (2 * half) ** 2 / (n * n), np.float32))
    scene = _backlit_pane(lamp)
    scene.directional_irradiance = np.zeros_like(scene.directional_irradiance)
    scene = scene.validate()
    lobe = render(scene, glossy_samples=8)
    monkeypatch.setattr(dielectric, "transmission_lobe_rows",
                        lambda points, surf, entering: np.zeros(len(points), bool))
    rays = render(scene, glossy_samples=8)
    y_lobe, y_rays = lobe.radiance.mean(-1), rays.radiance.mean(-1)
    assert (y_lobe > 0.02 * y_lobe.max()).sum() > 100
    assert y_lobe.sum() == pytest.approx(y_rays.sum(), rel=0.03), (y_lobe.sum(), y_rays.sum())
    assert lobe.emission.max() == 0 < rays.emission.max()     # (the shape was what the rays saw)


@pytest.mark.parametrize("block_cuts", [True, False])
def test_lightcuts_at_error_zero_equals_the_reference_with_a_lamp_behind_rough_glass(block_cuts, monkeypatch):
    """The pane with a point lamp between it and the wall: the lamp lights
    the pane through its transmission lobes (the far face seen from inside
    through the refraction rays: a glow), and Lightcuts at error 0 equals
    the exact reference."""
    from test_specular import omni, render
    scene = _backlit_pane(omni((0.1, 1.6, 1.1), 3.0))
    ref = render(scene, reference=True, glossy_samples=4)
    lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, block_cuts=block_cuts,
                visibility_grid=False, glossy_samples=4)
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    monkeypatch.setattr(dielectric, "transmission_lobe_rows",
                        lambda points, surf, entering: np.zeros(len(points), bool))
    unlit = render(scene, reference=True, glossy_samples=4)    # (the lamp's light through the BTDF missing)
    assert ref.radiance.sum() > 1.2 * unlit.radiance.sum()


def test_lights_with_transmission_off_do_not_light_the_lobe(monkeypatch):
    """Ray Visibility > Transmission off (lightsets.SET_NO_TRANSMISSION): the
    lamp and the sun light no transmission lobe, the pane's light is that of
    a render without the lobes (Cycles excludes the light from transmission
    closures); Glossy off (SET_NO_GLOSSY) keeps the lobe lit."""
    from lightcuts_core import lightsets
    from test_specular import omni, render
    scene = _backlit_pane(omni((0.1, 1.6, 1.1), 3.0))
    scene.light_set_omni = np.zeros(len(scene.omni_position), np.int32)
    scene.light_set_directional = np.zeros(len(scene.directional_direction), np.int32)
    flagged = {}
    for name, bit in (("transmission", lightsets.SET_NO_TRANSMISSION), ("glossy", lightsets.SET_NO_GLOSSY)):
        scene.light_set_flags = np.int32([lightsets.SET_SHADOW | bit])
        flagged[name] = render(scene.validate(), reference=True, glossy_samples=4).radiance
    monkeypatch.setattr(dielectric, "transmission_lobe_rows",
                        lambda points, surf, entering: np.zeros(len(points), bool))
    scene.light_set_flags = np.int32([lightsets.SET_SHADOW])
    unlit = render(scene.validate(), reference=True, glossy_samples=4).radiance
    np.testing.assert_allclose(flagged["transmission"], unlit, rtol=1e-5, atol=1e-7)
    assert flagged["glossy"].sum() > 1.2 * unlit.sum()
