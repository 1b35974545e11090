"""The fast paths of eval_mg (shading._eval_mg_fast: omni and oriented
lights, in blocks) and shadow.shadowed_mg against the general (R,3) code,
bit for bit: the float32 margins of bounds.py are proved for the general
code's order of operations, and the renderer and the exact reference must
see the same shadow rays."""

import types

import numpy as np
import pytest

from lightcuts_core import shading, shadow
from lightcuts_core.shading import ShadingPoints
from lightcuts_core.timing import PhaseTimer


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


def random_points(rng, p=300):
    """Points in a 2 m box: diffuse, glossy (exponents 0 .. 10^4), black,
    normals random (so many lights lie behind them)."""
    n = _unit(rng, p)
    wo = _unit(rng, p)
    wo *= np.sign((wo * n).sum(1, keepdims=True)).astype(np.float32)
    diffuse = rng.uniform(0, 0.9, (p, 3)).astype(np.float32)
    diffuse[rng.random(p) < 0.05] = 0
    specular = np.zeros((p, 3), np.float32)
    glossy = rng.random(p) < 0.5
    specular[glossy] = rng.uniform(0, 0.5, (glossy.sum(), 3))
    exponent = rng.choice([0.0, 1.0, 7.5, 50.0, 1e4], p).astype(np.float32)
    return ShadingPoints(rng.uniform(0, 2, (p, 3)).astype(np.float32), n, n.copy(), wo,
                         diffuse, specular, exponent)


def random_lights(rng, points, n=200, n_vpl=80, clamp=0.3):
    """Omni lights (a third spots, blend 0 or soft, axes random) and
    oriented lights (the last n_vpl VPLs, clamped at ``clamp``; normals
    random, so half face away); a few of each exactly at a shading point."""
    pos = rng.uniform(-0.5, 2.5, (n, 3)).astype(np.float32)
    pos[:5] = points.position[:5]
    cos_half = np.full(n, -2.0, np.float32)
    spot = rng.random(n) < 1 / 3
    cos_half[spot] = np.cos(rng.uniform(0.1, 1.5, spot.sum()))
    blend = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0, 1, n)).astype(np.float32)
    opos = rng.uniform(-0.5, 2.5, (n, 3)).astype(np.float32)
    opos[-5:] = points.position[5:10]  # VPLs at shading points
    opos[:3] = points.position[10:13]  # direct oriented lights at shading points
    return types.SimpleNamespace(
        omni_position=pos, omni_spot_axis=_unit(rng, n), omni_spot_cos_half=cos_half,
        omni_spot_blend=blend, oriented_position=opos, oriented_normal=_unit(rng, n),
        n_vpl=n_vpl, vpl_clamp=clamp)


def bits(a):
    return np.ascontiguousarray(a, np.float32).view(np.uint32)


def assert_same_bits(fast, general):
    for f, g in zip(fast, general):
        assert f.dtype == g.dtype == np.float32 and f.shape == g.shape
        np.testing.assert_array_equal(bits(f), bits(g))


def assert_fast_is_general(kind, points, pt, lights, light, general_lights=None):
    """_eval_mg_fast(lights) == _eval_mg_general(general_lights or lights), bit for bit."""
    assert_same_bits(shading._eval_mg_fast(kind, points, pt, lights, light),
                     shading._eval_mg_general(kind, points, pt, general_lights or lights, light))


@pytest.fixture(params=[0, 1, 2])
def case(request):
    rng = np.random.default_rng(request.param)
    points = random_points(rng)
    lights = random_lights(rng, points)
    return rng, points, lights


@pytest.mark.parametrize("kind", ["omni", "oriented"])
@pytest.mark.parametrize("chunk", [shading.EVAL_CHUNK, 1000])
def test_fast_path_equals_general_bit_for_bit(case, kind, chunk, monkeypatch):
    rng, points, lights = case
    monkeypatch.setattr(shading, "EVAL_CHUNK", chunk)
    r = 5000
    pt = rng.integers(0, len(points), r).astype(np.int32)
    light = rng.integers(0, 200, r).astype(np.int32)
    # every light at each of the first 13 points (lights sit exactly there)
    pt[:13 * 200] = np.repeat(np.arange(13), 200)
    light[:13 * 200] = np.tile(np.arange(200), 13)
    fast = shading._eval_mg_fast(kind, points, pt, lights, light)
    general = shading._eval_mg_general(kind, points, pt, lights, light)
    assert_same_bits(fast, general)
    assert_same_bits(shading.eval_mg(kind, points, pt, lights, light), general)
    mg = fast[0]
    assert (mg > 0).any() and (mg == 0).all(axis=1).any()  # lit and unlit pairs both occur


@pytest.mark.parametrize("kind", ["omni", "oriented"])
def test_fast_path_without_point_index(case, kind, monkeypatch):
    rng, points, lights = case
    monkeypatch.setattr(shading, "EVAL_CHUNK", 128)  # slices of the point tables
    light = rng.integers(0, 200, len(points))
    assert_fast_is_general(kind, points, None, lights, light)


