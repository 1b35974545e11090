"""Specular paths (lightcuts_core/specular.py): mirrors, glass, alpha,
emitters seen, transparent shadows; Lightcuts at error 0 against the exact
reference, and the exact reference against closed forms."""

import dataclasses
import math

import numpy as np
import pytest

from lightcuts_core.camera import look_at
from lightcuts_core.render import RenderSettings, Renderer
from lightcuts_core.scene import Scene, face_normals
from lightcuts_core.specular import fresnel_dielectric
from lightcuts_core.surface import MIRROR_EXPONENT

W, H = 48, 36


def quad(center, u, v):
    """Two triangles of the parallelogram center +- u +- v (normal u x v)."""
    c, u, v = (np.asarray(a, np.float64) for a in (center, u, v))
    p = [c - u - v, c + u - v, c + u + v, c - u + v]
    return np.array([[p[0], p[1], p[2]], [p[0], p[2], p[3]]], np.float32)


def make_scene(quads, materials, camera, **lights):
    """quads: list of (triangles (2,3,3), material index); materials: list of
    dicts with diffuse, specular, exponent, alpha, emission, transmission,
    transmission_reflection (default: transmission), ior."""
    tris = np.concatenate([q for q, _ in quads])
    mat = np.concatenate([np.full(q.shape[0], m, np.int32) for q, m in quads])
    fn = face_normals(tris)

    def col(key, default, shape3=True):
        return np.float32([np.broadcast_to(np.float32(m.get(key, default)), (3,) if shape3 else ())
                           for m in materials])

    base = dict(omni_position=np.zeros((0, 3), np.float32), omni_intensity=np.zeros((0, 3), np.float32),
                omni_spot_axis=np.zeros((0, 3), np.float32), omni_spot_cos_half=np.zeros(0, np.float32),
                omni_spot_blend=np.zeros(0, np.float32),
                oriented_position=np.zeros((0, 3), np.float32), oriented_normal=np.zeros((0, 3), np.float32),
                oriented_intensity=np.zeros((0, 3), np.float32),
                directional_direction=np.zeros((0, 3), np.float32),
                directional_irradiance=np.zeros((0, 3), np.float32))
    base.update(lights)
    return Scene(
        tri_vertices=tris, tri_normals=np.repeat(fn[:, None, :], 3, axis=1), tri_material=mat,
        mat_diffuse=col("diffuse", 0.0), mat_specular=col("specular", 0.0),
        mat_exponent=col("exponent", 0.0, False), mat_alpha=col("alpha", 1.0, False),
        mat_emission=col("emission", 0.0), mat_transmission=col("transmission", 0.0),
        # (a Glass BSDF: its colour weights the reflection as the refraction)
        mat_transmission_reflection=np.float32([np.broadcast_to(np.float32(m.get(
            "transmission_reflection", m.get("transmission", 0.0))), (3,)) for m in materials]),
        mat_ior=col("ior", 1.5, False), mat_names=tuple(f"m{i}" for i in range(len(materials))),
        camera_to_world=camera, camera_type="PERSP", camera_fov=math.radians(50.0),
        width=W, height=H, clip_start=0.01, clip_end=100.0, **base).validate()


def render(scene, reference=True, **kw):
    renderer = Renderer(scene, threads=1)
    try:
        return renderer.render(RenderSettings(reference=reference, processes=False, threads=1, **kw))
    finally:
        renderer.close()


def omni(pos, power):
    return dict(omni_position=np.float32([pos]), omni_intensity=np.float32([[power] * 3]),
                omni_spot_axis=np.float32([[0, 0, -1]]), omni_spot_cos_half=np.float32([-2.0]),
                omni_spot_blend=np.float32([0.0]))


def sun(direction, irradiance):
    d = np.asarray(direction, np.float64)
    return dict(directional_direction=np.float32([d / np.linalg.norm(d)]),
                directional_irradiance=np.float32([[irradiance] * 3]))


# A room's content on the side x > 0: a floor, a back wall and a box-like
# block, lit by two point lights and a sun.
def _content():
    return [
        (quad((3, 0, 0), (3, 0, 0), (0, 3, 0)), 0),            # floor z = 0, x in [0, 6]
        (quad((6, 0, 1.5), (0, 3, 0), (0, 0, 1.5)), 1),        # wall x = 6 (normal -x after facing)
        (quad((3, 0.5, 0.8), (0.4, 0, 0), (0, 0, 0.8)), 2),    # a card y = 0.5
    ]


CONTENT_MATS = [dict(diffuse=0.6), dict(diffuse=(0.3, 0.5, 0.7), specular=0.3, exponent=40),
                dict(diffuse=(0.7, 0.3, 0.2))]
CONTENT_LIGHTS = dict(omni_position=np.float32([[2.0, -1.5, 2.5], [4.5, 2.0, 2.0]]),
                      omni_intensity=np.float32([[3, 3, 3], [1, 2, 3]]),
                      omni_spot_axis=np.float32([[0, 0, -1]] * 2), omni_spot_cos_half=np.float32([-2.0] * 2),
                      omni_spot_blend=np.float32([0.0] * 2), **sun((0.3, -0.5, 1.0), 0.5))


