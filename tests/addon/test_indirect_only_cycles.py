"""A collection set to Indirect Only (View Layer > the collection's toggle)
against Cycles 5.0.1: Cycles clears the camera visibility of its objects
(measured once on the matched point-light scene at 256 samples, seed 1:
BoxA Indirect Only and BoxA with Ray Visibility > Camera off give the same
pixels exactly). Here the light-rule "visibility" scene
(tests/data/light_rule_scenes.py) with BoxA's Camera back on and BoxA in
an Indirect Only collection instead matches Cycles' image of that scene
(tests/data/cycles_rules_visibility.exr) within 2% mean, 0.5% bias; the
same scene without the toggle is far off where BoxA is seen."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import check_units  # noqa: E402
from blender_scenes import cycles_reference, render_with_lightcuts  # noqa: E402
import light_rule_scenes  # noqa: E402


def _scene(indirect_only: bool):
    scene = light_rule_scenes.build("visibility")
    box = bpy.data.objects["BoxA"]
    box.visible_camera = True
    coll = bpy.data.collections.new("Bounce")
    scene.collection.children.link(coll)
    scene.collection.objects.unlink(box)
    coll.objects.link(box)
    bpy.context.view_layer.layer_collection.children["Bounce"].indirect_only = indirect_only
    return scene


def test_indirect_only_collection_matches_cycles(addon):
    ref = cycles_reference("cycles_rules_visibility.exr", "make_light_rule_refs.py")
    record = render_with_lightcuts(_scene(True))
    assert not [m for level, m in record["reports"] if "Indirect Only" in m], record["reports"]
    stats = check_units.compare(record["result"].radiance.astype(np.float64), ref)
    plain = check_units.compare(render_with_lightcuts(_scene(False))["result"].radiance.astype(np.float64), ref)
    print(f"indirect only: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
          f"p95 {100 * stats['p95_rel_err']:.2f}% over {stats['pixels']} px; without the toggle: mean "
          f"{100 * plain['mean_rel_err']:.2f}%, p95 {100 * plain['p95_rel_err']:.2f}%")
    assert stats["mean_rel_err"] <= 0.02, stats
    assert abs(stats["bias"]) <= 0.005, stats
    assert plain["mean_rel_err"] > 0.01 and plain["mean_rel_err"] > 20 * stats["mean_rel_err"]
