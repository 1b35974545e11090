"""A point light of radius 0.3 m (a sphere light, Soft Falloff off) against
Cycles 5.0.1 (tests/data/make_sphere_refs.py): soft shadows and the near
field, mean relative luminance error <= 2% and bias <= 0.5% over the lit
pixels (as tests/addon/test_cycles_match.py measures). The same scene with a
radius-0 light (the same scene rendered with a point) is measurably
different, so the test can fail. With Soft Falloff on, and spots of
radius > 0 (lightcuts_core.sphere_lights), the same measure against their
own references (tests/data/cycles_sphere_soft.exr, cycles_sphere_spot.exr)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

import check_units  # noqa: E402
from blender_scenes import cycles_reference  # noqa: E402
import sphere_scenes  # noqa: E402

MEAN_REL_ERR = 0.02
BIAS = 0.005


def _reference(name):
    return cycles_reference(f"cycles_{name}.exr", "make_sphere_refs.py")


def test_sphere_light_matches_cycles(addon):
    scene = sphere_scenes.build_sphere_scene()
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = 4096
    props.error = 0.005
    from blender_scenes import render_lightcuts
    record = render_lightcuts(scene)
    bpy.data.objects["PointWarm"].data.shadow_soft_size = 0.0     # the same scene with a point light
    as_point = render_lightcuts(scene)["result"].radiance.astype(np.float64)
    assert record["error"] is None, record["reports"]
    assert not [m for level, m in record["reports"] if "PointWarm" in m], record["reports"]
    assert record["scene"].n_oriented == 4096          # the sphere's lights
    img = record["result"].radiance.astype(np.float64)
    stats = check_units.compare(img, _reference("sphere"))
    point = check_units.compare(as_point, _reference("sphere"))
    print(f"sphere r=0.3: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
          f"95th percentile {100 * stats['p95_rel_err']:.2f}%; radius 0 instead: mean "
          f"{100 * point['mean_rel_err']:.2f}%, 95th percentile {100 * point['p95_rel_err']:.2f}%")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats
    assert point["p95_rel_err"] > 2 * stats["p95_rel_err"] and point["mean_rel_err"] > MEAN_REL_ERR / 2


def _matched(scene, name):
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = 4096
    props.error = 0.005
    from blender_scenes import render_lightcuts
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    return record, check_units.compare(record["result"].radiance.astype(np.float64), _reference(name))


def test_soft_falloff_matches_cycles(addon):
    """PointWarm with Soft Falloff on (Cycles' disk facing the shaded
    point, d^2/(d^2+r^2) near the light): <= 2% mean, bias <= 0.5%; the
    same light without it (a sphere) is measurably brighter than Cycles."""
    scene = sphere_scenes.build_sphere_scene(soft=True)
    record, stats = _matched(scene, "sphere_soft")
    assert not [m for level, m in record["reports"] if "PointWarm" in m], record["reports"]
    bpy.data.objects["PointWarm"].data.use_soft_falloff = False
    _, off = _matched(scene, "sphere_soft")
    print(f"sphere r=0.3 Soft Falloff: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias "
          f"{100 * stats['bias']:+.2f}%, 95th percentile {100 * stats['p95_rel_err']:.2f}%; Soft Falloff off "
          f"instead: mean {100 * off['mean_rel_err']:.2f}%, bias {100 * off['bias']:+.2f}%")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats
    assert off["bias"] > 2 * abs(stats["bias"]) and off["bias"] > BIAS, off


def _floor_distance(record, centre):
    """(H, W) distance from the light's centre to where each pixel centre's
    camera ray meets the floor plane z = 0 (inf where it does not)."""
    from lightcuts_core import camera
    s = record["scene"]
    py, px = np.mgrid[0:s.height, 0:s.width]
    o, d = camera.generate_rays(s, px.ravel() + 0.5, py.ravel() + 0.5)
    t = -o[:, 2] / np.minimum(d[:, 2], -1e-9)
    p = o + t[:, None] * d
    dist = np.linalg.norm(p - np.asarray(centre), axis=1)
    return np.where(d[:, 2] < 0, dist, np.inf).reshape(s.height, s.width)


def _horizon_render(patch=None, build=None):
    """Lightcuts' render record of build() (default: the sphere through the
    floor), 1 spp, error 0.5%, in this process, with the sphere_lights
    attributes patch {name: value} set during the render."""
    from blender_scenes import render_lightcuts
    from lightcuts_core import sphere_lights
    scene = (build or sphere_scenes.build_sphere_horizon_scene)()
    scene.render.engine = "LIGHTCUTS"
    props = scene.lightcuts
    props.spp, props.light_budget, props.error, props.use_processes = 1, 4096, 0.005, False
    saved = {name: getattr(sphere_lights, name) for name in (patch or {})}
    try:
        for name, value in (patch or {}).items():
            setattr(sphere_lights, name, value)
        record = render_lightcuts(scene)
    finally:
        for name, value in saved.items():
            setattr(sphere_lights, name, value)
    assert record["error"] is None, record["reports"]
    return record


def _horizon_comparison(ref_name, render, centre):
    """A horizon scene rendered (render()) against its Cycles reference:
    (record, dc (H,W) floor distance to the light's centre, yr (H,W) the
    reference's luminance, lit (H,W) the lit pixels outside 1.1 r, ring
    (H,W) those of them within 1 m, rel(record) -> (|relative error| (H,W),
    bias over lit))."""
    ref = _reference(ref_name)
    record = render()
    dc = _floor_distance(record, centre)
    lum = check_units.LUMINANCE
    yr = ref @ lum
    lit = (yr > 0.01 * yr.mean()) & (dc > 1.1 * sphere_scenes.RADIUS)
    ring = lit & (dc < 1.0)

    def rel(rec):
        y = rec["result"].radiance.astype(np.float64) @ lum
        return np.abs(y - yr) / np.maximum(yr, 1e-12), (y[lit] - yr[lit]).sum() / yr[lit].sum()

    return record, dc, yr, lit, ring, rel


def test_soft_falloff_on_the_horizon_matches_cycles(addon):
    """PointWarm alone with Soft Falloff, r 0.3 m, its centre 0.1 m above
    the floor (sphere_scenes.build_sphere_horizon_scene): the sphere
    crosses the floor, so on every floor point part of it is below the
    horizon (sphere_lights.horizon_factor), and the floor cuts it (its
    shadow rays go to the disk at every distance: sphere_lights.cut_rows).
    Over the lit pixels outside the sphere's footprint (floor points
    farther than 1.1 r from the centre) mean <= 1%, p95 <= 2%; over the
    ring from 1.1 r to 1 m, where the horizon factor differs most from
    d^2/(d^2+r^2), max <= 3%. Within 1.1 r (the 34 floor pixels inside the
    sphere, black before, and those just outside, up to 85% off before:
    the disk's points, sphere_lights.inside_disk) measured mean 0.36%, max
    0.90%: mean <= 0.6%, max <= 1.5%. With d^2/(d^2+r^2) everywhere (the
    factor before) the ring's max is > 10%; with the sphere's rays beyond
    r / SOFT_RAY_MIN (no cut test) the p95 is > 2x the bound."""
    record, dc, yr, lit, ring, rel = _horizon_comparison("sphere_horizon", _horizon_render,
                                                         sphere_scenes.HORIZON_CENTRE)
    r, lum = sphere_scenes.RADIUS, check_units.LUMINANCE
    err, bias = rel(record)
    before, _ = rel(_horizon_render({"_horizon_rows": lambda *a, **k: None}))
    uncut, _ = rel(_horizon_render({"cut_rows": lambda *a, **k: None}))
    p95 = np.percentile(err[lit], 95)
    y = record["result"].radiance.astype(np.float64) @ lum
    near = (yr > 0.01 * yr.mean()) & (dc <= 1.1 * r)          # inside the sphere and just outside
    inside = near & (dc <= r)
    print(f"within 1.1 r ({int(near.sum())} px, {int(inside.sum())} inside): mean |rel err| "
          f"{100 * err[near].mean():.2f}%, max {100 * err[near].max():.2f}%, bias "
          f"{100 * (y[near] - yr[near]).sum() / yr[near].sum():+.2f}%; inside: mean {100 * err[inside].mean():.2f}%, "
          f"max {100 * err[inside].max():.2f}%")
    print(f"sphere through the floor, Soft Falloff: {int(lit.sum())} px mean |rel err| {100 * err[lit].mean():.2f}%, "
          f"bias {100 * bias:+.2f}%, p95 {100 * p95:.2f}%; ring 1.1 r - 1 m ({int(ring.sum())} px) mean "
          f"{100 * err[ring].mean():.2f}%, max {100 * err[ring].max():.2f}%; d^2/(d^2+r^2) everywhere: ring mean "
          f"{100 * before[ring].mean():.2f}%, max {100 * before[ring].max():.2f}%; no cut test: p95 "
          f"{100 * np.percentile(uncut[lit], 95):.2f}%; {int(((dc <= r) & (yr > 0)).sum())} px inside the sphere")
    assert err[lit].mean() <= 0.01 and p95 <= 0.02
    assert err[ring].max() <= 0.03
    assert inside.sum() >= 20 and err[near].mean() <= 0.006 and err[near].max() <= 0.015
    assert before[ring].max() > 0.10
    assert np.percentile(uncut[lit], 95) > 0.04


def test_spot_radius_matches_cycles(addon):
    """SpotNarrow r = 0.25 m (Soft Falloff) and SpotHard r = 0.2 m (a
    sphere) with their cones: <= 2% mean, bias <= 0.5%; the same spots as
    points are measurably different."""
    scene = sphere_scenes.build_spot_sphere_scene()
    record, stats = _matched(scene, "sphere_spot")
    assert not [m for level, m in record["reports"] if "Spot" in m and "radius" in m], record["reports"]
    assert record["scene"].n_oriented == 4096          # the spheres' lights
    for name in sphere_scenes.SPOT_RADII:
        bpy.data.objects[name].data.shadow_soft_size = 0.0
    _, point = _matched(scene, "sphere_spot")
    print(f"spots r=0.25 (soft) and 0.2 (sphere): mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias "
          f"{100 * stats['bias']:+.2f}%, 95th percentile {100 * stats['p95_rel_err']:.2f}%; as points instead: "
          f"mean {100 * point['mean_rel_err']:.2f}%, 95th percentile {100 * point['p95_rel_err']:.2f}%")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats
    assert point["p95_rel_err"] > 2 * stats["p95_rel_err"] and point["mean_rel_err"] > MEAN_REL_ERR / 2


def _spot_horizon_render(patch=None):
    return _horizon_render(patch, sphere_scenes.build_spot_horizon_scene)


def test_spot_radius_with_soft_falloff_on_the_horizon_matches_cycles(addon):
    """SpotSoft alone, r 0.3 m with Soft Falloff, its centre 0.25 m above
    the floor, aimed along it (sphere_scenes.build_spot_horizon_scene):
    the sphere straddles every floor point's horizon and the floor cuts it
    (sphere_lights.horizon_factor and cut_rows), times the cone, which
    Cycles evaluates from each disk sample (sphere_lights._disk_cos_axis).
    Within DISK_MAP_SPOT r = 3.4 r of the centre the sphere's lights stand
    for the disk's points (sphere_lights.inside_disk: the cone from each
    disk point, x's horizon clipping the disk point by point, as Cycles
    samples it), their nodes bounded by the disk's bound alone
    (bounds.soft_disk_only). Over the lit pixels outside 1.1 r: measured
    mean 0.40%, bias +0.09%, p95 1.31%, ring (1.1 r - 1 m) max 2.2%; the
    floor 2-3 r in front (46 px) mean 0.34%, bias +0.16% (session 12,
    the disk map to 2 r, the horizon factor beyond: 2.08%, -2.31%, ring
    max 5.3%); bounds mean <= 0.6%, |bias| <= 0.5%, p95 <= 2%, ring max
    <= 4%, 2-3 r mean and |bias| <= 1%. With the disk map only within
    1.1 r (the horizon factor times the cone from the sphere's lights' disk
    images beyond: before) mean 1.19%, bias -3.81%, p95 4.65%, ring max
    38.8% (the floor in front of the light: the horizon factor rescales the
    lights above x's horizon, whose disk images do not span the cone as the
    disk's clipped part does): the ring max must be > 20% there. With the
    cone from the sphere's points instead (beyond 3.4 r now) the mean is
    > 2.5x (measured 1.45%)."""
    record, dc, yr, lit, ring, rel = _horizon_comparison("spot_horizon", _spot_horizon_render,
                                                         sphere_scenes.SPOT_HORIZON_CENTRE)
    r, lum = sphere_scenes.RADIUS, check_units.LUMINANCE
    err, bias = rel(record)
    sphere_cone, _ = rel(_spot_horizon_render({"_disk_cos_axis": lambda *a, **k: None}))
    from lightcuts_core import sphere_lights
    before, before_bias = rel(_spot_horizon_render({"DISK_MAP_SPOT": sphere_lights.DISK_MAP}))
    p95 = np.percentile(err[lit], 95)
    p95_sphere = np.percentile(sphere_cone[lit], 95)
    y = record["result"].radiance.astype(np.float64) @ lum
    allv = yr > 0.01 * yr.mean()
    print("; ".join(f"{a} r - {b} r ({int(m.sum())} px): mean {100 * err[m].mean():.2f}% max {100 * err[m].max():.2f}% "
                    f"bias {100 * (y[m] - yr[m]).sum() / max(yr[m].sum(), 1e-30):+.2f}%"
                    for a, b in ((0, 1.0), (1.0, 1.1), (1.1, 1.5), (1.5, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, 100))
                    for m in [(dc > a * r) & (dc <= b * r) & allv] if m.any()))
    print(f"spot through the floor, Soft Falloff: {int(lit.sum())} px mean |rel err| {100 * err[lit].mean():.2f}%, "
          f"bias {100 * bias:+.2f}%, p95 {100 * p95:.2f}%; ring 1.1 r - 1 m ({int(ring.sum())} px) mean "
          f"{100 * err[ring].mean():.2f}%, max {100 * err[ring].max():.2f}%; cone from the sphere's points: mean "
          f"{100 * sphere_cone[lit].mean():.2f}%, p95 {100 * p95_sphere:.2f}%, ring max "
          f"{100 * sphere_cone[ring].max():.2f}%; {int(((dc <= r) & (yr > 0)).sum())} px inside the sphere; "
          f"disk map within 1.1 r only: mean {100 * before[lit].mean():.2f}%, bias {100 * before_bias:+.2f}%, p95 "
          f"{100 * np.percentile(before[lit], 95):.2f}%, ring max {100 * before[ring].max():.2f}%")
    band = (dc > 2.0 * r) & (dc <= 3.0 * r) & allv              # the floor 2-3 r in front of the spot
    assert band.sum() >= 30
    assert err[band].mean() <= 0.01 and abs((y[band] - yr[band]).sum() / yr[band].sum()) <= 0.01
    assert err[lit].mean() <= 0.006 and p95 <= 0.02 and abs(bias) <= 0.005
    assert err[ring].max() <= 0.04
    assert before[ring].max() > 0.20
    assert sphere_cone[lit].mean() > 2.5 * err[lit].mean()


def test_soft_falloff_and_spot_radius_are_exported(addon):
    """No warning for Soft Falloff or a spot's radius: both become the
    sphere's oriented lights, named by Scene.sphere_first/count with the
    disk flag and the cone."""
    scene = sphere_scenes.build_sphere_scene()
    bpy.data.objects["PointWarm"].data.use_soft_falloff = True
    spot = bpy.data.lights.new("RoundSpot", "SPOT")
    spot.shadow_soft_size = 0.2
    spot.spot_size = 1.0
    ob = bpy.data.objects.new("RoundSpot", spot)
    ob.location = (0, 0, 3)
    scene.collection.objects.link(ob)
    arrays, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 256, 0)
    assert not any("PointWarm" in w or "RoundSpot" in w for w in warnings), warnings
    assert arrays["oriented_position"].shape == (256, 3)
    assert arrays["omni_position"].shape[0] == 2                  # the two other points only
    count = arrays["sphere_count"].tolist()           # (the budget shared by power)
    assert sum(count) == 256 and min(count) > 0
    assert sorted(arrays["sphere_first"].tolist()) == [0, count[0]]
    k = int(np.flatnonzero(arrays["sphere_spot_cos_half"] >= -1)[0])
    np.testing.assert_allclose(arrays["sphere_spot_cos_half"][k], np.cos(0.5), rtol=1e-6)
    assert arrays["sphere_disk"].tolist() == [1, 1]
    # the sphere's lights lie on it, facing out, and carry its far-field intensity
    p = 1 - k
    first, count = int(arrays["sphere_first"][p]), int(arrays["sphere_count"][p])
    rows = slice(first, first + count)
    centre = np.array(bpy.data.objects["PointWarm"].location)
    offset = arrays["oriented_position"][rows] - centre
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), 0.3, rtol=1e-5)
    np.testing.assert_allclose(offset / 0.3, arrays["oriented_normal"][rows], atol=1e-5)
    power = bpy.data.objects["PointWarm"].data.energy
    far = arrays["oriented_intensity"][rows].sum(0) / 4            # sum of L dA / 4 = L pi r^2
    np.testing.assert_allclose(far, np.array([1.0, 0.9, 0.8]) * power / (4 * np.pi), rtol=1e-4)


def test_linked_shapes_not_hidden_are_named(addon):
    """Light linking that excludes objects: a point light's sphere, an area
    light's shape and a sun's disk are hidden from their reflections (no
    warning); they carry their light (Scene.sphere_first, area_light,
    sun_light)."""
    scene = sphere_scenes.build_sphere_scene(soft=True)
    coll = bpy.data.collections.new("Receivers")
    coll.objects.link(bpy.data.objects["BoxA"])
    coll.collection_objects[0].light_linking.link_state = "EXCLUDE"
    area = bpy.data.objects.new("LinkedArea", bpy.data.lights.new("LinkedArea", "AREA"))
    sun = bpy.data.objects.new("LinkedSun", bpy.data.lights.new("LinkedSun", "SUN"))
    sun.data.angle = 0.1
    for ob in (area, sun, bpy.data.objects["PointWarm"]):
        ob.light_linking.receiver_collection = coll
        if ob.name not in scene.collection.objects:
            scene.collection.objects.link(ob)
    area.location = (0, 0, 3)
    bpy.context.view_layer.update()
    _, warnings = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 1024, 0)
    named = [w for w in warnings if "light linking does not hide" in w]
    assert not named, warnings
    arrays, _ = check_units.lights_mod.export_lights(bpy.context.evaluated_depsgraph_get(), 1024, 0)
    k = int(arrays["sun_light"][0])
    np.testing.assert_allclose(arrays["directional_direction"][k] @ np.array(sun.matrix_world)[:3, 2], 1.0,
                               atol=0.01)          # one of the sun's own directions
    assert arrays["area_light"].shape == (1,) and arrays["area_light"][0] >= 0