def test_mirror_shows_the_scene_as_a_reflected_camera_sees_it():
    """A perfect mirror (mirror weight 0.8 from a Phong lobe sharp enough to
    be one) at x = 0 seen from x > 0 shows 0.8 x what a camera mirrored to
    x < 0 sees of the scene without the mirror."""
    eye, target = np.array([1.0, 0.0, 1.5]), np.array([0.0, 0.3, 1.3])
    mirror_mat = dict(specular=0.8, exponent=MIRROR_EXPONENT * 2)
    big_mirror = (quad((0, 0, 1.5), (0, 6, 0), (0, 0, 3)), 3)
    with_mirror = make_scene(_content() + [big_mirror], CONTENT_MATS + [mirror_mat], look_at(eye, target),
                             **CONTENT_LIGHTS)
    flip = np.diag([-1.0, 1, 1, 1])
    mirrored_camera = flip @ look_at(eye, target)
    without = make_scene(_content(), CONTENT_MATS, mirrored_camera, **CONTENT_LIGHTS)
    a = render(with_mirror)
    b = render(without)
    assert a.stats.secondary_points > 0.6 * W * H
    seen = (b.alpha > 0) & (a.alpha > 0)
    assert seen.sum() > 0.6 * W * H
    # (silhouette pixels may differ: the reflected ray starts off the mirror)
    close = np.isclose(a.radiance[seen], 0.8 * b.radiance[seen], rtol=1e-3, atol=1e-6).all(-1)
    assert close.mean() > 0.99, close.mean()
    assert np.median(np.abs(a.radiance[seen] / np.maximum(0.8 * b.radiance[seen], 1e-9) - 1)) < 1e-4


def test_fresnel_dielectric_closed_forms():
    assert fresnel_dielectric(np.array([1.0]), np.array([1.5]))[0] == pytest.approx(0.04, rel=1e-9)
    assert fresnel_dielectric(np.array([0.3]), np.array([1.0]))[0] == pytest.approx(0.0, abs=1e-12)
    # total internal reflection leaving glass beyond the critical angle
    assert fresnel_dielectric(np.array([0.2]), np.array([1 / 1.5]))[0] == 1.0
    # symmetric: the same F entering at theta_i as leaving at theta_t
    ci = np.cos(0.6)
    ct = math.sqrt(1 - math.sin(0.6) ** 2 / 1.5 ** 2)
    assert fresnel_dielectric(np.array([ci]), np.array([1.5]))[0] == pytest.approx(
        fresnel_dielectric(np.array([ct]), np.array([1 / 1.5]))[0], rel=1e-9)


def _pane_scene(ior, alpha=1.0, transmission=1.0, pane_diffuse=0.0):
    """A closed glass slab 0.1 thick in front of a sunlit wall."""
    wall = (quad((0, 4, 1), (3, 0, 0), (0, 0, 3)), 0)
    faces = [
        (quad((0, 1.0, 1), (1, 0, 0), (0, 0, 1)), 1), (quad((0, 1.1, 1), (0, 0, 1), (1, 0, 0)), 1),
    ]
    # the slab's four sides (normals outwards)
    faces += [(quad((1, 1.05, 1), (0, 0, 1), (0, 0.05, 0)), 1), (quad((-1, 1.05, 1), (0, 0.05, 0), (0, 0, 1)), 1),
              (quad((0, 1.05, 2), (1, 0, 0), (0, 0.05, 0)), 1), (quad((0, 1.05, 0), (0, 0.05, 0), (1, 0, 0)), 1)]
    mats = [dict(diffuse=0.5), dict(diffuse=pane_diffuse, transmission=transmission, ior=ior, alpha=alpha)]
    return make_scene([wall] + faces, mats, look_at((0.3, -2.0, 1.1), (0.0, 4.0, 1.0)),
                      **sun((1.5, -1, 0), 2.0))   # (glass casts a shadow: off to the side)


def test_glass_pane_transmits_one_minus_fresnel_twice():
    """Through a parallel slab with no reflections (glossy bounces 0, a black
    world), a uniformly lit wall is seen times (1 - F)^2, F at the angle of
    each pixel's ray; the faces are oriented so the ray enters and leaves."""
    scene = _pane_scene(1.5)
    res = render(scene, glossy_bounces=0)
    wall = render(_pane_scene(1.5, transmission=0.0, alpha=0.0), glossy_bounces=0)  # the pane removed
    # every pixel sees the wall, lit evenly: L = 0.5 / pi * 2 cos
    lw = 0.5 / math.pi * 2 / math.sqrt(1 + 1.5 ** 2)
    lit = wall.radiance[..., 0] > 0
    assert lit.mean() > 0.9
    np.testing.assert_allclose(wall.radiance[lit], lw, rtol=1e-4)
    from lightcuts_core.camera import generate_rays
    ys, xs = np.divmod(np.arange(W * H), W)
    _, d = generate_rays(scene, xs + 0.5, ys + 0.5)
    cos_i = np.abs(d[:, 1]).astype(np.float64)   # the pane's normal is y
    f = fresnel_dielectric(cos_i, np.full(cos_i.shape, 1.5)).reshape(H, W)
    # pixels whose ray crosses the pane's front and back faces
    t_front = (1.0 - (-2.0)) / d[:, 1]
    hit = d * t_front[:, None] + np.array([0.3, -2.0, 1.1])
    through = ((np.abs(hit[:, 0]) < 0.9) & (np.abs(hit[:, 2] - 1) < 0.9)).reshape(H, W) & lit
    assert through.sum() > 200
    np.testing.assert_allclose(res.radiance[through], (lw * (1 - f) ** 2)[through][:, None] * np.ones(3),
                               rtol=1e-4)
    # with reflections (and the internal bounces) light can only be added:
    # the front face reflects 4%+ of the black world, inside reflections add
    more = render(scene)
    assert np.all(more.radiance[through] >= res.radiance[through] * (1 - 1e-5))
    # ior 1 and clear: the glass is not there
    clear = render(_pane_scene(1.0))
    np.testing.assert_allclose(clear.radiance[through], lw, rtol=1e-4)