def test_vpl_cases_without_clamp_and_without_vpls(case):
    rng, points, lights = case
    pt = rng.integers(0, len(points), 3000)
    light = rng.integers(0, 200, 3000)
    for n_vpl, clamp in ((80, 0.0), (0, 0.3), (200, 1.5)):
        lights = types.SimpleNamespace(**{**vars(lights), "n_vpl": n_vpl, "vpl_clamp": clamp})
        assert_fast_is_general("oriented", points, pt, lights, light)


def test_lights_as_a_dict(case):
    rng, points, lights = case
    pt = rng.integers(0, len(points), 2000)
    light = rng.integers(0, 200, 2000)
    as_dict = dict(vars(lights))
    for kind in ("omni", "oriented"):
        assert_fast_is_general(kind, points, pt, as_dict, light, general_lights=lights)


def test_light_table_cache_follows_replaced_arrays(case):
    rng, points, lights = case
    pt = rng.integers(0, len(points), 2000)
    light = rng.integers(0, 200, 2000)
    lights._light_tables = {}  # (the cache field a Scene has)
    shading.eval_mg("omni", points, pt, lights, light)
    assert lights._light_tables  # cached
    lights.omni_position = lights.omni_position + np.float32(0.25)
    assert_same_bits(shading.eval_mg("omni", points, pt, lights, light),
                     shading._eval_mg_general("omni", points, pt, lights, light))


class FakeTracer:
    """Blocks a ray by a hash of its bits and records every ray."""

    def __init__(self):
        self.rays = []

    def occluded(self, origin, direction, tfar, threads=None):
        self.rays.append((bits(origin).copy(), bits(direction).copy(), bits(tfar).copy()))
        h = bits(origin).sum(1, dtype=np.uint64) + bits(direction).sum(1, dtype=np.uint64)
        return (h % np.uint64(3)) == 0


def shadowed_mg_reference(kind, points, pt, light, scene, tracer, offset_scale, known_visible=None):
    """shadow.shadowed_mg as plain (R,3) code on the general eval_mg."""
    if kind == "directional":
        mg, wi, dist = shading.eval_mg(kind, points, pt, scene, light)
    else:
        mg, wi, dist = shading._eval_mg_general(kind, points, pt, scene, light)
    lit = mg[:, 0] + mg[:, 1] + mg[:, 2] > 0
    if known_visible is not None:
        lit &= ~known_visible
    lit = np.flatnonzero(lit)
    if lit.size == 0:
        return np.zeros_like(mg), pt[:0]
    # eps_i = 2 (max_c |x_i,c| 2^-23) + offset_scale at the start, and at the
    # light end the same of the kind's largest |y_c| (docs/ACCURACY.md)
    eps = np.abs(points.position).max(1) * np.float32(2 * 2.0 ** -23) + np.float32(offset_scale)
    origin = points.geo_normal * eps[:, None]
    origin += points.position
    if kind == "directional":
        tfar = dist[lit] - np.float32(0)
    else:
        y_max = float(np.abs(getattr(scene, f"{kind}_position")).max())
        tfar = dist[lit] - np.float32(y_max * 2 * 2.0 ** -23 + float(offset_scale))
        tfar -= eps[pt[lit]]
    if kind == "directional":
        tfar[~np.isfinite(tfar)] = np.float32(1e30)
    blocked = tracer.occluded(origin[pt[lit]], wi[lit], tfar)
    mg[lit[blocked]] = 0
    return mg, pt[lit]


@pytest.mark.parametrize("kind", ["omni", "oriented", "directional"])
@pytest.mark.parametrize("visible", [False, True])
def test_shadowed_mg_equals_reference(case, kind, visible):
    rng, points, lights = case
    lights.directional_direction = _unit(rng, 200)
    r = 4000
    pt = rng.integers(0, len(points), r).astype(np.int32)
    light = rng.integers(0, 200, r).astype(np.int32)
    known_visible = rng.random(r) < 0.3 if visible else None
    offset = np.float32(1e-4)
    t_fast, t_ref = FakeTracer(), FakeTracer()
    mgv, traced = shadow.shadowed_mg(kind, points, pt, light, lights, t_fast, offset, PhaseTimer(),
                                     known_visible)
    mgv_ref, traced_ref = shadowed_mg_reference(kind, points, pt, light, lights, t_ref, offset,
                                                known_visible)
    np.testing.assert_array_equal(bits(mgv), bits(mgv_ref))
    np.testing.assert_array_equal(traced, traced_ref)
    assert len(t_fast.rays) == len(t_ref.rays) == 1
    for a, b in zip(t_fast.rays[0], t_ref.rays[0]):
        np.testing.assert_array_equal(a, b)
    assert (mgv > 0).any() and 0 < len(traced) < r


