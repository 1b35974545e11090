"""IES profiles (lightcuts_core/ies.py), built from plain text: Cycles'
scale and orientation at the table's nodes, the symmetric forms expanding
to the full table, the bound above every evaluation, bad files refused
with a message."""

import math
import os

import numpy as np
import pytest

from lightcuts_core import ies

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "ies")
SPOT = os.path.join(DATA, "asymmetric_spot.ies")


def _profile_text(v, h, candela, multiplier=1.0, ballast=1.0, tilt="TILT=NONE", ptype=1):
    rows = "\n".join(" ".join(f"{c:g}" for c in row) for row in np.atleast_2d(candela))
    return (f"IESNA:LM-63-2002\n[TEST] x\n{tilt}\n1 1000 {multiplier:g} {len(v)} {len(h)} {ptype} 2 0 0 0\n"
            f"{ballast:g} 1.0 10\n{' '.join(map(str, v))}\n{' '.join(map(str, h))}\n{rows}\n")


def _direction(v_deg, h_deg):
    """The light-frame direction of vertical angle v (from -Z) and horizontal
    angle h (h = atan2(x, y) + pi)."""
    v, h = np.radians(v_deg), np.radians(h_deg) - math.pi
    return np.stack([np.sin(v) * np.sin(h), np.sin(v) * np.cos(h), -np.cos(v)], -1)


def test_table_nodes_are_the_candela_times_cycles_factor():
    p = ies.load_ies(SPOT)
    factor = 1.5 * 1.0 * 1.0 * 4 * math.pi / 177.83
    rows = np.array([[float(x.strip(",")) for x in line.replace(",", " ").split()]
                     for line in open(SPOT).read().splitlines()[11:]])
    vs, hs = np.meshgrid([15, 30, 45, 60, 75], [0, 90, 180, 270, 359.999], indexing="ij")
    got = p.evaluate(_direction(vs.ravel(), hs.ravel()))
    want = factor * rows[:, 1:6].T.ravel()         # rows: per horizontal angle, its vertical column
    np.testing.assert_allclose(got, want, rtol=1e-4)
    # straight down (v = 0) every column holds the same value
    np.testing.assert_allclose(p.evaluate(np.array([[0, 0, -1.0]])), factor * 450, rtol=1e-6)
    # beyond the last vertical angle (90 deg: the upper hemisphere) nothing
    assert np.all(p.evaluate(_direction(np.array([91.0, 120, 180]), np.array([0.0, 45, 200]))) == 0)


def test_orientation_is_cycles():
    """v = acos(-z): straight down the light's -Z is v = 0; h = atan2(x, y) + pi:
    the 0 deg column is the light's -Y, 90 deg -X, 180 deg +Y, 270 deg +X."""
    p = ies.parse_ies(_profile_text([0, 45, 90], [0, 90, 180, 270, 360],
                                    [[1, 1, 0], [2, 2, 0], [3, 3, 0], [4, 4, 0], [1, 1, 0]]))
    f = ies.CANDELA_TO_FAC
    d = np.array([[0, -1, -1.0], [-1, 0, -1], [0, 1, -1], [1, 0, -1]])
    np.testing.assert_allclose(p.evaluate(d), f * np.array([1, 2, 3, 4]), rtol=1e-5)
    # the rotation to the light's frame: a light turned 90 deg about Z sees +X as its -Y
    rot = np.array([[[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]])     # columns: its X, Y, Z in world
    local = ies.light_frame_directions(rot, np.array([0]), np.array([[1.0, 0, -1]]))
    np.testing.assert_allclose(local, [[0, -1, -1]], atol=1e-12)


def test_symmetric_forms_expand_to_the_full_circle():
    v = [0, 30, 60, 90]
    quad = [[5, 4, 2, 0], [3, 3, 1, 0]]                        # h = 0, 90
    full = quad + [quad[0]] + [quad[1]] + [quad[0]]            # h = 0, 90, 180, 270, 360
    a = ies.parse_ies(_profile_text(v, [0, 90], quad))
    b = ies.parse_ies(_profile_text(v, [0, 90, 180, 270, 360], full))
    np.testing.assert_allclose(a.h_angles, b.h_angles)
    np.testing.assert_allclose(a.intensity, b.intensity)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(1000, 3))
    np.testing.assert_allclose(a.evaluate(d), b.evaluate(d))
    # one horizontal angle: rotationally symmetric
    c = ies.parse_ies(_profile_text(v, [0], [quad[0]]))
    np.testing.assert_allclose(c.evaluate(_direction(np.full(8, 30.0), np.linspace(0, 359, 8))),
                               ies.CANDELA_TO_FAC * 4, rtol=1e-6)
    # TILT=INCLUDE data is skipped; multiplier and ballast scale
    t = ies.parse_ies(_profile_text(v, [0], [quad[0]], multiplier=2, ballast=0.5,
                                    tilt="TILT=INCLUDE\n1\n3\n0 45 90\n1 0.9 0.8"))
    np.testing.assert_allclose(t.intensity, c.intensity)