def _card_scene(alpha, camera, **light):
    wall = (quad((0, 3, 1), (3, 0, 0), (0, 0, 3)), 0)
    card = (quad((0.5, 1.5, 1), (0.5, 0, 0), (0, 0, 0.5)), 1)
    return make_scene([wall, card], [dict(diffuse=0.5), dict(diffuse=(0.8, 0.2, 0.1), alpha=alpha)],
                      camera, **light)


def test_alpha_card_lets_the_wall_through():
    """A card of alpha 0.3 lit only from behind (its seen side is dark)
    shows 0.7 of the wall behind it; alpha stays 1 (the wall covers)."""
    cam = look_at((0.0, -3.0, 1.0), (0.0, 3.0, 1.0))
    light = omni((0.5, 2.4, 1.0), 2.0)
    half, solid, gone = (render(_card_scene(a, cam, **light)) for a in (0.3, 1.0, 0.0))
    card = (solid.radiance.max(-1) < 1e-7) & (gone.radiance.max(-1) > 1e-4)
    assert card.sum() > 50
    np.testing.assert_allclose(half.radiance[card], 0.7 * gone.radiance[card], rtol=1e-4)
    np.testing.assert_allclose(half.radiance[~card], gone.radiance[~card], rtol=1e-4, atol=1e-8)
    assert np.all(half.alpha == 1)


def test_alpha_card_casts_a_transparent_shadow():
    """Under a sun the card's shadow on the wall lets 1 - alpha through (Cycles'
    transparent shadows); seen from the side, past the card."""
    cam = look_at((3.0, -3.0, 1.0), (0.0, 3.0, 1.0))
    light = sun((0.0, -1.0, 0.0), 1.0)
    half, solid, gone = (render(_card_scene(a, cam, **light)) for a in (0.3, 1.0, 0.0))
    shadow = (solid.radiance.max(-1) < 1e-7) & (gone.radiance.max(-1) > 1e-4)
    assert shadow.sum() > 20
    np.testing.assert_allclose(half.radiance[shadow], 0.7 * gone.radiance[shadow], rtol=1e-4)
    lc = render(_card_scene(0.3, cam, **light), reference=False, error=0.0, visibility_grid=False)
    np.testing.assert_allclose(lc.radiance, half.radiance, rtol=2e-5, atol=1e-8)


def _principled_json(alpha, attributes=()):
    from lightcuts_core import node_programs as sn
    args = [[0.8, 0.2, 0.1], [0.0], [0.5], [1.5], [float(alpha)], None, [0.5], [1.0, 1.0, 1.0],
            [0.0], [0.0, 0.0, 0.0], [0.0]]
    return sn.Program([sn.Op("principled", 0, args)], 1, 0, list(attributes)).to_json()


@pytest.mark.parametrize("card", ["constant", "program", "per_point"])
def test_shadow_rays_skip_the_material_of_opaque_blockers(card, monkeypatch):
    """Blockers whose material lets the same through everywhere
    (surface.uniform_shadow: constants and node programs that read no
    per-point input) are not evaluated; the shadows equal those found by
    evaluating every blocker's material, bit for bit."""
    import lightcuts_core.surface as surface
    cam = look_at((3.0, -3.0, 1.0), (0.0, 3.0, 1.0))
    scene = _card_scene(0.3, cam, **sun((0.0, -1.0, 0.0), 1.0))
    if card != "constant":
        scene = dataclasses.replace(scene, mat_program=(
            _principled_json(1.0), _principled_json(0.3, ["uv:"] if card == "per_point" else ()))).validate()
    want = {"constant": [0.0, 0.7], "program": [0.0, 0.7], "per_point": [0.0, np.nan]}[card]
    np.testing.assert_allclose(surface.uniform_shadow(scene), want, rtol=1e-6)
    fast = render(scene, reference=False, error=0.0, visibility_grid=False)
    monkeypatch.setattr(surface, "uniform_shadow", lambda sc: np.full(len(sc.mat_alpha), np.nan, np.float32))
    slow = render(scene, reference=False, error=0.0, visibility_grid=False)
    np.testing.assert_array_equal(fast.radiance, slow.radiance)
    shadow = fast.radiance.max(-1) > 0
    assert shadow.any() and not shadow.all()


def test_emitter_seen_directly_and_in_a_mirror_and_the_emission_pass():
    screen = (quad((0, 2, 1), (0.5, 0, 0), (0, 0, 0.4)), 0)
    mirror = (quad((0, -0.5, 1), (2, 0, 0), (0, 0, 2)), 1)     # behind the camera's near plane side
    cam = look_at((0.0, 0.0, 1.0), (0.0, 2.0, 1.0))
    mats = [dict(emission=(2.0, 1.0, 0.5)), dict(specular=0.9, exponent=1e4)]
    far = omni((0, 50, 50), 1e-9)   # (a scene needs a light)
    res = render(make_scene([screen, mirror], mats, cam, **far))
    seen = res.alpha > 0
    assert seen.sum() > 20
    np.testing.assert_allclose(res.radiance[seen], np.broadcast_to([2.0, 1.0, 0.5], (seen.sum(), 3)), rtol=1e-6)
    np.testing.assert_allclose(res.emission, res.radiance, rtol=1e-6)
    np.testing.assert_allclose(res.direct[seen], 0, atol=1e-6)
    # turned round, the camera sees the screen in the mirror: 0.9 of it
    back = look_at((0.0, 0.0, 1.0), (0.0, -2.0, 1.0))
    res2 = render(make_scene([screen, mirror], mats, back, **far))
    in_mirror = res2.radiance.max(-1) > 0
    assert in_mirror.sum() > 20
    np.testing.assert_allclose(res2.radiance[in_mirror],
                               np.broadcast_to(0.9 * np.float32([2.0, 1.0, 0.5]), (in_mirror.sum(), 3)), rtol=1e-5)


