"""Instant radiosity (lightcuts_core.instant_radiosity): energy conservation
against analytic fluxes, VPL orientation, bounces, counts, determinism, and
the indirect light of the VPLs against an independent one-bounce Monte Carlo
path tracer."""

import math

import numpy as np
import pytest

from lightcuts_core import instant_radiosity as ir
from lightcuts_core.raytrace import Tracer
from lightcuts_core.scene import Scene, face_normals
from lightcuts_core.shading import LUMINANCE, ShadingPoints, eval_mg, orthonormal_basis, spot_factor

RHO = np.array([0.5, 0.6, 0.7])
HALF = 10.0          # the plane is the square [-HALF, HALF]^2 at z = 0
H = 1.0              # light height above the plane


# --------------------------------------------------------------------------
# scenes
# --------------------------------------------------------------------------
def make_scene(tris, mat, diffuse, **lights):
    tris = np.ascontiguousarray(tris, np.float32)
    fn = face_normals(tris)
    diffuse = np.asarray(diffuse, np.float32).reshape(-1, 3)
    m = diffuse.shape[0]
    return Scene(tri_vertices=tris, tri_normals=np.repeat(fn[:, None], 3, axis=1),
                 tri_material=np.asarray(mat, np.int32), mat_diffuse=diffuse,
                 mat_specular=np.zeros((m, 3), np.float32), mat_exponent=np.zeros(m, np.float32),
                 camera_to_world=np.eye(4), **lights).validate()


def plane_tris(half=HALF, flip_second=True):
    """Square [-half, half]^2 at z = 0; the second triangle wound the other
    way (so the normals must be flipped to the light's side)."""
    t0 = [[-half, -half, 0], [half, -half, 0], [half, half, 0]]
    t1 = [[-half, -half, 0], [half, half, 0], [-half, half, 0]]
    if flip_second:
        t1 = [t1[0], t1[2], t1[1]]
    return np.array([t0, t1])


def omni(position, intensity=(1.0, 2.0, 3.0), axis=(0, 0, -1), cos_half=-2.0, blend=0.0):
    return dict(omni_position=np.array([position], np.float32),
                omni_intensity=np.array([intensity], np.float32),
                omni_spot_axis=np.array([axis], np.float32),
                omni_spot_cos_half=np.array([cos_half], np.float32),
                omni_spot_blend=np.array([blend], np.float32))


def oriented(position, normal, intensity=(1.0, 2.0, 3.0)):
    return dict(oriented_position=np.array([position], np.float32),
                oriented_normal=np.array([normal], np.float32),
                oriented_intensity=np.array([intensity], np.float32))


