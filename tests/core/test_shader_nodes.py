"""Node programs, image textures and per-hit surfaces, built from plain
data (no Blender): texture lookups (bilinear, closest, wrap modes, mip
levels), programs evaluated per point through surface.evaluate_surface,
.npz round trips, and the exact reference against Lightcuts at error 0
with a textured, normal-mapped material."""

import dataclasses
import math

import numpy as np
import pytest

from lightcuts_core import node_programs as sn
from lightcuts_core import testscenes
from lightcuts_core.scene import SceneError, face_normals, load_scene, save_scene
from lightcuts_core.surface import SurfaceHit, evaluate_surface, gradient_table
from lightcuts_core.textures import ImageTexture, build_pyramid, lookup


def checker(n=4):
    px = np.zeros((n, n, 4), np.float32)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    px[..., 0] = 1 - (i + j) % 2   # texel (0, 0) red
    px[..., 1] = (i + j) % 2
    px[..., 3] = 1
    return px


def test_bilinear_and_closest_at_texel_centres_and_between():
    tex = ImageTexture("c", checker(4))
    centre = np.array([[0.5 / 4, 0.5 / 4], [1.5 / 4, 0.5 / 4]])
    np.testing.assert_allclose(lookup(tex, centre, None, "Linear")[:, :2], [[1, 0], [0, 1]], atol=1e-6)
    # half-way between two texel centres: their mean
    between = np.array([[1.0 / 4, 0.5 / 4]])
    np.testing.assert_allclose(lookup(tex, between, None, "Linear")[0, :2], [0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(lookup(tex, between + [[0.01, 0]], None, "Closest")[0, :2], [0, 1], atol=1e-6)


@pytest.mark.parametrize("ext, want", [("REPEAT", [1, 0]), ("EXTEND", [0, 1]), ("CLIP", [0, 0]),
                                       ("MIRROR", [0, 1])])
def test_extension_modes(ext, want):
    tex = ImageTexture("c", checker(4))
    # u just past 1 in the first row: repeat wraps to texel 0 (red), extend
    # keeps texel 3 (green), clip is transparent black, mirror reflects to texel 3
    got = lookup(tex, np.array([[1.0 + 0.5 / 4, 0.5 / 4]]), None, "Closest", ext)
    np.testing.assert_allclose(got[0, :2], want, atol=1e-6)


def test_mip_levels_average_a_minified_texture():
    """A footprint of the whole texture reads the pyramid's top (the mean):
    a far floor does not alias; a magnified one reads level 0 exactly."""
    tex = ImageTexture("c", checker(64))
    assert len(tex.pyramid()) == 7 and tex.levels[-1].shape == (1, 1, 4)
    uv = np.random.default_rng(1).uniform(0, 1, (200, 2))
    far = lookup(tex, uv, np.full(200, 1.0))
    np.testing.assert_allclose(far[:, :2], 0.5, atol=1e-6)
    near = lookup(tex, uv, np.full(200, 1e-4))
    np.testing.assert_allclose(near, lookup(tex, uv, None))
    assert build_pyramid(np.ones((3, 5, 4), np.float32))[-1].shape == (1, 1, 4)


@pytest.mark.parametrize("ext", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
@pytest.mark.parametrize("interpolation", ["Linear", "Closest"])
def test_trilinear_lookup_equals_its_levels_blended(ext, interpolation):
    """The one-gather trilinear lookup (every point at its own level of the
    packed pyramid) gives exactly the two levels' own lookups blended,
    a + (b - a) f, for a non-square texture with odd sizes."""
    from lightcuts_core.textures import _lookup_level
    rng = np.random.default_rng(3)
    tex = ImageTexture("t", rng.random((37, 300, 4)).astype(np.float32))
    uv = rng.uniform(-2, 3, (5000, 2))
    footprint = np.exp(rng.uniform(math.log(1e-4), math.log(4.0), 5000))
    got = lookup(tex, uv, footprint, interpolation, ext)
    levels = build_pyramid(tex.pixels)
    level = np.clip(np.log2(np.maximum(footprint * 300, 1.0)), 0, len(levels) - 1)
    lo = np.floor(level).astype(int)
    frac = (level - lo).astype(np.float32)
    want = np.empty_like(got)
    for i in range(0, 5000, 97):          # a sample of points, one level pair each
        a = _lookup_level(levels[lo[i]], uv[i:i + 1, 0], uv[i:i + 1, 1], interpolation, ext)
        if frac[i] > 0:
            b = _lookup_level(levels[lo[i] + 1], uv[i:i + 1, 0], uv[i:i + 1, 1], interpolation, ext)
            a = a + (b - a) * frac[i]
        want[i] = a[0]
    assert np.array_equal(got[::97], want[::97])
    assert len(np.unique(lo)) >= 6       # the points span many levels


def test_srgb_texture_converts_after_interpolation():
    px = np.zeros((1, 2, 4), np.float32)
    px[0, 1, :3] = 1.0
    tex = ImageTexture("s", px, srgb=True)
    got = lookup(tex, np.array([[0.5, 0.5]]), None, "Linear")[0, 0]
    want = ((0.5 + 0.055) / 1.055) ** 2.4    # the encoded mean 0.5, then to linear
    assert got == pytest.approx(want, rel=1e-5)


def _plane_scene(program: sn.Program | None, textures=(), tangent=True):
    """The mixed-lights room with its floor triangles given a UV map (x, y
    in metres) and a tangent along +x, material 0 driven by ``program``."""
    scene = testscenes.room_with_mixed_lights(width=48, height=36)
    t = scene.n_triangles
    uv = scene.tri_vertices[:, :, :2].copy() * 0.5
    attrs = {"uv:": uv}
    if tangent:
        tan = np.zeros((t, 3, 4), np.float32)
        tan[..., 0] = 1.0
        tan[..., 3] = 1.0
        attrs["tangent:"] = tan
    scene.corner_attributes = attrs
    if program is not None:
        progs = [""] * scene.mat_diffuse.shape[0]
        progs[0] = program.to_json()
        scene.mat_program = tuple(progs)
    scene.textures = list(textures)
    return scene.validate()


def _textured_program(normal_map=False):
    ops = [sn.Op("attribute", 0, [], {"name": "uv:"}),
           sn.Op("tex_image", 1, [0], {"texture": 0, "interpolation": "Linear", "extension": "REPEAT",
                                       "footprint_attr": "uv:"})]
    normal = None
    n = 3
    if normal_map:
        ops.append(sn.Op("tex_image", 3, [0], {"texture": 1, "interpolation": "Linear", "extension": "REPEAT"}))
        ops.append(sn.Op("normal_map", 5, [[1.0], 3], {"tangent": "tangent:"}))
        normal = 5
        n = 6
    ops.append(sn.Op("bsdf_diffuse", n, [1, normal]))
    return sn.Program(ops, n + 1, n, ["uv:", "tangent:"], [0, 1] if normal_map else [0])


def _ridges(n=32):
    u = (np.arange(n) + 0.5) / n
    slope = 0.6 * np.cos(2 * math.pi * 3 * u)
    nrm = np.stack([-slope, np.zeros(n), np.ones(n)], 1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    px = np.ones((n, n, 4), np.float32)
    px[..., :3] = 0.5 + 0.5 * nrm[None]
    return px


def test_program_evaluated_per_hit_point():
    scene = _plane_scene(_textured_program(), [ImageTexture("c", checker(4))])
    tri = np.flatnonzero(scene.tri_material == 0)[:1].repeat(2)
    u = np.array([0.2, 0.6], np.float32)
    v = np.array([0.3, 0.1], np.float32)
    p = scene.tri_vertices[tri]
    pos = (1 - u - v)[:, None] * p[:, 0] + u[:, None] * p[:, 1] + v[:, None] * p[:, 2]
    n = np.tile([[0, 0, 1.0]], (2, 1)).astype(np.float32)
    hit = SurfaceHit(tri, u, v, pos.astype(np.float32), -n, n, n)
    sample = evaluate_surface(scene, hit)
    uv = scene.corner_attributes["uv:"][tri]
    want_uv = (1 - u - v)[:, None] * uv[:, 0] + u[:, None] * uv[:, 1] + v[:, None] * uv[:, 2]
    want = lookup(scene.textures[0], want_uv, None)[:, :3]
    np.testing.assert_allclose(sample.diffuse, want, atol=1e-5)
    # other materials keep their constants
    other = np.flatnonzero(scene.tri_material != 0)[:1]
    hit2 = SurfaceHit(other, np.zeros(1, np.float32), np.zeros(1, np.float32), pos[:1], -n[:1], n[:1], n[:1])
    np.testing.assert_allclose(evaluate_surface(scene, hit2).diffuse,
                               scene.mat_diffuse[scene.tri_material[other]])


def test_gradient_table_is_the_attributes_gradient_along_each_triangle():
    """gradient_table (T,C,3): g . e1 = da1, g . e2 = da2 and g . n = 0 on
    every triangle (random ones, an attribute of 2 channels), checked in
    float64 against the corners; rebuilt when the attribute is replaced."""
    scene = _plane_scene(_textured_program(), [ImageTexture("c", checker(4))])
    rng = np.random.default_rng(3)
    t = scene.tri_vertices.shape[0]
    scene.tri_vertices = rng.uniform(-2, 2, (t, 3, 3)).astype(np.float32)
    scene.corner_attributes = {"uv:": rng.uniform(-3, 3, (t, 3, 2)).astype(np.float32)}
    g = gradient_table(scene, "uv:")
    assert g.shape == (t, 2, 3) and g.dtype == np.float32
    g = g.astype(np.float64)
    p = scene.tri_vertices.astype(np.float64)
    a = scene.corner_attributes["uv:"].astype(np.float64)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    n = np.cross(e1, e2)
    np.testing.assert_allclose(np.einsum("tcj,tj->tc", g, e1), a[:, 1] - a[:, 0], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(np.einsum("tcj,tj->tc", g, e2), a[:, 2] - a[:, 0], rtol=1e-4, atol=1e-4)
    scale = np.linalg.norm(g, axis=2) * np.linalg.norm(n, axis=1)[:, None]
    assert np.all(np.abs(np.einsum("tcj,tj->tc", g, n)) <= 1e-4 * scale + 1e-12)
    assert gradient_table(scene, "no such attribute") is None
    scene.corner_attributes = {"uv:": 2 * scene.corner_attributes["uv:"]}
    np.testing.assert_allclose(gradient_table(scene, "uv:"), 2 * g, rtol=1e-5, atol=1e-5)


def test_programs_textures_attributes_round_trip(tmp_path):
    scene = _plane_scene(_textured_program(True), [ImageTexture("c", checker(4)),
                                                    ImageTexture("n", _ridges(), srgb=True)])
    save_scene(tmp_path / "t.npz", scene)
    back = load_scene(tmp_path / "t.npz")
    assert back.mat_program == scene.mat_program
    assert [t.name for t in back.textures] == ["c", "n"] and back.textures[1].srgb
    np.testing.assert_array_equal(back.textures[0].pixels, scene.textures[0].pixels)
    for k, v in scene.corner_attributes.items():
        np.testing.assert_array_equal(back.corner_attributes[k], v)


def test_bad_programs_are_scene_errors():
    scene = _plane_scene(None)
    scene.mat_program = ("{not json",) + ("",) * (scene.mat_diffuse.shape[0] - 1)
    with pytest.raises(SceneError, match="mat_program"):
        scene.validate()
    prog = _textured_program()
    scene.mat_program = (prog.to_json(),) + ("",) * (scene.mat_diffuse.shape[0] - 1)
    scene.textures = []
    with pytest.raises(SceneError, match="texture 0"):
        scene.validate()
    with pytest.raises(ValueError, match="unknown operation"):
        sn.Program([sn.Op("warp_drive", 0, [])], 1, 0).check()


def test_closure_weights_mix_per_point():
    """Mix Shader with a per-point factor: (1 - f) A + f B point by point."""
    ops = [sn.Op("attribute", 0, [], {"name": "uv:"}),
           sn.Op("separate", 1, [0]),
           sn.Op("bsdf_diffuse", 4, [[0.8, 0.2, 0.2], None]),
           sn.Op("transparent", 5, [[1.0, 1.0, 1.0]]),
           sn.Op("mix_shader", 6, [1, 5, 4])]
    prog = sn.Program(ops, 7, 6, ["uv:"], [])
    f = np.array([0.0, 0.25, 1.0], np.float32)
    uv = np.stack([f, np.zeros(3, np.float32)], 1)
    z = np.tile(np.array([[0, 0, 1.0]], np.float32), (3, 1))
    terms = sn.evaluate(prog, sn.Context(3, z, z, z, z, None, lambda name: uv))
    # (1 - f) Transparent + f Diffuse: coverage f
    np.testing.assert_allclose(terms.alpha, f, atol=1e-6)
    np.testing.assert_allclose(terms.diffuse[1:], [[0.8, 0.2, 0.2]] * 2, atol=1e-6)  # the covered part


@pytest.mark.parametrize("block", [False, True])
def test_error_zero_equals_reference_with_textures_and_normal_maps(block, exact_and_reference):
    scene = _plane_scene(_textured_program(True), [ImageTexture("c", checker(8)),
                                                    ImageTexture("n", _ridges())])
    exact, ref = exact_and_reference(scene, block)
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    # the floor is textured (not one colour) and its normals mapped
    floor = scene.tri_material == 0
    assert floor.any()
    assert ref.radiance.std() > 0


@pytest.mark.parametrize("roughness", [0.0, 0.3, 0.5, 0.8, 0.9, 1.0])
def test_principled_terms_finite_at_every_roughness(roughness):
    """The dielectric layer's albedo and the Phong normalisation stay finite
    and in [0, 1] for rough lobes too (exponents below 4 integrate over the
    whole sphere: a negative cosine must not be raised to a power)."""
    ops = [sn.Op("principled", 0, [[0.8, 0.8, 0.8], [0.0], [roughness], [1.5], [1.0], None, [0.5],
                                   [1.0, 1.0, 1.0], [0.0], [0.0, 0.0, 0.0], [0.0]])]
    prog = sn.Program(ops, 1, 0)
    mu = np.linspace(0.0, 1.0, 7).astype(np.float32)
    n = np.tile(np.array([[0, 0, 1.0]], np.float32), (7, 1))
    inc = np.stack([np.sqrt(1 - mu ** 2), np.zeros(7), mu], 1).astype(np.float32)
    terms = sn.evaluate(prog, sn.Context(7, n, n, n, inc, None, lambda name: None))
    for arr in (terms.diffuse, terms.specular, terms.exponent):
        assert np.all(np.isfinite(arr))
    assert np.all((terms.diffuse >= 0) & (terms.diffuse <= 0.8 + 1e-6))
    # a GGX lobe: rho_s is its Fresnel factor's bound (1 for a dielectric,
    # times the multiscatter weight >= 1)
    assert terms.ggx is not None and np.all(np.isfinite(terms.ggx))
    assert np.all(terms.ggx[:, 0] > 0)
    assert np.all((terms.specular >= 1 - 1e-6) & (terms.specular <= 1.6))


@pytest.mark.parametrize("metallic", [0.0, 0.5])
def test_principled_after_a_diffuse_bounce_has_no_specular_layer(metallic):
    """Reflective Caustics off, as the engine renders: at a point reached by
    a diffuse-scattered ray (a VPL's particle hit, a compensation point)
    Cycles sets up neither the metal nor the dielectric specular closure
    (svm/closure.h, reflective_caustics), so the diffuse base is (1 - m)
    Base Color, not attenuated by the layer's albedo; at a camera hit it is
    (the direct light's convention, unchanged)."""
    from lightcuts_core.path_state import PathState
    ops = [sn.Op("principled", 0, [[0.8, 0.6, 0.4], [metallic], [0.4], [1.5], [1.0], None, [0.5],
                                   [1.0, 1.0, 1.0], [0.0], [0.0, 0.0, 0.0], [0.0]])]
    prog = sn.Program(ops, 1, 0)
    mu = np.linspace(0.05, 1.0, 7).astype(np.float32)
    n = np.tile(np.array([[0, 0, 1.0]], np.float32), (7, 1))
    inc = np.stack([np.sqrt(1 - mu ** 2), np.zeros(7), mu], 1).astype(np.float32)
    camera = sn.evaluate(prog, sn.Context(7, n, n, n, inc, None, lambda name: None))
    bounce = sn.evaluate(prog, sn.Context(7, n, n, n, inc, None, lambda name: None,
                                          path=PathState.diffuse_bounce(7)))
    base = (1 - metallic) * np.array([0.8, 0.6, 0.4])
    np.testing.assert_allclose(bounce.diffuse, np.tile(base, (7, 1)), rtol=1e-6)
    # from the camera the layer takes its albedo, more at grazing views
    assert np.all(camera.diffuse < bounce.diffuse - 1e-3)
    assert camera.diffuse[0, 0] < camera.diffuse[-1, 0]


def test_materials_alike_are_evaluated_in_one_batch(monkeypatch):
    """Programs that differ only in their constants (surface._batches: the
    same closures wired alike, no per-point input) are evaluated together,
    each point with its material's constants: the terms equal those of one
    evaluation per material, bit for bit; a textured program is not batched."""
    import lightcuts_core.surface as surface
    scene = _plane_scene(None, [ImageTexture("c", checker(4))])
    m = scene.mat_diffuse.shape[0]
    assert m >= 4
    rng = np.random.default_rng(4)

    def principled(i):
        args = [rng.uniform(0, 1, 3).tolist(), [float(i % 2)], [float(rng.uniform(0.05, 1))], [1.45],
                [float(rng.uniform(0.3, 1))], None, [0.5], [1.0, 1.0, 1.0], [0.0], [0.0, 0.0, 0.0], [0.0]]
        return sn.Op("principled", 0, args)

    progs = []
    for i in range(m):
        if i == 0:
            progs.append(_textured_program().to_json())
        elif i % 2:
            progs.append(sn.Program([principled(i)], 1, 0).to_json())
        else:   # a mix of a principled and a glossy closure
            ops = [principled(i), sn.Op("bsdf_glossy", 1, [rng.uniform(0, 1, 3).tolist(), [0.3], None]),
                   sn.Op("mix_shader", 2, [[float(rng.uniform(0, 1))], 0, 1])]
            progs.append(sn.Program(ops, 3, 2).to_json())
    scene = dataclasses.replace(scene, mat_program=tuple(progs)).validate()
    batch_of, batches = surface._batches(scene)
    assert batch_of[0] == -1 and len(batches) == 2 and np.all(batch_of[1:] >= 0)
    tri = np.repeat(np.arange(scene.n_triangles), 3)
    n = tri.size
    u, v = rng.uniform(0, 0.5, n).astype(np.float32), rng.uniform(0, 0.5, n).astype(np.float32)
    p = scene.tri_vertices[tri]
    pos = ((1 - u - v)[:, None] * p[:, 0] + u[:, None] * p[:, 1] + v[:, None] * p[:, 2]).astype(np.float32)
    nrm = np.repeat(face_normals(scene.tri_vertices), 3, axis=0)
    d = rng.normal(size=(n, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hit = SurfaceHit(tri, u, v, pos, d, nrm, nrm, np.full(n, 1e-3, np.float32))
    got = evaluate_surface(scene, hit)
    monkeypatch.setattr(surface, "_batches", lambda sc: (np.full(m, -1), []))
    want = evaluate_surface(dataclasses.replace(scene).validate(), hit)
    for name in ("diffuse", "specular", "exponent", "normal", "alpha", "emission", "mirror", "ggx"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