def test_glossy_bounce_limit_zero_still_shows_emitters_but_shades_nothing():
    """Cycles' 'terminate after transparent': a ray beyond the glossy limit
    gathers emission and background, not light at shading points."""
    eye, target = np.array([1.0, 0.0, 1.5]), np.array([0.0, 0.3, 1.3])   # (the mirror fills the view)
    big_mirror = (quad((0, 0, 1.5), (0, 6, 0), (0, 0, 3)), 3)
    scene = make_scene(_content() + [big_mirror], CONTENT_MATS + [dict(specular=0.8, exponent=1e4)],
                       look_at(eye, target), **CONTENT_LIGHTS)
    scene.world_color = np.float32([0.1, 0.2, 0.3])
    res = render(scene, glossy_bounces=0)
    assert res.stats.secondary_points == 0
    assert np.all(res.alpha == 1)
    # every pixel shows either 0.8 of the world or unshaded (black) content
    vals = res.radiance.reshape(-1, 3)
    sky = np.isclose(vals, 0.8 * scene.world_color, rtol=1e-5).all(1)
    black = np.abs(vals).max(1) < 1e-7
    assert (sky | black).all() and sky.sum() > 50 and black.sum() > 50
    assert render(scene, glossy_bounces=1).radiance.max() > 0.3   # (the content shaded)


def _mixed_scene():
    """Everything at once: content, a mirror, a glass slab, an alpha card, an
    emitter, a world colour."""
    mats = CONTENT_MATS + [dict(specular=0.8, exponent=1e4), dict(transmission=(0.9, 1.0, 0.9), ior=1.45),
                           dict(diffuse=0.7, alpha=0.4), dict(emission=3.0, diffuse=0.2)]
    quads = _content() + [
        (quad((0, 0, 1.5), (0, 6, 0), (0, 0, 3)), 3),
        (quad((2.0, -1.0, 1), (0.6, 0, 0), (0, 0, 0.6)), 4), (quad((2.0, -0.95, 1), (0, 0, 0.6), (0.6, 0, 0)), 4),
        (quad((3.5, -1.5, 0.8), (0, 0.4, 0.0), (0, 0, 0.5)), 5),
        (quad((1.0, 2.5, 1.8), (0.5, 0, 0), (0, 0, 0.3)), 6),
    ]
    lights = dict(CONTENT_LIGHTS)
    lights.update(oriented_position=np.float32([[1.0, 2.45, 1.8], [2.0, 0.0, 2.9]]),
                  oriented_normal=np.float32([[0, -1, 0], [0, 0, -1]]),
                  oriented_intensity=np.float32([[0.5, 0.5, 0.5], [2, 2, 2]]))
    scene = make_scene(quads, mats, look_at((5.0, -3.5, 1.6), (0.0, 0.5, 1.0)), **lights)
    scene.world_color = np.float32([0.05, 0.08, 0.1])
    return scene


@pytest.mark.parametrize("block_cuts", [True, False])
def test_lightcuts_at_error_zero_equals_the_reference_with_specular_paths(block_cuts):
    scene = _mixed_scene()
    ref = render(scene, reference=True)
    lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, block_cuts=block_cuts,
                visibility_grid=False)
    assert ref.stats.secondary_points > 100
    assert (ref.emission.max(-1) > 0).sum() > 10
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(lc.emission, ref.emission)
    np.testing.assert_allclose(lc.alpha, ref.alpha)
    np.testing.assert_allclose(lc.direct + lc.emission, lc.radiance, rtol=1e-5, atol=1e-7)


def test_passes_sum_over_every_point_of_a_pixel():
    """Cut Size and Shadow Rays of a pixel behind an alpha card add the card's
    point and the wall's point; the visibility grid serves a scene with
    alpha (no warning: only opaque surfaces block its rays)."""
    scene = _mixed_scene()
    lc = render(scene, reference=False, error=0.02)
    ref = render(scene, reference=True)
    assert not any("visibility grid" in w.lower() for w in lc.warnings), lc.warnings
    # the exact reference's cut size is the number of lights per point
    n_lights = scene.n_lights
    counts = np.round(ref.cut_size / n_lights)
    assert counts.max() >= 2
    assert lc.cut_size[counts >= 2].mean() > lc.cut_size[counts == 1].mean()
    # Lightcuts' error stays near its bound on the specular pixels too
    y = lambda a: a @ np.float32([0.2126, 0.7152, 0.0722])  # noqa: E731
    m = y(ref.radiance) > 1e-3
    rel = np.abs(y(lc.radiance) - y(ref.radiance))[m] / y(ref.radiance)[m]
    assert np.mean(rel) < 0.02


def test_far_clipping_is_a_plane_as_in_cycles():
    """A wall at distance 5 facing the camera, clip_end 5.2: Cycles clips at
    the plane z = 5.2 along the view axis, so the whole wall stays (a sphere
    of radius 5.2 would cut its corners off at the field of view's edges)."""
    wall = (quad((0, 5, 0), (4, 0, 0), (0, 0, 4)), 0)
    scene = make_scene([wall], [dict(diffuse=0.5)], look_at((0, 0, 0), (0, 1, 0)), **sun((0, -1, 0), 1.0))
    scene.clip_end = 5.2
    res = render(scene)
    assert np.all(res.alpha == 1)
    scene.clip_end = 4.9
    assert np.all(render(scene).alpha == 0)


