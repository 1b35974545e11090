"""Light sets (lightcuts_core/lightsets.py) on scenes built from plain data:
each rule (light linking, shadow linking, a light without shadows, an
object that casts no shadow, an object the camera does not see) is
checked in the exact reference against a scene that means the same thing
without the rule, and Lightcuts at error 0 (per-pixel and block cuts)
equals the reference to float precision with every rule on."""

import numpy as np
import pytest

from lightcuts_core import lightsets, testscenes
from lightcuts_core.lightforest import LightForest
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.scene import SceneError, load_scene, save_scene

MODES = {"plain": dict(block_cuts=False, visibility_grid=False),
         "block": dict(block_cuts=True, visibility_grid=False)}


def _room(n=60):
    """The mixed-light room (omni, oriented and directional lights), its
    triangles in 3 objects: 0 the shell's first half, 1 its second half, 2
    the furniture; every kind's lights in 3 sets (by index modulo 3)."""
    scene = testscenes.room_with_mixed_lights(n_omni=n, n_oriented=n, n_sun=8, n_sky=32, width=40, height=30)
    t = scene.n_triangles
    tri_object = np.zeros(t, np.int32)
    tri_object[t // 3:] = 1
    tri_object[2 * t // 3:] = 2
    scene.tri_object = tri_object
    scene.object_names = ("a", "b", "c")
    scene.object_pass_index = np.arange(1, 4, dtype=np.int32)   # (0: a miss)
    for kind, count in (("omni", scene.n_omni), ("oriented", scene.n_oriented),
                        ("directional", scene.n_directional)):
        setattr(scene, f"light_set_{kind}", (np.arange(count) % 3).astype(np.int32))
    scene.light_set_flags = np.full(3, lightsets.SET_SHADOW, np.int32)
    return scene.validate()


def _render(scene, **kw):
    renderer = Renderer(scene)
    try:
        return renderer.render(RenderSettings(processes=False, aovs=("object_index",), **kw))
    finally:
        renderer.close()


def _reference(scene):
    return _render(scene, reference=True)


def _only_set(scene, s):
    """A copy of the scene lit by the lights of set s only (no sets)."""
    import dataclasses
    out = dataclasses.replace(scene)
    for kind, fields in (("omni", ("position", "intensity", "spot_axis", "spot_cos_half", "spot_blend")),
                         ("oriented", ("position", "normal", "intensity")),
                         ("directional", ("direction", "irradiance", "solid_angle"))):
        keep = getattr(scene, f"light_set_{kind}") == s
        for f in fields:
            setattr(out, f"{kind}_{f}", np.ascontiguousarray(getattr(scene, f"{kind}_{f}")[keep]))
        setattr(out, f"light_set_{kind}", None)
    out.light_set_flags = None
    out.light_set_receivers = None
    out.light_set_blockers = None
    return out.validate()


def test_forest_never_mixes_two_sets():
    scene = _room()
    forest = LightForest.build(scene)
    assert len(forest.roots) == 9          # 3 kinds x 3 sets
    rules = lightsets.of(scene)
    # every node's lights (its representative's set) are of its tree's set
    for kind_i, kind in enumerate(("omni", "oriented", "directional")):
        nodes = np.flatnonzero(forest.kind == kind_i)
        np.testing.assert_array_equal(rules.set_of[kind][forest.rep[nodes]], forest.node_set[nodes])
    internal = np.flatnonzero(forest.shared >= 0)
    np.testing.assert_array_equal(forest.node_set[forest.shared[internal]], forest.node_set[internal])
    np.testing.assert_array_equal(forest.node_set[forest.other[internal]], forest.node_set[internal])


def test_light_linking_reference_is_the_sum_of_each_objects_sets():
    """Set 1 lights objects a and c, set 2 only b: a pixel of object o is the
    sum of the references lit by the sets that light o."""
    scene = _room()
    scene.light_set_receivers = np.array([[1, 1, 1], [1, 0, 1], [0, 1, 0]], bool)
    ref = _reference(scene.validate())
    parts = [_reference(_only_set(scene, s)).radiance for s in range(3)]
    obj = ref.aovs.object_index[..., 0] - 1
    want = np.zeros_like(ref.radiance)
    for o in range(3):
        for s in range(3):
            if scene.light_set_receivers[s, o]:
                want[obj == o] += parts[s][obj == o]
    hit = obj >= 0
    assert (obj == 1).sum() > 50 and (obj == 0).sum() > 50
    np.testing.assert_allclose(ref.radiance[hit], want[hit], rtol=1e-5, atol=1e-6 * ref.radiance.max())
    assert not np.allclose(ref.radiance, sum(parts))   # (linking changed the image)


def _tiny(rules: dict):
    """tiny_scene with objects 0 (floor and wall) and 1 (the occluder),
    each light in its own set."""
    scene = testscenes.tiny_scene(64, 48)
    scene.tri_object = np.array([0, 0, 0, 0, 1, 1], np.int32)
    scene.object_names = ("room", "lid")
    scene.object_pass_index = np.array([1, 2], np.int32)
    scene.light_set_omni = np.array([0], np.int32)
    scene.light_set_oriented = np.array([1], np.int32)
    scene.light_set_directional = np.array([2], np.int32)
    scene.light_set_flags = np.full(3, lightsets.SET_SHADOW, np.int32)
    for name, value in rules.items():
        setattr(scene, name, value)
    return scene.validate()


def _without_lid(scene):
    """The same scene without the occluder's triangles (and no sets' rules)."""
    import dataclasses
    keep = scene.tri_object == 0
    out = dataclasses.replace(scene, tri_vertices=scene.tri_vertices[keep], tri_normals=scene.tri_normals[keep],
                              tri_material=scene.tri_material[keep], tri_object=scene.tri_object[keep])
    for name in lightsets.SET_ARRAYS:
        setattr(out, name, None)
    return out.validate()


@pytest.mark.parametrize("rule", ["lid_casts_no_shadow", "lights_without_shadows", "blocked_by_room_only"])
def test_shadow_rules_reference_equals_the_scene_without_the_occluder(rule):
    """Where the camera sees the room (not the lid), a lid that blocks no
    shadow ray gives the image of the scene without the lid."""
    rules = {"lid_casts_no_shadow": {"object_visibility": np.array([3, lightsets.OBJECT_CAMERA], np.int32)},
             "lights_without_shadows": {"light_set_flags": np.zeros(3, np.int32)},
             "blocked_by_room_only": {"light_set_blockers": np.array([[1, 0]] * 3, bool)}}[rule]
    scene = _tiny(rules)
    ref = _reference(scene)
    plain = _reference(_tiny({}))
    gone = _reference(_without_lid(scene))
    room = ref.aovs.object_index[..., 0] == 1
    assert room.sum() > 300
    np.testing.assert_allclose(ref.radiance[room], gone.radiance[room], rtol=1e-5, atol=1e-7)
    assert np.abs(plain.radiance[room] - gone.radiance[room]).max() > 0.01   # (the lid's shadow)


def test_object_hidden_from_the_camera_still_casts_its_shadow():
    """The camera looks through the lid, and the lid's shadow stays: the
    image is the plain scene's except where the lid was seen; there the
    camera sees the wall behind it (outside the lid's shadow), as in the
    scene without the lid."""
    scene = _tiny({"object_visibility": np.array([3, lightsets.OBJECT_SHADOW], np.int32)})
    ref = _reference(scene)
    plain = _reference(_tiny({}))
    gone = _reference(_without_lid(scene))
    assert np.all(ref.aovs.object_index[..., 0] != 2)          # the lid is never seen
    lid = plain.aovs.object_index[..., 0] == 2
    assert lid.sum() > 20
    np.testing.assert_allclose(ref.radiance[~lid], plain.radiance[~lid], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(ref.radiance[lid], gone.radiance[lid], rtol=1e-5, atol=1e-7)
    shadow = np.abs(plain.radiance - gone.radiance).max(-1) > 0.01   # the lid's shadow is kept
    assert (shadow & ~lid).sum() > 20


@pytest.mark.parametrize("mode", sorted(MODES))
def test_error_zero_equals_reference_with_every_rule(mode):
    scene = _room()
    scene.light_set_receivers = np.array([[1, 1, 1], [1, 0, 1], [0, 1, 1]], bool)
    scene.light_set_blockers = np.array([[1, 1, 1], [1, 1, 0], [1, 1, 1]], bool)
    scene.light_set_flags = np.array([lightsets.SET_SHADOW, lightsets.SET_SHADOW, 0], np.int32)
    scene.object_visibility = np.array([3, 3, lightsets.OBJECT_CAMERA], np.int32)
    scene.validate()
    exact = _render(scene, error=0.0, max_cut=10 ** 7, **MODES[mode])
    reference = _reference(scene)
    scale = reference.radiance.max()
    assert scale > 0
    np.testing.assert_allclose(exact.radiance, reference.radiance, rtol=1e-5, atol=1e-6 * scale)
    assert exact.stats.shadow_rays <= reference.stats.shadow_rays
    # and at the default error, within a few percent (the criterion holds per point)
    approx = _render(scene, **MODES[mode])
    lum = np.array([0.2126, 0.7152, 0.0722])
    a, r = approx.radiance @ lum, reference.radiance @ lum
    lit = r > 1e-3 * r.max()
    assert np.mean(np.abs(a[lit] - r[lit]) / r[lit]) < 0.02


def test_unlinked_points_refine_nothing_of_the_unlinked_trees():
    """A bright set that lights only object c: points of a and b keep its
    roots (bound 0) and trace none of its shadow rays."""
    scene = _room()
    scene.light_set_receivers = np.array([[1, 1, 1], [1, 1, 1], [0, 0, 1]], bool)
    linked = _render(scene.validate(), block_cuts=False, visibility_grid=False)
    scene.light_set_receivers = None
    free = _render(scene.validate(), block_cuts=False, visibility_grid=False)
    assert linked.stats.shadow_rays < free.stats.shadow_rays


def test_light_set_fields_validate_and_round_trip(tmp_path):
    scene = _room()
    scene.light_set_receivers = np.array([[1, 1, 1], [1, 0, 1], [0, 1, 0]], bool)
    scene.object_visibility = np.array([3, 1, 2], np.int32)
    path = tmp_path / "sets.npz"
    save_scene(path, scene)
    back = load_scene(path)
    np.testing.assert_array_equal(back.light_set_receivers, scene.light_set_receivers)
    np.testing.assert_array_equal(back.light_set_oriented, scene.light_set_oriented)
    np.testing.assert_array_equal(back.object_visibility, scene.object_visibility)
    scene.light_set_omni = scene.light_set_omni + 5
    with pytest.raises(SceneError, match="light_set_omni"):
        scene.validate()
    scene.light_set_omni = None
    scene.light_set_receivers = np.ones((3, 2), bool)
    with pytest.raises(SceneError, match="light_set_receivers"):
        scene.validate()


@pytest.mark.parametrize("mode", sorted(MODES) + ["reference"])
def test_light_groups_sum_to_the_radiance(mode):
    """Sets 0 and 1 in groups 'g0' and 'g1', set 2 in 'g0' too: the groups'
    passes add up to the radiance (float precision; the world background
    seen through the window in no group: only hit pixels are compared), and
    at error 0 each group equals the reference's."""
    scene = _room()
    scene.light_group_names = ("g0", "g1")
    scene.light_set_group = np.array([0, 1, 0], np.int32)
    scene.light_set_receivers = np.array([[1, 1, 1], [1, 0, 1], [0, 1, 1]], bool)
    scene.validate()
    kw = dict(reference=True) if mode == "reference" else MODES[mode]
    res = _render(scene, **kw)
    assert res.light_groups.shape == res.radiance.shape[:2] + (2, 3)
    hit = res.aovs.object_index[..., 0] > 0
    np.testing.assert_allclose(res.light_groups.sum(2)[hit], res.radiance[hit], rtol=1e-5,
                               atol=1e-6 * res.radiance.max())
    assert (res.light_groups[..., 1, :].max() > 0.1 * res.light_groups[..., 0, :].max() > 0)
    if mode != "reference":
        exact = _render(scene, error=0.0, max_cut=10 ** 7, **MODES[mode])
        ref = _reference(scene)
        np.testing.assert_allclose(exact.light_groups, ref.light_groups, rtol=1e-5,
                                   atol=1e-6 * ref.radiance.max())
        # each group against the reference of its lights alone (set 2 lit as in the scene)
        lum = np.array([0.2126, 0.7152, 0.0722])
        for g in range(2):
            a, r = res.light_groups[..., g, :] @ lum, ref.light_groups[..., g, :] @ lum
            lit = r > 0.01 * r.max()
            print(f"{mode} group {g}: mean relative error {np.mean(np.abs(a[lit] - r[lit]) / r[lit]):.4f}")


@pytest.mark.parametrize("lobe,field", [(lightsets.SET_NO_GLOSSY, "mat_specular"),
                                        (lightsets.SET_NO_DIFFUSE, "mat_diffuse")])
def test_a_set_without_a_lobe_is_the_scene_without_that_albedo(lobe, field):
    """The mixed room lit by set 1 only: with its glossy (diffuse) lobe off,
    the reference equals that of the scene whose materials have no glossy
    (diffuse) albedo; and with every set on, Lightcuts at error 0 equals
    the reference (per-pixel, block cuts, lower bounds)."""
    import dataclasses
    scene = _room()
    lit_by_1 = _only_set(scene, 1)
    flagged = dataclasses.replace(lit_by_1, light_set_flags=np.array([lightsets.SET_SHADOW | lobe], np.int32))
    flagged.validate()
    plain = dataclasses.replace(lit_by_1, **{field: np.zeros_like(getattr(lit_by_1, field))}).validate()
    a, b = _reference(flagged), _reference(plain)
    hit = a.aovs.object_index[..., 0] > 0
    np.testing.assert_allclose(a.radiance[hit], b.radiance[hit], rtol=1e-5, atol=1e-6 * b.radiance.max())
    assert not np.allclose(a.radiance, _reference(lit_by_1).radiance)
    scene.light_set_flags = np.array([lightsets.SET_SHADOW, lightsets.SET_SHADOW | lobe, lightsets.SET_NO_GLOSSY],
                                     np.int32)
    scene.validate()
    ref = _reference(scene)
    for kw in (MODES["plain"], MODES["block"], dict(block_cuts=False, lower_bounds=True, visibility_grid=False)):
        exact = _render(scene, error=0.0, max_cut=10 ** 7, **kw)
        want = _render(scene, reference=True, lower_bounds=True) if kw.get("lower_bounds") else ref   # (with lower bounds the rays start shadow.proof_offset off: that mode's exact reference)
        np.testing.assert_allclose(exact.radiance, want.radiance, rtol=1e-5, atol=1e-6 * ref.radiance.max())
    approx = _render(scene, block_cuts=False, lower_bounds=True, visibility_grid=False)
    lum = np.array([0.2126, 0.7152, 0.0722])
    x, r = approx.radiance @ lum, ref.radiance @ lum
    lit = r > 1e-3 * r.max()
    assert np.mean(np.abs(x[lit] - r[lit]) / r[lit]) < 0.02


@pytest.mark.parametrize("mode", sorted(MODES))
def test_holdout_leaves_its_pixels_transparent_and_keeps_its_shadow(mode):
    """The lid a holdout: where the camera sees it, radiance 0 and alpha 0
    (and the data passes a miss); everywhere else the plain image, the
    lid's shadow included."""
    scene = _tiny({"object_visibility": np.array([3, 3 | lightsets.OBJECT_HOLDOUT], np.int32)})
    held = _render(scene, **MODES[mode])
    plain = _render(_tiny({}), **MODES[mode])
    lid = plain.aovs.object_index[..., 0] == 2
    assert lid.sum() > 20
    np.testing.assert_array_equal(held.radiance[lid], 0)
    np.testing.assert_array_equal(held.alpha[lid], 0)
    np.testing.assert_array_equal(held.aovs.object_index[lid], 0)
    np.testing.assert_array_equal(held.alpha[~lid], plain.alpha[~lid])
    # (block cuts: blocks that held lid pixels refine without them, within the error bound)
    rtol = 1e-6 if mode == "plain" else 0.03
    np.testing.assert_allclose(held.radiance[~lid], plain.radiance[~lid], rtol=rtol, atol=1e-7)


def test_visibility_grid_never_culls_nodes_of_sets_with_their_own_shadows():
    """partition_room (deep shadows: the grid marks many nodes invisible)
    with its lights in 3 sets, set 1 without shadows and set 2 blocked by
    the shell only: the grid (built, and loaded back from its cache) marks
    nodes of set 0 only; a scene whose objects cast no shadow has no grid."""
    import tempfile
    from lightcuts_core.raytrace import Tracer
    from lightcuts_core.visgrid import VisibilityGrid
    scene = testscenes.partition_room(600, 32, 24)
    t = scene.n_triangles
    scene.tri_object = np.where(np.arange(t) < 12, 0, 1).astype(np.int32)   # the shell, the rest
    scene.object_names = ("shell", "rest")
    scene.object_pass_index = np.array([1, 2], np.int32)
    scene.light_set_omni = (np.arange(scene.n_omni) % 3).astype(np.int32)
    scene.light_set_flags = np.array([lightsets.SET_SHADOW, 0, lightsets.SET_SHADOW], np.int32)
    scene.light_set_blockers = np.array([[1, 1], [1, 1], [1, 0]], bool)
    scene.validate()
    assert lightsets.grid_limit(scene) is None
    forest = LightForest.build(scene)
    tracer = Tracer(scene.tri_vertices)
    with tempfile.TemporaryDirectory() as cache:
        small = dict(max_cells=8, max_depth=4, points_per_cell=16, max_points_per_cell=32)
        built = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=cache, **small)
        loaded = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=cache, **small)
    assert loaded.from_cache
    cells = np.arange(built.cell_flat.size)
    for grid in (built, loaded):
        pc = np.repeat(cells, forest.rep.size)
        pn = np.tile(np.arange(forest.rep.size), cells.size)
        inv = grid.invisible(pc, pn)
        assert inv[forest.node_set[pn] == 0].any()
        assert not inv[forest.node_set[pn] != 0].any()
    tracer.close()
    scene.object_visibility = np.array([lightsets.OBJECT_CAMERA | lightsets.OBJECT_SHADOW,
                                        lightsets.OBJECT_CAMERA], np.int32)
    scene.light_set_flags = np.full(3, lightsets.SET_SHADOW, np.int32)
    scene.light_set_blockers = None
    assert "cast none" in lightsets.grid_limit(scene.validate())


def test_the_background_seen_goes_to_the_worlds_group():
    """world_light_group: the background seen above tiny_scene's wall is in
    that group's pass, so the groups add up to the radiance at every pixel."""
    scene = _tiny({"light_group_names": ("g0", "sky"), "light_set_group": np.array([0, 0, 1], np.int32),
                   "world_light_group": 1, "world_color": np.float32([0.1, 0.2, 0.3])})
    res = _render(scene, **MODES["block"])
    miss = res.aovs.object_index[..., 0] == 0
    assert miss.sum() > 10 and res.radiance[miss].max() > 0
    np.testing.assert_allclose(res.light_groups.sum(2), res.radiance, rtol=1e-5, atol=1e-6 * res.radiance.max())
    np.testing.assert_allclose(res.light_groups[miss][:, 1], res.radiance[miss], rtol=1e-6)
    scene.world_light_group = 2
    with pytest.raises(SceneError, match="world_light_group"):
        scene.validate()