def box_tris(lo=(0, 0, 0), hi=(1, 1, 1)):
    """Inside of an axis-aligned box: 12 triangles, material per face
    0: -x, 1: +x, 2: -y, 3: +y, 4: -z (floor), 5: +z (ceiling)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    bits = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float)
    corners = lo + bits * (hi - lo)
    quads = np.array([[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6],
                      [0, 1, 3, 2], [4, 5, 7, 6]])
    tris = corners[np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])]
    mat = np.concatenate([np.arange(6), np.arange(6)])
    return tris, mat


def _trapezoid(y, x):
    """Trapezoidal rule (numpy < 2 has no np.trapezoid)."""
    return float(((y[1:] + y[:-1]) * np.diff(x)).sum() / 2)


def lum(rgb):
    return np.asarray(rgb, np.float64) @ LUMINANCE.astype(np.float64)


def square_solid_angle(half, h):
    """Solid angle of the square [-half, half]^2 seen from height h above its
    centre: 4 atan(a^2 / (h sqrt(2 a^2 + h^2)))."""
    return 4.0 * math.atan(half * half / (h * math.sqrt(2 * half * half + h * h)))


def square_projected_solid_angle(half, h):
    """int cos(theta) dw over the same square = pi * (point-to-rectangle form
    factor), 4 corner rectangles A = B = half / h:
    F = 1/(2 pi) [A/sqrt(1+A^2) atan(B/sqrt(1+A^2)) + B/sqrt(1+B^2) atan(A/sqrt(1+B^2))]."""
    a = half / h
    s = math.sqrt(1 + a * a)
    f = (2 * a / s * math.atan(a / s)) / (2 * math.pi)
    return 4.0 * math.pi * f


def run(scene, n, **kw):
    tracer = Tracer(scene.tri_vertices, threads=2)
    try:
        return ir.generate_vpls(scene, tracer, n, **kw)
    finally:
        tracer.close()


# --------------------------------------------------------------------------
# energy conservation on analytic cases
# --------------------------------------------------------------------------
def test_projected_solid_angle_formula():
    # midpoint quadrature of int h^2 / r^4 dA
    n = 2000
    x = (np.arange(n) + 0.5) / n * 2 * HALF - HALF
    xx, yy = np.meshgrid(x, x)
    quad = (H * H / (xx * xx + yy * yy + H * H) ** 2).sum() * (2 * HALF / n) ** 2
    assert square_projected_solid_angle(HALF, H) == pytest.approx(quad, rel=1e-5)


def test_point_light_above_plane_conserves_energy():
    intensity = np.array([1.0, 2.0, 3.0])
    scene = make_scene(plane_tris(), [0, 0], RHO, **omni([0, 0, H], intensity))
    vpls = run(scene, 60000, seed=1)
    # flux hitting the plane = I * Omega(square); VPLs carry rho of it
    expected = RHO * intensity * square_solid_angle(HALF, H)
    np.testing.assert_allclose(vpls.power.sum(0) / expected, 1.0, atol=0.01)
    np.testing.assert_allclose(vpls.emitted_power, 4 * math.pi * intensity, rtol=1e-6)
    assert np.all(vpls.bounce == 1)


def test_oriented_light_facing_down_conserves_energy():
    intensity = np.array([2.0, 1.0, 0.5])
    scene = make_scene(plane_tris(), [0, 0], RHO, **oriented([0, 0, H], [0, 0, -1], intensity))
    vpls = run(scene, 40000, seed=2)
    expected = RHO * intensity * square_projected_solid_angle(HALF, H)   # I int cos dw
    np.testing.assert_allclose(vpls.power.sum(0) / expected, 1.0, atol=0.01)
    np.testing.assert_allclose(vpls.emitted_power, math.pi * intensity, rtol=1e-6)


def test_directional_light_conserves_energy():
    theta = math.radians(30)
    d = np.array([math.sin(theta), 0.0, math.cos(theta)])      # towards the light
    e = np.array([3.0, 2.0, 1.0])
    scene = make_scene(plane_tris(), [0, 0], RHO,
                       directional_direction=d[None].astype(np.float32),
                       directional_irradiance=e[None].astype(np.float32))
    vpls = run(scene, 40000, seed=3)
    # flux through the plane = E * area * cos(theta)
    expected = RHO * e * (2 * HALF) ** 2 * math.cos(theta)
    np.testing.assert_allclose(vpls.power.sum(0) / expected, 1.0, atol=0.01)
    radius = 0.5 * scene.diagonal()
    np.testing.assert_allclose(vpls.emitted_power, e * math.pi * radius ** 2, rtol=1e-5)
    assert np.all(vpls.normal[:, 2] > 0.999)


def test_spot_solid_angle_matches_numeric_integral():
    c = np.linspace(-1, 1, 400001)
    for cos_half, blend in [(-2.0, 0.0), (0.5, 0.0), (0.7, 0.3), (-0.2, 1.0), (0.95, 0.6)]:
        spot = spot_factor(c.astype(np.float32), np.full(c.size, cos_half, np.float32),
                           np.full(c.size, blend, np.float32)).astype(np.float64)
        numeric = 2 * math.pi * _trapezoid(spot, c)
        assert ir.spot_solid_angle(np.array([cos_half]), np.array([blend]))[0] == pytest.approx(
            numeric, rel=2e-4)


@pytest.mark.parametrize("blend", [0.0, 0.5])
def test_spot_light_cone_inside_plane_conserves_energy(blend):
    # half angle 60 deg at h = 1: the cone's footprint (radius 1.73) lies
    # inside the plane, so all of the spot's power I * Omega hits it
    cos_half = 0.5
    intensity = np.array([1.0, 1.0, 2.0])
    scene = make_scene(plane_tris(), [0, 0], RHO,
                       **omni([0, 0, H], intensity, axis=(0, 0, -1), cos_half=cos_half, blend=blend))
    vpls = run(scene, 20000, seed=4)
    omega = 2 * math.pi * (1 - cos_half) * (1 - blend / 2)
    np.testing.assert_allclose(vpls.emitted_power, intensity * omega, rtol=1e-6)
    np.testing.assert_allclose(vpls.power.sum(0) / (RHO * intensity * omega), 1.0, atol=1e-3)
    # the sampled directions follow the spot profile: radial density of the
    # hit points, r = tan(theta): compare the inner fraction with the
    # analytic mass of the spot over cos(theta) >= cos(30 deg)
    r = np.linalg.norm(vpls.position[:, :2], axis=1)
    inner = float((r < math.tan(math.radians(30))).mean())
    c = np.linspace(cos_half, 1, 200001)
    spot = spot_factor(c.astype(np.float32), np.full(c.size, cos_half, np.float32),
                       np.full(c.size, blend, np.float32)).astype(np.float64)
    want = _trapezoid(spot * (c > math.cos(math.radians(30))), c) / _trapezoid(spot, c)
    assert inner == pytest.approx(want, abs=0.01)


def test_mixed_lights_in_closed_box_reflect_rho_of_all_power():
    tris, mat = box_tris()
    rho = np.full((6, 3), 0.6)
    lights = {}
    o = omni([0.3, 0.4, 0.6], (1, 2, 1))
    s = omni([0.6, 0.5, 0.8], (3, 1, 1), axis=(0, 0.6, -0.8), cos_half=0.6, blend=0.4)
    for k in o:
        lights[k] = np.concatenate([o[k], s[k]])
    lights.update(oriented([0.5, 0.5, 0.999], [0, 0, -1], (0.5, 0.5, 4)))
    scene = make_scene(tris, mat, rho, **lights)
    vpls = run(scene, 30000, seed=5)
    # every particle hits (closed box): VPL power = rho * emitted power
    powers = ir.light_powers(scene)
    emitted = sum(p.sum(0) for p in powers.values())
    np.testing.assert_allclose(vpls.emitted_power, emitted)
    assert lum(vpls.power.sum(0)) == pytest.approx(0.6 * lum(emitted), rel=1e-4)
    np.testing.assert_allclose(vpls.power.sum(0) / (0.6 * emitted), 1.0, atol=0.01)
    kinds = vpls.stats["particles_per_kind"]
    assert kinds["omni"] > 0 and kinds["oriented"] > 0 and kinds["directional"] == 0
    # the share of particles of each group follows the luminance of its power
    share = kinds["oriented"] / vpls.stats["n_particles"]
    assert share == pytest.approx(lum(powers["oriented"].sum(0)) / lum(emitted), abs=0.01)


# --------------------------------------------------------------------------
# orientation, bounces, counts, determinism, black surfaces
# --------------------------------------------------------------------------
@pytest.mark.parametrize("z", [H, -H])
def test_vpl_normals_face_the_light(z):
    scene = make_scene(plane_tris(), [0, 0], RHO, **omni([0, 0, z]))
    vpls = run(scene, 5000)
    assert len(vpls) > 1000
    np.testing.assert_allclose(vpls.normal[:, 2], math.copysign(1, z), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(vpls.normal, axis=1), 1, atol=1e-6)
    assert np.abs(vpls.position[:, 2]).max() < 1e-5
    assert vpls.position.dtype == np.float32 and vpls.intensity.dtype == np.float32
    assert vpls.bounce.dtype == np.int8


@pytest.mark.parametrize("roulette", [True, False])
def test_second_bounce_carries_rho_times_first_in_closed_box(roulette):
    tris, mat = box_tris()
    rho = 0.5
    scene = make_scene(tris, mat, np.full((6, 3), rho), **omni([0.4, 0.5, 0.7], (1, 1, 1)))
    vpls = run(scene, 40000, bounces=2, seed=6, russian_roulette=roulette)
    first = vpls.power[vpls.bounce == 1].sum(0)
    second = vpls.power[vpls.bounce == 2].sum(0)
    np.testing.assert_allclose(first, rho * vpls.emitted_power, rtol=1e-3)
    np.testing.assert_allclose(second / (rho * first), 1.0, atol=0.03)
    n1, n2 = (vpls.bounce == 1).sum(), (vpls.bounce == 2).sum()
    # roulette continues a fraction max(rho) of the paths
    assert n2 / n1 == pytest.approx(rho if roulette else 1.0, abs=0.02)
    assert len(vpls) == pytest.approx(40000, rel=0.03)


def test_vpl_count_near_target():
    # an open plane: about 45% of the particles hit it
    scene = make_scene(plane_tris(), [0, 0], RHO, **omni([0, 0, H]))
    for target in (1000, 8000, 30000):
        vpls = run(scene, target)
        assert len(vpls) == pytest.approx(target, rel=0.05)
        assert vpls.stats["n_vpls"] == len(vpls)
        assert vpls.stats["n_particles"] == pytest.approx(target / 0.455, rel=0.1)
    # three bounces in a box
    tris, mat = box_tris()
    scene = make_scene(tris, mat, np.full((6, 3), 0.7), **omni([0.5, 0.5, 0.5]))
    vpls = run(scene, 10000, bounces=3)
    assert len(vpls) == pytest.approx(10000, rel=0.05)
    assert set(np.unique(vpls.bounce)) == {1, 2, 3}


def test_deterministic_for_a_seed():
    tris, mat = box_tris()
    scene = make_scene(tris, mat, np.full((6, 3), 0.5), **omni([0.4, 0.5, 0.7]))
    a = run(scene, 3000, bounces=2, seed=11)
    b = run(scene, 3000, bounces=2, seed=11)
    c = run(scene, 3000, bounces=2, seed=12)
    for name in ("position", "normal", "intensity", "bounce"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.position.shape != c.position.shape or not np.array_equal(a.position, c.position)


def test_black_surfaces_give_no_vpl_power():
    tris, mat = box_tris()
    scene = make_scene(tris, mat, np.zeros((6, 3)), **omni([0.4, 0.5, 0.7]))
    vpls = run(scene, 2000, bounces=2)
    assert vpls.power.sum() == 0
    assert len(vpls) == 0
    assert vpls.stats["per_bounce"][0]["hits"] > 0


def test_a_partly_covering_sheet_scatters_alpha_and_passes_the_rest():
    """Blender's alpha: a sheet of coverage a over the plane scatters
    rho_s a of the flux reaching it and lets (1 - a) through, straight on,
    to the plane below (as Cycles' transparent bounces). Before, the
    (1 - a) part was absorbed: the plane received no VPLs."""
    a, rho_s, intensity = 0.25, np.array([0.4, 0.3, 0.2]), np.array([1.0, 2.0, 3.0])
    sheet = plane_tris() + np.array([0, 0, H / 2])
    tris = np.concatenate([plane_tris(), sheet])
    scene = make_scene(tris, [0, 0, 1, 1], np.stack([RHO, rho_s]), **omni([0, 0, H], intensity))
    scene.mat_alpha = np.array([1.0, a], np.float32)
    vpls = run(scene, 60000, seed=3)
    on_sheet = vpls.position[:, 2] > H / 4
    # the sheet (height H / 2 under the light) covers the plane's cone
    np.testing.assert_allclose(vpls.power[on_sheet].sum(0) / (rho_s * a * intensity * square_solid_angle(HALF, H / 2)),
                               1.0, atol=0.015)
    np.testing.assert_allclose(vpls.power[~on_sheet].sum(0) / (RHO * (1 - a) * intensity
                                                               * square_solid_angle(HALF, H)), 1.0, atol=0.015)
    assert np.all(vpls.bounce == 1)       # a transparent bounce is no diffuse one


def test_no_vpls_for_zero_target_or_escaping_light():
    scene = make_scene(plane_tris(), [0, 0], RHO, **omni([0, 0, H]))
    assert len(run(scene, 0)) == 0
    # a spot pointing up away from the plane: everything escapes
    scene = make_scene(plane_tris(), [0, 0], RHO, **omni([0, 0, H], axis=(0, 0, 1), cos_half=0.5))
    vpls = run(scene, 500)
    assert len(vpls) == 0 and vpls.stats["n_particles"] <= 64 * 500


# --------------------------------------------------------------------------
# the indirect light against a one-bounce path tracer
# --------------------------------------------------------------------------
CORNELL_RHO = np.array([[0.63, 0.06, 0.05],    # -x red
                        [0.14, 0.45, 0.09],    # +x green
                        [0.7, 0.7, 0.7],       # -y
                        [0.7, 0.7, 0.7],       # +y
                        [0.7, 0.7, 0.7],       # floor
                        [0.7, 0.7, 0.7]])      # ceiling
LIGHT = np.array([0.5, 0.45, 0.85])
# points away from corners: (position, inward normal)
POINTS = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [1.0, 0.4, 0.4], [0.5, 1.0, 0.6],
                   [0.35, 0.6, 1.0]])
NORMALS = np.array([[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, -1, 0], [0, 0, -1]], float)


def _hit_frame(scene, tracer, origin, direction):
    hits = tracer.intersect(origin, direction)
    assert np.all(hits.tri >= 0)
    y = origin + hits.t[:, None].astype(np.float64) * direction
    n = face_normals(scene.tri_vertices)[hits.tri].astype(np.float64)
    n[(n * direction).sum(1) > 0] *= -1
    return y, n, scene.mat_diffuse[scene.tri_material[hits.tri]].astype(np.float64)


def path_traced_indirect(scene, tracer, x, nx, rho_x, intensity, n_dir, rng):
    """One-bounce indirect radiance at x (RGB): rho_x * E_cos[L_direct(y)],
    directions cosine-distributed about nx, L_direct(y) = rho_y / pi * I *
    cos_y / r^2 * V(y, light)."""
    u = rng.random((2, n_dir))
    r, phi = np.sqrt(u[0]), 2 * math.pi * u[1]
    t, b = orthonormal_basis(np.ascontiguousarray(np.broadcast_to(nx, (n_dir, 3)), np.float64))
    w = (r * np.cos(phi))[:, None] * t + (r * np.sin(phi))[:, None] * b + np.sqrt(1 - u[0])[:, None] * nx
    origin = np.broadcast_to(x + 1e-5 * nx, (n_dir, 3))
    y, ny, rho_y = _hit_frame(scene, tracer, origin, w)
    to_l = LIGHT - y
    dist = np.linalg.norm(to_l, axis=1)
    to_l /= dist[:, None]
    cos_y = np.maximum((ny * to_l).sum(1), 0)
    blocked = tracer.occluded(y + 1e-5 * ny, to_l, dist - 2e-5)
    l_direct = rho_y / math.pi * intensity * (cos_y / dist ** 2 * ~blocked)[:, None]
    return rho_x * l_direct.mean(0), rho_x * l_direct.std(0) / math.sqrt(n_dir)


def vpl_indirect(scene, tracer, vpls, x, nx, rho_x):
    """sum over VPLs of M * G * V * J at the points (eval_mg with the VPLs as
    the oriented group), no clamping."""
    p = x.shape[0]
    pts = ShadingPoints(x, nx, nx, nx, rho_x, np.zeros((p, 3)), np.zeros(p))
    vs = ir.vpl_scene(scene, vpls)
    pt = np.repeat(np.arange(p), len(vpls))
    li = np.tile(np.arange(len(vpls)), p)
    mg, wi, dist = eval_mg("oriented", pts, pt, vs, li)
    off = np.float32(1e-5)
    blocked = tracer.occluded(pts.position[pt] + off * pts.normal[pt], wi, dist - 2 * off)
    contrib = mg.astype(np.float64) * vs.oriented_intensity[li] * ~blocked[:, None]
    return np.add.reduceat(contrib, np.arange(0, p * len(vpls), len(vpls)), axis=0)


def test_indirect_light_matches_one_bounce_path_tracer():
    tris, mat = box_tris()
    intensity = np.array([1.0, 1.0, 1.0])
    scene = make_scene(tris, mat, CORNELL_RHO, **omni(LIGHT, intensity))
    tracer = Tracer(scene.tri_vertices, threads=2)
    try:
        vpls = ir.generate_vpls(scene, tracer, 60000, bounces=1, seed=7)
        rho_x = CORNELL_RHO[[4, 0, 1, 3, 5]]
        got = vpl_indirect(scene, tracer, vpls, POINTS, NORMALS, rho_x)
        rng = np.random.default_rng(3)
        for k in range(len(POINTS)):
            want, err = path_traced_indirect(scene, tracer, POINTS[k], NORMALS[k], rho_x[k],
                                             intensity, 200000, rng)
            assert lum(err) < 0.01 * lum(want)
            assert lum(got[k]) == pytest.approx(lum(want), rel=0.03), k
            np.testing.assert_allclose(got[k], want, rtol=0.05)
    finally:
        tracer.close()


# --------------------------------------------------------------------------
# clamping
# --------------------------------------------------------------------------
def test_clamped_energy_fraction():
    tris, mat = box_tris()
    scene = make_scene(tris, mat, CORNELL_RHO, **omni(LIGHT, (1, 1, 1)))
    tracer = Tracer(scene.tri_vertices, threads=2)
    try:
        vpls = ir.generate_vpls(scene, tracer, 3000, seed=8)
        rho_x = CORNELL_RHO[[4, 0, 1, 3, 5]]
        x = POINTS.copy()
        x[0] = [0.05, 0.05, 0.0]          # near a corner: clamping bites
        frac0 = ir.clamped_energy_fraction(x, NORMALS, rho_x, vpls, tracer, 0.0)
        assert frac0 == 0.0
        d_min = ir.clamp_distance(vpls, scene)
        assert d_min == pytest.approx(0.02 * math.sqrt(3))
        assert ir.clamp_distance(vpls, scene, mode="spacing") == pytest.approx(
            math.sqrt(6 / len(vpls)), rel=1e-6)
        fracs = [ir.clamped_energy_fraction(x, NORMALS, rho_x, vpls, tracer, d, block_pairs=1000, far_vpls=0)
                 for d in (0.1, 0.2, 0.5)]
        assert 0 < fracs[0] < fracs[1] < fracs[2] < 1
        # brute force: every pair through eval_mg (exact) and the clamped G
        pts = ShadingPoints(x, NORMALS, NORMALS, NORMALS, rho_x, np.zeros((5, 3)), np.zeros(5))
        vs = ir.vpl_scene(scene, vpls)
        pt = np.repeat(np.arange(5), len(vpls))
        li = np.tile(np.arange(len(vpls)), 5)
        mg, wi, dist = eval_mg("oriented", pts, pt, vs, li)
        off = np.float32(1e-4 * math.sqrt(3))
        blocked = tracer.occluded(pts.position[pt] + off * pts.normal[pt], wi, dist - 2 * off)
        c = lum(mg.astype(np.float64) * vs.oriented_intensity[li]) * ~blocked
        d2 = dist.astype(np.float64) ** 2
        want = (c * (1 - d2 / np.maximum(d2, 0.2 ** 2))).sum() / c.sum()
        assert fracs[1] == pytest.approx(want, rel=1e-3)
        # far pairs sampled (one VPL in s = 4, weighted by s): the removed
        # light exact, the total exact summed over the s offsets
        exact_removed, exact_total = ir.clamped_energy_sums(x, NORMALS, rho_x, vpls, tracer, 0.2, far_vpls=0)
        assert exact_removed / exact_total == pytest.approx(want, rel=1e-3)
        s = -(-len(vpls) // 750)
        assert s == 4
        sums = [ir.clamped_energy_sums(x, NORMALS, rho_x, vpls, tracer, 0.2, block_pairs=1000,
                                       far_vpls=750, far_offset=o) for o in range(s)]
        for removed, total in sums:
            assert removed == pytest.approx(exact_removed, rel=1e-9)
            assert total != pytest.approx(exact_total, rel=1e-6)   # (a sample, not the sum)
            assert total == pytest.approx(exact_total, rel=0.1)
        assert np.mean([t for _, t in sums]) == pytest.approx(exact_total, rel=1e-6)
        # a clamp too small for the grid's int64 cell keys: the pairs of
        # every VPL filtered instead, the same sampled far pairs
        tiny = ir.clamped_energy_sums(x, NORMALS, rho_x, vpls, tracer, 1e-7, far_vpls=750)
        none = ir.clamped_energy_sums(x, NORMALS, rho_x, vpls, tracer, 0.0, far_vpls=750)
        assert tiny[0] == none[0] == 0.0
        assert tiny[1] == pytest.approx(none[1], rel=1e-12) and tiny[1] == pytest.approx(sums[0][1], rel=0.1)
        # the default (s = 2 here) within 3% of the exact fraction
        assert ir.clamped_energy_fraction(x, NORMALS, rho_x, vpls, tracer, 0.2) == pytest.approx(want, rel=0.03)
    finally:
        tracer.close()