def test_area_light_shape_seen_in_a_mirror_not_by_the_camera():
    """Cycles 5.0.1 (measured): an area light is invisible to camera rays by
    default and shows its radiance in a mirror; lights are no occluders.
    A disk light facing the camera, a mirror behind the camera."""
    from lightcuts_core.scene import AREA_CAMERA, AREA_GLOSSY
    floor = (quad((0, 0, -1), (5, 0, 0), (0, 5, 0)), 0)
    mirror = (quad((0, -1.0, 0), (3, 0, 0), (0, 0, 3)), 1)     # y = -1, facing +y after flipping
    mats = [dict(diffuse=0.5), dict(specular=0.9, exponent=1e4)]
    disk = dict(area_center=np.float32([[0, 2, 0]]), area_u=np.float32([[0.4, 0, 0]]),
                area_v=np.float32([[0, 0, 0.4]]), area_normal=np.float32([[0, -1, 0]]),
                area_radiance=np.float32([[5, 4, 3]]), area_disk=np.int32([1]),
                area_visibility=np.int32([AREA_GLOSSY]))
    lights = dict(oriented_position=np.float32([[0, 1.99, 0]]), oriented_normal=np.float32([[0, -1, 0]]),
                  oriented_intensity=np.float32([[1, 1, 1]]))
    cam_front = look_at((0, 0.5, 0), (0, 2, 0))
    scene = make_scene([floor, mirror], mats, cam_front, **lights, **disk)
    res = render(scene)
    assert res.emission.max() == 0                       # not seen by the camera
    scene.area_visibility = np.int32([AREA_GLOSSY | AREA_CAMERA])
    direct = render(scene.validate())
    inside = direct.emission.max(-1) > 0
    assert inside.sum() > 20
    np.testing.assert_allclose(direct.emission[inside], np.broadcast_to([5, 4, 3], (inside.sum(), 3)), rtol=1e-6)
    # the disk's outline: inside the ellipse a^2 + b^2 <= 1 only (a square would show more)
    assert inside.sum() < 0.85 * (direct.emission.max(-1) >= 0).sum()
    back = make_scene([floor, mirror], mats, look_at((0, 0.5, 0), (0, -1, 0)), **lights, **disk)
    mirrored = render(back)
    seen = mirrored.emission.max(-1) > 0
    assert seen.sum() > 5
    np.testing.assert_allclose(mirrored.emission[seen], np.broadcast_to(0.9 * np.float32([5, 4, 3]),
                                                                        (seen.sum(), 3)), rtol=1e-5)
    lc = render(back, reference=False, error=0.0)
    np.testing.assert_allclose(lc.radiance, mirrored.radiance, rtol=2e-5, atol=1e-8)


def _sky_plane(n_sky, exponent, widen, w=40, h=30):
    from lightcuts_core import conversions
    d, irr = conversions.uniform_sky_to_directional(np.array([0.5, 0.6, 0.8]), n_sky, 0)
    kw = {}
    if widen:
        kw["directional_solid_angle"] = np.full(n_sky, conversions.sky_sample_solid_angle(n_sky), np.float32)
    plane = (quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), 0)
    scene = make_scene([plane], [dict(diffuse=0.1, specular=0.3, exponent=exponent)],
                       look_at((0, -2, 1.0), (0, 0.5, 0)), directional_direction=d.astype(np.float32),
                       directional_irradiance=irr.astype(np.float32), **kw)
    scene.width, scene.height = w, h
    return scene.validate()


