"""Filter Glossy (Cycles' Light Paths > Caustics > Filter Glossy,
blur_glossy): the rule of microfacet.py ("Filter Glossy") and its use by the
glossy bounce (specular.py): a lobe a glossy ray hits is blurred to the
alpha floor 0.5 sqrt(1 - min_ray_pdf / blur_glossy)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightcuts_core import microfacet as mf
from lightcuts_core.camera import look_at
from lightcuts_core.render import RenderSettings
from lightcuts_core.specular import PathLimits

from test_specular import _glossy_program, make_scene, omni, quad, render


def test_filter_glossy_is_cycles_inverse_of_blur_glossy():
    """scene/integrator.cpp: filter_glossy = 1 / blur_glossy, FLT_MAX at 0."""
    assert mf.filter_glossy(0.0) == math.inf
    assert mf.filter_glossy(1.0) == 1.0
    assert mf.filter_glossy(4.0) == 0.25


def test_blur_alpha_is_half_the_root_of_one_minus_blur_pdf():
    """blur_pdf = filter_glossy min_ray_pdf; alpha floor 0.5 sqrt(1 - blur_pdf)
    below 1, none at or above 1, none at the camera (inf) or when off."""
    pdf = np.array([0.36, 0.0, 0.99, 1.0, 3.0, np.inf])
    np.testing.assert_allclose(mf.blur_alpha(1.0, pdf), [0.4, 0.5, 0.05, 0, 0, 0], atol=1e-12)
    # blur_glossy 2: filter 0.5, a pdf of 1.28 blurs to 0.5 sqrt(1 - 0.64) = 0.3
    np.testing.assert_allclose(mf.blur_alpha(0.5, np.array([1.28])), [0.3])
    assert not mf.blur_alpha(math.inf, pdf).any()


def test_blur_lobes_floors_ggx_alpha_and_caps_phong():
    """a2 = max(alpha, floor)^2 on GGX rows (Fresnel columns kept), Phong
    n = min(n, 2 / floor^2 - 2); rows without a floor or a lobe untouched."""
    ggx = np.zeros((4, 14), np.float32)
    ggx[:, 0] = [0.05 ** 4, 0.7 ** 4, 0.05 ** 4, 0.0]
    ggx[:, 2:5] = 0.9
    exponent = np.array([0, 0, 0, 1e4], np.float32)
    floor = np.array([0.3, 0.3, 0.0, 0.25])
    g, n = mf.blur_lobes(ggx, exponent, floor)
    np.testing.assert_allclose(g[:, 0], [0.09, 0.7 ** 4, 0.05 ** 4, 0.0], rtol=1e-6)
    np.testing.assert_array_equal(g[:, 1:], ggx[:, 1:])
    np.testing.assert_allclose(n, [0, 0, 0, 2 / 0.0625 - 2])
    assert ggx[0, 0] == np.float32(0.05 ** 4)              # (a copy)


@pytest.mark.parametrize("rough", [0.2, 0.5, 0.8])
def test_reflection_pdf_is_the_density_of_sample_vndf(rough):
    """The pdf of a direction sampled by sample_vndf integrates to 1 over the
    sphere of directions (the reflections of visible normals), and a
    histogram of sampled directions follows it."""
    rng = np.random.default_rng(1)
    a2 = rough ** 4
    wo = np.array([math.sin(0.6), 0.0, math.cos(0.6)])
    n = 400_000
    # uniform directions on the sphere: E[4 pi pdf(wi)] = 1
    z = rng.uniform(-1, 1, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    s = np.sqrt(1 - z * z)
    wi = np.stack([s * np.cos(phi), s * np.sin(phi), z], 1)
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    pdf = mf.reflection_pdf(np.full(n, a2), np.full(n, wo[2]), h[:, 2])
    assert (4 * math.pi * pdf).mean() == pytest.approx(1.0, rel=0.03)
    # sampled: the fraction of directions within 0.3 rad of the mirror direction
    hs = mf.sample_vndf(np.tile(wo, (n, 1)), np.full(n, math.sqrt(a2)), rng.random(n), rng.random(n))
    ws = 2 * (hs @ wo)[:, None] * hs - wo
    mirror = np.array([-wo[0], 0.0, wo[2]])
    near = (ws @ mirror) > math.cos(0.3)
    inside = (wi @ mirror) > math.cos(0.3)
    expected = (4 * math.pi * pdf * inside).mean()
    assert near.mean() == pytest.approx(expected, rel=0.03, abs=2e-3)


def test_glossy_rays_carry_the_mixture_pdf():
    """A diffuse base under the GGX lobe lowers the direction's pdf as
    Cycles' MIS mixture does: alpha (s_g pdf_g + s_d cos / pi) / (alpha
    (s_g + s_d + s_s) + 1 - alpha); a lone lobe's pdf is its own."""
    from lightcuts_core.specular import _glossy_rays
    m = 64
    d = np.tile([[math.sin(0.5), 0.0, -math.cos(0.5)]], (m, 1))
    nrm = np.tile([[0.0, 0.0, 1.0]], (m, 1))
    ggx = np.zeros((m, 14), np.float32)
    ggx[:, 0], ggx[:, 1], ggx[:, 2:5] = 0.4 ** 4, 1.5, 0.5
    rows = np.arange(m)
    args = (rows, np.zeros(m, bool), np.arange(m, dtype=np.uint64), d, nrm, nrm, ggx, np.ones((m, 3)), 4)
    r, _, _, wi, alone, _ = _glossy_rays(*args)
    h = wi - d[r]
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    own = mf.reflection_pdf(ggx[r, 0], -d[r, 2], h[:, 2])
    np.testing.assert_allclose(alone, own, rtol=1e-9)
    s_d, s_s, cover = np.full(m, 0.3), np.full(m, 0.1), np.full(m, 0.8)
    r2, _, _, wi2, mixed, _ = _glossy_rays(*args, others=(s_d, s_s, cover))
    np.testing.assert_array_equal(r2, r)
    expect = 0.8 * (0.5 * own + 0.3 * wi[:, 2] / math.pi) / (0.8 * (0.5 + 0.3 + 0.1) + 0.2)
    np.testing.assert_allclose(mixed, expect, rtol=1e-6)