def test_shadowed_mg_all_lit_and_none_lit(case):
    """The all-lit shortcut (no gathers) and the nothing-lit early return."""
    rng, points, lights = case
    # one light straight above every point, on its normal: every pair is lit
    n = len(points)
    above = types.SimpleNamespace(**{**vars(lights), "omni_position": points.position + points.normal,
                                     "omni_spot_cos_half": np.full(n, -2.0, np.float32)})
    black = ShadingPoints(points.position, points.normal, points.geo_normal, points.wo,
                          np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32), points.exponent)
    pt = np.arange(n, dtype=np.int32)
    lit_points = ShadingPoints(points.position, points.normal, points.geo_normal, points.wo,
                               np.maximum(points.diffuse, np.float32(0.1)), points.specular, points.exponent)
    for pts in (lit_points, black):
        t_fast, t_ref = FakeTracer(), FakeTracer()
        mgv, traced = shadow.shadowed_mg("omni", pts, pt, pt, above, t_fast, 1e-4, PhaseTimer())
        mgv_ref, traced_ref = shadowed_mg_reference("omni", pts, pt, pt, above, t_ref, 1e-4)
        np.testing.assert_array_equal(bits(mgv), bits(mgv_ref))
        np.testing.assert_array_equal(traced, traced_ref)
        assert len(traced) == (n if pts is lit_points else 0)


def mapped_points(rng, points, fraction):
    """The points with a fraction of them normal-mapped: their shading
    normal tilted up to 40 degrees off the interpolated one (the given
    normal becomes the smooth normal), diffuse and Phong-glossy alike."""
    p = len(points)
    n = points.normal
    t = _unit(rng, p)
    t -= (t * n).sum(1, keepdims=True) * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    tilt = np.radians(rng.uniform(0, 40, p))[:, None]
    mapped = (np.cos(tilt) * n + np.sin(tilt) * t).astype(np.float32)
    mapped /= np.linalg.norm(mapped, axis=1, keepdims=True)
    shading_n = np.where((rng.random(p) < fraction)[:, None], mapped, n).astype(np.float32)
    return ShadingPoints(points.position, shading_n, points.geo_normal, points.wo, points.diffuse,
                         points.specular, points.exponent, smooth_normal=n.copy())


@pytest.mark.parametrize("fraction", [0.3, 1.0])  # (bump_rows' sparse path; the table with the albedo)
@pytest.mark.parametrize("kind", ["omni", "oriented"])
def test_fast_path_equals_general_with_normal_maps(case, kind, fraction, monkeypatch):
    """Normal-mapped points (the bump shadowing term on the diffuse lobe,
    its validity on the glossy one): fast == general bit for bit, with a
    point index and on slices of the point tables."""
    rng, points, lights = case
    points = mapped_points(rng, points, fraction)
    assert points.mapped.mean() > fraction / 2 and points.glossy.any()
    r = 5000
    pt = rng.integers(0, len(points), r).astype(np.int32)
    light = rng.integers(0, 200, r).astype(np.int32)
    for chunk in (shading.EVAL_CHUNK, 1000):
        monkeypatch.setattr(shading, "EVAL_CHUNK", chunk)
        fast = shading._eval_mg_fast(kind, points, pt, lights, light)
        assert_same_bits(fast, shading._eval_mg_general(kind, points, pt, lights, light))
    monkeypatch.setattr(shading, "EVAL_CHUNK", 128)
    assert_fast_is_general(kind, points, None, lights, rng.integers(0, 200, len(points)))
    # the term is applied: the mapped pairs differ from the same points unmapped
    plain = ShadingPoints(points.position, points.normal, points.geo_normal, points.wo, points.diffuse,
                          points.specular, points.exponent)
    m = points.mapped[pt]
    assert (fast[0][m] < shading._eval_mg_fast(kind, plain, pt, lights, light)[0][m]).any()


@pytest.mark.parametrize("kind", ["omni", "oriented"])
@pytest.mark.parametrize("fresnel", ["all", "constant", "no dielectric"])
def test_fast_path_equals_general_with_ggx(kind, fresnel):
    """GGX points (dielectric, metal, F82-tinted and constant Fresnel): the
    fast path (shading._ggx_lobe: the rows gathered from the column-major
    ggx_columns, Fresnel terms the batch lacks skipped) == the general one
    (row gathers, every term) bit for bit; ggx_terms names the batch's terms."""
    from test_microfacet import ggx_points
    rng = np.random.default_rng(7)
    points = ggx_points(rng, 400)
    if fresnel != "all":
        ggx = points.ggx.copy()
        ggx[:, 5:8] = 0 if fresnel == "constant" else ggx[:, 5:8]
        ggx[:, 8:11] = 0
        ggx[:, 11:14] = 0 if fresnel == "constant" else ggx[:, 11:14]
        points = ShadingPoints(points.position, points.normal, points.geo_normal, points.wo, points.diffuse,
                               points.specular, points.exponent, ggx=ggx)
    expected = {"all": (True, True, True), "constant": (False, False, False), "no dielectric": (True, False, True)}
    assert shading.ggx_terms(points) == expected[fresnel]
    lights = random_lights(rng, points)
    r = 20000
    pt = rng.integers(0, len(points), r).astype(np.int32)
    light = rng.integers(0, 200, r).astype(np.int32)
    fast = shading._eval_mg_fast(kind, points, pt, lights, light)
    assert_same_bits(fast, shading._eval_mg_general(kind, points, pt, lights, light))
    assert (fast[0][points.ggx_lobe[pt]] > 0).mean() > 0.2  # (the lobe is evaluated, not all 0)