def _largest_block_error(a, b, size=4):
    h, w = (a.shape[0] // size) * size, (a.shape[1] // size) * size
    sa = a[:h, :w].reshape(h // size, size, w // size, size).sum((1, 3))
    sb = b[:h, :w].reshape(h // size, size, w // size, size).sum((1, 3))
    keep = sb > 1e-6
    return float((np.abs(sa - sb)[keep] / sb[keep]).max())


def test_sky_samples_widen_glossy_lobes_and_smooth_the_blotches():
    """A roughness-0.3 lobe (n = 245) under a sky of 1,024 directional lights
    shows each light as a blotch; widened by each light's solid angle it is
    closer to the same sky sampled by 16,384 lights (whose own widening is
    16 times smaller)."""
    lum = np.float32([0.2126, 0.7152, 0.0722])
    truth = render(_sky_plane(16384, 245.0, True)).radiance @ lum
    plain = render(_sky_plane(1024, 245.0, False)).radiance @ lum
    widened = render(_sky_plane(1024, 245.0, True)).radiance @ lum
    e_plain, e_wide = _largest_block_error(plain, truth), _largest_block_error(widened, truth)
    assert e_plain > 0.08 and e_wide < 0.6 * e_plain, (e_plain, e_wide)
    # the energy is kept: the image's mean within 1%
    assert abs(widened.sum() / truth.sum() - 1) < 0.01


@pytest.mark.parametrize("block_cuts", [False, True])
def test_widened_lobes_stay_within_the_cut_bounds(block_cuts):
    from cut_bounds import assert_within_cut_bound
    scene = _sky_plane(1024, 245.0, True)
    ref = render(scene, reference=True)
    lc = render(scene, reference=False, error=0.02, block_cuts=block_cuts)
    assert_within_cut_bound(lc, ref, f"block_cuts={block_cuts}")
    exact = render(scene, reference=False, error=0.0, block_cuts=block_cuts)
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=2e-5, atol=1e-8)


# -- the glossy bounce (GGX lobes rougher than a mirror) ---------------------------------

def _glossy_program(colour, rough):
    """The node program JSON of a Glossy BSDF (a GGX lobe) of colour and roughness."""
    from lightcuts_core import node_programs as sn
    return sn.Program([sn.Op("bsdf_glossy", 0, [list(colour), [rough], None])], 1, 0).to_json()


def _furnace_plane(sky_lights):
    """A white roughness-0.3 Glossy BSDF plane filling the view under a
    uniform world 0.5, the world either only seen (a faint point light
    lights nothing) or also 1,024 directional lights (world_as_lights)."""
    from lightcuts_core import conversions
    plane = (quad((0, 0, 0), (50, 0, 0), (0, 50, 0)), 0)
    lights = omni((0, 0, 40), 1e-6)
    if sky_lights:
        d, irr = conversions.uniform_sky_to_directional(np.array([0.5, 0.5, 0.5]), 1024, 0)
        lights = dict(directional_direction=d.astype(np.float32), directional_irradiance=irr.astype(np.float32),
                      directional_solid_angle=np.full(1024, conversions.sky_sample_solid_angle(1024), np.float32))
    scene = make_scene([plane], [dict(specular=1.0)], look_at((0, -2, 1.0), (0, 0.5, 0)), **lights)
    scene.mat_program = (_glossy_program((1, 1, 1), 0.3),)
    scene.world_color = np.float32([0.5, 0.5, 0.5])
    scene.world_as_lights = int(sky_lights)
    return scene.validate()


def test_glossy_rays_reflect_the_seen_world_with_the_lobes_albedo():
    """A white multiscatter GGX lobe reflects all it receives (Cycles'
    compensation: W E = 1): under a world that only the glossy rays see,
    the plane shows the world's 0.5 (the rays' mean over the image, within
    1%); without glossy rays it is black."""
    scene = _furnace_plane(sky_lights=False)
    assert render(scene, glossy_samples=0).radiance.max() < 1e-3
    res = render(scene, glossy_samples=16)
    y = res.radiance.mean(-1)
    assert y.mean() == pytest.approx(0.5, rel=0.01)
    assert y.min() > 0.4 and y.max() < 0.6
    assert np.all(res.alpha == 1)


def test_glossy_rays_gather_nothing_the_lights_stand_for():
    """The world exported as directional lights (world_as_lights): the
    lights shade the lobe already, so the glossy rays that see the sky add
    nothing (the image is the same with and without them) and the lobe's
    energy is kept (the mean ~0.5 through the lights alone)."""
    scene = _furnace_plane(sky_lights=True)
    without = render(scene, glossy_samples=0)
    with_rays = render(scene, glossy_samples=8)
    np.testing.assert_array_equal(with_rays.radiance, without.radiance)
    assert without.radiance.mean() == pytest.approx(0.5, rel=0.03)


def test_glossy_rays_skip_emitters_that_are_lights():
    """An emissive panel above a glossy plane: seen by the glossy rays as a
    surface when its emission is not lights; with emission_as_lights (the
    add-on's emitters) the rays gather none of it."""
    plane = (quad((0, 0, 0), (5, 0, 0), (0, 5, 0)), 0)
    panel = (quad((0, 1.5, 1.5), (1.5, 0, 0), (0, 0.3, 0.3)), 1)
    mats = [dict(specular=1.0), dict(emission=2.0)]
    scene = make_scene([plane, panel], mats, look_at((0, -2, 1.0), (0, 0.5, 0)), **omni((0, 0, 40), 1e-6))
    scene.mat_program = (_glossy_program((0.8, 0.8, 0.8), 0.3), "")
    scene = scene.validate()
    seen = render(scene, glossy_samples=8)
    camera_only = render(scene, glossy_samples=0)
    assert seen.emission.sum() > 1.5 * camera_only.emission.sum()
    scene.emission_as_lights = 1
    lights = render(scene.validate(), glossy_samples=8)
    np.testing.assert_array_equal(lights.emission, camera_only.emission)


def _glossy_room(lights=None):
    """The content (diffuse floor replaced by a roughness-0.35 Principled-like
    glossy floor: a diffuse base under a GGX coat) lit by the content's
    lights (or `lights`, Scene light fields), plus an alpha card and a mirror."""
    from lightcuts_core import node_programs as sn
    mats = [dict(diffuse=0.3, specular=1.0)] + CONTENT_MATS[1:] + [dict(specular=0.8, exponent=1e4)]
    quads = _content() + [(quad((0, 0, 1.5), (0, 6, 0), (0, 0, 3)), 3)]
    scene = make_scene(quads, mats, look_at((5.0, -3.5, 1.6), (1.0, 0.5, 0.3)), **(lights or CONTENT_LIGHTS))
    floor = sn.Program([sn.Op("bsdf_diffuse", 0, [[0.3, 0.25, 0.2], None]),
                        sn.Op("bsdf_glossy", 1, [[0.6, 0.6, 0.6], [0.35], None]),
                        sn.Op("add_shader", 2, [0, 1])], 3, 2).to_json()
    scene.mat_program = (floor, "", "", "")
    scene.world_color = np.float32([0.05, 0.08, 0.1])
    return scene.validate()


@pytest.mark.parametrize("block_cuts", [True, False])
def test_lightcuts_at_error_zero_equals_the_reference_with_glossy_rays(block_cuts):
    """The glossy rays' secondary points are shared by Lightcuts and the
    exact reference (the same paths): at error 0 the images agree."""
    scene = _glossy_room()
    ref = render(scene, reference=True, glossy_samples=4)
    plain = render(scene, reference=True, glossy_samples=0)
    lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, block_cuts=block_cuts,
                visibility_grid=False, glossy_samples=4)
    assert ref.stats.secondary_points > plain.stats.secondary_points + 500
    # the floor gains the light of the walls and the card it reflects
    assert ref.radiance.sum() > 1.02 * plain.radiance.sum()
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(lc.emission, ref.emission)


def test_glossy_rays_count_glossy_bounces():
    """Glossy bounces 0: no glossy ray shades anything (and, the world and
    emission only seen, they still gather the background: the seen sky in
    the floor); the glossy-sampled reflection counts towards max_bounces."""
    scene = _glossy_room()
    none = render(scene, glossy_samples=4, glossy_bounces=0)
    off = render(scene, glossy_samples=0, glossy_bounces=0)
    assert none.stats.secondary_points == off.stats.secondary_points == 0
    assert render(scene, glossy_samples=4, max_bounces=0).stats.secondary_points == 0
    one = render(scene, glossy_samples=4, glossy_bounces=1)
    assert one.stats.secondary_points > 500
    with pytest.raises(ValueError, match="glossy_samples"):
        RenderSettings(glossy_samples=-1).validate()


def test_glossy_rays_of_a_region_are_the_frames():
    """The glossy rays' random numbers follow the pixel and sample (path
    ids), not the order of the render: a region's pixels equal the full
    frame's; another seed gives other rays."""
    scene = _glossy_room()
    settings = RenderSettings(processes=False, threads=1, glossy_samples=4, block_cuts=False)
    renderer = Renderer(scene, threads=1)
    try:
        full = renderer.render(settings)
        ys, xs = np.mgrid[20:30, 5:25]
        pixels = np.stack([xs.ravel(), ys.ravel()], 1)
        part = renderer.render(settings, pixels=pixels[::-1].copy())
        other = renderer.render(dataclasses.replace(settings, seed=3))
    finally:
        renderer.close()
    np.testing.assert_array_equal(part.radiance[20:30, 5:25], full.radiance[20:30, 5:25])
    assert not np.array_equal(other.radiance, full.radiance)


def test_an_object_hidden_from_glossy_rays_is_gone_from_the_mirror():
    """The card with Ray Visibility > Glossy off (lightsets.OBJECT_NO_GLOSSY):
    the mirror shows 0.8 x what the mirrored camera sees of the scene whose
    card the camera does not see (its shadow stays in both); the camera
    still sees the card itself."""
    from lightcuts_core import lightsets
    eye, target = np.array([1.0, 0.0, 1.5]), np.array([0.0, 0.3, 1.3])
    mirror_mat = dict(specular=0.8, exponent=MIRROR_EXPONENT * 2)
    big_mirror = (quad((0, 0, 1.5), (0, 6, 0), (0, 0, 3)), 3)

    def objects(scene, card_flags):
        obj = np.zeros(scene.n_triangles, np.int32)
        obj[4:6] = 1                                   # (the card's two triangles)
        scene.tri_object, scene.object_names = obj, ("rest", "card")
        scene.object_pass_index = np.array([0, 0], np.int32)
        scene.object_visibility = np.array([3, card_flags], np.int32)
        return scene.validate()

    hidden = objects(make_scene(_content() + [big_mirror], CONTENT_MATS + [mirror_mat], look_at(eye, target),
                                **CONTENT_LIGHTS), 3 | lightsets.OBJECT_NO_GLOSSY)
    plain = make_scene(_content() + [big_mirror], CONTENT_MATS + [mirror_mat], look_at(eye, target),
                       **CONTENT_LIGHTS)
    flip = np.diag([-1.0, 1, 1, 1])
    without = objects(make_scene(_content(), CONTENT_MATS, flip @ look_at(eye, target), **CONTENT_LIGHTS),
                      lightsets.OBJECT_SHADOW)
    a, p, b = render(hidden), render(plain), render(without)
    seen = (b.alpha > 0) & (a.alpha > 0)
    assert seen.sum() > 0.6 * W * H
    close = np.isclose(a.radiance[seen], 0.8 * b.radiance[seen], rtol=1e-3, atol=1e-6).all(-1)
    assert close.mean() > 0.99, close.mean()
    changed = np.abs(a.radiance - p.radiance).max(-1) > 1e-3     # (the card's image in the mirror)
    assert changed.sum() > 10
    # the straight view of the card: a camera over the mirror's side sees it
    cam = look_at(np.array([5.0, -3.0, 1.5]), np.array([3.0, 0.5, 0.8]))
    direct = [make_scene(_content() + [big_mirror], CONTENT_MATS + [mirror_mat], cam, **CONTENT_LIGHTS)
              for _ in range(2)]
    objects(direct[0], 3 | lightsets.OBJECT_NO_GLOSSY)
    np.testing.assert_allclose(render(direct[0]).radiance, render(direct[1]).radiance, rtol=1e-5, atol=1e-7)


def _rough_glass_program(colour, rough, ior=1.5):
    """The node program JSON of a Glass BSDF of colour, roughness and IOR
    (Multiscatter GGX: node_programs' dielectric op)."""
    from lightcuts_core import node_programs as sn
    return sn.Program([sn.Op("dielectric", 0, [list(colour), [ior], None, [rough]],
                             {"reflect": True, "multiscatter": True})], 1, 0).to_json()


@pytest.mark.parametrize("rough", [0.3, 0.7])
def test_rough_glass_keeps_the_seen_worlds_energy(rough):
    """A white rough glass plane filling the view under a uniform world 0.5
    that only the rays see: its reflection (the GGX lobe's glossy rays) and
    its refraction rays (dielectric.py) together carry all the world's
    light, 0.5 over the image within 2% (Cycles' compensation W E = 1;
    without W the image would lose 1 - E: 3% at 0.3 and grazing views, 10%
    at 0.7)."""
    from lightcuts_core import dielectric
    scene = _furnace_plane(sky_lights=False)
    scene.mat_program = (_rough_glass_program((1, 1, 1), rough),)
    res = render(scene.validate(), glossy_samples=16)
    y = res.radiance.mean(-1)
    assert y.mean() == pytest.approx(0.5, rel=0.02), y.mean()
    assert y.min() > 0.4 and y.max() < 0.6
    e = dielectric.glass_albedo(np.array([rough]), np.array([0.3]), np.array([1.5]))[0]
    assert e < 0.98


@pytest.mark.parametrize("block_cuts", [True, False])
def test_lightcuts_at_error_zero_equals_the_reference_with_rough_glass(block_cuts):
    """A roughness-0.3 glass slab before a sunlit wall, in the glossy room's
    light: the rough refraction rays' secondary points (and the glass's
    reflection lobe) are shared by Lightcuts and the exact reference."""
    scene = _pane_scene(1.5)
    scene.mat_program = ("", _rough_glass_program((0.9, 1.0, 0.95), 0.3))
    scene = scene.validate()
    ref = render(scene, reference=True, glossy_samples=4)
    lc = render(scene, reference=False, error=0.0, max_cut=10 ** 6, block_cuts=block_cuts,
                visibility_grid=False, glossy_samples=4)
    assert ref.stats.secondary_points > 2 * W * H
    smooth = render(_pane_scene(1.5), reference=True)
    assert np.abs(ref.radiance - smooth.radiance).mean() > 0.01 * smooth.radiance.mean()
    np.testing.assert_allclose(lc.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(lc.emission, ref.emission)


def _refraction_program(colour, rough, ior=1.5):
    """The node program JSON of a Refraction BSDF (node_programs' dielectric
    op, reflect False; Blender's Refraction BSDF has no Multiscatter GGX)."""
    from lightcuts_core import node_programs as sn
    return sn.Program([sn.Op("dielectric", 0, [list(colour), [ior], None, [rough]],
                             {"reflect": False, "multiscatter": False})], 1, 0).to_json()


def test_refraction_bsdf_pane_transmits_without_fresnel():
    """A smooth Refraction BSDF slab (ior 1.5) before the sunlit wall shows
    the wall unattenuated, where a Glass BSDF shows it times (1 - F)^2:
    Cycles 5.0.1's refraction-only closure has no Fresnel
    (bsdf_microfacet_ggx_refraction_setup: MicrofacetFresnel::NONE, whose
    transmittance in microfacet_fresnel is 1, 0 at total internal
    reflection)."""
    scene = _pane_scene(1.5)
    scene.mat_program = ("", _refraction_program((1, 1, 1), 0.0))
    res = render(scene.validate(), glossy_bounces=0)
    wall = render(_pane_scene(1.5, transmission=0.0, alpha=0.0), glossy_bounces=0)
    glass = render(_pane_scene(1.5), glossy_bounces=0)
    lit = wall.radiance[..., 0] > 0
    from lightcuts_core.camera import generate_rays
    ys, xs = np.divmod(np.arange(W * H), W)
    _, d = generate_rays(scene, xs + 0.5, ys + 0.5)
    t_front = (1.0 - (-2.0)) / d[:, 1]
    hit = d * t_front[:, None] + np.array([0.3, -2.0, 1.1])
    through = ((np.abs(hit[:, 0]) < 0.9) & (np.abs(hit[:, 2] - 1) < 0.9)).reshape(H, W) & lit
    assert through.sum() > 200
    np.testing.assert_allclose(res.radiance[through], wall.radiance[through], rtol=1e-4)
    assert np.all(glass.radiance[through] < 0.95 * wall.radiance[through])


def test_rough_refraction_bsdf_rays_take_no_fresnel():
    """The rough refraction rays of a Refraction BSDF (transmission_fresnel
    q = 0) weigh G2 / G1(wo) = (1 + L(wo)) / (1 + L(wo) + L(wt)) each, a
    Glass BSDF's (q = 1) (1 - F(wo.h)) times that, h the refraction's half
    vector -(eta wt + wo) (Cycles: bsdf_microfacet_eval, is_transmission)."""
    from lightcuts_core import dielectric, specular
    k = 64
    rng = np.random.default_rng(3)
    d = np.column_stack([rng.uniform(-0.6, 0.6, k), rng.uniform(-0.6, 0.6, k), -np.ones(k)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n = np.tile([0.0, 0.0, 1.0], (k, 1))
    args = (np.arange(k), np.zeros(k, bool), np.arange(k, dtype=np.uint64) * 7919, d, n, n, np.ones(k, bool),
            np.full(k, 1.5, np.float32), np.full(k, 0.4, np.float32), np.ones((k, 3), np.float32),
            np.ones((k, 3)), 4)
    r0, j0, w0, t0, pdf0 = specular._rough_refraction_rays(*args, np.zeros(k, np.float32))
    r1, j1, w1, t1, pdf1 = specular._rough_refraction_rays(*args, np.ones(k, np.float32))
    assert r0.size > 100
    np.testing.assert_array_equal(r0, r1)
    np.testing.assert_allclose(t0, t1)
    a2 = np.full(r0.size, 0.4 ** 4)
    g = dielectric.refraction_weight(a2, -d[r0, 2], t0[:, 2], np.zeros(r0.size))
    np.testing.assert_allclose(w0, np.repeat(g[:, None], 3, axis=1) / 4, rtol=1e-9)
    h = -(1.5 * t0 - d[r0])
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    f = fresnel_dielectric(np.clip((-d[r0] * h).sum(1), 0, 1), np.full(r0.size, 1.5))
    np.testing.assert_allclose(w1[:, 0], w0[:, 0] * (1 - f), rtol=1e-6)
    assert np.all(pdf1 <= pdf0)
