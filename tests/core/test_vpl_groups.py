"""The VPLs' indirect light in light groups (lightsets.vpl_groups,
instant_radiosity.VPLs.source): each VPL is in the group of the light its
particle left, so a group's pass holds its lights' direct and indirect
light. Checked in the exact reference against the same VPL scene with
every light (direct and VPL) of the other group at intensity 0."""

import dataclasses

import numpy as np

from lightcuts_core import lightsets, testscenes
from lightcuts_core.render import Renderer, RenderSettings


def _scene():
    scene = testscenes.room_with_mixed_lights(n_omni=40, n_oriented=40, n_sun=4, n_sky=16, width=32, height=24)
    t = scene.n_triangles
    scene.tri_object = np.zeros(t, np.int32)
    scene.object_names = ("room",)
    scene.object_pass_index = np.array([1], np.int32)
    for kind, count in (("omni", scene.n_omni), ("oriented", scene.n_oriented),
                        ("directional", scene.n_directional)):
        setattr(scene, f"light_set_{kind}", (np.arange(count) % 2).astype(np.int32))
    scene.light_set_flags = np.full(2, lightsets.SET_SHADOW, np.int32)
    scene.light_group_names = ("g0", "g1")
    scene.light_set_group = np.array([0, 1], np.int32)
    return scene.validate()


def test_vpls_carry_their_lights_group():
    scene = _scene()
    settings = RenderSettings(reference=True, indirect=True, vpl_count=600, processes=False)
    renderer = Renderer(scene)
    try:
        res = renderer.render(settings)
        setup = renderer.light_setup(settings.resolve()[0])
    finally:
        renderer.close()
    lit = setup.scene
    assert lit.n_vpl > 100 and lit.vpl_light_group is not None
    vpls = setup.vpls
    # the source's group: lights alternate between the two sets / groups
    n_o, n_r = scene.n_omni, scene.n_oriented
    local = np.where(vpls.source < n_o, vpls.source, np.where(vpls.source < n_o + n_r, vpls.source - n_o,
                                                              vpls.source - n_o - n_r))
    # (the VPLs traced; the clamp compensation's copies follow: Scene.vpl_level)
    traced = slice(None) if lit.vpl_level is None else lit.vpl_level == 0
    np.testing.assert_array_equal(lit.vpl_light_group[traced], local % 2)
    assert set(np.unique(lit.vpl_light_group)) == {0, 1}
    np.testing.assert_allclose(res.light_groups.sum(2), res.radiance - res.emission, rtol=1e-5,
                               atol=1e-6 * res.radiance.max())
    for g in range(2):
        # the same VPL scene, every light of the other group dark
        other = 1 - g
        dark = dataclasses.replace(lit)
        for kind in ("omni", "oriented", "directional"):
            sets = getattr(lit, f"light_set_{kind}")
            field = "irradiance" if kind == "directional" else "intensity"
            value = getattr(lit, f"{kind}_{field}").copy()
            n = sets.shape[0]
            value[:n][sets == other] = 0
            if kind == "oriented":
                value[n:][lit.vpl_light_group == other] = 0
            setattr(dark, f"{kind}_{field}", value)
        dark.vpl_light_group = None
        dark.light_set_group = None
        dark.light_group_names = ()
        dark = dark.validate()
        r = Renderer(dark)
        try:
            alone = r.render(RenderSettings(reference=True, processes=False))
        finally:
            r.close()
        want = alone.radiance - alone.emission
        np.testing.assert_allclose(res.light_groups[..., g, :], want, rtol=2e-5, atol=1e-6 * want.max())
    assert res.indirect.max() > 0.05 * res.radiance.max()      # (the indirect light is there to be split)


def test_vpls_follow_their_lights_linking_and_diffuse_visibility():
    """Light linking: the lights of set 0 light only the floor, so their
    VPLs lie on the floor only (their particles still bounce on; a VPL at x
    stands for the paths whose light sampled at x lights x, as in Cycles);
    set 1's lights have Ray Visibility > Diffuse off: they leave no VPL.
    The lights of set 2 (plain) leave VPLs everywhere."""
    scene = testscenes.room_with_mixed_lights(n_omni=60, n_oriented=60, n_sun=6, n_sky=18, width=16, height=12)
    floor = scene.tri_material == testscenes._MAT["floor"]
    floor_z = float(scene.tri_vertices[floor][..., 2].mean())
    assert floor.any() and not floor.all() and np.ptp(scene.tri_vertices[floor][..., 2]) < 1e-6
    scene.tri_object = np.where(floor, 0, 1).astype(np.int32)
    scene.object_names = ("floor", "rest")
    scene.object_pass_index = np.array([1, 2], np.int32)
    for kind, count in (("omni", scene.n_omni), ("oriented", scene.n_oriented),
                        ("directional", scene.n_directional)):
        setattr(scene, f"light_set_{kind}", (np.arange(count) % 3).astype(np.int32))
    scene.light_set_flags = np.array([lightsets.SET_SHADOW, lightsets.SET_SHADOW | lightsets.SET_NO_DIFFUSE,
                                      lightsets.SET_SHADOW], np.int32)
    scene.light_set_receivers = np.array([[1, 0], [1, 1], [1, 1]], bool)
    scene = scene.validate()
    from lightcuts_core.instant_radiosity import generate_vpls
    from lightcuts_core.raytrace import Tracer
    tracer = Tracer(scene.tri_vertices)
    try:
        vpls = generate_vpls(scene, tracer, 2000, bounces=2, seed=3)
    finally:
        tracer.close()
    sets = lightsets.light_source_sets(scene)[vpls.source]
    on_floor = np.abs(vpls.position[:, 2] - floor_z) < 1e-4
    assert (sets == 0).sum() > 50 and (sets == 2).sum() > 50
    assert on_floor[sets == 0].all()
    assert not on_floor[sets == 2].all()                 # (plain lights: the walls too)
    assert not np.any(sets == 1)
    assert np.any(vpls.bounce[sets == 0] == 2)           # (particles of set 0 bounced on)