def _floor_and_metal(rough_floor=0.5):
    """A rough Glossy BSDF floor (roughness ``rough_floor``) reflecting a
    sharp metal wall (Glossy BSDF roughness 0.05: a mirror to the engine)
    lit by a point light (that no mirror ray can see), beside a grey
    diffuse back wall; the camera looks down at the floor."""
    floor = (quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), 0)
    metal = (quad((0, 1.2, 0.6), (1.0, 0, 0), (0, 0, 0.6)), 1)
    back = (quad((0, 2.5, 1.5), (4, 0, 0), (0, 0, 1.5)), 2)
    scene = make_scene([floor, metal, back], [dict(specular=1.0), dict(specular=1.0), dict(diffuse=0.5)],
                       look_at((0, -2.5, 1.2), (0, 0.6, 0.2)), **omni((0.0, 0.2, 1.6), 20.0))
    scene.mat_program = (_glossy_program((0.8, 0.8, 0.8), rough_floor), _glossy_program((0.9, 0.9, 0.9), 0.05), "")
    return scene.validate()


def test_a_sharp_lobe_seen_in_a_rough_floor_is_blurred_and_lit():
    """Filter Glossy 1 (Cycles' default): the metal seen through the floor's
    glossy rays is blurred into a GGX lobe the point light lights (more
    secondary GGX points, a brighter floor); Filter Glossy 0 keeps it a
    mirror, which shows nothing of the point light. The camera's own view of
    the metal is the same either way (no blur at the camera)."""
    scene = _floor_and_metal()
    sharp = render(scene, glossy_samples=8, blur_glossy=0.0)
    blurred = render(scene, glossy_samples=8, blur_glossy=1.0)
    more = render(scene, glossy_samples=8, blur_glossy=4.0)
    assert blurred.radiance.sum() > 1.05 * sharp.radiance.sum()
    assert more.radiance.sum() > blurred.radiance.sum()
    none = render(scene, glossy_samples=0, blur_glossy=1.0)
    np.testing.assert_array_equal(none.radiance, render(scene, glossy_samples=0, blur_glossy=0.0).radiance)