def test_bound_is_above_every_evaluation():
    rng = np.random.default_rng(7)
    d = rng.normal(size=(200_000, 3))
    worst = 0.0
    for trial in range(30):
        nv, nh = rng.integers(2, 12), rng.integers(1, 9)
        v = np.sort(rng.choice(np.arange(1, 180), nv - 1, replace=False)).tolist()
        v = [0] + v
        h = [0] + np.sort(rng.choice(np.arange(1, 360), nh - 1, replace=False)).tolist() if nh > 1 else [0]
        if nh > 1:
            h = h + [360]
        # spiky tables (zeros beside large values) make the cubic overshoot most
        cand = rng.random((len(h), nv)) * (rng.random((len(h), nv)) < 0.3) * 1000
        cand[-1] = cand[0]
        p = ies.parse_ies(_profile_text(v, h, cand))
        vals = p.evaluate(d)
        assert np.all(vals >= 0) and np.all(np.isfinite(vals))
        assert vals.max() <= p.max_value() * (1 + 1e-12)
        if p.intensity.max() > 0:
            worst = max(worst, vals.max() / p.intensity.max())
    assert worst > 1.0            # the cubic does overshoot the table: a max-of-table bound would be wrong
    p = ies.load_ies(SPOT)
    assert p.evaluate(d).max() <= p.max_value()


@pytest.mark.parametrize("text, message", [
    ("", "empty"),
    ("IESNA:LM-63\n1 2 3\n", "TILT"),
    (_profile_text([0, 90], [0], [[1, 0]], ptype=2), "type 2"),
    (_profile_text([0, 90], [0], [[1, 0]]).rsplit("\n", 2)[0], "candela"),
    (_profile_text([0, 90], [10], [[1, 0]]), "start at 10"),
    (_profile_text([5, 90], [0], [[1, 0]]), "start at 5"),
    (_profile_text([0, 90], [0, 100], [[1, 0], [1, 0]]), "end at 100"),
    (_profile_text([0, 0], [0], [[1, 0]]), "increase"),
    ("TILT=NONE\n1 1000 1 x 1 1 2 0 0 0 1 1 10\n", "not a number"),
])
def test_bad_profiles_are_refused_with_a_message(text, message):
    with pytest.raises(ies.IESError, match=message):
        ies.parse_ies(text)


def test_missing_file_names_the_file(tmp_path):
    with pytest.raises(ies.IESError, match="nowhere.ies"):
        ies.load_ies(tmp_path / "nowhere.ies")


# -- the profile in rendering: Scene.ies_omni ----------------------------------

def _render(scene, **kw):
    from lightcuts_core.render import Renderer, RenderSettings
    renderer = Renderer(scene)
    try:
        return renderer.render(RenderSettings(processes=False, **kw))
    finally:
        renderer.close()


def _ies_room():
    """The point-light room with every second light given the test profile,
    each turned differently, its intensity x the profile's bound."""
    import dataclasses
    from lightcuts_core import testscenes
    scene = testscenes.room_with_point_lights(n_lights=60, width=40, height=30, seed=3)
    n = scene.omni_position.shape[0]
    rng = np.random.default_rng(5)
    q = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]          # random rotations (det +-1: fine for a frame)
    profile = np.where(np.arange(n) % 2 == 0, 0, -1).astype(np.int32)
    p = ies.load_ies(SPOT)
    intensity = scene.omni_intensity * np.where(profile >= 0, p.max_value(), 1.0)[:, None].astype(np.float32)
    return dataclasses.replace(scene, omni_intensity=intensity,
                               ies_omni=ies.IESLights(profile, q.astype(np.float32), (p,))).validate()


