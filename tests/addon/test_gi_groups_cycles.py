"""Light groups with indirect light against Cycles 5.0.1
(tests/data/make_gi_group_refs.py): the light-rule "groups" scene ("warm"
PointWarm, "cool" PointExposure and PointTemperature) with one diffuse
bounce, Lightcuts with Indirect Light on (1 bounce, its defaults, one
pixel-centre sample): each VPL is in the group of the light its particle
left (lightcuts_core.lightsets.vpl_groups), so each Combined_<group> pass
matches Cycles' within 2% mean relative luminance error, 0.5% bias; the
same passes without indirect light are far off (p95 > 20%)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import check_units  # noqa: E402
from blender_scenes import cycles_reference, render_with_lightcuts  # noqa: E402
import light_rule_scenes  # noqa: E402

MEAN_REL_ERR = 0.02
BIAS = 0.005


def _render(indirect):
    scene = light_rule_scenes.build("groups")
    scene.lightcuts.use_indirect = indirect
    scene.lightcuts.indirect_bounces = 1
    record = render_with_lightcuts(scene)
    res, names = record["result"], record["scene"].light_group_names
    return record, {"combined": res.radiance, **{g: res.light_groups[..., names.index(g), :] for g in names}}


def test_light_group_passes_with_indirect_light_match_cycles(addon):
    record, got = _render(True)
    assert not [m for level, m in record["reports"] if "light group" in m], record["reports"]
    _, direct = _render(False)
    for name in ("combined", "warm", "cool"):
        ref = cycles_reference(f"cycles_gi_groups_{name}.exr", "make_gi_group_refs.py")
        stats = check_units.compare(got[name].astype(np.float64), ref)
        plain = check_units.compare(direct[name].astype(np.float64), ref)
        print(f"{name}: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}%, "
              f"p95 {100 * stats['p95_rel_err']:.2f}% over {stats['pixels']} px; direct light only: mean "
              f"{100 * plain['mean_rel_err']:.2f}%, p95 {100 * plain['p95_rel_err']:.1f}%")
        assert stats["mean_rel_err"] <= MEAN_REL_ERR, (name, stats)
        assert abs(stats["bias"]) <= BIAS, (name, stats)
        assert plain["p95_rel_err"] > 0.2, (name, plain)
