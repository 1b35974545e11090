"""tools/bench/gi.py's --variant: "PROP=VALUE ..." of scene.lightcuts, the
values as Python literals, and a property the add-on does not have is an
error (a misspelt setting would otherwise time the defaults twice)."""

import argparse

import pytest

pytest.importorskip("bpy")

from tools.bench import gi  # noqa: E402


def test_variant_values_are_literals():
    assert gi.parse_variant("vpl_budget=16000 vpl_clamp=0.5 use_visibility_grid=True") == {
        "vpl_budget": 16000, "vpl_clamp": 0.5, "use_visibility_grid": True}
    assert gi.parse_variant("") == {}
    with pytest.raises(ValueError):
        gi.parse_variant("vpl_budget")


def test_unknown_property_is_refused(tmp_path):
    from lightcuts_addon import register
    register()
    args = argparse.Namespace(blend=gi.DEFAULT_BLEND, scale=5, diffuse=False, bounces=1, vpl_budget=0,
                              vpl_clamp=None, compensation=None, visibility_grid=False)
    with pytest.raises(ValueError, match="vpl_budgett"):
        gi.render_lightcuts(args, True, str(tmp_path), 0, {"vpl_budgett": 100})