def test_lightcuts_at_error_0_equals_the_reference_with_profiles():
    scene = _ies_room()
    ref = _render(scene, reference=True).radiance
    import dataclasses
    plain = _render(dataclasses.replace(scene, ies_omni=None), reference=True).radiance
    assert np.abs(plain - ref).mean() > 0.05 * ref.mean()      # the profiles change the image
    for kw in (dict(block_cuts=False, visibility_grid=False), dict(block_cuts=True, visibility_grid=False),
               dict(block_cuts=False, visibility_grid=False, lower_bounds=True)):
        img = _render(scene, error=0.0, max_cut=10 ** 7, **kw).radiance
        want = _render(scene, reference=True, lower_bounds=True).radiance if kw.get("lower_bounds") else ref
        np.testing.assert_allclose(img, want, rtol=2e-4, atol=1e-6 * ref.max())   # (with lower bounds the rays start shadow.proof_offset off: that mode's exact reference)


def test_lightcuts_with_profiles_stays_within_its_error():
    scene = _ies_room()
    ref = _render(scene, reference=True).radiance
    img = _render(scene, error=0.02, block_cuts=False, visibility_grid=False).radiance
    y, yr = img @ [0.2126, 0.7152, 0.0722], ref @ [0.2126, 0.7152, 0.0722]
    m = yr > 0.01 * yr.mean()
    rel = np.abs(y[m] - yr[m]) / yr[m]
    print(f"IES room at error 0.02: mean relative error {100 * rel.mean():.2f}%, max {100 * rel.max():.2f}%")
    assert rel.mean() < 0.02


def test_factor_is_the_profile_over_its_bound():
    scene = _ies_room()
    li = np.arange(scene.omni_position.shape[0])
    wi = np.random.default_rng(2).normal(size=(li.size, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    f = scene.ies_omni.factor(li, wi)
    p = scene.ies_omni.profiles[0]
    local = np.einsum("rji,rj->ri", scene.ies_omni.to_world.astype(np.float64), -wi)
    want = np.where(li % 2 == 0, p.evaluate(local) / p.max_value(), 1.0)
    np.testing.assert_allclose(f, want, rtol=1e-6)
    assert f.max() <= 1.0


def test_ies_lights_get_no_lower_bound():
    """Lower bounds (De Bodt & Dutre 2008) treat an IES light as a spot: its
    profile can be 0 in any direction, so no node holding one is spot-free."""
    from lightcuts_core.fullvisibility import FullVisibility
    from lightcuts_core.lightforest import LightForest
    import dataclasses
    scene = _ies_room()
    forest = LightForest.build(scene, seed=0)
    tree = forest.omni_tree
    leaf = tree.node_light >= 0
    with_ies = FullVisibility(scene, forest, 1e-4).spot_free[:tree.node_rep.shape[0]]
    without = FullVisibility(dataclasses.replace(scene, ies_omni=None), forest, 1e-4).spot_free[
        :tree.node_rep.shape[0]]
    has_profile = scene.ies_omni.profile[tree.node_light[leaf]] >= 0
    assert not with_ies[leaf][has_profile].any()
    assert without[leaf][has_profile].all()
    np.testing.assert_array_equal(with_ies[leaf][~has_profile], without[leaf][~has_profile])


def test_worker_processes_render_the_profiles():
    """The scene's profiles reach the worker processes (pickled with the
    scene): the same image as in threads."""
    from lightcuts_core.render import Renderer, RenderSettings
    scene = _ies_room()
    renderer = Renderer(scene)
    try:
        kw = dict(error=0.02, block_cuts=False, visibility_grid=False, threads=2, tile_size=16)
        threads = renderer.render(RenderSettings(processes=False, **kw)).radiance
        procs = renderer.render(RenderSettings(processes=True, **kw)).radiance
    finally:
        renderer.close()
    np.testing.assert_allclose(procs, threads, rtol=1e-6, atol=1e-7)