@pytest.mark.parametrize("block_cuts", [True, False])
def test_lightcuts_at_error_zero_equals_the_reference_with_blurred_lobes(block_cuts):
    """Lightcuts and the exact reference shade the same blurred secondary
    points: at error 0 they agree."""
    scene = _floor_and_metal()
    ref = render(scene, reference=True, glossy_samples=4, blur_glossy=1.0)
    lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, block_cuts=block_cuts,
                visibility_grid=False, glossy_samples=4, blur_glossy=1.0)
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=2e-5, atol=1e-7)


def test_blur_glossy_is_validated():
    with pytest.raises(ValueError, match="blur_glossy"):
        RenderSettings(blur_glossy=-1.0).validate()
    with pytest.raises(ValueError, match="Filter Glossy"):
        PathLimits(blur_glossy=float("nan")).validate()
    assert RenderSettings.default("blur_glossy") == 1.0 == PathLimits().blur_glossy
    assert RenderSettings(blur_glossy=2.0).path_limits().blur_glossy == 2.0


def test_core_command_line_passes_blur_glossy(tmp_path, monkeypatch):
    """--blur-glossy reaches the render's settings (default Cycles' 1);
    a negative value is a usage error."""
    from lightcuts_core import cli, testscenes
    from lightcuts_core.scene import save_scene
    path = tmp_path / "tiny.npz"
    save_scene(str(path), testscenes.tiny_scene(12, 9))
    seen = []
    real = cli.Renderer.render
    monkeypatch.setattr(cli.Renderer, "render", lambda self, st, **kw: (seen.append(st), real(self, st, **kw))[1])
    base = ["render", str(path), "--quiet", "--threads", "1", "--no-visibility-grid"]
    assert cli.main(base + ["-o", str(tmp_path / "a.exr")]) == 0
    assert cli.main(base + ["-o", str(tmp_path / "b.exr"), "--blur-glossy", "0"]) == 0
    assert seen[0].blur_glossy == 1.0 and seen[1].blur_glossy == 0.0
    with pytest.raises(SystemExit) as refused:
        cli.main(base + ["-o", str(tmp_path / "c.exr"), "--blur-glossy", "-1"])
    assert refused.value.code == 2


def _floor_and_glass(rough_floor=0.5):
    """_floor_and_metal with the metal a smooth glass pane (a constant
    material: transmission 1, IOR 1.5) before the lit diffuse back wall."""
    floor = (quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), 0)
    pane = (quad((0, 1.2, 0.6), (1.0, 0, 0), (0, 0, 0.6)), 1)
    back = (quad((0, 2.5, 1.5), (4, 0, 0), (0, 0, 1.5)), 2)
    scene = make_scene([floor, pane, back], [dict(specular=1.0), dict(transmission=1.0, ior=1.5),
                                             dict(diffuse=0.5)],
                       look_at((0, -2.5, 1.2), (0, 0.6, 0.2)), **omni((0.0, 0.2, 1.6), 20.0))
    scene.mat_program = (_glossy_program((0.8, 0.8, 0.8), rough_floor), "", "")
    return scene.validate()


def test_smooth_glass_seen_in_a_rough_floor_is_blurred():
    """Filter Glossy blurs glass as Cycles does (surface._blurred_glass): the
    smooth pane reached by the floor's glossy rays becomes rough glass of
    roughness sqrt(alpha floor): its reflection a GGX lobe the point light
    lights (more light on the floor), its refraction sampled rays; off, the
    pane stays smooth (and shows nothing of the point light)."""
    from lightcuts_core.surface import SurfaceHit, evaluate_surface
    scene = _floor_and_glass()
    n = 3
    hit = SurfaceHit(tri=np.full(n, 2), u=np.full(n, 0.3, np.float32), v=np.full(n, 0.3, np.float32),
                     position=np.zeros((n, 3), np.float32), direction=np.tile(np.float32([[0, 1, 0]]), (n, 1)),
                     normal=np.tile(np.float32([[0, -1, 0]]), (n, 1)),
                     geo_normal=np.tile(np.float32([[0, -1, 0]]), (n, 1)),
                     alpha_floor=np.array([0.0, 0.01, 0.3]))
    s = evaluate_surface(scene, hit)
    # no floor / too small a floor (sqrt(0.01) = 0.1 > MIRROR_ROUGHNESS: rough)
    np.testing.assert_allclose(s.transmission[0], 1.0)
    assert s.rough_transmission is not None
    np.testing.assert_allclose(s.rough_transmission[1:], 1.0)
    np.testing.assert_allclose(s.transmission[1:], 0.0)
    np.testing.assert_allclose(s.transmission_roughness[1:], [0.1, math.sqrt(0.3)], rtol=1e-6)
    np.testing.assert_allclose(s.ggx[1:, 0], [0.01 ** 2, 0.3 ** 2], rtol=1e-5)   # a2 = alpha^2
    np.testing.assert_allclose(s.ggx[1:, 1], 1.5)                                 # entering: eta = ior
    np.testing.assert_allclose(s.ggx[1:, 8:11], 1.0)                              # C: F_d(c, eta)
    sharp = render(scene, glossy_samples=8, blur_glossy=0.0)
    blurred = render(scene, glossy_samples=8, blur_glossy=1.0)
    # (the lit highlight on the pane's 4% reflection: +0.9%)
    assert blurred.radiance.sum() > 1.005 * sharp.radiance.sum()
    ref = render(scene, reference=True, glossy_samples=4, blur_glossy=1.0)
    lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, visibility_grid=False, glossy_samples=4,
                blur_glossy=1.0)
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=2e-5, atol=1e-7)


