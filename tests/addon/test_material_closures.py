"""The constant closure mapping of addon/export/materials.py: Principled
Alpha, Transmission, Emission; Glass, Refraction, Transparent BSDF; Mix and
Add Shader with constant factors (Cycles 5.0's closure weights,
intern/cycles/kernel/svm/closure.h). Each material is built in bpy and
converted; the expected terms are worked out by hand from the weights."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


def _material(name):
    """A material whose tree holds only its Material Output."""
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != 'ShaderNodeOutputMaterial':
            nt.nodes.remove(node)
    return mat, nt, next(n for n in nt.nodes if n.bl_idname == 'ShaderNodeOutputMaterial')


def _node(nt, kind, **inputs):
    node = nt.nodes.new(kind)
    for key, value in inputs.items():
        node.inputs[key].default_value = value
    return node


def _convert(mat):
    from lightcuts_addon.export.materials import convert_material
    return convert_material(mat)


def _evaluate(program, n):
    """A material's per-point program evaluated at n points of normal +z
    seen from (0.6, 0, 0.8): its node_programs.Terms."""
    from lightcuts_core import node_programs
    z = np.tile(np.array([[0.0, 0.0, 1.0]], np.float32), (n, 1))
    view = np.tile(np.array([[0.6, 0.0, 0.8]], np.float32), (n, 1))
    ctx = node_programs.Context(n, np.zeros((n, 3), np.float32), z, z, view, None, lambda name: None)
    return node_programs.evaluate(program, ctx)


def _layer(roughness, ior, mu=1.0):
    """(albedo, W) of the Principled dielectric layer at view cosine mu
    (Cycles: albedo E(mu) W mix(F0, 1, s(mu)), W the multiscatter weight;
    lightcuts_core.microfacet's tables)."""
    from lightcuts_core import microfacet as mf
    r, m, eta = np.array([roughness]), np.array([mu]), np.array([ior])
    f0 = mf.f0_from_ior(eta)
    fss = f0 + (1 - f0) * np.clip((mf.dielectric_fss(eta) - f0) / (1 - f0), 0, 1)
    w = float(mf.multiscatter_weight(r, m, fss[:, None])[0, 0])
    s = float(mf.remap_s(r, m, eta)[0])
    e = float(mf.albedo_e(r, m)[0])
    return e * w * (f0[0] + (1 - f0[0]) * s), w


def _principled(name, **inputs):
    mat, nt, out = _material(name)
    node = _node(nt, 'ShaderNodeBsdfPrincipled', **inputs)
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    return mat


def test_principled_alpha_is_coverage_of_unchanged_terms(addon):
    """(1-a) Transparent + a (closures): alpha a, the covered part's terms
    as without alpha; the light it emits (MaterialTable.emission) is a x
    emission."""
    from lightcuts_addon.export.materials import MaterialTable
    mat = _principled("Leaf", **{"Base Color": (0.2, 0.6, 0.1, 1.0), "Alpha": 0.3,
                                 "Emission Color": (1.0, 1.0, 1.0, 1.0), "Emission Strength": 2.0})
    info, warnings = _convert(mat)
    assert info.alpha == pytest.approx(0.3)
    e, w = _layer(0.5, 1.5)   # the specular layer's albedo seen head-on
    assert 0.03 < e < 0.05
    np.testing.assert_allclose(info.diffuse, np.array([0.2, 0.6, 0.1]) * (1 - e), rtol=1e-5)
    np.testing.assert_allclose(info.specular, 0.04 * w, rtol=1e-4)  # the Phong stand-in: F(1) W
    np.testing.assert_allclose(info.emission, 2.0, rtol=1e-5)
    table = MaterialTable()
    table.index(mat)
    np.testing.assert_allclose(table.emission()[1], 0.6, rtol=1e-5)
    np.testing.assert_allclose(table.surface_arrays()["mat_alpha"], [1.0, 0.3], rtol=1e-6)
    from lightcuts_core import surface
    if "alpha" not in surface.RENDERED_TERMS:
        assert any("'Leaf'" in w and "Alpha" in w for w in warnings), warnings


def test_principled_transmission_is_a_dielectric_interface(addon):
    """Transmission weight t, metallic m: reflection (1-m) t, refraction
    (1-m) t sqrt(Base Color), the rest (1-m)(1-t) dielectric + diffuse."""
    base = np.array([0.64, 0.25, 0.04])
    mat = _principled("Bottle", **{"Base Color": (*base, 1.0), "Transmission Weight": 0.75,
                                   "Metallic": 0.2, "IOR": 1.45, "Roughness": 0.0})
    info, warnings = _convert(mat)
    w = 0.8 * 0.75
    np.testing.assert_allclose(info.transmission, w * np.sqrt(base), rtol=1e-5)
    np.testing.assert_allclose(info.transmission_reflection, w, rtol=1e-5)
    assert info.ior == pytest.approx(1.45)
    f0 = ((1.45 - 1) / (1.45 + 1)) ** 2
    rest = 0.8 * 0.25
    e, _ = _layer(0.0, 1.45)  # smooth: the Fresnel reflectance head-on, F0
    assert e == pytest.approx(f0, rel=1e-4)
    np.testing.assert_allclose(info.diffuse, rest * base * (1 - e), rtol=1e-4)
    np.testing.assert_allclose(info.specular, rest * e + 0.2 * base, rtol=1e-3)
    assert info.program is not None and info.program.varying   # rendered per point (GGX)
    assert not any("roughness" in w for w in warnings), warnings


def test_glass_refraction_and_rough_glass(addon):
    """A smooth Glass BSDF is the smooth dielectric's constants; a rough one
    (roughness 0.4) is rendered, without a warning, per point: a rough
    refraction of the colour times the multiscatter weight (> 1) and a GGX
    reflection lobe, no smooth terms (the lights behind it light its
    transmission lobe: lightcuts_core/dielectric.py); a rough Refraction
    BSDF's default Beckmann distribution is rendered as Cycles' Beckmann
    refraction (its rough refraction Beckmann, no multiscatter weight), a
    Beckmann Glass BSDF's reflection a Beckmann lobe, none with a warning
    (the lights behind them light their transmission lobes, GGX or
    Beckmann: lightcuts_core/dielectric.py)."""
    mat, nt, out = _material("Window")
    glass = _node(nt, 'ShaderNodeBsdfGlass', Color=(0.9, 0.95, 1.0, 1.0), IOR=1.33, Roughness=0.0)
    nt.links.new(glass.outputs[0], out.inputs["Surface"])
    info, warnings = _convert(mat)
    np.testing.assert_allclose(info.transmission, [0.9, 0.95, 1.0], rtol=1e-6)
    np.testing.assert_allclose(info.transmission_reflection, [0.9, 0.95, 1.0], rtol=1e-6)
    assert info.ior == pytest.approx(1.33)
    np.testing.assert_allclose(info.diffuse, 0)
    assert info.alpha == 1.0
    assert not any("not supported" in w for w in warnings), warnings

    glass.inputs["Roughness"].default_value = 0.4
    info, warnings = _convert(mat)
    assert warnings == [], warnings
    assert info.program is not None
    terms = _evaluate(info.program, 4)
    np.testing.assert_allclose(terms.transmission, 0)
    np.testing.assert_allclose(terms.transmission_roughness, 0.4, rtol=1e-6)
    w = terms.rough_transmission / np.array([0.9, 0.95, 1.0])
    assert np.all(w > 1.0) and np.all(w < 1.1), w
    assert terms.ggx is not None and np.all(terms.ggx[:, 0] == pytest.approx(0.4 ** 4, rel=1e-5))
    assert np.all(terms.ggx[:, 1] == pytest.approx(1.33))

    mat2, nt2, out2 = _material("Lens")
    refr = _node(nt2, 'ShaderNodeBsdfRefraction', Color=(1.0, 1.0, 1.0, 1.0), IOR=1.6)
    nt2.links.new(refr.outputs[0], out2.inputs["Surface"])
    info2, _ = _convert(mat2)
    np.testing.assert_allclose(info2.transmission, 1.0)
    np.testing.assert_allclose(info2.transmission_reflection, 0.0)
    assert info2.ior == pytest.approx(1.6)
    refr.inputs["Roughness"].default_value = 0.3
    assert refr.distribution == "BECKMANN"                  # (Blender's default)
    info2, warnings = _convert(mat2)
    assert not any("BECKMANN" in w or "not supported" in w for w in warnings), warnings
    assert warnings == [], warnings
    from lightcuts_core import microfacet as mf
    terms = _evaluate(info2.program, 4)
    np.testing.assert_array_equal(terms.transmission_distribution, mf.DIST_BECKMANN)
    np.testing.assert_allclose(terms.rough_transmission, 1.0, rtol=1e-6)     # (W = 1, no Fresnel)
    glass.distribution = "BECKMANN"
    info, warnings = _convert(mat)
    assert not any("BECKMANN" in w or "not supported" in w for w in warnings), warnings
    assert warnings == [], warnings
    terms = _evaluate(info.program, 4)
    np.testing.assert_array_equal(terms.transmission_distribution, mf.DIST_BECKMANN)
    np.testing.assert_array_equal(mf.lobe_distribution(terms.ggx), mf.DIST_BECKMANN)
    np.testing.assert_allclose(terms.rough_transmission, [[0.9, 0.95, 1.0]] * 4, rtol=1e-6)   # (W = 1)


def test_refraction_bsdf_takes_no_fresnel(addon):
    """Cycles 5.0.1's Refraction BSDF is a refraction-only closure without
    Fresnel (bsdf_microfacet_ggx_refraction_setup: MicrofacetFresnel::NONE):
    its refraction is exported with transmission_fresnel 0, smooth (the
    material's constant) and rough (per point), where a Glass BSDF's is 1."""
    mat, nt, out = _material("Lens")
    refr = _node(nt, 'ShaderNodeBsdfRefraction', Color=(1.0, 1.0, 1.0, 1.0), IOR=1.6)
    nt.links.new(refr.outputs[0], out.inputs["Surface"])
    info, _ = _convert(mat)
    assert info.transmission_fresnel == 0.0
    from lightcuts_addon.export.materials import MaterialTable
    table = MaterialTable()
    table.infos.append(info)
    assert table.surface_arrays()["mat_transmission_fresnel"].tolist() == [1.0, 0.0]   # (the default surface)
    refr.distribution = 'GGX'
    refr.inputs["Roughness"].default_value = 0.3
    info, _ = _convert(mat)
    assert info.program is not None
    terms = _evaluate(info.program, 2)
    assert np.all(terms.rough_transmission > 0)
    np.testing.assert_array_equal(terms.transmission_fresnel, 0)
    glass_mat, gnt, gout = _material("Window")
    glass = _node(gnt, 'ShaderNodeBsdfGlass', Color=(1.0, 1.0, 1.0, 1.0), IOR=1.6, Roughness=0.0)
    gnt.links.new(glass.outputs[0], gout.inputs["Surface"])
    assert _convert(glass_mat)[0].transmission_fresnel == 1.0


def test_mix_shader_transparent_and_diffuse(addon):
    """Mix(Transparent, Diffuse C, Fac f) = (1-f) Transparent + f Diffuse:
    alpha f, diffuse C (the covered part)."""
    mat, nt, out = _material("Cutout")
    mix = _node(nt, 'ShaderNodeMixShader', Fac=0.25)
    transparent = _node(nt, 'ShaderNodeBsdfTransparent')
    diffuse = _node(nt, 'ShaderNodeBsdfDiffuse', Color=(0.1, 0.5, 0.2, 1.0))
    nt.links.new(transparent.outputs[0], mix.inputs[1])
    nt.links.new(diffuse.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    info, _ = _convert(mat)
    assert info.alpha == pytest.approx(0.25)
    np.testing.assert_allclose(info.diffuse, [0.1, 0.5, 0.2], rtol=1e-5)
    # factor clamped to [0, 1] as in Cycles
    mix.inputs["Fac"].default_value = 1.5
    info, _ = _convert(mat)
    assert info.alpha == pytest.approx(1.0)


def test_mix_and_add_shader_weights(addon):
    """Add(Mix(Diffuse A, Glossy B, 0.4), Emission E x 3)."""
    mat, nt, out = _material("Layered")
    mix = _node(nt, 'ShaderNodeMixShader', Fac=0.4)
    add = nt.nodes.new('ShaderNodeAddShader')
    diffuse = _node(nt, 'ShaderNodeBsdfDiffuse', Color=(0.8, 0.4, 0.2, 1.0))
    glossy = _node(nt, 'ShaderNodeBsdfGlossy', Color=(0.5, 0.5, 0.5, 1.0), Roughness=0.3)
    emission = _node(nt, 'ShaderNodeEmission', Color=(1.0, 0.5, 0.0, 1.0), Strength=3.0)
    nt.links.new(diffuse.outputs[0], mix.inputs[1])
    nt.links.new(glossy.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], add.inputs[0])
    nt.links.new(emission.outputs[0], add.inputs[1])
    nt.links.new(add.outputs[0], out.inputs["Surface"])
    info, warnings = _convert(mat)
    assert warnings == []
    np.testing.assert_allclose(info.diffuse, 0.6 * np.array([0.8, 0.4, 0.2]), rtol=1e-5)
    from lightcuts_core import microfacet as mf
    w = float(mf.multiscatter_weight(np.array([0.3]), np.array([1.0]), np.full((1, 3), 0.5))[0, 0])
    assert 1 < w < 1.05
    np.testing.assert_allclose(info.specular, 0.4 * 0.5 * w, rtol=1e-5)
    alpha = 0.3 ** 2
    assert info.exponent == pytest.approx(2 / alpha ** 2 - 2, rel=1e-4)
    np.testing.assert_allclose(info.emission, [3.0, 1.5, 0.0], rtol=1e-5)


@pytest.mark.parametrize("distribution, multiscatter", [("MULTI_GGX", True), ("GGX", False), ("BECKMANN", False),
                                                      ("ASHIKHMIN_SHIRLEY", False)])
def test_glossy_distribution_lobe(addon, distribution, multiscatter):
    """A Glossy BSDF renders as Cycles' lobe of its distribution:
    Multiscatter GGX with its multiscatter weight, GGX without; Beckmann and
    Ashikhmin-Shirley their own lobes (microfacet.DIST_*), single-scattering
    as Cycles renders them (no energy compensation); none named in a warning."""
    from lightcuts_core import microfacet as mf, node_programs as sn
    mat, nt, out = _material(f"Gloss{distribution}")
    glossy = _node(nt, 'ShaderNodeBsdfGlossy', Color=(0.5, 0.5, 0.5, 1.0), Roughness=0.6)
    glossy.distribution = distribution
    nt.links.new(glossy.outputs[0], out.inputs["Surface"])
    info, warnings = _convert(mat)
    op = next(op for op in info.program.ops if op.kind == "bsdf_glossy")
    assert op.params["multiscatter"] is multiscatter
    # the head-on Fresnel factor of the lobe: its colour, times W > 1 with multiscatter
    if multiscatter:
        assert np.all(info.specular > 0.5 * 1.01)
    else:
        np.testing.assert_allclose(info.specular, 0.5, rtol=1e-6)
    assert not [w for w in warnings if "distribution" in w], warnings
    # the program's lobe carries the distribution
    z = np.array([[0.0, 0.0, 1.0]], np.float32)
    terms = sn.evaluate(info.program, sn.Context(1, z, z, z, z, None, lambda name: None))
    code = {"BECKMANN": mf.DIST_BECKMANN, "ASHIKHMIN_SHIRLEY": mf.DIST_ASHIKHMIN_SHIRLEY}.get(distribution, mf.DIST_GGX)
    assert terms.ggx is not None and terms.ggx[0, 0] == pytest.approx(0.6 ** 4, rel=1e-5)
    assert mf.lobe_distribution(terms.ggx)[0] == code


@pytest.mark.parametrize("distribution, code", [("BECKMANN", 1), ("GGX", 0), ("MULTI_GGX", 0)])
def test_metallic_distribution_lobe(addon, distribution, code):
    """The Metallic BSDF's distribution menu (Beckmann, GGX, Multiscatter
    GGX): Beckmann its own lobe with the F82-tint Fresnel (Cycles 5.0.1
    svm/closure.h: bsdf_microfacet_beckmann_setup then the F82 set-up, no
    energy compensation), not named in a warning."""
    from lightcuts_core import microfacet as mf, node_programs as sn
    mat, nt, out = _material(f"Metal{distribution}")
    node = _node(nt, 'ShaderNodeBsdfMetallic', **{"Base Color": (0.6, 0.5, 0.4, 1.0), "Roughness": 0.4})
    node.distribution = distribution
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    info, warnings = _convert(mat)
    assert not [w for w in warnings if "distribution" in w], warnings
    z = np.array([[0.0, 0.0, 1.0]], np.float32)
    terms = sn.evaluate(info.program, sn.Context(1, z, z, z, z, None, lambda name: None))
    assert mf.lobe_distribution(terms.ggx)[0] == code
    if distribution != "MULTI_GGX":   # F0 = the base colour head-on (A), B = 1 - F0
        np.testing.assert_allclose(terms.ggx[0, 2:5], [0.6, 0.5, 0.4], rtol=1e-5)


@pytest.mark.parametrize("distribution", ["MULTI_GGX", "GGX"])
def test_principled_distribution_lobe(addon, distribution):
    """The Principled BSDF's distribution as Cycles 5.0.1 renders it
    (svm/closure.h, is_multiggx): Multiscatter GGX's lobes carry their
    multiscatter weight, GGX's do not (the metal's head-on Fresnel F0 then
    exactly its base colour)."""
    mat, nt, out = _material(f"Principled{distribution}")
    node = _node(nt, 'ShaderNodeBsdfPrincipled', **{"Base Color": (0.5, 0.5, 0.5, 1.0), "Metallic": 1.0,
                                                    "Roughness": 0.6})
    node.distribution = distribution
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    info, warnings = _convert(mat)
    op = next(op for op in info.program.ops if op.kind == "principled")
    assert op.params.get("multiscatter", True) is (distribution == "MULTI_GGX")
    if distribution == "MULTI_GGX":
        assert np.all(info.specular > 0.5 * 1.01)
    else:
        np.testing.assert_allclose(info.specular, 0.5, rtol=1e-5)
    assert not [w for w in warnings if "distribution" in w], warnings


def test_two_glossy_roughnesses_warn(addon):
    mat, nt, out = _material("TwoLobes")
    mix = _node(nt, 'ShaderNodeMixShader', Fac=0.5)
    a = _node(nt, 'ShaderNodeBsdfGlossy', Roughness=0.1)
    b = _node(nt, 'ShaderNodeBsdfGlossy', Roughness=0.6)
    nt.links.new(a.outputs[0], mix.inputs[1])
    nt.links.new(b.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    _, warnings = _convert(mat)
    assert any("'TwoLobes'" in w and "roughness" in w for w in warnings), warnings


def test_glass_and_refraction_roughnesses_warn(addon):
    """A rough Glass BSDF's reflection merges with the material's glossy
    lobes (node_programs.resolve) and rough Glass / Refraction BSDFs'
    refractions into one transmission lobe of their weighted roughness
    (node_programs.Bundle.trough_*): two roughnesses of either are named in a
    warning; a smooth glass (a delta, no lobe) or the same roughness twice
    is not."""
    cases = (  # (closure a, its roughness, closure b, its roughness, glossy warned, transmission warned)
        ('ShaderNodeBsdfGlass', 0.2, 'ShaderNodeBsdfGlossy', 0.6, True, False),
        ('ShaderNodeBsdfGlass', 0.0, 'ShaderNodeBsdfGlossy', 0.6, False, False),
        ('ShaderNodeBsdfGlass', 0.2, 'ShaderNodeBsdfRefraction', 0.6, False, True),
        ('ShaderNodeBsdfRefraction', 0.3, 'ShaderNodeBsdfRefraction', 0.5, False, True),
        ('ShaderNodeBsdfGlass', 0.3, 'ShaderNodeBsdfGlass', 0.3, False, False),
        ('ShaderNodeBsdfGlass', 0.3, 'ShaderNodeBsdfGlass', 0.7, True, True),
    )
    for i, (kind_a, rough_a, kind_b, rough_b, glossy, transmission) in enumerate(cases):
        mat, nt, out = _material(f"Rough{i}")
        mix = _node(nt, 'ShaderNodeMixShader', Fac=0.5)
        a = _node(nt, kind_a, Roughness=rough_a)
        b = _node(nt, kind_b, Roughness=rough_b)
        nt.links.new(a.outputs[0], mix.inputs[1])
        nt.links.new(b.outputs[0], mix.inputs[2])
        nt.links.new(mix.outputs[0], out.inputs["Surface"])
        _, warnings = _convert(mat)
        named = [w for w in warnings if f"'{mat.name}'" in w]
        assert any("glossy closures of roughness" in w for w in named) is glossy, (cases[i], warnings)
        assert any("glass and refraction closures of roughness" in w and f"{rough_a}" in w and f"{rough_b}" in w
                   for w in named) is transmission, (cases[i], warnings)


def test_two_glossy_distributions_warn(addon):
    """Glossy closures of different distributions in one material become one
    lobe (node_programs.resolve: the distribution of the largest weight),
    named in a warning; the same distribution twice is not."""
    from lightcuts_core import microfacet as mf, node_programs as sn
    for dist_b, named in (("GGX", True), ("BECKMANN", False)):
        mat, nt, out = _material(f"TwoDists{dist_b}")
        mix = _node(nt, 'ShaderNodeMixShader', Fac=0.7)
        a = _node(nt, 'ShaderNodeBsdfGlossy', Roughness=0.4)
        a.distribution = "BECKMANN"
        b = _node(nt, 'ShaderNodeBsdfGlossy', Roughness=0.4)
        b.distribution = dist_b
        nt.links.new(a.outputs[0], mix.inputs[1])
        nt.links.new(b.outputs[0], mix.inputs[2])
        nt.links.new(mix.outputs[0], out.inputs["Surface"])
        info, warnings = _convert(mat)
        assert any(f"'{mat.name}'" in w and "distributions" in w for w in warnings) is named, warnings
        z = np.array([[0.0, 0.0, 1.0]], np.float32)
        terms = sn.evaluate(info.program, sn.Context(1, z, z, z, z, None, lambda name: None))
        # Fac 0.7: 0.7 of the weight is the second closure's
        assert mf.lobe_distribution(terms.ggx)[0] == (mf.DIST_GGX if named else mf.DIST_BECKMANN)

    # a rough Beckmann Glass BSDF's reflection lobe mixed with a GGX glossy
    # one: named; a smooth Beckmann glass (no lobe) is not
    for rough, named in ((0.4, True), (0.0, False)):
        mat, nt, out = _material(f"GlassAndGloss{rough}")
        mix = _node(nt, 'ShaderNodeMixShader', Fac=0.5)
        a = _node(nt, 'ShaderNodeBsdfGlass', Roughness=rough)
        a.distribution = "BECKMANN"
        b = _node(nt, 'ShaderNodeBsdfGlossy', Roughness=0.4)
        nt.links.new(a.outputs[0], mix.inputs[1])
        nt.links.new(b.outputs[0], mix.inputs[2])
        nt.links.new(mix.outputs[0], out.inputs["Surface"])
        _, warnings = _convert(mat)
        assert any(f"'{mat.name}'" in w and "distributions" in w for w in warnings) is named, warnings


@pytest.mark.parametrize("kind", ['ShaderNodeBsdfToon', 'ShaderNodeHoldout', 'ShaderNodeBsdfTranslucent',
                                  'ShaderNodeSubsurfaceScattering', 'ShaderNodeBsdfSheen'])
def test_unsupported_shader_node_is_named(addon, kind):
    mat, nt, out = _material(f"Odd{kind}")
    mix = _node(nt, 'ShaderNodeMixShader', Fac=0.5)
    odd = nt.nodes.new(kind)
    diffuse = _node(nt, 'ShaderNodeBsdfDiffuse', Color=(0.2, 0.2, 0.2, 1.0))
    nt.links.new(odd.outputs[0], mix.inputs[1])
    nt.links.new(diffuse.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    info, warnings = _convert(mat)
    assert any(f"'{mat.name}'" in w and odd.name in w and kind in w for w in warnings), warnings
    np.testing.assert_allclose(info.diffuse, 0.5 * 0.8 + 0.5 * 0.2, rtol=1e-5)  # grey stand-in


def test_scene_export_carries_the_surface_terms(empty_scene):
    """export_scene puts the terms into the Scene (mat_alpha, mat_ior...)."""
    from lightcuts_addon.export.scene import export_scene
    scene = empty_scene
    mat = _principled("Pane", **{"Transmission Weight": 1.0, "IOR": 1.52, "Alpha": 0.5, "Roughness": 0.0})
    bpy.ops.mesh.primitive_plane_add(size=2)
    bpy.context.object.data.materials.append(mat)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location = (0, 0, 5)
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", 'SUN'))
    scene.collection.objects.link(sun)
    result = export_scene(bpy.context.evaluated_depsgraph_get())
    s = result.scene
    idx = list(s.mat_names).index("Pane")
    assert s.mat_alpha[idx] == pytest.approx(0.5)
    assert s.mat_ior[idx] == pytest.approx(1.52)
    np.testing.assert_allclose(s.mat_transmission_reflection[idx], 1.0)
    np.testing.assert_allclose(s.mat_transmission[idx], np.sqrt(0.8), rtol=1e-5)