def _glass_program(rough, distribution):
    """A white Glass BSDF of IOR 1.5, roughness ``rough``, ``distribution``
    "GGX" or "BECKMANN" (no multiscatter weight, as Cycles' Beckmann glass)."""
    from lightcuts_core import node_programs as sn
    return sn.Program([sn.Op("dielectric", 0, [[1.0, 1.0, 1.0], [1.5], None, [rough]],
                             {"reflect": True, "multiscatter": False, "distribution": distribution})], 1, 0).to_json()


@pytest.mark.parametrize("distribution, code", [("BECKMANN", mf.DIST_BECKMANN), ("GGX", mf.DIST_GGX)])
def test_blurred_smooth_glass_keeps_its_distribution(distribution, code):
    """Filter Glossy on a smooth Glass BSDF keeps its distribution (Cycles
    5.0.1's bsdf_microfacet_blur raises alpha, the Beckmann glass closure
    stays Beckmann): the blurred pane's refraction is sampled from Beckmann's
    normals (transmission_distribution) and its new reflection lobe is
    Beckmann; a GGX glass stays GGX. Lightcuts at error 0 equals the exact
    reference, and the Beckmann glass's blurred image differs from the GGX
    one's."""
    from lightcuts_core.surface import SurfaceHit, evaluate_surface
    images = {}
    for dist in ("GGX", distribution):
        scene = _floor_and_glass()
        scene.mat_program = (scene.mat_program[0], _glass_program(0.0, dist), "")
        scene = scene.validate()
        n = 2
        hit = SurfaceHit(tri=np.full(n, 2), u=np.full(n, 0.3, np.float32), v=np.full(n, 0.3, np.float32),
                         position=np.zeros((n, 3), np.float32), direction=np.tile(np.float32([[0, 1, 0]]), (n, 1)),
                         normal=np.tile(np.float32([[0, -1, 0]]), (n, 1)),
                         geo_normal=np.tile(np.float32([[0, -1, 0]]), (n, 1)),
                         alpha_floor=np.array([0.0, 0.3]))
        s = evaluate_surface(scene, hit)
        want = code if dist == distribution else mf.DIST_GGX
        np.testing.assert_allclose(s.transmission[0], 1.0, rtol=1e-6)         # no floor: smooth
        assert s.rough_transmission[1].min() > 0.9 and s.transmission[1].max() == 0
        got = mf.DIST_GGX if s.transmission_distribution is None else s.transmission_distribution[1]
        assert got == want
        assert mf.lobe_distribution(s.ggx)[1] == want and s.ggx[1, 0] == pytest.approx(0.3 ** 2, rel=1e-5)
        images[dist] = render(scene, reference=True, glossy_samples=4, blur_glossy=1.0)
    if distribution == "BECKMANN":
        lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, visibility_grid=False, glossy_samples=4,
                    blur_glossy=1.0)
        np.testing.assert_allclose(lc.radiance, images[distribution].radiance, rtol=2e-5, atol=1e-7)
        diff = np.abs(images["BECKMANN"].radiance - images["GGX"].radiance).mean()
        assert diff > 1e-3 * images["GGX"].radiance.mean(), diff

